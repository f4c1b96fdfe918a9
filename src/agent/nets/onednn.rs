//! oneDNN convolutions with their bias, ReLU and residual add fused in (oneDNN "post-ops"), on
//! channels-last activations and weights prepacked once for the input size: libtorch's
//! `mkldnn::_convolution_pointwise` operators, the ones TorchInductor's CPU freezing emits.
//!
//! Why: a plain `conv2d` on channels-last tensors makes oneDNN reorder the whole weight tensor into
//! its blocked format on every call (≈ 5 ms of a 20 ms ResNet-18 forward at batch 1), and runs the
//! ReLU and the add as separate passes over the activations. Weights prepacked in oneDNN's blocked
//! layout (`mkldnn_reorder_conv2d_weight` with the input size) with blocked activations avoid the
//! reorder but pick a slower direct kernel. These operators take the prepacked weights with
//! channels-last activations, which gets the fast brgemm kernel and no reorder (docs/BENCHMARKS.md).
//!
//! tch does not wrap these operators; libtorch exports them as the plain C functions of its
//! AOTInductor shim (`torch/csrc/inductor/aoti_torch/c/shim_cpu.h`), whose tensor handles are
//! `at::Tensor*`, the same as tch's. They are looked up with `dlsym` at first use, so a libtorch
//! built without oneDNN still links and [`available`] says no.

use crate::agent::AgentError;
use std::ffi::{c_char, c_void, CStr};
use std::sync::OnceLock;
use tch::{Kind, Tensor};

type Handle = *mut c_void;

/// `aoti_torch_cpu_mkldnn__convolution_pointwise`: X, W, B?, padding, stride, dilation, groups,
/// attr, scalars, algorithm? → Y.
type PointwiseFn = unsafe extern "C" fn(
    Handle,
    Handle,
    *mut Handle,
    *const i64,
    i64,
    *const i64,
    i64,
    *const i64,
    i64,
    i64,
    *const c_char,
    *const *const f64,
    i64,
    *const *const c_char,
    *mut Handle,
) -> i32;

/// `aoti_torch_cpu_mkldnn__convolution_pointwise_binary`: X, other, W, B?, padding, stride,
/// dilation, groups, binary_attr, alpha?, unary_attr?, unary_scalars, unary_algorithm? → Y.
type BinaryFn = unsafe extern "C" fn(
    Handle,
    Handle,
    Handle,
    *mut Handle,
    *const i64,
    i64,
    *const i64,
    i64,
    *const i64,
    i64,
    i64,
    *const c_char,
    *mut f64,
    *const *const c_char,
    *const *const f64,
    i64,
    *const *const c_char,
    *mut Handle,
) -> i32;

struct Shim {
    pointwise: PointwiseFn,
    binary: BinaryFn,
}

/// A symbol already loaded into the process (libtorch's), or None.
pub(crate) fn symbol(name: &CStr) -> Option<*mut c_void> {
    // SAFETY: dlsym with RTLD_DEFAULT only searches the symbols already loaded into the process.
    let p = unsafe { libc::dlsym(libc::RTLD_DEFAULT, name.as_ptr()) };
    (!p.is_null()).then_some(p)
}

fn shim() -> Option<&'static Shim> {
    static SHIM: OnceLock<Option<Shim>> = OnceLock::new();
    SHIM.get_or_init(|| {
        let pointwise = symbol(c"aoti_torch_cpu_mkldnn__convolution_pointwise")?;
        let binary = symbol(c"aoti_torch_cpu_mkldnn__convolution_pointwise_binary")?;
        // SAFETY: the symbols are libtorch's, with the signatures of shim_cpu.h mirrored above.
        unsafe {
            Some(Shim {
                pointwise: std::mem::transmute::<*mut c_void, PointwiseFn>(pointwise),
                binary: std::mem::transmute::<*mut c_void, BinaryFn>(binary),
            })
        }
    })
    .as_ref()
}

/// Whether this libtorch has the fused oneDNN convolutions.
pub fn available() -> bool {
    shim().is_some()
}

/// What is fused after a convolution's bias.
#[derive(Debug, Clone, Copy)]
pub enum PostOp<'a> {
    /// The convolution and bias only.
    None,
    /// ReLU(conv(x) + b).
    Relu,
    /// ReLU(conv(x) + other): a residual block's second convolution with its shortcut.
    AddRelu(&'a Tensor),
}

/// A convolution's weights in oneDNN's blocked layout for inputs of `input_size` `[N, C, H, W]`
/// (the format does not depend on N; another H × W stays correct but reorders on every call).
pub fn prepack(weight: &Tensor, stride: i64, padding: i64, input_size: [i64; 4]) -> Result<Tensor, AgentError> {
    Ok(weight.f_contiguous()?.f_to_mkldnn(None::<Kind>)?.f_mkldnn_reorder_conv2d_weight(
        [padding, padding],
        [stride, stride],
        [1, 1],
        1,
        Some(input_size.as_slice()),
    )?)
}

