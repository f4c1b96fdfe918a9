// Temporary profiling helper (to be deleted).
use dqgat::agent::d3qn::{D3qn, D3qnConfig};
use dqgat::agent::nets::{QNetConfig, Variant};
use std::time::Instant;
use tch::Device;

fn main() {
    dqgat::agent::tune_allocator();
    tch::set_num_threads(2);
    let net = QNetConfig::cpu(Variant::DqGat);
    let mut replay = dqgat::bench::learner::filled_replay(&net, 512, 32, 512).unwrap();
    let mut learner = D3qn::new(&net, D3qnConfig::default(), Device::Cpu).unwrap();
    let times: Vec<String> = (0..30)
        .map(|_| {
            let t = Instant::now();
            learner.train_step(&mut replay).unwrap();
            format!("{:.0}", t.elapsed().as_secs_f64() * 1e3)
        })
        .collect();
    println!("{}", times.join(" "));
}
