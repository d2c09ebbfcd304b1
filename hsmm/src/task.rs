//! Task-parameterised HSMM (TP-HSMM): the model of each state seen from several
//! task frames at once, learned online, and reproduced in new frames by a product
//! of Gaussians.
//!
//! Sources: Calinon, *A tutorial on task-parameterized movement learning and
//! retrieval*, Intelligent Service Robotics 9 (2016), Sec. 3 (TP-GMM: frames
//! `{A_j, b_j}`, per-frame Gaussians, their product); Havoutis & Calinon,
//! *Learning from demonstration for semi-autonomous teleoperation*, Autonomous
//! Robots 43 (2019), which puts the HSMM of the paper on top of it.
//!
//! # Frames and observations
//! A task frame `j` is an affine map `(A_j, b_j)` ([`Frame`]) from frame-local
//! coordinates to the observation space; a sample `ξ` is, in frame `j`,
//! `ξ⁽ʲ⁾ = A_j⁻¹ (ξ − b_j)` ([`Frame::to_local`]). For a tool pose observed as
//! position and tool axis, `ξ = [p; a]`, a rigid frame `(R, t)` is
//! `A = blockdiag(R, R)`, `b = [t; 0]` ([`Frame::position_axis`]).
//!
//! # Learning: Algorithm 1 on the frame-local data, one assignment per sample
//! [`TpLearner`] runs the online learner of [`crate::learner`] on the stacked
//! frame-local sample `ξ̃ = [ξ⁽¹⁾; …; ξ⁽ᴾ⁾]`: one DP-means assignment per sample,
//! the MAP update of each frame's Gaussian on that frame's part (the update is
//! entry-wise, so each diagonal block of the stacked covariance is exactly the
//! frame's own MAP update), durations, transitions and the rest-aware extension
//! unchanged.
//!
//! The distance of a sample to a state across frames is the **smallest** of the
//! per-frame distances, `d_i = min_j ‖ξ⁽ʲ⁾ − μ_i⁽ʲ⁾‖`, compared with `λ` (in the
//! units of the samples). Why: a state of a task-parameterised skill is
//! consistent in the frame that matters for it (the start in the robot's base,
//! the insertion in the panel's) and spread in the others by as much as the
//! frames moved between demonstrations. The sum of squares over frames — the
//! small-variance limit of TP-GMM's product likelihood
//! `Π_j N(ξ⁽ʲ⁾ | μ_i⁽ʲ⁾, Σ_i⁽ʲ⁾)` (Kulis & Jordan 2012 for the limit) — counts
//! that spread, and opens a state per demonstration where the frames moved by
//! more than `λ` between demonstrations; each such state is tight in every frame,
//! and the product then averages the frames instead of following the one that
//! matters. With the minimum a state
//! collects the samples that agree in some frame, its Gaussian in the frames
//! where they do not agree grows wide, and the product follows the frame that
//! agrees — which is what TP-GMM's EM finds with a fixed `K`. The MAP updates
//! are per frame on the frame's part of the sample, as before. The rest
//! extension's speeds see the stacked sample, `√P` times a rigid frame's speed;
//! they are scaled by `√P` (exact for frames that do not move during a
//! demonstration).
//!
//! Memory: `O(K·P²D²)`, constant in the number of samples: the learner keeps
//! the stacked covariance, whose off-diagonal blocks are never used, and the
//! model ([`TpModel`]) keeps it with those blocks zeroed (a sparse per-frame
//! form for the wire is left to the message).
//!
//! # Reproduction: the product of Gaussians
//! In new frames `(A_j, b_j)`, state `i`'s Gaussian is the product of its frames'
//! Gaussians mapped into the observation space ([`product_of_gaussians`]):
//! `Σ̂_i = (Σ_j (A_j Σ_i⁽ʲ⁾ A_jᵀ)⁻¹)⁻¹`,
//! `μ̂_i = Σ̂_i Σ_j (A_j Σ_i⁽ʲ⁾ A_jᵀ)⁻¹ (A_j μ_i⁽ʲ⁾ + b_j)` (Calinon 2016, Sec. 3,
//! the product of linearly transformed Gaussians). [`TpModel::product`] gives an
//! ordinary [`Model`] in the observation space, with the TP model's durations and
//! transitions, for the generator, the forward variable and the LQR as they are.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::error::{LearnError, ModelError};
use crate::learner::{Assignment, LearnerParams, OnlineLearner};
use crate::model::Model;

