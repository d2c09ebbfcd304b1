//! Arms, joints, their names and limits, the neutral pose.
//!
//! Names are those of the Baxter SDK's `/robot/joint_states`
//! (`left_s0 … left_w2`, `right_s0 … right_w2`). Limits are the `<limit>` tags of the
//! `baxter_description` URDF as tabulated in `shared/notes/baxter.md`; the neutral
//! pose is the Baxter SDK's.

use std::fmt;
use std::str::FromStr;

use thiserror::Error;

/// Joints per arm.
pub const JOINT_COUNT: usize = 7;

/// One value per arm joint, in the order `s0 s1 e0 e1 w0 w1 w2`.
pub type JointVector = [f64; JOINT_COUNT];

/// The neutral pose of either arm (`s0 … w2`), radians: Baxter SDK
/// `move_to_neutral()`.
pub const NEUTRAL: JointVector = [0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0];

/// One of Baxter's two arms.
///
/// In the paper's mock-up the left arm is the operator side (demonstrations), the
/// right arm the teleoperated (remote) side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Arm {
    /// The left arm (`left_*` joints); mounted at `y > 0`.
    Left,
    /// The right arm (`right_*` joints); mounted at `y < 0`.
    Right,
}

/// `left_s0 … left_w2`.
const LEFT_NAMES: [&str; JOINT_COUNT] = [
    "left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2",
];
/// `right_s0 … right_w2`.
const RIGHT_NAMES: [&str; JOINT_COUNT] = [
    "right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2",
];

impl Arm {
    /// Both arms, left first.
    pub const BOTH: [Arm; 2] = [Arm::Left, Arm::Right];

    /// The other arm.
    pub fn other(self) -> Arm {
        match self {
            Arm::Left => Arm::Right,
            Arm::Right => Arm::Left,
        }
    }

    /// `"left"` or `"right"`, as in joint names and in
    /// `/robot/limb/<side>/joint_command`.
    pub fn side(self) -> &'static str {
        match self {
            Arm::Left => "left",
            Arm::Right => "right",
        }
    }

    /// The seven joint names of this arm, `s0 … w2`.
    pub fn joint_names(self) -> [&'static str; JOINT_COUNT] {
        match self {
            Arm::Left => LEFT_NAMES,
            Arm::Right => RIGHT_NAMES,
        }
    }

    /// The name of one joint of this arm, e.g. `right_e1`.
    pub fn joint_name(self, joint: Joint) -> &'static str {
        self.joint_names()[joint.index()]
    }

    /// The joint names as owned strings (for messages and model dimension names).
    pub fn joint_name_strings(self) -> Vec<String> {
        self.joint_names().iter().map(|s| s.to_string()).collect()
    }

    /// Which arm and joint a full joint name such as `left_w1` denotes.
    pub fn parse_joint_name(name: &str) -> Option<(Arm, Joint)> {
        Arm::BOTH.into_iter().find_map(|arm| {
            let index = arm.joint_names().iter().position(|n| *n == name)?;
            Some((arm, Joint::ALL[index]))
        })
    }

    /// This arm's joint values picked by name out of a `sensor_msgs/JointState`-like
    /// pair of `names` and `values` (order not fixed, other joints allowed).
    ///
    /// The Baxter SDK publishes all joints of the robot on `/robot/joint_states` in
    /// no fixed order, so joints must be looked up by name.
    pub fn select_joints<S: AsRef<str>>(
        self,
        names: &[S],
        values: &[f64],
    ) -> Result<JointVector, SelectError> {
        if names.len() != values.len() {
            return Err(SelectError::LengthMismatch {
                names: names.len(),
                values: values.len(),
            });
        }
        let mut out = [0.0; JOINT_COUNT];
        for (slot, wanted) in out.iter_mut().zip(self.joint_names()) {
            let index = names
                .iter()
                .position(|n| n.as_ref() == wanted)
                .ok_or(SelectError::MissingJoint { name: wanted })?;
            *slot = values[index];
        }
        Ok(out)
    }
}

impl fmt::Display for Arm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.side())
    }
}

/// A string that is neither `left` nor `right`.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("{0:?} is not an arm: use \"left\" or \"right\"")]
pub struct ParseArmError(pub String);

impl FromStr for Arm {
    type Err = ParseArmError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "left" => Ok(Arm::Left),
            "right" => Ok(Arm::Right),
            other => Err(ParseArmError(other.to_string())),
        }
    }
}

/// Why [`Arm::select_joints`] could not pick an arm's joints.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum SelectError {
    /// `names` and the values differ in length (a malformed `JointState`).
    #[error("{names} joint names but {values} values: a JointState needs one value per name")]
    LengthMismatch {
        /// Number of joint names.
        names: usize,
        /// Number of values.
        values: usize,
    },
    /// A joint of the arm is not among the names.
    #[error("joint {name} is missing from the message")]
    MissingJoint {
        /// The missing joint.
        name: &'static str,
    },
}

