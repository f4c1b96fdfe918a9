//! The training configuration (`configs/{paper,cpu,smoke}.toml`): every section has defaults and
//! refuses unknown keys, so a typo is an error naming the key instead of a silently ignored line.
//! [`TrainConfig::load`] parses and validates; the resolved config is written beside the run.

use crate::agent::d3qn::D3qnConfig;
use crate::agent::nets::QNetConfig;
use crate::agent::replay::ReplayConfig;
use crate::agent::OutOfRange;
use crate::env::{EnvConfig, RewardConfig};
use serde::{Deserialize, Serialize};
use std::path::Path;

mod sections;
pub use sections::*;

/// Actor a's episode k draws its traffic from seed `base_seed + a·SEED_STRIDE + k`: disjoint per
/// actor for up to 10 M episodes each, and checked against the evaluation range.
pub const SEED_STRIDE: u64 = 10_000_000;

/// A whole training run's settings, one TOML section per field (`configs/*.toml`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Actors, seeds, stopping, checkpoints and logs.
    pub run: RunConfig,
    /// What the env observes (`[observation.bev]`, `[observation.graph]`; default: the paper's
    /// 3 × 200 × 280 BEV at 0.25 m/px and 32 graph slots inside it): the network is built for it.
    pub observation: crate::obs::ObservationSpec,
    /// The Q-network: a preset size and variant, built for `observation`.
    pub network: NetworkConfig,
    /// The D3QN learner: optimiser, γ, batch, target updates, bf16, and its device.
    pub learner: D3qnConfig,
    /// The prioritized replay: capacity, α, β and its annealing.
    pub replay: ReplayConfig,
    /// When the learner steps relative to the actors (the update ratio).
    pub schedule: ScheduleConfig,
    /// Exploration besides the noisy layers.
    pub explore: ExploreConfig,
    /// The reward terms (collision, speed, success, time).
    pub reward: RewardConfig,
    /// The decision interval and n of the n-step returns.
    pub mdp: MdpConfig,
    /// FSM-TTC demonstrations and the DQfD margin loss (off by default).
    pub demos: DemoConfig,
    /// Which SUMO backend the actors drive.
    pub env: EnvSection,
    /// Behaviour cloning (`dqgat imitate`): the demonstrator and the supervised training. A
    /// config with this section is for `dqgat imitate` only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub imitation: Option<super::imitate::ImitationConfig>,
    /// Hierarchical training (H-REIL): the network chooses which of these trained models drives
    /// each decision instead of a target speed. Absent: the network picks target speeds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub options: Option<super::options::OptionsConfig>,
}

/// A configuration that cannot be used, naming the key.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ConfigError(pub String);

