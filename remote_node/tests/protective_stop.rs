//! A dead link in teleop, on virtual time (issue 20, item 5): when the
//! operator's commands and heartbeats stop together at a random phase of a
//! random motion, the command goes stale `command_timeout` later and the arm
//! makes a protective stop of its own — the tip (FK of the reference, the
//! command the arm is sent) stops within `protective_stop.tip_distance` (2 cm)
//! of where it was when the command went stale, within the velocity limits and
//! the protective decelerations, and it never moves back towards the stale
//! command's pose: it holds where it stopped.

#![allow(clippy::needless_range_loop)] // joints indexed across several arrays

mod common;

use baxter::{mirror_joints, tip_position, Arm, JointVector, NEUTRAL, VELOCITY_LIMITS};
use common::*;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use remote_node::{Mode, Nanos, RemoteParams};

/// The operator's motion: on every joint `q = q₀ + A·(sin(ωt + φ) − sin φ)`,
/// peak speed `A·ω` within the joint's velocity limit.
#[derive(Debug, Clone)]
struct Motion {
    amplitude: [f64; 7],
    omega: [f64; 7],
    phase: [f64; 7],
}

impl Motion {
    /// Peak speeds up to `fraction` of each joint's velocity limit.
    fn random(rng: &mut impl Rng, fraction: f64) -> Self {
        let mut m = Motion {
            amplitude: [0.0; 7],
            omega: [0.0; 7],
            phase: [0.0; 7],
        };
        for i in 0..7 {
            let peak = rng.random_range(-fraction..fraction) * VELOCITY_LIMITS[i];
            m.omega[i] = rng.random_range(1.5..4.0);
            m.amplitude[i] = peak / m.omega[i];
            m.phase[i] = rng.random_range(0.0..std::f64::consts::TAU);
        }
        m
    }

    /// Operator-arm (left) positions and velocities `s` seconds in.
    fn at(&self, s: f64) -> (JointVector, JointVector) {
        let mut q = NEUTRAL;
        let mut v = [0.0; 7];
        for i in 0..7 {
            let (a, w, p) = (self.amplitude[i], self.omega[i], self.phase[i]);
            q[i] += a * ((w * s + p).sin() - p.sin());
            v[i] = a * w * (w * s + p).cos();
        }
        (q, v)
    }
}

/// What one cut did.
#[derive(Debug)]
struct Cut {
    /// Farthest the tip went from where it was when the command went stale, m.
    run_on: f64,
    /// The largest decrease of the tip's distance to the stale command's pose
    /// after it had increased, once the stop began, m (0: no reversal; a
    /// decrease before any increase is the arm running on towards a pose it
    /// lagged behind).
    reversal: f64,
    /// Largest |Δẋ|/T over the run as a fraction of each joint's protective
    /// deceleration, and largest |ẋ| as a fraction of the velocity limit.
    accel_ratio: f64,
    speed_ratio: f64,
    /// A joint's velocity turned against its direction at the start of the stop.
    turned: bool,
    /// Moved after having come to rest in the stop, rad.
    moved_after_rest: f64,
    /// The mode at the end (hold: no model, the link is lost).
    end_mode: Mode,
}

fn tip(q: &[f64]) -> nalgebra::Point3<f64> {
    let mut j = [0.0; 7];
    j.copy_from_slice(q);
    tip_position(Arm::Right, &j)
}