/// The value of the `format` key of a TP model file.
pub const FORMAT: &str = "hsmm-tp-model/1";

/// What is wrong with a frame, a TP sample or a TP model.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TpError {
    /// A frame's `A` is not square, not finite or singular, or its `b` is the wrong size.
    #[error("frame {frame}: {reason}")]
    BadFrame {
        /// The frame's index (or name, when known).
        frame: String,
        /// What is wrong.
        reason: String,
    },
    /// The wrong number of frames for the model.
    #[error("{found} frames given, the model has {expected} ({names})")]
    FrameCount {
        /// Frames of the model.
        expected: usize,
        /// Frames given.
        found: usize,
        /// The model's frame names.
        names: String,
    },
    /// Frame names empty, repeated or containing `/`.
    #[error("bad frame names: {0}")]
    BadFrameNames(String),
    /// A mapped covariance `A_j Σ⁽ʲ⁾ A_jᵀ` (or the product's precision) is not
    /// positive definite.
    #[error(
        "state {state}: the covariance of frame {frame} is not positive definite after mapping"
    )]
    NotPositiveDefinite {
        /// The state.
        state: usize,
        /// The frame (`"product"` for the summed precision).
        frame: String,
    },
    /// A TP model whose stacked model does not have the TP layout.
    #[error("not a TP model: {0}")]
    Layout(String),
    /// The learner refused a parameter or sample.
    #[error(transparent)]
    Learn(#[from] LearnError),
    /// The stacked or the product model is invalid.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A TP model file that does not parse.
    #[error("TP model file: {0}")]
    File(String),
}

/// A task frame `(A, b)`: frame-local coordinates `x` are `A x + b` in the
/// observation space.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    a: DMatrix<f64>,
    b: DVector<f64>,
    a_inv: DMatrix<f64>,
}

impl Frame {
    /// A frame from `A` (D × D, invertible) and `b` (D).
    ///
    /// # Errors
    /// [`TpError::BadFrame`]: shapes, non-finite entries, `A` singular (its
    /// smallest singular value below `10⁻¹⁰` of its largest).
    pub fn new(a: DMatrix<f64>, b: DVector<f64>) -> Result<Self, TpError> {
        let bad = |reason: String| TpError::BadFrame {
            frame: "(new)".into(),
            reason,
        };
        let d = b.len();
        if a.nrows() != d || a.ncols() != d || d == 0 {
            return Err(bad(format!(
                "A is {}×{}, b has {d} entries: need A D×D and b of D",
                a.nrows(),
                a.ncols()
            )));
        }
        if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
            return Err(bad("A or b has a NaN or infinite entry".into()));
        }
        let sv = a.clone().singular_values();
        let (lo, hi) = sv
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &s| (l.min(s), h.max(s)));
        if !(hi > 0.0 && lo > 1e-10 * hi) {
            return Err(bad(format!(
                "A is singular (singular values {lo:e} … {hi:e})"
            )));
        }
        let a_inv = a
            .clone()
            .try_inverse()
            .ok_or_else(|| bad("A is singular".into()))?;
        Ok(Frame { a, b, a_inv })
    }

    /// The identity frame of dimension `d`.
    pub fn identity(d: usize) -> Self {
        Frame {
            a: DMatrix::identity(d, d),
            b: DVector::zeros(d),
            a_inv: DMatrix::identity(d, d),
        }
    }

    /// The rigid frame `(R, t)` for samples `ξ = [p; a]` (a position and a
    /// direction, 6 dimensions): `A = blockdiag(R, R)`, `b = [t; 0]`.
    ///
    /// # Errors
    /// [`TpError::BadFrame`] when `R` is not a rotation (to `10⁻⁶`) or a value is
    /// not finite.
    pub fn position_axis(r: &Matrix3<f64>, t: &Vector3<f64>) -> Result<Self, TpError> {
        Self::check_rotation(r)?;
        let mut a = DMatrix::zeros(6, 6);
        a.view_mut((0, 0), (3, 3)).copy_from(r);
        a.view_mut((3, 3), (3, 3)).copy_from(r);
        let b = DVector::from_column_slice(&[t.x, t.y, t.z, 0.0, 0.0, 0.0]);
        Self::new(a, b)
    }

    /// The rigid frame `(R, t)` for positions (3 dimensions): `A = R`, `b = t`.
    ///
    /// # Errors
    /// As [`Frame::position_axis`].
    pub fn position(r: &Matrix3<f64>, t: &Vector3<f64>) -> Result<Self, TpError> {
        Self::check_rotation(r)?;
        Self::new(
            DMatrix::from_column_slice(3, 3, r.as_slice()),
            DVector::from_column_slice(t.as_slice()),
        )
    }

    fn check_rotation(r: &Matrix3<f64>) -> Result<(), TpError> {
        let off = (r.transpose() * r - Matrix3::identity()).abs().max();
        if !(off < 1e-6 && (r.determinant() - 1.0).abs() < 1e-6) {
            return Err(TpError::BadFrame {
                frame: "(new)".into(),
                reason: format!(
                    "R is not a rotation (‖RᵀR − I‖max = {off:e}, det {})",
                    r.determinant()
                ),
            });
        }
        Ok(())
    }

    /// `D`.
    pub fn dimension(&self) -> usize {
        self.b.len()
    }

    /// `A`.
    pub fn a(&self) -> &DMatrix<f64> {
        &self.a
    }

    /// `b`.
    pub fn b(&self) -> &DVector<f64> {
        &self.b
    }

    /// `ξ⁽ʲ⁾ = A⁻¹(ξ − b)`.
    pub fn to_local(&self, x: &[f64]) -> DVector<f64> {
        let v = DVector::from_iterator(x.len(), x.iter().zip(self.b.iter()).map(|(a, b)| a - b));
        &self.a_inv * v
    }

    /// `A x + b`.
    pub fn to_global(&self, x: &DVector<f64>) -> DVector<f64> {
        &self.a * x + &self.b
    }
}

