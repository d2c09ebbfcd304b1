//! Baxter's arms as the teleoperation needs them: joint names, limits, the neutral
//! pose, the left ↔ right mirror, and forward kinematics of the gripper tip.
//!
//! # Layout
//! - [`joints`]: [`Arm`], [`Joint`], the SDK joint names (`left_s0 … right_w2`),
//!   position and velocity limits, [`NEUTRAL`], picking an arm's joints by name
//!   out of a `JointState`.
//! - [`mirror`]: mirroring joint vectors, and the same mirror as an
//!   [`hsmm::LinearMap`] that turns a model learned on one arm into a model for the
//!   other ([`mirror_map`]).
//! - [`kinematics`]: the gripper tip's pose in the `base` frame.
//!
//! # Sources
//! Every number comes from `shared/notes/baxter.md`: the `baxter_description` URDF
//! as tabulated there (joint origins, axes, limits, the electric gripper with the
//! extended narrow finger, `finger_length` = 0.1127 m) and the Baxter SDK (joint
//! names, neutral pose).

#![warn(missing_docs)]

pub mod joints;
pub mod kinematics;
pub mod mirror;

pub use joints::{
    clamp_to_limits, within_limits, Arm, Joint, JointLimits, JointVector, ParseArmError,
    SelectError, JOINT_COUNT, NEUTRAL, POSITION_LIMITS, VELOCITY_LIMITS,
};
pub use kinematics::{tip_pose, tip_position, FINGER_LENGTH};
pub use mirror::{mirror_joints, mirror_map, mirror_model, MirrorError, MIRROR_SIGNS};
