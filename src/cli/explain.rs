//! `dqgat explain`: drive one episode with a trained model, as `dqgat eval` and `render` do, and
//! show at every decision why it chose what it chose (paper Fig. 10): the ego's attention to
//! each neighbour in both GAT layers as lines on the BEV (heads averaged on the main panel, one
//! thumbnail per layer and head below it) and the saliency |∂ max_a Q / ∂BEV| as a heat overlay.
//! Writes a PNG per decision, a contact sheet and `explanation.json` (Q-values, actions, weights,
//! each node's features and role), and prints where the ego's attention went by role
//! ([`super::explain_roles`]: its leader, its path, the foes it yields to, …).

use super::explain_roles::{self, AttentionByRole, Role, RoleReader};
use super::render::{colour, contact_sheet, ego_renderer, save_png};
use anyhow::{bail, Context, Result};
use dqgat::agent::explain::{explain, Explanation, GraphWeights};
use dqgat::agent::nets::NetInput;
use dqgat::agent::policy::QPolicy;
use dqgat::env::AnyEnv;
use dqgat::obs::{BevConfig, Observation};
use dqgat::policy::PolicySpec;
use dqgat::scenario::Density;
use image::{imageops, RgbImage};
use plotters::prelude::*;
use serde::Serialize;
use std::path::PathBuf;

pub struct ExplainArgs {
    pub model: Option<PathBuf>,
    pub scenario: String,
    pub density: Density,
    pub seed: u64,
    pub steps: usize,
    pub out: PathBuf,
    pub catalog: Option<PathBuf>,
    pub backend: dqgat::sim::Backend,
}

/// A neighbour as the JSON lists it: its slot in the graph and where it is.
#[derive(Serialize)]
struct NodeInfo {
    slot: usize,
    id: String,
    /// Ego frame: x forward, y left, m.
    x_m: f64,
    y_m: f64,
    speed_kmh: f64,
    /// Who it is to the ego (from the map features, whatever the model sees).
    role: Role,
    /// Every column of its graph row by name, as measured (m, s, m/s, rad) before the network's
    /// normalisation; the map-relative ones too when the model has them (docs/OBSERVATIONS.md).
    features: std::collections::BTreeMap<&'static str, f64>,
}

#[derive(Serialize)]
struct Decision {
    step: usize,
    time_s: f64,
    /// The network's greedy action (what `dqgat eval` and `render` take in this state): a target
    /// speed's index, or for an H-REIL model the option, which then chose `target_kmh`.
    action: usize,
    target_kmh: f64,
    /// The policy's Q(s, ·) (its fused inference network).
    q: Vec<f32>,
    /// Q(s, ·) of the explained fp32 pass (equal up to float rounding).
    q_explained: Vec<f32>,
    nodes: Vec<NodeInfo>,
    /// Per slot (padded slots 0): α per layer and head for DQ-GAT, the adjacency row for a GCN.
    graph: Option<GraphWeights>,
    saliency_max: f32,
    image: String,
}

#[derive(Serialize)]
struct ExplanationFile {
    model: String,
    scenario: String,
    traffic: String,
    seed: u64,
    decision_steps: u32,
    actions_kmh: Vec<f64>,
    outcome: String,
    /// Per GAT layer and role: the ego's mean attention on those nodes, their mean count, and in how
    /// many decisions there was one (none for a GCN or DenseBEV).
    attention_by_role: Option<AttentionByRole>,
    decisions: Vec<Decision>,
}

/// Colours of the layers' lines: layer 1 cyan, layer 2 orange (a GCN's one row orange).
const LAYER_COLOURS: [RGBColor; 2] = [RGBColor(60, 210, 230), RGBColor(255, 150, 30)];

