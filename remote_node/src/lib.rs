//! The teleoperated side of semi-autonomous teleoperation (the paper's right arm):
//! it tracks the operator while the link is alive and, when the heartbeat times
//! out, finishes the task alone with the HSMM learned on the operator side and
//! the infinite-horizon LQR of eqs. (2)–(3).
//!
//! This library is the node without DDS and without a clock (the quinn-proto
//! shape): [`RemoteController`] is driven by `handle_*(now, message)` and polled
//! for commands, status and its next deadline. The binary (`src/main.rs`) only
//! turns DDS messages into calls and outputs into messages.
//!
//! # Layout
//! - [`controller`]: [`RemoteController`], the mode machine (waiting, teleop,
//!   autonomous, hold), the heartbeat watchdog and the control tick.
//! - [`autonomy`]: the situation estimate, goal inference with its confidence
//!   gate (commit, or wait at the branch point), and generated motion
//!   of an autonomous phase ([`Plan`]).
//! - [`model_cache`]: validation, revision order, mapping onto the remote arm,
//!   generator and gains, once per model revision.
//! - [`model_store`]: the model file (`model_file`): the paired operator's
//!   model kept across a restart, and when to write it.
//! - [`limits`]: the reference state and the double integrator with position,
//!   velocity and acceleration limits.
//! - [`protective`]: the protective stop on a stale teleop command (tip within
//!   `protective_stop.tip_distance`, never back to the stale pose) and the
//!   teleop speed cap that makes it fit.
//! - [`feedback`]: picking joints by name, the arm's recent motion resampled at
//!   the model's `dt`.
//! - [`pairing`]: which operator session the remote follows (heartbeats and
//!   model ids of others are ignored), its model id and announced revision.
//! - [`session`]: the session state machine — which model may be used, which
//!   waits pending, what a new pairing or a reset drops.
//! - [`config`]: the parameters and their validation into [`Settings`].
//! - [`output`]: commands and status, and their ROS messages.
//! - [`plan_view`]: the plan as the `markers` crate draws it (`/remote/markers`).
//! - [`interface`]: the arm's command interface (Baxter's `JointCommand`, a
//!   ros2_control forward position or joint trajectory controller) and the
//!   controller's joint order.
//! - [`warn`]: rate-limited warnings; [`time`]: monotonic nanoseconds.

#![warn(missing_docs)]

pub mod autonomy;
pub mod config;
pub mod controller;
pub mod feedback;
pub mod interface;
pub mod limits;
pub mod model_cache;
pub mod model_store;
pub mod output;
pub mod pairing;
pub mod plan_view;
pub mod protective;
pub mod session;
pub mod time;
pub mod warn;

pub use autonomy::{GoalBelief, Plan, PlanError};
pub use config::{
    CommandMode, ConfigError, Generation, MapKind, PlanMarkerSettings, RemoteParams, ResumePolicy,
    Settings,
};
pub use controller::{
    BeliefEstimate, BeliefJob, Event, GoalError, PlanJob, PlanOutcome, RemoteController,
};
pub use feedback::InputError;
pub use interface::{
    CommandEncoder, CommandInterface, CommandMessage, JointOrder, JointOrderError,
};
pub use limits::{Limits, Reference};
pub use model_cache::{ModelRejected, ModelUpdate, PendingModel, PreparedModel};
pub use output::{Command, Mode, Status};
pub use pairing::NotYet;
pub use session::Verdict;
pub use time::{nanos_to_secs, secs_to_nanos, Nanos};
pub use warn::RateLimiter;
