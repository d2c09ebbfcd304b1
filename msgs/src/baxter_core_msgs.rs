//! `baxter_core_msgs/JointCommand` (Baxter SDK, `baxter_core_msgs/msg/JointCommand.msg`;
//! the same definition in `baxter_common_ros2`).

use serde::{Deserialize, Serialize};

use crate::message::ros_message;

/// `baxter_core_msgs/JointCommand`, on `/robot/limb/<left|right>/joint_command`:
/// ```text
/// int32 mode
/// float64[] command
/// string[] names
/// int32 POSITION_MODE=1
/// int32 VELOCITY_MODE=2
/// int32 TORQUE_MODE=3
/// int32 RAW_POSITION_MODE=4
/// ```
/// `names` and `command` have equal length. The real robot falls back to position
/// mode when velocity or torque commands stop for `joint_command_timeout` (0.2 s).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointCommand {
    /// One of the `*_MODE` constants.
    pub mode: i32,
    /// One value per name: rad, rad/s or N·m depending on `mode`.
    pub command: Vec<f64>,
    /// Joint names, e.g. `right_s0`.
    pub names: Vec<String>,
}
ros_message!(JointCommand, "baxter_core_msgs", "JointCommand");

impl JointCommand {
    /// Joint positions, rad (smoothed by the robot).
    pub const POSITION_MODE: i32 = 1;
    /// Joint velocities, rad/s.
    pub const VELOCITY_MODE: i32 = 2;
    /// Joint torques, N·m.
    pub const TORQUE_MODE: i32 = 3;
    /// Joint positions without the robot's smoothing.
    pub const RAW_POSITION_MODE: i32 = 4;
}
