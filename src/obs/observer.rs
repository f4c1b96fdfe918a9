//! One scenario's observation pipeline: the context subscription to ask SUMO for, and the BEV and
//! vehicle graph of each step's scene.

use super::conflicts::ConflictMap;
use super::{
    context_radius, static_map, Bev, BevConfig, BevRenderer, GraphBuilder, GraphConfig, GraphFeatures, Scene,
    VehicleGraph, CONTEXT_VARS,
};
use crate::scenario::Scenario;
use crate::traci::constants as c;
use crate::traci::request::Subscribe;
use crate::traci::vehicle;
use serde::{Deserialize, Serialize};

/// A step's observation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// The vehicles it was built from.
    pub scene: Scene,
    /// The bird's-eye view.
    pub bev: Bev,
    /// The vehicle graph.
    pub graph: VehicleGraph,
}

/// Turns each step's [`Scene`] into an [`Observation`]: a BEV renderer and a graph builder for one scenario.
#[derive(Debug, Clone)]
pub struct Observer {
    /// Renders the BEV.
    pub bev: BevRenderer,
    /// Builds the vehicle graph (and remembers headings between steps).
    pub graph: GraphBuilder,
}

impl Observer {
    /// Builds the scenario's static map once; clone the observer to share it between envs.
    pub fn new(scenario: &Scenario, bev: BevConfig, graph: GraphConfig) -> Self {
        let map = static_map(scenario, &bev);
        let map_features = graph.features == GraphFeatures::Map;
        let mut builder = GraphBuilder::new(graph, bev.clone());
        if map_features {
            builder = builder.with_map(std::sync::Arc::new(ConflictMap::new(scenario)));
        }
        Self { graph: builder, bev: BevRenderer::new(bev, map) }
    }

    /// The one subscription the observation needs: every vehicle around `ego_id` (itself included)
    /// with [`CONTEXT_VARS`], out to the BEV's farthest corner.
    pub fn subscription(&self, ego_id: &str) -> Subscribe {
        vehicle::subscribe_context(ego_id, c::CMD_GET_VEHICLE_VARIABLE, context_radius(&self.bev.config), &CONTEXT_VARS)
    }

    /// Call when a new episode starts (forgets yaw rates).
    pub fn reset(&mut self) {
        self.graph.reset();
    }

    /// The BEV and graph of this step's scene.
    pub fn observe(&mut self, scene: Scene) -> Observation {
        let bev = self.bev.render(&scene);
        let graph = self.graph.build(&scene);
        Observation { scene, bev, graph }
    }
}
