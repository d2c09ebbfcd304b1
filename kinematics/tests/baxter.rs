//! The chain read from a Baxter URDF against the `baxter` crate's hand-coded FK
//! (the oracle), its Jacobian against finite differences, and the IK's
//! properties (limits never left; success over random reachable targets).

mod common;

use baxter::{tip_pose, Arm, JointVector, NEUTRAL};
use common::{baxter_chain, baxter_urdf};
use kinematics::{Chain, IkSettings, KinematicsError, Target};
use nalgebra::{Isometry3, Unit, Vector3};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_q(chain: &Chain, rng: &mut impl Rng) -> Vec<f64> {
    chain
        .joints()
        .iter()
        .map(|j| rng.random_range(j.lower..=j.upper))
        .collect()
}

#[test]
fn reads_the_chain_the_urdf_describes() {
    let chain = baxter_chain(Arm::Right);
    assert_eq!(chain.dof(), 7);
    assert_eq!(chain.joint_names(), Arm::Right.joint_name_strings());
    assert_eq!(chain.joints()[3].lower, -0.05);
    assert_eq!(chain.joints()[3].upper, 2.618);
    assert_eq!(chain.joints()[6].velocity, 4.0);
}

#[test]
fn forward_kinematics_equals_the_baxter_crate_on_random_joints() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for arm in Arm::BOTH {
        let chain = baxter_chain(arm);
        let mut worst: f64 = 0.0;
        for _ in 0..2000 {
            // Beyond the limits too: FK does not care.
            let q: Vec<f64> = (0..7).map(|_| rng.random_range(-3.2..3.2)).collect();
            let qv: JointVector = q.clone().try_into().unwrap();
            let ours = chain.forward(&q).unwrap();
            let oracle = tip_pose(arm, &qv);
            let d = (ours.translation.vector - oracle.translation.vector).norm();
            worst = worst.max(d);
            assert!(d < 1e-9, "{arm}: {d} m at {q:?}");
            assert!(ours.rotation.angle_to(&oracle.rotation) < 1e-9);
        }
        eprintln!("{arm}: worst FK difference {worst:e} m over 2000 random joints");
    }
}

#[test]
fn jacobian_matches_finite_differences() {
    let chain = baxter_chain(Arm::Right);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let h = 1e-6;
    for _ in 0..200 {
        let q = random_q(&chain, &mut rng);
        let (pose, jac) = chain.jacobian(&q).unwrap();
        for i in 0..7 {
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[i] += h;
            qm[i] -= h;
            let (p, m) = (chain.forward(&qp).unwrap(), chain.forward(&qm).unwrap());
            let v = (p.translation.vector - m.translation.vector) / (2.0 * h);
            // Angular velocity: log(R(q+h) R(q−h)ᵀ) / 2h, in the base frame.
            let w = (p.rotation * m.rotation.inverse()).scaled_axis() / (2.0 * h);
            for r in 0..3 {
                assert!(
                    (jac[(r, i)] - v[r]).abs() < 1e-7,
                    "linear {r},{i}: {} vs {}",
                    jac[(r, i)],
                    v[r]
                );
                assert!((jac[(3 + r, i)] - w[r]).abs() < 1e-7, "angular {r},{i}");
            }
        }
        assert_eq!(pose, chain.forward(&q).unwrap());
    }
}

