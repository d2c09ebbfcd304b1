//! The binary's start-up: every refusal is one line naming the key or the file,
//! exit 1, before any DDS participant exists (so these tests need no network
//! namespace). `--print-parameters` shows the merged parameters.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn node(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_operator_node"))
        .args(args)
        .env("NO_COLOR", "1")
        .env_remove("ROS_DOMAIN_ID")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("operator_node runs");
    // Every case here must stop before DDS starts; a node that keeps running is a
    // failure, and is not left running.
    let deadline = Instant::now() + Duration::from_secs(20);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            child.kill().unwrap();
            panic!("operator_node {args:?} did not exit");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// Exit 1 and exactly one error line, which contains every `needle`.
fn refused(args: &[&str], needles: &[&str]) {
    let out = node(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
    let errors: Vec<&str> = stderr.lines().filter(|l| l.contains("error")).collect();
    assert_eq!(errors.len(), 1, "{args:?}: {stderr}");
    assert!(
        errors[0].starts_with("operator_node: error: "),
        "{}",
        errors[0]
    );
    for n in needles {
        assert!(
            errors[0].contains(n),
            "{args:?}: {:?} lacks {n:?}",
            errors[0]
        );
    }
}

#[test]
fn bad_parameters_stop_start_up_naming_the_key() {
    refused(&["--ros-args", "-p", "dt:=0"], &["parameter dt"]);
    refused(&["--ros-args", "-p", "lamda:=0.1"], &["lamda"]);
    refused(&["--lambda", "-1"], &["parameter lambda"]);
    refused(
        &["--ros-args", "-p", "heartbeat_rate:=fast"],
        &["parameter heartbeat_rate"],
    );
    refused(
        &["--ros-args", "-p", "segmentation.stop_speed:=0.5"],
        &["segmentation.stop_speed", "hysteresis"],
    );
    refused(
        &["--ros-args", "-r", "/hsmm/model:=/bad//name"],
        &["parameter topics.model"],
    );
    refused(&["--ros-args", "--bogus"], &["--bogus"]);
    refused(
        &["--ros-args", "--params-file", "/nonexistent.yaml"],
        &["/nonexistent.yaml"],
    );
}

#[test]
fn a_corrupt_or_incompatible_model_file_is_named_and_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.json");
    std::fs::write(&path, "{ not a model").unwrap();
    let before = std::fs::metadata(&path).unwrap().modified().unwrap();
    let p = path.to_str().unwrap();
    refused(&["--model-file", p], &[p, "corrupt", "--fresh"]);
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "{ not a model");
    assert_eq!(
        std::fs::metadata(&path).unwrap().modified().unwrap(),
        before
    );

    // A valid model learned with another λ.
    let s = operator_node::Settings::default();
    let params = hsmm::LearnerParams::new(0.5, s.learner.gamma()).unwrap();
    let mut l = hsmm::OnlineLearner::new(params, s.joints.clone(), s.dt).unwrap();
    l.begin_demonstration();
    l.observe(&[0.0; 7]).unwrap();
    l.end_demonstration();
    std::fs::write(&path, l.model().unwrap().to_json()).unwrap();
    refused(&["--model-file", p], &[p, "lambda = 0.5"]);
    refused(&["--model-file", p, "--dt", "0.02"], &[p, "dt"]);
    assert!(Path::new(p).exists());
}

#[test]
fn print_parameters_shows_the_merged_result() {
    let out = node(&[
        "--print-parameters",
        "--gamma",
        "0.001",
        "--ros-args",
        "-p",
        "lambda:=0.07",
        "-r",
        "/teleop/heartbeat:=/hb",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.starts_with("operator_node:\n  ros__parameters:\n"),
        "{text}"
    );
    for line in ["lambda: 0.07", "gamma: 0.001", "heartbeat: /hb"] {
        assert!(text.contains(line), "{line} not in\n{text}");
    }
}
