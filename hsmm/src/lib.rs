//! Online hidden semi-Markov models for learning manipulation skills from
//! demonstrations, and infinite-horizon LQR for reproducing them.
//!
//! The algorithms are those of *Online Incremental Learning of Manipulation Tasks
//! for Semi-Autonomous Teleoperation* (the paper), made exact in the project's
//! algorithm notes. This crate is pure maths: no ROS, no clock, no global RNG —
//! randomness is passed in, time is counted in steps of the model's `dt`.
//!
//! # Layout
//! - [`model`]: `θ*`, the learned model, and its validation ([`Model::validate`]).
//! - [`bounds`]: work limits ([`Limits`], [`Model::validate_within`]): what a
//!   model may cost its consumer.
//! - [`file`](mod@file): the model's JSON format.
//! - [`learner`]: Algorithm 1, the online learner (DP-means + MAP updates,
//!   transition, start and duration statistics).
//! - [`rest`]: the rest-aware extension of the learner (start / motion / rest
//!   states, from the arm's own speed), for compact models with precise goals.
//! - [`structure`]: what a model's graph says: start states, branch points, the
//!   states each demonstration visits and how much they share.
//! - [`duration`]: duration probabilities `p_i(d)` over `1..d_max`.
//! - [`forward`]: the forward variable of eq. (1), in the fast `O(K·d_max + K²)` form.
//! - [`generate`]: state sequences — deterministic, stochastic, from the current
//!   situation, goal-conditioned (Sec. III-C/D).
//! - [`lqr`]: infinite-horizon LQR on a double integrator (eqs. 2, 3), tracking and
//!   rollouts.
//! - [`map`]: affine maps of a model (mirroring onto another arm).
//! - [`em`]: batch explicit-duration HSMM EM (the baseline of Fig. 7) and the
//!   data log-likelihood of a model; [`hmm`]: Baum–Welch for a Gaussian HMM (the
//!   special case checked against hmmlearn); [`gaussian`]: the Gaussian pieces
//!   both share (log-densities, regularised M-step, k-means++).
//! - [`task`]: the task-parameterised HSMM (TP-HSMM): frames `(A_j, b_j)`, the
//!   online learner on frame-local data, the product of Gaussians in new frames.
//! - [`compare`](mod@compare): two models of the same data side by side (Hungarian matching).

#![warn(missing_docs)]

pub mod bounds;
pub mod compare;
pub mod duration;
pub mod em;
pub mod error;
pub mod file;
pub mod forward;
pub mod gaussian;
pub mod generate;
pub mod hmm;
pub mod learner;
pub mod lqr;
pub mod map;
pub mod model;
pub mod rest;
pub mod structure;
pub mod task;

pub use bounds::Limits;
pub use compare::{compare, Comparison};
pub use duration::{DurationModel, DurationSettings};
pub use em::{EmError, EmResult, EmSettings, Init};
pub use error::{GenerateError, LearnError, LqrError, MapError, ModelError};
pub use file::FileError;
pub use forward::{Chain, Emissions, FilterState, ForwardFilter, Situation};
pub use generate::{Generator, SituationEstimate, Start};
pub use learner::{Assignment, LearnerParams, Merge, OnlineLearner};
pub use lqr::{Gains, LqrSettings, Rollout, Tracker};
pub use map::LinearMap;
pub use model::{LearningStatistics, Model, RestStatistics};
pub use rest::{NoiseFloor, RestDetector, RestParams, SpeedEstimator, StateKind};
pub use task::{product_of_gaussians, Frame, TpError, TpLearner, TpModel};
