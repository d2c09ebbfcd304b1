//! Damped-least-squares differential IK with joint limits and a null-space pull
//! toward a rest posture.
//!
//! One step ([`Chain::ik_step`]) from `q` toward a [`Target`]:
//! `Δq = J⁺ e + (I − J⁺J) k (q_rest − q)`, `J⁺ = Jᵀ(JJᵀ + λ²I)⁻¹` (damped least
//! squares: Wampler 1986, Nakamura & Hanafusa 1986; the null-space term of Liégeois
//! 1977), where `e` is the task error (clamped per step) and `J` the task rows of
//! the geometric Jacobian. Joint limits: a joint whose step would leave its range
//! is stopped at the limit and taken out of `J` (its column zeroed, its motion's
//! share of the task subtracted from `e`), and the step is solved again for the
//! others — the clamping loop of Raunhardt & Boulic 2007 — so no step ever
//! leaves the limits. [`Chain::solve`] repeats steps until the task error is
//! within tolerance.

use nalgebra::{DMatrix, DVector, Isometry3, Point3, Unit, Vector3};

use crate::chain::{Chain, KinematicsError};

/// What the tool should reach.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// The tool point at a position (3 task rows).
    Position(Point3<f64>),
    /// The tool point at `position` with its `z` axis (the approach direction)
    /// along `axis` (5 task rows: roll about the axis is left free, to the null
    /// space).
    PositionAxis {
        /// Tool point, base frame, metres.
        position: Point3<f64>,
        /// Direction of the tool's `z` axis, base frame.
        axis: Unit<Vector3<f64>>,
    },
    /// The whole tool pose (6 task rows).
    Pose(Isometry3<f64>),
}

/// IK settings; [`IkSettings::validate`] checks them (every call does).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSettings {
    /// `λ`, the damping (in the task's units, m ≈ rad): larger is slower but
    /// steadier near singularities.
    pub damping: f64,
    /// `k`, the null-space gain toward the rest posture, per step (0 … 1).
    pub null_gain: f64,
    /// Largest joint change of one step, rad (or m).
    pub max_joint_step: f64,
    /// Largest task error one step aims at: position, metres.
    pub max_position_step: f64,
    /// Largest task error one step aims at: rotation, radians.
    pub max_angle_step: f64,
    /// [`Chain::solve`]: steps at most.
    pub max_iterations: usize,
    /// [`Chain::solve`]: converged when the position error is at most this, m.
    pub position_tolerance: f64,
    /// [`Chain::solve`]: … and the angle error at most this, rad.
    pub angle_tolerance: f64,
}

impl Default for IkSettings {
    /// `λ = 0.02`, `k = 0.1`, steps ≤ 0.2 rad, ≤ 5 cm and 0.3 rad of task error per
    /// step, 300 steps to 0.1 mm and 1 mrad.
    fn default() -> Self {
        IkSettings {
            damping: 0.02,
            null_gain: 0.1,
            max_joint_step: 0.2,
            max_position_step: 0.05,
            max_angle_step: 0.3,
            max_iterations: 300,
            position_tolerance: 1e-4,
            angle_tolerance: 1e-3,
        }
    }
}

impl IkSettings {
    /// Every value finite and in range.
    ///
    /// # Errors
    /// [`KinematicsError::BadSetting`] naming the first bad one.
    pub fn validate(&self) -> Result<(), KinematicsError> {
        let positive = "finite and > 0";
        for (name, value, ok, expected) in [
            ("damping", self.damping, self.damping > 0.0, positive),
            (
                "null_gain",
                self.null_gain,
                (0.0..=1.0).contains(&self.null_gain),
                "in [0, 1]",
            ),
            (
                "max_joint_step",
                self.max_joint_step,
                self.max_joint_step > 0.0,
                positive,
            ),
            (
                "max_position_step",
                self.max_position_step,
                self.max_position_step > 0.0,
                positive,
            ),
            (
                "max_angle_step",
                self.max_angle_step,
                self.max_angle_step > 0.0,
                positive,
            ),
            (
                "max_iterations",
                self.max_iterations as f64,
                self.max_iterations > 0,
                "at least 1",
            ),
            (
                "position_tolerance",
                self.position_tolerance,
                self.position_tolerance > 0.0,
                positive,
            ),
            (
                "angle_tolerance",
                self.angle_tolerance,
                self.angle_tolerance > 0.0,
                positive,
            ),
        ] {
            if !(ok && value.is_finite()) {
                return Err(KinematicsError::BadSetting {
                    name,
                    value,
                    expected,
                });
            }
        }
        Ok(())
    }
}

/// What [`Chain::solve`] reached.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// The joint values (always within the limits).
    pub q: Vec<f64>,
    /// Whether both errors are within the tolerances.
    pub converged: bool,
    /// Steps taken.
    pub iterations: usize,
    /// Distance of the tool point from the target, m.
    pub position_error: f64,
    /// Angle between the tool's axis (or orientation) and the target's, rad (0
    /// for a position target).
    pub angle_error: f64,
}

