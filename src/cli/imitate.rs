//! `dqgat imitate`: config + flags → a validated [`ImitationPlan`] → demonstrations, behaviour
//! cloning, a model folder that `dqgat eval --policy dqgat --model DIR` drives.

use anyhow::Result;
use dqgat::train::imitate::{self, ImitationPlan};
use dqgat::train::TrainConfig;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct ImitateArgs {
    /// Imitation config: a training config with an [imitation] section (configs/il-conser.toml,
    /// configs/il-aggr.toml).
    #[arg(long)]
    pub config: PathBuf,
    /// Output (model) folder (default: runs/<config name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long, help = super::CATALOG_HELP)]
    pub catalog: Option<PathBuf>,
    /// Override the config's env.backend: traci or libsumo.
    #[arg(long, value_enum)]
    pub backend: Option<dqgat::sim::Backend>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

pub fn imitate(a: ImitateArgs) -> Result<()> {
    let mut cfg = TrainConfig::load(&a.config)?;
    if let Some(b) = a.backend {
        cfg.env.backend = b;
    }
    cfg.env.backend.check().map_err(anyhow::Error::msg)?;
    let out = a.out.clone().unwrap_or_else(|| {
        let stem = a.config.file_stem().map_or("imitation".into(), |s| s.to_string_lossy().into_owned());
        PathBuf::from("runs").join(stem)
    });
    let catalog = super::scenarios::catalog(a.catalog.clone())?;
    let mut plan = ImitationPlan::new(cfg, out, &catalog.dir)?;
    plan.progress = !a.quiet;
    let (cfg, il) = (&plan.cfg, plan.cfg.imitation.as_ref().expect("checked by the plan"));
    let d = &il.demonstrator;
    eprintln!(
        "dqgat imitate: {} {} net, demonstrator FSM-TTC (cruise {} km/h, gap {} s), {} × {} episodes on {}, {} -> {}",
        cfg.network.variant.name(),
        if cfg.network.size == dqgat::train::config::NetSize::Cpu { "cpu-sized" } else { "paper-sized" },
        d.cruise_kmh,
        d.accept_gap_s,
        cfg.run.actors,
        il.episodes_per_actor,
        plan.scenarios.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", "),
        dqgat::traci::describe_sumo()?,
        plan.out.display(),
    );
    let s = imitate::imitate(&plan)?;
    let pct = |n: u64, of: u64| 100.0 * n as f64 / of.max(1) as f64;
    let t = &s.train;
    println!(
        "demonstrations: {} episodes ({:.1} % success, {} collisions, {} timeouts, {} unstarted), {} decisions, {} held out, in {:.0} s",
        t.episodes + s.validation.episodes,
        pct(t.successes + s.validation.successes, t.episodes + s.validation.episodes),
        t.collisions + s.validation.collisions,
        t.timeouts + s.validation.timeouts,
        t.unstarted + s.validation.unstarted,
        t.samples + s.validation.samples,
        s.validation.samples,
        s.collect_s
    );
    let held_out = s.validation_fit.map_or("no held-out episodes".into(), |v| {
        format!("held-out loss {:.3}, agreement {:.1} %", v.loss, 100.0 * v.accuracy)
    });
    println!(
        "{} gradient steps in {:.0} s: training loss {:.3}, agreement {:.1} %; {held_out}",
        s.steps,
        s.train_s,
        s.train_fit.loss,
        100.0 * s.train_fit.accuracy
    );
    println!("model in {}: dqgat eval --policy dqgat --model {}", plan.out.display(), plan.out.display());
    Ok(())
}