/// The product of the per-frame Gaussians `N(μ⁽ʲ⁾, Σ⁽ʲ⁾)` mapped by their frames:
/// `Σ̂ = (Σ_j (A_j Σ⁽ʲ⁾ A_jᵀ)⁻¹)⁻¹`, `μ̂ = Σ̂ Σ_j (A_j Σ⁽ʲ⁾ A_jᵀ)⁻¹ (A_j μ⁽ʲ⁾ + b_j)`
/// (Calinon 2016, Sec. 3). `state` only names the state in errors.
///
/// # Errors
/// [`TpError::NotPositiveDefinite`] naming the frame; [`TpError::BadFrame`] for
/// a frame of the wrong dimension.
pub fn product_of_gaussians(
    gaussians: &[(&DVector<f64>, &DMatrix<f64>)],
    frames: &[Frame],
    state: usize,
) -> Result<(DVector<f64>, DMatrix<f64>), TpError> {
    let d = gaussians.first().map_or(0, |g| g.0.len());
    let mut precision = DMatrix::zeros(d, d);
    let mut eta = DVector::zeros(d);
    for (j, ((mu, sigma), frame)) in gaussians.iter().zip(frames).enumerate() {
        if frame.dimension() != d || mu.len() != d || sigma.nrows() != d || sigma.ncols() != d {
            return Err(TpError::BadFrame {
                frame: j.to_string(),
                reason: format!("dimension {} for Gaussians of {d}", frame.dimension()),
            });
        }
        let mapped = &frame.a * *sigma * frame.a.transpose();
        let mapped = (&mapped + mapped.transpose()) * 0.5;
        let inv = mapped
            .cholesky()
            .ok_or_else(|| TpError::NotPositiveDefinite {
                state,
                frame: j.to_string(),
            })?
            .inverse();
        let mean = frame.to_global(mu);
        eta += &inv * mean;
        precision += inv;
    }
    let precision = (&precision + precision.transpose()) * 0.5;
    let cov = precision
        .cholesky()
        .ok_or_else(|| TpError::NotPositiveDefinite {
            state,
            frame: "product".into(),
        })?
        .inverse();
    let cov = (&cov + cov.transpose()) * 0.5;
    let mean = &cov * eta;
    Ok((mean, cov))
}

fn check_frame_names(names: &[String]) -> Result<(), TpError> {
    if names.is_empty() {
        return Err(TpError::BadFrameNames("no frames".into()));
    }
    for (i, n) in names.iter().enumerate() {
        if n.is_empty() || n.contains('/') {
            return Err(TpError::BadFrameNames(format!(
                "frame {i} ({n:?}): a frame name is non-empty and has no '/'"
            )));
        }
        if names[..i].contains(n) {
            return Err(TpError::BadFrameNames(format!("{n:?} appears twice")));
        }
    }
    Ok(())
}