/// Heartbeats every 50 ms and commands (with velocities) every 10 ms until
/// `cut` s after the start, then nothing; the simulated right arm follows the
/// reference. `decel`: the decelerations the run is checked against.
fn run(params: &RemoteParams, motion: &Motion, cut: f64, decel: &[f64; 7]) -> Cut {
    let t0: Nanos = 1_000 * MS;
    let mut c = controller(params, t0);
    let mut arm = SimArm::new(mirror_joints(&NEUTRAL));
    let mut trace = Trace::default();
    let cut_at = t0 + (cut * 1e9) as Nanos;
    let end = cut_at + 1_500 * MS;
    let timeout = (params.command_timeout * 1e9) as Nanos;
    let period = 0.01;
    let vlim: Vec<f64> = VELOCITY_LIMITS
        .iter()
        .map(|v| v * params.velocity_scale)
        .collect();
    let mut last_command: Option<(Nanos, JointVector)> = None;
    let mut previous: Option<(Vec<f64>, Vec<f64>)> = None;
    // From the first stale tick: the tip where the stop began, the velocity
    // then, the stale pose's tip.
    let mut stop: Option<(nalgebra::Point3<f64>, Vec<f64>, nalgebra::Point3<f64>)> = None;
    let mut out = Cut {
        run_on: 0.0,
        reversal: 0.0,
        accel_ratio: 0.0,
        speed_ratio: 0.0,
        turned: false,
        moved_after_rest: 0.0,
        end_mode: Mode::Waiting,
    };
    let mut rest: Option<Vec<f64>> = None;
    let (mut farthest_from_stale, mut previous_d, mut moved_away) = (0.0f64, None::<f64>, false);
    let mut t = t0;
    while t < end {
        if t < cut_at {
            if (t - t0).is_multiple_of(50 * MS) {
                c.handle_heartbeat(t);
            }
            let (q, v) = motion.at((t - t0) as f64 * 1e-9);
            c.handle_teleop_command(t, &joint_state(&left_names(), &q, &v))
                .unwrap();
            last_command = Some((t, mirror_joints(&q)));
        }
        arm.step(period);
        c.handle_joint_state(t, &arm.state()).unwrap();
        if let Some(cmd) = poll(&mut c, t, &mut trace) {
            arm.held = Some(cmd);
        }
        let Some(r) = c.reference() else {
            t += 10 * MS;
            continue;
        };
        let (x, v): (Vec<f64>, Vec<f64>) =
            (r.x.iter().copied().collect(), r.v.iter().copied().collect());
        for i in 0..7 {
            out.speed_ratio = out.speed_ratio.max(v[i].abs() / vlim[i]);
        }
        if let Some((_, pv)) = &previous {
            for i in 0..7 {
                out.accel_ratio = out
                    .accel_ratio
                    .max((v[i] - pv[i]).abs() / period / decel[i]);
            }
        }
        let (sent_at, stale_pose) = last_command.expect("commands from the start");
        let stale = t.saturating_sub(sent_at) > timeout;
        if stale && stop.is_none() {
            // The stop begins at this tick: from the reference of the tick before.
            let (px, pv) = previous.clone().expect("a tick before");
            stop = Some((tip(&px), pv, tip(&stale_pose)));
        }
        if let Some((start, v0, stale_tip)) = &stop {
            let p = tip(&x);
            out.run_on = out.run_on.max((p - start).norm());
            for i in 0..7 {
                if v[i] * v0[i] < -1e-12 {
                    out.turned = true;
                }
            }
            let d = (p - stale_tip).norm();
            // Moving towards the stale pose is the run-on (the arm may lag
            // behind the operator); moving back to it after moving away is a
            // reversal.
            if previous_d.is_some_and(|pd| d > pd) {
                moved_away = true;
            }
            if moved_away {
                farthest_from_stale = farthest_from_stale.max(d);
                out.reversal = out.reversal.max(farthest_from_stale - d);
            }
            previous_d = Some(d);
            match &rest {
                None if v.iter().all(|w| *w == 0.0) => rest = Some(x.clone()),
                Some(at) => {
                    for i in 0..7 {
                        out.moved_after_rest = out.moved_after_rest.max((x[i] - at[i]).abs());
                    }
                }
                None => {}
            }
        }
        previous = Some((x, v));
        t += 10 * MS;
    }
    out.end_mode = c.mode();
    out
}

/// The protective decelerations the runs are checked against (the defaults of
/// `protective_stop.deceleration`).
const DECELERATION: [f64; 7] = [8.0, 8.0, 8.0, 8.0, 16.0, 16.0, 16.0];
/// `protective_stop.tip_distance`'s default, m.
const TIP_DISTANCE: f64 = 0.02;

/// How far the tip may come back towards the stale pose while no joint turns,
/// m. The stop brakes each joint in its own direction (joint space), and the
/// tip's curved path can then bring it a little nearer a point it had moved
/// away from: 14.5 µm in the worst case found (seed 3408439646920815339, kept
/// in the regressions file). 0.1 mm is below what the tip can be told apart by
/// (a 14-bit joint encoder is 0.38 mrad, about 0.4 mm at the tip); a real
/// return to the stale pose is centimetres and turns a joint, checked apart.
const REVERSAL_TOLERANCE: f64 = 1e-4;

