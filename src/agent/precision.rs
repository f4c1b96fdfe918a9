//! Which arithmetic a network runs in, and whether this CPU has native bf16 kernels: a leaf that
//! the learner (its autocast) and the inference policy both read, so neither imports the other.

/// The arithmetic a network acts in ([`crate::agent::policy::QPolicy`], the learner's autocast).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Exact (the network as trained, up to float rounding).
    #[default]
    Fp32,
    /// bf16 in oneDNN's blocked layout: 3–4× faster for the paper-sized net on CPUs with
    /// AVX-512-BF16 or AMX (slower elsewhere), |ΔQ| ≈ 1e-2, which can flip near ties.
    Bf16,
}

impl Precision {
    /// Whether this CPU runs bf16 convolutions natively (AVX-512-BF16; AMX implies it).
    pub fn bf16_is_native() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx512bf16")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }
}
