//! The kinematic chain from a base link to a tip link of a URDF, its forward
//! kinematics and geometric Jacobian.

use std::collections::HashMap;

use nalgebra::{DMatrix, Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use thiserror::Error;

/// What is wrong with a URDF, a chain or a call.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum KinematicsError {
    /// The URDF text does not parse (the parser's message).
    #[error("URDF does not parse: {0}")]
    Urdf(String),
    /// The URDF has no link of this name.
    #[error("URDF of robot {robot:?} has no link {link:?} (check the base/tip link parameters)")]
    UnknownLink {
        /// The link asked for.
        link: String,
        /// The robot's name in the URDF.
        robot: String,
    },
    /// The tip is not below the base in the URDF's tree.
    #[error(
        "link {tip:?} is not below link {base:?} in the URDF: no chain from the one to the other"
    )]
    NotConnected {
        /// The base link.
        base: String,
        /// The tip link.
        tip: String,
    },
    /// A joint on the chain is of a kind a serial chain cannot hold.
    #[error("joint {joint:?} is {kind}: only revolute, continuous, prismatic and fixed joints are supported")]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: String,
    },
    /// A movable joint's axis is zero or not finite.
    #[error("joint {joint:?} has axis {axis:?}: needs a finite non-zero axis")]
    BadAxis {
        /// The joint.
        joint: String,
        /// The axis.
        axis: [f64; 3],
    },
    /// A number of the URDF is not finite (an origin).
    #[error("joint {joint:?}: {what} is not finite")]
    NotFiniteOrigin {
        /// The joint.
        joint: String,
        /// Which value.
        what: &'static str,
    },
    /// A movable joint's limits are empty or not numbers.
    #[error("joint {joint:?} has limits [{lower}, {upper}]: need lower ≤ upper")]
    BadLimits {
        /// The joint.
        joint: String,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// No movable joint between base and tip.
    #[error("no movable joint between {base:?} and {tip:?}")]
    NoJoints {
        /// The base link.
        base: String,
        /// The tip link.
        tip: String,
    },
    /// A joint vector of the wrong length.
    #[error("{found} joint values for a chain of {expected} joints")]
    WrongJointCount {
        /// The chain's joints.
        expected: usize,
        /// Values given.
        found: usize,
    },
    /// A joint value or a target is NaN or infinite.
    #[error("{what} is not finite")]
    NotFinite {
        /// Which value.
        what: String,
    },
    /// An IK setting out of range.
    #[error("IK setting {name} = {value} is out of range ({expected})")]
    BadSetting {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
}

/// How a movable joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Turns about its axis, within limits.
    Revolute,
    /// Turns about its axis without limits.
    Continuous,
    /// Slides along its axis, within limits.
    Prismatic,
}

/// One movable joint of a chain.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainJoint {
    /// The URDF joint name (e.g. `right_s0`).
    pub name: String,
    /// How it moves.
    pub kind: JointKind,
    /// The pose of the joint frame in the previous movable joint's frame (or the
    /// base): the fixed joints between them and the joint's own `<origin>`.
    pub origin: Isometry3<f64>,
    /// The axis in the joint frame (unit).
    pub axis: Unit<Vector3<f64>>,
    /// `<limit lower>` (−∞ for a continuous joint).
    pub lower: f64,
    /// `<limit upper>` (+∞ for a continuous joint).
    pub upper: f64,
    /// `<limit velocity>` (rad/s or m/s).
    pub velocity: f64,
}

impl ChainJoint {
    /// The joint's motion at value `q`.
    fn motion(&self, q: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Revolute | JointKind::Continuous => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&self.axis, q),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(self.axis.into_inner() * q),
                UnitQuaternion::identity(),
            ),
        }
    }
}

/// The movable joints from a base link to a tip link, and the fixed transform
/// from the last movable joint to the tip (plus an optional tool offset).
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    base: String,
    tip: String,
    joints: Vec<ChainJoint>,
    /// Tip in the last movable joint's frame.
    tool: Isometry3<f64>,
}

/// URDF `<origin xyz rpy>`: translation, then `Rz(yaw)·Ry(pitch)·Rx(roll)` (fixed
/// axes), nalgebra's `from_euler_angles(roll, pitch, yaw)`.
fn origin(joint: &urdf_rs::Joint) -> Result<Isometry3<f64>, KinematicsError> {
    let [x, y, z] = joint.origin.xyz.0;
    let [roll, pitch, yaw] = joint.origin.rpy.0;
    for (what, v) in [
        ("origin xyz", [x, y, z]),
        ("origin rpy", [roll, pitch, yaw]),
    ] {
        if v.iter().any(|c| !c.is_finite()) {
            return Err(KinematicsError::NotFiniteOrigin {
                joint: joint.name.clone(),
                what,
            });
        }
    }
    Ok(Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    ))
}

