//! The node's reference state `[x; ẋ]` and the limited double integrator it
//! moves on.
//!
//! Every control period `T` the reference takes one step of the double integrator
//! of eqs. (2)–(3) (`A = [[I, T·I], [0, I]]`, `B = [[T²/2·I], [T·I]]`, notes §4)
//! under the LQR's `u`, with the robot's limits enforced on every joint, in this
//! order:
//!
//! 1. acceleration: `u ← clamp(u, ±a_max)`, `ẋ' = ẋ + u·T`;
//! 2. velocity: `ẋ' ← clamp(ẋ', ±v_max)`;
//! 3. braking: `ẋ'` no faster towards a position limit than what still stops in
//!    front of it at `a_max` — `ẋ'² ≤ 2·a_max·d'`, `d'` the distance left after the
//!    step — unless braking harder than `a_max` would be needed (never, once it
//!    holds: see [`Limits::step`]);
//! 4. position: `x' = x + (ẋ + ẋ')·T/2` (exact for a constant `u`: the `A`, `B`
//!    above), clamped into the limits (a no-op when 3 held).
//!
//! So consecutive commands differ by at most `v_max·T` in position and `a_max·T`
//! in velocity, whatever the mode or the target: a mode switch cannot make the
//! arm jump.

use nalgebra::DVector;

/// Position, velocity and acceleration limits of each joint.
#[derive(Debug, Clone, PartialEq)]
pub struct Limits {
    lower: Vec<f64>,
    upper: Vec<f64>,
    velocity: Vec<f64>,
    acceleration: Vec<f64>,
}

/// The reference state the node integrates: position `x` and velocity `ẋ`.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// `x`, rad.
    pub x: DVector<f64>,
    /// `ẋ`, rad/s.
    pub v: DVector<f64>,
}

impl Reference {
    /// At rest at `x`.
    pub fn at_rest(x: DVector<f64>) -> Self {
        let n = x.len();
        Self {
            x,
            v: DVector::zeros(n),
        }
    }
}

impl Limits {
    /// Per-joint limits (equal lengths, `lower < upper`, positive velocity and
    /// acceleration; checked by the settings).
    pub fn new(
        lower: Vec<f64>,
        upper: Vec<f64>,
        velocity: Vec<f64>,
        acceleration: Vec<f64>,
    ) -> Self {
        assert!(
            lower.len() == upper.len()
                && upper.len() == velocity.len()
                && velocity.len() == acceleration.len(),
            "limits of different lengths"
        );
        Self {
            lower,
            upper,
            velocity,
            acceleration,
        }
    }

    /// Number of joints.
    pub fn dimension(&self) -> usize {
        self.lower.len()
    }

    /// Lowest positions, rad.
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }

    /// Highest positions, rad.
    pub fn upper(&self) -> &[f64] {
        &self.upper
    }

    /// Largest speeds, rad/s.
    pub fn velocity(&self) -> &[f64] {
        &self.velocity
    }

    /// Largest accelerations, rad/s².
    pub fn acceleration(&self) -> &[f64] {
        &self.acceleration
    }

    /// `x` clamped into the position limits.
    pub fn clamp_position(&self, x: &DVector<f64>) -> DVector<f64> {
        DVector::from_iterator(
            x.len(),
            x.iter()
                .enumerate()
                .map(|(i, q)| q.clamp(self.lower[i], self.upper[i])),
        )
    }

    /// One period `t` of the limited double integrator under `u` (see the module
    /// docs).
    ///
    /// Braking (3.) never needs more than `a_max`: if `ẋ² ≤ 2·a·d` before the
    /// step, then `ẋ − a·t` after it leaves `(ẋ − a·t)² ≤ 2·a·(d − (2ẋ − a·t)·t/2)`,
    /// which is the same inequality. It holds at rest inside the limits, where
    /// every reference starts.
    pub fn step(&self, r: &Reference, u: &DVector<f64>, t: f64) -> Reference {
        let n = self.dimension();
        let mut x1 = DVector::zeros(n);
        let mut v1 = DVector::zeros(n);
        for i in 0..n {
            let (x, v) = (r.x[i], r.v[i]);
            let (a, vmax) = (self.acceleration[i], self.velocity[i]);
            let ui = if u[i].is_finite() {
                u[i].clamp(-a, a)
            } else {
                0.0
            };
            let mut w = (v + ui * t).clamp(-vmax, vmax);
            let up = stopping_speed(a, t, self.upper[i] - x, v);
            if w > up {
                w = up.max(v - a * t);
            }
            let down = stopping_speed(a, t, x - self.lower[i], -v);
            if w < -down {
                w = (-down).min(v + a * t);
            }
            w = w.clamp(-vmax, vmax);
            let mut xi = x + (v + w) * t / 2.0;
            if xi > self.upper[i] {
                xi = self.upper[i];
                w = w.min(0.0);
            } else if xi < self.lower[i] {
                xi = self.lower[i];
                w = w.max(0.0);
            }
            x1[i] = xi;
            v1[i] = w;
        }
        Reference { x: x1, v: v1 }
    }

    /// One period towards a target moving at `target_v` from `target_x`, under
    /// `u`, that cannot overshoot where the target stops: on every joint the
    /// speed towards the target is capped so that braking at `a_max` still stops
    /// in front of the target's own earliest stop (the target braking at
    /// `a_max` too): `ẋ'² ≤ 2·a_max·(|x* − x'| ± ẋ*²/(2·a_max))`, the limit rule
    /// of [`step`](Self::step) with that point as the limit. This is the
    /// anti-windup of stiff tracking under the acceleration limit: after a gap in
    /// the targets (a late or lost command) the error is large, `u` saturates,
    /// and without the cap the reference arrives too fast to stop.
    pub fn step_toward(
        &self,
        r: &Reference,
        u: &DVector<f64>,
        target_x: &DVector<f64>,
        target_v: &DVector<f64>,
        t: f64,
    ) -> Reference {
        let capped = DVector::from_iterator(
            r.x.len(),
            (0..r.x.len()).map(|i| {
                let (x, v, a) = (r.x[i], r.v[i], self.acceleration[i]);
                if !u[i].is_finite() || !target_x[i].is_finite() || !target_v[i].is_finite() {
                    return 0.0;
                }
                let mut w = v + u[i].clamp(-a, a) * t;
                let e = target_x[i] - x;
                let sign = if e >= 0.0 { 1.0 } else { -1.0 };
                // Along the direction of the target: its earliest stop is
                // `|e| + s*·|s*|/(2a)` ahead (behind us if it comes back).
                let s_star = target_v[i] * sign;
                let stop = (e.abs() + s_star * s_star.abs() / (2.0 * a)).max(0.0);
                let cap = stopping_speed(a, t, stop, v * sign);
                if w * sign > cap {
                    // Never brake harder than a_max to honour the cap.
                    w = (sign * cap).clamp(v - a * t, v + a * t);
                }
                (w - v) / t
            }),
        );
        self.step(r, &capped, t)
    }

    /// `r` moved to `x` (clamped into the limits), its velocity reduced to what
    /// can still stop in front of a limit at `a_max` (`ẋ² ≤ 2·a_max·d`). The one
    /// place a velocity can change by more than `a_max·T`: the arm was not where
    /// the reference was.
    pub fn restart_at(&self, r: &Reference, x: &DVector<f64>) -> Reference {
        let x = self.clamp_position(x);
        let v = DVector::from_iterator(
            x.len(),
            (0..x.len()).map(|i| {
                let a = self.acceleration[i];
                let up = (2.0 * a * (self.upper[i] - x[i])).sqrt();
                let down = (2.0 * a * (x[i] - self.lower[i])).sqrt();
                r.v[i].clamp(-down, up)
            }),
        );
        Reference { x, v }
    }

    /// One period of braking to rest at `a_max` (hold, waiting).
    pub fn brake(&self, r: &Reference, t: f64) -> Reference {
        let u = -&r.v / t;
        self.step(r, &u, t)
    }
}

