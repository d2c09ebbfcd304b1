//! The arm's command interface (`command_interface`): Baxter's
//! `baxter_core_msgs/JointCommand`, or one of the two ros2_control controllers
//! a ROS 2 arm runs:
//!
//! - `forward_position`: a `forward_command_controller`
//!   (`position_controllers/JointGroupPositionController`) takes
//!   `std_msgs/Float64MultiArray` on `/<controller>/commands`, one value per joint
//!   of its `joints` parameter, **in that order** and without names;
//! - `joint_trajectory`: a `joint_trajectory_controller` takes
//!   `trajectory_msgs/JointTrajectory` on `/<controller>/joint_trajectory`; each
//!   command is one point (positions only, so that the controller's
//!   `allow_nonzero_velocity_at_trajectory_end: false` accepts it) at
//!   `trajectory_time_from_start` after "now" (a zero header stamp).
//!
//! The controller's joint order is a parameter (`controller_joints`), checked
//! against the arm's joints once at start ([`JointOrder::new`]); the controller
//! always gets every joint of the arm, in its own order.

use msgs::{Duration, Float64MultiArray, JointCommand, JointTrajectory, JointTrajectoryPoint};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::output::Command;

/// Which command message the arm takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandInterface {
    /// `baxter_core_msgs/JointCommand` (names and values, position or velocity mode).
    Baxter,
    /// ros2_control `forward_command_controller`: `std_msgs/Float64MultiArray`
    /// of positions in the controller's joint order.
    ForwardPosition,
    /// ros2_control `joint_trajectory_controller`: a one-point
    /// `trajectory_msgs/JointTrajectory`.
    JointTrajectory,
}

impl CommandInterface {
    /// The parameter value (`baxter`, `forward_position`, `joint_trajectory`).
    pub fn name(self) -> &'static str {
        match self {
            CommandInterface::Baxter => "baxter",
            CommandInterface::ForwardPosition => "forward_position",
            CommandInterface::JointTrajectory => "joint_trajectory",
        }
    }

    /// The topic a controller of this interface listens on under its default
    /// name (the example in error messages).
    pub fn example_topic(self) -> &'static str {
        match self {
            CommandInterface::Baxter => "/robot/limb/right/joint_command",
            CommandInterface::ForwardPosition => "/forward_position_controller/commands",
            CommandInterface::JointTrajectory => "/joint_trajectory_controller/joint_trajectory",
        }
    }
}

/// The controller's joint order does not fit the arm's joints.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum JointOrderError {
    /// Not as many joints as the arm has.
    #[error("{found} joints, but the arm has {expected} ({arm}): list each of them once")]
    Count {
        /// The arm's joint count.
        expected: usize,
        /// The joints listed.
        found: usize,
        /// The arm's joints, comma-separated.
        arm: String,
    },
    /// A joint named twice.
    #[error("joint {0} is listed twice")]
    Duplicate(String),
    /// Joints that are not the arm's.
    #[error("{} not among the arm's joints ({arm})", list(.unknown))]
    Unknown {
        /// The names that are not the arm's.
        unknown: Vec<String>,
        /// The arm's joints, comma-separated.
        arm: String,
    },
}

fn list(names: &[String]) -> String {
    match names {
        [one] => format!("joint {one} is"),
        many => format!("joints {} are", many.join(", ")),
    }
}

/// How the arm's joint values (the model's order, `joint_names`) are laid out
/// for the controller (its `joints` parameter): `out[i] = values[index[i]]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JointOrder {
    names: Vec<String>,
    index: Vec<usize>,
}

impl JointOrder {
    /// The same order as the arm's.
    pub fn same(arm: &[String]) -> Self {
        Self {
            names: arm.to_vec(),
            index: (0..arm.len()).collect(),
        }
    }

    /// The controller's order `controller`, a permutation of the arm's joints
    /// `arm` (each exactly once).
    pub fn new(arm: &[String], controller: &[String]) -> Result<Self, JointOrderError> {
        for (i, name) in controller.iter().enumerate() {
            if controller[..i].contains(name) {
                return Err(JointOrderError::Duplicate(name.clone()));
            }
        }
        let unknown: Vec<String> = controller
            .iter()
            .filter(|n| !arm.contains(n))
            .cloned()
            .collect();
        if !unknown.is_empty() {
            return Err(JointOrderError::Unknown {
                unknown,
                arm: arm.join(", "),
            });
        }
        if controller.len() != arm.len() {
            return Err(JointOrderError::Count {
                expected: arm.len(),
                found: controller.len(),
                arm: arm.join(", "),
            });
        }
        let index = controller
            .iter()
            .map(|n| arm.iter().position(|a| a == n).expect("checked above"))
            .collect();
        Ok(Self {
            names: controller.to_vec(),
            index,
        })
    }

    /// The joint names in the controller's order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// `values` (the arm's order) in the controller's order.
    ///
    /// # Panics
    /// If `values` has fewer entries than the arm has joints.
    pub fn apply(&self, values: &[f64]) -> Vec<f64> {
        self.index.iter().map(|&i| values[i]).collect()
    }
}

/// One command as the arm's interface takes it.
#[derive(Debug, Clone, PartialEq)]
pub enum CommandMessage {
    /// For `command_interface: baxter`.
    Baxter(JointCommand),
    /// For `command_interface: forward_position`.
    ForwardPosition(Float64MultiArray),
    /// For `command_interface: joint_trajectory`.
    JointTrajectory(JointTrajectory),
}

/// Turns the controller's [`Command`]s into the messages of one interface.
#[derive(Debug, Clone)]
pub struct CommandEncoder {
    interface: CommandInterface,
    order: JointOrder,
    time_from_start: Duration,
}

