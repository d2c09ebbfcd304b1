//! Infinite-horizon LQR tracking of a state sequence (eqs. 2, 3; notes §4).
//!
//! Per dimension a discrete double integrator with period `dt`:
//! `A = [[I, dt·I], [0, I]]`, `B = [[dt²/2·I], [dt·I]]`, state `[x; ẋ]`, input `u`
//! (an acceleration). For state `i`, `Q_i = blockdiag(Σ_i⁻¹, q_v·I)`, `R = r·I`; the
//! discrete algebraic Riccati equation (DARE)
//! `P = AᵀPA − AᵀPB(R + BᵀPB)⁻¹BᵀPA + Q` gives the gain
//! `L_i = (R + BᵀPB)⁻¹BᵀPA = [K^P_i  K^V_i]`, the stiffness and damping of eq. (3):
//! `u = K^P_i(μ^x_i − x) + K^V_i(μ^ẋ_i − ẋ)`, with `μ^ẋ = 0` for a position model.
//!
//! Because `A`, `B` act on every dimension alike and `R`, `q_v·I` are isotropic,
//! writing `Σ_i⁻¹ = VΛVᵀ` splits the DARE into `D` scalar double integrators with
//! `Q = diag(λ_k, q_v)`: each a 2×2 DARE, solved here by the structure-preserving
//! doubling algorithm (quadratic convergence). Then `K^P = V·diag(k^P)·Vᵀ` and
//! likewise `K^V`. Gains are computed once per model revision ([`Tracker::new`]).

use nalgebra::{DMatrix, DVector, Matrix2, SymmetricEigen, Vector2};

use crate::error::LqrError;
use crate::model::Model;

/// The LQR weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrSettings {
    /// `r` of `R = r·I`, the cost of control effort; > 0.
    pub r: f64,
    /// `q_v` of the velocity block of `Q`; ≥ 0 (0 for a position-only model).
    pub qv: f64,
}

impl LqrSettings {
    /// Checks `r > 0`, `q_v ≥ 0`, both finite.
    pub fn new(r: f64, qv: f64) -> Result<Self, LqrError> {
        if !(r.is_finite() && r > 0.0) {
            return Err(LqrError::BadWeight {
                name: "r",
                value: r,
            });
        }
        if !(qv.is_finite() && qv >= 0.0) {
            return Err(LqrError::BadWeight {
                name: "qv",
                value: qv,
            });
        }
        Ok(Self { r, qv })
    }
}

/// The gains of one state.
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    /// `K^P`, D×D: stiffness.
    pub stiffness: DMatrix<f64>,
    /// `K^V`, D×D: damping.
    pub damping: DMatrix<f64>,
    /// The DARE solution `P`, 2D×2D over `[x; ẋ]`.
    pub riccati: DMatrix<f64>,
}

/// The solution of one scalar double-integrator DARE.
struct ScalarSolution {
    p: Matrix2<f64>,
    /// `[k^P, k^V]`.
    gain: Vector2<f64>,
}

/// `A` and `B` of the scalar double integrator.
fn scalar_system(dt: f64) -> (Matrix2<f64>, Vector2<f64>) {
    (
        Matrix2::new(1.0, dt, 0.0, 1.0),
        Vector2::new(0.5 * dt * dt, dt),
    )
}

/// Solves `P = AᵀPA − AᵀPb(r + bᵀPb)⁻¹bᵀPA + diag(q_x, q_v)` by the
/// structure-preserving doubling algorithm (Chu, Fan, Lin & Wang 2004):
/// `A' = A(I + GH)⁻¹A`, `G' = G + A(I + GH)⁻¹GAᵀ`, `H' = H + Aᵀ H(I + GH)⁻¹A`,
/// from `A, G = b r⁻¹ bᵀ, H = Q`; `H → P`.
fn solve_scalar(dt: f64, qx: f64, qv: f64, r: f64) -> Option<ScalarSolution> {
    let (a0, b) = scalar_system(dt);
    let (mut a, mut g, mut h) = (a0, b * b.transpose() / r, Matrix2::new(qx, 0.0, 0.0, qv));
    let id = Matrix2::identity();
    for _ in 0..200 {
        let w = (id + g * h).try_inverse()?;
        let a_next = a * w * a;
        let g_next = g + a * w * g * a.transpose();
        let h_next = h + a.transpose() * h * w * a;
        let done = (h_next - h).norm() <= 1e-14 * h_next.norm();
        (a, g, h) = (a_next, g_next, h_next);
        if done {
            let p = (h + h.transpose()) * 0.5;
            let s = r + (b.transpose() * p * b)[0];
            let gain = (b.transpose() * p * a0).transpose() / s;
            return Some(ScalarSolution { p, gain });
        }
    }
    None
}

