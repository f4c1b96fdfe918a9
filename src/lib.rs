//! dqgat: train and evaluate DQ-GAT driving agents in SUMO.
//!
//! Layers, each depending only on those above it in this list:
//!
//! - [`traci`]: the SUMO protocol (a TraCI client over TCP) and the `sumo` process;
//! - [`sim`]: one simulation interface over two backends, TraCI or libsumo in process;
//! - [`scenario`]: nets, background traffic and ego tasks as data (`sumo-nets/`, `routes/`);
//! - [`obs`]: the observation of each step, a bird's-eye view and a vehicle graph;
//! - [`env`](mod@env): episodes (reset, step, reward, outcome), rule-based policies and env worker processes;
//! - [`agent`]: the DQ-GAT network and its baselines, the D3QN learner, prioritized replay, checkpoints;
//! - [`telemetry`]: a run's scalars (CSV and TensorBoard), its curves, and its CPU and memory measured;
//! - [`train`]: asynchronous parallel training (actors, batched inference, a learner thread);
//! - [`policy`]: the policies `--policy` names (rule-based or a trained model), for [`eval`] and `dqgat render`;
//! - [`eval`]: the headless benchmark (success rate and completion time per scenario and density).
//!
//! Beside them: the other applications ([`demo`], [`bench`](mod@bench)) and small helpers ([`atomic`] file
//! writes, [`csv_line`] CSV rows, [`data`] files installed with the binary, [`plot`] fonts and colours, the
//! [`bundled`] net).

pub mod agent;
pub mod atomic;
pub mod bench;
pub mod bundled;
pub mod csv_line;
pub mod data;
pub mod demo;
pub mod env;
pub mod eval;
pub mod obs;
pub mod plot;
pub mod policy;
pub mod scenario;
pub mod sim;
pub mod telemetry;
pub mod traci;
pub mod train;
