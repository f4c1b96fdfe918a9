//! The environment's observations ([`crate::obs::Observation`]: a rasterised [`Bev`] and a
//! [`VehicleGraph`]) as the network's input tensors, and the observation settings a network needs
//! ([`bev_config_for`], [`graph_config_for`]) so that an environment can be configured from a
//! model. Acting ([`crate::agent::policy::QPolicy`]) and training both go through here.
//!
//! The contract between the two sides: [`BevSpec`] fixes the planes, rows, columns and metres per
//! pixel; the ego's place in the frame is the observation issue's (70 % of the rows ahead of it:
//! the paper's 35 m ahead, 15 m behind; centred across). Planes map to rasterizer layers as
//! `map` → `drivable-marked`, `route` → `route`, `vehicles` → `vehicles` (ego included),
//! `occupancy` → `others`, `velocity-x`/`velocity-y` → `others-speed-x`/`others-speed-y`.

use super::bev_spec::{BevChannel, BevSpec};
use super::{NetInput, QNetConfig};
use crate::agent::replay::HostInput;
use crate::agent::AgentError;
use crate::obs::bev::SPEED_SCALE_MPS;
use crate::obs::graph::FEATURES;
use crate::obs::{Bev, BevConfig, GraphConfig, Layer, VehicleGraph};
use tch::Tensor;

/// The rasterizer layer that draws a network plane; `None` where the rasterizer has none.
pub fn layer_for(channel: BevChannel) -> Option<Layer> {
    Some(match channel {
        BevChannel::Map => Layer::DrivableMarked,
        BevChannel::Route => Layer::Route,
        BevChannel::Vehicles => Layer::Vehicles,
        BevChannel::Occupancy => Layer::Others,
        BevChannel::VelocityX => Layer::OthersSpeedX,
        BevChannel::VelocityY => Layer::OthersSpeedY,
        BevChannel::HeadingCos | BevChannel::HeadingSin => return None,
    })
}

fn spec_label(spec: &BevSpec) -> String {
    format!("{}×{}×{} at {} m/px", spec.channel_count(), spec.height, spec.width, spec.metres_per_pixel)
}

