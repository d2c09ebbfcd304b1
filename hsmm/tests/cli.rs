//! The `hsmm` command-line tool, run as a user would.

mod common;

use std::path::PathBuf;
use std::process::Command;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};

fn hsmm(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_hsmm"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hsmm-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn demos_file() -> PathBuf {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let demos = common::path_demos(&mut rng, 4, 0.005);
    let path = scratch("demos.json");
    std::fs::write(
        &path,
        json!({"dt": 0.01, "dimension_names": ["x", "y"], "demonstrations": demos}).to_string(),
    )
    .unwrap();
    path
}

#[test]
fn learn_info_sample_gains_reproduce() {
    let demos = demos_file();
    let model = scratch("model.json");
    let (ok, _, err) = hsmm(&[
        "learn",
        "--demos",
        demos.to_str().unwrap(),
        "--lambda",
        "0.12",
        "--gamma",
        "1e-4",
        "--out",
        model.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let m = model.to_str().unwrap();
    let (ok, info, _) = hsmm(&["info", m]);
    assert!(
        ok && info.contains("terminal states") && info.contains("states, 2 dimensions"),
        "{info}"
    );
    let (ok, out, err) = hsmm(&["sample", m, "--steps", "50", "--seed", "4"]);
    assert!(ok, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["states"].as_array().unwrap().len(), 50);
    let (ok, det, _) = hsmm(&[
        "sample",
        m,
        "--steps",
        "50",
        "--deterministic",
        "--start-state",
        "0",
    ]);
    assert!(ok);
    assert_eq!(serde_json::from_str::<Value>(&det).unwrap()["states"][0], 0);
    let (ok, gains, err) = hsmm(&["gains", m, "--r", "0.001"]);
    assert!(ok, "{err}");
    let g: Value = serde_json::from_str(&gains).unwrap();
    assert_eq!(g["states"][0]["stiffness"].as_array().unwrap().len(), 2);
    let (ok, traj, err) = hsmm(&[
        "reproduce",
        m,
        "--steps",
        "400",
        "--start",
        "0.01",
        "-0.01",
        "--r",
        "0.001",
    ]);
    assert!(ok, "{err}");
    let t: Value = serde_json::from_str(&traj).unwrap();
    let end = &t["positions"][400];
    assert!((end[0].as_f64().unwrap() - 1.0).abs() < 0.02, "{end}");
    // From observations, a file of samples.
    let obs = scratch("obs.json");
    std::fs::write(&obs, "[[0.5, 0.6], [0.51, 0.61]]").unwrap();
    let (ok, _, err) = hsmm(&[
        "sample",
        m,
        "--steps",
        "20",
        "--from-observations",
        obs.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
}

#[test]
fn bad_input_exits_non_zero_with_one_line() {
    let demos = demos_file();
    let d = demos.to_str().unwrap();
    let nan = scratch("nan.json");
    std::fs::write(
        &nan,
        r#"{"dt": 0.01, "dimension_names": ["x"], "demonstrations": [[[1.0], [NaN]]]}"#,
    )
    .unwrap();
    let wrong = scratch("wrong.json");
    std::fs::write(
        &wrong,
        r#"{"dt": 0.01, "dimension_names": ["x", "y"], "demonstrations": [[[1.0, 2.0], [3.0]]]}"#,
    )
    .unwrap();
    let corrupt = scratch("corrupt.json");
    std::fs::write(
        &corrupt,
        r#"{"format": "hsmm-model/1", "dimension_names": ["x"#,
    )
    .unwrap();
    let model = scratch("m.json");
    assert!(
        hsmm(&[
            "learn",
            "--demos",
            d,
            "--lambda",
            "0.12",
            "--gamma",
            "1e-4",
            "--out",
            model.to_str().unwrap()
        ])
        .0
    );
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["info", "/nonexistent/model.json"], "cannot read"),
        (vec!["info", corrupt.to_str().unwrap()], "corrupt.json"),
        (
            vec!["learn", "--demos", d, "--lambda", "0", "--gamma", "1e-4"],
            "lambda",
        ),
        (
            vec![
                "learn",
                "--demos",
                d,
                "--lambda",
                "0.2",
                "--gamma",
                "1e-4",
                "--rest-lambda",
                "0.14",
                "--rest-progress-beta",
                "-0.3",
            ],
            "rest.progress_beta",
        ),
        (
            vec![
                "learn",
                "--demos",
                nan.to_str().unwrap(),
                "--lambda",
                "1",
                "--gamma",
                "1",
            ],
            "nan.json",
        ),
        (
            vec![
                "learn",
                "--demos",
                wrong.to_str().unwrap(),
                "--lambda",
                "1",
                "--gamma",
                "1",
            ],
            "sample 1",
        ),
        (
            vec![
                "sample",
                model.to_str().unwrap(),
                "--steps",
                "5",
                "--start-state",
                "99",
            ],
            "state 99",
        ),
        (
            vec![
                "sample",
                model.to_str().unwrap(),
                "--steps",
                "5",
                "--goal-state",
                "0",
            ],
            "not an end state",
        ),
        (vec!["gains", model.to_str().unwrap(), "--r", "-1"], "r"),
        (
            vec![
                "reproduce",
                model.to_str().unwrap(),
                "--steps",
                "5",
                "--start",
                "1",
                "--r",
                "1",
            ],
            "--start",
        ),
    ];
    for (args, needle) in cases {
        let (ok, _, err) = hsmm(&args);
        assert!(!ok, "{args:?} should fail");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(
            err.contains(needle),
            "{args:?}: {err:?} should mention {needle:?}"
        );
    }
}

#[test]
fn em_from_the_online_model_then_compare_info_and_sample() {
    let demos = demos_file();
    let d = demos.to_str().unwrap();
    let online = scratch("em-online.json");
    let o = online.to_str().unwrap();
    let (ok, _, err) = hsmm(&[
        "learn", "--demos", d, "--lambda", "0.12", "--gamma", "1e-4", "--out", o,
    ]);
    assert!(ok, "{err}");
    let em = scratch("em.json");
    let e = em.to_str().unwrap();
    let report = scratch("em-report.json");
    let (ok, _, err) = hsmm(&[
        "em",
        "--demos",
        d,
        "--init",
        o,
        "--max-iter",
        "5",
        "--out",
        e,
        "--report",
        report.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(err.contains("hsmm em:"), "{err}");
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let ll: Vec<f64> = r["log_likelihoods"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(
        ll.len() >= 2 && ll.windows(2).all(|w| w[1] >= w[0] - 1e-9 * w[0].abs()),
        "{ll:?}"
    );
    let (ok, cmp, err) = hsmm(&["compare", o, e, "--demos", d]);
    assert!(ok, "{err}");
    let c: Value = serde_json::from_str(&cmp).unwrap();
    assert_eq!(c["a"]["states"], c["b"]["states"]);
    assert!(
        c["b"]["hsmm_log_likelihood_per_sample"].as_f64().unwrap()
            >= c["a"]["hsmm_log_likelihood_per_sample"].as_f64().unwrap()
    );
    let (ok, info, err) = hsmm(&["info", e]);
    assert!(ok && info.contains("states"), "{err}");
    let (ok, out, err) = hsmm(&["sample", e, "--steps", "50", "--seed", "2"]);
    assert!(ok, "{err}");
    assert!(out.contains("\"states\""));
    // Resuming online learning from an EM model is refused (it has no counts).
    let (ok, _, err) = hsmm(&[
        "learn", "--demos", d, "--lambda", "0.12", "--gamma", "1e-4", "--resume", e,
    ]);
    assert!(!ok && err.contains(e), "{err}");
    // Neither --states nor --init.
    let (ok, _, err) = hsmm(&["em", "--demos", d]);
    assert!(!ok && err.contains("--states"), "{err}");
}

/// Issue 13: absurd sizes, a full disk and bad arguments give one line and a
/// non-zero exit, never a panic or an abort.
#[test]
fn extreme_arguments_and_write_errors_are_one_line() {
    let model = scratch("extreme.json");
    let mut m = common::chain_model(3, false);
    let p = model.to_str().unwrap();
    std::fs::write(&model, m.to_json()).unwrap();
    // Durations of 1e300 steps: the tables would be as long as --max-duration.
    m.duration_means = vec![1e300; 3];
    let long = scratch("long.json");
    std::fs::write(&long, m.to_json()).unwrap();
    let l = long.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["sample", p, "--steps", "1e12"], "--steps"),
        (vec!["sample", p, "--steps", "1000000000000"], "--steps"),
        (vec!["sample", p, "--steps", "0"], "--steps"),
        (
            vec!["sample", p, "--steps", "1000000000000", "--deterministic"],
            "--steps",
        ),
        (
            vec![
                "sample",
                l,
                "--steps",
                "10",
                "--max-duration",
                "18446744073709551615",
            ],
            "--max-duration",
        ),
        (
            vec!["sample", p, "--steps", "10", "--max-duration", "1e30"],
            "--max-duration",
        ),
        (vec!["sample", p, "--no-such-flag"], "--no-such-flag"),
        (vec!["sample"], "required"),
    ];
    for (args, needle) in cases {
        let (ok, _, err) = hsmm(&args);
        assert!(!ok, "{args:?} should fail");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(
            err.contains(needle) && err.starts_with("hsmm: error: "),
            "{args:?}: {err:?} should mention {needle:?}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    // Standard output on a full device.
    if std::path::Path::new("/dev/full").exists() {
        for args in [
            vec!["sample", p, "--steps", "100"],
            vec!["info", p],
            vec!["gains", p, "--r", "1"],
        ] {
            let full = std::fs::OpenOptions::new()
                .write(true)
                .open("/dev/full")
                .unwrap();
            let out = Command::new(env!("CARGO_BIN_EXE_hsmm"))
                .args(&args)
                .stdout(full)
                .output()
                .unwrap();
            let err = String::from_utf8(out.stderr).unwrap();
            assert!(!out.status.success(), "{args:?}");
            assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
            assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
            assert!(err.contains("cannot write to standard output"), "{err}");
        }
    }
    // --help still works and exits 0.
    let (ok, out, _) = hsmm(&["--help"]);
    assert!(ok && out.contains("Usage"));
}
