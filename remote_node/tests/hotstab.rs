//! Known answers on virtual time: the hot-stab model (fixture, learned from the
//! seed-1 demonstrations), an operator replaying a held-out demonstration to each
//! receptacle, the heartbeat lost mid-reach; the right gripper must end within
//! 1 cm of the mirrored mean demonstrated end point.

mod common;

use baxter::{tip_position, Arm, NEUTRAL};
use common::*;
use remote_node::{CommandMode, Generation, Mode, Nanos, RemoteParams};

struct Outcome {
    error_cm: f64,
    /// Distance of the tip from where the tracked end state's mean puts it.
    settle_mm: f64,
    switch_latency_ms: f64,
    goal: Option<usize>,
    finished_at_s: f64,
    /// The status' reason when it stopped.
    reason: String,
    /// The tip's distance to every receptacle's mirrored end point, cm.
    distances_cm: Vec<(String, f64)>,
}

/// Replays the held-out demonstration to `name` as the operator, the heartbeat
/// stopping at `fraction` of the reach, and runs until the controller holds (or
/// 40 s).
fn run(params: &RemoteParams, name: &str, fraction: f64) -> Outcome {
    let check = hotstab_check();
    let rec = &check.receptacles[name];
    let demo = &rec.held_out;
    let moving: Vec<usize> = (1..demo.len())
        .filter(|&i| (0..7).any(|j| (demo[i][j] - demo[i - 1][j]).abs() > 1e-9))
        .collect();
    let (first, last) = (moving[0], *moving.last().unwrap());
    let stop_index = first + ((last - first) as f64 * fraction) as usize;

    let t0: Nanos = 1_000 * MS;
    let start_play = t0 + 500 * MS;
    let dt_demo = (check.dt * 1e9) as Nanos;
    let stop_at = start_play + stop_index as Nanos * dt_demo;
    let mut c = controller(params, t0);
    c.handle_model(t0, &hotstab_message())
        .expect("fixture model accepted");
    let mut arm = SimArm::new(baxter::mirror_joints(&NEUTRAL));

    let mut trace = Trace::default();
    let mut last_heartbeat = 0;
    let mut finished_at = None;
    let mut t = t0;
    while t < t0 + 40_000 * MS {
        if t < stop_at && t.is_multiple_of(50 * MS) {
            c.handle_heartbeat(t);
            last_heartbeat = t;
        }
        if t >= start_play && t < stop_at {
            let i = ((t - start_play) / dt_demo) as usize;
            let v: Vec<f64> = if i > 0 {
                (0..7)
                    .map(|j| (demo[i][j] - demo[i - 1][j]) / check.dt)
                    .collect()
            } else {
                vec![0.0; 7]
            };
            c.handle_teleop_command(t, &joint_state(&left_names(), &demo[i], &v))
                .unwrap();
        }
        arm.step(0.01);
        c.handle_joint_state(t, &arm.state()).unwrap();
        if let Some(cmd) = poll(&mut c, t, &mut trace) {
            arm.held = Some(cmd);
        }
        if t > stop_at && c.mode() == Mode::Hold {
            finished_at = Some(t);
            break;
        }
        t += 10 * MS;
    }
    let switch = trace
        .statuses
        .iter()
        .find(|s| s.at > t0 && matches!(s.mode, Mode::Autonomous | Mode::Hold))
        .expect("left teleop");
    let goal = trace
        .statuses
        .iter()
        .rev()
        .find_map(|s| s.goal.map(|g| g.state));
    let end = tip_position(Arm::Right, &arm.q);
    let [x, y, z] = rec.mean_end_point_left;
    let want = nalgebra::Point3::new(x, -y, z);
    let settle_mm = c.plan().map_or(f64::NAN, |p| {
        let last = *p.states().last().unwrap();
        let mu: [f64; 7] = p.model().model.means[last].as_slice().try_into().unwrap();
        1000.0 * (tip_position(Arm::Right, &mu) - end).norm()
    });
    let distances_cm = check
        .receptacles
        .iter()
        .map(|(n, r)| {
            let [x, y, z] = r.mean_end_point_left;
            (
                n.clone(),
                100.0 * (end - nalgebra::Point3::new(x, -y, z)).norm(),
            )
        })
        .collect();
    Outcome {
        reason: trace
            .statuses
            .last()
            .map_or(String::new(), |s| s.reason.clone()),
        distances_cm,
        settle_mm,
        error_cm: 100.0 * (end - want).norm(),
        switch_latency_ms: (switch.at - last_heartbeat) as f64 / 1e6,
        goal,
        finished_at_s: finished_at.map_or(f64::INFINITY, |f| (f - stop_at) as f64 / 1e9),
    }
}

/// The end states whose mean is nearest to each receptacle's end point.
fn end_states_of(name: &str) -> Vec<usize> {
    let model = hotstab_model();
    let check = hotstab_check();
    model
        .end_states()
        .into_iter()
        .filter(|&g| {
            let mu: [f64; 7] = model.means[g].as_slice().try_into().unwrap();
            let p = tip_position(Arm::Left, &mu);
            let nearest = check
                .receptacles
                .iter()
                .min_by(|a, b| {
                    let d = |r: &common::Receptacle| {
                        (p - nalgebra::Point3::from(r.mean_end_point_left)).norm()
                    };
                    d(a.1).partial_cmp(&d(b.1)).unwrap()
                })
                .unwrap();
            nearest.0 == name
        })
        .collect()
}