impl TrainConfig {
    /// Reads and validates a TOML file; errors name the file and the key.
    pub fn load(path: &Path) -> Result<TrainConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            ConfigError(format!("cannot read training config {}: {e}; see configs/ for examples", path.display()))
        })?;
        TrainConfig::parse(&text).map_err(|e| ConfigError(format!("{}: {}", path.display(), e.0)))
    }

    /// [`TrainConfig::load`] with `overrides` applied first (`dqgat train --set section.key=value`:
    /// the value in TOML syntax, a bare word read as a string); errors name the file, the
    /// override or the key.
    pub fn load_with(path: &Path, overrides: &[String]) -> Result<TrainConfig, ConfigError> {
        if overrides.is_empty() {
            return TrainConfig::load(path);
        }
        let text = std::fs::read_to_string(path).map_err(|e| {
            ConfigError(format!("cannot read training config {}: {e}; see configs/ for examples", path.display()))
        })?;
        let in_file = |e: String| ConfigError(format!("{}: {e}", path.display()));
        let mut doc: toml::Table = toml::from_str(&text).map_err(|e| in_file(one_line(&e.to_string())))?;
        for item in overrides {
            apply_override(&mut doc, item)?;
        }
        let text = toml::to_string(&doc).map_err(|e| in_file(e.to_string()))?;
        TrainConfig::parse(&text)
            .map_err(|e| ConfigError(format!("{} with --set {}: {}", path.display(), overrides.join(" "), e.0)))
    }

    /// Parses and validates a config's TOML text; errors name the key.
    pub fn parse(text: &str) -> Result<TrainConfig, ConfigError> {
        let cfg: TrainConfig = toml::from_str(text).map_err(|e| ConfigError(one_line(&e.to_string())))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The resolved config as TOML (what a run writes beside its logs).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a training config serialises")
    }

    /// The objective this config trains for (its reward, γ per decision, the decision interval).
    pub fn objective(&self) -> crate::env::Objective {
        crate::env::Objective {
            reward: self.reward.clone(),
            gamma: self.learner.gamma,
            decision_steps: self.mdp.decision_steps,
        }
    }

    /// The network with this config's sizes, built for its observation (checked by
    /// [`TrainConfig::validate`], which every loaded config passed).
    /// With `[options]` it chooses between them: one action per option.
    pub fn net(&self) -> QNetConfig {
        let mut net = self.network.build(&self.observation).expect("a validated training config builds its network");
        if let Some(options) = &self.options {
            net.actions = options.models.len() as i64;
        }
        net
    }

    /// The environment the actors drive: this config's observation and reward.
    pub fn env(&self) -> Result<EnvConfig, ConfigError> {
        Ok(EnvConfig {
            observation: self.observation.clone(),
            reward: self.reward.clone(),
            backend: self.env.backend,
            ..EnvConfig::default()
        })
    }

    /// Checks every value's range: the first one outside is a one-line error naming its key and
    /// what it allows, before anything starts.
    pub fn validate(&self) -> Result<(), ConfigError> {
        fn keyed(section: &'static str) -> impl Fn(OutOfRange) -> ConfigError {
            move |e| ConfigError(format!("key `{section}.{}`: must be {}, got {}", e.key, e.allowed, e.got))
        }
        let r = &self.run;
        check(r.actors >= 1 && r.actors <= 64, "run.actors", "1 to 64", r.actors)?;
        if let Err(e) = crate::env::seeds::check_training(r.base_seed, r.actors as u64 * SEED_STRIDE) {
            return Err(ConfigError(format!("key `run.base_seed`: {e}")));
        }
        if r.densities.is_empty() {
            return Err(ConfigError("key `run.densities`: needs at least one of \"regular\", \"dense\"".into()));
        }
        if let Some(range) = r.density {
            let ok = range.from >= 0.0 && range.from <= range.to && range.to <= LevelRange::MAX;
            if !ok {
                return Err(ConfigError(format!(
                    "key `run.density`: needs 0 ≤ from ≤ to ≤ {} (1 = regular, 2 = dense), got from = {}, to = {}",
                    LevelRange::MAX,
                    range.from,
                    range.to
                )));
            }
        }
        // Written to also refuse NaN.
        check(r.wall_s >= 0.0, "run.wall_s", "≥ 0 (0: no limit)", r.wall_s)?;
        let limit = r.episode_time_limit_s;
        check(limit >= 0.0 && limit.is_finite(), "run.episode_time_limit_s", "≥ 0 (0: the scenario's own)", limit)?;
        let every_s = r.checkpoint_every_s;
        check(every_s >= 0.0 && every_s.is_finite(), "run.checkpoint_every_s", "≥ 0 (0: none by time)", every_s)?;
        check(r.keep_checkpoints >= 1, "run.keep_checkpoints", "≥ 1", r.keep_checkpoints)?;
        check(r.log_every >= 1, "run.log_every", "≥ 1", r.log_every)?;
        check(r.inference_threads >= 1, "run.inference_threads", "≥ 1", r.inference_threads)?;
        self.learner.check().map_err(keyed("learner"))?;
        self.replay.check().map_err(keyed("replay"))?;
        let s = &self.schedule;
        check(s.per_env_steps >= 1, "schedule.per_env_steps", "≥ 1", s.per_env_steps)?;
        check(s.publish_every >= 1, "schedule.publish_every", "≥ 1", s.publish_every)?;
        let batch = self.learner.batch_size;
        if s.warmup < batch {
            return Err(ConfigError(format!(
                "key `schedule.warmup`: must be at least learner.batch_size ({batch}), got {}",
                s.warmup
            )));
        }
        if s.warmup > self.replay.capacity {
            return Err(ConfigError(format!(
                "key `schedule.warmup`: must not exceed replay.capacity ({}), got {}",
                self.replay.capacity, s.warmup
            )));
        }
        let m = &self.mdp;
        check((1..=100).contains(&m.decision_steps), "mdp.decision_steps", "1 to 100", m.decision_steps)?;
        let max_n = crate::agent::replay::MAX_BOOTSTRAP_STEPS as u32;
        check(m.n_step >= 1 && m.n_step <= max_n, "mdp.n_step", "1 to 127", m.n_step)?;
        let after = m.gridlock_after_s;
        check(after.is_finite() && after >= 0.0, "mdp.gridlock_after_s", "a duration ≥ 0 s (0: off)", after)?;
        let r = m.gridlock_reward;
        check(r.is_finite() && r <= 0.0, "mdp.gridlock_reward", "a finite penalty ≤ 0", r)?;
        let d = &self.demos;
        check((0.0..=1.0).contains(&d.batch_fraction), "demos.batch_fraction", "in [0, 1]", d.batch_fraction)?;
        if let Some(end) = d.batch_fraction_end {
            check((0.0..=1.0).contains(&end), "demos.batch_fraction_end", "in [0, 1]", end)?;
        }
        if d.demonstrators.is_empty() {
            return Err(ConfigError("key `demos.demonstrators`: needs at least one of \"fsm-ttc\", \"sumo\"".into()));
        }
        check(d.margin >= 0.0 && d.margin.is_finite(), "demos.margin", "≥ 0", d.margin)?;
        check(d.weight >= 0.0 && d.weight.is_finite(), "demos.weight", "≥ 0", d.weight)?;
        let w = &self.reward;
        for (key, value) in [
            ("reward.collision", w.collision),
            ("reward.per_kmh", w.per_kmh),
            ("reward.success", w.success),
            ("reward.per_second", w.per_second),
        ] {
            check(value.is_finite(), key, "a finite number", value)?;
        }
        if let Some(il) = &self.imitation {
            il.check().map_err(keyed("imitation"))?;
        }
        if let Some(options) = &self.options {
            options.check()?;
            if self.demos.enabled() {
                return Err(ConfigError(
                    "key `demos.episodes_per_actor`: must be 0 with [options] (FSM-TTC's demonstrations are target speeds, not options)".into(),
                ));
            }
            if self.imitation.is_some() {
                return Err(ConfigError(
                    "[options] and [imitation] do not go together: imitation learns target speeds".into(),
                ));
            }
        }
        let e = &self.explore;
        check((0.0..=1.0).contains(&e.epsilon_start), "explore.epsilon_start", "in [0, 1]", e.epsilon_start)?;
        check((0.0..=1.0).contains(&e.epsilon_end), "explore.epsilon_end", "in [0, 1]", e.epsilon_end)?;
        self.observation.validate().map_err(|e| ConfigError(format!("observation: {e}")))?;
        // Velocity planes (DenseBEV) are stored byte-wise by the replay, binary ones bit-packed.
        self.network.build(&self.observation).map_err(|e| ConfigError(format!("network: {e}")))?;
        Ok(())
    }
}

