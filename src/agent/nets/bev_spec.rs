//! What each BEV plane holds. DQ-GAT's BEV (paper Sec. IV-B) is binary: HD map, route, vehicles.
//! DenseBEV (Saxena et al. 2020, the paper's third baseline) has no graph, so the BEV itself
//! carries the vehicles' dynamics: occupancy plus per-pixel velocity planes. The rasterizer is
//! the observation issue's; this spec is the contract between it and the network's input layer.

use serde::{Deserialize, Serialize};

/// What one BEV plane holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BevChannel {
    /// Drivable area and lane markings, binary.
    Map,
    /// The ego's route, binary.
    Route,
    /// Vehicle footprints (ego included), binary.
    Vehicles,
    /// Vehicle footprints of others, binary (DenseBEV's occupancy grid; the ego is not drawn).
    Occupancy,
    /// Inside each footprint: longitudinal velocity in the ego frame / `velocity_scale`, in [−1, 1].
    VelocityX,
    /// Inside each footprint: lateral velocity in the ego frame / `velocity_scale`, in [−1, 1].
    VelocityY,
    /// Inside each footprint: cos of the heading relative to the ego.
    HeadingCos,
    /// Inside each footprint: sin of the heading relative to the ego.
    HeadingSin,
}

impl BevChannel {
    /// Velocity and heading planes hold values in [−1, 1] (bytes 128 ± 127, 0 outside
    /// footprints); the others are 0/1.
    pub fn is_signed(self) -> bool {
        use BevChannel::*;
        matches!(self, VelocityX | VelocityY | HeadingCos | HeadingSin)
    }
}

/// The BEV the network takes: its planes in channel order, size and resolution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BevSpec {
    /// The planes, in channel order.
    pub channels: Vec<BevChannel>,
    /// Rows (along the ego's heading: 35 m ahead, 15 m behind at 0.25 m/px).
    pub height: i64,
    /// Columns (35 m to each side).
    pub width: i64,
    /// Ground size of one pixel, m (0.25 in the paper).
    pub metres_per_pixel: f64,
    /// m/s that maps to ±1 on the velocity planes.
    pub velocity_scale: f64,
}

impl Default for BevSpec {
    /// The paper's binary 3-plane BEV, 200 × 280 at 0.25 m/px.
    fn default() -> Self {
        BevSpec {
            channels: vec![BevChannel::Map, BevChannel::Route, BevChannel::Vehicles],
            height: 200,
            width: 280,
            metres_per_pixel: 0.25,
            velocity_scale: 15.0,
        }
    }
}

impl BevSpec {
    /// DenseBEV's 5 planes: map, route, occupancy, vx, vy (heading planes can be appended).
    pub fn dense() -> BevSpec {
        use BevChannel::*;
        BevSpec { channels: vec![Map, Route, Occupancy, VelocityX, VelocityY], ..BevSpec::default() }
    }

    /// C, the number of planes.
    pub fn channel_count(&self) -> i64 {
        self.channels.len() as i64
    }

    /// True when every plane is 0/1 (so the replay can store it bit-packed).
    pub fn is_binary(&self) -> bool {
        self.signed_planes() == 0
    }

    /// Bit c set when plane c holds signed values ([`BevChannel::is_signed`]).
    pub fn signed_planes(&self) -> u64 {
        self.channels.iter().enumerate().filter(|(_, c)| c.is_signed()).fold(0, |m, (i, _)| m | 1 << i)
    }
}
