//! Goal inference against the phase of the reach at which the link drops, on
//! virtual time (ignored: it needs data made by `tests/data/make_goal_eval.py`):
//!
//! ```sh
//! PYTHONPATH=tests .venv/bin/python remote_node/tests/data/make_goal_eval.py /tmp/goaleval
//! GOAL_EVAL_DIR=/tmp/goaleval SITUATION_WINDOWS=0.25,1 \
//!   cargo test -p remote_node --test goal_accuracy -- --ignored --nocapture
//! ```
//!
//! For every new demonstration (8 per receptacle) and every drop phase, the
//! operator replays the demonstration through the controller (heartbeat, teleop
//! commands, the simulated right arm following) and the heartbeat stops at that
//! fraction of the reach; for every model seed, the goal inferred at the switch
//! to autonomous (`autonomy::infer_goal` on the situation window of the arm's
//! record, as `Plan::new` does) is right when its end state's mean is nearest to
//! the demonstration's receptacle. One table per situation window (s; default
//! the node's 0.25).

mod common;

use std::collections::BTreeMap;
use std::path::PathBuf;

use baxter::{tip_position, Arm, NEUTRAL};
use common::*;
use hsmm::Model;
use remote_node::autonomy::{goal_posterior, infer_goal};
use remote_node::{Mode, Nanos, RemoteParams};
use serde::Deserialize;

#[derive(Deserialize)]
struct NewDemos {
    dt: f64,
    seeds: Vec<u64>,
    receptacles: BTreeMap<String, NewReceptacle>,
}

#[derive(Deserialize)]
struct NewReceptacle {
    mean_end_point_left: [f64; 3],
    demonstrations: Vec<Vec<[f64; 7]>>,
}

const PHASES: [f64; 7] = [0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8];

/// The right arm's positions, one every control period of 10 ms, from the start
/// to the tick that switches out of teleop, when the operator replays `demo` and
/// the heartbeat stops at `fraction` of the reach. (Teleop does not use the model,
/// so the controller runs without one and goes to hold at the switch; the goal is
/// then inferred from the windows of this record exactly as at the switch.)
fn arm_record(params: &RemoteParams, demo: &[[f64; 7]], dt: f64, fraction: f64) -> Vec<Vec<f64>> {
    let moving: Vec<usize> = (1..demo.len())
        .filter(|&i| (0..7).any(|j| (demo[i][j] - demo[i - 1][j]).abs() > 1e-9))
        .collect();
    let (first, last) = (moving[0], *moving.last().unwrap());
    let stop_index = first + ((last - first) as f64 * fraction) as usize;
    let t0: Nanos = 1_000 * MS;
    let start_play = t0 + 500 * MS;
    let dt_demo = (dt * 1e9) as Nanos;
    let stop_at = start_play + stop_index as Nanos * dt_demo;
    let mut c = controller(params, t0);
    let mut arm = SimArm::new(baxter::mirror_joints(&NEUTRAL));
    let mut trace = Trace::default();
    let mut record = Vec::new();
    let mut t = t0;
    while t < stop_at + 2_000 * MS {
        if t < stop_at && t.is_multiple_of(50 * MS) {
            c.handle_heartbeat(t);
        }
        if t >= start_play && t < stop_at {
            let i = ((t - start_play) / dt_demo) as usize;
            let v: Vec<f64> = if i > 0 {
                (0..7).map(|j| (demo[i][j] - demo[i - 1][j]) / dt).collect()
            } else {
                vec![0.0; 7]
            };
            c.handle_teleop_command(t, &joint_state(&left_names(), &demo[i], &v))
                .unwrap();
        }
        arm.step(0.01);
        c.handle_joint_state(t, &arm.state()).unwrap();
        record.push(arm.q.to_vec());
        if let Some(cmd) = poll(&mut c, t, &mut trace) {
            arm.held = Some(cmd);
        }
        if t > stop_at && c.mode() != Mode::Teleop {
            return record;
        }
        t += 10 * MS;
    }
    panic!("no switch out of teleop");
}

/// The receptacle whose mean demonstrated end point is nearest to where end
/// state `g`'s mean puts the left tip.
fn receptacle_of(model: &Model, new: &NewDemos, g: usize) -> String {
    let mu: [f64; 7] = model.means[g].as_slice().try_into().unwrap();
    let p = tip_position(Arm::Left, &mu);
    let d = |r: &NewReceptacle| (p - nalgebra::Point3::from(r.mean_end_point_left)).norm();
    new.receptacles
        .iter()
        .min_by(|a, b| d(a.1).partial_cmp(&d(b.1)).unwrap())
        .unwrap()
        .0
        .clone()
}

/// The last `span` seconds of `record` (one sample every `dt`), as the
/// controller's history resamples it.
fn last(record: &[Vec<f64>], span: f64, dt: f64) -> Vec<Vec<f64>> {
    if span <= 0.0 {
        return Vec::new();
    }
    let n = ((span / dt + 1e-9).floor() as usize + 1).min(record.len());
    record[record.len() - n..].to_vec()
}