/// The task error `e`, the rows of `J` it needs, and its two sizes.
struct TaskError {
    e: DVector<f64>,
    rows: DMatrix<f64>,
    position_error: f64,
    angle_error: f64,
}

/// `θ·u` taking unit vector `a` onto unit vector `b` (the shortest rotation).
fn rotation_between(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    let c = a.cross(b);
    let s = c.norm();
    let angle = s.atan2(a.dot(b));
    if s > 1e-12 {
        c * (angle / s)
    } else if a.dot(b) > 0.0 {
        Vector3::zeros()
    } else {
        // Opposite: any axis perpendicular to a.
        let p = if a.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        a.cross(&p).normalize() * std::f64::consts::PI
    }
}

fn clamp_norm(v: Vector3<f64>, max: f64) -> Vector3<f64> {
    let n = v.norm();
    if n > max {
        v * (max / n)
    } else {
        v
    }
}

impl Target {
    fn check(&self) -> Result<(), KinematicsError> {
        let finite = match self {
            Target::Position(p) => p.iter().all(|c| c.is_finite()),
            Target::PositionAxis { position, axis } => {
                position.iter().chain(axis.iter()).all(|c| c.is_finite())
            }
            Target::Pose(pose) => pose
                .translation
                .vector
                .iter()
                .chain(pose.rotation.coords.iter())
                .all(|c| c.is_finite()),
        };
        if finite {
            Ok(())
        } else {
            Err(KinematicsError::NotFinite {
                what: format!("IK target {self:?}"),
            })
        }
    }

    fn error(&self, tool: &Isometry3<f64>, jac: &DMatrix<f64>, settings: &IkSettings) -> TaskError {
        let p = tool.translation.vector;
        let n = jac.ncols();
        let linear = jac.rows(0, 3);
        let angular = jac.rows(3, 3);
        match self {
            Target::Position(target) => {
                let dp = target.coords - p;
                TaskError {
                    e: DVector::from_column_slice(
                        clamp_norm(dp, settings.max_position_step).as_slice(),
                    ),
                    rows: linear.into_owned(),
                    position_error: dp.norm(),
                    angle_error: 0.0,
                }
            }
            Target::PositionAxis { position, axis } => {
                let dp = position.coords - p;
                let a = tool.rotation * Vector3::z();
                let w = rotation_between(&a, axis);
                // Two directions perpendicular to the tool axis: a turn about the
                // axis itself does not move it and is left to the null space.
                let u = if a.x.abs() < 0.9 {
                    Vector3::x()
                } else {
                    Vector3::y()
                };
                let u = a.cross(&u).normalize();
                let v = a.cross(&u);
                let w = clamp_norm(w, settings.max_angle_step);
                let dpc = clamp_norm(dp, settings.max_position_step);
                let mut rows = DMatrix::zeros(5, n);
                rows.rows_mut(0, 3).copy_from(&linear);
                rows.row_mut(3).copy_from(&(u.transpose() * angular));
                rows.row_mut(4).copy_from(&(v.transpose() * angular));
                TaskError {
                    e: DVector::from_column_slice(&[dpc.x, dpc.y, dpc.z, u.dot(&w), v.dot(&w)]),
                    rows,
                    position_error: dp.norm(),
                    angle_error: rotation_between(&a, axis).norm(),
                }
            }
            Target::Pose(target) => {
                let dp = target.translation.vector - p;
                let w = (target.rotation * tool.rotation.inverse()).scaled_axis();
                let dpc = clamp_norm(dp, settings.max_position_step);
                let wc = clamp_norm(w, settings.max_angle_step);
                TaskError {
                    e: DVector::from_column_slice(&[dpc.x, dpc.y, dpc.z, wc.x, wc.y, wc.z]),
                    rows: jac.clone(),
                    position_error: dp.norm(),
                    angle_error: w.norm(),
                }
            }
        }
    }
}

impl Chain {
    /// The tool's errors to `target` at `q`: (position m, angle rad).
    ///
    /// # Errors
    /// As [`Chain::forward`]; a non-finite target.
    pub fn task_error(&self, target: &Target, q: &[f64]) -> Result<(f64, f64), KinematicsError> {
        self.check_q(q)?;
        target.check()?;
        let (tool, jac) = self.jacobian_unchecked(q);
        let t = target.error(&tool, &jac, &IkSettings::default());
        Ok((t.position_error, t.angle_error))
    }

    /// One differential IK step from `q` toward `target`, the null space pulled
    /// toward `rest`: a control tick's worth. The result is within the joint
    /// limits whenever `q` is (a `q` outside them is clamped first).
    ///
    /// # Errors
    /// Wrong lengths, non-finite values, bad settings.
    pub fn ik_step(
        &self,
        target: &Target,
        q: &[f64],
        rest: &[f64],
        settings: &IkSettings,
    ) -> Result<Vec<f64>, KinematicsError> {
        settings.validate()?;
        target.check()?;
        self.check_q(q)?;
        self.check_q(rest)?;
        let q = self.clamp(q);
        let (tool, jac) = self.jacobian_unchecked(&q);
        let task = target.error(&tool, &jac, settings);
        Ok(self.step_within_limits(&q, rest, &task, settings))
    }

