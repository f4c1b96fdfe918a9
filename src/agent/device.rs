//! Where the learner runs (`learner.device`): the CPU, a CUDA GPU, or `"auto"` (the first GPU when
//! this libtorch can reach one, else the CPU). Actors and evaluation always act on the CPU; only
//! the learner's networks, optimiser state and sampled batches move.
//!
//! PyTorch splits CUDA into its own library, `libtorch_cuda.so`, which registers itself when it is
//! loaded; a binary linked against the CPU library alone (what `.ci/setup`'s libtorch builds) never
//! loads it. So before the first CUDA query this module loads it with `dlopen` from the folder
//! the loaded `libtorch_cpu.so` came from (only there: a `libtorch_cuda.so` of another version
//! would not fit). A dqgat built here thus learns on a GPU when it runs against a CUDA libtorch of
//! the same version, e.g. `LD_LIBRARY_PATH=$(python3 -c 'import torch, os;
//! print(os.path.dirname(torch.__file__))')/lib`.

use crate::agent::AgentError;
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;
use tch::Device;

/// `learner.device`: `"cpu"`, `"cuda"` (GPU 0), `"cuda:N"` or `"auto"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum LearnerDevice {
    /// The CPU (the default: bit-for-bit reproducible runs).
    #[default]
    Cpu,
    /// CUDA GPU N; an error where none is reachable.
    Cuda(usize),
    /// GPU 0 where one is reachable, else the CPU.
    Auto,
}

impl TryFrom<String> for LearnerDevice {
    type Error = String;

    fn try_from(s: String) -> Result<Self, String> {
        let bad = || format!("device is \"cpu\", \"cuda\", \"cuda:N\" or \"auto\", not {s:?}");
        match s.as_str() {
            "cpu" => Ok(LearnerDevice::Cpu),
            "cuda" => Ok(LearnerDevice::Cuda(0)),
            "auto" => Ok(LearnerDevice::Auto),
            other => match other.strip_prefix("cuda:").map(str::parse::<usize>) {
                Some(Ok(n)) => Ok(LearnerDevice::Cuda(n)),
                _ => Err(bad()),
            },
        }
    }
}

impl From<LearnerDevice> for String {
    fn from(d: LearnerDevice) -> String {
        match d {
            LearnerDevice::Cpu => "cpu".into(),
            LearnerDevice::Cuda(n) => format!("cuda:{n}"),
            LearnerDevice::Auto => "auto".into(),
        }
    }
}

impl LearnerDevice {
    /// The device it names on this machine; `Cuda` where no GPU is reachable is an error naming
    /// the fix.
    pub fn resolve(self) -> Result<Device, AgentError> {
        match self {
            LearnerDevice::Cpu => Ok(Device::Cpu),
            LearnerDevice::Auto => Ok(if cuda_devices() > 0 { Device::Cuda(0) } else { Device::Cpu }),
            LearnerDevice::Cuda(n) => match cuda_devices() {
                0 => Err(AgentError::Config(format!(
                    "learner.device = \"cuda:{n}\": this libtorch reaches no CUDA GPU (no libtorch_cuda.so \
                     beside {}, or no GPU or driver): run with LD_LIBRARY_PATH at a CUDA libtorch 2.11 (PyTorch's \
                     torch/lib), or set learner.device = \"cpu\"",
                    libtorch_dir().unwrap_or_else(|| "the loaded libtorch".into()),
                ))),
                count if n >= count => Err(AgentError::Config(format!(
                    "learner.device = \"cuda:{n}\": this machine has {count} CUDA GPU(s), numbered from 0"
                ))),
                _ => Ok(Device::Cuda(n)),
            },
        }
    }
}

/// How a resolved device reads in a start line: `CPU`, `CUDA GPU 0`.
pub fn describe(device: Device) -> String {
    match device {
        Device::Cuda(n) => format!("CUDA GPU {n}"),
        other => format!("{other:?}").to_uppercase(),
    }
}

