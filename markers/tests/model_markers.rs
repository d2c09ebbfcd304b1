//! The model's markers against the kinematics: one ellipsoid per state, centred on
//! the FK of the state's mean, shaped by the Jacobian-propagated covariance
//! (checked with a Jacobian of finite differences, not the analytic one the crate
//! uses), and a `DELETEALL` before a smaller model.

use baxter::{Arm, NEUTRAL};
use hsmm::{LearnerParams, Model, OnlineLearner};
use markers::model::{NS_LABELS, NS_STATES, NS_TRANSITIONS};
use markers::{MarkerSettings, ModelMarkers};
use msgs::{Marker, MarkerArray, Time};
use nalgebra::{DMatrix, Matrix3, Quaternion, UnitQuaternion, Vector3};

/// Joint-space demonstrations: a reach from NEUTRAL, with a deterministic
/// quasi-noise (a fixed LCG: uniform ±noise per sample).
fn demos(n: usize, offset: f64) -> Vec<Vec<Vec<f64>>> {
    let mut seed = 12345u64;
    let mut noise = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.01
    };
    (0..n)
        .map(|_| {
            (0..300)
                .map(|t| {
                    let s = (t as f64 / 299.0).min(1.0);
                    (0..7)
                        .map(|j| NEUTRAL[j] + s * (0.6 + offset) * (j as f64 * 0.3 - 0.9) + noise())
                        .collect()
                })
                .collect()
        })
        .collect()
}

fn learn(lambda: f64, demos: &[Vec<Vec<f64>>]) -> Model {
    let params = LearnerParams::new(lambda, 1e-4).unwrap();
    let mut l = OnlineLearner::new(params, Arm::Left.joint_name_strings(), 0.01).unwrap();
    for d in demos {
        l.begin_demonstration();
        for x in d {
            l.observe(x).unwrap();
        }
        l.end_demonstration();
    }
    l.model().unwrap()
}

fn of_ns<'a>(a: &'a MarkerArray, ns: &'a str) -> impl Iterator<Item = &'a Marker> + 'a {
    a.markers.iter().filter(move |m| m.ns == ns)
}

/// ∂p/∂q by central differences (h = 1e-6 rad).
fn numeric_jacobian(q: &[f64; 7]) -> DMatrix<f64> {
    let mut j = DMatrix::zeros(3, 7);
    for i in 0..7 {
        let (mut a, mut b) = (*q, *q);
        a[i] += 1e-6;
        b[i] -= 1e-6;
        let d = (baxter::tip_position(Arm::Left, &a) - baxter::tip_position(Arm::Left, &b)) / 2e-6;
        j.set_column(i, &d);
    }
    j
}

#[test]
fn one_ellipsoid_per_state_at_the_fk_of_its_mean_shaped_by_j_sigma_jt() {
    let model = learn(0.15, &demos(3, 0.0));
    let k = model.state_count();
    assert!(k >= 3, "{k} states");
    let settings = MarkerSettings::default();
    let sigmas = settings.sigmas;
    let mut b = ModelMarkers::new(settings);
    let a = b.build(&model, Time { sec: 5, nanosec: 0 }).unwrap();
    let states: Vec<&Marker> = of_ns(&a, NS_STATES).collect();
    assert_eq!(states.len(), k);
    assert_eq!(of_ns(&a, NS_LABELS).count(), k);
    assert!(of_ns(&a, NS_TRANSITIONS).count() >= k - 1);
    assert_ne!(
        a.markers[0].action,
        Marker::DELETEALL,
        "nothing to delete the first time"
    );
    for m in &states {
        let i = m.id as usize;
        assert_eq!(m.kind, Marker::SPHERE);
        assert_eq!(m.header.frame_id, "base");
        let q: [f64; 7] = model.means[i].as_slice().try_into().unwrap();
        let fk = baxter::tip_position(Arm::Left, &q);
        let c = &m.pose.position;
        let err = ((c.x - fk.x).powi(2) + (c.y - fk.y).powi(2) + (c.z - fk.z).powi(2)).sqrt();
        assert!(err < 1e-9, "state {i}: centre {err} m from FK(mean)");
        // The covariance the marker draws: R diag((d / 2σ)²) Rᵀ.
        let o = &m.pose.orientation;
        let r = UnitQuaternion::from_quaternion(Quaternion::new(o.w, o.x, o.y, o.z));
        let r = r.to_rotation_matrix();
        let half = Vector3::new(m.scale.x, m.scale.y, m.scale.z) / (2.0 * sigmas);
        let drawn = r.matrix()
            * Matrix3::from_diagonal(&half.component_mul(&half))
            * r.matrix().transpose();
        let j = numeric_jacobian(&q);
        let expected = &j * &model.covariances[i] * j.transpose();
        let expected = Matrix3::from_fn(|r, c| expected[(r, c)]);
        let rel = (drawn - expected).norm() / expected.norm();
        assert!(
            rel < 1e-6,
            "state {i}: drawn covariance off by {rel} (relative)\n{drawn}\n{expected}"
        );
        // Whatever the floor, it is far below these axes (σ ≈ cm).
        assert!(half.min() > markers::style::MIN_DIAMETER / 2.0 / sigmas);
    }
    let labels: Vec<&Marker> = of_ns(&a, NS_LABELS).collect();
    let l0 = labels.iter().find(|m| m.id == 0).unwrap();
    let secs = model.duration_means[0] * model.dt;
    assert_eq!(l0.text, format!("0 · {secs:.2} s"));
}

