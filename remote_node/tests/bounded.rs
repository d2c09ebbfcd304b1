//! Bounded work for any model (issue 13): a valid model outside the work limits
//! is refused naming the limit; one inside them costs at most what the limits
//! say (duration tables, plan length, the window estimated on the control
//! loop), and a preparation can be cancelled.

mod common;

use baxter::NEUTRAL;
use common::*;
use hsmm::{Model, ModelError};
use msgs::HsmmModel;
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use remote_node::model_cache::{prepare_cancellable, Cancel};
use remote_node::{Generation, Mode, ModelRejected, Nanos, RemoteParams};

fn refused_limit(r: Result<remote_node::ModelUpdate, ModelRejected>) -> &'static str {
    match r {
        Err(ModelRejected::OutsideLimits(ModelError::OutsideLimit { limit, .. })) => limit,
        other => panic!("expected a refusal naming a limit, got {other:?}"),
    }
}

#[test]
fn extreme_but_valid_models_are_refused_naming_the_limit() {
    let params = RemoteParams::default();
    for dt in [1e-9, 1e-7, 1e-4] {
        let mut c = controller(&params, 0);
        let mut m = small_model(1);
        m.dt = dt;
        m.validate().unwrap();
        assert_eq!(
            refused_limit(c.handle_model(0, &HsmmModel::from(&m))),
            "min_dt"
        );
        assert!(c.model().is_none());
    }
    // dt = 1e-3 (allowed) with duration means of 1e300: stays of 1e297 s.
    let mut c = controller(&params, 0);
    let mut m = small_model(1);
    m.dt = 1e-3;
    m.duration_means = vec![1e300; 4];
    let r = c.handle_model(0, &HsmmModel::from(&m));
    assert_eq!(refused_limit(r.clone()), "max_stay");
    assert!(r.unwrap_err().to_string().contains("max_stay"));

    // Each stay within 60 s but too many cells for a small cell budget.
    let few = RemoteParams {
        max_duration_cells: 10_000,
        ..RemoteParams::default()
    };
    let mut c = controller(&few, 0);
    let mut m = small_model(1);
    m.duration_means = vec![3000.0; 4]; // 30 s each at dt 0.01
    assert_eq!(
        refused_limit(c.handle_model(0, &HsmmModel::from(&m))),
        "max_duration_cells"
    );

    // max_states.
    let three = RemoteParams {
        max_states: 3,
        ..RemoteParams::default()
    };
    let mut c = controller(&three, 0);
    assert_eq!(
        refused_limit(c.handle_model(0, &HsmmModel::from(&small_model(1)))),
        "max_states"
    );

    // A loop budget too small for one step of the forward variable.
    let tiny = RemoteParams {
        max_loop_work: 10,
        ..RemoteParams::default()
    };
    let mut c = controller(&tiny, 0);
    assert_eq!(
        refused_limit(c.handle_model(0, &HsmmModel::from(&small_model(1)))),
        "max_loop_work"
    );
}

/// The sparse transitions let a small message declare many states: `K` is
/// bounded on the message, before the conversion allocates the dense `K×K`
/// transitions, by `max_states` (and by the conversion's own `MAX_STATES`).
#[test]
fn a_large_k_is_refused_before_the_conversion() {
    let params = RemoteParams::default();
    let mut c = controller(&params, 0);
    let mut msg = HsmmModel::from(&small_model(1));
    // 4096 states (the conversion's own ceiling) but nothing else: a message of
    // 32 KiB that would cost 128 MiB of dense transitions.
    msg.priors = vec![1.0 / 4096.0; 4096];
    assert_eq!(refused_limit(c.handle_model(0, &msg)), "max_states");
    let settings = params.validate().unwrap();
    let r = remote_node::model_cache::convert_and_prepare(&msg, &settings, &Cancel::new());
    assert!(
        matches!(
            &r,
            Err(ModelRejected::OutsideLimits(ModelError::OutsideLimit {
                limit: "max_states",
                ..
            }))
        ),
        "{r:?}"
    );
    assert!(c.model().is_none());
}

/// A cycle through `k` states near the neutral pose whose only way out is a
/// tiny end probability: iterating the absorption equation would need about
/// `1/τ` sweeps.
fn slow_mixing(k: usize, tau: f64) -> Model {
    let mut m = small_model(1);
    let mut a = DMatrix::zeros(k, k);
    for i in 0..k {
        a[(i, (i + 1) % k)] = 1.0;
    }
    m.transitions = a;
    m.priors = vec![1.0 / k as f64; k];
    m.initial = (0..k).map(|i| if i == 0 { 1.0 } else { 0.0 }).collect();
    m.means = (0..k)
        .map(|i| DVector::from_fn(7, |j, _| NEUTRAL[j] + 0.002 * i as f64))
        .collect();
    m.covariances = vec![DMatrix::identity(7, 7) * 1e-3; k];
    m.end_probabilities = vec![0.0; k];
    m.end_probabilities[0] = tau;
    m.duration_counts = vec![3; k];
    m.duration_means = vec![10.0; k];
    m.duration_variances = vec![4.0; k];
    m.validate().unwrap();
    m
}

#[test]
fn a_slow_mixing_model_is_prepared_with_exact_goal_probabilities() {
    let params = RemoteParams::default();
    let mut c = controller(&params, 0);
    c.handle_model(0, &HsmmModel::from(&slow_mixing(100, 1e-12)))
        .unwrap();
    let h = &c.model().unwrap().absorption;
    for i in 0..100 {
        assert!((h[(i, 0)] - 1.0).abs() < 1e-6, "h[{i},0] = {}", h[(i, 0)]);
    }
}

