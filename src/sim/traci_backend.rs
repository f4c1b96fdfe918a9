//! [`Simulation`] over TraCI: each call is one exchange with the `sumo` child.

use super::Simulation;
use crate::traci::request::{Subscribe, SubscriptionKind};
use crate::traci::simulation::Collision;
use crate::traci::vehicle::Departure;
use crate::traci::{route, simulation, vehicle, Client, Pipeline, SubscriptionResponse, TraciError};
use std::future::Future;

/// `CMD_SUBSCRIBE_*_VARIABLE` = `CMD_GET_*_VARIABLE` + 0x30; `_CONTEXT` = `CMD_GET_*` − 0x20.
fn subscribe_command(domain: u8, context: bool) -> u8 {
    if context {
        domain.wrapping_sub(0x20)
    } else {
        domain.wrapping_add(0x30)
    }
}

impl Simulation for Client {
    fn load(&mut self, args: &[String]) -> impl Future<Output = Result<(), TraciError>> + Send {
        Client::load(self, args)
    }

    fn step(&mut self) -> impl Future<Output = Result<Vec<SubscriptionResponse>, TraciError>> + Send {
        Client::step(self)
    }

    fn step_to(&mut self, time: f64) -> impl Future<Output = Result<Vec<SubscriptionResponse>, TraciError>> + Send {
        Client::step_to(self, time)
    }

    async fn set_speed_and_step(&mut self, id: &str, speed: f64) -> Result<Vec<SubscriptionResponse>, TraciError> {
        let mut p = Pipeline::new();
        let _ = p.push(vehicle::set_speed(id, speed));
        let step = p.push(simulation::step());
        self.run(&mut p).await?.take(step)
    }

    async fn time(&mut self) -> Result<f64, TraciError> {
        self.exec(simulation::time()).await
    }

    async fn subscribe(&mut self, domain: u8, id: &str, vars: &[u8]) -> Result<(), TraciError> {
        let command = subscribe_command(domain, false);
        self.exec(Subscribe::new("subscribe", command, id, SubscriptionKind::Variables, vars)).await?;
        Ok(())
    }

    async fn subscribe_context(
        &mut self,
        domain: u8,
        id: &str,
        context_domain: u8,
        radius: f64,
        vars: &[u8],
    ) -> Result<(), TraciError> {
        let kind = SubscriptionKind::Context { domain: context_domain, range: radius };
        self.exec(Subscribe::new("subscribe_context", subscribe_command(domain, true), id, kind, vars)).await?;
        Ok(())
    }

    async fn add_route(&mut self, id: &str, edges: &[String]) -> Result<(), TraciError> {
        self.exec(route::add(id, edges.to_vec())).await
    }

    async fn add_vehicle(&mut self, id: &str, departure: &Departure) -> Result<(), TraciError> {
        self.exec(vehicle::add(id, departure)).await
    }

    async fn vehicle_ids(&mut self) -> Result<Vec<String>, TraciError> {
        self.exec(vehicle::ids()).await
    }

    async fn set_speed(&mut self, id: &str, speed: f64) -> Result<(), TraciError> {
        self.exec(vehicle::set_speed(id, speed)).await
    }

    async fn set_speed_mode(&mut self, id: &str, mode: i32) -> Result<(), TraciError> {
        self.exec(vehicle::set_speed_mode(id, mode)).await
    }

    async fn set_lane_change_mode(&mut self, id: &str, mode: i32) -> Result<(), TraciError> {
        self.exec(vehicle::set_lane_change_mode(id, mode)).await
    }

    async fn set_max_speed(&mut self, id: &str, speed: f64) -> Result<(), TraciError> {
        self.exec(vehicle::set_max_speed(id, speed)).await
    }

    async fn collisions(&mut self) -> Result<Vec<Collision>, TraciError> {
        self.exec(simulation::collisions()).await
    }

    async fn arrived_ids(&mut self) -> Result<Vec<String>, TraciError> {
        self.exec(simulation::arrived_ids()).await
    }

    fn close(self) -> impl Future<Output = Result<(), TraciError>> + Send {
        Client::close(self)
    }

    fn describe(&self) -> String {
        format!("{} (TraCI API {})", self.version().1, self.version().0)
    }

    fn pid(&self) -> Option<u32> {
        self.process().map(|p| p.pid())
    }
}
