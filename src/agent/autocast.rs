//! Autocast to bf16 for the learner's forward passes: libtorch then runs convolutions, linear
//! layers and matrix products in bf16 (on the CPU AVX-512-BF16 / AMX kernels through oneDNN; on a
//! GPU its tensor cores) with fp32 master weights, fp32 gradients into them and an fp32 Adam
//! state, while reductions and the loss stay fp32. tch only switches CUDA autocast, and to fp16,
//! so the switches are libtorch's own C++ functions, looked up with `dlsym` (a libtorch without
//! them gives an error, never a crash).
//! Their arguments are `c10::DeviceType` and `c10::ScalarType` (both `enum class : int8_t`) and
//! `bool`, passed as the C ABI passes `int8_t` and `bool`.

use crate::agent::nets::onednn::symbol;
use crate::agent::AgentError;
use std::ffi::c_void;
use std::sync::OnceLock;

type SetEnabled = unsafe extern "C" fn(i8, bool);
type SetDtype = unsafe extern "C" fn(i8, i8);
type ClearCache = unsafe extern "C" fn();

/// `c10::DeviceType::CPU`, `c10::DeviceType::CUDA`, `c10::ScalarType::BFloat16`.
const CPU: i8 = 0;
const CUDA: i8 = 1;
const BFLOAT16: i8 = 15;

struct Switches {
    set_enabled: SetEnabled,
    set_dtype: SetDtype,
    clear_cache: ClearCache,
}

fn switches() -> Option<&'static Switches> {
    static SWITCHES: OnceLock<Option<Switches>> = OnceLock::new();
    SWITCHES
        .get_or_init(|| {
            // at::autocast::set_autocast_enabled(DeviceType, bool), set_autocast_dtype(DeviceType,
            // ScalarType), clear_cache().
            let enabled = symbol(c"_ZN2at8autocast20set_autocast_enabledEN3c1010DeviceTypeEb")?;
            let dtype = symbol(c"_ZN2at8autocast18set_autocast_dtypeEN3c1010DeviceTypeENS1_10ScalarTypeE")?;
            let clear = symbol(c"_ZN2at8autocast11clear_cacheEv")?;
            // SAFETY: libtorch's functions with the signatures above.
            unsafe {
                Some(Switches {
                    set_enabled: std::mem::transmute::<*mut c_void, SetEnabled>(enabled),
                    set_dtype: std::mem::transmute::<*mut c_void, SetDtype>(dtype),
                    clear_cache: std::mem::transmute::<*mut c_void, ClearCache>(clear),
                })
            }
        })
        .as_ref()
}

/// Whether this libtorch can autocast on the CPU.
pub fn available() -> bool {
    switches().is_some()
}

/// Runs `f` with autocast to bf16 for `device`'s kind (CPU or CUDA) on this thread (autocast
/// state is per thread), then turns it off and drops the bf16 weight copies it cached (they are
/// stale after the next optimiser step).
pub fn bf16_on<T>(device: tch::Device, f: impl FnOnce() -> T) -> Result<T, AgentError> {
    let s = switches().ok_or_else(|| {
        AgentError::Config("this libtorch has no autocast switch (at::autocast::set_autocast_enabled): use fp32".into())
    })?;
    let kind = if device.is_cuda() { CUDA } else { CPU };
    struct Off(&'static Switches, i8);
    impl Drop for Off {
        fn drop(&mut self) {
            // SAFETY: libtorch's switches, called on the thread that turned autocast on.
            unsafe {
                (self.0.set_enabled)(self.1, false);
                (self.0.clear_cache)();
            }
        }
    }
    // SAFETY: as above.
    unsafe {
        (s.set_dtype)(kind, BFLOAT16);
        (s.set_enabled)(kind, true);
    }
    let _off = Off(s, kind);
    Ok(f())
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind, Tensor};

    #[test]
    fn matmuls_run_in_bf16_inside_and_fp32_outside() {
        let a = Tensor::randn([8, 8], (Kind::Float, Device::Cpu));
        let inside = bf16_on(tch::Device::Cpu, || a.matmul(&a)).unwrap();
        assert_eq!(inside.kind(), Kind::BFloat16);
        assert_eq!(a.matmul(&a).kind(), Kind::Float, "autocast is off again");
        let diff = (inside.to_kind(Kind::Float) - a.matmul(&a)).abs().max().double_value(&[]);
        assert!(diff > 0.0 && diff < 0.5, "bf16 rounding only: {diff}");
    }
}