/// The fastest speed `w` towards a limit `d ≥ 0` away, moving at `v` now, for
/// which the step `(v + w)·t/2` stays in front of it and braking at `a` from `w`
/// still stops there: `w² ≤ 2·a·(d − (v + w)·t/2)`, i.e. `w² + a·t·w ≤ 2·a·D`
/// with `D = d − v·t/2`. When no `w ≥ 0` does, the step itself must not cross
/// the limit: `w ≤ min(0, 2d/t − v)`.
fn stopping_speed(a: f64, t: f64, d: f64, v: f64) -> f64 {
    let disc = a * a * t * t + 8.0 * a * (d - v * t / 2.0);
    let root = if disc >= 0.0 {
        (-a * t + disc.sqrt()) / 2.0
    } else {
        f64::NEG_INFINITY
    };
    if root >= 0.0 {
        root
    } else {
        (2.0 * d / t - v).min(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(lo: f64, hi: f64, v: f64, a: f64) -> Limits {
        Limits::new(vec![lo], vec![hi], vec![v], vec![a])
    }

    #[test]
    fn clamps_acceleration_and_velocity() {
        let l = one(-10.0, 10.0, 1.0, 2.0);
        let r = Reference::at_rest(DVector::from_element(1, 0.0));
        let r1 = l.step(&r, &DVector::from_element(1, 100.0), 0.01);
        assert!((r1.v[0] - 0.02).abs() < 1e-12);
        let mut r = r1;
        for _ in 0..200 {
            r = l.step(&r, &DVector::from_element(1, 100.0), 0.01);
        }
        assert!((r.v[0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn brakes_before_a_position_limit() {
        let l = one(-1.0, 1.0, 1.5, 2.0);
        let t = 0.01;
        let mut r = Reference::at_rest(DVector::from_element(1, 0.0));
        let mut previous = r.clone();
        for _ in 0..2000 {
            r = l.step(&r, &DVector::from_element(1, 1e6), t);
            assert!(r.x[0] <= 1.0 + 1e-12);
            assert!((r.v[0] - previous.v[0]).abs() <= 2.0 * t + 1e-9);
            previous = r.clone();
        }
        assert!((r.x[0] - 1.0).abs() < 1e-3, "{}", r.x[0]);
        assert!(r.v[0].abs() < 1e-3, "{}", r.v[0]);
    }

    #[test]
    fn brake_comes_to_rest() {
        let l = one(-10.0, 10.0, 1.5, 2.0);
        let mut r = Reference {
            x: DVector::from_element(1, 0.0),
            v: DVector::from_element(1, 1.0),
        };
        for _ in 0..100 {
            let r1 = l.brake(&r, 0.01);
            assert!((r1.v[0] - r.v[0]).abs() <= 0.02 + 1e-12);
            r = r1;
        }
        assert_eq!(r.v[0], 0.0);
        assert!((r.x[0] - 0.25).abs() < 0.01);
    }
}
