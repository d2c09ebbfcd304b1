//! The TP-HSMM (`hsmm::task`): the product of Gaussians against numpy, learning
//! invariance under a common motion of demonstrations and frames, the product's
//! equivariance, generalisation to a new panel pose, resuming, and bad input.

use approx::assert_relative_eq;
use hsmm::{product_of_gaussians, Frame, LearnerParams, Model, TpError, TpLearner, TpModel};
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde_json::Value;

fn matrix(v: &Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = serde_json::from_value(v.clone()).unwrap();
    DMatrix::from_fn(rows.len(), rows[0].len(), |r, c| rows[r][c])
}

fn vector(v: &Value) -> DVector<f64> {
    DVector::from_vec(serde_json::from_value(v.clone()).unwrap())
}

// Golden values from numpy (tests/data/tp_product.py, np.linalg.inv).
#[test]
fn product_of_gaussians_matches_numpy() {
    let golden: Value = serde_json::from_str(include_str!("data/tp_product.json")).unwrap();
    let cases = golden["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 6);
    for (n, case) in cases.iter().enumerate() {
        let frames: Vec<Frame> = case["frames"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| Frame::new(matrix(&f["a"]), vector(&f["b"])).unwrap())
            .collect();
        let gaussians: Vec<(DVector<f64>, DMatrix<f64>)> = case["gaussians"]
            .as_array()
            .unwrap()
            .iter()
            .map(|g| (vector(&g["mean"]), matrix(&g["covariance"])))
            .collect();
        let refs: Vec<_> = gaussians.iter().map(|(m, c)| (m, c)).collect();
        let (mean, cov) = product_of_gaussians(&refs, &frames, 0).unwrap();
        assert_relative_eq!(
            mean,
            vector(&case["mean"]),
            epsilon = 1e-9,
            max_relative = 1e-9
        );
        assert_relative_eq!(
            cov,
            matrix(&case["covariance"]),
            epsilon = 1e-9,
            max_relative = 1e-9
        );
        eprintln!(
            "case {n}: P = {}, D = {}: equal to numpy",
            frames.len(),
            mean.len()
        );
    }
}

/// A rigid motion `(R, t)` of the position-and-axis space `ξ = [p; a]`.
#[derive(Clone, Copy)]
struct Rigid {
    r: Matrix3<f64>,
    t: Vector3<f64>,
}

impl Rigid {
    fn yaw(angle: f64, t: [f64; 3]) -> Self {
        Rigid {
            r: *Rotation3::from_euler_angles(0.0, 0.0, angle).matrix(),
            t: Vector3::from(t),
        }
    }
    fn then(&self, inner: &Rigid) -> Rigid {
        // self ∘ inner
        Rigid {
            r: self.r * inner.r,
            t: self.r * inner.t + self.t,
        }
    }
    fn frame(&self) -> Frame {
        Frame::position_axis(&self.r, &self.t).unwrap()
    }
    fn apply(&self, x: &[f64]) -> Vec<f64> {
        let p = self.r * Vector3::new(x[0], x[1], x[2]) + self.t;
        let a = self.r * Vector3::new(x[3], x[4], x[5]);
        vec![p.x, p.y, p.z, a.x, a.y, a.z]
    }
}

const DIMS: [&str; 6] = ["x", "y", "z", "ax", "ay", "az"];

/// Hot-stab-like demonstrations: from a start fixed in the base frame to a
/// receptacle fixed in the panel frame (at the panel's origin, approached along
/// the panel's x axis), minimum-jerk, 2 mm noise, then 0.5 s at rest. Each demo's
/// panel is at a different pose (±10 cm, ±20° about z around a nominal pose).
fn demonstrations(seed: u64, count: usize) -> Vec<(Rigid, Vec<Vec<f64>>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 0.002).unwrap();
    (0..count)
        .map(|_| {
            let panel = Rigid::yaw(
                rng.random_range(-0.35..0.35),
                [
                    0.8 + rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                    0.1 + rng.random_range(-0.1..0.1),
                ],
            );
            (panel, trajectory(&panel, &mut rng, &noise))
        })
        .collect()
}

fn trajectory(panel: &Rigid, rng: &mut ChaCha8Rng, noise: &Normal<f64>) -> Vec<Vec<f64>> {
    let start = Vector3::new(0.5, -0.3, 0.3);
    let start_axis = Vector3::new(0.0, 0.0, -1.0);
    let goal = panel.t;
    let goal_axis = panel.r * Vector3::x();
    // The last 5 cm straight in along the axis: a pre-insertion point.
    let pre = goal - goal_axis * 0.05;
    let mut out = Vec::new();
    let n = 150;
    for k in 0..=n {
        let s = k as f64 / n as f64;
        let s = 10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5);
        let p = start + (pre - start) * s;
        let a = (start_axis * (1.0 - s) + goal_axis * s).normalize();
        out.push([p, a]);
    }
    for k in 1..=50 {
        let s = k as f64 / 50.0;
        out.push([pre + (goal - pre) * s, goal_axis]);
    }
    for _ in 0..50 {
        out.push([goal, goal_axis]);
    }
    out.into_iter()
        .map(|[p, a]| {
            let mut x: Vec<f64> = p.iter().chain(a.iter()).copied().collect();
            for v in x.iter_mut().take(3) {
                *v += noise.sample(rng);
            }
            x
        })
        .collect()
}

