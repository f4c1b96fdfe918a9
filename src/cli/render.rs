//! `dqgat render`: run one episode with any policy driving the ego (SUMO's own driver by default)
//! and write every step's observation — the BEV as PNG (road grey, route blue, other vehicles
//! white, the ego red), the vehicle graph as JSON — a per-step trace (action, speed, reward, and
//! what the policy says about its choice) and a contact sheet of the run.

use anyhow::{bail, Context, Result};
use dqgat::env::AnyEnv;
use dqgat::obs::{static_map, Bev, BevConfig, BevRenderer, Layer, Observation};
use dqgat::policy::PolicySpec;
use dqgat::scenario::Density;
use image::{imageops, RgbImage};
use serde::Serialize;
use std::path::{Path, PathBuf};

pub struct RenderArgs {
    pub scenario: String,
    pub density: Density,
    pub seed: u64,
    pub steps: usize,
    pub out: PathBuf,
    pub catalog: Option<PathBuf>,
    pub policy: String,
    pub model: Option<PathBuf>,
    pub backend: dqgat::sim::Backend,
}

#[derive(Serialize)]
struct GraphFile<'a> {
    time: f64,
    ids: &'a [String],
    features: Vec<&'static str>,
    raw: &'a [Vec<f64>],
    normalised: Vec<Vec<f32>>,
    mask: Vec<f32>,
}

/// Frames on the contact sheet, at most.
const SHEET_FRAMES: usize = 16;

pub fn render(a: RenderArgs) -> Result<()> {
    if a.steps == 0 {
        bail!("--steps must be at least 1");
    }
    let cat = super::scenarios::catalog(a.catalog.clone())?;
    let s = cat.get(&a.scenario)?;
    let spec = PolicySpec::parse(&a.policy, a.model.clone(), dqgat::env::FsmTtcConfig::default())?;
    a.backend.check().map_err(anyhow::Error::msg)?;
    let config = dqgat::env::EnvConfig { backend: a.backend, ..spec.env_config()? };
    let mut policy = spec.build(&config)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let ego_only = ego_renderer(s, &config.observation.bev);
    let mut env = AnyEnv::new(config);
    env.set_driver(policy.driver());
    let rt = super::runtime()?;
    let (frames, trace, outcome) = rt.block_on(async {
        let mut obs = env.reset(s, Some(a.density), a.seed).await?;
        policy.reset(s, a.seed);
        let mut frames = Vec::new();
        let mut trace = String::from("step,time_s,action,target_kmh,speed_kmh,reward,policy\n");
        let mut outcome = None;
        for step in 0..a.steps {
            frames.push(write_frame(&a.out, step, &obs, &ego_only)?);
            let action = policy.act(&obs)?;
            let r = env.step(action).await?;
            let target = env.config().actions_kmh[action];
            let speed = r.observation.scene.ego.speed * 3.6;
            trace += &dqgat::csv_line::line([
                step.to_string(),
                format!("{:.1}", env.elapsed()),
                action.to_string(),
                target.to_string(),
                format!("{speed:.2}"),
                format!("{:.4}", r.reward),
                policy.explain(),
            ]);
            obs = r.observation;
            if let Some(o) = r.outcome {
                outcome = Some(o);
                break;
            }
        }
        env.close().await?;
        anyhow::Ok((frames, trace, outcome))
    })?;
    super::write_atomically(&a.out.join("trace.csv"), &trace)?;
    let sheet = a.out.join("contact_sheet.png");
    save_png(&contact_sheet(&frames), &sheet)?;
    let ended = outcome.map_or("still running at --steps".to_string(), |o| format!("{o:?}"));
    println!(
        "{} frames of {} ({} traffic, seed {}, policy {}) in {}: {ended}; trace.csv, contact sheet {}",
        frames.len(),
        s.display,
        a.density,
        a.seed,
        policy.name(),
        a.out.display(),
        sheet.display()
    );
    Ok(())
}

/// A renderer of the ego alone over `bev`'s region (the coloured frames paint it red).
pub fn ego_renderer(s: &dqgat::scenario::Scenario, bev: &BevConfig) -> BevRenderer {
    let ego_layer = BevConfig { channels: vec![Layer::Ego], ..bev.clone() };
    BevRenderer::new(ego_layer.clone(), static_map(s, &ego_layer))
}

/// The step's BEV as PNG and its graph as JSON; returns the coloured frame.
fn write_frame(out: &Path, step: usize, obs: &Observation, ego_only: &BevRenderer) -> Result<RgbImage> {
    let rgb = colour(&obs.bev, &ego_only.render(&obs.scene));
    save_png(&rgb, &out.join(format!("bev_{step:05}.png")))?;
    let g = &obs.graph;
    let names = g.features.names();
    let json = GraphFile {
        time: obs.scene.time,
        ids: &g.ids,
        features: names,
        raw: &g.raw,
        normalised: g.normalised(),
        mask: g.mask(),
    };
    super::write_atomically(&out.join(format!("graph_{step:05}.json")), &serde_json::to_string(&json)?)?;
    Ok(rgb)
}

/// Channels to colours: road grey, route blue (dark blue over markings), vehicles white, the ego
/// red; black elsewhere (off-road and lane markings).
pub fn colour(bev: &Bev, ego: &Bev) -> RgbImage {
    let (h, w) = (bev.height, bev.width);
    RgbImage::from_fn(w as u32, h as u32, |c, r| {
        let (r, c) = (r as usize, c as usize);
        let px = if ego.at(0, r, c) != 0 {
            [230, 40, 40]
        } else if bev.channels > 2 && bev.at(2, r, c) != 0 {
            [245, 245, 245]
        } else if bev.channels > 1 && bev.at(1, r, c) != 0 {
            // The route over a marking (carved out of the road channel) shows darker.
            if bev.at(0, r, c) != 0 {
                [60, 110, 220]
            } else {
                [25, 45, 110]
            }
        } else if bev.at(0, r, c) != 0 {
            [95, 95, 100]
        } else {
            [0, 0, 0]
        };
        image::Rgb(px)
    })
}

/// Up to [`SHEET_FRAMES`] evenly spaced frames at half size, four to a row.
pub fn contact_sheet(frames: &[RgbImage]) -> RgbImage {
    let n = frames.len().min(SHEET_FRAMES);
    let picks: Vec<&RgbImage> = (0..n).map(|i| &frames[i * frames.len() / n]).collect();
    let (fw, fh) = (frames[0].width() / 2, frames[0].height() / 2);
    let cols = n.min(4) as u32;
    let rows = (n as u32).div_ceil(cols);
    let mut sheet = RgbImage::from_pixel(cols * (fw + 4), rows * (fh + 4), image::Rgb([255, 255, 255]));
    for (i, f) in picks.iter().enumerate() {
        let small = imageops::resize(*f, fw, fh, imageops::FilterType::Triangle);
        let (x, y) = ((i as u32 % cols) * (fw + 4) + 2, (i as u32 / cols) * (fh + 4) + 2);
        imageops::replace(&mut sheet, &small, x as i64, y as i64);
    }
    sheet
}

/// PNG written atomically ([`dqgat::atomic`]).
pub fn save_png(img: &RgbImage, path: &Path) -> Result<()> {
    dqgat::atomic::write_via(path, |tmp| img.save(tmp)).map_err(|e| match e {
        dqgat::atomic::ViaError::Fill(e) => anyhow::anyhow!("cannot write {}: {e}", path.display()),
        dqgat::atomic::ViaError::Io(e) => anyhow::anyhow!("cannot move {} into place: {e}", path.display()),
    })
}