/// The stacked dimension names: `frame/dimension` for every frame, then dimension.
fn stacked_names(frames: &[String], dims: &[String]) -> Vec<String> {
    frames
        .iter()
        .flat_map(|f| dims.iter().map(move |d| format!("{f}/{d}")))
        .collect()
}

/// The online TP-HSMM learner (module docs).
#[derive(Debug, Clone)]
pub struct TpLearner {
    inner: OnlineLearner,
    frame_names: Vec<String>,
    dimension_names: Vec<String>,
    stacked: Vec<f64>,
}

impl TpLearner {
    /// A learner for samples of `dimension_names` seen in the frames
    /// `frame_names` (in that order in every [`TpLearner::observe`]), every `dt`
    /// seconds. `params` are in the units of the samples (module docs: the rest
    /// extension's speeds are scaled by `√P` for the stacked sample).
    ///
    /// # Errors
    /// Bad names, `dt`; see [`OnlineLearner::new`].
    pub fn new(
        params: LearnerParams,
        frame_names: Vec<String>,
        dimension_names: Vec<String>,
        dt: f64,
    ) -> Result<Self, TpError> {
        check_frame_names(&frame_names)?;
        let scale = (frame_names.len() as f64).sqrt();
        let mut inner_params = LearnerParams::new(params.lambda(), params.gamma())?
            .with_max_states(params.max_states())?;
        if let Some(mut rest) = params.rest() {
            rest.enter_speed *= scale;
            rest.leave_speed *= scale;
            inner_params = inner_params.with_rest(rest);
        }
        let names = stacked_names(&frame_names, &dimension_names);
        let inner =
            OnlineLearner::new(inner_params, names, dt)?.with_frame_blocks(frame_names.len());
        Ok(TpLearner {
            inner,
            stacked: Vec::with_capacity(frame_names.len() * dimension_names.len()),
            frame_names,
            dimension_names,
        })
    }

    /// Continues learning from a saved TP model (its per-frame Gaussians and
    /// statistics; the unused cross-frame blocks start at zero).
    ///
    /// # Errors
    /// An invalid model, or one without learning statistics.
    pub fn from_model(model: &TpModel) -> Result<Self, TpError> {
        model.validate()?;
        let inner =
            OnlineLearner::from_model(&model.stacked)?.with_frame_blocks(model.frame_count());
        Ok(TpLearner {
            inner,
            frame_names: model.frame_names.clone(),
            dimension_names: model.dimension_names.clone(),
            stacked: Vec::new(),
        })
    }

    /// The frame names, in the order `observe` takes the frames.
    pub fn frame_names(&self) -> &[String] {
        &self.frame_names
    }

    /// The inner learner on the stacked frame-local samples.
    pub fn inner(&self) -> &OnlineLearner {
        &self.inner
    }

    /// Starts a demonstration ([`OnlineLearner::begin_demonstration`]).
    pub fn begin_demonstration(&mut self) {
        self.inner.begin_demonstration();
    }

    /// Ends it ([`OnlineLearner::end_demonstration`]).
    pub fn end_demonstration(&mut self) {
        self.inner.end_demonstration();
    }

    /// Abandons it ([`OnlineLearner::abort_demonstration`]).
    pub fn abort_demonstration(&mut self) {
        self.inner.abort_demonstration();
    }

    /// Learns from one sample `ξ` seen in `frames` (the frames' poses when the
    /// sample was taken, in [`TpLearner::frame_names`] order). A refused sample
    /// changes nothing.
    ///
    /// # Errors
    /// [`TpError::FrameCount`], [`TpError::BadFrame`] (dimension), and the
    /// learner's errors (wrong size, NaN, no demonstration).
    pub fn observe(&mut self, sample: &[f64], frames: &[Frame]) -> Result<Assignment, TpError> {
        self.stack(sample, frames)?;
        Ok(self.inner.observe(&self.stacked)?)
    }

    fn stack(&mut self, sample: &[f64], frames: &[Frame]) -> Result<(), TpError> {
        let d = self.dimension_names.len();
        if frames.len() != self.frame_names.len() {
            return Err(TpError::FrameCount {
                expected: self.frame_names.len(),
                found: frames.len(),
                names: self.frame_names.join(", "),
            });
        }
        if sample.len() != d {
            return Err(LearnError::WrongDimension {
                expected: d,
                found: sample.len(),
            }
            .into());
        }
        if let Some(index) = sample.iter().position(|v| !v.is_finite()) {
            return Err(LearnError::NotFinite {
                index,
                name: self.dimension_names[index].clone(),
                value: sample[index],
            }
            .into());
        }
        self.stacked.clear();
        for (frame, name) in frames.iter().zip(&self.frame_names) {
            if frame.dimension() != d {
                return Err(TpError::BadFrame {
                    frame: name.clone(),
                    reason: format!("dimension {} for samples of {d}", frame.dimension()),
                });
            }
            self.stacked.extend(frame.to_local(sample).iter());
        }
        Ok(())
    }

