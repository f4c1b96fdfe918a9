//! `dqgat render`: run a scenario with SUMO driving the ego and write every step's observation —
//! the BEV as PNG (road grey, route blue, other vehicles white, the ego red), the vehicle graph as
//! JSON — and a contact sheet of the run.

use anyhow::{bail, Context, Result};
use dqgat::obs::{Bev, BevConfig, BevRenderer, GraphConfig, Layer, Observer, Scene};
use dqgat::scenario::{Density, EpisodeFiles, SumoOptions, TrafficDraw, EGO_ID};
use dqgat::traci::{vehicle, Client, SumoConfig};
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
}

#[derive(Serialize)]
struct GraphFile<'a> {
    time: f64,
    ids: &'a [String],
    features: [&'a str; 10],
    raw: &'a [[f64; 10]],
    normalised: Vec<[f32; 10]>,
    mask: Vec<f32>,
}

/// Frames on the contact sheet, at most.
const SHEET_FRAMES: usize = 16;

pub fn render(a: RenderArgs) -> Result<()> {
    if a.steps == 0 {
        bail!("--steps must be at least 1");
    }
    let cat = super::scenarios::catalog(a.catalog)?;
    let s = cat.get(&a.scenario)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let mut observer = Observer::new(s, BevConfig::default(), GraphConfig::default());
    let ego_only =
        BevRenderer::new(BevConfig { channels: vec![Layer::Ego], ..BevConfig::default() }, observer.bev.map().clone());
    let horizon_s = s.warmup_s + a.steps as f64 * 0.1 + 10.0;
    let files = EpisodeFiles::write(s, Some(TrafficDraw { density: a.density, seed: a.seed, horizon_s }))?;
    let rt = super::runtime()?;
    let frames = rt.block_on(async {
        let mut client = Client::start(&SumoConfig::new(s.sumo_args(&files, a.seed, &SumoOptions::default()))).await?;
        client.step_to(s.warmup_s).await?;
        let Some(waited) = s.insert_ego(&mut client, 600).await? else {
            bail!("SUMO could not insert the ego in {} within 60 s (seed {})", s.name, a.seed);
        };
        client.exec(observer.subscription(EGO_ID)).await?;
        let mut frames = Vec::new();
        for step in 0..a.steps {
            let subs = client.step().await?;
            let time = s.warmup_s + (waited + step + 1) as f64 * 0.1;
            let Some(scene) = Scene::from_context(time, EGO_ID, &subs) else { break };
            let ego = ego_only.render(&scene);
            let obs = observer.observe(scene);
            let png = a.out.join(format!("bev_{step:05}.png"));
            let rgb = colour(&obs.bev, &ego);
            save_png(&rgb, &png)?;
            let g = &obs.graph;
            let names = ["x", "y", "d", "psi", "vx", "vy", "ax", "ay", "w", "l"];
            let json = GraphFile {
                time,
                ids: &g.ids,
                features: names,
                raw: &g.raw,
                normalised: g.normalised(),
                mask: g.mask(),
            };
            super::write_atomically(&a.out.join(format!("graph_{step:05}.json")), &serde_json::to_string(&json)?)?;
            frames.push(rgb);
            // The episode would end at the goal (and the static map ends a little after it).
            let edge = client.exec(vehicle::road_id(EGO_ID)).await?;
            if s.ego.reached_goal(&edge, client.exec(vehicle::lane_position(EGO_ID)).await?) {
                break;
            }
        }
        client.close().await?;
        anyhow::Ok(frames)
    })?;
    if frames.is_empty() {
        bail!("the ego never appeared in {} (seed {}): nothing rendered", s.name, a.seed);
    }
    let sheet = a.out.join("contact_sheet.png");
    save_png(&contact_sheet(&frames), &sheet)?;
    println!(
        "{} frames of {} ({} traffic, seed {}) in {}; contact sheet {}",
        frames.len(),
        s.display,
        a.density,
        a.seed,
        a.out.display(),
        sheet.display()
    );
    Ok(())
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
fn contact_sheet(frames: &[RgbImage]) -> RgbImage {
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

/// PNG written to a temporary file and renamed into place.
fn save_png(img: &RgbImage, path: &Path) -> Result<()> {
    let tmp = path.with_extension("tmp.png");
    img.save(&tmp).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot move {} into place", path.display()))
}