impl Chain {
    /// The chain from `base` to `tip` of a URDF text (e.g. the `/robot_description`
    /// string that `robot_state_publisher` latches).
    ///
    /// # Errors
    /// [`KinematicsError::Urdf`] when it does not parse; the errors of
    /// [`Chain::from_robot`].
    pub fn from_urdf_str(urdf: &str, base: &str, tip: &str) -> Result<Self, KinematicsError> {
        let robot =
            urdf_rs::read_from_string(urdf).map_err(|e| KinematicsError::Urdf(e.to_string()))?;
        Self::from_robot(&robot, base, tip)
    }

    /// The chain from `base` to `tip` of a URDF file.
    ///
    /// # Errors
    /// As [`Chain::from_urdf_str`], the file named in the parse error.
    pub fn from_urdf_file(
        path: &std::path::Path,
        base: &str,
        tip: &str,
    ) -> Result<Self, KinematicsError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| KinematicsError::Urdf(format!("{}: {e}", path.display())))?;
        Self::from_urdf_str(&text, base, tip).map_err(|e| match e {
            KinematicsError::Urdf(m) => KinematicsError::Urdf(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// The chain from `base` to `tip` of a parsed URDF: walks up from `tip`
    /// through each link's parent joint until `base`.
    ///
    /// # Errors
    /// [`KinematicsError::UnknownLink`], [`KinematicsError::NotConnected`],
    /// [`KinematicsError::UnsupportedJoint`], [`KinematicsError::BadAxis`],
    /// [`KinematicsError::BadLimits`], [`KinematicsError::NoJoints`].
    pub fn from_robot(
        robot: &urdf_rs::Robot,
        base: &str,
        tip: &str,
    ) -> Result<Self, KinematicsError> {
        for link in [base, tip] {
            if !robot.links.iter().any(|l| l.name == link) {
                return Err(KinematicsError::UnknownLink {
                    link: link.to_string(),
                    robot: robot.name.clone(),
                });
            }
        }
        let parent_joint: HashMap<&str, &urdf_rs::Joint> = robot
            .joints
            .iter()
            .map(|j| (j.child.link.as_str(), j))
            .collect();
        // tip → base, then reversed.
        let mut path = Vec::new();
        let mut link = tip;
        while link != base {
            let joint = parent_joint
                .get(link)
                .ok_or_else(|| KinematicsError::NotConnected {
                    base: base.to_string(),
                    tip: tip.to_string(),
                })?;
            if path.len() > robot.joints.len() {
                // A loop in a malformed URDF.
                return Err(KinematicsError::NotConnected {
                    base: base.to_string(),
                    tip: tip.to_string(),
                });
            }
            path.push(*joint);
            link = &joint.parent.link;
        }
        path.reverse();
        let mut joints = Vec::new();
        let mut pending = Isometry3::identity();
        for joint in path {
            let o = origin(joint)?;
            let kind = match joint.joint_type {
                urdf_rs::JointType::Fixed => {
                    pending *= o;
                    continue;
                }
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                ref other => {
                    return Err(KinematicsError::UnsupportedJoint {
                        joint: joint.name.clone(),
                        kind: format!("{other:?}").to_lowercase(),
                    })
                }
            };
            let a = joint.axis.xyz.0;
            let axis = Vector3::from(a);
            if !(axis.iter().all(|c| c.is_finite()) && axis.norm() > 1e-12) {
                return Err(KinematicsError::BadAxis {
                    joint: joint.name.clone(),
                    axis: a,
                });
            }
            let (lower, upper) = match kind {
                JointKind::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
                _ => (joint.limit.lower, joint.limit.upper),
            };
            if lower.is_nan() || upper.is_nan() || lower > upper {
                return Err(KinematicsError::BadLimits {
                    joint: joint.name.clone(),
                    lower,
                    upper,
                });
            }
            joints.push(ChainJoint {
                name: joint.name.clone(),
                kind,
                origin: pending * o,
                axis: Unit::new_normalize(axis),
                lower,
                upper,
                velocity: joint.limit.velocity,
            });
            pending = Isometry3::identity();
        }
        if joints.is_empty() {
            return Err(KinematicsError::NoJoints {
                base: base.to_string(),
                tip: tip.to_string(),
            });
        }
        Ok(Chain {
            base: base.to_string(),
            tip: tip.to_string(),
            joints,
            tool: pending,
        })
    }

    /// The same chain with a tool offset after the tip (the tool frame in the tip
    /// link's frame), e.g. a finger length the URDF does not have.
    pub fn with_tool(mut self, tool: Isometry3<f64>) -> Self {
        self.tool *= tool;
        self
    }

    /// The base link.
    pub fn base(&self) -> &str {
        &self.base
    }

    /// The tip link.
    pub fn tip(&self) -> &str {
        &self.tip
    }

    /// The movable joints, base first.
    pub fn joints(&self) -> &[ChainJoint] {
        &self.joints
    }

    /// The joint names, base first (the order of every joint vector).
    pub fn joint_names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// `n`, the movable joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Whether `q` is within every joint's limits.
    pub fn within_limits(&self, q: &[f64]) -> bool {
        q.len() == self.dof()
            && self
                .joints
                .iter()
                .zip(q)
                .all(|(j, &v)| j.lower <= v && v <= j.upper)
    }

    /// `q` clamped into the limits.
    pub fn clamp(&self, q: &[f64]) -> Vec<f64> {
        self.joints
            .iter()
            .zip(q)
            .map(|(j, &v)| v.clamp(j.lower, j.upper))
            .collect()
    }

    pub(crate) fn check_q(&self, q: &[f64]) -> Result<(), KinematicsError> {
        if q.len() != self.dof() {
            return Err(KinematicsError::WrongJointCount {
                expected: self.dof(),
                found: q.len(),
            });
        }
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(KinematicsError::NotFinite {
                what: format!("joint {} ({})", self.joints[i].name, q[i]),
            });
        }
        Ok(())
    }

    /// The tool pose in the base frame at joint values `q` (base first).
    ///
    /// # Errors
    /// [`KinematicsError::WrongJointCount`], [`KinematicsError::NotFinite`].
    pub fn forward(&self, q: &[f64]) -> Result<Isometry3<f64>, KinematicsError> {
        self.check_q(q)?;
        Ok(self.forward_unchecked(q))
    }

    pub(crate) fn forward_unchecked(&self, q: &[f64]) -> Isometry3<f64> {
        let mut pose = Isometry3::identity();
        for (j, &v) in self.joints.iter().zip(q) {
            pose = pose * j.origin * j.motion(v);
        }
        pose * self.tool
    }

    /// The tool pose and the geometric Jacobian `J(q)` (6 × n, in the base
    /// frame): rows 0–2 the tool point's linear velocity, rows 3–5 the angular
    /// velocity, per unit joint velocity. A revolute joint with world axis `z_i`
    /// through `p_i` gives `[z_i × (p − p_i); z_i]`, a prismatic one `[z_i; 0]`
    /// (Siciliano et al., *Robotics*, eq. 3.30).
    ///
    /// # Errors
    /// As [`Chain::forward`].
    pub fn jacobian(&self, q: &[f64]) -> Result<(Isometry3<f64>, DMatrix<f64>), KinematicsError> {
        self.check_q(q)?;
        Ok(self.jacobian_unchecked(q))
    }

    pub(crate) fn jacobian_unchecked(&self, q: &[f64]) -> (Isometry3<f64>, DMatrix<f64>) {
        let n = self.dof();
        let mut axes = Vec::with_capacity(n);
        let mut pose = Isometry3::identity();
        for (j, &v) in self.joints.iter().zip(q) {
            pose *= j.origin;
            axes.push((pose.rotation * j.axis.into_inner(), pose.translation.vector));
            pose *= j.motion(v);
        }
        let tool = pose * self.tool;
        let p = tool.translation.vector;
        let mut jac = DMatrix::zeros(6, n);
        for (i, ((z, origin), joint)) in axes.iter().zip(&self.joints).enumerate() {
            match joint.kind {
                JointKind::Revolute | JointKind::Continuous => {
                    let v = z.cross(&(p - origin));
                    jac.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
                    jac.fixed_view_mut::<3, 1>(3, i).copy_from(z);
                }
                JointKind::Prismatic => {
                    jac.fixed_view_mut::<3, 1>(0, i).copy_from(z);
                }
            }
        }
        (tool, jac)
    }
}
