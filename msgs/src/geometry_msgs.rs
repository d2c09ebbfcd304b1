//! `geometry_msgs`: `Vector3`, `Quaternion`, `Transform`, `TransformStamped`
//! (ROS 2 `geometry_msgs/msg/*.msg`, Jazzy), the pieces of a tf message.

use serde::{Deserialize, Serialize};

use crate::message::ros_message;
use crate::std_msgs::Header;

/// `geometry_msgs/Vector3`: `float64 x`, `float64 y`, `float64 z`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
    /// z component.
    pub z: f64,
}
ros_message!(Vector3, "geometry_msgs", "Vector3");

/// `geometry_msgs/Quaternion`: `float64 x 0`, `float64 y 0`, `float64 z 0`,
/// `float64 w 1` (the defaults make the identity; [`Default`] does the same).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x (vector part).
    pub x: f64,
    /// y (vector part).
    pub y: f64,
    /// z (vector part).
    pub z: f64,
    /// w (scalar part).
    pub w: f64,
}
ros_message!(Quaternion, "geometry_msgs", "Quaternion");

impl Default for Quaternion {
    /// The identity rotation, as the `.msg` defaults give it.
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/Transform`: `Vector3 translation`, `Quaternion rotation` — the
/// pose of a child frame in its parent frame (a point `p_child` maps to
/// `rotation · p_child + translation` in the parent).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Origin of the child frame in the parent frame, metres.
    pub translation: Vector3,
    /// Orientation of the child frame in the parent frame (unit quaternion).
    pub rotation: Quaternion,
}
ros_message!(Transform, "geometry_msgs", "Transform");

/// `geometry_msgs/TransformStamped`:
/// ```text
/// std_msgs/Header header        # stamp; frame_id = the parent frame
/// string child_frame_id
/// Transform transform
/// ```
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// `stamp`: when the transform holds; `frame_id`: the parent frame.
    pub header: Header,
    /// The frame whose pose this is.
    pub child_frame_id: String,
    /// The child's pose in the parent.
    pub transform: Transform,
}
ros_message!(TransformStamped, "geometry_msgs", "TransformStamped");
