//! Faults around the SUMO process: death, hangs, bad start arguments, many instances at once.

#[path = "common/mod.rs"] // a path, so that tests/sumo_1_28.rs can include this file as a module
mod common;

use common::{config, start, sumo_children};
use dqgat::traci::{simulation, Client, Fatal, SumoConfig, SumoProcess, TraciError};
use std::time::{Duration, Instant};

#[tokio::test]
async fn sumo_killed_mid_run_is_a_fatal_error_without_hang() {
    let mut client = start(1, true).await;
    client.step_to(5.0).await.unwrap();
    let pid = client.process().unwrap().pid();
    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
    let t = Instant::now();
    let err = client.step().await.unwrap_err();
    // Well inside the 60 s command timeout: the dead socket is noticed, not waited out. The room
    // above a quiet machine's few milliseconds is for a loaded 2-core CI.
    assert!(t.elapsed() < Duration::from_secs(20), "{:?}", t.elapsed());
    assert!(err.is_fatal(), "{err}");
    let text = err.to_string();
    assert!(text.contains("simulation.step") && text.contains("SUMO"), "{text}");
    // Every later command fails at once, naming the first failure.
    let again = client.exec(simulation::time()).await.unwrap_err();
    assert!(matches!(again, TraciError::Fatal { reason: Fatal::Broken(_), .. }), "{again}");
}

#[tokio::test]
async fn hung_sumo_surfaces_as_timeout_within_the_deadline() {
    let mut client = start(1, true).await;
    client.step().await.unwrap();
    client.set_timeout(Duration::from_millis(500));
    let pid = client.process().unwrap().pid() as i32;
    unsafe { libc::kill(pid, libc::SIGSTOP) };
    let t = Instant::now();
    let err = client.step().await.unwrap_err();
    let waited = t.elapsed();
    unsafe { libc::kill(pid, libc::SIGCONT) };
    assert!(matches!(err, TraciError::Fatal { reason: Fatal::Timeout(_), .. }), "{err}");
    // The 500 ms set here applies, not the 60 s default (room for a loaded CI in between).
    assert!(waited >= Duration::from_millis(500) && waited < Duration::from_secs(20), "{waited:?}");
}

#[tokio::test]
async fn bad_arguments_report_sumos_stderr() {
    let cfg = SumoConfig::new(["-n", "/nonexistent/net.net.xml"]);
    let t = Instant::now();
    let err = Client::start(&cfg).await.err().expect("must fail");
    assert!(t.elapsed() < Duration::from_secs(20), "SUMO's exit is noticed before the 30 s start timeout");
    let text = err.to_string();
    assert!(err.is_fatal() && text.contains("SUMO exited during startup") && text.contains("nonexistent"), "{text}");
}

#[tokio::test]
async fn missing_binary_names_the_install_command() {
    let cfg = SumoConfig { binary: "sumo-not-installed".into(), ..SumoConfig::new(["-n", "x"]) };
    let text = Client::start(&cfg).await.err().expect("must fail").to_string();
    assert!(text.contains("sumo-not-installed") && text.contains("apt-get install sumo"), "{text}");
}

#[test]
fn sixteen_parallel_instances_repeatedly_with_zero_failures() {
    const INSTANCES: usize = 16;
    const ROUNDS: usize = 3;
    let mut pids = Vec::new();
    for round in 0..ROUNDS {
        let threads: Vec<_> = (0..INSTANCES)
            .map(|i| {
                std::thread::spawn(move || {
                    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
                    rt.block_on(async move {
                        let mut client = Client::start(&config(100 + i as u64, true)).await?;
                        let pid = client.process().expect("started by us").pid();
                        for _ in 0..50 {
                            client.step().await?;
                        }
                        let t = client.exec(simulation::time()).await?;
                        client.close().await?;
                        Ok::<(f64, u32), TraciError>((t, pid))
                    })
                })
            })
            .collect();
        for (i, t) in threads.into_iter().enumerate() {
            let (time, pid) = t.join().expect("no panic").unwrap_or_else(|e| panic!("round {round} instance {i}: {e}"));
            assert!((time - 5.0).abs() < 1e-9);
            pids.push(pid);
        }
    }
    // Only these 48 SUMOs are checked: other tests of this binary run their own SUMOs meanwhile.
    let left: Vec<u32> = sumo_children().into_iter().filter(|p| pids.contains(p)).collect();
    assert!(left.is_empty(), "no orphan or zombie sumo: {left:?}");
}

#[tokio::test]
async fn dropping_a_client_kills_and_reaps_sumo() {
    let client = start(1, false).await;
    let pid = client.process().unwrap().pid();
    assert!(sumo_children().contains(&pid));
    drop(client);
    assert!(!sumo_children().contains(&pid), "reaped, not a zombie");
    assert!(!std::path::Path::new(&format!("/proc/{pid}")).exists());
}

#[tokio::test]
async fn a_program_that_connects_to_sumo_before_us_is_refused_and_sumo_stopped() {
    let cfg = config(1, false);
    let process = SumoProcess::start(&cfg).expect("SUMO must start (run .ci/setup to install it)");
    let (pid, port) = (process.pid(), process.port());
    // The intruder takes SUMO's only client slot between its listen and our connect.
    let intruder = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
    let t = Instant::now();
    let err = Client::attach(process, &cfg).await.err().expect("the intruder's SUMO is refused");
    assert!(t.elapsed() < Duration::from_secs(20), "refused before the 30 s start timeout: {:?}", t.elapsed());
    let text = err.to_string();
    assert!(text.contains("another program connected") && text.contains(&port.to_string()), "{text}");
    assert!(!text.contains('\n'), "one line: {text}");
    assert!(!sumo_children().contains(&pid), "SUMO was stopped");
    drop(intruder);
}
