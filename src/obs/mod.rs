//! Observations from SUMO state: the semantic bird's-eye view ([`bev`]) over a scenario's static
//! map ([`map`]) and the vehicle graph ([`graph`]), both built from one context subscription per
//! step ([`scene`]).

pub mod bev;
pub mod conflicts;
pub mod graph;
pub mod map;
pub mod map_features;
pub mod observer;
pub mod path;
pub mod raster;
pub mod scene;
pub mod spec;

pub use bev::{Bev, BevConfig, BevRenderer, Layer};
pub use conflicts::ConflictMap;
pub use graph::{GraphBuilder, GraphConfig, GraphFeatures, VehicleGraph};
pub use map::StaticMap;
pub use observer::{Observation, Observer};
pub use scene::{EgoFrame, Scene, VehicleState, CONTEXT_VARS};
pub use spec::ObservationSpec;

/// The static map's resolution relative to the BEV's: twice as fine, so thin markings survive the
/// warp.
pub const MAP_OVERSAMPLING: f64 = 2.0;

/// Margin of the static map around the ego's route: the BEV's farthest corner (35 m ahead, 35 m to
/// the side) plus slack, m.
pub const MAP_MARGIN_M: f64 = 55.0;

/// The static map a [`BevConfig`] needs for a scenario.
pub fn static_map(scenario: &crate::scenario::Scenario, config: &BevConfig) -> std::sync::Arc<StaticMap> {
    let reach = config.ahead_m.max(config.behind_m).hypot(config.half_width_m) + 5.0;
    std::sync::Arc::new(StaticMap::build(scenario, config.resolution_m / MAP_OVERSAMPLING, reach.max(MAP_MARGIN_M)))
}

/// Radius of the context subscription that covers the whole BEV, m.
pub fn context_radius(config: &BevConfig) -> f64 {
    config.ahead_m.max(config.behind_m).hypot(config.half_width_m) + 10.0
}
