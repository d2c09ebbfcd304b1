//! Forward kinematics of the gripper tip.
//!
//! Source: the `baxter_description` URDF (`baxter_base.urdf.xacro`,
//! `baxter_arm.urdf.xacro`, `rethink_electric_gripper.xacro`) as tabulated in
//! `shared/notes/baxter.md`, with the extended narrow finger
//! ([`FINGER_LENGTH`] = 0.1127 m). Not the DH parameters of Ju et al. 2015, which
//! differ from the URDF by about 1 cm at the tip.
//!
//! Frames: the result is in Baxter's `base` frame (x forward, y to the robot's
//! left, z up; the `torso` frame coincides with it). The chain is
//! `base → <arm>_arm_mount → s0 → s1 → e0 → e1 → w0 → w1 → w2 → hand → gripper_base
//! → tip`; every joint turns about its own `z` axis, and every fixed or joint
//! origin is a URDF `<origin xyz rpy>`: a translation, then the fixed-axis
//! roll–pitch–yaw rotation `Rz(yaw)·Ry(pitch)·Rx(roll)`.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

use nalgebra::{Isometry3, Point3, SMatrix, Translation3, UnitQuaternion, Vector3};

use crate::joints::{Arm, JointVector, JOINT_COUNT};

/// Length of the extended narrow finger of the electric gripper, metres.
pub const FINGER_LENGTH: f64 = 0.1127;

/// A URDF `<origin xyz="…" rpy="…"/>`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Origin {
    /// Translation, metres.
    pub xyz: [f64; 3],
    /// Fixed-axis roll, pitch, yaw, radians.
    pub rpy: [f64; 3],
}

impl Origin {
    /// The rigid transform from the child frame to the parent frame.
    pub fn isometry(&self) -> Isometry3<f64> {
        let [x, y, z] = self.xyz;
        let [roll, pitch, yaw] = self.rpy;
        // nalgebra's from_euler_angles applies roll, then pitch, then yaw about
        // fixed axes: Rz(yaw)·Ry(pitch)·Rx(roll), the URDF convention.
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        )
    }
}

/// Joint `<arm>_arm_mount` (torso → arm mount), per arm.
pub fn mount_origin(arm: Arm) -> Origin {
    match arm {
        Arm::Left => Origin {
            xyz: [0.024645, 0.219645, 0.118588],
            rpy: [0.0, 0.0, FRAC_PI_4],
        },
        Arm::Right => Origin {
            xyz: [0.024645, -0.219645, 0.118588],
            rpy: [0.0, 0.0, -FRAC_PI_4],
        },
    }
}

/// Origins of the revolute joints `s0 … w2`, the same for both arms.
pub const JOINT_ORIGINS: [Origin; JOINT_COUNT] = [
    Origin {
        xyz: [0.055695, 0.0, 0.011038],
        rpy: [0.0, 0.0, 0.0],
    },
    Origin {
        xyz: [0.069, 0.0, 0.27035],
        rpy: [-FRAC_PI_2, 0.0, 0.0],
    },
    Origin {
        xyz: [0.102, 0.0, 0.0],
        rpy: [FRAC_PI_2, 0.0, FRAC_PI_2],
    },
    Origin {
        xyz: [0.069, 0.0, 0.26242],
        rpy: [-FRAC_PI_2, -FRAC_PI_2, 0.0],
    },
    Origin {
        xyz: [0.10359, 0.0, 0.0],
        rpy: [FRAC_PI_2, 0.0, FRAC_PI_2],
    },
    Origin {
        xyz: [0.01, 0.0, 0.2707],
        rpy: [-FRAC_PI_2, -FRAC_PI_2, 0.0],
    },
    Origin {
        xyz: [0.115975, 0.0, 0.0],
        rpy: [FRAC_PI_2, 0.0, FRAC_PI_2],
    },
];

/// Distance from the `w2` frame to the gripper tip along `w2`'s `z` axis, metres:
/// `hand` (0.11355) + `gripper_base` (0.025) + tip (`FINGER_LENGTH` + 0.02).
pub const TOOL_LENGTH: f64 = 0.11355 + 0.025 + FINGER_LENGTH + 0.02;

/// Pose of the gripper tip in the `base` frame for joint angles `q` (`s0 … w2`,
/// radians). The tip's `z` axis is the approach direction.
pub fn tip_pose(arm: Arm, q: &JointVector) -> Isometry3<f64> {
    let mut pose = mount_origin(arm).isometry();
    for (origin, &angle) in JOINT_ORIGINS.iter().zip(q) {
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle);
        pose = pose * origin.isometry() * Isometry3::from_parts(Translation3::identity(), turn);
    }
    pose * Translation3::new(0.0, 0.0, TOOL_LENGTH)
}

/// Position of the gripper tip in the `base` frame, metres.
pub fn tip_position(arm: Arm, q: &JointVector) -> Point3<f64> {
    tip_pose(arm, q) * Point3::origin()
}

/// The position Jacobian of the gripper tip, `J = ∂p/∂q` (3 × 7, metres per
/// radian, in the `base` frame): column `i` is `zᵢ × (p − oᵢ)` for joint `i`
/// turning about the unit axis `zᵢ` through the point `oᵢ` (every joint is
/// revolute; Siciliano et al., *Robotics*, eq. 3.30). A covariance `Σ_q` of the
/// joint angles is `J Σ_q Jᵀ` in the tip's position to first order.
pub fn tip_position_jacobian(arm: Arm, q: &JointVector) -> SMatrix<f64, 3, JOINT_COUNT> {
    let mut pose = mount_origin(arm).isometry();
    let mut axes = [(Vector3::zeros(), Vector3::zeros()); JOINT_COUNT];
    for ((origin, &angle), slot) in JOINT_ORIGINS.iter().zip(q).zip(axes.iter_mut()) {
        pose *= origin.isometry();
        *slot = (pose.rotation * Vector3::z(), pose.translation.vector);
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle);
        pose *= Isometry3::from_parts(Translation3::identity(), turn);
    }
    let tip = (pose * Translation3::new(0.0, 0.0, TOOL_LENGTH))
        .translation
        .vector;
    let mut j = SMatrix::<f64, 3, JOINT_COUNT>::zeros();
    for (i, (axis, origin)) in axes.iter().enumerate() {
        j.set_column(i, &axis.cross(&(tip - origin)));
    }
    j
}

#[cfg(test)]
mod jacobian_tests {
    use super::*;

    // Each column against central differences of the FK (h = 1e-6 rad: the
    // difference error is O(h²) ≈ 1e-12 m/rad, rounding O(ε/h) ≈ 1e-10).
    #[test]
    fn matches_finite_differences_of_the_position() {
        let poses: [JointVector; 3] = [
            crate::NEUTRAL,
            [0.3, -0.2, 0.5, 1.1, -0.4, 0.9, 1.3],
            [-0.7, 0.4, -1.2, 0.2, 1.5, -0.3, -2.0],
        ];
        for arm in Arm::BOTH {
            for q in &poses {
                let j = tip_position_jacobian(arm, q);
                let h = 1e-6;
                for i in 0..JOINT_COUNT {
                    let (mut a, mut b) = (*q, *q);
                    a[i] += h;
                    b[i] -= h;
                    let d = (tip_position(arm, &a) - tip_position(arm, &b)) / (2.0 * h);
                    let err = (d - j.column(i)).norm();
                    assert!(err < 1e-8, "{arm:?} {q:?} joint {i}: {err}");
                }
            }
        }
    }
}