#[test]
#[ignore = "needs GOAL_EVAL_DIR (tests/data/make_goal_eval.py); minutes"]
fn goal_accuracy_against_drop_phase() {
    let dir = PathBuf::from(std::env::var("GOAL_EVAL_DIR").expect("GOAL_EVAL_DIR"));
    let params = RemoteParams::default();
    let windows: Vec<f64> = std::env::var("SITUATION_WINDOWS")
        .unwrap_or_else(|_| params.situation_window.to_string())
        .split(',')
        .map(|w| {
            w.trim()
                .parse()
                .expect("SITUATION_WINDOWS: seconds, comma separated")
        })
        .collect();
    let new: NewDemos =
        serde_json::from_str(&std::fs::read_to_string(dir.join("new.json")).unwrap()).unwrap();
    let settings = params.validate().unwrap();
    // records[receptacle][demo][phase]
    let records: BTreeMap<&String, Vec<Vec<Vec<Vec<f64>>>>> = new
        .receptacles
        .iter()
        .map(|(name, rec)| {
            let per_demo = rec
                .demonstrations
                .iter()
                .map(|demo| {
                    PHASES
                        .iter()
                        .map(|&p| arm_record(&params, demo, new.dt, p))
                        .collect()
                })
                .collect();
            (name, per_demo)
        })
        .collect();
    let models: Vec<(u64, remote_node::PreparedModel, Model)> = new
        .seeds
        .iter()
        .map(|&seed| {
            let json = std::fs::read_to_string(dir.join(format!("model_seed{seed}.json"))).unwrap();
            let model = Model::from_json(&json).unwrap();
            let prepared = remote_node::model_cache::prepare(model.clone(), &settings).unwrap();
            (seed, prepared, model)
        })
        .collect();
    for &window in &windows {
        println!("situation_window {window} s: goal right / new demonstrations, by drop phase");
        print!("| model seed |");
        PHASES.iter().for_each(|p| print!(" {:.0} % |", p * 100.0));
        println!();
        let mut sums = vec![0; PHASES.len()];
        let mut all = 0;
        for (seed, prepared, model) in &models {
            let receptacle_of = |g: usize| receptacle_of(model, &new, g);
            let dt = prepared.model.dt;
            let mut right = vec![0; PHASES.len()];
            let mut total = 0;
            for (name, per_demo) in &records {
                for per_phase in per_demo {
                    total += 1;
                    for (k, record) in per_phase.iter().enumerate() {
                        let (_, goal) = infer_goal(prepared, &last(record, window, dt)).unwrap();
                        if goal.is_some_and(|g| receptacle_of(g.state) == **name) {
                            right[k] += 1;
                        }
                    }
                }
            }
            print!("| {seed} |");
            for (k, r) in right.iter().enumerate() {
                print!(" {r}/{total} |");
                sums[k] += r;
            }
            all += total;
            println!();
        }
        print!("| all |");
        sums.iter().for_each(|r| print!(" {r}/{all} |"));
        println!();
    }
}

/// Drop phases of the calibration: 0.1 … 0.9 of the reach.
const CALIBRATION_PHASES: [f64; 9] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9];

/// Edges of the reliability diagram's bins of the top goal probability.
const BINS: [f64; 6] = [0.0, 0.5, 0.7, 0.9, 0.99, 1.0 + 1e-12];

fn env_list(key: &str, default: &str) -> Vec<f64> {
    std::env::var(key)
        .unwrap_or_else(|_| default.into())
        .split(',')
        .map(|w| w.trim().parse().expect("comma-separated numbers"))
        .collect()
}

