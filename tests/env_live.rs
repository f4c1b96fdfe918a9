//! The environment on live SUMO: the PID reaches and holds every target speed, reaching the goal is
//! a success, driving at 40 km/h into dense traffic ends in collisions SUMO reports, standing still
//! times out, and one SUMO process serves every episode.

use dqgat::env::{Env, EnvConfig, Outcome};
use dqgat::scenario::conflict::foe_for_ego;
use dqgat::scenario::{Catalog, Density, Scenario};
use dqgat::traci::{route, vehicle};
use std::path::PathBuf;

fn catalog() -> Catalog {
    Catalog::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sumo-nets")).unwrap()
}

/// Runs `action` until the episode ends; returns the outcome, the rewards and the ego speeds (km/h).
async fn run(
    env: &mut Env,
    s: &Scenario,
    density: Option<Density>,
    seed: u64,
    action: usize,
) -> (Outcome, Vec<f64>, Vec<f64>) {
    env.reset(s, density, seed).await.unwrap();
    let (mut rewards, mut speeds) = (Vec::new(), Vec::new());
    loop {
        let r = env.step(action).await.unwrap();
        rewards.push(r.reward);
        speeds.push(r.observation.scene.ego.speed * 3.6);
        if let Some(o) = r.outcome {
            return (o, rewards, speeds);
        }
    }
}

#[tokio::test(flavor = "current_thread")]
async fn pid_reaches_and_holds_every_target_speed_on_an_empty_road() {
    let cat = catalog();
    let s = cat.get("int-cross").unwrap();
    let mut env = Env::new(EnvConfig::default());
    for (action, target) in [(1, 10.0), (2, 20.0), (3, 30.0), (4, 40.0)] {
        let (outcome, rewards, speeds) = run(&mut env, s, None, 1, action).await;
        assert_eq!(outcome, Outcome::Success, "{target} km/h on an empty road reaches the goal");
        // Accelerating at 3 m/s² to 40 km/h takes 3.7 s; from 5 s on the speed holds within 0.2 km/h.
        let held = &speeds[50.min(speeds.len())..];
        assert!(!held.is_empty() && held.iter().all(|v| (v - target).abs() < 0.2), "{target} km/h: held {held:?}");
        let peak = speeds.iter().cloned().fold(0.0, f64::max);
        assert!(peak < target + 0.2, "{target} km/h: overshoot to {peak}");
        // Reward v/40 per step.
        let last = *rewards.last().unwrap();
        assert!((last - speeds.last().unwrap() / 40.0).abs() < 1e-9);
    }
    env.close().await.unwrap();
}

#[tokio::test(flavor = "current_thread")]
async fn standing_still_times_out_with_zero_reward() {
    let cat = catalog();
    let s = cat.get("t-left").unwrap();
    let mut env = Env::new(EnvConfig::default());
    let (outcome, rewards, speeds) = run(&mut env, s, Some(Density::Regular), 3, 0).await;
    assert_eq!(outcome, Outcome::Timeout { jammed: false }, "nothing stands ahead: the policy froze");
    assert_eq!(
        rewards.len(),
        (s.time_limit_s / 0.1).round() as usize - 1,
        "the time limit counts from the ego's appearance"
    );
    assert!(rewards.iter().all(|r| *r == 0.0) && speeds.iter().all(|v| *v == 0.0));
    env.close().await.unwrap();
}

#[tokio::test(flavor = "current_thread")]
async fn standing_behind_a_standing_vehicle_at_the_time_limit_is_a_jam() {
    let cat = catalog();
    let s = cat.get("t-merge").unwrap();
    let mut env = Env::new(EnvConfig::default());
    env.reset(s, None, 1).await.unwrap();
    // A car stands 8 m ahead of the ego's front on its lane; the ego creeps up and stops behind it.
    let blocker = vehicle::Departure {
        depart_pos: format!("{:.1}", s.ego.start_pos_m + 8.0 + 5.0),
        depart_lane: "0".into(),
        ..vehicle::Departure::on_route("ego")
    };
    env.sumo().unwrap().traci().unwrap().exec(vehicle::add("blocker", &blocker)).await.unwrap();
    let mut outcome = env.step(0).await.unwrap().outcome;
    env.sumo().unwrap().traci().unwrap().exec(vehicle::set_speed("blocker", 0.0)).await.unwrap();
    while outcome.is_none() {
        // 10 km/h until 3 m behind its 5 m body, then stand.
        let client = env.sumo().unwrap().traci().unwrap();
        let gap = client.exec(vehicle::lane_position("blocker")).await.unwrap()
            - 5.0
            - client.exec(vehicle::lane_position("ego")).await.unwrap();
        outcome = env.step(if gap > 3.0 { 1 } else { 0 }).await.unwrap().outcome;
    }
    assert_eq!(outcome.unwrap(), Outcome::Timeout { jammed: true });
    env.close().await.unwrap();
}