#[test]
fn deleteall_before_a_smaller_model_only() {
    let fine = learn(0.1, &demos(2, 0.0));
    let coarse = learn(0.4, &demos(2, 0.0));
    assert!(coarse.state_count() < fine.state_count());
    let mut b = ModelMarkers::new(MarkerSettings::default());
    let first = b.build(&coarse, Time::ZERO).unwrap();
    assert!(first.markers.iter().all(|m| m.action == Marker::ADD));
    // The same model again: nothing to delete.
    let again = b.build(&coarse, Time::ZERO).unwrap();
    assert_eq!(again, first);
    let bigger = b.build(&fine, Time::ZERO).unwrap();
    assert!(bigger.markers.iter().all(|m| m.action == Marker::ADD));
    let smaller = b.build(&coarse, Time::ZERO).unwrap();
    assert_eq!(smaller.markers[0].action, Marker::DELETEALL);
    assert_eq!(smaller.markers[1..], first.markers[..]);
}

#[test]
fn bounded_by_the_state_and_arrow_caps() {
    let model = learn(0.05, &demos(4, 0.0));
    let k = model.state_count();
    assert!(k > 6, "{k}");
    let settings = MarkerSettings {
        max_states: 5,
        max_arrows: 3,
        frame_id: "world".into(),
        ..Default::default()
    };
    let a = ModelMarkers::new(settings)
        .build(&model, Time::ZERO)
        .unwrap();
    assert_eq!(of_ns(&a, NS_STATES).count(), 5);
    assert!(of_ns(&a, NS_TRANSITIONS).count() <= 3);
    assert!(a.markers.iter().all(|m| m.header.frame_id == "world"));
    // The drawn states are the most visited ones.
    let mut by_prior: Vec<usize> = (0..k).collect();
    by_prior.sort_by(|&x, &y| model.priors[y].total_cmp(&model.priors[x]).then(x.cmp(&y)));
    let mut top: Vec<i32> = by_prior[..5].iter().map(|&i| i as i32).collect();
    top.sort();
    let drawn: Vec<i32> = of_ns(&a, NS_STATES).map(|m| m.id).collect();
    assert_eq!(drawn, top);
}

#[test]
fn a_model_not_over_one_arm_is_refused() {
    let mut model = learn(0.3, &demos(1, 0.0));
    model.dimension_names[2] = "right_e0".into();
    let mut b = ModelMarkers::new(MarkerSettings::default());
    let e = b.build(&model, Time::ZERO).unwrap_err();
    assert!(e.to_string().contains("right_e0"), "{e}");
}

#[test]
fn the_array_survives_the_wire() {
    let model = learn(0.2, &demos(2, 0.0));
    let a = ModelMarkers::new(MarkerSettings::default())
        .build(&model, Time::ZERO)
        .unwrap();
    let bytes = msgs::to_cdr(&a).unwrap();
    let back: MarkerArray = msgs::from_cdr(&bytes).unwrap();
    assert_eq!(back, a);
}