/// The calibration of the goal posterior (issue 12): for every evidence weight
/// (`GOAL_WEIGHTS`) and goal window (`GOAL_WINDOWS`, s), the reliability diagram
/// (top goal probability against how often that goal was right, binned) and,
/// for every confidence threshold (`GOAL_CONFIDENCES`), the outcome of the gate
/// per drop phase: committed to the right goal, to a wrong one, or waited.
///
/// ```sh
/// GOAL_EVAL_DIR=/tmp/ge GOAL_WEIGHTS=1,0.1,0.05 GOAL_WINDOWS=1 GOAL_CONFIDENCES=0.9 \
///   cargo test --release -p remote_node --test goal_accuracy goal_calibration -- --ignored --nocapture
/// ```
///
/// With `GOAL_CALIBRATION_OUT=F` the same figures are written to `F` as JSON
/// (`research/reliability.py` draws the reliability diagram from it).
#[test]
#[ignore = "needs GOAL_EVAL_DIR (tests/data/make_goal_eval.py); minutes"]
fn goal_calibration() {
    let dir = PathBuf::from(std::env::var("GOAL_EVAL_DIR").expect("GOAL_EVAL_DIR"));
    let defaults = RemoteParams::default();
    let weights = env_list("GOAL_WEIGHTS", &defaults.goal_evidence_weight.to_string());
    let windows = env_list("GOAL_WINDOWS", &defaults.goal_window.to_string());
    let thresholds = env_list("GOAL_CONFIDENCES", &defaults.goal_confidence.to_string());
    let new: NewDemos =
        serde_json::from_str(&std::fs::read_to_string(dir.join("new.json")).unwrap()).unwrap();
    let settings = defaults.validate().unwrap();
    let (params, dt) = (&defaults, new.dt);
    let records: Vec<(&String, Vec<Vec<Vec<f64>>>)> = new
        .receptacles
        .iter()
        .flat_map(|(name, rec)| {
            rec.demonstrations.iter().map(move |demo| {
                let per_phase = CALIBRATION_PHASES
                    .iter()
                    .map(|&p| arm_record(params, demo, dt, p))
                    .collect();
                (name, per_phase)
            })
        })
        .collect();
    let models: Vec<(remote_node::PreparedModel, Model)> = new
        .seeds
        .iter()
        .map(|&seed| {
            let json = std::fs::read_to_string(dir.join(format!("model_seed{seed}.json"))).unwrap();
            let model = Model::from_json(&json).unwrap();
            let prepared = remote_node::model_cache::prepare(model.clone(), &settings).unwrap();
            (prepared, model)
        })
        .collect();
    let mut json = Vec::new();
    for &window in &windows {
        for &weight in &weights {
            // (top probability, right) per phase.
            let mut outcomes: Vec<Vec<(f64, bool)>> = vec![vec![]; CALIBRATION_PHASES.len()];
            for (prepared, model) in &models {
                let receptacle_of = |g: usize| receptacle_of(model, &new, g);
                for (name, per_phase) in &records {
                    for (k, record) in per_phase.iter().enumerate() {
                        let w = last(record, window, prepared.model.dt);
                        let posterior = goal_posterior(prepared, &w, weight).unwrap();
                        let (g, p) = posterior[0];
                        outcomes[k].push((p, receptacle_of(g) == **name));
                    }
                }
            }
            let all: Vec<(f64, bool)> = outcomes.iter().flatten().copied().collect();
            let brier: f64 = all
                .iter()
                .map(|(p, r)| (p - if *r { 1.0 } else { 0.0 }).powi(2))
                .sum::<f64>()
                / all.len() as f64;
            println!(
                "\ngoal_window {window} s, goal_evidence_weight {weight}: {} cases, Brier {brier:.3}",
                all.len()
            );
            println!("| top goal probability | cases | mean predicted | right |");
            println!("|---|---|---|---|");
            let mut bins = Vec::new();
            for b in BINS.windows(2) {
                let inside: Vec<&(f64, bool)> = all
                    .iter()
                    .filter(|(p, _)| *p >= b[0] && *p < b[1])
                    .collect();
                if inside.is_empty() {
                    continue;
                }
                let mean = inside.iter().map(|(p, _)| p).sum::<f64>() / inside.len() as f64;
                let right = inside.iter().filter(|(_, r)| *r).count();
                bins.push(serde_json::json!({
                    "lo": b[0], "hi": b[1].min(1.0), "cases": inside.len(),
                    "mean_predicted": mean, "right": right,
                }));
                println!(
                    "| [{:.2}, {:.2}) | {} | {mean:.3} | {right} ({:.0} %) |",
                    b[0],
                    b[1].min(1.0),
                    inside.len(),
                    100.0 * right as f64 / inside.len() as f64
                );
            }
            json.push(serde_json::json!({
                "goal_window": window, "goal_evidence_weight": weight,
                "cases": all.len(), "brier": brier, "bins": bins,
            }));
            for &theta in &thresholds {
                println!("goal_confidence {theta}: committed right / committed wrong / waited, by drop phase");
                print!("|");
                CALIBRATION_PHASES
                    .iter()
                    .for_each(|p| print!(" {:.0} % |", p * 100.0));
                println!(" all |");
                let (mut r_all, mut w_all, mut h_all) = (0, 0, 0);
                print!("|");
                for per in &outcomes {
                    let right = per.iter().filter(|(p, r)| *p >= theta && *r).count();
                    let wrong = per.iter().filter(|(p, r)| *p >= theta && !*r).count();
                    let wait = per.len() - right - wrong;
                    print!(" {right}/{wrong}/{wait} |");
                    r_all += right;
                    w_all += wrong;
                    h_all += wait;
                }
                println!(" {r_all}/{w_all}/{h_all} |");
            }
        }
    }
    if let Ok(path) = std::env::var("GOAL_CALIBRATION_OUT") {
        let text = serde_json::to_string_pretty(&json).unwrap();
        std::fs::write(&path, text).expect("GOAL_CALIBRATION_OUT: cannot write");
    }
}