pub fn explain_episode(a: ExplainArgs) -> Result<()> {
    if a.steps == 0 {
        bail!("--steps must be at least 1");
    }
    dqgat::plot::ensure_font()?;
    let cat = super::scenarios::catalog(a.catalog.clone())?;
    let s = cat.get(&a.scenario)?;
    let model = a.model.as_deref().map(super::model_folder);
    let spec = PolicySpec::parse("dqgat", model, dqgat::env::FsmTtcConfig::default())?;
    let PolicySpec::Dqgat { model, .. } = &spec else { unreachable!("parsed as dqgat") };
    a.backend.check().map_err(anyhow::Error::msg)?;
    let config = dqgat::env::EnvConfig { backend: a.backend, ..spec.env_config()? };
    let policy = QPolicy::load(model)?;
    // An H-REIL model's network chooses an option, which then chooses the target speed.
    let options = option_policies(model)?;
    let choices = if options.is_empty() { config.actions_kmh.len() } else { options.len() };
    policy.check_env(&config.observation, choices)?;
    let (_vars, net) = dqgat::agent::checkpoint::load_network(model, tch::Device::Cpu)?;
    let every = dqgat::policy::model_decision_steps(model)? as usize;
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let ego_only = ego_renderer(s, &config.observation.bev);
    let bev_cfg = config.observation.bev.clone();
    let actions_kmh = config.actions_kmh.clone();
    let mut env = AnyEnv::new(config);
    let mut roles = RoleReader::new(s);
    let rt = super::runtime()?;
    let (decisions, frames, outcome) = rt.block_on(async {
        let mut obs = env.reset(s, Some(a.density), a.seed).await?;
        let (mut decisions, mut frames, mut outcome, mut action) = (Vec::new(), Vec::new(), None, 0);
        for step in 0..a.steps {
            if step % every == 0 {
                let (greedy, q) = policy.decide(&obs)?;
                action = match options.get(greedy) {
                    Some(option) => option.try_act(&obs)?,
                    None => greedy,
                };
                let e = explain(&net, &NetInput::from_env(&[&obs], net.config())?)?;
                let image = format!("explain_{step:05}.png");
                let frame = draw_decision(&obs, &e, &bev_cfg, &ego_only, env.elapsed(), actions_kmh[action], &q)?;
                save_png(&frame, &a.out.join(&image))?;
                frames.push(frame);
                let node_roles = roles.roles(&obs);
                let d = decision(step, env.elapsed(), greedy, actions_kmh[action], q, e, &obs, &node_roles, image);
                decisions.push(d);
            }
            let r = env.step(action).await?;
            obs = r.observation;
            if let Some(o) = r.outcome {
                outcome = Some(o);
                break;
            }
        }
        env.close().await?;
        anyhow::Ok((decisions, frames, outcome))
    })?;
    let ended = outcome.map_or("still running at --steps".to_string(), |o| format!("{o:?}"));
    let by_role: Vec<(Vec<Role>, Option<&GraphWeights>)> =
        decisions.iter().map(|d| (d.nodes.iter().map(|n| n.role).collect(), d.graph.as_ref())).collect();
    let attention_by_role = explain_roles::summarise(&by_role);
    let file = ExplanationFile {
        model: model.display().to_string(),
        scenario: s.name.clone(),
        traffic: a.density.to_string(),
        seed: a.seed,
        decision_steps: every as u32,
        actions_kmh,
        outcome: ended.clone(),
        attention_by_role,
        decisions,
    };
    super::write_atomically(&a.out.join("explanation.json"), &serde_json::to_string_pretty(&file)?)?;
    let sheet = a.out.join("contact_sheet.png");
    save_png(&contact_sheet(&frames), &sheet)?;
    println!(
        "{} decisions of {} ({} traffic, seed {}, model {}) in {}: {ended}; explanation.json, contact sheet {}",
        frames.len(),
        s.display,
        a.density,
        a.seed,
        model.display(),
        a.out.display(),
        sheet.display()
    );
    if let Some(summary) = &file.attention_by_role {
        println!("{}", explain_roles::describe(summary, file.decisions.len()));
    }
    Ok(())
}

/// The low-level models of an H-REIL model (`[options]` in its config), loaded; none otherwise.
fn option_policies(model: &std::path::Path) -> Result<Vec<QPolicy>> {
    let config = dqgat::policy::model_training_config(model)?;
    let dirs = dqgat::policy::option_models(config.as_ref())?.unwrap_or_default();
    Ok(dirs.iter().map(|d| QPolicy::load(d)).collect::<Result<Vec<_>, _>>()?)
}

#[allow(clippy::too_many_arguments)]
fn decision(
    step: usize,
    time_s: f64,
    action: usize,
    target_kmh: f64,
    q: Vec<f32>,
    e: Explanation,
    obs: &Observation,
    roles: &[Role],
    image: String,
) -> Decision {
    let nodes = obs
        .graph
        .raw
        .iter()
        .zip(&obs.graph.ids)
        .enumerate()
        .map(|(slot, (f, id))| NodeInfo {
            slot,
            id: id.clone(),
            x_m: f[0],
            y_m: f[1],
            speed_kmh: f[4].hypot(f[5]) * 3.6,
            role: roles.get(slot).copied().unwrap_or(Role::Other),
            features: obs.graph.features.names().into_iter().zip(f.iter().copied()).collect(),
        })
        .collect();
    let saliency_max = e.saliency_max();
    Decision { step, time_s, action, target_kmh, q, q_explained: e.q, nodes, graph: e.graph, saliency_max, image }
}