    /// Steps of [`Chain::ik_step`] from `start` until the errors are within the
    /// tolerances or [`IkSettings::max_iterations`] steps were taken (or a step
    /// no longer moves).
    ///
    /// # Errors
    /// As [`Chain::ik_step`].
    pub fn solve(
        &self,
        target: &Target,
        start: &[f64],
        rest: &[f64],
        settings: &IkSettings,
    ) -> Result<IkSolution, KinematicsError> {
        settings.validate()?;
        target.check()?;
        self.check_q(start)?;
        self.check_q(rest)?;
        let mut q = self.clamp(start);
        let mut iterations = 0;
        loop {
            let (tool, jac) = self.jacobian_unchecked(&q);
            let task = target.error(&tool, &jac, settings);
            let converged = task.position_error <= settings.position_tolerance
                && task.angle_error <= settings.angle_tolerance;
            if converged || iterations == settings.max_iterations {
                return Ok(IkSolution {
                    q,
                    converged,
                    iterations,
                    position_error: task.position_error,
                    angle_error: task.angle_error,
                });
            }
            let next = self.step_within_limits(&q, rest, &task, settings);
            iterations += 1;
            let moved = next.iter().zip(&q).any(|(a, b)| (a - b).abs() > 1e-14);
            q = next;
            if !moved {
                let (tool, jac) = self.jacobian_unchecked(&q);
                let task = target.error(&tool, &jac, settings);
                return Ok(IkSolution {
                    q,
                    converged: false,
                    iterations,
                    position_error: task.position_error,
                    angle_error: task.angle_error,
                });
            }
        }
    }

    /// The DLS step with the null-space term, and the clamping loop that keeps it
    /// within the limits (module docs).
    fn step_within_limits(
        &self,
        q: &[f64],
        rest: &[f64],
        task: &TaskError,
        settings: &IkSettings,
    ) -> Vec<f64> {
        let n = self.dof();
        let m = task.rows.nrows();
        let mut locked = vec![false; n];
        // The motion of the locked joints (to their limits).
        let mut locked_dq = DVector::<f64>::zeros(n);
        let lambda2 = settings.damping * settings.damping;
        loop {
            let mut jf = task.rows.clone();
            for (i, &l) in locked.iter().enumerate() {
                if l {
                    jf.column_mut(i).fill(0.0);
                }
            }
            let e = &task.e - &task.rows * &locked_dq;
            let a = &jf * jf.transpose() + DMatrix::identity(m, m) * lambda2;
            let chol = a.cholesky().expect("JJᵀ + λ²I is positive definite");
            // J⁺ = Jᵀ (JJᵀ + λ²I)⁻¹.
            let pinv = jf.transpose() * chol.inverse();
            let mut dq = &pinv * e;
            let z = DVector::from_fn(n, |i, _| {
                if locked[i] {
                    0.0
                } else {
                    settings.null_gain * (rest[i] - q[i])
                }
            });
            // The null-space projector from the exact pseudo-inverse: with the
            // damped one, `I − J⁺J` leaks `λ²(JJᵀ + λ²I)⁻¹J z` into the task and
            // the rest pull then holds the tool off the target.
            dq += null_projector(&jf) * z;
            let largest = dq.iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
            if largest > settings.max_joint_step {
                dq *= settings.max_joint_step / largest;
            }
            let mut newly_locked = false;
            for (i, joint) in self.joints().iter().enumerate() {
                if locked[i] {
                    dq[i] = locked_dq[i];
                    continue;
                }
                let next = q[i] + dq[i];
                if next < joint.lower || next > joint.upper {
                    locked[i] = true;
                    locked_dq[i] = next.clamp(joint.lower, joint.upper) - q[i];
                    newly_locked = true;
                }
            }
            if !newly_locked {
                // Rounding cannot take a joint past its limit.
                return self.clamp(&(0..n).map(|i| q[i] + dq[i]).collect::<Vec<_>>());
            }
        }
    }
}

/// `I − V_r V_rᵀ`: the projector onto the null space of `J` (`V_r` the right
/// singular vectors of the singular values above `10⁻⁹ σ_max`).
fn null_projector(j: &DMatrix<f64>) -> DMatrix<f64> {
    let n = j.ncols();
    // The SVD of Jᵀ J (n × n) is enough: its eigenvectors are V, its eigenvalues σ².
    let jtj = j.transpose() * j;
    let eig = jtj.symmetric_eigen();
    let top = eig.eigenvalues.iter().fold(0.0f64, |a, &v| a.max(v));
    let mut p = DMatrix::identity(n, n);
    for (k, &l) in eig.eigenvalues.iter().enumerate() {
        if l > top * 1e-18 && l > 0.0 {
            let v = eig.eigenvectors.column(k);
            p -= v * v.transpose();
        }
    }
    p
}