/// `Err` naming `key`, what it allows and the value, unless `ok`.
fn check(ok: bool, key: &str, allowed: &str, got: impl std::fmt::Display) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError(format!("key `{key}`: must be {allowed}, got {got}")))
    }
}

/// Sets `section.key=value` in a parsed config, creating the sections on the way.
fn apply_override(doc: &mut toml::Table, item: &str) -> Result<(), ConfigError> {
    let fail = |why: &str| ConfigError(format!("--set {item}: {why}"));
    let (key, value) = item.split_once('=').ok_or_else(|| fail("expected section.key=value"))?;
    let (key, value) = (key.trim(), value.trim());
    let mut path: Vec<&str> = key.split('.').collect();
    if path.iter().any(|p| p.trim().is_empty()) || value.is_empty() {
        return Err(fail("expected section.key=value"));
    }
    let value = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
        Ok(mut t) => t.remove("v").expect("parsed as v"),
        Err(_) => toml::Value::String(value.to_string()),
    };
    let last = path.pop().expect("split yields one part");
    let mut table = doc;
    for section in path {
        let entry = table.entry(section).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        table = entry.as_table_mut().ok_or_else(|| fail(&format!("`{section}` is a value, not a section")))?;
    }
    table.insert(last.to_string(), value);
    Ok(())
}

