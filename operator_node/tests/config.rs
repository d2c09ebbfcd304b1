//! `config/operator_node.yaml` and the ROS 2 ways of overriding it.

use std::path::PathBuf;

use operator_node::Config;
use rosnode::Parameters;

fn file() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../config/operator_node.yaml")
}

#[test]
fn the_parameter_file_holds_exactly_the_defaults() {
    let p = Parameters::load("operator_node", &[file()], &[]).unwrap();
    let c: Config = p.parse().unwrap();
    assert_eq!(c, Config::default());
}

#[test]
fn overrides_and_errors_name_the_key() {
    let p = Parameters::load(
        "operator_node",
        &[file()],
        &[
            ("lambda".into(), "0.08".into()),
            ("segmentation.enabled".into(), "false".into()),
            ("topics.model".into(), "/other/model".into()),
            ("joints".into(), "[a, b]".into()),
            // Integers where numbers are expected, as users type them.
            ("heartbeat_rate".into(), "10".into()),
            ("seed".into(), "42".into()),
        ],
    )
    .unwrap();
    let s = p.parse::<Config>().unwrap().validate().unwrap();
    assert_eq!(s.learner.lambda(), 0.08);
    assert!(s.segmentation.is_none());
    assert_eq!(s.topics.model, "/other/model");
    assert_eq!(s.joints, ["a", "b"]);
    assert_eq!(s.heartbeat_period_ns, Some(100_000_000));
    assert_eq!(s.seed, Some(42));

    let p = Parameters::load("operator_node", &[], &[("dt".into(), "fast".into())]).unwrap();
    let e = p.parse::<Config>().unwrap_err().to_string();
    assert!(e.starts_with("parameter dt:"), "{e}");
    let p = Parameters::load("operator_node", &[], &[("lamda".into(), "1".into())]).unwrap();
    let e = p.parse::<Config>().unwrap_err().to_string();
    assert!(e.contains("lamda"), "{e}");
    let p = Parameters::load(
        "operator_node",
        &[],
        &[("segmentation.stop_speed".into(), "0.5".into())],
    )
    .unwrap();
    let e = p
        .parse::<Config>()
        .unwrap()
        .validate()
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("parameter segmentation.stop_speed:"), "{e}");
}
