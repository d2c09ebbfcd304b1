//! `hsmm_msgs`: our interface package (`msgs/hsmm_msgs/msg/*.msg`).
//!
//! The learned model travels as [`HsmmModel`], the remote node reports as
//! [`RemoteStatus`]. Conversion between [`HsmmModel`] and `hsmm::Model` is in
//! [`crate::convert`].

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::message::ros_message;

/// `hsmm_msgs/HsmmModel` (`msgs/hsmm_msgs/msg/HsmmModel.msg`): a hidden semi-Markov
/// model, `K` states of dimension `D`, every matrix row-major, the transitions
/// sparse (the `E` non-zero `a_ij` only).
///
/// Published on `/hsmm/model` (reliable, transient-local, keep-last 1,
/// [`crate::qos::latched`]) whenever the model changed.
///
/// # Size on the wire
/// Measured by serialising one (`cargo test -p msgs --test wire wire_size`): with
/// `K = 14` states in a chain (`E = 13` transitions), `D = 7` dimensions named
/// after Baxter's left-arm joints and a 36-character `model_id` (a UUID), a
/// message is **5 064 bytes** of CDR, the 4-byte encapsulation header included
/// (6 416 when the transitions were sent as the dense `K×K`). Of these,
/// `8·K·(D + D(D+1)/2 + 6) + 16·E` = 4 800 are the numbers; the rest are names,
/// scalars, sequence lengths and alignment. It grows with `K·D²` and `E` (about
/// one to two entries per state for a learned model); at an MTU of 1500 it
/// travels in fragments.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct HsmmModel {
    /// When this revision was made.
    pub stamp: Time,
    /// Identity of the learning history: kept when learning resumes from a saved
    /// model, new when learning starts from scratch.
    pub model_id: String,
    /// Grows with every change.
    pub revision: u64,
    /// Sampling period of the learner, seconds; durations are in steps of `dt`.
    pub dt: f64,
    /// Names of the `D` dimensions (joint names).
    pub dimension_names: Vec<String>,
    /// DP-means distance threshold `λ`.
    pub distance_threshold: f64,
    /// Covariance regulariser `γ`.
    pub covariance_regularizer: f64,
    /// State priors `π_i`, length `K`.
    pub priors: Vec<f64>,
    /// Initial-state probabilities `Π_i`, length `K`.
    pub initial: Vec<f64>,
    /// Means, `K·D`, state by state.
    pub means: Vec<f64>,
    /// Lower triangles of the covariances row by row
    /// (`S00, S10, S11, S20, S21, S22, …`), state by state: `K·D(D+1)/2`.
    pub covariances: Vec<f64>,
    /// Row `i` of each non-zero transition probability `a_ij`. With
    /// [`transition_to`](Self::transition_to) and
    /// [`transition_probabilities`](Self::transition_probabilities), of the same
    /// length (at most `K²`): the non-zero `a_ij` in strictly increasing row-major
    /// order of `(i, j)`. An omitted `a_ij` is 0; a state with no entry is terminal.
    pub transition_from: Vec<u32>,
    /// Column `j` of each non-zero `a_ij` (see
    /// [`transition_from`](Self::transition_from)).
    pub transition_to: Vec<u32>,
    /// The non-zero `a_ij`, each in `(0, 1]`; the entries of one row sum to 1.
    pub transition_probabilities: Vec<f64>,
    /// End probabilities `τ_i`, length `K`: the chance that a stay in state `i`
    /// ends the task (1 for a terminal state); states with `τ_i > 0` are goals.
    pub end_probabilities: Vec<f64>,
    /// Completed runs of each state, length `K`.
    pub duration_counts: Vec<u64>,
    /// Mean duration of each state, steps, length `K`.
    pub duration_means: Vec<f64>,
    /// Variance of the duration of each state, steps², length `K`.
    pub duration_variances: Vec<f64>,
    /// Names of the goals: empty, or length `K` (`""` for an unnamed state).
    pub goal_names: Vec<String>,
}
ros_message!(HsmmModel, "hsmm_msgs", "HsmmModel");

/// `hsmm_msgs/RemoteStatus` (`msgs/hsmm_msgs/msg/RemoteStatus.msg`): what the remote
/// node is doing, on `/remote/status`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RemoteStatus {
    /// When the status was taken.
    pub stamp: Time,
    /// One of the `MODE_*` constants.
    pub mode: u8,
    /// The model in use; empty when there is none.
    pub model_id: String,
    /// Revision of the model in use; 0 when there is none.
    pub revision: u64,
    /// The HSMM state being tracked, −1 when none.
    pub current_state: i32,
    /// Seconds since the last heartbeat (node's monotonic clock); −1 if never.
    pub since_heartbeat: f64,
    /// The goal the operator is believed to head for (an end state of the model,
    /// `end_probabilities > 0`), −1: unknown.
    pub goal_state: i32,
    /// Probability of `goal_state`.
    pub goal_probability: f64,
    /// Whether the goal was set explicitly (on `/remote/goal`) or by the
    /// operator's intent rather than inferred.
    pub goal_explicit: bool,
    /// Why the node is in its mode: where an autonomous goal comes from, or why
    /// it holds (e.g. waiting at a branch point because the goal is uncertain).
    pub reason: String,
}
ros_message!(RemoteStatus, "hsmm_msgs", "RemoteStatus");

impl RemoteStatus {
    /// No model and no link: the arm holds still.
    pub const MODE_WAITING: u8 = 0;
    /// Heartbeat alive: the arm tracks the operator's (mirrored) command.
    pub const MODE_TELEOP: u8 = 1;
    /// Heartbeat timed out with a valid model: the arm finishes the task alone.
    pub const MODE_AUTONOMOUS: u8 = 2;
    /// Heartbeat timed out without a model, or an autonomous motion finished.
    pub const MODE_HOLD: u8 = 3;
}
