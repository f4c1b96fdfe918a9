//! Cross-check against SUMO's official Python client (`traci` from sumo-tools, /usr/bin/python3):
//! the same net, seed and commands must give the same vehicle positions and speeds, bit for bit.

#[path = "common/mod.rs"] // a path, so that tests/sumo_1_28.rs can include this file as a module
mod common;

use common::{start, sumo_args};
use dqgat::traci::vehicle::{self, Departure};
use dqgat::traci::{route, Client};
use std::process::Command;

const STEPS: usize = 500;
const SEED: u64 = 42;

type Row = (String, f64, f64, f64);

async fn our_run(client: &mut Client) -> Vec<Vec<Row>> {
    let mut out = Vec::with_capacity(STEPS);
    for step in 0..STEPS {
        if step == 50 {
            client.exec(route::add("probe_route", vec!["S2C".into(), "C2E".into()])).await.unwrap();
            let d =
                Departure { depart_pos: "20".into(), depart_speed: "5".into(), ..Departure::on_route("probe_route") };
            client.exec(vehicle::add("probe", &d)).await.unwrap();
        }
        if step == 100 {
            client.exec(vehicle::set_speed("probe", 3.0)).await.unwrap();
        }
        if step == 200 {
            client.exec(vehicle::set_speed("probe", -1.0)).await.unwrap();
        }
        client.step().await.unwrap();
        let mut ids = client.exec(vehicle::ids()).await.unwrap();
        ids.sort();
        let mut rows = Vec::with_capacity(ids.len());
        for id in ids {
            let p = client.exec(vehicle::position(&id)).await.unwrap();
            let v = client.exec(vehicle::speed(&id)).await.unwrap();
            rows.push((id, p.x, p.y, v));
        }
        out.push(rows);
    }
    out
}

fn python_run() -> Vec<Vec<Row>> {
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/crosscheck.py");
    let out = Command::new("/usr/bin/python3")
        .arg(script)
        .arg(serde_json::to_string(&sumo_args(SEED, true)).unwrap())
        .arg(STEPS.to_string())
        .env("SUMO_HOME", std::env::var("SUMO_HOME").unwrap_or_else(|_| "/usr/share/sumo".into()))
        .output()
        .expect("/usr/bin/python3 must exist (run .ci/setup)");
    assert!(out.status.success(), "python traci failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .filter(|l| l.starts_with('['))
        .map(|l| serde_json::from_str(l).expect("one JSON array per step"))
        .collect()
}

#[tokio::test]
async fn same_commands_give_the_same_trajectories_as_sumos_python_client() {
    let reference = python_run();
    let mut client = start(SEED, true).await;
    let ours = our_run(&mut client).await;
    client.close().await.unwrap();
    assert_eq!(reference.len(), STEPS);
    let vehicles: usize = ours.iter().map(Vec::len).sum();
    assert!(vehicles > 5_000, "enough traffic to compare: {vehicles} vehicle-steps");
    assert!(ours[STEPS - 1].iter().any(|r| r.0 == "probe") || ours.iter().any(|s| s.iter().any(|r| r.0 == "probe")));
    for (step, (a, b)) in ours.iter().zip(&reference).enumerate() {
        assert_eq!(a, b, "step {step} differs");
    }
}
