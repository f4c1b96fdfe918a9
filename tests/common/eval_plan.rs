//! Helpers of the tests that run `dqgat eval` in process (tests/eval_live.rs,
//! tests/objective_audit_live.rs): the catalog, an evaluation plan, a config's objective, an
//! untrained model.
#![allow(dead_code)]

use dqgat::env::Objective;
use dqgat::eval::{self, EvalPlan};
use dqgat::policy::PolicySpec;
use dqgat::scenario::{Catalog, Density};
use std::path::PathBuf;

pub fn catalog() -> Catalog {
    Catalog::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sumo-nets")).unwrap()
}

/// `trials` trials per cell on 2 jobs, under the paper's objective, without a progress bar.
pub fn plan(policy: PolicySpec, scenarios: &[&str], densities: &[Density], trials: u32, seed_base: u64) -> EvalPlan {
    let cat = catalog();
    let env = policy.env_config().unwrap();
    EvalPlan {
        policy,
        scenarios: scenarios.iter().map(|n| cat.get(n).unwrap().clone()).collect(),
        densities: densities.to_vec(),
        trials,
        seed_base,
        max_recounts: eval::DEFAULT_MAX_RECOUNTS,
        jobs: 2,
        env,
        objective: Objective::default(),
        objective_from: "the paper's MDP".into(),
        progress: false,
        name: None,
    }
}

/// The objective of a training config in configs/.
pub fn objective_of(config: &str) -> Objective {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs").join(config);
    dqgat::train::TrainConfig::load(&path).unwrap().objective()
}

/// A freshly initialised CPU-sized DQ-GAT saved as a checkpoint (untrained: it tests the plumbing).
pub fn untrained_model(dir: &std::path::Path) {
    use dqgat::agent::checkpoint::{save, TrainingCounters};
    use dqgat::agent::d3qn::{D3qn, D3qnConfig};
    use dqgat::agent::nets::{QNetConfig, Variant};
    let observation = dqgat::obs::ObservationSpec::cpu();
    let net = QNetConfig::cpu(Variant::DqGat).with_observation(&observation).unwrap();
    let learner = D3qn::new(&net, D3qnConfig::default(), tch::Device::Cpu).unwrap();
    save(dir, &learner, &observation, TrainingCounters::default()).unwrap();
}