/// One joint of an arm, shoulder to wrist.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Joint {
    /// Shoulder roll (about the vertical axis).
    S0,
    /// Shoulder pitch.
    S1,
    /// Elbow roll.
    E0,
    /// Elbow pitch.
    E1,
    /// Wrist roll.
    W0,
    /// Wrist pitch.
    W1,
    /// Wrist roll (last joint).
    W2,
}

impl Joint {
    /// All joints in order `s0 … w2` (the order of [`JointVector`]).
    pub const ALL: [Joint; JOINT_COUNT] = [
        Joint::S0,
        Joint::S1,
        Joint::E0,
        Joint::E1,
        Joint::W0,
        Joint::W1,
        Joint::W2,
    ];

    /// Index in a [`JointVector`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// `"s0"` … `"w2"`.
    pub fn suffix(self) -> &'static str {
        ["s0", "s1", "e0", "e1", "w0", "w1", "w2"][self.index()]
    }

    /// Position limits, radians (URDF `<limit lower upper>`).
    pub fn limits(self) -> JointLimits {
        POSITION_LIMITS[self.index()]
    }

    /// Largest speed, rad/s (URDF `<limit velocity>`).
    pub fn velocity_limit(self) -> f64 {
        VELOCITY_LIMITS[self.index()]
    }
}

/// The closed interval a joint may move in, radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lowest position.
    pub lower: f64,
    /// Highest position.
    pub upper: f64,
}

impl JointLimits {
    /// Whether `q` lies within the limits (inclusive).
    pub fn contains(&self, q: f64) -> bool {
        (self.lower..=self.upper).contains(&q)
    }

    /// `q` clamped into the limits.
    pub fn clamp(&self, q: f64) -> f64 {
        q.clamp(self.lower, self.upper)
    }
}

/// Position limits of `s0 … w2` (baxter_description URDF, same for both arms).
// `w1`'s lower limit is the URDF's literal −1.5708, not −π/2.
#[allow(clippy::approx_constant)]
pub const POSITION_LIMITS: [JointLimits; JOINT_COUNT] = [
    JointLimits {
        lower: -1.70168,
        upper: 1.70168,
    },
    JointLimits {
        lower: -2.147,
        upper: 1.047,
    },
    JointLimits {
        lower: -3.05418,
        upper: 3.05418,
    },
    JointLimits {
        lower: -0.05,
        upper: 2.618,
    },
    JointLimits {
        lower: -3.059,
        upper: 3.059,
    },
    JointLimits {
        lower: -1.5708,
        upper: 2.094,
    },
    JointLimits {
        lower: -3.059,
        upper: 3.059,
    },
];

/// Velocity limits of `s0 … w2`, rad/s (baxter_description URDF).
pub const VELOCITY_LIMITS: JointVector = [1.5, 1.5, 1.5, 1.5, 4.0, 4.0, 4.0];

/// Whether every joint of `q` is within its position limits.
pub fn within_limits(q: &JointVector) -> bool {
    Joint::ALL.iter().all(|j| j.limits().contains(q[j.index()]))
}

/// `q` with every joint clamped into its position limits.
pub fn clamp_to_limits(q: &JointVector) -> JointVector {
    let mut out = *q;
    for j in Joint::ALL {
        out[j.index()] = j.limits().clamp(q[j.index()]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_sdk() {
        assert_eq!(Arm::Left.joint_name(Joint::S0), "left_s0");
        assert_eq!(Arm::Right.joint_name(Joint::W2), "right_w2");
        for arm in Arm::BOTH {
            for j in Joint::ALL {
                assert_eq!(arm.joint_name(j), format!("{}_{}", arm.side(), j.suffix()));
                assert_eq!(Arm::parse_joint_name(arm.joint_name(j)), Some((arm, j)));
            }
        }
        assert_eq!(Arm::parse_joint_name("head_pan"), None);
    }

    #[test]
    fn arms_parse_and_display() {
        assert_eq!("left".parse::<Arm>(), Ok(Arm::Left));
        assert_eq!(Arm::Right.to_string(), "right");
        assert!("Left".parse::<Arm>().is_err());
        assert_eq!(Arm::Left.other(), Arm::Right);
    }

    #[test]
    fn neutral_is_within_limits() {
        assert!(within_limits(&NEUTRAL));
        assert_eq!(clamp_to_limits(&NEUTRAL), NEUTRAL);
        let far = [10.0; JOINT_COUNT];
        let clamped = clamp_to_limits(&far);
        assert!(within_limits(&clamped));
        assert_eq!(clamped[1], 1.047);
    }

    #[test]
    fn select_by_name_in_any_order() {
        let names = [
            "head_pan", "right_s0", "left_w2", "left_w1", "left_w0", "left_e1", "left_e0",
            "left_s1", "left_s0",
        ];
        let values = [9.0, 8.0, 7.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0];
        assert_eq!(
            Arm::Left.select_joints(&names, &values),
            Ok([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
        );
        assert_eq!(
            Arm::Right.select_joints(&names, &values),
            Err(SelectError::MissingJoint { name: "right_s1" })
        );
        assert_eq!(
            Arm::Left.select_joints(&names, &values[..3]),
            Err(SelectError::LengthMismatch {
                names: 9,
                values: 3
            })
        );
    }
}
