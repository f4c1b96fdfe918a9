//! The environment's observations ([`crate::obs::Observation`]: a rasterised [`Bev`] and a
//! [`VehicleGraph`]) as the network's input tensors, and the network built for an environment's
//! [`ObservationSpec`] ([`QNetConfig::with_observation`]): the env declares what it observes, the
//! network takes it. Acting ([`crate::agent::policy::QPolicy`]) and training both go through here.
//!
//! The contract between the two sides: each BEV layer the env renders is one network plane
//! ([`plane_for`]: `drivable-marked` → `map`, `route` → `route`, `vehicles` → `vehicles`, `others`
//! → `occupancy`, `others-speed-x`/`-y` → `velocity-x`/`-y`), the BEV's rows and columns are the
//! network's, and the graph's slots are the network's `max_nodes`.

use super::bev_spec::{BevChannel, BevSpec};
use super::{NetInput, QNetConfig};
use crate::agent::batch::{plane_value, HostInput};
use crate::agent::AgentError;
use crate::obs::bev::SPEED_SCALE_MPS;
use crate::obs::{Bev, BevConfig, GraphConfig, Layer, ObservationSpec, VehicleGraph};
use tch::Tensor;

/// Env layers and the network planes they feed, the one table both directions read.
const PLANES: [(Layer, BevChannel); 6] = [
    (Layer::DrivableMarked, BevChannel::Map),
    (Layer::Route, BevChannel::Route),
    (Layer::Vehicles, BevChannel::Vehicles),
    (Layer::Others, BevChannel::Occupancy),
    (Layer::OthersSpeedX, BevChannel::VelocityX),
    (Layer::OthersSpeedY, BevChannel::VelocityY),
];

/// The network plane that takes a rasterizer layer; `None` where the network has none.
pub fn plane_for(layer: Layer) -> Option<BevChannel> {
    PLANES.iter().find(|(l, _)| *l == layer).map(|&(_, c)| c)
}

fn layer_of(channel: BevChannel) -> Option<Layer> {
    PLANES.iter().find(|(_, c)| *c == channel).map(|&(l, _)| l)
}

fn spec_label(spec: &BevSpec) -> String {
    format!("{}×{}×{} at {} m/px", spec.channel_count(), spec.height, spec.width, spec.metres_per_pixel)
}