#[test]
fn a_cancelled_preparation_stops_and_refuses() {
    let settings = RemoteParams::default().validate().unwrap();
    let cancel = Cancel::new();
    cancel.cancel();
    let r = prepare_cancellable(slow_mixing(50, 1e-9), &settings, &cancel);
    assert!(matches!(r, Err(ModelRejected::Cancelled(_))), "{r:?}");
    assert!(prepare_cancellable(slow_mixing(50, 1e-9), &settings, &Cancel::new()).is_ok());
}

/// Drives a controller with a steady heartbeat for 1 s, then none: returns the
/// controller once it planned (or gave up).
fn run_to_autonomous(params: &RemoteParams, model: &Model) -> remote_node::RemoteController {
    let mut t: Nanos = 1_000 * MS;
    let mut c = controller(params, t);
    c.handle_model(t, &HsmmModel::from(model)).unwrap();
    let mut arm = SimArm::new(baxter::mirror_joints(&NEUTRAL));
    let mut trace = Trace::default();
    for step in 0..200 {
        if step < 100 && step % 5 == 0 {
            c.handle_heartbeat(t);
        }
        arm.step(0.01);
        c.handle_joint_state(t, &arm.state()).unwrap();
        if let Some(cmd) = poll(&mut c, t, &mut trace) {
            arm.held = Some(cmd);
        }
        t += 10 * MS;
    }
    c
}

#[test]
fn plans_and_windows_stay_within_the_budget() {
    // A valid model at the edge: dt = min_dt, stays of ~50 s (d_max ~ 50 000).
    let mut m = slow_mixing(8, 0.5);
    m.dt = 1e-3;
    m.duration_means = vec![40_000.0; 8];
    m.duration_variances = vec![4e6; 8];
    m.end_probabilities = vec![0.5; 8];
    for generation in [Generation::Stochastic, Generation::Deterministic] {
        let params = RemoteParams {
            generation,
            max_plan_steps: 5_000,
            // Commit to the inferred goal whatever its probability: this is
            // about the length of a whole plan, not the wait at a branch point.
            goal_confidence: 1e-6,
            ..RemoteParams::default()
        };
        let settings = params.validate().unwrap();
        let c = run_to_autonomous(&params, &m);
        // Autonomous, or already settled (a short deterministic plan).
        assert!(
            matches!(c.mode(), Mode::Autonomous | Mode::Hold),
            "{generation:?}: {:?}",
            c.mode()
        );
        let plan = c.plan().expect("a plan");
        let prepared = c.model().unwrap();
        let d_max = prepared.generator.chain().durations().d_max();
        assert!(8 * d_max <= settings.model_limits.max_duration_cells);
        let steps = plan.states().len();
        assert!(steps <= 5_000, "{steps}");
        if generation == Generation::Deterministic {
            assert!(steps <= settings.loop_steps(8, d_max), "{steps}");
        } else {
            assert_eq!(steps, 5_000);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]
    /// Whatever dt and durations a valid model has, it is either refused naming
    /// a limit, or its duration tables fit in max_duration_cells.
    #[test]
    fn any_model_is_refused_or_within_the_tables_budget(
        log_dt in -10.0f64..0.0,
        log_mean in 0.0f64..300.0,
        k_extra in 0usize..6,
    ) {
        let params = RemoteParams { max_duration_cells: 200_000, ..RemoteParams::default() };
        let settings = params.validate().unwrap();
        let mut m = slow_mixing(4 + k_extra, 0.3);
        m.dt = 10f64.powf(log_dt);
        m.duration_means = vec![10f64.powf(log_mean); m.state_count()];
        let mut c = controller(&params, 0);
        match c.handle_model(0, &HsmmModel::from(&m)) {
            Ok(_) => {
                let p = c.model().unwrap();
                let d_max = p.generator.chain().durations().d_max();
                prop_assert!(p.model.state_count() * d_max <= settings.model_limits.max_duration_cells);
                prop_assert!(d_max as f64 * m.dt <= settings.model_limits.max_stay + m.dt);
            }
            Err(ModelRejected::OutsideLimits(ModelError::OutsideLimit { .. })) => {}
            Err(e) => prop_assert!(false, "unexpected refusal {e}"),
        }
    }
}

/// Figures for docs/hostile-input.md (no assertion on time): the cost of screening and
/// preparing slow-mixing models off the loop, and the longest control tick
/// with each installed.
///
/// `cargo test -p remote_node --test bounded preparation_figures -- --ignored --nocapture`
#[test]
#[ignore]
fn preparation_figures() {
    use std::time::Instant;
    for k in [100usize, 300, 512] {
        let params = RemoteParams::default();
        let mut t: Nanos = 1_000 * MS;
        let mut c = controller(&params, t);
        let msg = HsmmModel::from(&slow_mixing(k, 1e-12));
        let s = Instant::now();
        let model = Model::try_from(&msg).unwrap();
        let convert = s.elapsed();
        let s = Instant::now();
        let p = remote_node::model_cache::prepare(model, c.settings()).unwrap();
        let prepare = s.elapsed();
        c.handle_prepared(t, p).unwrap();
        let mut arm = SimArm::new(baxter::mirror_joints(&NEUTRAL));
        let mut trace = Trace::default();
        let mut worst = std::time::Duration::ZERO;
        for step in 0..200 {
            if step < 100 && step % 5 == 0 {
                c.handle_heartbeat(t);
            }
            arm.step(0.01);
            c.handle_joint_state(t, &arm.state()).unwrap();
            let s = Instant::now();
            if let Some(cmd) = poll(&mut c, t, &mut trace) {
                arm.held = Some(cmd);
            }
            worst = worst.max(s.elapsed());
            t += 10 * MS;
        }
        println!(
            "K = {k}: convert + validate {convert:?}, prepare {prepare:?}, longest tick {worst:?} (teleop status and the switch to autonomous included)"
        );
    }
}