impl Gains {
    /// Solves the DARE of one state with covariance `sigma`.
    pub fn for_covariance(
        state: usize,
        sigma: &DMatrix<f64>,
        dt: f64,
        settings: LqrSettings,
    ) -> Result<Gains, LqrError> {
        let d = sigma.nrows();
        let eig = SymmetricEigen::new(sigma.clone());
        if eig.eigenvalues.iter().any(|&s| !(s > 0.0 && s.is_finite())) {
            return Err(LqrError::BadCovariance {
                state,
                reason: "an eigenvalue is not positive".into(),
            });
        }
        let v = &eig.eigenvectors;
        let mut kp = DVector::zeros(d);
        let mut kv = DVector::zeros(d);
        let mut p = [DVector::zeros(d), DVector::zeros(d), DVector::zeros(d)];
        for (k, &s) in eig.eigenvalues.iter().enumerate() {
            // Σ⁻¹ has eigenvalue 1/s along the same eigenvector.
            let sol = solve_scalar(dt, 1.0 / s, settings.qv, settings.r)
                .ok_or(LqrError::NotConverged { state })?;
            kp[k] = sol.gain[0];
            kv[k] = sol.gain[1];
            p[0][k] = sol.p[(0, 0)];
            p[1][k] = sol.p[(0, 1)];
            p[2][k] = sol.p[(1, 1)];
        }
        let back = |diag: &DVector<f64>| {
            let m = v * DMatrix::from_diagonal(diag) * v.transpose();
            (&m + m.transpose()) * 0.5
        };
        let mut riccati = DMatrix::zeros(2 * d, 2 * d);
        let (pxx, pxv, pvv) = (back(&p[0]), back(&p[1]), back(&p[2]));
        riccati.view_mut((0, 0), (d, d)).copy_from(&pxx);
        riccati.view_mut((0, d), (d, d)).copy_from(&pxv);
        riccati.view_mut((d, 0), (d, d)).copy_from(&pxv);
        riccati.view_mut((d, d), (d, d)).copy_from(&pvv);
        Ok(Gains {
            stiffness: back(&kp),
            damping: back(&kv),
            riccati,
        })
    }
}

/// The full `A` (2D×2D) and `B` (2D×D) of the D-dimensional double integrator.
pub fn double_integrator(d: usize, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let i = DMatrix::<f64>::identity(d, d);
    let mut a = DMatrix::identity(2 * d, 2 * d);
    a.view_mut((0, d), (d, d)).copy_from(&(&i * dt));
    let mut b = DMatrix::zeros(2 * d, d);
    b.view_mut((0, 0), (d, d))
        .copy_from(&(&i * (0.5 * dt * dt)));
    b.view_mut((d, 0), (d, d)).copy_from(&(&i * dt));
    (a, b)
}

/// A trajectory produced by tracking a state sequence.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Rollout {
    /// The state tracked at each step.
    pub states: Vec<usize>,
    /// `x_t`, starting with the initial position; one more than `states`.
    pub positions: Vec<DVector<f64>>,
    /// `ẋ_t`, likewise.
    pub velocities: Vec<DVector<f64>>,
    /// `u_t` applied at each step.
    pub accelerations: Vec<DVector<f64>>,
}

/// The per-state gains of one model revision, and the tracking law of eq. (3).
#[derive(Debug, Clone)]
pub struct Tracker {
    dt: f64,
    model_id: String,
    revision: u64,
    targets: Vec<DVector<f64>>,
    gains: Vec<Gains>,
}

impl Tracker {
    /// Solves every state's DARE for a (valid) model.
    pub fn new(model: &Model, settings: LqrSettings) -> Result<Tracker, LqrError> {
        let gains = model
            .covariances
            .iter()
            .enumerate()
            .map(|(i, s)| Gains::for_covariance(i, s, model.dt, settings))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Tracker {
            dt: model.dt,
            model_id: model.model_id.clone(),
            revision: model.revision,
            targets: model.means.clone(),
            gains,
        })
    }

    /// Whether these gains were computed for this model revision.
    pub fn is_for(&self, model: &Model) -> bool {
        self.model_id == model.model_id && self.revision == model.revision
    }

    /// The period of the double integrator.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// `D`.
    pub fn dimension(&self) -> usize {
        self.targets.first().map_or(0, |t| t.len())
    }

    /// The gains of each state.
    pub fn gains(&self) -> &[Gains] {
        &self.gains
    }

    /// `μ^x_i`, the position target of state `i`.
    pub fn target(&self, state: usize) -> &DVector<f64> {
        &self.targets[state]
    }

    /// Eq. (3): `u = K^P_i(μ^x_i − x) + K^V_i(0 − ẋ)`.
    pub fn control(
        &self,
        state: usize,
        x: &DVector<f64>,
        xdot: &DVector<f64>,
    ) -> Result<DVector<f64>, LqrError> {
        if state >= self.gains.len() {
            return Err(LqrError::NoSuchState {
                state,
                count: self.gains.len(),
            });
        }
        let d = self.dimension();
        for (what, v) in [("position", x), ("velocity", xdot)] {
            if v.len() != d {
                return Err(LqrError::WrongDimension {
                    what,
                    expected: d,
                    found: v.len(),
                });
            }
        }
        let g = &self.gains[state];
        Ok(&g.stiffness * (&self.targets[state] - x) - &g.damping * xdot)
    }

    /// One period of the double integrator under `u`: returns `(x', ẋ')`.
    pub fn integrate(
        &self,
        x: &DVector<f64>,
        xdot: &DVector<f64>,
        u: &DVector<f64>,
    ) -> (DVector<f64>, DVector<f64>) {
        let dt = self.dt;
        (x + xdot * dt + u * (0.5 * dt * dt), xdot + u * dt)
    }

    /// Tracks `states` from `(x0, v0)` on the double integrator: a smooth trajectory.
    pub fn rollout(
        &self,
        states: &[usize],
        x0: &DVector<f64>,
        v0: &DVector<f64>,
    ) -> Result<Rollout, LqrError> {
        let mut out = Rollout {
            states: states.to_vec(),
            positions: vec![x0.clone()],
            velocities: vec![v0.clone()],
            accelerations: Vec::with_capacity(states.len()),
        };
        let (mut x, mut v) = (x0.clone(), v0.clone());
        for &q in states {
            let u = self.control(q, &x, &v)?;
            (x, v) = self.integrate(&x, &v, &u);
            out.positions.push(x.clone());
            out.velocities.push(v.clone());
            out.accelerations.push(u);
        }
        Ok(out)
    }
}
