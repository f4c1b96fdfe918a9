//! Shared helpers for the live-SUMO integration tests.
#![allow(dead_code)]

use dqgat::traci::{Client, SumoConfig};
use std::path::PathBuf;
use std::time::Duration;

pub fn net_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/nets/cross")
}

/// SUMO arguments for the small test junction (priority junction, collisions checked inside it).
pub fn sumo_args(seed: u64, with_traffic: bool) -> Vec<String> {
    sumo_args_with_routes(seed, with_traffic.then_some("cross.rou.xml"))
}

/// As [`sumo_args`] with a route file of tests/nets/cross (`dense.rou.xml`: heavy traffic).
pub fn sumo_args_with_routes(seed: u64, routes: Option<&str>) -> Vec<String> {
    let dir = net_dir();
    let mut args = vec![
        "-n".to_string(),
        dir.join("cross.net.xml").display().to_string(),
        "--step-length".into(),
        "0.1".into(),
        "--seed".into(),
        seed.to_string(),
        "--no-step-log".into(),
        "--collision.check-junctions".into(),
        "true".into(),
        "--collision.action".into(),
        "warn".into(),
    ];
    if let Some(routes) = routes {
        args.extend(["-r".to_string(), dir.join(routes).display().to_string()]);
    }
    args
}

pub fn config(seed: u64, with_traffic: bool) -> SumoConfig {
    SumoConfig { command_timeout: Duration::from_secs(20), ..SumoConfig::new(sumo_args(seed, with_traffic)) }
}

pub async fn start(seed: u64, with_traffic: bool) -> Client {
    Client::start(&config(seed, with_traffic)).await.expect("SUMO must start (run .ci/setup to install it)")
}

/// SUMO on the test junction in heavy traffic.
pub async fn start_dense(seed: u64) -> Client {
    let cfg = SumoConfig {
        command_timeout: Duration::from_secs(20),
        ..SumoConfig::new(sumo_args_with_routes(seed, Some("dense.rou.xml")))
    };
    Client::start(&cfg).await.expect("SUMO must start (run .ci/setup to install it)")
}

/// PIDs of `sumo` processes whose parent is this test process (running or zombie).
pub fn sumo_children() -> Vec<u32> {
    let me = std::process::id();
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else {
            continue;
        };
        // pid (comm) state ppid ...
        let Some(close) = stat.rfind(')') else {
            continue;
        };
        let comm = &stat[stat.find('(').unwrap() + 1..close];
        let fields: Vec<&str> = stat[close + 2..].split_whitespace().collect();
        if comm == "sumo" && fields.get(1).and_then(|p| p.parse::<u32>().ok()) == Some(me) {
            out.push(entry.file_name().to_string_lossy().parse().unwrap());
        }
    }
    out
}

/// The TraCI API level each SUMO the suite runs against speaks (tests/sumo_1_28.rs runs 1.28).
pub fn expected_api(identifier: &str) -> i32 {
    match identifier {
        "SUMO 1.15.0" => 20,
        "SUMO 1.28.0" => 22,
        other => panic!("{other} is not a SUMO this suite knows: add its API level here"),
    }
}
