//! The operator side of the teleoperation link (the paper's Sec. V–VI: Baxter's
//! left arm is moved by a person; the HSMM is learned online from it, Algorithm 1,
//! and sent to the remote side).
//!
//! The library is the node's logic, pure and driven on virtual time; the binary
//! (`src/main.rs`) only wires ROS 2 topics (ros2-client) to it.
//!
//! # Layout
//! - [`session`]: [`OperatorSession`], the state machine: inputs `handle_*(now, …)`,
//!   outputs [`poll_output`](OperatorSession::poll_output) /
//!   [`poll_timeout`](OperatorSession::poll_timeout) (quinn-proto's shape). Decides
//!   what is learned, when the model is published and saved, heartbeat and
//!   teleoperation timing.
//! - [`select`]: the operator joints picked by name out of a `JointState`, and why a
//!   message is dropped.
//! - [`resample`]: joint samples onto the model's grid `t₀ + n·dt` (durations are
//!   counted in samples, so they must not depend on the publisher's rate).
//! - [`segment`]: demonstrations delimited by arm motion (hysteresis, minimum
//!   length, pre-roll).
//! - [`trajectory`]: whole demonstrations as `JointTrajectory` messages: checks,
//!   resampling by `time_from_start`, repeats.
//! - [`settings`]: the parameters and their validation into [`Settings`].
//! - [`persist`]: the model file — load, compatibility, start-up decision, atomic
//!   save. The only file I/O.
//! - [`replay`]: learning from a recording (`bag::Event`s) through the same
//!   session, for `hsmm learn --bag`.
//! - [`learn_bag`]: the `~/learn_bag` service's core — a recording replayed on
//!   top of the live model (off the node's loop), then adopted as its next
//!   revision unless the live model changed meanwhile.
//! - [`warn`]: rate-limited warnings about bad input.

#![warn(missing_docs)]

pub mod learn_bag;
pub mod persist;
pub mod replay;
pub mod resample;
pub mod segment;
pub mod select;
pub mod session;
pub mod settings;
pub mod trajectory;
pub mod warn;

pub use select::DropReason;
pub use session::{
    Demonstration, GoalNamed, OperatorSession, Output, Source, Start, Stats, TeleopCommand,
    TrajectoryOutcome,
};
pub use settings::{Config, Settings, SettingsError};
pub use trajectory::TrajectoryError;

/// A new model id: 128 random bits as 32 hex digits.
pub fn new_model_id(rng: &mut impl rand::RngCore) -> String {
    let mut bytes = [0u8; 16];
    rng.fill_bytes(&mut bytes);
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