    /// The TP model as it stands (`None` before the first sample).
    pub fn model(&self) -> Option<TpModel> {
        let mut stacked = self.inner.model()?;
        let (p, d) = (self.frame_names.len(), self.dimension_names.len());
        for cov in &mut stacked.covariances {
            zero_cross_blocks(cov, p, d);
        }
        Some(TpModel {
            frame_names: self.frame_names.clone(),
            dimension_names: self.dimension_names.clone(),
            stacked,
        })
    }
}

fn zero_cross_blocks(cov: &mut DMatrix<f64>, p: usize, d: usize) {
    for j in 0..p {
        for k in 0..p {
            if j != k {
                cov.view_mut((j * d, k * d), (d, d)).fill(0.0);
            }
        }
    }
}

/// A TP-HSMM: per state one Gaussian per frame, and the HSMM's durations and
/// transitions.
///
/// Held as the [`Model`] of the stacked frame-local samples (dimension `P·D`,
/// names `frame/dimension`, block-diagonal covariances: the per-frame Gaussians);
/// its rest speeds are the inner learner's, `√P` times those given to
/// [`TpLearner::new`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TpModelFile", into = "TpModelFile")]
pub struct TpModel {
    frame_names: Vec<String>,
    dimension_names: Vec<String>,
    stacked: Model,
}

/// The JSON form: `{"format": "hsmm-tp-model/1", "frame_names": [P],
/// "dimension_names": [D], "model": <hsmm-model/1 of the stacked model>}`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TpModelFile {
    format: String,
    frame_names: Vec<String>,
    dimension_names: Vec<String>,
    model: Model,
}

impl TryFrom<TpModelFile> for TpModel {
    type Error = TpError;
    fn try_from(f: TpModelFile) -> Result<Self, TpError> {
        if f.format != FORMAT {
            return Err(TpError::File(format!(
                "format is {:?}, expected {FORMAT:?}",
                f.format
            )));
        }
        TpModel::new(f.frame_names, f.dimension_names, f.model)
    }
}

impl From<TpModel> for TpModelFile {
    fn from(m: TpModel) -> Self {
        TpModelFile {
            format: FORMAT.into(),
            frame_names: m.frame_names,
            dimension_names: m.dimension_names,
            model: m.stacked,
        }
    }
}

impl TpModel {
    /// A TP model from its parts, validated ([`TpModel::validate`]).
    ///
    /// # Errors
    /// As [`TpModel::validate`].
    pub fn new(
        frame_names: Vec<String>,
        dimension_names: Vec<String>,
        stacked: Model,
    ) -> Result<Self, TpError> {
        let m = TpModel {
            frame_names,
            dimension_names,
            stacked,
        };
        m.validate()?;
        Ok(m)
    }

    /// The stacked model valid ([`Model::validate`]), its names
    /// `frame/dimension` in order, its covariances block-diagonal.
    ///
    /// # Errors
    /// [`TpError::BadFrameNames`], [`TpError::Layout`], [`TpError::Model`].
    pub fn validate(&self) -> Result<(), TpError> {
        check_frame_names(&self.frame_names)?;
        self.stacked.validate()?;
        let expected = stacked_names(&self.frame_names, &self.dimension_names);
        if self.stacked.dimension_names != expected {
            return Err(TpError::Layout(format!(
                "the stacked dimension names are {:?}, expected {:?}",
                self.stacked.dimension_names, expected
            )));
        }
        let (p, d) = (self.frame_count(), self.dimension());
        for (i, cov) in self.stacked.covariances.iter().enumerate() {
            let mut c = cov.clone();
            zero_cross_blocks(&mut c, p, d);
            if &c != cov {
                return Err(TpError::Layout(format!(
                    "covariance of state {i} couples two frames (a non-zero off-diagonal block)"
                )));
            }
        }
        Ok(())
    }

    /// `P`, the frames.
    pub fn frame_count(&self) -> usize {
        self.frame_names.len()
    }

    /// The frame names.
    pub fn frame_names(&self) -> &[String] {
        &self.frame_names
    }

