//! The protective stop on a stale teleop command on a dead link — no command
//! and no heartbeat for `command_timeout` (issue 20, item 5): a
//! controlled stop with the drives on (IEC 60204-1 stop category 2, as an
//! industrial controller's protective stop), harder than the normal limits,
//! after which the arm holds where it stopped.
//!
//! - **The stop** ([`ProtectiveStop::stop_step`]): every joint slows in
//!   proportion, `ẋ' = (1 − ρ)·ẋ` with `ρ = min(1, minᵢ bᵢ·T/|ẋᵢ|)` (`bᵢ` the
//!   joint's protective deceleration): the joint that needs longest to stop
//!   brakes at its `bᵢ`, the others finish with it, so the reference goes on
//!   along its own direction in joint space and never turns back. At rest it
//!   stays: the stale command's pose is not tracked.
//! - **The speed it is allowed to have** ([`ProtectiveStop::cap`]): that stop
//!   covers the joint-space displacement `ẋ·(τ + T)/2` (`τ = maxᵢ |ẋᵢ|/bᵢ`; the
//!   last, partial period counted whole), so the tip runs on about
//!   `D(ẋ) = ‖J(x)·ẋ‖·(τ + T)/2` (`J` the tip's position Jacobian,
//!   [`baxter::tip_position_jacobian`]). While the commands are fresh the
//!   reference's velocity is scaled down to `k·ẋ` with `D(k·ẋ) = 0.9·d` whenever
//!   `D(ẋ) > 0.9·d` (`d` = `protective_stop.tip_distance`, [`CAP_SHARE`]): whenever the command
//!   goes stale, the stop fits in `d`. `D(k·ẋ) = k·‖Jẋ‖·(k·τ + T)/2` is a
//!   quadratic in `k`.

use baxter::{tip_position_jacobian, Arm, JointVector, JOINT_COUNT};
use nalgebra::DVector;

use crate::limits::{Limits, Reference};

/// The share of the tip distance the teleop speed cap aims at: the rest covers
/// what `D` leaves out — the tip path's curvature (`J` is its first order) and a
/// cap that falls (the Jacobian changing) faster than `bᵢ` lets the velocity
/// follow. With 1.0 a fast random motion ran on 2.16 cm in
/// `tests/protective_stop.rs`.
pub const CAP_SHARE: f64 = 0.9;

/// The protective stop's decelerations and the tip distance it keeps to.
#[derive(Debug, Clone, PartialEq)]
pub struct ProtectiveStop {
    arm: Arm,
    deceleration: Vec<f64>,
    tip_distance: f64,
}

impl ProtectiveStop {
    /// For `arm`, per-joint decelerations (rad/s², `s0 … w2`, positive) and the
    /// tip distance (m, positive) a stop may cover; checked by the settings.
    pub fn new(arm: Arm, deceleration: Vec<f64>, tip_distance: f64) -> Self {
        assert_eq!(deceleration.len(), JOINT_COUNT, "one deceleration a joint");
        Self {
            arm,
            deceleration,
            tip_distance,
        }
    }

    /// The decelerations, rad/s².
    pub fn deceleration(&self) -> &[f64] {
        &self.deceleration
    }

    /// The tip distance a stop may cover, m.
    pub fn tip_distance(&self) -> f64 {
        self.tip_distance
    }

    /// `τ`: how long the proportional stop from `v` takes, s.
    fn stop_time(&self, v: &DVector<f64>) -> f64 {
        v.iter()
            .zip(&self.deceleration)
            .map(|(v, b)| v.abs() / b)
            .fold(0.0, f64::max)
    }

    /// `‖J(x)·v‖`, m/s.
    fn tip_speed(&self, x: &DVector<f64>, v: &DVector<f64>) -> f64 {
        let mut q: JointVector = [0.0; JOINT_COUNT];
        for (qi, xi) in q.iter_mut().zip(x.iter()) {
            *qi = *xi;
        }
        let j = tip_position_jacobian(self.arm, &q);
        let mut tip = nalgebra::Vector3::zeros();
        for i in 0..JOINT_COUNT {
            tip += j.column(i) * v[i];
        }
        tip.norm()
    }

    /// `D(ẋ)`: how far (m) the tip runs on if the stop begins from `r`, with
    /// period `t` (module docs).
    pub fn run_on(&self, r: &Reference, t: f64) -> f64 {
        self.tip_speed(&r.x, &r.v) * (self.stop_time(&r.v) + t) / 2.0
    }

    /// One period `t` of the stop from `r` (module docs): the velocity falls in
    /// proportion on every joint, the position follows it (`x' = x + (ẋ + ẋ')·T/2`,
    /// clamped into the limits); at rest, nothing moves.
    pub fn stop_step(&self, limits: &Limits, r: &Reference, t: f64) -> Reference {
        let rho =
            r.v.iter()
                .zip(&self.deceleration)
                .filter(|(v, _)| **v != 0.0)
                .map(|(v, b)| b * t / v.abs())
                .fold(1.0, f64::min);
        let w = &r.v * (1.0 - rho);
        let x = &r.x + (&r.v + &w) * (t / 2.0);
        let clamped = limits.clamp_position(&x);
        // A joint held at a limit stops there (the limits' braking keeps it from
        // arriving faster than a_max ≤ b can stop).
        let w = DVector::from_iterator(
            w.len(),
            (0..w.len()).map(|i| if clamped[i] != x[i] { 0.0 } else { w[i] }),
        );
        Reference { x: clamped, v: w }
    }

