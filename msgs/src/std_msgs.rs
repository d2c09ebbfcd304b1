//! `std_msgs`: `Header`, `Bool`, `Int32`, `String`, `Float64MultiArray` (ROS 2 definitions, `std_msgs/msg/*.msg`).

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::message::ros_message;

/// `std_msgs/Header` of ROS 2:
/// ```text
/// builtin_interfaces/Time stamp
/// string frame_id
/// ```
/// (ROS 1's `uint32 seq` is gone.) Used on its own as the teleoperation heartbeat.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// Time of the data (or of sending, for a heartbeat).
    pub stamp: Time,
    /// Coordinate frame of the data; empty when it has none.
    pub frame_id: String,
}
ros_message!(Header, "std_msgs", "Header");

/// `std_msgs/Bool`: `bool data`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Bool {
    /// The value.
    pub data: bool,
}
ros_message!(Bool, "std_msgs", "Bool");

/// `std_msgs/String`: `string data` (named so to keep `String` for Rust's own).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StdString {
    /// The text.
    pub data: String,
}
ros_message!(StdString, "std_msgs", "String");

/// `std_msgs/Int32`: `int32 data`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Int32 {
    /// The value.
    pub data: i32,
}
ros_message!(Int32, "std_msgs", "Int32");

/// `std_msgs/MultiArrayDimension`:
/// ```text
/// string label
/// uint32 size
/// uint32 stride
/// ```
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// Name of the dimension.
    pub label: String,
    /// Its size, in elements.
    pub size: u32,
    /// Its stride, in elements.
    pub stride: u32,
}
ros_message!(MultiArrayDimension, "std_msgs", "MultiArrayDimension");

/// `std_msgs/MultiArrayLayout`:
/// ```text
/// MultiArrayDimension[] dim
/// uint32 data_offset
/// ```
/// ros2_control's forward command controllers ignore it (they read `data` only);
/// an empty one is what `ros2 topic pub` sends.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// The dimensions, outermost first.
    pub dim: Vec<MultiArrayDimension>,
    /// Elements of padding before the data.
    pub data_offset: u32,
}
ros_message!(MultiArrayLayout, "std_msgs", "MultiArrayLayout");

/// `std_msgs/Float64MultiArray`:
/// ```text
/// MultiArrayLayout layout
/// float64[] data
/// ```
/// The command of a ros2_control `forward_command_controller`
/// (`position_controllers/JointGroupPositionController`): one value per joint
/// of the controller's `joints` parameter, in that order.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// The layout (empty for a flat array).
    pub layout: MultiArrayLayout,
    /// The values.
    pub data: Vec<f64>,
}
ros_message!(Float64MultiArray, "std_msgs", "Float64MultiArray");

/// `std_msgs/ColorRGBA`: `float32 r`, `g`, `b`, `a`, each in `[0, 1]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ColorRGBA {
    /// Red.
    pub r: f32,
    /// Green.
    pub g: f32,
    /// Blue.
    pub b: f32,
    /// Opacity (0: invisible).
    pub a: f32,
}
ros_message!(ColorRGBA, "std_msgs", "ColorRGBA");