    /// `D`, the dimension of a sample.
    pub fn dimension(&self) -> usize {
        self.dimension_names.len()
    }

    /// The dimension names of a sample.
    pub fn dimension_names(&self) -> &[String] {
        &self.dimension_names
    }

    /// `K`.
    pub fn state_count(&self) -> usize {
        self.stacked.state_count()
    }

    /// The stacked model (durations, transitions, statistics; per-frame blocks).
    pub fn stacked(&self) -> &Model {
        &self.stacked
    }

    /// `λ`, in the units of the samples.
    pub fn lambda(&self) -> f64 {
        self.stacked.lambda
    }

    /// `μ_i⁽ʲ⁾`: state `state`'s mean in frame `frame`.
    pub fn mean(&self, frame: usize, state: usize) -> DVector<f64> {
        let d = self.dimension();
        self.stacked.means[state].rows(frame * d, d).into_owned()
    }

    /// `Σ_i⁽ʲ⁾`: state `state`'s covariance in frame `frame`.
    pub fn covariance(&self, frame: usize, state: usize) -> DMatrix<f64> {
        let d = self.dimension();
        self.stacked.covariances[state]
            .view((frame * d, frame * d), (d, d))
            .into_owned()
    }

    /// The HSMM in the observation space for the frames `frames` (in
    /// [`TpModel::frame_names`] order): each state's Gaussian the product of its
    /// frames' ([`product_of_gaussians`]); priors, transitions, durations, goal
    /// names as learned; no learning statistics (not a model to resume from).
    ///
    /// # Errors
    /// [`TpError::FrameCount`], [`TpError::BadFrame`],
    /// [`TpError::NotPositiveDefinite`].
    pub fn product(&self, frames: &[Frame]) -> Result<Model, TpError> {
        let (p, d) = (self.frame_count(), self.dimension());
        if frames.len() != p {
            return Err(TpError::FrameCount {
                expected: p,
                found: frames.len(),
                names: self.frame_names.join(", "),
            });
        }
        for (f, name) in frames.iter().zip(&self.frame_names) {
            if f.dimension() != d {
                return Err(TpError::BadFrame {
                    frame: name.clone(),
                    reason: format!("dimension {} for a model of {d}", f.dimension()),
                });
            }
        }
        let mut means = Vec::with_capacity(self.state_count());
        let mut covariances = Vec::with_capacity(self.state_count());
        for i in 0..self.state_count() {
            let per_frame: Vec<(DVector<f64>, DMatrix<f64>)> = (0..p)
                .map(|j| (self.mean(j, i), self.covariance(j, i)))
                .collect();
            let refs: Vec<(&DVector<f64>, &DMatrix<f64>)> =
                per_frame.iter().map(|(m, c)| (m, c)).collect();
            let (mu, sigma) = product_of_gaussians(&refs, frames, i).map_err(|e| match e {
                TpError::NotPositiveDefinite { state, frame } => TpError::NotPositiveDefinite {
                    state,
                    frame: frame
                        .parse::<usize>()
                        .ok()
                        .and_then(|j| self.frame_names.get(j).cloned())
                        .unwrap_or(frame),
                },
                other => other,
            })?;
            means.push(mu);
            covariances.push(sigma);
        }
        let s = &self.stacked;
        let model = Model {
            model_id: s.model_id.clone(),
            revision: s.revision,
            dimension_names: self.dimension_names.clone(),
            dt: s.dt,
            lambda: self.lambda(),
            gamma: s.gamma,
            priors: s.priors.clone(),
            initial: s.initial.clone(),
            means,
            covariances,
            transitions: s.transitions.clone(),
            end_probabilities: s.end_probabilities.clone(),
            duration_counts: s.duration_counts.clone(),
            duration_means: s.duration_means.clone(),
            duration_variances: s.duration_variances.clone(),
            goal_names: s.goal_names.clone(),
            statistics: None,
        };
        model.validate()?;
        Ok(model)
    }

    /// The model as JSON ([`FORMAT`]).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a TP model serialises")
    }

    /// A model from JSON, validated.
    ///
    /// # Errors
    /// [`TpError::File`] naming the path of the bad field, or the validation's.
    pub fn from_json(text: &str) -> Result<Self, TpError> {
        let mut de = serde_json::Deserializer::from_str(text);
        serde_path_to_error::deserialize(&mut de)
            .map_err(|e| TpError::File(format!("{}: {}", e.path(), e.inner())))
    }
}
