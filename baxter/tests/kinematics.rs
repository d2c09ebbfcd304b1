//! Forward kinematics checked against an independent formulation.
//!
//! `baxter::tip_pose` composes URDF origins link by link. Here the same arm is
//! written as a product of exponentials (screw axes at the zero pose), with the
//! zero-pose axes and joint positions derived by hand from the URDF table of
//! `shared/notes/baxter.md`:
//!
//! In the arm-mount frame, at q = 0, the joint frames are (x, y, z axes as columns):
//! - s0: R = I, origin o0 = (0.055695, 0, 0.011038).
//! - s1: R1 = Rx(−π/2): x=(1,0,0) y=(0,0,−1) z=(0,1,0); o1 = o0 + (0.069, 0, 0.27035).
//! - e0: R2 = R1·Rz(π/2)Rx(π/2): x=(0,0,−1) y=(0,1,0) z=(1,0,0); o2 = o1 + 0.102·x1.
//! - e1: R3 = R2·Ry(−π/2)Rx(−π/2) = R1 (the two fixed rotations cancel);
//!   o3 = o2 + 0.069·x2 + 0.26242·z2.
//! - w0, w1, w2 repeat the pattern: o4 = o3 + 0.10359·x3, o5 = o4 + 0.01·x4 + 0.2707·z4,
//!   o6 = o5 + 0.115975·x5.
//! - tip: o6 + (0.11355 + 0.025 + 0.1127 + 0.02)·z6, z6 = (1,0,0).
//!
//! So at q = 0 the arm points straight along the mount's x axis, and the tip is at
//! x = 0.055695 + 0.069 + 0.102 + 0.26242 + 0.10359 + 0.2707 + 0.115975 + 0.27125
//! = 1.25063, z = 0.011038 + 0.27035 − 0.069 − 0.01 = 0.202388 in the mount frame.

use std::f64::consts::FRAC_PI_4;

use approx::assert_relative_eq;
use baxter::{mirror_joints, tip_pose, tip_position, Arm, JointVector, POSITION_LIMITS};
use nalgebra::{Point3, Rotation3, Unit, Vector3};
use proptest::prelude::*;

/// Zero-pose screw axes in the mount frame: (direction, a point on the axis).
const AXES: [([f64; 3], [f64; 3]); 7] = [
    ([0.0, 0.0, 1.0], [0.055695, 0.0, 0.011038]),
    ([0.0, 1.0, 0.0], [0.124695, 0.0, 0.281388]),
    ([1.0, 0.0, 0.0], [0.226695, 0.0, 0.281388]),
    ([0.0, 1.0, 0.0], [0.489115, 0.0, 0.212388]),
    ([1.0, 0.0, 0.0], [0.592705, 0.0, 0.212388]),
    ([0.0, 1.0, 0.0], [0.863405, 0.0, 0.202388]),
    ([1.0, 0.0, 0.0], [0.97938, 0.0, 0.202388]),
];
/// Tip at the zero pose, mount frame.
const TIP_ZERO: [f64; 3] = [1.25063, 0.0, 0.202388];

/// Arm mount: (translation, yaw).
fn mount(arm: Arm) -> (Vector3<f64>, f64) {
    match arm {
        Arm::Left => (Vector3::new(0.024645, 0.219645, 0.118588), FRAC_PI_4),
        Arm::Right => (Vector3::new(0.024645, -0.219645, 0.118588), -FRAC_PI_4),
    }
}

/// Product of exponentials: tip position and approach axis in the base frame.
fn poe(arm: Arm, q: &JointVector) -> (Point3<f64>, Vector3<f64>) {
    let mut p = Vector3::from(TIP_ZERO);
    let mut approach = Vector3::x();
    for ((w, c), &angle) in AXES.iter().zip(q).rev() {
        let r = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::from(*w)), angle);
        let c = Vector3::from(*c);
        p = r * (p - c) + c;
        approach = r * approach;
    }
    let (t, yaw) = mount(arm);
    let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
    (Point3::from(rz * p + t), rz * approach)
}

#[test]
fn zero_pose_by_hand() {
    let c = FRAC_PI_4.cos();
    let left = tip_position(Arm::Left, &[0.0; 7]);
    // Rz(π/4)·(1.25063, 0, 0.202388) + mount.
    let expected = Point3::new(
        1.25063 * c + 0.024645,
        1.25063 * c + 0.219645,
        0.202388 + 0.118588,
    );
    assert_relative_eq!(left, expected, epsilon = 1e-12);
    assert_relative_eq!(
        left,
        Point3::new(0.908974, 1.103974, 0.320976),
        epsilon = 1e-6
    );
    let right = tip_position(Arm::Right, &[0.0; 7]);
    assert_relative_eq!(
        right,
        Point3::new(expected.x, -expected.y, expected.z),
        epsilon = 1e-12
    );
    // The approach axis points along the arm: (cos 45°, ±sin 45°, 0).
    let approach = tip_pose(Arm::Left, &[0.0; 7]).rotation * Vector3::z();
    assert_relative_eq!(approach, Vector3::new(c, c, 0.0), epsilon = 1e-12);
}

#[test]
fn single_joint_by_hand() {
    // s1 = +π/2 turns the straight arm about the shoulder-pitch axis (mount y
    // through o1) until it points down. Ry(π/2) maps (x, y, z) to (z, y, −x), so
    // the tip's offset from o1, (dx, 0, dz), becomes (dz, 0, −dx).
    let mut q = [0.0; 7];
    q[1] = std::f64::consts::FRAC_PI_2;
    let (dx, dz) = (1.25063 - 0.124695, 0.202388 - 0.281388);
    let local = Vector3::new(0.124695 + dz, 0.0, 0.281388 - dx);
    let c = FRAC_PI_4.cos();
    let expected = Point3::new(
        local.x * c + 0.024645,
        local.x * c + 0.219645,
        local.z + 0.118588,
    );
    assert_relative_eq!(tip_position(Arm::Left, &q), expected, epsilon = 1e-12);
}

fn within_limits() -> impl Strategy<Value = JointVector> {
    let [a, b, c, d, e, f, g] = POSITION_LIMITS.map(|l| l.lower..=l.upper);
    (a, b, c, d, e, f, g).prop_map(|(a, b, c, d, e, f, g)| [a, b, c, d, e, f, g])
}

proptest! {
    #[test]
    fn agrees_with_product_of_exponentials(q in within_limits()) {
        for arm in Arm::BOTH {
            let (p, approach) = poe(arm, &q);
            let pose = tip_pose(arm, &q);
            assert_relative_eq!(pose * Point3::origin(), p, epsilon = 1e-9);
            assert_relative_eq!(pose.rotation * Vector3::z(), approach, epsilon = 1e-9);
        }
    }

    #[test]
    fn mirrored_joints_reflect_the_tip(q in within_limits()) {
        let left = tip_pose(Arm::Left, &q);
        let right = tip_pose(Arm::Right, &mirror_joints(&q));
        let reflect = |v: Vector3<f64>| Vector3::new(v.x, -v.y, v.z);
        let (pl, pr) = (left.translation.vector, right.translation.vector);
        assert_relative_eq!(pr, reflect(pl), epsilon = 1e-12);
        // The approach direction is reflected too.
        let (zl, zr) = (left.rotation * Vector3::z(), right.rotation * Vector3::z());
        assert_relative_eq!(zr, reflect(zl), epsilon = 1e-12);
    }
}