impl QNetConfig {
    /// This network (its encoder, GAT and head sizes) taking `spec`'s observations: one input
    /// plane per BEV layer, the BEV's rows, columns and resolution, the graph's node slots.
    /// Refuses a spec the network cannot take, naming the layer or value.
    pub fn with_observation(mut self, spec: &ObservationSpec) -> Result<QNetConfig, AgentError> {
        spec.validate().map_err(|e| AgentError::Config(format!("observation: {e}")))?;
        let channels = spec
            .bev
            .channels
            .iter()
            .map(|&l| {
                plane_for(l).ok_or_else(|| {
                    AgentError::Config(format!("the network has no input plane for the BEV layer {l:?}"))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let [_, h, w] = spec.bev_shape();
        self.bev_spec = BevSpec {
            channels,
            height: h as i64,
            width: w as i64,
            metres_per_pixel: spec.bev.resolution_m,
            velocity_scale: SPEED_SCALE_MPS,
        };
        self.bev.in_channels = self.bev_spec.channel_count();
        self.max_nodes = spec.graph.max_nodes as i64;
        self.nodes.features = spec.node_features() as i64;
        self.validate()?;
        Ok(self)
    }

    /// Checks that this network takes `spec`'s observations (what a checkpoint's manifest
    /// records against the network it stores).
    pub fn check_takes(&self, spec: &ObservationSpec) -> Result<(), AgentError> {
        let want = self.clone().with_observation(spec)?;
        let same = want.bev_spec == self.bev_spec && want.max_nodes == self.max_nodes;
        if !same || self.nodes.features != spec.node_features() as i64 {
            return Err(AgentError::Shape(format!(
                "the network takes a {} BEV and {} nodes of {} features, the observation is {}",
                spec_label(&self.bev_spec),
                self.max_nodes,
                self.nodes.features,
                spec.describe()
            )));
        }
        Ok(())
    }
}

/// The observation a network saved before manifests recorded it (format version 2) was trained
/// on: its planes' layers, the paper's placement of the ego (70 % of the rows ahead, centred
/// across) and the graph radius the old network config carried.
pub fn legacy_observation(cfg: &QNetConfig, graph_radius_m: Option<f64>) -> Result<ObservationSpec, AgentError> {
    let spec = &cfg.bev_spec;
    let mpp = spec.metres_per_pixel;
    if spec.height < 1 || spec.width < 1 || !(mpp.is_finite() && mpp > 0.0) {
        return Err(AgentError::Config(format!("the network's BEV spec is not renderable: {}", spec_label(spec))));
    }
    let channels = spec
        .channels
        .iter()
        .map(|&c| {
            layer_of(c).ok_or_else(|| {
                AgentError::Config(format!("the network's BEV plane {c:?} has no rasterizer layer (crate::obs::Layer)"))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let ahead_rows = (0.7 * spec.height as f64).round();
    let bev = BevConfig {
        ahead_m: ahead_rows * mpp,
        behind_m: (spec.height as f64 - ahead_rows) * mpp,
        half_width_m: spec.width as f64 * mpp / 2.0,
        resolution_m: mpp,
        channels,
    };
    Ok(ObservationSpec {
        bev,
        graph: GraphConfig {
            max_nodes: cfg.max_nodes.max(1) as usize,
            radius_m: graph_radius_m,
            ..GraphConfig::default()
        },
    })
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
         (configure the env with the model's observation spec)",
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
    let width = graph.features.count();
    if cfg.nodes.features != width as i64 {
        return Err(AgentError::Shape(format!(
            "the environment's nodes have {width} features ({} graph features), the network takes {} \
             (configure the env with the model's observation spec)",
            graph.features.label(),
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
                 (configure the env with the model's observation spec)",
                graph.raw.len()
            )));
        }
        mask[k] = true;
        nodes[k * width..(k + 1) * width].copy_from_slice(row);
    }
    Ok(())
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
                    let signed = channel.is_signed();
                    dst.iter_mut().zip(src).for_each(|(d, &s)| *d = plane_value(s, signed));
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
        // Signed planes (DenseBEV's velocities) keep their bytes; binary ones must be 0/1.
        let signed = cfg.bev_spec.signed_planes();
        let plane = (cfg.bev_spec.height * cfg.bev_spec.width) as usize;
        let bad = obs.bev.data.chunks(plane).enumerate().any(|(c, p)| signed >> c & 1 == 0 && p.iter().any(|&v| v > 1));
        if bad {
            return Err(AgentError::Shape("a binary BEV plane holds values other than 0 and 1".into()));
        }
        let n = cfg.max_nodes as usize;
        let mut nodes = vec![0f32; n * cfg.nodes.features.max(0) as usize];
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
        let spec = legacy_observation(cfg, None).unwrap();
        let graph = GraphBuilder::new(spec.graph, spec.bev).build(&scene);
        let (c, h, w) = (cfg.bev.in_channels as usize, cfg.bev_spec.height as usize, cfg.bev_spec.width as usize);
        let bev = Bev { channels: c, height: h, width: w, data: (0..c * h * w).map(pixel).collect() };
        crate::obs::Observation { scene, bev, graph }
    }

    #[test]
    fn a_network_is_built_for_the_envs_spec() {
        let paper = QNetConfig::paper(Variant::DqGat).with_observation(&ObservationSpec::paper()).unwrap();
        assert_eq!(paper.bev_spec, QNetConfig::paper(Variant::DqGat).bev_spec, "the paper's net takes the paper's BEV");
        let cpu = QNetConfig::cpu(Variant::DqGat).with_observation(&ObservationSpec::cpu()).unwrap();
        assert_eq!(cpu, QNetConfig::cpu(Variant::DqGat), "the CPU net takes the paper's region at 0.5 m/px");
        use Layer::*;
        let dense_obs =
            ObservationSpec::paper().with_channels(vec![DrivableMarked, Route, Others, OthersSpeedX, OthersSpeedY]);
        let dense = QNetConfig::paper(Variant::DenseBev).with_observation(&dense_obs).unwrap();
        assert_eq!(dense.bev_spec, QNetConfig::paper(Variant::DenseBev).bev_spec);
        assert_eq!(dense.bev.in_channels, 5);
        let mut far = ObservationSpec::cpu();
        far.graph = GraphConfig { max_nodes: 48, radius_m: Some(100.0), ..GraphConfig::default() };
        assert_eq!(QNetConfig::cpu(Variant::DqGat).with_observation(&far).unwrap().max_nodes, 48);
        let err = QNetConfig::cpu(Variant::DqGat).with_observation(&ObservationSpec::cpu().with_channels(vec![Ego]));
        assert!(err.unwrap_err().to_string().contains("Ego"));
        let err = cpu.check_takes(&ObservationSpec::paper()).unwrap_err().to_string();
        assert!(err.contains("3×100×140 at 0.5 m/px") && err.contains("0.25 m/px"), "{err}");
        cpu.check_takes(&ObservationSpec::cpu()).unwrap();
    }

    #[test]
    fn a_version_2_manifests_network_implies_the_spec_it_was_trained_on() {
        let cpu = QNetConfig::cpu(Variant::DqGat);
        let spec = legacy_observation(&cpu, Some(100.0)).unwrap();
        let mut want = ObservationSpec::cpu();
        want.graph.radius_m = Some(100.0);
        assert_eq!(spec, want);
        assert_eq!(legacy_observation(&QNetConfig::paper(Variant::DqGat), None).unwrap(), ObservationSpec::paper());
        let mut heading = QNetConfig::paper(Variant::DenseBev);
        heading.bev_spec.channels.push(BevChannel::HeadingCos);
        assert!(legacy_observation(&heading, None).unwrap_err().to_string().contains("HeadingCos"));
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
        assert!(err.contains("3×100×140") && err.contains("5×10×14") && err.contains("observation spec"), "{err}");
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