/// CUDA GPUs libtorch reaches, after loading its CUDA library where it is not linked in; the
/// first call decides (libtorch caches its CUDA hooks at the first query).
pub fn cuda_devices() -> usize {
    static COUNT: OnceLock<usize> = OnceLock::new();
    *COUNT.get_or_init(|| {
        load_cuda_library();
        if tch::Cuda::is_available() {
            tch::Cuda::device_count().max(0) as usize
        } else {
            0
        }
    })
}

/// Loads `libtorch_cuda.so` unless it is loaded already; kept loaded for the process's life.
fn load_cuda_library() {
    if loaded_libraries().iter().any(|p| p.ends_with("/libtorch_cuda.so")) {
        return;
    }
    let Some(path) = libtorch_dir().map(|d| format!("{d}/libtorch_cuda.so")) else { return };
    if !std::path::Path::new(&path).is_file() {
        return;
    }
    // SAFETY: the CUDA library of the libtorch this process runs on; its static initialisers
    // register the CUDA backend and nothing else runs.
    match unsafe { libloading::Library::new(&path) } {
        Ok(lib) => std::mem::forget(lib),
        Err(e) => tracing::warn!("cannot load {path}: {e}; the learner stays on the CPU"),
    }
}

/// The folder of the `libtorch_cpu.so` this process runs on.
fn libtorch_dir() -> Option<String> {
    let lib = loaded_libraries().into_iter().find(|p| p.ends_with("/libtorch_cpu.so"))?;
    Some(lib.rsplit_once('/')?.0.to_string())
}

/// Paths of the shared libraries mapped into this process (`/proc/self/maps`).
fn loaded_libraries() -> Vec<String> {
    let maps = std::fs::read_to_string("/proc/self/maps").unwrap_or_default();
    let mut paths: Vec<String> = maps
        .lines()
        .filter_map(|l| l.split_whitespace().nth(5))
        .filter(|p| p.contains(".so"))
        .map(String::from)
        .collect();
    paths.dedup();
    paths
}

/// A copy of `t` in host memory (a new tensor also when `t` is there already).
pub fn host_copy(t: &tch::Tensor) -> tch::Tensor {
    match t.device() {
        Device::Cpu => t.copy(),
        _ => t.to_device(Device::Cpu),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn learner_device_reads_cpu_cuda_cuda_n_and_auto_and_writes_them_back() {
        for (text, device) in [
            ("cpu", LearnerDevice::Cpu),
            ("cuda", LearnerDevice::Cuda(0)),
            ("cuda:1", LearnerDevice::Cuda(1)),
            ("auto", LearnerDevice::Auto),
        ] {
            assert_eq!(LearnerDevice::try_from(text.to_string()), Ok(device));
            let back = String::from(device);
            assert_eq!(LearnerDevice::try_from(back), Ok(device), "{text}");
        }
        for bad in ["gpu", "cuda:", "cuda:x", "CPU"] {
            let err = LearnerDevice::try_from(bad.to_string()).unwrap_err();
            assert!(err.contains("auto") && err.contains(bad), "{err}");
        }
    }

    #[test]
    fn this_machines_libtorch_is_found_and_auto_follows_its_gpus() {
        assert!(libtorch_dir().is_some(), "libtorch_cpu.so is mapped: {:?}", loaded_libraries());
        let auto = LearnerDevice::Auto.resolve().unwrap();
        assert_eq!(auto == Device::Cpu, cuda_devices() == 0);
        assert_eq!(LearnerDevice::Cpu.resolve().unwrap(), Device::Cpu);
        match LearnerDevice::Cuda(cuda_devices()).resolve() {
            Err(AgentError::Config(msg)) => assert!(msg.contains("learner.device") && msg.contains("cpu"), "{msg}"),
            other => panic!("a GPU past the last is refused, got {other:?}"),
        }
    }

    #[test]
    fn host_copy_is_a_new_tensor_on_the_cpu() {
        let t = tch::Tensor::from_slice(&[1.0f32, 2.0]);
        let c = host_copy(&t);
        let _ = c.shallow_clone().fill_(0.0);
        assert_eq!(Vec::<f32>::try_from(&t).unwrap(), vec![1.0, 2.0], "the original is untouched");
        assert_eq!(c.device(), Device::Cpu);
    }
}
