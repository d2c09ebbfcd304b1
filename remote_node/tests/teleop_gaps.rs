//! Teleop across gaps in the command stream, on virtual time (issue 11): a
//! command older than `command_timeout` is stale — the arm comes to rest on its
//! pose instead of running on with its velocity — and the tracking law does not
//! wind up across a gap (no overshoot when the commands come back far ahead).

mod common;

use baxter::NEUTRAL;
use common::*;
use proptest::prelude::*;
use remote_node::{Mode, Nanos, RemoteController, RemoteParams};

/// Joint s0, where the limits are 1.5 rad/s and 2 rad/s².
const JOINT: usize = 0;
const A_MAX: f64 = 2.0;

/// The operator's motion on one joint: from `NEUTRAL` by `distance` rad, at
/// `speed` rad/s with `A_MAX` ramps (a trapezoid), then at rest.
#[derive(Debug, Clone, Copy)]
struct Move {
    distance: f64,
    speed: f64,
}

impl Move {
    /// Position offset and velocity at `t` seconds after the start.
    fn at(&self, t: f64) -> (f64, f64) {
        let ramp = self.speed / A_MAX;
        let ramp_dist = 0.5 * A_MAX * ramp * ramp;
        let cruise = (self.distance - 2.0 * ramp_dist) / self.speed;
        assert!(cruise >= 0.0, "move too short for its speed");
        if t <= 0.0 {
            (0.0, 0.0)
        } else if t < ramp {
            (0.5 * A_MAX * t * t, A_MAX * t)
        } else if t < ramp + cruise {
            (ramp_dist + self.speed * (t - ramp), self.speed)
        } else if t < 2.0 * ramp + cruise {
            let s = t - ramp - cruise;
            (
                ramp_dist + self.speed * cruise + self.speed * s - 0.5 * A_MAX * s * s,
                self.speed - A_MAX * s,
            )
        } else {
            (self.distance, 0.0)
        }
    }
}

/// One run: heartbeats every 50 ms while `link(t)`, teleop commands (with
/// velocities) every 10 ms while `commands(t)`, the simulated right arm.
/// Returns, per tick, the time, the mode and the reference position of `JOINT`
/// in the operator's frame (unmirrored) minus the start.
fn run(
    params: &RemoteParams,
    motion: Move,
    ms: u64,
    link: impl Fn(Nanos) -> bool,
    commands: impl Fn(Nanos) -> bool,
) -> (Vec<(Nanos, Mode, f64)>, RemoteController) {
    let t0: Nanos = 1_000 * MS;
    let mut c = controller(params, t0);
    let mut arm = SimArm::new(baxter::mirror_joints(&NEUTRAL));
    let mut trace = Trace::default();
    let mut out = Vec::new();
    let sign = baxter::mirror_joints(&[1.0; 7])[JOINT];
    let start_at = t0 + 500 * MS;
    let mut t = t0;
    while t < t0 + ms * MS {
        let rel = t - t0;
        if link(rel) && rel.is_multiple_of(50 * MS) {
            c.handle_heartbeat(t);
        }
        if link(rel) && commands(rel) {
            let s = (t as f64 - start_at as f64) * 1e-9;
            let (dq, dv) = motion.at(s);
            let mut q = NEUTRAL;
            q[JOINT] += dq;
            let mut v = [0.0; 7];
            v[JOINT] = dv;
            c.handle_teleop_command(t, &joint_state(&left_names(), &q, &v))
                .unwrap();
        }
        arm.step(0.01);
        c.handle_joint_state(t, &arm.state()).unwrap();
        if let Some(cmd) = poll(&mut c, t, &mut trace) {
            arm.held = Some(cmd);
        }
        if let Some(r) = c.reference() {
            let x = sign * r.x[JOINT] - NEUTRAL[JOINT];
            out.push((rel, c.mode(), x));
        }
        t += 10 * MS;
    }
    (out, c)
}

