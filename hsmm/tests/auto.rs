//! `hsmm learn` with `auto` λ, γ and rest thresholds (issue 19): no units
//! needed. The data scaled by `c` gives the same model scaled by `c` — exactly
//! for a power of two (every operation commutes with it), to rounding for
//! `c = 100` (metres and centimetres) — and planar letters in cm learned with no
//! flags get 5–20 states each.

mod common;

use std::path::PathBuf;
use std::process::Command;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};

use common::hsmm_ok as hsmm;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hsmm-auto-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn min_jerk(t: f64) -> f64 {
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

/// Strokes from near (0, 0) to two goals, through a bend, with 0.2 % noise,
/// rests before and after, all scaled by `c`.
fn demos(c: f64) -> Value {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut out = Vec::new();
    for n in 0..6 {
        let goal = if n % 2 == 0 { [2.0, 0.0] } else { [0.0, 2.0] };
        let bend = [1.2, 1.2];
        let mut d: Vec<[f64; 2]> = vec![[0.0, 0.0]; 40];
        let steps = rng.random_range(150..200);
        for k in 1..=steps {
            let s = min_jerk(k as f64 / steps as f64);
            let (a, b) = if s < 0.5 {
                ([0.0, 0.0], bend)
            } else {
                (bend, goal)
            };
            let u = if s < 0.5 { 2.0 * s } else { 2.0 * s - 1.0 };
            d.push([a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])]);
        }
        d.extend(std::iter::repeat_n(goal, 60));
        let noisy: Vec<Vec<f64>> = d
            .iter()
            .map(|x| {
                x.iter()
                    .map(|v| c * (v + rng.random_range(-0.004..0.004)))
                    .collect()
            })
            .collect();
        out.push(noisy);
    }
    json!({"dt": 0.01, "dimension_names": ["x", "y"], "demonstrations": out})
}

fn learn(c: f64, extra: &[&str]) -> Value {
    let path = scratch(&format!("demos-{c}.json"));
    std::fs::write(&path, demos(c).to_string()).unwrap();
    let mut args = vec!["learn", "--demos", path.to_str().unwrap()];
    args.extend_from_slice(extra);
    serde_json::from_str(&hsmm(&args)).unwrap()
}

/// Every number of `b` is `c^p` times that of `a`, `p` by field (0: equal).
fn scaled(a: &Value, b: &Value, c: f64, key: &str, tolerance: f64) {
    let power = match key {
        "means" | "lambda" => 1,
        "covariances" | "gamma" => 2,
        "sum_squares" => 2,
        "lambda_rest" | "enter_speed" | "leave_speed" | "progress_beta" => 1,
        _ => 0,
    };
    match (a, b) {
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{key}");
            for (u, v) in x.iter().zip(y) {
                scaled(u, v, c, key, tolerance);
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(x.len(), y.len(), "{key}");
            for (k, u) in x {
                let k2 = match (key, k.as_str()) {
                    ("rest", "lambda") => "lambda_rest",
                    (_, k) => k,
                };
                scaled(u, &y[k], c, k2, tolerance);
            }
        }
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            let want = x * c.powi(power);
            assert!(
                (y - want).abs() <= tolerance * want.abs().max(f64::MIN_POSITIVE),
                "{key}: {y} vs {want}"
            );
        }
        _ => assert_eq!(a, b, "{key}"),
    }
}

#[test]
fn auto_scales_with_the_data() {
    let rest = ["--rest-lambda", "auto", "--rest-merge"];
    for extra in [&[][..], &rest[..]] {
        let one = learn(1.0, extra);
        for (c, tolerance) in [(4.0, 0.0), (0.25, 0.0), (100.0, 1e-9)] {
            let other = learn(c, extra);
            if tolerance > 0.0 {
                // To rounding: the same states and graph.
                assert_eq!(
                    one["priors"].as_array().unwrap().len(),
                    other["priors"].as_array().unwrap().len()
                );
                assert_eq!(one["transition_counts"], other["transition_counts"]);
            }
            scaled(&one, &other, c, "", tolerance);
        }
        let k = one["priors"].as_array().unwrap().len();
        assert!((3..=30).contains(&k), "K = {k}");
    }
}

#[test]
fn explicit_values_are_still_taken_and_bad_ones_refused() {
    let m = learn(1.0, &["--lambda", "0.3", "--gamma", "1e-3"]);
    assert_eq!(m["lambda"], json!(0.3));
    assert_eq!(m["gamma"], json!(1e-3));
    let out = Command::new(env!("CARGO_BIN_EXE_hsmm"))
        .args(["learn", "--demos", "x.json", "--lambda", "big"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("neither a number nor auto"));
}