/// conv(x, w) + b with `post` fused in, x and the result channels-last (dense, NHWC strides), w
/// from [`prepack`], b dense in x's kind.
pub fn conv(x: &Tensor, w: &Tensor, b: &Tensor, stride: i64, padding: i64, post: PostOp) -> Result<Tensor, AgentError> {
    if let PostOp::AddRelu(other) = post {
        // libtorch 2.11's fused add cannot describe a 1 × 1 map's `other` to oneDNN ("could not
        // create a memory"): add it separately there.
        if other.size()[2..].iter().product::<i64>() == 1 {
            return Ok(conv(x, w, b, stride, padding, PostOp::None)?.f_add_(other)?.f_relu_()?);
        }
    }
    let shim = shim().ok_or_else(|| {
        AgentError::Config("this libtorch has no oneDNN fused convolutions; use the channels-last layout".into())
    })?;
    let (p, s, d) = ([padding, padding], [stride, stride], [1i64, 1]);
    let mut bias = b.as_ptr() as Handle;
    let mut out: Handle = std::ptr::null_mut();
    let no_scalars: *const f64 = std::ptr::null();
    // SAFETY: every handle is a live at::Tensor* owned by the caller for the duration of the call;
    // on success `out` is a new heap at::Tensor*, which tch's Tensor takes ownership of (it frees
    // it with delete, as the shim allocates it with new).
    let rc = unsafe {
        match post {
            PostOp::None | PostOp::Relu => {
                let attr = if matches!(post, PostOp::Relu) { c"relu" } else { c"none" };
                (shim.pointwise)(
                    x.as_ptr() as Handle,
                    w.as_ptr() as Handle,
                    &mut bias,
                    p.as_ptr(),
                    2,
                    s.as_ptr(),
                    2,
                    d.as_ptr(),
                    2,
                    1,
                    attr.as_ptr(),
                    &no_scalars,
                    0,
                    std::ptr::null(),
                    &mut out,
                )
            }
            PostOp::AddRelu(other) => {
                let relu = c"relu".as_ptr();
                (shim.binary)(
                    x.as_ptr() as Handle,
                    other.as_ptr() as Handle,
                    w.as_ptr() as Handle,
                    &mut bias,
                    p.as_ptr(),
                    2,
                    s.as_ptr(),
                    2,
                    d.as_ptr(),
                    2,
                    1,
                    c"add".as_ptr(),
                    std::ptr::null_mut(),
                    &relu,
                    &no_scalars,
                    0,
                    std::ptr::null(),
                    &mut out,
                )
            }
        }
    };
    if rc != 0 || out.is_null() {
        return Err(AgentError::Shape(format!(
            "oneDNN fused convolution of a {:?} input failed (libtorch printed why above)",
            x.size()
        )));
    }
    // SAFETY: see above; `out` is non-null and owned by nobody else.
    Ok(unsafe { Tensor::from_ptr(out as *mut _) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::nets::bev_encoder::channels_last;
    use tch::Device;

    #[test]
    fn the_fused_convolutions_equal_conv2d_relu_and_add() {
        assert!(available(), "libtorch 2.11 CPU builds have oneDNN");
        tch::manual_seed(1);
        let opts = (Kind::Float, Device::Cpu);
        let x = Tensor::randn([2, 8, 11, 13], opts);
        let w = Tensor::randn([16, 8, 3, 3], opts) * 0.2;
        let b = Tensor::randn([16], opts);
        let other = Tensor::randn([2, 16, 6, 7], opts);
        let want = x.conv2d(&w, Some(&b), [2, 2], [1, 1], [1, 1], 1);
        let packed = prepack(&w, 2, 1, [1, 8, 11, 13]).unwrap();
        let xc = channels_last(&x);
        let close = |got: Tensor, want: &Tensor| {
            let err = (&got - want).abs().max().double_value(&[]);
            assert!(err < 1e-4, "|Δ| = {err}");
        };
        close(conv(&xc, &packed, &b, 2, 1, PostOp::None).unwrap(), &want);
        close(conv(&xc, &packed, &b, 2, 1, PostOp::Relu).unwrap(), &want.relu());
        let oc = channels_last(&other);
        close(conv(&xc, &packed, &b, 2, 1, PostOp::AddRelu(&oc)).unwrap(), &(&want + &other).relu());
        // Another input size than the one packed for: still right (oneDNN reorders per call).
        let x2 = Tensor::randn([1, 8, 20, 9], opts);
        let want2 = x2.conv2d(&w, Some(&b), [2, 2], [1, 1], [1, 1], 1).relu();
        close(conv(&channels_last(&x2), &packed, &b, 2, 1, PostOp::Relu).unwrap(), &want2);
    }

    #[test]
    fn a_residual_add_on_a_1x1_map_works() {
        let opts = (Kind::Float, Device::Cpu);
        let x = Tensor::randn([1, 16, 1, 1], opts);
        let w = Tensor::randn([16, 16, 3, 3], opts);
        let (b, other) = (Tensor::randn([16], opts), Tensor::randn([1, 16, 1, 1], opts));
        let want = (x.conv2d(&w, Some(&b), [1, 1], [1, 1], [1, 1], 1) + &other).relu();
        let packed = prepack(&w, 1, 1, [1, 16, 1, 1]).unwrap();
        let got = conv(&channels_last(&x), &packed, &b, 1, 1, PostOp::AddRelu(&channels_last(&other))).unwrap();
        assert!(got.allclose(&want, 1e-4, 1e-4, false));
    }

    #[test]
    fn a_failed_fused_convolution_is_an_error_not_a_crash() {
        let opts = (Kind::Float, Device::Cpu);
        let w = prepack(&Tensor::randn([4, 3, 3, 3], opts), 1, 1, [1, 3, 8, 8]).unwrap();
        let wrong_channels = channels_last(&Tensor::randn([1, 5, 8, 8], opts));
        let err = conv(&wrong_channels, &w, &Tensor::zeros([4], opts), 1, 1, PostOp::Relu).unwrap_err();
        assert!(err.to_string().contains("oneDNN fused convolution"), "{err}");
    }
}
