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
//! - [`file`]: the model's JSON format.
//! - [`learner`]: Algorithm 1, the online learner (DP-means + MAP updates,
//!   transition, start and duration statistics).
//! - [`duration`]: duration probabilities `p_i(d)` over `1..d_max`.
//! - [`forward`]: the forward variable of eq. (1), in the fast `O(K·d_max + K²)` form.
//! - [`generate`]: state sequences — deterministic, stochastic, from the current
//!   situation, goal-conditioned (Sec. III-C/D).
//! - [`lqr`]: infinite-horizon LQR on a double integrator (eqs. 2, 3), tracking and
//!   rollouts.
//! - [`map`]: affine maps of a model (mirroring onto another arm).

pub mod bounds;
pub mod duration;
pub mod error;
pub mod file;
pub mod forward;
pub mod generate;
pub mod learner;
pub mod lqr;
pub mod map;
pub mod model;

pub use bounds::Limits;
pub use duration::{DurationModel, DurationSettings};
pub use error::{GenerateError, LearnError, LqrError, MapError, ModelError};
pub use file::FileError;
pub use forward::{Chain, Emissions, ForwardFilter, Situation};
pub use generate::{Generator, Start};
pub use learner::{Assignment, LearnerParams, OnlineLearner};
pub use lqr::{Gains, LqrSettings, Rollout, Tracker};
pub use map::LinearMap;
pub use model::{LearningStatistics, Model};