/// The largest reference position (offset from the start) from `from` on.
fn peak_after(trace: &[(Nanos, Mode, f64)], from: Nanos) -> f64 {
    trace
        .iter()
        .filter(|(t, _, _)| *t >= from)
        .map(|(_, _, x)| *x)
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn a_pause_in_the_commands_does_not_make_the_arm_overshoot() {
    let params = RemoteParams::default();
    let motion = Move {
        distance: 1.2,
        speed: 1.2,
    };
    let (steady, _) = run(&params, motion, 4_000, |_| true, |_| true);
    let baseline = peak_after(&steady, 0) - motion.distance;
    for pause_ms in [150, 300] {
        // The commands stop for `pause_ms` in the middle of the cruise; the
        // heartbeat goes on (a gap in one stream).
        let pause = (1_100 * MS)..((1_100 + pause_ms) * MS);
        let (trace, c) = run(&params, motion, 4_000, |_| true, |t| !pause.contains(&t));
        let overshoot = peak_after(&trace, 0) - motion.distance;
        println!("pause {pause_ms} ms: overshoot {overshoot:.4} rad (no pause {baseline:.4})");
        assert!(
            overshoot <= baseline.max(0.0) + 0.005,
            "pause {pause_ms} ms: {overshoot:.4} rad past the target (no pause {baseline:.4})"
        );
        assert_eq!(c.mode(), Mode::Teleop);
        let end = trace.last().unwrap().2;
        assert!((end - motion.distance).abs() < 0.005, "ends at {end}");
    }
}

#[test]
fn a_stale_command_is_not_extrapolated() {
    // Both streams stop together (a link loss) mid-cruise: within the heartbeat
    // timeout the arm comes to rest on the last commanded pose — it never runs
    // on at the last velocity.
    let params = RemoteParams::default();
    let motion = Move {
        distance: 1.2,
        speed: 1.0,
    };
    let cut = 1_200 * MS;
    let (trace, _) = run(&params, motion, 3_000, |t| t < cut, |_| true);
    let last = trace
        .iter()
        .filter(|(t, _, _)| *t < cut)
        .map(|(t, _, _)| *t)
        .max()
        .unwrap();
    let (last_pose, _) = motion.at((last as f64 - 500e6) * 1e-9);
    let overshoot = peak_after(&trace, cut) - last_pose;
    // Runs on for at most command_timeout + one period, then brakes at a_max.
    let bound = motion.speed * (params.command_timeout + 0.01)
        + motion.speed * motion.speed / (2.0 * A_MAX)
        + 1e-3;
    println!("stale: {overshoot:.4} rad past the last command (bound {bound:.4})");
    assert!(overshoot <= bound, "{overshoot} > {bound}");
    // Without a model the remote holds once the link times out, at rest.
    let (_, mode, end) = *trace.last().unwrap();
    assert_eq!(mode, Mode::Hold);
    assert!(end - last_pose <= bound);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Any gap in the command stream, at any phase of any move: the arm never
    /// goes past the operator's target by more than the steady tracking does,
    /// plus what the gap hid — had the operator started to brake inside it, the
    /// remote learns it up to `min(gap, command_timeout + T)` late, and braking
    /// from a speed higher by `a·δ` costs about `speed·δ` more distance.
    #[test]
    fn gaps_never_wind_up(
        speed in 0.3f64..1.4,
        gap_start in 500u64..2_500,
        gap_ms in 20u64..600,
    ) {
        let params = RemoteParams::default();
        let motion = Move { distance: 1.5, speed };
        // 2 s more than the operator takes: the teleop speed cap of the
        // protective stop (issue 20) makes the arm lag a fast s0.
        let ms = 3_500 + ((motion.distance / speed + speed / A_MAX) * 1e3) as u64;
        let (steady, _) = run(&params, motion, ms, |_| true, |_| true);
        let baseline = peak_after(&steady, 0) - motion.distance;
        let gap = (gap_start * MS)..((gap_start + gap_ms) * MS);
        let (trace, _) = run(&params, motion, ms, |_| true, |t| !gap.contains(&t));
        let overshoot = peak_after(&trace, 0) - motion.distance;
        let hidden = (gap_ms as f64 * 1e-3).min(params.command_timeout + 0.01);
        let bound = baseline.max(0.0) + speed * hidden + 0.005;
        prop_assert!(overshoot <= bound,
            "{overshoot} past the target (steady {baseline}, bound {bound})");
        let end = trace.last().unwrap().2;
        prop_assert!((end - motion.distance).abs() < 0.005, "ends at {end}");
    }
}