/// Pixels per BEV pixel of the main panel: about 560 px wide whatever the BEV's resolution.
fn scale_for(width: usize) -> u32 {
    (560 / width.max(1)).max(1) as u32
}

/// The main panel (heads averaged, labels, saliency) over a strip of per-head thumbnails.
fn draw_decision(
    obs: &Observation,
    e: &Explanation,
    bev: &BevConfig,
    ego_only: &dqgat::obs::BevRenderer,
    time_s: f64,
    target_kmh: f64,
    q: &[f32],
) -> Result<RgbImage> {
    let base = colour(&obs.bev, &ego_only.render(&obs.scene));
    let k = scale_for(base.width() as usize);
    let big = imageops::resize(&base, base.width() * k, base.height() * k, imageops::FilterType::Nearest);
    let mut main = with_saliency(big, e);
    let means = e.graph.as_ref().map(GraphWeights::head_means).unwrap_or_default();
    let layers: Vec<(&[f32], RGBColor)> = means.iter().map(Vec::as_slice).zip(layer_colours(means.len())).collect();
    let q_text: Vec<String> = q.iter().map(|v| format!("{v:.2}")).collect();
    let title = format!("t {time_s:.1} s  chose {target_kmh:.0} km/h  Q [{}]", q_text.join(" "));
    draw_lines(&mut main, obs, bev, k as f64, &layers, Some(&title))?;
    let heads = per_head(e);
    if heads.is_empty() {
        return Ok(main);
    }
    let cols = heads[0].len() as u32;
    let thumb_w = main.width() / cols;
    let thumb_h = main.height() * thumb_w / main.width();
    let mut out =
        RgbImage::from_pixel(main.width(), main.height() + thumb_h * heads.len() as u32, image::Rgb([0, 0, 0]));
    imageops::replace(&mut out, &main, 0, 0);
    for (layer, row) in heads.iter().enumerate() {
        for (head, weights) in row.iter().enumerate() {
            let mut thumb = imageops::resize(&base, thumb_w, thumb_h, imageops::FilterType::Triangle);
            let colour = layer_colours(heads.len())[layer];
            let label = format!("layer {} head {}", layer + 1, head + 1);
            let scale = thumb_w as f64 / base.width() as f64;
            draw_lines(&mut thumb, obs, bev, scale, &[(weights.as_slice(), colour)], Some(&label))?;
            let (x, y) = (head as u32 * thumb_w, main.height() + layer as u32 * thumb_h);
            imageops::replace(&mut out, &thumb, x as i64, y as i64);
        }
    }
    Ok(out)
}

fn layer_colours(layers: usize) -> Vec<RGBColor> {
    if layers == 1 {
        vec![LAYER_COLOURS[1]]
    } else {
        LAYER_COLOURS.to_vec()
    }
}

/// `[layer][head][slot]`; a GCN has one "head" per layer, its adjacency.
fn per_head(e: &Explanation) -> Vec<Vec<Vec<f32>>> {
    match &e.graph {
        Some(GraphWeights::Gat { layer1, layer2 }) => vec![layer1.clone(), layer2.clone()],
        Some(GraphWeights::Gcn { .. }) | None => Vec::new(),
    }
}

/// The saliency as a yellow-red heat blended over the panel (√ of the share of its maximum, so
/// weak but non-zero evidence still shows).
fn with_saliency(mut img: RgbImage, e: &Explanation) -> RgbImage {
    let max = e.saliency_max();
    let [h, w] = e.saliency_shape;
    if max.is_nan() || max <= 0.0 || h == 0 || w == 0 {
        return img;
    }
    let (kx, ky) = (img.width() as usize / w, img.height() as usize / h);
    for (x, y, px) in img.enumerate_pixels_mut() {
        let (r, c) = ((y as usize / ky.max(1)).min(h - 1), (x as usize / kx.max(1)).min(w - 1));
        let s = (e.saliency[r * w + c] / max).sqrt();
        let alpha = 0.65 * s;
        let heat = [255.0, 255.0 * (1.0 - s), 0.0];
        for (ch, hv) in px.0.iter_mut().zip(heat) {
            *ch = (*ch as f32 * (1.0 - alpha) + hv * alpha).round() as u8;
        }
    }
    img
}