#[tokio::test(flavor = "current_thread")]
async fn a_forced_collision_ends_the_episode_as_a_collision_in_every_scenario() {
    for s in &catalog().scenarios {
        let (foe_route, ego_s, foe_s) = foe_for_ego(s).unwrap();
        let mut env = Env::new(EnvConfig::default());
        env.reset(s, None, 1).await.unwrap();
        // Drive at 30 km/h; a foe that ignores everyone reaches the crossing point when the ego does.
        let v = 30.0 / 3.6;
        let ego_to_crossing = s.ego.start_before_stop_line_m + ego_s;
        let accel_loss = v * v / (2.0 * 3.0); // distance lost to the 3 m/s² start: v²/2a
        let foe_start = s.net.edges[&foe_route[0]].length() - (ego_to_crossing + accel_loss - foe_s);
        // A foe edge shorter than the ego's way to the crossing: insert the foe later instead.
        let delay_steps = if foe_start < 0.0 { (-foe_start / v / 0.1).round() as usize } else { 0 };
        let foe = vehicle::Departure {
            type_id: "ego".into(),
            depart_pos: format!("{:.2}", foe_start.max(0.0)),
            depart_speed: format!("{v:.3}"),
            depart_lane: "best".into(),
            ..vehicle::Departure::on_route("foe_route")
        };
        env.sumo().unwrap().traci().unwrap().exec(route::add("foe_route", foe_route.clone())).await.unwrap();
        let mut outcome = None;
        let mut rewards = Vec::new();
        let mut foe_ready = false;
        for step in 0.. {
            if step == delay_steps {
                env.sumo().unwrap().traci().unwrap().exec(vehicle::add("foe", &foe)).await.unwrap();
            }
            if outcome.is_some() {
                break;
            }
            let r = env.step(3).await.unwrap();
            rewards.push(r.reward);
            outcome = r.outcome;
            if !foe_ready && step >= delay_steps {
                let client = env.sumo().unwrap().traci().unwrap();
                if client.exec(vehicle::ids()).await.unwrap().iter().any(|v| v == "foe") {
                    client.exec(vehicle::set_speed_mode("foe", 32)).await.unwrap();
                    client.exec(vehicle::set_speed("foe", v)).await.unwrap();
                    foe_ready = true;
                }
            }
        }
        match outcome.unwrap() {
            Outcome::Collision { other, .. } => assert_eq!(other, "foe", "{}", s.name),
            other => panic!("{}: {other:?} instead of a collision", s.name),
        }
        assert_eq!(*rewards.last().unwrap(), -50.0, "{}", s.name);
        assert!(rewards[..rewards.len() - 1].iter().all(|r| (0.0..=1.0).contains(r)), "{}", s.name);
        env.close().await.unwrap();
    }
}

#[tokio::test(flavor = "current_thread")]
async fn one_sumo_process_serves_every_episode_of_every_scenario() {
    let cat = catalog();
    let mut env = Env::new(EnvConfig::default());
    let mut pids = Vec::new();
    for seed in 1..=4 {
        let s = cat.get(if seed % 2 == 0 { "int-left" } else { "t-merge" }).unwrap();
        let (outcome, rewards, _) = run(&mut env, s, Some(Density::Dense), seed, 2).await;
        assert!(!rewards.is_empty() && !matches!(outcome, Outcome::Error { .. }), "seed {seed}: {outcome:?}");
        assert_eq!(env.scenario().unwrap().name, s.name);
        pids.push(env.sumo_pid().unwrap());
    }
    assert!(pids.windows(2).all(|w| w[0] == w[1]), "one SUMO process reused via load: {pids:?}");
    env.close().await.unwrap();
}

#[tokio::test(flavor = "current_thread")]
async fn same_seed_same_episode() {
    let cat = catalog();
    let s = cat.get("roundabout").unwrap();
    let mut env = Env::new(EnvConfig::default());
    let a = run(&mut env, s, Some(Density::Dense), 11, 2).await;
    let b = run(&mut env, s, Some(Density::Dense), 11, 2).await;
    assert_eq!(a, b);
    env.close().await.unwrap();
}

