//! `dqgat bench traci`: steps/s of simulationStep + one context subscription around an ego + setSpeed,
//! through our client, through SUMO's official Python client and through libsumo inside this
//! process (our libsumo backend, no socket), and SUMO alone (the same steps as a single
//! `simulationStep(t)` with no client work), all on the same scene in the same run.

use super::BenchError;
use crate::bundled::BundledNet;
use crate::sim::{LibSumo, Simulation};
use crate::traci::constants as c;
use crate::traci::vehicle::{self, Departure};
use crate::traci::{lane, simulation, Client, Pipeline, SumoConfig};
use serde::Serialize;
use std::time::Instant;

const PYTHON_LOOP: &str = include_str!("traci_python.py");
const VARS: [u8; 6] = [c::VAR_POSITION, c::VAR_ANGLE, c::VAR_SPEED, c::VAR_ACCELERATION, c::VAR_LENGTH, c::VAR_WIDTH];

/// `dqgat bench traci`'s settings.
#[derive(Debug, Clone)]
pub struct TraciBench {
    /// Measured steps per loop (0.1 s each).
    pub steps: usize,
    /// Simulated seconds before measuring, so that traffic has built up around the ego.
    pub warmup_s: f64,
    /// Context subscription radius, m.
    pub radius: f64,
    /// SUMO's `--seed` for the bundled net's traffic.
    pub seed: u64,
}

impl Default for TraciBench {
    fn default() -> Self {
        Self { steps: 3000, warmup_s: 120.0, radius: 50.0, seed: 1 }
    }
}

/// One measured loop.
#[derive(Debug, Clone, Serialize)]
pub struct LoopTime {
    /// Wall-clock time of the loop, s.
    pub seconds: f64,
    /// CPU time (user + system) the client process spent in the loop, s: the client's own cost,
    /// free of the scheduling latency that dominates wall time on a small VM.
    pub client_cpu_seconds: f64,
    /// Mean number of vehicles the context subscription returned per step.
    pub in_view: f64,
}

/// The loops' times on one scene, and SUMO alone's.
#[derive(Debug, Clone, Serialize)]
pub struct TraciReport {
    /// Measured steps per loop.
    pub steps: usize,
    /// The SUMO that ran, e.g. `SUMO 1.15.0`.
    pub sumo_version: String,
    /// The loop through this crate's TraCI client (one pipelined message per step).
    pub ours: LoopTime,
    /// The loop through SUMO's Python `traci` client.
    pub python: LoopTime,
    /// The same loop on libsumo in this process (our `--backend libsumo`, without the worker).
    pub libsumo: LoopTime,
    /// The same steps as one `simulationStep(t)` after the warm-up, no client work: wall-clock s.
    pub sumo_alone_seconds: f64,
}

impl TraciReport {
    fn per_step_us(seconds: f64, steps: usize) -> f64 {
        seconds * 1e6 / steps as f64
    }

    /// Client overhead per step, µs: a loop's time per step minus SUMO alone's.
    pub fn overhead_us(&self, seconds: f64) -> f64 {
        Self::per_step_us(seconds - self.sumo_alone_seconds, self.steps)
    }

    /// The report as a Markdown table.
    pub fn markdown(&self) -> String {
        let opt = |v: Option<f64>| v.map(|o| format!("{o:.1}")).unwrap_or_else(|| "–".into());
        let row = |name: &str, s: f64, cpu: Option<f64>, in_view: Option<f64>, overhead: Option<f64>| {
            let (rate, per_step) = (self.steps as f64 / s, Self::per_step_us(s, self.steps));
            format!("| {name} | {rate:.0} | {per_step:.1} | {} | {} | {} |\n", opt(overhead), opt(cpu), opt(in_view))
        };
        let cpu = |l: &LoopTime| Some(Self::per_step_us(l.client_cpu_seconds, self.steps));
        let mut out = String::from(
            "| loop | steps/s | µs/step | client overhead µs/step | client CPU µs/step | vehicles in view |\n",
        );
        out.push_str("|---|---:|---:|---:|---:|---:|\n");
        let (ours, py) = (&self.ours, &self.python);
        out += &row(
            "dqgat (Rust, pipelined)",
            ours.seconds,
            cpu(ours),
            Some(ours.in_view),
            Some(self.overhead_us(ours.seconds)),
        );
        out += &row("SUMO's Python traci", py.seconds, cpu(py), Some(py.in_view), Some(self.overhead_us(py.seconds)));
        let ls = &self.libsumo;
        out += &row("libsumo in process (dqgat shim)", ls.seconds, None, Some(ls.in_view), None);
        out += &row("SUMO alone (no client)", self.sumo_alone_seconds, None, None, None);
        let ratio = self.overhead_us(ours.seconds) / self.overhead_us(py.seconds);
        let cpu_ratio = ours.client_cpu_seconds / py.client_cpu_seconds;
        out += &format!(
            "\nOur overhead is {ratio:.2}× the Python client's in wall time, {cpu_ratio:.2}× in client CPU ({} steps, {}).\n",
            self.steps, self.sumo_version
        );
        out
    }
}

