//! dqgat: train and evaluate DQ-GAT driving agents in SUMO.
//!
//! Layers, each depending only on those above it in this list: [`traci`] (the SUMO protocol and
//! process), [`scenario`] (nets, traffic and ego tasks as data), [`obs`] (BEV and vehicle graph),
//! [`env`] (episodes: reset, step, reward, outcome), [`agent`] (the network, learner and replay),
//! [`train`], [`policy`] (the policies `--policy` names, for [`eval`] and `dqgat render`), [`eval`],
//! then the applications ([`demo`], [`bench`]).

pub mod agent;
pub mod atomic;
pub mod bench;
pub mod bundled;
pub mod data;
pub mod demo;
pub mod env;
pub mod eval;
pub mod obs;
pub mod plot;
pub mod policy;
pub mod scenario;
pub mod sim;
pub mod traci;
pub mod train;