/// Lines from the ego to every real neighbour, width following each layer's weight, labelled on
/// the main panel (`title` given with labels) with the weights and the neighbour's speed. A
/// neighbour outside the BEV box (the graph reaches further) is drawn at the panel's edge, with
/// its distance.
fn draw_lines(
    img: &mut RgbImage,
    obs: &Observation,
    bev: &BevConfig,
    scale: f64,
    layers: &[(&[f32], RGBColor)],
    title: Option<&str>,
) -> Result<()> {
    let (w, h) = (img.width(), img.height());
    let labelled = layers.len() > 1 && title.is_some();
    let mut buf = std::mem::take(img).into_raw();
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let fail = |e: DrawingAreaErrorKind<_>| anyhow::anyhow!("cannot draw the explanation: {e:?}");
        let to_px = |p: [f64; 2]| {
            let [c, r] = bev.px(p);
            (c * scale, r * scale)
        };
        let ego = to_px([0.0, 0.0]);
        for (slot, f) in obs.graph.raw.iter().enumerate().skip(1) {
            let (end, outside) = clip(ego, to_px([f[0], f[1]]), w as f64, h as f64);
            for (weights, colour) in layers {
                let alpha = weights.get(slot).copied().unwrap_or(0.0) as f64;
                let width = (1.0 + 14.0 * alpha * scale / 4.0).round().max(1.0) as u32;
                let style = ShapeStyle { color: colour.to_rgba(), filled: false, stroke_width: width };
                let line = PathElement::new(vec![px(ego), px(end)], style);
                root.draw(&line).map_err(fail)?;
            }
            if labelled {
                let weights: Vec<String> =
                    layers.iter().map(|(wts, _)| format!("{:.2}", wts.get(slot).copied().unwrap_or(0.0))).collect();
                let mut text = format!("{} · {:.0} km/h", weights.join("/"), f[4].hypot(f[5]) * 3.6);
                if outside {
                    text.push_str(&format!(" · {:.0} m", f[0].hypot(f[1])));
                }
                let at = (end.0.clamp(2.0, w as f64 - 150.0), end.1.clamp(14.0, h as f64 - 14.0));
                let font = ("sans-serif", 13).into_font().color(&WHITE);
                root.draw(&Text::new(text, px(at), font)).map_err(fail)?;
            }
        }
        if let Some(title) = title {
            let size = if layers.len() > 1 || scale >= 2.0 { 15 } else { 11 };
            root.draw(&Text::new(title.to_string(), (4, 4), ("sans-serif", size).into_font().color(&WHITE)))
                .map_err(fail)?;
        }
        root.present().map_err(fail)?;
    }
    *img = RgbImage::from_raw(w, h, buf).context("the explanation image lost its size")?;
    Ok(())
}

fn px(p: (f64, f64)) -> (i32, i32) {
    (p.0.round() as i32, p.1.round() as i32)
}

/// The segment from `from` (inside the panel) towards `to`, cut at the panel's edge; whether it was cut.
fn clip(from: (f64, f64), to: (f64, f64), w: f64, h: f64) -> ((f64, f64), bool) {
    let (dx, dy) = (to.0 - from.0, to.1 - from.1);
    let mut t: f64 = 1.0;
    for (d, start, max) in [(dx, from.0, w - 1.0), (dy, from.1, h - 1.0)] {
        if d > 0.0 {
            t = t.min((max - start) / d);
        } else if d < 0.0 {
            t = t.min(-start / d);
        }
    }
    let t = t.clamp(0.0, 1.0);
    ((from.0 + t * dx, from.1 + t * dy), t < 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_to_a_neighbour_outside_the_panel_ends_at_its_edge() {
        let ((x, y), cut) = clip((50.0, 50.0), (250.0, 50.0), 100.0, 100.0);
        assert!(cut && (x - 99.0).abs() < 1e-9 && (y - 50.0).abs() < 1e-9);
        let ((x, y), cut) = clip((50.0, 50.0), (50.0, -50.0), 100.0, 100.0);
        assert!(cut && x == 50.0 && y.abs() < 1e-9);
        let (end, cut) = clip((50.0, 50.0), (60.0, 70.0), 100.0, 100.0);
        assert!(!cut && end == (60.0, 70.0));
    }

    #[test]
    fn the_main_panel_is_about_560_pixels_wide() {
        assert_eq!(scale_for(140), 4);
        assert_eq!(scale_for(280), 2);
        assert_eq!(scale_for(1000), 1);
    }
}