/// The BEV the environment must render for `cfg`: `QNetConfig::paper` needs the default
/// 3 × 200 × 280 at 0.25 m/px, `QNetConfig::cpu` the same 50 m × 70 m region at 0.5 m/px.
pub fn bev_config_for(cfg: &QNetConfig) -> Result<BevConfig, AgentError> {
    let spec = &cfg.bev_spec;
    let mpp = spec.metres_per_pixel;
    if spec.height < 1 || spec.width < 1 || !(mpp.is_finite() && mpp > 0.0) {
        return Err(AgentError::Config(format!("the network's BEV spec is not renderable: {}", spec_label(spec))));
    }
    let channels = spec
        .channels
        .iter()
        .map(|&c| {
            layer_for(c).ok_or_else(|| {
                AgentError::Config(format!("the network's BEV plane {c:?} has no rasterizer layer (crate::obs::Layer)"))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let speed_planes = spec.channels.iter().any(|c| matches!(c, BevChannel::VelocityX | BevChannel::VelocityY));
    if speed_planes && (spec.velocity_scale - SPEED_SCALE_MPS).abs() > 1e-9 {
        return Err(AgentError::Config(format!(
            "the network's velocity planes are scaled by {} m/s, the rasterizer codes ±{SPEED_SCALE_MPS} m/s",
            spec.velocity_scale
        )));
    }
    let ahead_rows = (0.7 * spec.height as f64).round();
    Ok(BevConfig {
        ahead_m: ahead_rows * mpp,
        behind_m: (spec.height as f64 - ahead_rows) * mpp,
        half_width_m: spec.width as f64 * mpp / 2.0,
        resolution_m: mpp,
        channels,
    })
}

/// The vehicle graph the environment must build for `cfg`: `max_nodes` slots (the ego included),
/// the vehicles within its graph radius (or inside the BEV box).
pub fn graph_config_for(cfg: &QNetConfig) -> GraphConfig {
    GraphConfig { max_nodes: cfg.max_nodes.max(1) as usize, radius_m: cfg.graph_radius_m }
}

/// Checks that an environment configured with `bev` and `graph` produces what `cfg` takes.
pub fn check_env_config(bev: &BevConfig, graph: &GraphConfig, cfg: &QNetConfig) -> Result<(), AgentError> {
    let want = bev_config_for(cfg)?;
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(1.0);
    let same_region = close(bev.ahead_m, want.ahead_m)
        && close(bev.behind_m, want.behind_m)
        && close(bev.half_width_m, want.half_width_m)
        && close(bev.resolution_m, want.resolution_m);
    if !same_region || bev.channels != want.channels {
        return Err(AgentError::Shape(format!(
            "the environment renders {:?} over {} m ahead, {} m behind, ±{} m at {} m/px, \
             the network takes {:?} over {} m ahead, {} m behind, ±{} m at {} m/px \
             (configure the env with agent::nets::bev_config_for)",
            bev.channels,
            bev.ahead_m,
            bev.behind_m,
            bev.half_width_m,
            bev.resolution_m,
            want.channels,
            want.ahead_m,
            want.behind_m,
            want.half_width_m,
            want.resolution_m
        )));
    }
    if graph.max_nodes as i64 > cfg.max_nodes || cfg.nodes.features != FEATURES as i64 {
        return Err(AgentError::Shape(format!(
            "the environment's graph has {} slots of {FEATURES} features, the network takes {} of {}",
            graph.max_nodes, cfg.max_nodes, cfg.nodes.features
        )));
    }
    Ok(())
}

fn check_bev(bev: &Bev, cfg: &QNetConfig) -> Result<(), AgentError> {
    let spec = &cfg.bev_spec;
    let fits = bev.channels as i64 == cfg.bev.in_channels
        && bev.height as i64 == spec.height
        && bev.width as i64 == spec.width
        && bev.data.len() == bev.channels * bev.height * bev.width;
    if fits {
        return Ok(());
    }
    Err(AgentError::Shape(format!(
        "the environment's BEV is {}×{}×{} ({} bytes), this network takes {} \
         (configure the env with agent::nets::bev_config_for)",
        bev.channels,
        bev.height,
        bev.width,
        bev.data.len(),
        spec_label(spec)
    )))
}

/// Node features `[N·F]` and mask `[N]` of one graph in the network's `max_nodes` slots.
fn graph_rows(graph: &VehicleGraph, cfg: &QNetConfig, nodes: &mut [f32], mask: &mut [bool]) -> Result<(), AgentError> {
    let slots = cfg.max_nodes as usize;
    if cfg.nodes.features != FEATURES as i64 {
        return Err(AgentError::Shape(format!(
            "the environment's nodes have {FEATURES} features, the network takes {}",
            cfg.nodes.features
        )));
    }
    let real = graph.mask();
    if real.first().copied().unwrap_or(0.0) < 0.5 {
        return Err(AgentError::Shape("the vehicle graph has no ego node (node 0 must be real)".into()));
    }
    for (k, (row, &flag)) in graph.normalised().iter().zip(&real).enumerate() {
        if flag < 0.5 {
            continue;
        }
        if k >= slots {
            return Err(AgentError::Shape(format!(
                "the vehicle graph has {} real nodes, the network takes at most {slots} \
                 (configure the env with agent::nets::graph_config_for)",
                graph.raw.len()
            )));
        }
        mask[k] = true;
        nodes[k * FEATURES..(k + 1) * FEATURES].copy_from_slice(row);
    }
    Ok(())
}

/// A rasterizer byte of a velocity plane (0 off vehicles, else 128 + 127·v/scale) → v/scale.
fn speed_value(byte: u8) -> f32 {
    if byte == 0 {
        0.0
    } else {
        ((byte as f32 - 128.0) / 127.0).clamp(-1.0, 1.0)
    }
}

impl NetInput {
    /// A batch of the environment's observations as `cfg`'s input: binary BEVs as u8 `[B, C, H, W]`
    /// (the network converts them), DenseBEV's velocity planes decoded to [−1, 1] in f32,
    /// normalised node features `[B, N, 10]` and the mask `[B, N]`. Refuses observations whose BEV
    /// shape or graph does not fit the network, with the fix in the message.
    pub fn from_env(batch: &[&crate::obs::Observation], cfg: &QNetConfig) -> Result<NetInput, AgentError> {
        if batch.is_empty() {
            return Err(AgentError::Shape("an empty batch of observations".into()));
        }
        let (planes, [n, f]) = cfg.input_shapes();
        let (b, pixels) = (batch.len(), planes.iter().product::<i64>() as usize);
        let mut nodes = vec![0f32; b * (n * f) as usize];
        let mut mask = vec![false; b * n as usize];
        for (i, obs) in batch.iter().enumerate() {
            check_bev(&obs.bev, cfg)?;
            let rows = &mut nodes[i * (n * f) as usize..(i + 1) * (n * f) as usize];
            graph_rows(&obs.graph, cfg, rows, &mut mask[i * n as usize..(i + 1) * n as usize])?;
        }
        let dims = [b as i64, planes[0], planes[1], planes[2]];
        let bev = if cfg.bev_spec.is_binary() {
            let mut data = Vec::with_capacity(b * pixels);
            batch.iter().for_each(|o| data.extend_from_slice(&o.bev.data));
            if data.iter().any(|&p| p > 1) {
                return Err(AgentError::Shape("a binary BEV plane holds values other than 0 and 1".into()));
            }
            Tensor::from_slice(&data).view(dims)
        } else {
            let plane = (planes[1] * planes[2]) as usize;
            let mut data = vec![0f32; b * pixels];
            for (obs, out) in batch.iter().zip(data.chunks_exact_mut(pixels)) {
                for (c, channel) in cfg.bev_spec.channels.iter().enumerate() {
                    let src = &obs.bev.data[c * plane..(c + 1) * plane];
                    let dst = &mut out[c * plane..(c + 1) * plane];
                    let speed = matches!(channel, BevChannel::VelocityX | BevChannel::VelocityY);
                    for (d, &s) in dst.iter_mut().zip(src) {
                        *d = if speed { speed_value(s) } else { (s != 0) as u8 as f32 };
                    }
                }
            }
            Tensor::from_slice(&data).view(dims)
        };
        Ok(NetInput {
            bev,
            nodes: Tensor::from_slice(&nodes).view([b as i64, n, f]),
            mask: Tensor::from_slice(&mask).view([b as i64, n]),
        })
    }
}

impl HostInput {
    /// One environment observation in the form the bit-plane replay stores (binary BEVs only).
    pub fn from_env(obs: &crate::obs::Observation, cfg: &QNetConfig) -> Result<HostInput, AgentError> {
        check_bev(&obs.bev, cfg)?;
        if !cfg.bev_spec.is_binary() || obs.bev.data.iter().any(|&p| p > 1) {
            return Err(AgentError::Shape("the bit-plane replay stores binary BEVs only (pixels 0 or 1)".into()));
        }
        let n = cfg.max_nodes as usize;
        let mut nodes = vec![0f32; n * FEATURES];
        let mut mask = vec![false; n];
        graph_rows(&obs.graph, cfg, &mut nodes, &mut mask)?;
        Ok(HostInput { bev: obs.bev.data.clone(), nodes, mask })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::nets::Variant;
    use crate::obs::{GraphBuilder, Scene, VehicleState};
    use tch::Kind;

    fn car(id: &str, front: [f64; 2], angle_deg: f64, speed: f64) -> VehicleState {
        VehicleState { id: id.into(), front, angle_deg, speed, accel: 0.5, length: 4.5, width: 1.8 }
    }

    /// An observation of `cfg`'s shape: a scene with the ego and two cars, its real graph, and
    /// a BEV whose byte at pixel i is `pixel(i)`.
    fn observation(cfg: &QNetConfig, pixel: impl Fn(usize) -> u8) -> crate::obs::Observation {
        let scene = Scene {
            time: 10.0,
            ego: car("ego", [0.0, 2.25], 0.0, 5.0),
            others: vec![car("a", [3.0, 20.0], 180.0, 8.0), car("b", [-10.0, 5.0], 90.0, 3.0)],
        };
        let graph = GraphBuilder::new(graph_config_for(cfg), bev_config_for(cfg).unwrap()).build(&scene);
        let (c, h, w) = (cfg.bev.in_channels as usize, cfg.bev_spec.height as usize, cfg.bev_spec.width as usize);
        let bev = Bev { channels: c, height: h, width: w, data: (0..c * h * w).map(pixel).collect() };
        crate::obs::Observation { scene, bev, graph }
    }

    #[test]
    fn the_presets_need_the_paper_bev_and_its_half_resolution() {
        assert_eq!(bev_config_for(&QNetConfig::paper(Variant::DqGat)).unwrap(), BevConfig::default());
        let cpu = bev_config_for(&QNetConfig::cpu(Variant::DqGat)).unwrap();
        assert_eq!((cpu.height(), cpu.width(), cpu.resolution_m), (100, 140, 0.5));
        assert_eq!((cpu.ahead_m, cpu.behind_m, cpu.half_width_m), (35.0, 15.0, 35.0));
        let dense = bev_config_for(&QNetConfig::paper(Variant::DenseBev)).unwrap();
        use Layer::*;
        assert_eq!(dense.channels, vec![DrivableMarked, Route, Others, OthersSpeedX, OthersSpeedY]);
        let graph = graph_config_for(&QNetConfig::paper(Variant::DqGat));
        assert_eq!(graph, GraphConfig::default());
        let cpu_net = QNetConfig::cpu(Variant::DqGat);
        let err = check_env_config(&BevConfig::default(), &graph, &cpu_net).unwrap_err().to_string();
        assert!(err.contains("0.25 m/px") && err.contains("0.5 m/px") && err.contains("bev_config_for"), "{err}");
        check_env_config(&cpu, &graph, &cpu_net).unwrap();
        let mut heading = QNetConfig::paper(Variant::DenseBev);
        heading.bev_spec.channels.push(BevChannel::HeadingCos);
        heading.bev.in_channels += 1;
        assert!(bev_config_for(&heading).unwrap_err().to_string().contains("HeadingCos"));
    }

    #[test]
    fn an_env_observation_becomes_the_networks_input() {
        let cfg = QNetConfig::cpu(Variant::DqGat);
        let obs = observation(&cfg, |i| (i % 7 == 0) as u8);
        let input = NetInput::from_env(&[&obs, &obs], &cfg).unwrap();
        assert_eq!(input.bev.size(), [2, 3, 100, 140]);
        assert_eq!(input.bev.kind(), Kind::Uint8);
        let flat = Vec::<u8>::try_from(input.bev.get(1).flatten(0, -1)).unwrap();
        assert_eq!(flat, obs.bev.data);
        assert_eq!(input.nodes.size(), [2, 32, 10]);
        let mask = Vec::<bool>::try_from(input.mask.get(0)).unwrap();
        assert_eq!(mask.iter().filter(|&&m| m).count(), 3, "ego and two cars");
        assert!(mask[..3].iter().all(|&m| m));
        let row1 = Vec::<f32>::try_from(input.nodes.get(0).get(1)).unwrap();
        assert_eq!(row1, obs.graph.normalised()[1].to_vec());
        let host = HostInput::from_env(&obs, &cfg).unwrap();
        assert_eq!((host.bev.len(), host.nodes.len(), host.mask), (3 * 100 * 140, 320, mask));
    }

    #[test]
    fn dense_bev_speed_planes_are_decoded_and_bad_shapes_are_refused() {
        let mut cfg = QNetConfig::cpu(Variant::DenseBev);
        cfg.bev_spec.height = 10;
        cfg.bev_spec.width = 14;
        let plane = 140;
        // Plane 3 (vx): off vehicle, standing still, full speed ahead, full speed back.
        let obs = observation(&cfg, |i| match i {
            i if i == 3 * plane + 1 => 128,
            i if i == 3 * plane + 2 => 255,
            i if i == 3 * plane + 3 => 1,
            i if i < 3 * plane => (i % 2) as u8,
            _ => 0,
        });
        let input = NetInput::from_env(&[&obs], &cfg).unwrap();
        assert_eq!(input.bev.kind(), Kind::Float);
        let vx = Vec::<f32>::try_from(input.bev.get(0).get(3).flatten(0, -1)).unwrap();
        assert_eq!(&vx[..4], &[0.0, 0.0, 1.0, -1.0]);
        assert_eq!(input.bev.get(0).get(0).get(0).get(1).double_value(&[]), 1.0);

        let wrong = observation(&QNetConfig::cpu(Variant::DqGat), |_| 0);
        let err = NetInput::from_env(&[&wrong], &cfg).unwrap_err().to_string();
        assert!(err.contains("3×100×140") && err.contains("5×10×14") && err.contains("bev_config_for"), "{err}");
        let cpu = QNetConfig::cpu(Variant::DqGat);
        let mut not_binary = observation(&cpu, |_| 0);
        not_binary.bev.data[5] = 7;
        assert!(NetInput::from_env(&[&not_binary], &cpu).unwrap_err().to_string().contains("0 and 1"));
        let mut small_graph = cpu.clone();
        small_graph.max_nodes = 2;
        let err = NetInput::from_env(&[&observation(&cpu, |_| 0)], &small_graph).unwrap_err().to_string();
        assert!(err.contains("3 real nodes") && err.contains("at most 2"), "{err}");
        assert!(NetInput::from_env(&[], &cpu).is_err());
    }
}