fn check_all(params: &RemoteParams, label: &str, fractions: &[f64], goal_of: impl Fn(&str) -> i64) {
    let mut failures = Vec::new();
    for name in ["A", "B", "C"] {
        for &fraction in fractions {
            let params = RemoteParams {
                goal: goal_of(name),
                ..params.clone()
            };
            let o = run(&params, name, fraction);
            println!(
                "{label} {name} stop at {fraction}: end error {:.2} cm ({:.2} mm from the end state's mean), switch {:.0} ms after the last heartbeat, goal {:?}, done {:.1} s after",
                o.error_cm, o.settle_mm, o.switch_latency_ms, o.goal, o.finished_at_s
            );
            // timeout 0.5 s + one 10 ms period.
            if !o.finished_at_s.is_finite()
                || o.error_cm >= 1.0
                || o.switch_latency_ms > 510.0 + 1e-6
            {
                failures.push(format!("{name} {fraction}"));
            }
        }
    }
    assert!(failures.is_empty(), "{label}: {failures:?}");
}

/// Inferred goals committed to whatever their probability (`goal_confidence`
/// at its floor): the reproduction itself, late enough in the reach for the
/// arm's own motion to tell the receptacles apart (see docs/goals.md for how
/// early that is).
fn ungated() -> RemoteParams {
    RemoteParams {
        goal_confidence: 1e-6,
        ..RemoteParams::default()
    }
}

#[test]
fn stochastic_reproductions_reach_every_receptacle() {
    check_all(&ungated(), "stochastic", &[0.6, 0.7, 0.8], |_| -1);
}

#[test]
fn deterministic_reproductions_reach_every_receptacle() {
    let params = RemoteParams {
        generation: Generation::Deterministic,
        ..ungated()
    };
    check_all(&params, "deterministic", &[0.6, 0.7, 0.8], |_| -1);
}

#[test]
fn velocity_mode_reaches_every_receptacle() {
    let params = RemoteParams {
        command_mode: CommandMode::Velocity,
        ..ungated()
    };
    check_all(&params, "velocity", &[0.7], |_| -1);
}

/// With the default gate, a drop anywhere in the reach (goal not given, no
/// intent) either finishes at the right receptacle within 1 cm or holds with
/// "goal uncertain" in the status — never at, or on the way into, another
/// receptacle (issue 12).
#[test]
fn the_default_gate_never_finishes_at_a_wrong_receptacle() {
    let params = RemoteParams::default();
    let (mut done, mut waited) = (0, 0);
    let mut failures = Vec::new();
    for name in ["A", "B", "C"] {
        for fraction in [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9] {
            let o = run(&params, name, fraction);
            let own = o.distances_cm.iter().find(|(n, _)| n == name).unwrap().1;
            let nearest_other = o
                .distances_cm
                .iter()
                .filter(|(n, _)| n != name)
                .map(|(_, d)| *d)
                .fold(f64::INFINITY, f64::min);
            println!(
                "{name} {fraction}: {own:.2} cm from {name}, {nearest_other:.1} cm from the nearest other; {}",
                o.reason
            );
            if o.reason.starts_with("goal uncertain") {
                waited += 1;
                // Holding where the shared motion is, not near another receptacle.
                if nearest_other < 5.0 {
                    failures.push(format!(
                        "{name} {fraction}: waited {nearest_other:.1} cm from another receptacle"
                    ));
                }
            } else if own < 1.0 && o.finished_at_s.is_finite() {
                done += 1;
            } else {
                failures.push(format!(
                    "{name} {fraction}: {own:.2} cm from {name}: {}",
                    o.reason
                ));
            }
        }
    }
    println!("finished {done}, waited {waited}");
    assert!(failures.is_empty(), "{failures:?}");
    assert!(done > 0, "the gate never commits");
}

/// With the goal set explicitly, the motion can be taken over early.
#[test]
fn an_explicit_goal_is_reached_from_early_on() {
    check_all(
        &RemoteParams::default(),
        "explicit goal",
        &[0.1, 0.3],
        |name| end_states_of(name)[0] as i64,
    );
}

/// The cached goal probabilities agree with `hsmm`'s.
#[test]
fn cached_goal_probabilities_agree_with_hsmm() {
    let settings = RemoteParams::default().validate().unwrap();
    let prepared = remote_node::model_cache::prepare(hotstab_model(), &settings).unwrap();
    let check = hotstab_check();
    let demo = &check.receptacles["B"].held_out;
    for end in [30, 150, 300, 420] {
        let window: Vec<Vec<f64>> = demo[end - 25..end]
            .iter()
            .map(|q| baxter::mirror_joints(q).to_vec())
            .collect();
        let s = prepared.generator.situation(&window).unwrap();
        let ours = prepared.situation_goals(&s);
        let theirs = prepared.generator.situation_goals(&s);
        assert_eq!(ours.len(), theirs.len());
        for ((g, p), (h, q)) in ours.iter().zip(&theirs) {
            assert_eq!(g, h);
            assert!((p - q).abs() < 1e-9, "{p} vs {q}");
        }
    }
}
