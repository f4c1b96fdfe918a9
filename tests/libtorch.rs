//! The libtorch wiring: tch links against the CPU libtorch from .ci/setup and the test binary loads it
//! through the rpath (no LD_LIBRARY_PATH). A ResNet-18 without its final layer (the DQ-GAT BEV
//! encoder's backbone) builds and runs on CPU.

use tch::{nn, nn::ModuleT, Device, Kind, Tensor};

#[test]
fn resnet18_encoder_runs_on_cpu() {
    tch::manual_seed(0);
    let vs = nn::VarStore::new(Device::Cpu);
    let net = tch::vision::resnet::resnet18_no_final_layer(&(vs.root() / "bev"));
    let x = Tensor::rand([2, 3, 64, 80], (Kind::Float, Device::Cpu));
    let z = net.forward_t(&x, false);
    assert_eq!(z.size(), [2, 512]);
    assert!(bool::try_from(z.isfinite().all()).unwrap());
    let params: i64 = vs.trainable_variables().iter().map(|t| t.numel() as i64).sum();
    assert_eq!(params, 11_176_512, "ResNet-18 without its classifier");
}
