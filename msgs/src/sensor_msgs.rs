//! `sensor_msgs/JointState` (ROS 2 `sensor_msgs/msg/JointState.msg`).

use serde::{Deserialize, Serialize};

use crate::message::ros_message;
use crate::std_msgs::Header;

/// `sensor_msgs/JointState`:
/// ```text
/// std_msgs/Header header
/// string[] name
/// float64[] position
/// float64[] velocity
/// float64[] effort
/// ```
/// Each array is either empty or as long as `name`. On Baxter's
/// `/robot/joint_states` the order of the joints is not fixed: look them up by
/// name (`baxter::Arm::select_joints`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp of the measurement.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions, rad (or m).
    pub position: Vec<f64>,
    /// Velocities, rad/s.
    pub velocity: Vec<f64>,
    /// Efforts, N·m.
    pub effort: Vec<f64>,
}
ros_message!(JointState, "sensor_msgs", "JointState");

/// `sensor_msgs/CompressedImage`: `std_msgs/Header header`, `string format`,
/// `uint8[] data` (a part of every Jazzy `Marker`, empty there).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Acquisition time and frame.
    pub header: Header,
    /// `jpeg`, `png`, ...
    pub format: String,
    /// The compressed bytes.
    pub data: Vec<u8>,
}
ros_message!(CompressedImage, "sensor_msgs", "CompressedImage");