/// User + system CPU time of this process so far, s.
fn process_cpu_seconds() -> f64 {
    // SAFETY: getrusage only writes the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

impl TraciBench {
    fn sumo_args(&self, net: &BundledNet) -> Vec<String> {
        let args = ["-n", &net.path("cross.net.xml"), "-r", &net.path("dense.rou.xml"), "--step-length", "0.1"];
        let mut args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        args.extend(["--seed".into(), self.seed.to_string(), "--no-step-log".into(), "--no-warnings".into()]);
        args
    }

    /// The ego waits 10 m before the minor road's stop line while traffic builds up around it.
    async fn scene<S: Simulation>(&self, sim: &mut S, stop: f64) -> Result<(), BenchError> {
        sim.add_route("ego_route", &["S2C".into(), "C2N".into()]).await?;
        let d = Departure { depart_pos: stop.to_string(), ..Departure::on_route("ego_route") };
        sim.add_vehicle("ego", &d).await?;
        sim.step().await?;
        sim.set_speed("ego", 0.0).await?;
        sim.step_to(self.warmup_s).await?;
        Ok(())
    }

    /// A TraCI client on the scene, and where the ego waits.
    async fn traci_scene(&self, net: &BundledNet) -> Result<(Client, f64), BenchError> {
        let mut client = Client::start(&SumoConfig::new(self.sumo_args(net))).await?;
        let stop = client.exec(lane::length("S2C_0")).await? - 10.0;
        self.scene(&mut client, stop).await?;
        Ok((client, stop))
    }

    async fn ours(&self, net: &BundledNet) -> Result<(LoopTime, String, f64), BenchError> {
        let (mut client, stop) = self.traci_scene(net).await?;
        client.exec(vehicle::subscribe_context("ego", c::CMD_GET_VEHICLE_VARIABLE, self.radius, &VARS)).await?;
        let mut pipeline = Pipeline::new();
        let mut in_view = 0usize;
        let cpu_start = process_cpu_seconds();
        let start = Instant::now();
        for _ in 0..self.steps {
            pipeline.clear();
            let set = pipeline.push(vehicle::set_speed("ego", 0.0));
            let step = pipeline.push(simulation::step());
            let mut replies = client.run(&mut pipeline).await?;
            replies.take(set)?;
            let subs = replies.take(step)?;
            in_view += subs.first().and_then(|s| s.context_objects()).map_or(0, |o| o.len());
        }
        let seconds = start.elapsed().as_secs_f64();
        let client_cpu_seconds = process_cpu_seconds() - cpu_start;
        let version = client.version().1.to_string();
        client.close().await?;
        Ok((LoopTime { seconds, client_cpu_seconds, in_view: in_view as f64 / self.steps as f64 }, version, stop))
    }

    /// The same loop on libsumo in this process; its CPU time is SUMO's too, so none is reported.
    async fn libsumo(&self, net: &BundledNet, stop: f64) -> Result<LoopTime, BenchError> {
        let mut sim = LibSumo::start(&self.sumo_args(net))?;
        self.scene(&mut sim, stop).await?;
        let vehicles = c::CMD_GET_VEHICLE_VARIABLE;
        sim.subscribe_context(vehicles, "ego", vehicles, self.radius, &VARS).await?;
        let mut in_view = 0usize;
        let start = Instant::now();
        for _ in 0..self.steps {
            let subs = sim.set_speed_and_step("ego", 0.0).await?;
            in_view += subs.first().and_then(|s| s.context_objects()).map_or(0, |o| o.len());
        }
        let seconds = start.elapsed().as_secs_f64();
        Simulation::close(sim).await?;
        Ok(LoopTime { seconds, client_cpu_seconds: f64::NAN, in_view: in_view as f64 / self.steps as f64 })
    }

    async fn sumo_alone(&self, net: &BundledNet) -> Result<f64, BenchError> {
        let (mut client, _) = self.traci_scene(net).await?;
        let start = Instant::now();
        client.step_to(self.warmup_s + self.steps as f64 * 0.1).await?;
        let seconds = start.elapsed().as_secs_f64();
        client.close().await?;
        Ok(seconds)
    }

    fn python(&self, net: &BundledNet) -> Result<LoopTime, BenchError> {
        let script = net.dir().join("traci_python.py");
        std::fs::write(&script, PYTHON_LOOP)?;
        let sumo = crate::traci::find_sumo_tool("sumo")?;
        let mut cmd = std::process::Command::new("/usr/bin/python3");
        cmd.arg(&script).arg(serde_json::to_string(&self.sumo_args(net)).expect("strings serialise")).args([
            self.warmup_s.to_string(),
            self.steps.to_string(),
            self.radius.to_string(),
        ]);
        // The script finds SUMO's Python client under SUMO_HOME/tools.
        crate::traci::install::set_child_sumo_home(&mut cmd, &sumo);
        let out = cmd
            .output()
            .map_err(|e| BenchError::Python(format!("cannot run /usr/bin/python3: {e} (run .ci/setup)")))?;
        if !out.status.success() {
            let err = String::from_utf8_lossy(&out.stderr);
            return Err(BenchError::Python(err.lines().last().unwrap_or("no output").to_string()));
        }
        let text = String::from_utf8_lossy(&out.stdout);
        let line = text.lines().rev().find(|l| l.starts_with('{')).unwrap_or("");
        let v: serde_json::Value =
            serde_json::from_str(line).map_err(|e| BenchError::Python(format!("{e}: {line}")))?;
        let num = |k: &str| v[k].as_f64().ok_or_else(|| BenchError::Python(format!("no {k} in {line}")));
        Ok(LoopTime { seconds: num("seconds")?, client_cpu_seconds: num("cpu_seconds")?, in_view: num("in_view")? })
    }

    /// Runs the four loops on the bundled net, each on a fresh SUMO after the same warm-up.
    pub async fn run(&self) -> Result<TraciReport, BenchError> {
        let net = BundledNet::write()?;
        let sumo_alone_seconds = self.sumo_alone(&net).await?;
        let (ours, sumo_version, stop) = self.ours(&net).await?;
        let python = self.python(&net)?;
        let libsumo = self.libsumo(&net, stop).await?;
        Ok(TraciReport { steps: self.steps, sumo_version, ours, python, libsumo, sumo_alone_seconds })
    }
}