fn check(cut: &Cut) -> Result<(), String> {
    if cut.run_on > TIP_DISTANCE {
        return Err(format!("tip ran on {:.4} m (> {TIP_DISTANCE})", cut.run_on));
    }
    if cut.reversal > REVERSAL_TOLERANCE {
        return Err(format!(
            "moved back {:.2e} m towards the stale pose",
            cut.reversal
        ));
    }
    if cut.turned {
        return Err("a joint turned back in the stop".into());
    }
    if cut.moved_after_rest > 0.0 {
        return Err(format!(
            "moved {:.2e} rad after coming to rest",
            cut.moved_after_rest
        ));
    }
    if cut.accel_ratio > 1.0 + 1e-9 {
        return Err(format!(
            "|Δẋ|/T at {:.3} of the protective deceleration",
            cut.accel_ratio
        ));
    }
    if cut.speed_ratio > 1.0 + 1e-9 {
        return Err(format!("speed at {:.3} of the limit", cut.speed_ratio));
    }
    if cut.end_mode != Mode::Hold {
        return Err(format!("ends in {:?}, not hold", cut.end_mode));
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Any motion within the velocity limits, cut at any phase.
    #[test]
    fn a_dead_link_stops_the_tip_within_2_cm_and_never_reverses(
        seed in any::<u64>(),
        cut in 0.5f64..2.5,
    ) {
        let motion = Motion::random(&mut ChaCha8Rng::seed_from_u64(seed), 0.8);
        let params = RemoteParams::default();
        let result = run(&params, &motion, cut, &DECELERATION);
        prop_assert!(check(&result).is_ok(), "{:?}: {result:?}", check(&result));
    }
}

/// The figures of docs/sessions.md: 20 cuts at random phases of random
/// motions (seed 20), peak joint speeds up to 30 % (moderate) and 80 % (fast)
/// of the velocity limits: the run-on's median and maximum and the largest
/// move back towards the stale pose.
#[test]
fn twenty_cuts() {
    let params = RemoteParams::default();
    let mut failed = 0;
    for (name, fraction) in [("moderate", 0.3), ("fast", 0.8)] {
        let mut rng = ChaCha8Rng::seed_from_u64(20);
        let mut run_on = Vec::new();
        let (mut reversal, mut reversed) = (0.0f64, 0);
        for _ in 0..20 {
            let motion = Motion::random(&mut rng, fraction);
            let cut = rng.random_range(0.5..2.5);
            let r = run(&params, &motion, cut, &DECELERATION);
            run_on.push(r.run_on);
            reversal = reversal.max(r.reversal);
            if r.reversal > 1e-9 || r.turned {
                reversed += 1;
            }
            if let Err(e) = check(&r) {
                println!("{name}: {e}");
                failed += 1;
            }
        }
        run_on.sort_by(f64::total_cmp);
        let p50 = (run_on[9] + run_on[10]) / 2.0;
        let max = run_on[19];
        println!(
            "{name}, 20 cuts: run-on p50 {:.2} cm, max {:.2} cm; {reversed} of 20 moved back \
             towards the stale pose, at most {:.2} cm",
            p50 * 100.0,
            max * 100.0,
            reversal * 100.0
        );
    }
    assert_eq!(failed, 0);
}

/// What the teleop speed cap costs: the hot-stab held-out demonstrations played
/// as teleop commands, the tip gap between the reference and the mirrored
/// command at every tick (mean, max, m), and the demonstration's fastest tip, m/s.
fn teleop_lag(params: &RemoteParams, name: &str) -> (f64, f64, f64) {
    let check = hotstab_check();
    let demo = &check.receptacles[name].held_out;
    let t0: Nanos = 1_000 * MS;
    let start_play = t0 + 500 * MS;
    let dt_demo = (check.dt * 1e9) as Nanos;
    let end = start_play + demo.len() as Nanos * dt_demo;
    let mut c = controller(params, t0);
    let mut arm = SimArm::new(mirror_joints(&NEUTRAL));
    let mut trace = Trace::default();
    let (mut gaps, mut fastest) = (Vec::new(), 0.0f64);
    let mut t = t0;
    while t < end {
        if t.is_multiple_of(50 * MS) {
            c.handle_heartbeat(t);
        }
        let mut target = None;
        if t >= start_play {
            let i = ((t - start_play) / dt_demo) as usize;
            let v: Vec<f64> = if i > 0 {
                (0..7)
                    .map(|j| (demo[i][j] - demo[i - 1][j]) / check.dt)
                    .collect()
            } else {
                vec![0.0; 7]
            };
            if i > 0 {
                let q = mirror_joints(&demo[i]);
                let p = mirror_joints(&demo[i - 1]);
                fastest = fastest.max((tip(&q) - tip(&p)).norm() / check.dt);
            }
            c.handle_teleop_command(t, &joint_state(&left_names(), &demo[i], &v))
                .unwrap();
            target = Some(mirror_joints(&demo[i]));
        }
        arm.step(0.01);
        c.handle_joint_state(t, &arm.state()).unwrap();
        if let Some(cmd) = poll(&mut c, t, &mut trace) {
            arm.held = Some(cmd);
        }
        if let (Some(q), Some(r)) = (target, c.reference()) {
            let x: Vec<f64> = r.x.iter().copied().collect();
            gaps.push((tip(&x) - tip(&q)).norm());
        }
        t += 10 * MS;
    }
    let mean = gaps.iter().sum::<f64>() / gaps.len() as f64;
    (mean, gaps.iter().copied().fold(0.0, f64::max), fastest)
}

#[test]
fn what_the_speed_cap_costs_in_teleop() {
    let capped = RemoteParams::default();
    let uncapped = RemoteParams {
        protective_tip_distance: 1.0,
        ..RemoteParams::default()
    };
    for name in ["A", "B", "C"] {
        let (m0, x0, fastest) = teleop_lag(&uncapped, name);
        let (m1, x1, _) = teleop_lag(&capped, name);
        println!(
            "receptacle {name}: fastest tip {fastest:.2} m/s; teleop tip gap mean/max \
             {:.2}/{:.2} cm with tip_distance 1 m, {:.2}/{:.2} cm with 0.02 m",
            m0 * 100.0,
            x0 * 100.0,
            m1 * 100.0,
            x1 * 100.0
        );
    }
}