fn learner() -> TpLearner {
    TpLearner::new(
        LearnerParams::new(0.08, 1e-4).unwrap(),
        vec!["base".into(), "panel".into()],
        DIMS.iter().map(|s| s.to_string()).collect(),
        0.01,
    )
    .unwrap()
}

fn learn(demos: &[(Rigid, Vec<Vec<f64>>)], motion: &Rigid, into: &mut TpLearner) {
    let base = motion.then(&Rigid::yaw(0.0, [0.0; 3]));
    for (panel, samples) in demos {
        let frames = [base.frame(), motion.then(panel).frame()];
        into.begin_demonstration();
        for x in samples {
            into.observe(&motion.apply(x), &frames).unwrap();
        }
        into.end_demonstration();
    }
}

fn assert_same_local_model(a: &TpModel, b: &TpModel, eps: f64) {
    assert_eq!(a.state_count(), b.state_count());
    let (sa, sb) = (a.stacked(), b.stacked());
    assert_eq!(
        sa.statistics, sb.statistics,
        "counts, transitions, durations"
    );
    assert_eq!(sa.duration_means, sb.duration_means);
    for i in 0..a.state_count() {
        for j in 0..a.frame_count() {
            assert_relative_eq!(a.mean(j, i), b.mean(j, i), epsilon = eps);
            assert_relative_eq!(a.covariance(j, i), b.covariance(j, i), epsilon = eps);
        }
    }
}

// The demonstrations and their frames moved together (any rigid motion of the
// world) give the same frame-local data, hence the same model: same assignments,
// counts and durations exactly, Gaussians equal up to rounding.
#[test]
fn learning_is_invariant_to_a_common_motion_of_demos_and_frames() {
    let demos = demonstrations(3, 6);
    let mut here = learner();
    learn(&demos, &Rigid::yaw(0.0, [0.0; 3]), &mut here);
    let here = here.model().unwrap();
    assert!(here.state_count() >= 4, "{} states", here.state_count());
    for (k, motion) in [
        Rigid::yaw(2.5, [3.0, -1.0, 0.5]),
        Rigid::yaw(-0.7, [-10.0, 20.0, -3.0]),
    ]
    .iter()
    .enumerate()
    {
        let mut there = learner();
        learn(&demos, motion, &mut there);
        let there = there.model().unwrap();
        assert_same_local_model(&here, &there, 1e-9);
        // The product follows the motion: μ̂' = A μ̂ + b, Σ̂' = A Σ̂ Aᵀ.
        let (panel, _) = &demos[0];
        let at = [Rigid::yaw(0.0, [0.0; 3]).frame(), panel.frame()];
        let moved = [motion.frame(), motion.then(panel).frame()];
        let p = here.product(&at).unwrap();
        let q = there.product(&moved).unwrap();
        let m = motion.frame();
        for i in 0..p.state_count() {
            assert_relative_eq!(q.means[i], m.to_global(&p.means[i]), epsilon = 1e-9);
            assert_relative_eq!(
                q.covariances[i],
                m.a() * &p.covariances[i] * m.a().transpose(),
                epsilon = 1e-9
            );
        }
        eprintln!("motion {k}: {} states, same model", there.state_count());
    }
}

/// The end state's mean position in the product model.
fn end_point(model: &Model) -> Vector3<f64> {
    let ends = model.end_states();
    let i = *ends
        .iter()
        .max_by(|&&a, &&b| model.duration_means[a].total_cmp(&model.duration_means[b]))
        .unwrap();
    Vector3::new(model.means[i][0], model.means[i][1], model.means[i][2])
}

// At a new panel pose inside the demonstrated range, the end state of the
// product sits near the new receptacle; a model in the base frame alone stays
// where the demonstrations' receptacles were on average. (12 demonstrations,
// λ = 3 cm so that the final rest is a state of its own, γ = 10⁻⁵.)
#[test]
fn the_product_at_a_new_panel_pose_ends_on_its_receptacle() {
    let demos = demonstrations(5, 12);
    let params = LearnerParams::new(0.03, 1e-5).unwrap();
    let mut tp = TpLearner::new(
        params,
        vec!["base".into(), "panel".into()],
        DIMS.iter().map(|s| s.to_string()).collect(),
        0.01,
    )
    .unwrap();
    learn(&demos, &Rigid::yaw(0.0, [0.0; 3]), &mut tp);
    let tp = tp.model().unwrap();
    let mut base_only = TpLearner::new(
        params,
        vec!["base".into()],
        DIMS.iter().map(|s| s.to_string()).collect(),
        0.01,
    )
    .unwrap();
    for (_, samples) in &demos {
        base_only.begin_demonstration();
        for x in samples {
            base_only.observe(x, &[Frame::identity(6)]).unwrap();
        }
        base_only.end_demonstration();
    }
    let base_only = base_only
        .model()
        .unwrap()
        .product(&[Frame::identity(6)])
        .unwrap();
    let mut worst_tp: f64 = 0.0;
    let mut worst_base: f64 = 0.0;
    for (yaw, t) in [
        (0.3, [0.88, 0.08, 0.18]),
        (-0.3, [0.72, -0.09, 0.02]),
        (0.1, [0.8, 0.0, 0.1]),
        (-0.15, [0.9, 0.05, 0.0]),
    ] {
        let panel = Rigid::yaw(yaw, t);
        let model = tp.product(&[Frame::identity(6), panel.frame()]).unwrap();
        worst_tp = worst_tp.max((end_point(&model) - panel.t).norm());
        worst_base = worst_base.max((end_point(&base_only) - panel.t).norm());
    }
    eprintln!(
        "end point error at 4 new panel poses: TP {:.2} mm, base frame only {:.1} mm",
        worst_tp * 1e3,
        worst_base * 1e3
    );
    // 12.1 mm (2026-12-25): the base frame's covariance of the end state, from
    // 12 demonstrations in 6 dimensions, still pulls the product a little.
    assert!(worst_tp < 0.015, "{worst_tp}");
    assert!(worst_base > 0.05, "{worst_base}");
}

