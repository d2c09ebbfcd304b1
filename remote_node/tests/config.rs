//! The parameter file, `-p` overrides, flags and start-up failures. The binary is
//! only run with arguments that stop it before it opens DDS.

use std::path::{Path, PathBuf};
use std::process::Command;

use remote_node::{CommandMode, RemoteParams, ResumePolicy};
use rosnode::Parameters;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn config_file() -> PathBuf {
    repo().join("config/remote_node.yaml")
}

#[test]
fn the_parameter_file_holds_every_default() {
    let p = Parameters::load("remote_node", &[config_file()], &[]).unwrap();
    let params: RemoteParams = p.parse().unwrap();
    assert_eq!(params, RemoteParams::default());
    params.validate().unwrap();
}

#[test]
fn overrides_and_errors_name_the_key() {
    let overrides = [
        ("heartbeat_timeout".to_string(), "0.3".to_string()),
        ("command_mode".to_string(), "velocity".to_string()),
        ("resume_policy".to_string(), "finish".to_string()),
        ("topics.model".to_string(), "/other/model".to_string()),
    ];
    let p = Parameters::load("remote_node", &[config_file()], &overrides).unwrap();
    let params: RemoteParams = p.parse().unwrap();
    assert_eq!(params.heartbeat_timeout, 0.3);
    assert_eq!(params.command_mode, CommandMode::Velocity);
    assert_eq!(params.resume_policy, ResumePolicy::Finish);
    assert_eq!(params.model_topic, "/other/model");

    for (name, value, key) in [
        ("command_mode", "torque", "command_mode"),
        ("heartbeat_timeout", "soon", "heartbeat_timeout"),
        ("heartbeat_timout", "1", "heartbeat_timout"),
        ("acceleration_limits", "[1, 2]", "acceleration_limits"),
        ("control_rate", "-5", "control_rate"),
    ] {
        let p = Parameters::load("remote_node", &[], &[(name.into(), value.into())]).unwrap();
        let message = match p.parse::<RemoteParams>() {
            Err(e) => e.to_string(),
            Ok(params) => params.validate().unwrap_err().to_string(),
        };
        assert!(message.contains(key), "{name}:={value}: {message}");
    }
}

fn remote_node(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_remote_node"));
    cmd.args(args);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn start_up_stops_on_bad_values_naming_them() {
    let file = config_file();
    let file = file.to_str().unwrap();
    for (args, needle) in [
        (
            vec!["--ros-args", "-p", "control_rate:=0"],
            "parameter control_rate",
        ),
        (vec!["--ros-args", "-p", "lqr_r:=-1"], "parameter lqr_r"),
        (
            vec!["--ros-args", "--params-file", "/nonexistent.yaml"],
            "/nonexistent.yaml",
        ),
        (vec!["--ros-args", "-p", "goal:=-3"], "parameter goal"),
        (
            vec!["--heartbeat-timeout", "0"],
            "parameter heartbeat_timeout",
        ),
        (vec!["--command-mode", "torque"], "torque"),
        (vec!["--ros-args", "--bogus"], "--bogus"),
    ] {
        let (code, _, err) = remote_node(&args, &[]);
        assert_ne!(code, 0, "{args:?} started");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    let (code, _, err) = remote_node(&["--params-file", file], &[("ROS_DOMAIN_ID", "seven")]);
    assert_eq!(code, 1);
    assert!(err.contains("ROS_DOMAIN_ID"), "{err}");
}

#[test]
fn print_parameters_round_trips_through_a_parameter_file() {
    let (code, out, err) = remote_node(
        &[
            "--print-parameters",
            "--resume-policy",
            "finish",
            "--ros-args",
            "-p",
            "seed:=7",
            "-r",
            "/hsmm/model:=/m",
        ],
        &[],
    );
    assert_eq!(code, 0, "{err}");
    let dir = std::env::temp_dir().join(format!("remote_node-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("printed.yaml");
    std::fs::write(&path, out).unwrap();
    let params: RemoteParams = Parameters::load("remote_node", &[path], &[])
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(params.resume_policy, ResumePolicy::Finish);
    assert_eq!(params.seed, 7);
    assert_eq!(params.model_topic, "/m");
}
