//! ROS 2 on the wire for the teleoperation nodes: message types, our `hsmm_msgs`
//! interface package, QoS profiles, the DDS domain, and the conversion between the
//! model message and `hsmm::Model`.
//!
//! # Layout
//! - [`builtin_interfaces`], [`std_msgs`], [`geometry_msgs`], [`sensor_msgs`],
//!   [`trajectory_msgs`], [`visualization_msgs`], [`tf2_msgs`] (with the
//!   conversion to the `tf` crate's buffer input), [`baxter_core_msgs`],
//!   [`hsmm_msgs`]: one module per ROS 2 package; each type
//!   is a serde struct whose fields follow the `.msg` file in order (CDR carries no
//!   field names, so the order *is* the wire format) and implements
//!   [`ros2_client::Message`] and [`RosMessage`] (its ROS type name).
//! - [`convert`]: `HsmmModel` ↔ `hsmm::Model`; a message that does not describe a
//!   valid model is an error, never a half-built model.
//! - [`link_check`]: the heartbeat's `frame_id` (operator session, model id)
//!   and header stamps checked against the node's clock.
//! - [`qos`]: the QoS profiles (ROS default, latched, sensor, command).
//! - [`context`]: `ROS_DOMAIN_ID` and a `Context` for a domain id.
//! - [`topics`]: default topic names.
//! - [`type_hash`]: ROS 2 type hashes (RIHS01) and the USER_DATA that announces
//!   them, as Jazzy's RMWs do.
//! - [`wire`]: the CDR bytes ros2-client puts on the wire, for tests and sizes.
//!
//! # Sources
//! Message definitions: ROS 2 `builtin_interfaces`, `std_msgs`, `sensor_msgs`,
//! `trajectory_msgs` (Humble/Jazzy, unchanged between them), `geometry_msgs`,
//! `visualization_msgs` (Jazzy: its `Marker` has the texture and mesh fields); Baxter SDK
//! `baxter_core_msgs` (as in `baxter_common_ros2`); `msgs/hsmm_msgs/msg/`. Wire
//! format and QoS facts: `shared/notes/ros2-wire.md`.

#![warn(missing_docs)]

pub mod baxter_core_msgs;
pub mod builtin_interfaces;
pub mod context;
pub mod convert;
pub mod geometry_msgs;
pub mod hsmm_msgs;
pub mod link_check;
mod message;
pub mod qos;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod tf2_msgs;
pub mod topics;
pub mod trajectory_msgs;
pub mod type_hash;
pub mod visualization_msgs;
pub mod wire;

pub use baxter_core_msgs::JointCommand;
pub use builtin_interfaces::{Duration, Time};
pub use context::{
    context_for_domain, context_from_env, domain_id_from_env, parse_domain_id, parse_static_peers,
    static_peers_from_env, ContextError, DomainIdError, StaticPeersError,
};
pub use convert::{model_to_message, ConvertError};
pub use geometry_msgs::{Point, Pose, Quaternion, Transform, TransformStamped, Vector3};
pub use hsmm_msgs::{HsmmModel, RemoteStatus};
pub use link_check::{check_stamp, HeartbeatFrame, Intent, StampError};
pub use message::RosMessage;
pub use sensor_msgs::{CompressedImage, JointState};
pub use std_msgs::{
    Bool, ColorRGBA, Float64MultiArray, Header, Int32, MultiArrayDimension, MultiArrayLayout,
    StdString,
};
pub use tf2_msgs::TFMessage;
pub use trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};
pub use visualization_msgs::{Marker, MarkerArray, MeshFile, UVCoordinate};
pub use wire::{from_cdr, to_cdr, WireError};