    /// `next` (one period `t` of teleop from `before`) with its velocity scaled
    /// down so that a stop beginning from it fits in the tip distance (module
    /// docs); the change from `before`'s velocity stays within `±bᵢ·t`, the
    /// position follows the velocity (`x' = x + (ẋ + ẋ')·T/2`).
    pub fn cap(&self, limits: &Limits, before: &Reference, next: Reference, t: f64) -> Reference {
        let d = CAP_SHARE * self.tip_distance;
        let tau = self.stop_time(&next.v);
        let speed = self.tip_speed(&next.x, &next.v);
        if speed * (tau + t) / 2.0 <= d {
            return next;
        }
        // k·speed·(k·τ + t)/2 = d  ⇔  (speed·τ/2)·k² + (speed·t/2)·k − d = 0.
        let (a, b) = (speed * tau / 2.0, speed * t / 2.0);
        let k = if a > 0.0 {
            (-b + (b * b + 4.0 * a * d).sqrt()) / (2.0 * a)
        } else {
            d / b
        };
        let k = k.clamp(0.0, 1.0);
        let w = DVector::from_iterator(
            next.v.len(),
            (0..next.v.len()).map(|i| {
                let step = self.deceleration[i] * t;
                (next.v[i] * k).clamp(before.v[i] - step, before.v[i] + step)
            }),
        );
        let x = &before.x + (&before.v + &w) * (t / 2.0);
        let clamped = limits.clamp_position(&x);
        let w = DVector::from_iterator(
            w.len(),
            (0..w.len()).map(|i| if clamped[i] != x[i] { 0.0 } else { w[i] }),
        );
        Reference { x: clamped, v: w }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> Limits {
        Limits::new(
            baxter::POSITION_LIMITS.iter().map(|l| l.lower).collect(),
            baxter::POSITION_LIMITS.iter().map(|l| l.upper).collect(),
            baxter::VELOCITY_LIMITS.to_vec(),
            vec![2.0, 2.0, 2.0, 2.0, 4.0, 4.0, 4.0],
        )
    }

    fn stop() -> ProtectiveStop {
        ProtectiveStop::new(Arm::Right, vec![8.0, 8.0, 8.0, 8.0, 16.0, 16.0, 16.0], 0.02)
    }

    #[test]
    fn stops_in_proportion_and_stays() {
        let (l, s) = (limits(), stop());
        let x = DVector::from_row_slice(&baxter::mirror_joints(&baxter::NEUTRAL));
        let v = DVector::from_row_slice(&[0.4, -0.2, 0.0, 0.8, 1.0, 0.0, -0.5]);
        let mut r = Reference { x, v: v.clone() };
        for _ in 0..50 {
            let r1 = s.stop_step(&l, &r, 0.01);
            for i in 0..7 {
                assert!((r1.v[i] - r.v[i]).abs() <= s.deceleration[i] * 0.01 + 1e-12);
                assert!(r1.v[i] * v[i] >= 0.0, "joint {i} turned");
                // Still along the starting direction.
                assert!((r1.v[i] * v[3] - v[i] * r1.v[3]).abs() < 1e-12);
            }
            r = r1;
        }
        assert!(r.v.iter().all(|w| *w == 0.0));
        let held = s.stop_step(&l, &r, 0.01);
        assert_eq!(held, r);
    }

    #[test]
    fn the_cap_keeps_the_stop_within_the_tip_distance() {
        let (l, s) = (limits(), stop());
        let x = DVector::from_row_slice(&baxter::mirror_joints(&baxter::NEUTRAL));
        let before = Reference {
            x: x.clone(),
            v: DVector::from_row_slice(&[0.0, 0.0, 0.0, 1.2, 0.0, 0.0, 0.0]),
        };
        let mut r = before.clone();
        for _ in 0..100 {
            let next = l.step(&r, &DVector::from_element(7, 0.0), 0.01);
            r = s.cap(&l, &r, next, 0.01);
        }
        assert!(
            s.run_on(&r, 0.01) <= CAP_SHARE * 0.02 + 1e-9,
            "{}",
            s.run_on(&r, 0.01)
        );
        assert!(r.v[3] > 0.3, "not stopped by the cap: {}", r.v[3]);
        println!(
            "e1 alone at the neutral pose: capped at {:.3} rad/s, tip {:.3} m/s, run-on {:.4} m",
            r.v[3],
            s.tip_speed(&r.x, &r.v),
            s.run_on(&r, 0.01)
        );
    }
}
