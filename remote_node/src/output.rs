//! What the controller hands out: joint commands and status reports, and their
//! ROS 2 messages (`baxter_core_msgs/JointCommand`, `hsmm_msgs/RemoteStatus`).

use msgs::{JointCommand, RemoteStatus, Time};

use crate::config::CommandMode;

/// The node's mode (`RemoteStatus.MODE_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// No link yet (and so nothing to follow): hold still.
    Waiting,
    /// Heartbeat alive: track the operator's mirrored command.
    Teleop,
    /// Heartbeat timed out with a valid model: finish the task alone.
    Autonomous,
    /// Heartbeat timed out without a model, or the autonomous motion finished.
    Hold,
}

impl Mode {
    /// The `RemoteStatus.mode` value.
    pub fn code(self) -> u8 {
        match self {
            Mode::Waiting => RemoteStatus::MODE_WAITING,
            Mode::Teleop => RemoteStatus::MODE_TELEOP,
            Mode::Autonomous => RemoteStatus::MODE_AUTONOMOUS,
            Mode::Hold => RemoteStatus::MODE_HOLD,
        }
    }

    /// Lower-case name for logs.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Waiting => "waiting",
            Mode::Teleop => "teleop",
            Mode::Autonomous => "autonomous",
            Mode::Hold => "hold",
        }
    }
}

/// One joint command for the remote arm.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    /// Position or velocity.
    pub mode: CommandMode,
    /// The arm's joint names.
    pub names: Vec<String>,
    /// Positions (rad) or velocities (rad/s), one per name.
    pub values: Vec<f64>,
}

impl Command {
    /// The `baxter_core_msgs/JointCommand`.
    pub fn to_message(&self) -> JointCommand {
        JointCommand {
            mode: match self.mode {
                CommandMode::Position => JointCommand::POSITION_MODE,
                CommandMode::Velocity => JointCommand::VELOCITY_MODE,
            },
            command: self.values.clone(),
            names: self.names.clone(),
        }
    }
}

/// What the node is doing.
#[derive(Debug, Clone, PartialEq)]
pub struct Status {
    /// When it was taken, node's monotonic clock.
    pub at: crate::Nanos,
    /// The mode.
    pub mode: Mode,
    /// The model in use; empty when none.
    pub model_id: String,
    /// Its revision; 0 when none.
    pub revision: u64,
    /// The HSMM state being tracked (autonomous only).
    pub current_state: Option<usize>,
    /// Seconds since the last heartbeat, if there was one.
    pub since_heartbeat: Option<f64>,
    /// The goal believed in.
    pub goal: Option<crate::GoalBelief>,
    /// Why the node is in its mode (empty in waiting and teleop): where an
    /// autonomous goal comes from, or why it holds.
    pub reason: String,
}

impl Status {
    /// The `hsmm_msgs/RemoteStatus`, stamped `stamp`.
    pub fn to_message(&self, stamp: Time) -> RemoteStatus {
        RemoteStatus {
            stamp,
            mode: self.mode.code(),
            model_id: self.model_id.clone(),
            revision: self.revision,
            current_state: self.current_state.map_or(-1, |s| s as i32),
            since_heartbeat: self.since_heartbeat.unwrap_or(-1.0),
            goal_state: self.goal.map_or(-1, |g| g.state as i32),
            goal_probability: self.goal.map_or(0.0, |g| g.probability),
            goal_explicit: self.goal.is_some_and(|g| g.explicit),
            reason: self.reason.clone(),
        }
    }
}
