//! One simulation interface, two backends: SUMO as a child process over TraCI ([`crate::traci`]),
//! or SUMO inside this process through libsumo.

use serde::{Deserialize, Serialize};

/// Which SUMO an env drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// A `sumo` child process per env over TraCI (TCP on loopback).
    #[default]
    Traci,
    /// SUMO's C++ library (Debian's `libsumocpp`) inside a worker process per env.
    Libsumo,
}

impl Backend {
    pub fn name(self) -> &'static str {
        match self {
            Backend::Traci => "traci",
            Backend::Libsumo => "libsumo",
        }
    }
}
