//! `trajectory_msgs`: `JointTrajectory` and `JointTrajectoryPoint` (ROS 2
//! `trajectory_msgs/msg/*.msg`). A whole demonstration sent at once.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Duration;
use crate::message::ros_message;
use crate::std_msgs::Header;

/// `trajectory_msgs/JointTrajectory`:
/// ```text
/// std_msgs/Header header
/// string[] joint_names
/// JointTrajectoryPoint[] points
/// ```
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectory {
    /// Stamp of the trajectory's start.
    pub header: Header,
    /// Names of the joints, in the order of every point's arrays.
    pub joint_names: Vec<String>,
    /// The points, in time order.
    pub points: Vec<JointTrajectoryPoint>,
}
ros_message!(JointTrajectory, "trajectory_msgs", "JointTrajectory");

/// `trajectory_msgs/JointTrajectoryPoint`:
/// ```text
/// float64[] positions
/// float64[] velocities
/// float64[] accelerations
/// float64[] effort
/// builtin_interfaces/Duration time_from_start
/// ```
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectoryPoint {
    /// Positions, one per joint name.
    pub positions: Vec<f64>,
    /// Velocities: empty, or one per joint name.
    pub velocities: Vec<f64>,
    /// Accelerations: empty, or one per joint name.
    pub accelerations: Vec<f64>,
    /// Efforts: empty, or one per joint name.
    pub effort: Vec<f64>,
    /// Time of this point after `header.stamp`.
    pub time_from_start: Duration,
}
ros_message!(
    JointTrajectoryPoint,
    "trajectory_msgs",
    "JointTrajectoryPoint"
);