/// toml's messages span several lines (a snippet of the file); keep them on one.
fn one_line(message: &str) -> String {
    let parts: Vec<&str> = message.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('|')).collect();
    parts.join(" ").replace("  ", " ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::nets::Variant;

    /// A shipped config, `configs/<name>`.
    fn shipped(name: &str) -> TrainConfig {
        TrainConfig::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs").join(name)).unwrap()
    }

    #[test]
    fn defaults_are_the_papers_settings() {
        let c = TrainConfig::default();
        assert_eq!(c.run.actors, 6);
        assert_eq!(c.replay.capacity, 500_000);
        assert_eq!((c.learner.learning_rate, c.learner.gamma, c.learner.batch_size), (1e-4, 0.99, 128));
        assert_eq!(c.schedule.ratio(), 300.0 / 4000.0);
        assert_eq!(c.learner.target_sync_every, 1500);
        c.validate().unwrap();
    }

    #[test]
    fn paper_toml_resolves_to_the_papers_values() {
        let c = shipped("paper.toml");
        assert_eq!(c.net(), QNetConfig::paper(Variant::DqGat));
        assert_eq!(c.observation, crate::obs::ObservationSpec::paper(), "3×200×280 at 0.25 m/px");
        assert_eq!(c.observation.graph.radius_m, None, "graph nodes inside the BEV box");
        assert_eq!(c.observation.graph.features, crate::obs::GraphFeatures::Paper, "the paper's 10 per node");
        assert_eq!(c.net().max_nodes, 32);
        assert_eq!(c.mdp, MdpConfig { decision_steps: 1, n_step: 1, gridlock_after_s: 0.0, gridlock_reward: 0.0 });
        let paper_reward = RewardConfig {
            collision: -50.0,
            per_kmh: 1.0 / 40.0,
            success: 0.0,
            per_second: 0.0,
            blocking_per_second: 0.0,
        };
        assert_eq!(c.reward, paper_reward);
        let l = &c.learner;
        assert_eq!((l.learning_rate, l.gamma, l.batch_size, l.target_sync_every), (1e-4, 0.99, 128, 1500));
        assert_eq!((l.target_tau, l.huber_delta), (None, None), "hard syncs, squared TD error");
        assert_eq!(c.replay.capacity, 500_000);
        assert_eq!((c.replay.alpha, c.replay.beta0), (0.6, 0.4));
        assert_eq!((c.schedule.updates, c.schedule.per_env_steps, c.run.actors), (300, 4000, 6));
        assert!(!c.explore.noise_per_actor && c.explore.epsilon_start == 0.0, "noisy nets alone, one draw per batch");
        assert!(!c.demos.enabled(), "no demonstrations");
        assert_eq!(c.objective(), crate::env::Objective::default());
    }

    #[test]
    fn learner_device_is_cpu_cuda_or_auto_and_the_shipped_configs_say_auto() {
        use crate::agent::device::LearnerDevice;
        let parse = |v: &str| TrainConfig::parse(&format!("[learner]\ndevice = {v}\n")).map(|c| c.learner.device);
        assert_eq!(parse("\"cuda:1\"").unwrap(), LearnerDevice::Cuda(1));
        let err = parse("\"gpu\"").unwrap_err().0;
        assert!(err.contains("device") && err.contains("gpu"), "{err}");
        assert_eq!(TrainConfig::parse("").unwrap().learner.device, LearnerDevice::Cpu, "the library default");
        for name in ["cpu.toml", "paper.toml"] {
            let c = shipped(name);
            assert_eq!(c.learner.device, LearnerDevice::Auto, "{name}");
            assert!(c.to_toml().contains("device = \"auto\""), "{name}: kept as written, resolved per machine");
        }
    }

    #[test]
    fn new_mdp_and_learner_keys_are_checked() {
        for (text, key) in [
            ("[mdp]\ndecision_steps = 0\n", "mdp.decision_steps"),
            ("[mdp]\nn_step = 200\n", "mdp.n_step"),
            ("[mdp]\ngridlock_after_s = -1.0\n", "mdp.gridlock_after_s"),
            ("[mdp]\ngridlock_reward = 5.0\n", "mdp.gridlock_reward"),
            ("[learner]\ntarget_tau = 1.5\n", "learner.target_tau"),
            ("[demos]\nbatch_fraction = 2.0\n", "demos.batch_fraction"),
            ("[observation.graph]\nmax_nodes = 80\n", "observation: graph.max_nodes"),
            ("[observation.graph]\nradius_m = -1.0\n", "observation: graph.radius_m"),
            ("[observation.bev]\nresolution_m = 0.0\n", "observation: bev.resolution_m"),
            ("[network]\ngraph_radius_m = 100.0\n", "graph_radius_m"),
            ("[run]\ndensity = { from = 2.0, to = 1.0 }\n", "run.density"),
            ("[run]\ndensity = { from = 0.5, to = 9.0 }\n", "run.density"),
            ("[run]\ndensity = { from = 0.5 }\n", "missing field `to`"),
        ] {
            let err = TrainConfig::parse(text).unwrap_err().0;
            assert!(err.contains(key), "{text}: {err}");
        }
        let old = shipped("cpu-610min.toml");
        assert_eq!(
            old.observation.graph,
            crate::obs::GraphConfig { max_nodes: 48, radius_m: Some(100.0), ..Default::default() }
        );
        assert_eq!(old.observation.bev_shape(), [3, 100, 140]);
        assert_eq!(old.net().bev_spec, QNetConfig::cpu(Variant::DqGat).bev_spec, "the CPU net on the 0.5 m/px BEV");
        let cpu = shipped("cpu.toml");
        assert_eq!(cpu.observation.graph, old.observation.graph, "the 2-hour recipe keeps the graph's 100 m sight");
        assert_eq!(cpu.observation.bev_shape(), [3, 50, 70], "the same box at 1 m/px");
    }

    #[test]
    fn general_toml_is_the_two_hour_recipe_on_generated_junctions_with_map_features() {
        let (general, cpu) = (shipped("general.toml"), shipped("cpu.toml"));
        assert_eq!(general.observation.graph.features, crate::obs::GraphFeatures::Map);
        assert_eq!(general.net().nodes.features, 23, "the network takes the map's columns");
        assert_eq!(general.run.catalogs, [std::path::PathBuf::from("gen/train-16")]);
        assert!(general.run.scenarios.is_empty() && !general.run.allow_test_junctions);
        let levels = general.run.density.expect("general.toml draws a traffic level per episode");
        assert_eq!((levels.from, levels.to), (0.5, 2.3), "half regular to 1.3 times dense");
        let mut same = general.clone();
        same.run.catalogs.clear();
        same.run.density = None;
        same.observation.graph.features = crate::obs::GraphFeatures::Paper;
        assert_eq!(same.to_toml(), cpu.to_toml(), "everything else is the 2-hour recipe");
        assert_eq!(TrainConfig::parse(&general.to_toml()).unwrap().to_toml(), general.to_toml());
        // A pool not written yet is refused naming the command that writes it.
        let mut missing = general;
        missing.run.catalogs = vec!["gen/no-such-pool".into()];
        let err = crate::train::run::training_scenarios(&missing, Path::new("sumo-nets")).unwrap_err().to_string();
        assert!(err.contains("gen/no-such-pool does not exist") && err.contains("dqgat nets generate"), "{err}");
    }

    #[test]
    fn the_two_hour_recipes_batch_ratio_and_demo_settings_round_trip_through_the_resolved_config() {
        let cpu = shipped("cpu.toml");
        let (l, s, d) = (&cpu.learner, &cpu.schedule, &cpu.demos);
        assert_eq!((l.batch_size, s.updates, s.per_env_steps), (128, 300, 4000));
        assert_eq!(d.demonstrators, [Demonstrator::FsmTtc]);
        assert_eq!((d.episodes_per_actor * cpu.run.actors as u64, d.pretrain_steps), (7500, 3000), "50× the old 150");
        assert_eq!((d.batch_fraction, d.batch_fraction_end, d.decay_steps), (0.25, Some(0.05), 20000));
        assert!(cpu.run.wall_s <= 7200.0 && cpu.run.checkpoint_every_s <= 900.0, "2 hours, a checkpoint every 15 min");
        let resolved = TrainConfig::parse(&cpu.to_toml()).unwrap();
        assert_eq!(resolved, cpu, "what a run records is what it ran");
    }

    #[test]
    fn two_demonstrators_take_turns_and_the_demo_share_decays_after_the_pretraining() {
        let text = "[demos]\nepisodes_per_actor = 4\ndemonstrators = [\"fsm-ttc\", \"sumo\"]\n\
                    batch_fraction = 0.5\nbatch_fraction_end = 0.1\ndecay_steps = 1000\n\
                    [run]\ncheckpoint_every_s = 60.0\n[learner]\nbatch_size = 48\n[schedule]\nupdates = 600\n";
        let c = TrainConfig::parse(text).unwrap();
        let d = &c.demos;
        let turns: Vec<_> = (1..=4).map(|e| d.demonstrator(0, e).name()).collect();
        assert_eq!(turns, ["sumo", "fsm-ttc", "sumo", "fsm-ttc"]);
        assert_eq!(d.demonstrator(1, 1), Demonstrator::FsmTtc, "actors start at different turns");
        assert_eq!(d.batch_fraction_after(0), 0.5);
        assert!((d.batch_fraction_after(500) - 0.3).abs() < 1e-12);
        assert_eq!(d.batch_fraction_after(1000), 0.1);
        assert_eq!(d.batch_fraction_after(5000), 0.1, "stays at the end value");
        let constant = TrainConfig::parse("[demos]\nbatch_fraction = 0.25\n").unwrap().demos;
        assert_eq!(constant.batch_fraction_after(10_000), 0.25, "no end value: no decay");
        assert_eq!(constant.demonstrators, [Demonstrator::FsmTtc], "FSM-TTC alone by default");
        // The batch, ratio and demonstration settings survive the resolved config (train.json's TOML).
        let again = TrainConfig::parse(&c.to_toml()).unwrap();
        assert_eq!(again, c);
        assert_eq!((again.learner.batch_size, again.schedule.updates, again.run.checkpoint_every_s), (48, 600, 60.0));
        for (text, message) in [
            ("[demos]\nbatch_fraction_end = 1.5\n", "key `demos.batch_fraction_end`: must be in [0, 1], got 1.5"),
            ("[demos]\ndemonstrators = []\n", "key `demos.demonstrators`: needs at least one of \"fsm-ttc\", \"sumo\""),
            (
                "[run]\ncheckpoint_every_s = -5.0\n",
                "key `run.checkpoint_every_s`: must be ≥ 0 (0: none by time), got -5",
            ),
        ] {
            assert_eq!(TrainConfig::parse(text).unwrap_err().0, message, "{text}");
        }
        let err = TrainConfig::parse("[demos]\ndemonstrators = [\"idm\"]\n").unwrap_err().0;
        assert!(err.contains("idm") && err.contains("fsm-ttc"), "{err}");
    }

    /// What broke: `learner.gamma = 1.5` or `batch_size = 0` passed the config check and failed
    /// later in the learner with a Debug dump of the whole section.
    #[test]
    fn out_of_range_values_are_one_line_naming_the_key_and_its_range() {
        for (text, message) in [
            ("[learner]\ngamma = 1.5\n", "key `learner.gamma`: must be in [0, 1], got 1.5"),
            ("[learner]\nbatch_size = 0\n", "key `learner.batch_size`: must be ≥ 1, got 0"),
            ("[learner]\nlearning_rate = -1e-4\n", "key `learner.learning_rate`: must be > 0, got -0.0001"),
            ("[learner]\ntarget_sync_every = 0\n", "key `learner.target_sync_every`: must be ≥ 1, got 0"),
            (
                "[learner]\nmax_grad_norm = 0.0\n",
                "key `learner.max_grad_norm`: must be > 0 (or \"off\": no clipping), got 0",
            ),
            ("[learner.adam]\nbeta2 = 1.0\n", "key `learner.adam.beta2`: must be in [0, 1), got 1"),
            ("[replay]\ncapacity = 0\n", "key `replay.capacity`: must be ≥ 1, got 0"),
            ("[replay]\nalpha = nan\n", "key `replay.alpha`: must be in [0, 1], got NaN"),
            ("[replay]\nepsilon = 0.0\n", "key `replay.epsilon`: must be > 0, got 0"),
            ("[run]\nkeep_checkpoints = 0\n", "key `run.keep_checkpoints`: must be ≥ 1, got 0"),
            ("[run]\nwall_s = -1.0\n", "key `run.wall_s`: must be ≥ 0 (0: no limit), got -1"),
            ("[schedule]\npublish_every = 0\n", "key `schedule.publish_every`: must be ≥ 1, got 0"),
            ("[demos]\nmargin = -0.5\n", "key `demos.margin`: must be ≥ 0, got -0.5"),
            ("[explore]\nepsilon_end = 2.0\n", "key `explore.epsilon_end`: must be in [0, 1], got 2"),
            ("[reward]\ncollision = inf\n", "key `reward.collision`: must be a finite number, got inf"),
        ] {
            let err = TrainConfig::parse(text).unwrap_err().0;
            assert_eq!(err, message, "{text}");
        }
        let err = TrainConfig::parse("[learner]\nbatch_size = 20000\n").unwrap_err().0;
        assert_eq!(err, "key `schedule.warmup`: must be at least learner.batch_size (20000), got 10000");
        // The learner refuses the same values by key when built without a config file.
        let cfg = D3qnConfig { gamma: 1.5, ..D3qnConfig::default() };
        assert_eq!(cfg.check().unwrap_err().to_string(), "`gamma` must be in [0, 1], got 1.5");
    }

    #[test]
    fn bad_config_key_is_an_error_naming_it() {
        let err = TrainConfig::parse("[run]\nactorz = 3\n").unwrap_err().0;
        assert!(err.contains("actorz") && !err.contains('\n'), "{err}");
        let err = TrainConfig::parse("[learner]\nbatch_size = \"big\"\n").unwrap_err().0;
        assert!(err.contains("batch_size"), "{err}");
        let err = TrainConfig::parse("[run]\nactors = 0\n").unwrap_err().0;
        assert!(err.contains("run.actors"), "{err}");
    }

    #[test]
    fn learner_bf16_is_true_false_or_auto_which_follows_the_cpu() {
        let parse = |v: &str| TrainConfig::parse(&format!("[learner]\nbf16 = {v}\n")).map(|c| c.learner.bf16);
        assert!(parse("true").unwrap());
        assert!(!parse("false").unwrap());
        assert_eq!(parse("\"auto\"").unwrap(), crate::agent::precision::Precision::bf16_is_native());
        let err = parse("\"fast\"").unwrap_err().0;
        assert!(err.contains("bf16") && err.contains("auto") && err.contains("fast"), "{err}");
        // The resolved config records what "auto" became, so a resume runs the same arithmetic.
        let auto = TrainConfig::parse("[learner]\nbf16 = \"auto\"\n").unwrap();
        assert!(auto.to_toml().contains(&format!("bf16 = {}", auto.learner.bf16)));
        let cpu = shipped("cpu.toml");
        assert_eq!(cpu.learner.bf16, crate::agent::precision::Precision::bf16_is_native(), "cpu.toml says auto");
    }

    #[test]
    fn training_refuses_evaluation_seeds() {
        let err = TrainConfig::parse("[run]\nbase_seed = 1000000000\n").unwrap_err().0;
        assert!(err.contains("run.base_seed") && err.contains("evaluation"), "{err}");
        // Actor 5's traffic seeds would reach into the evaluation range.
        let err = TrainConfig::parse("[run]\nbase_seed = 960000000\n").unwrap_err().0;
        assert!(err.contains("overlap"), "{err}");
    }

    /// What broke: `max_grad_norm` is optional, but TOML has no null and a missing key means 10,
    /// so no config could turn clipping off.
    #[test]
    fn max_grad_norm_off_turns_clipping_off_and_survives_the_resolved_config() {
        let cfg = TrainConfig::parse("[learner]\nmax_grad_norm = \"off\"\n").unwrap();
        assert_eq!(cfg.learner.max_grad_norm, None);
        assert_eq!(TrainConfig::parse(&cfg.to_toml()).unwrap().learner.max_grad_norm, None);
        let clipped = TrainConfig::parse("[learner]\nmax_grad_norm = 5.0\n").unwrap();
        assert_eq!(TrainConfig::parse(&clipped.to_toml()).unwrap().learner.max_grad_norm, Some(5.0));
        assert_eq!(TrainConfig::parse("").unwrap().learner.max_grad_norm, Some(10.0));
        let err = TrainConfig::parse("[learner]\nmax_grad_norm = \"none\"\n").unwrap_err().0;
        assert!(err.contains("max_grad_norm") && err.contains("\"off\"") && !err.contains('\n'), "{err}");
    }

    #[test]
    fn resolved_config_round_trips() {
        let mut c = TrainConfig::default();
        c.network.size = NetSize::Cpu;
        c.observation = crate::obs::ObservationSpec::cpu();
        c.run.scenarios = vec!["int-cross".into()];
        assert_eq!(TrainConfig::parse(&c.to_toml()).unwrap(), c);
    }

    #[test]
    fn options_give_the_network_one_action_per_model_and_refuse_demonstrations() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/h-reil.toml");
        let h = TrainConfig::load(&path).unwrap();
        let options = h.options.as_ref().expect("h-reil.toml has [options]");
        assert_eq!(options.models, ["models/il-conser", "models/il-aggr"]);
        assert_eq!(h.net().actions, 2, "one Q-value per option");
        assert_eq!(h.network.build(&h.observation).unwrap().actions, 5, "the preset still has 5 speeds");
        // The resolved config keeps the options as written (a shipped model runs on any checkout).
        assert_eq!(TrainConfig::parse(&h.to_toml()).unwrap(), h);
        let demos = format!("{}\n[demos]\nepisodes_per_actor = 5\n", std::fs::read_to_string(&path).unwrap());
        let err = TrainConfig::parse(&demos).unwrap_err().0;
        assert!(err.starts_with("key `demos.episodes_per_actor`: must be 0 with [options]"), "{err}");
        let one = TrainConfig::parse("[options]\nmodels = [\"models/il-aggr\"]\n").unwrap_err().0;
        assert!(one.contains("options.models") && one.contains("2 to 8"), "{one}");
        let typo = TrainConfig::parse("[options]\nmodel = [\"a\", \"b\"]\n").unwrap_err().0;
        assert!(typo.contains("model"), "{typo}");
        assert!(
            TrainConfig::parse("").unwrap().options.is_none()
                && !TrainConfig::default().to_toml().contains("[options]")
        );
    }

    #[test]
    fn set_overrides_any_key_in_toml_syntax_and_a_bad_one_names_itself() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/cpu.toml");
        let set =
            |items: &[&str]| TrainConfig::load_with(&path, &items.iter().map(|s| s.to_string()).collect::<Vec<_>>());
        let c = set(&["network.variant=gcn-distance", "run.wall_s=600", "learner.gamma = 0.95"]).unwrap();
        assert_eq!((c.network.variant, c.run.wall_s, c.learner.gamma), (Variant::GcnDistance, 600.0, 0.95));
        let dense = set(&[
            "network.variant=dense-bev",
            r#"observation.bev.channels=["drivable-marked", "route", "others", "others-speed-x", "others-speed-y"]"#,
        ])
        .unwrap();
        assert_eq!(dense.net().bev_spec.channel_count(), 5);
        assert_eq!(dense.net().bev_spec.signed_planes(), 0b11000, "two velocity planes, stored byte-wise");
        assert_eq!(set(&[]).unwrap(), TrainConfig::load(&path).unwrap());
        for (items, says) in [
            (&["run.actorz=3"][..], "actorz"),
            (&["run.actors"][..], "--set run.actors: expected section.key=value"),
            (&["run..actors=2"][..], "expected section.key=value"),
            (&["run.actors.n=2"][..], "`actors` is a value, not a section"),
            (&["learner.gamma=1.5"][..], "learner.gamma"),
        ] {
            let err = set(items).unwrap_err().0;
            assert!(err.contains(says) && !err.contains('\n'), "{items:?}: {err}");
        }
    }
}