impl CommandEncoder {
    /// An encoder for `interface`, the controller's joints in `order`;
    /// `time_from_start_ns` is the joint-trajectory point's time after now.
    pub fn new(interface: CommandInterface, order: JointOrder, time_from_start_ns: u64) -> Self {
        let secs = time_from_start_ns / 1_000_000_000;
        Self {
            interface,
            order,
            time_from_start: Duration {
                sec: i32::try_from(secs).unwrap_or(i32::MAX),
                nanosec: (time_from_start_ns % 1_000_000_000) as u32,
            },
        }
    }

    /// The interface encoded for.
    pub fn interface(&self) -> CommandInterface {
        self.interface
    }

    /// The message for `command` (its values in the arm's joint order). For the
    /// ros2_control interfaces the command is a position command (validation
    /// refuses `command_mode: velocity` with them).
    pub fn encode(&self, command: &Command) -> CommandMessage {
        match self.interface {
            CommandInterface::Baxter => CommandMessage::Baxter(command.to_message()),
            CommandInterface::ForwardPosition => {
                CommandMessage::ForwardPosition(Float64MultiArray {
                    data: self.order.apply(&command.values),
                    ..Default::default()
                })
            }
            CommandInterface::JointTrajectory => {
                CommandMessage::JointTrajectory(JointTrajectory {
                    // A zero stamp: the controller starts the trajectory on receipt.
                    header: Default::default(),
                    joint_names: self.order.names().to_vec(),
                    points: vec![JointTrajectoryPoint {
                        positions: self.order.apply(&command.values),
                        time_from_start: self.time_from_start,
                        ..Default::default()
                    }],
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::CommandMode;

    fn names(n: &[&str]) -> Vec<String> {
        n.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn controller_order_is_a_permutation_of_the_arm() {
        let arm = names(&["a", "b", "c"]);
        let order = JointOrder::new(&arm, &names(&["c", "a", "b"])).unwrap();
        assert_eq!(order.apply(&[1.0, 2.0, 3.0]), vec![3.0, 1.0, 2.0]);
        assert_eq!(order.names(), &names(&["c", "a", "b"])[..]);
        assert_eq!(
            JointOrder::same(&arm).apply(&[1.0, 2.0, 3.0]),
            vec![1.0, 2.0, 3.0]
        );
        assert_eq!(
            JointOrder::new(&arm, &names(&["c", "a"])),
            Err(JointOrderError::Count {
                expected: 3,
                found: 2,
                arm: "a, b, c".into()
            })
        );
        assert_eq!(
            JointOrder::new(&arm, &names(&["c", "a", "a"])),
            Err(JointOrderError::Duplicate("a".into()))
        );
        let e = JointOrder::new(&arm, &names(&["c", "x", "y"])).unwrap_err();
        assert_eq!(
            e.to_string(),
            "joints x, y are not among the arm's joints (a, b, c)"
        );
        let e = JointOrder::new(&arm, &names(&["c", "x", "b", "a"])).unwrap_err();
        assert_eq!(
            e.to_string(),
            "joint x is not among the arm's joints (a, b, c)"
        );
    }

    // Every permutation of 4 joints: the controller gets, for each of its
    // joints, the arm's value of that joint.
    #[test]
    fn every_permutation_maps_each_value_to_its_joint() {
        let arm = names(&["j1", "j2", "j3", "j4"]);
        let values = [10.0, 20.0, 30.0, 40.0];
        let mut perms: Vec<Vec<usize>> = vec![vec![]];
        for _ in 0..arm.len() {
            let mut longer = Vec::new();
            for p in &perms {
                for i in (0..arm.len()).filter(|i| !p.contains(i)) {
                    let mut q = p.clone();
                    q.push(i);
                    longer.push(q);
                }
            }
            perms = longer;
        }
        assert_eq!(perms.len(), 24);
        for p in perms {
            let controller: Vec<String> = p.iter().map(|&i| arm[i].clone()).collect();
            let out = JointOrder::new(&arm, &controller).unwrap().apply(&values);
            for (name, value) in controller.iter().zip(&out) {
                let at = arm.iter().position(|a| a == name).unwrap();
                assert_eq!(*value, values[at], "{controller:?}");
            }
        }
    }

    #[test]
    fn messages_of_each_interface() {
        let arm = names(&["a", "b"]);
        let command = Command {
            mode: CommandMode::Position,
            names: arm.clone(),
            values: vec![0.5, -0.25],
        };
        let order = JointOrder::new(&arm, &names(&["b", "a"])).unwrap();
        let baxter = CommandEncoder::new(CommandInterface::Baxter, order.clone(), 0);
        assert_eq!(
            baxter.encode(&command),
            CommandMessage::Baxter(command.to_message())
        );
        let forward = CommandEncoder::new(CommandInterface::ForwardPosition, order.clone(), 0);
        let CommandMessage::ForwardPosition(f) = forward.encode(&command) else {
            panic!("not a Float64MultiArray");
        };
        assert_eq!(f.data, vec![-0.25, 0.5]);
        assert!(f.layout.dim.is_empty());
        let jtc = CommandEncoder::new(CommandInterface::JointTrajectory, order, 1_020_000_000);
        let CommandMessage::JointTrajectory(t) = jtc.encode(&command) else {
            panic!("not a JointTrajectory");
        };
        assert_eq!(t.joint_names, names(&["b", "a"]));
        assert_eq!(t.header.stamp, msgs::Time::ZERO);
        assert_eq!(t.points.len(), 1);
        assert_eq!(t.points[0].positions, vec![-0.25, 0.5]);
        assert!(t.points[0].velocities.is_empty());
        assert_eq!(
            t.points[0].time_from_start,
            Duration {
                sec: 1,
                nanosec: 20_000_000
            }
        );
    }
}
