//! The tf buffer: chains, static vs dynamic, interpolation, extrapolation
//! refused, bounded memory, and every error.

use approx::assert_relative_eq;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use tf::{BufferSettings, Stamp, TfBuffer, TfError, Transform, SECOND};

const ID: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

fn buffer() -> TfBuffer {
    TfBuffer::new(BufferSettings::default()).unwrap()
}

fn yaw(angle: f64) -> [f64; 4] {
    let q = UnitQuaternion::from_euler_angles(0.0, 0.0, angle);
    let c = q.quaternion().coords;
    [c.x, c.y, c.z, c.w]
}

fn pose(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

fn close(a: &Isometry3<f64>, b: &Isometry3<f64>, eps: f64) -> bool {
    (a.translation.vector - b.translation.vector).norm() < eps
        && a.rotation.angle_to(&b.rotation) < eps
}

// world ← base ← camera ← panel, world ← operator: a chain and a branch; lookups
// across the branch compose up to the common ancestor and down again.
#[test]
fn chains_compose_through_the_common_ancestor() {
    let mut tf = buffer();
    let world_base = pose([1.0, 2.0, 0.0], [0.0, 0.0, 0.3]);
    let base_camera = pose([0.1, 0.0, 0.8], [0.2, -0.4, 1.0]);
    let camera_panel = pose([0.0, 0.3, 1.2], [-0.1, 0.5, 2.0]);
    let world_op = pose([-1.0, 0.5, 0.2], [0.0, 0.1, -2.5]);
    tf.insert_static(Transform::from_isometry("world", "base", 0, &world_base))
        .unwrap();
    tf.insert_static(Transform::from_isometry("base", "camera", 0, &base_camera))
        .unwrap();
    tf.insert(Transform::from_isometry(
        "camera",
        "panel",
        5 * SECOND,
        &camera_panel,
    ))
    .unwrap();
    tf.insert_static(Transform::from_isometry("world", "operator", 0, &world_op))
        .unwrap();

    let at = 5 * SECOND;
    let base_panel = tf.lookup("base", "panel", at, 0).unwrap();
    assert!(close(&base_panel, &(base_camera * camera_panel), 1e-12));
    let op_panel = tf.lookup("operator", "panel", at, 0).unwrap();
    let expected = world_op.inverse() * world_base * base_camera * camera_panel;
    assert!(close(&op_panel, &expected, 1e-12));
    // The other way round is the inverse; a frame in itself is the identity.
    let panel_op = tf.lookup("panel", "operator", at, 0).unwrap();
    assert!(close(&panel_op, &expected.inverse(), 1e-12));
    assert!(close(
        &tf.lookup("camera", "camera", at, 0).unwrap(),
        &Isometry3::identity(),
        0.0 + 1e-15
    ));
    // A point of the panel, in the operator frame.
    let p = Point3::new(0.1, -0.2, 0.05);
    assert_relative_eq!(op_panel * p, expected * p, epsilon = 1e-12);
}

#[test]
fn static_links_hold_at_any_stamp_dynamic_ones_do_not() {
    let mut tf = buffer();
    tf.insert_static(Transform::new(
        "base",
        "mount",
        3 * SECOND,
        [0.0, 0.0, 1.0],
        ID,
    ))
    .unwrap();
    tf.insert(Transform::new(
        "base",
        "panel",
        3 * SECOND,
        [1.0, 0.0, 0.0],
        ID,
    ))
    .unwrap();
    // Static: its stamp means nothing, any time works.
    for at in [-SECOND, 0, 3 * SECOND, 1000 * SECOND] {
        assert!(tf.lookup("base", "mount", at, 0).is_ok());
    }
    // Dynamic: only at or after its sample, within the age.
    assert!(tf.lookup("base", "panel", 3 * SECOND, 0).is_ok());
    assert!(matches!(
        tf.lookup("mount", "panel", 2 * SECOND, SECOND),
        Err(TfError::BeforeHistory { ref child, .. }) if child == "panel"
    ));
    // A static value is replaced by a newer one (a re-published /tf_static).
    tf.insert_static(Transform::new("base", "mount", 0, [0.0, 0.0, 2.0], ID))
        .unwrap();
    let m = tf.lookup("base", "mount", 0, 0).unwrap();
    assert_eq!(m.translation.vector, Vector3::new(0.0, 0.0, 2.0));
    assert_eq!(tf.history_len("mount"), 1);
}

#[test]
fn interpolates_between_stamps() {
    let mut tf = buffer();
    tf.insert(Transform::new(
        "base",
        "panel",
        0,
        [0.0, 0.0, 0.0],
        yaw(0.0),
    ))
    .unwrap();
    tf.insert(Transform::new(
        "base",
        "panel",
        2 * SECOND,
        [0.2, -0.4, 0.0],
        yaw(1.0),
    ))
    .unwrap();
    let mid = tf.lookup("base", "panel", SECOND / 2, 0).unwrap();
    assert_relative_eq!(
        mid.translation.vector,
        Vector3::new(0.05, -0.1, 0.0),
        epsilon = 1e-12
    );
    assert_relative_eq!(mid.rotation.angle(), 0.25, epsilon = 1e-12);
    // At a sample exactly: that sample.
    let end = tf.lookup("base", "panel", 2 * SECOND, 0).unwrap();
    assert_relative_eq!(end.rotation.angle(), 1.0, epsilon = 1e-12);
    // Out-of-order arrival: a sample between the two is used.
    tf.insert(Transform::new(
        "base",
        "panel",
        SECOND,
        [1.0, 1.0, 1.0],
        yaw(0.0),
    ))
    .unwrap();
    let m = tf.lookup("base", "panel", SECOND, 0).unwrap();
    assert_eq!(m.translation.vector, Vector3::new(1.0, 1.0, 1.0));
    // Slerp takes the short way even when the quaternions have opposite signs.
    let mut tf = buffer();
    tf.insert(Transform::new("a", "b", 0, [0.0; 3], yaw(3.0)))
        .unwrap();
    let q = yaw(-3.0);
    tf.insert(Transform::new(
        "a",
        "b",
        SECOND,
        [0.0; 3],
        [-q[0], -q[1], -q[2], -q[3]],
    ))
    .unwrap();
    let r = tf.lookup("a", "b", SECOND / 2, 0).unwrap();
    assert_relative_eq!(r.rotation.angle(), std::f64::consts::PI, epsilon = 1e-9);
}

#[test]
fn extrapolation_is_refused_the_newest_is_held_only_within_the_age() {
    let mut tf = buffer();
    tf.insert(Transform::new("base", "panel", 10 * SECOND, [0.0; 3], ID))
        .unwrap();
    tf.insert(Transform::new(
        "base",
        "panel",
        11 * SECOND,
        [0.1, 0.0, 0.0],
        ID,
    ))
    .unwrap();
    // Into the future: held (not extrapolated) up to max_age, stale after.
    let held = tf
        .lookup("base", "panel", 11 * SECOND + SECOND / 2, SECOND)
        .unwrap();
    assert_eq!(held.translation.vector, Vector3::new(0.1, 0.0, 0.0));
    let err = tf
        .lookup("base", "panel", 12 * SECOND + 1, SECOND)
        .unwrap_err();
    assert_eq!(
        err,
        TfError::Stale {
            parent: "base".into(),
            child: "panel".into(),
            newest: 11 * SECOND,
            stamp: 12 * SECOND + 1,
            max_age: SECOND,
        }
    );
    assert!(err.to_string().contains("base -> panel is stale"), "{err}");
    // With no age allowed, one nanosecond later is already refused (tf2).
    assert!(matches!(
        tf.lookup("base", "panel", 11 * SECOND + 1, 0),
        Err(TfError::Stale { .. })
    ));
    // Into the past: refused whatever the age.
    assert!(matches!(
        tf.lookup("panel", "base", 10 * SECOND - 1, 100 * SECOND),
        Err(TfError::BeforeHistory { oldest, .. }) if oldest == 10 * SECOND
    ));
    // The stale link is named even deep in a chain.
    tf.insert_static(Transform::new("world", "base", 0, [0.0; 3], ID))
        .unwrap();
    tf.insert(Transform::new(
        "panel",
        "receptacle",
        20 * SECOND,
        [0.0; 3],
        ID,
    ))
    .unwrap();
    match tf.lookup("world", "receptacle", 20 * SECOND, SECOND) {
        Err(TfError::Stale { child, .. }) => assert_eq!(child, "panel"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn history_is_bounded_by_count_and_time() {
    let settings = BufferSettings {
        cache_time: 2 * SECOND,
        max_history: 50,
        max_frames: 4,
    };
    let mut tf = TfBuffer::new(settings).unwrap();
    // 100 Hz for 10 s: 1 000 samples offered, 50 kept (count wins).
    for i in 0..1000 {
        tf.insert(Transform::new(
            "base",
            "panel",
            i * SECOND / 100,
            [i as f64, 0.0, 0.0],
            ID,
        ))
        .unwrap();
        assert!(tf.history_len("panel") <= 50);
    }
    assert_eq!(tf.history_len("panel"), 50);
    assert!(tf.lookup("base", "panel", 950 * SECOND / 100, 0).is_ok());
    assert!(matches!(
        tf.lookup("base", "panel", 949 * SECOND / 100, 0),
        Err(TfError::BeforeHistory { .. })
    ));
    // 1 Hz: time wins (2 s of history is 3 samples).
    for i in 0..10 {
        tf.insert(Transform::new("base", "slow", i * SECOND, [0.0; 3], ID))
            .unwrap();
    }
    assert_eq!(tf.history_len("slow"), 3);
    // Too old for the history: refused, nothing changes.
    let err = tf
        .insert(Transform::new("base", "slow", 6 * SECOND, [0.0; 3], ID))
        .unwrap_err();
    assert!(matches!(err, TfError::TooOld { .. }), "{err}");
    assert_eq!(tf.history_len("slow"), 3);
    // Frames: base, panel, slow, + one more; a fifth is refused.
    tf.insert_static(Transform::new("base", "camera", 0, [0.0; 3], ID))
        .unwrap();
    assert_eq!(
        tf.insert_static(Transform::new("camera", "extra", 0, [0.0; 3], ID))
            .unwrap_err(),
        TfError::TooManyFrames {
            frame: "extra".into(),
            max: 4
        }
    );
    assert_eq!(tf.frame_count(), 4);
}

#[test]
fn bad_transforms_are_refused_with_the_frame_named() {
    let mut tf = buffer();
    tf.insert(Transform::new("base", "panel", 0, [0.0; 3], ID))
        .unwrap();
    let cases: Vec<(Transform, &str)> = vec![
        (
            Transform::new("", "x", 0, [0.0; 3], ID),
            "parent frame (header.frame_id) is empty",
        ),
        (
            Transform::new("base", "", 0, [0.0; 3], ID),
            "child frame (child_frame_id) is empty",
        ),
        (Transform::new("x", "x", 0, [0.0; 3], ID), "its own parent"),
        (
            Transform::new("base", "x", 0, [0.0, f64::NAN, 0.0], ID),
            "base -> x: translation.y is not finite (NaN)",
        ),
        (
            Transform::new("base", "x", 0, [0.0; 3], [0.0, 0.0, f64::INFINITY, 1.0]),
            "rotation.z is not finite",
        ),
        (
            Transform::new("base", "x", 0, [0.0; 3], [0.0, 0.0, 0.0, 0.0]),
            "base -> x: rotation is not a unit quaternion (norm 0)",
        ),
        (
            Transform::new("base", "x", 0, [0.0; 3], [0.0, 0.0, 0.2, 1.0]),
            "not a unit quaternion",
        ),
        (
            Transform::new("world", "panel", 0, [0.0; 3], ID),
            "frame panel already has parent base; a transform from world is refused",
        ),
        (
            Transform::new("panel", "base", 0, [0.0; 3], ID),
            "would close a loop (base is an ancestor of panel)",
        ),
    ];
    for (t, message) in cases {
        let err = tf.insert(t.clone()).unwrap_err();
        assert!(err.to_string().contains(message), "{t:?}: {err}");
    }
    // A deeper loop: a → b → c, then c → a.
    tf.insert_static(Transform::new("a", "b", 0, [0.0; 3], ID))
        .unwrap();
    tf.insert_static(Transform::new("b", "c", 0, [0.0; 3], ID))
        .unwrap();
    assert!(matches!(
        tf.insert_static(Transform::new("c", "a", 0, [0.0; 3], ID)),
        Err(TfError::Loop { .. })
    ));
    // Static and dynamic do not mix on one child.
    assert_eq!(
        tf.insert_static(Transform::new("base", "panel", 0, [0.0; 3], ID))
            .unwrap_err(),
        TfError::StaticAndDynamic {
            child: "panel".into(),
            existing: "dynamic",
            refused: "static"
        }
    );
    assert!(matches!(
        tf.insert(Transform::new("a", "b", 0, [0.0; 3], ID)),
        Err(TfError::StaticAndDynamic { .. })
    ));
    // A quaternion slightly off is accepted (tf2's tolerance) and normalised.
    tf.insert(Transform::new(
        "base",
        "near",
        0,
        [0.0; 3],
        [0.0, 0.0, 0.0, 1.004],
    ))
    .unwrap();
    let q = tf.lookup("base", "near", 0, 0).unwrap().rotation;
    assert_relative_eq!(q.quaternion().norm(), 1.0, epsilon = 1e-15);
    // Nothing refused changed the tree.
    assert_eq!(tf.parent("panel"), Some("base"));
    assert_eq!(tf.parent("base"), None);
    assert!(!tf.has_frame("x"));
    // Unknown and unconnected frames in lookups.
    assert_eq!(
        tf.lookup("base", "ghost", 0, 0).unwrap_err(),
        TfError::UnknownFrame("ghost".into())
    );
    let err = tf.lookup("base", "c", 0, 0).unwrap_err();
    assert!(matches!(err, TfError::NotConnected { .. }), "{err}");
    assert!(
        err.to_string().contains("base and c are not connected"),
        "{err}"
    );
    // Settings.
    assert!(matches!(
        TfBuffer::new(BufferSettings {
            max_history: 0,
            ..Default::default()
        }),
        Err(TfError::BadSettings {
            name: "max_history",
            ..
        })
    ));
}

fn arb_pose() -> impl Strategy<Value = Isometry3<f64>> {
    (
        prop::array::uniform3(-2.0..2.0f64),
        prop::array::uniform3(-3.0..3.0f64),
    )
        .prop_map(|(t, r)| pose(t, r))
}

proptest! {
    // A random chain: looking up the leaf in the root is the product of the
    // links; the other way, its inverse; interpolation at a sample's stamp is that
    // sample.
    #[test]
    fn random_chains(links in prop::collection::vec(arb_pose(), 1..6), later in prop::collection::vec(arb_pose(), 1..6)) {
        let mut tf = buffer();
        let n = links.len().min(later.len());
        let mut product = Isometry3::identity();
        let mut product_later = Isometry3::identity();
        for i in 0..n {
            let (parent, child) = (format!("f{i}"), format!("f{}", i + 1));
            if i % 2 == 0 {
                tf.insert(Transform::from_isometry(parent.clone(), child.clone(), 0, &links[i])).unwrap();
                tf.insert(Transform::from_isometry(parent, child, SECOND, &later[i])).unwrap();
                product_later *= later[i];
            } else {
                tf.insert_static(Transform::from_isometry(parent, child, 0, &links[i])).unwrap();
                product_later *= links[i];
            }
            product *= links[i];
        }
        let leaf = format!("f{n}");
        let at: Stamp = 0;
        prop_assert!(close(&tf.lookup("f0", &leaf, at, 0).unwrap(), &product, 1e-9));
        prop_assert!(close(&tf.lookup(&leaf, "f0", at, 0).unwrap(), &product.inverse(), 1e-9));
        prop_assert!(close(&tf.lookup("f0", &leaf, SECOND, 0).unwrap(), &product_later, 1e-9));
    }
}