// Learning resumes from the model file exactly where it stopped.
#[test]
fn learning_resumes_from_the_model_file() {
    let demos = demonstrations(9, 6);
    let id = Rigid::yaw(0.0, [0.0; 3]);
    let mut once = learner();
    learn(&demos, &id, &mut once);
    let mut first = learner();
    learn(&demos[..3], &id, &mut first);
    let json = first.model().unwrap().to_json();
    let saved = TpModel::from_json(&json).unwrap();
    assert_eq!(saved, first.model().unwrap());
    let mut resumed = TpLearner::from_model(&saved).unwrap();
    learn(&demos[3..], &id, &mut resumed);
    assert_same_local_model(&once.model().unwrap(), &resumed.model().unwrap(), 1e-12);
    assert!(
        json.starts_with("{\"format\":\"hsmm-tp-model/1\",\"frame_names\":[\"base\",\"panel\"]"),
        "{}",
        &json[..80]
    );
}

#[test]
fn bad_input_is_named() {
    let mut l = learner();
    l.begin_demonstration();
    let x = [0.0; 6];
    let f = Frame::identity(6);
    let err = l.observe(&x, std::slice::from_ref(&f)).unwrap_err();
    assert_eq!(
        err.to_string(),
        "1 frames given, the model has 2 (base, panel)"
    );
    let err = l.observe(&x, &[f.clone(), Frame::identity(3)]).unwrap_err();
    assert_eq!(err.to_string(), "frame panel: dimension 3 for samples of 6");
    let err = l
        .observe(
            &[0.0, f64::NAN, 0.0, 0.0, 0.0, 1.0],
            &[f.clone(), f.clone()],
        )
        .unwrap_err();
    assert!(err.to_string().contains("(y) is NaN"), "{err}");
    assert!(l.model().is_none(), "nothing was learned");
    let err = Frame::new(DMatrix::from_element(3, 3, 1.0), DVector::zeros(3)).unwrap_err();
    assert!(err.to_string().contains("A is singular"), "{err}");
    let err = Frame::new(DMatrix::identity(3, 3), DVector::from_element(3, f64::NAN)).unwrap_err();
    assert!(err.to_string().contains("NaN or infinite"), "{err}");
    let err = Frame::position_axis(&(Matrix3::identity() * 2.0), &Vector3::zeros()).unwrap_err();
    assert!(err.to_string().contains("R is not a rotation"), "{err}");
    for names in [
        vec![],
        vec!["a".to_string(), "a".to_string()],
        vec!["a/b".to_string()],
    ] {
        let err = TpLearner::new(
            LearnerParams::new(0.1, 1e-4).unwrap(),
            names,
            vec!["x".into()],
            0.01,
        )
        .unwrap_err();
        assert!(matches!(err, TpError::BadFrameNames(_)), "{err}");
    }
    // A model file whose per-state covariance couples two frames is not a TP model.
    learn(&demonstrations(1, 1), &Rigid::yaw(0.0, [0.0; 3]), &mut l);
    let model = l.model().unwrap();
    let mut stacked = model.stacked().clone();
    stacked.covariances[0][(0, 6)] = 1e-6;
    stacked.covariances[0][(6, 0)] = 1e-6;
    let err = TpModel::new(
        model.frame_names().to_vec(),
        model.dimension_names().to_vec(),
        stacked,
    )
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("covariance of state 0 couples two frames"),
        "{err}"
    );
    let err = TpModel::from_json(
        &model
            .to_json()
            .replace("hsmm-tp-model/1", "hsmm-tp-model/9"),
    )
    .unwrap_err();
    assert!(
        err.to_string().contains("expected \"hsmm-tp-model/1\""),
        "{err}"
    );
    let err = model.product(std::slice::from_ref(&f)).unwrap_err();
    assert!(matches!(
        err,
        TpError::FrameCount {
            expected: 2,
            found: 1,
            ..
        }
    ));
}
