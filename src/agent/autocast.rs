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
    let _active = Active::set(kind);
    Ok(f())
}

thread_local! {
    /// The device kind whose autocast [`bf16_on`] turned on on this thread, if any.
    static ACTIVE: std::cell::Cell<Option<i8>> = const { std::cell::Cell::new(None) };
}

/// Marks autocast on for `kind` on this thread until dropped.
struct Active(Option<i8>);

impl Active {
    fn set(kind: i8) -> Active {
        Active(ACTIVE.with(|a| a.replace(Some(kind))))
    }
}

impl Drop for Active {
    fn drop(&mut self) {
        ACTIVE.with(|a| a.set(self.0));
    }
}

/// Runs `f` in fp32 inside a [`bf16_on`] section (and simply runs it outside one): for the layers
/// whose outputs must keep more than bf16's 8 significant bits. The Q-values are such: at |Q| ≈ 2
/// bf16 steps by 0.016, coarser than the reward of one 0.5 s decision (≈ 0.025) and than many
/// action gaps, so Q, its TD targets and the argmax of double DQN would move in those steps.
pub fn fp32_within<T>(f: impl FnOnce() -> T) -> T {
    let (Some(kind), Some(s)) = (ACTIVE.with(|a| a.get()), switches()) else { return f() };
    struct On(&'static Switches, i8);
    impl Drop for On {
        fn drop(&mut self) {
            // SAFETY: libtorch's switch, turned back on on the thread that turned it off.
            unsafe { (self.0.set_enabled)(self.1, true) }
        }
    }
    // SAFETY: libtorch's switch on this thread; `On` turns it on again (also on unwinding).
    unsafe { (s.set_enabled)(kind, false) }
    let _on = On(s, kind);
    let _inactive = Active(ACTIVE.with(|a| a.replace(None)));
    f()
}

/// Whether a [`bf16_on`] section is open on this thread (and not paused by [`fp32_within`]).
pub fn active() -> bool {
    ACTIVE.with(|a| a.get().is_some())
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

    #[test]
    fn an_fp32_section_inside_autocast_runs_in_fp32_and_autocast_resumes_after_it() {
        let a = Tensor::randn([8, 8], (Kind::Float, Device::Cpu));
        let (kinds, flags) = bf16_on(Device::Cpu, || {
            let before = a.matmul(&a).kind();
            let (within, active_within) = fp32_within(|| (a.matmul(&a).kind(), active()));
            let after = a.matmul(&a).kind();
            ((before, within, after), (active(), active_within))
        })
        .unwrap();
        assert_eq!(kinds, (Kind::BFloat16, Kind::Float, Kind::BFloat16));
        assert_eq!(flags, (true, false));
        assert!(!active(), "closed with its section");
        assert_eq!(fp32_within(|| a.matmul(&a).kind()), Kind::Float, "outside autocast it simply runs");
    }
}