/// A decision holds its action for k steps and returns their summed reward: the same seed stepped
/// one step at a time gives the same rewards, and the reward terms (success bonus, price per
/// second) land on the right steps.
#[tokio::test(flavor = "current_thread")]
async fn a_decision_interval_sums_its_steps_rewards() {
    let cat = catalog();
    let s = cat.get("int-cross").unwrap();
    let reward = dqgat::env::RewardConfig {
        collision: -10.0,
        per_kmh: 0.01,
        success: 2.0,
        per_second: 0.5,
        ..dqgat::env::RewardConfig::default()
    };
    let config = EnvConfig { reward: reward.clone(), ..EnvConfig::default() };
    let mut single = Env::new(config.clone());
    let (outcome, rewards, speeds) = run(&mut single, s, None, 1, 4).await;
    assert_eq!(outcome, Outcome::Success);
    let expected: Vec<f64> = speeds.iter().map(|v| 0.01 * v - 0.05).collect();
    for (i, (r, e)) in rewards.iter().zip(&expected).enumerate() {
        let bonus = if i + 1 == rewards.len() { 2.0 } else { 0.0 };
        assert!((r - e - bonus).abs() < 1e-9, "step {i}: {r} vs {e} + {bonus}");
    }
    let mut decisions = Env::new(config);
    decisions.reset(s, None, 1).await.unwrap();
    let mut sums = Vec::new();
    loop {
        let (step, taken) = decisions.step_decision(4, 5).await.unwrap();
        sums.push((step.reward, taken));
        if step.outcome.is_some() {
            assert_eq!(step.outcome, Some(Outcome::Success));
            break;
        }
        assert_eq!(taken, 5, "only the last decision may be short");
    }
    let mut k = 0;
    for (i, (sum, taken)) in sums.iter().enumerate() {
        let want: f64 = rewards[k..k + *taken as usize].iter().sum();
        assert!((sum - want).abs() < 1e-9, "decision {i}: {sum} vs {want}");
        k += *taken as usize;
    }
    assert_eq!(k, rewards.len(), "the decisions cover the episode's steps");
    single.close().await.unwrap();
    decisions.close().await.unwrap();
}

/// The ego that froze past its stop line locked the junction for the rest of the episode at a
/// price of 0.05 per second (docs/RESULTS.md, "Blocking the box"): standing on a junction's
/// internal lane now costs `blocking_per_second` on top, and only there.
#[tokio::test(flavor = "current_thread")]
async fn an_ego_standing_inside_the_junction_pays_the_blocking_price() {
    let cat = catalog();
    let s = cat.get("int-cross").unwrap();
    let reward = dqgat::env::RewardConfig {
        collision: -10.0,
        per_kmh: 0.0,
        success: 0.0,
        per_second: 0.5,
        blocking_per_second: 3.0,
    };
    let mut env = Env::new(EnvConfig { reward, ..EnvConfig::default() });
    env.reset(s, None, 1).await.unwrap();
    let mut approach = 0;
    loop {
        let step = env.step(1).await.unwrap();
        assert!(step.outcome.is_none(), "the empty road ends before the junction: {:?}", step.outcome);
        if step.in_junction {
            break;
        }
        assert!((step.reward - -0.05).abs() < 1e-9, "on the approach: the time price only ({})", step.reward);
        approach += 1;
    }
    assert!(approach > 20, "the ego drove its approach before the junction ({approach} steps)");
    let mut standing = 0;
    for _ in 0..40 {
        let step = env.step(0).await.unwrap();
        assert!(step.in_junction, "stopping from 10 km/h keeps the ego inside the junction");
        if step.observation.scene.ego.speed < dqgat::env::BLOCKING_SPEED_MPS {
            assert!((step.reward - -0.35).abs() < 1e-9, "standing inside: (0.5 + 3) per s ({})", step.reward);
            standing += 1;
        }
    }
    assert!(standing >= 30, "the ego stood inside the junction ({standing} of 40 steps)");
    let outcome = loop {
        if let Some(o) = env.step(4).await.unwrap().outcome {
            break o;
        }
    };
    assert_eq!(outcome, Outcome::Success, "the empty junction lets the ego drive on");
    env.close().await.unwrap();
}