#[test]
fn bad_urdfs_and_calls_are_named() {
    let urdf = baxter_urdf();
    let err = Chain::from_urdf_str(&urdf, "base", "right_finger").unwrap_err();
    assert_eq!(err.to_string(), "URDF of robot \"baxter\" has no link \"right_finger\" (check the base/tip link parameters)");
    let err = Chain::from_urdf_str(&urdf, "left_hand", "right_gripper").unwrap_err();
    assert!(matches!(err, KinematicsError::NotConnected { .. }), "{err}");
    assert!(matches!(
        Chain::from_urdf_str("<robot", "a", "b"),
        Err(KinematicsError::Urdf(_))
    ));
    let err = Chain::from_urdf_str(&urdf, "right_hand", "right_gripper").unwrap_err();
    assert!(matches!(err, KinematicsError::NoJoints { .. }), "{err}");
    let floating = urdf.replacen(
        r#"name="right_s1" type="revolute""#,
        r#"name="right_s1" type="floating""#,
        1,
    );
    let err = Chain::from_urdf_str(&floating, "base", "right_gripper").unwrap_err();
    assert!(
        err.to_string().contains("joint \"right_s1\" is floating"),
        "{err}"
    );
    let zero_axis = urdf.replacen(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 0"/>"#, 1);
    assert!(matches!(
        Chain::from_urdf_str(&zero_axis, "base", "left_gripper"),
        Err(KinematicsError::BadAxis { ref joint, .. }) if joint == "left_s0"
    ));
    let chain = baxter_chain(Arm::Right);
    assert!(matches!(
        chain.forward(&[0.0; 6]),
        Err(KinematicsError::WrongJointCount {
            expected: 7,
            found: 6
        })
    ));
    let err = chain
        .forward(&[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0])
        .unwrap_err();
    assert!(err.to_string().contains("right_s1"), "{err}");
    let bad = IkSettings {
        null_gain: 2.0,
        ..Default::default()
    };
    assert!(matches!(
        chain.solve(
            &Target::Position(nalgebra::Point3::origin()),
            &NEUTRAL,
            &NEUTRAL,
            &bad
        ),
        Err(KinematicsError::BadSetting {
            name: "null_gain",
            ..
        })
    ));
}

#[test]
fn ik_reaches_random_reachable_targets() {
    let chain = baxter_chain(Arm::Right);
    let settings = IkSettings::default();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let trials = 100;
    let mut solved = [0; 3];
    for _ in 0..trials {
        let goal = chain.forward(&random_q(&chain, &mut rng)).unwrap();
        let position = nalgebra::Point3::from(goal.translation.vector);
        let axis = Unit::new_normalize(goal.rotation * Vector3::z());
        for (k, target) in [
            Target::Position(position),
            Target::PositionAxis { position, axis },
            Target::Pose(goal),
        ]
        .iter()
        .enumerate()
        {
            let s = chain.solve(target, &NEUTRAL, &NEUTRAL, &settings).unwrap();
            assert!(chain.within_limits(&s.q));
            if s.converged {
                let (p, a) = chain.task_error(target, &s.q).unwrap();
                assert!(p <= settings.position_tolerance && a <= settings.angle_tolerance);
                solved[k] += 1;
            }
        }
    }
    eprintln!("solved of {trials} (position, position+axis, pose): {solved:?}");
    // Reachable by construction; from the neutral pose a local method misses some.
    assert!(solved[0] as f64 >= 0.95 * trials as f64, "{solved:?}");
    assert!(solved[1] as f64 >= 0.85 * trials as f64, "{solved:?}");
    assert!(solved[2] as f64 >= 0.75 * trials as f64, "{solved:?}");
}

// The redundancy goes to the rest posture: for a target the rest pose reaches,
// the solution is the rest pose (nothing pulls elsewhere); and a null-space
// pull does not move the tool.
#[test]
fn null_space_pulls_toward_rest_without_moving_the_tool() {
    let chain = baxter_chain(Arm::Right);
    let goal = chain.forward(&NEUTRAL).unwrap();
    let position = nalgebra::Point3::from(goal.translation.vector);
    let axis = Unit::new_normalize(goal.rotation * Vector3::z());
    let target = Target::PositionAxis { position, axis };
    // From a start with the same tip: only the null space can move it to rest.
    let start = chain
        .solve(
            &target,
            &[0.3, -0.4, 0.5, 1.0, -0.5, 1.0, 0.4],
            &[0.3, -0.4, 0.5, 1.0, -0.5, 1.0, 0.4],
            &IkSettings::default(),
        )
        .unwrap();
    assert!(start.converged);
    let dist = |q: &[f64]| {
        q.iter()
            .zip(NEUTRAL)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let mut q = start.q.clone();
    let settings = IkSettings {
        null_gain: 0.2,
        ..Default::default()
    };
    for _ in 0..400 {
        q = chain.ik_step(&target, &q, &NEUTRAL, &settings).unwrap();
    }
    let (p, a) = chain.task_error(&target, &q).unwrap();
    assert!(p < 1e-4 && a < 1e-3, "{p} {a}");
    assert!(
        dist(&q) < 0.2 * dist(&start.q).max(1e-3),
        "{} → {}",
        dist(&start.q),
        dist(&q)
    );
}

fn arb_q() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-4.0..4.0f64, 7)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    // Whatever the start (inside or outside the limits), the target (reachable or
    // far away) and the settings, every step stays within the joint limits.
    #[test]
    fn ik_never_leaves_the_joint_limits(
        start in arb_q(),
        rest in arb_q(),
        t in prop::array::uniform3(-2.0..2.0f64),
        ax in prop::array::uniform3(-1.0..1.0f64),
        gain in 0.0..1.0f64,
        step in 0.01..3.0f64,
        kind in 0..3usize,
    ) {
        let chain = baxter_chain(Arm::Right);
        let position = nalgebra::Point3::from(t);
        let axis = Unit::try_new(Vector3::from(ax), 1e-6).unwrap_or(Vector3::z_axis());
        let target = match kind {
            0 => Target::Position(position),
            1 => Target::PositionAxis { position, axis },
            _ => Target::Pose(Isometry3::from_parts(position.coords.into(), nalgebra::UnitQuaternion::from_axis_angle(&axis, ax[0] * 3.0))),
        };
        let settings = IkSettings { null_gain: gain, max_joint_step: step, max_iterations: 30, ..Default::default() };
        let mut q = start;
        for _ in 0..30 {
            q = chain.ik_step(&target, &q, &rest, &settings).unwrap();
            prop_assert!(chain.within_limits(&q), "{q:?}");
        }
        let s = chain.solve(&target, &q, &rest, &settings).unwrap();
        prop_assert!(chain.within_limits(&s.q));
    }
}
