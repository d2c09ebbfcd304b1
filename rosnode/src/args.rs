//! The ROS 2 command-line forms, as `rcl` parses them.
//!
//! Everything between `--ros-args` and `--` (or the end) is ROS's; there may be
//! several such sections. Understood: `-p`/`--param name:=value`,
//! `-r`/`--remap from:=to` (with `__node:=` and `__ns:=`), `--params-file FILE`,
//! `--log-level [logger:=]LEVEL`, `-e`/`--enclave /PATH` (DDS Security,
//! [`crate::security`]); flags that only matter to `rcl`
//! (`--enable-rosout-logs`, `--disable-stdout-logs`, …) are accepted and ignored.

use std::path::PathBuf;

use thiserror::Error;

use crate::params::ParamSource;

/// What the ROS 2 sections of a command line said.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// `--params-file FILE` and `-p name:=value` (values are YAML), in command-line
    /// order: as in `rcl`, a later one overrides an earlier one.
    pub params: Vec<ParamSource>,
    /// `-r from:=to`, in order (without `__node` and `__ns`).
    pub remaps: Vec<(String, String)>,
    /// `-r __node:=name`.
    pub node_name: Option<String>,
    /// `-r __ns:=/namespace`.
    pub namespace: Option<String>,
    /// `--log-level LEVEL`.
    pub log_level: Option<String>,
    /// `-e`/`--enclave /path`: the DDS Security enclave (the last one given).
    pub enclave: Option<String>,
}

/// A malformed ROS 2 argument.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ArgsError {
    /// An option that needs a value came last.
    #[error("--ros-args: {0} needs a value")]
    MissingValue(String),
    /// A `name:=value` that has no `:=`.
    #[error("--ros-args: {option} {value:?} is not of the form name:=value")]
    NotAssignment {
        /// The option (`-p`, `-r`).
        option: String,
        /// Its value, as given.
        value: String,
    },
    /// An option `rcl` does not know either.
    #[error("--ros-args: unknown argument {0:?}")]
    Unknown(String),
}

/// Flags of `rcl` that take no value and change nothing here.
const IGNORED_FLAGS: &[&str] = &[
    "--enable-rosout-logs",
    "--disable-rosout-logs",
    "--enable-stdout-logs",
    "--disable-stdout-logs",
    "--enable-external-lib-logs",
    "--disable-external-lib-logs",
];

/// Options of `rcl` that take a value and change nothing here.
const IGNORED_WITH_VALUE: &[&str] = &["--log-file-name"];

/// Splits the process arguments into the node's own (for clap; the program name
/// first) and the ROS 2 ones.
pub fn split_args(
    args: impl IntoIterator<Item = String>,
) -> Result<(Vec<String>, RosArgs), ArgsError> {
    let mut own = Vec::new();
    let mut ros = RosArgs::default();
    let mut it = args.into_iter();
    while let Some(arg) = it.next() {
        if arg != "--ros-args" {
            own.push(arg);
            continue;
        }
        // A ROS section, up to `--` or the end.
        while let Some(arg) = it.next() {
            let mut value = |name: &str| it.next().ok_or(ArgsError::MissingValue(name.into()));
            match arg.as_str() {
                "--" => break,
                "--ros-args" => {}
                "-p" | "--param" => {
                    let v = value(&arg)?;
                    let (name, text) = assignment(&arg, &v)?;
                    ros.params.push(ParamSource::Param(name, text));
                }
                "-r" | "--remap" => {
                    let v = value(&arg)?;
                    let (from, to) = assignment(&arg, &v)?;
                    match from.as_str() {
                        "__node" | "__name" => ros.node_name = Some(to),
                        "__ns" => ros.namespace = Some(to),
                        _ => ros.remaps.push((from, to)),
                    }
                }
                "--params-file" => ros
                    .params
                    .push(ParamSource::File(PathBuf::from(value(&arg)?))),
                "--log-level" => {
                    let v = value(&arg)?;
                    // `--log-level LEVEL` or `--log-level logger:=LEVEL`; keep the level.
                    let level = v.rsplit(":=").next().unwrap_or(&v).to_string();
                    ros.log_level = Some(level);
                }
                "-e" | "--enclave" => ros.enclave = Some(value(&arg)?),
                a if IGNORED_FLAGS.contains(&a) => {}
                a if IGNORED_WITH_VALUE.contains(&a) => {
                    value(a)?;
                }
                other => return Err(ArgsError::Unknown(other.into())),
            }
        }
    }
    Ok((own, ros))
}

fn assignment(option: &str, text: &str) -> Result<(String, String), ArgsError> {
    match text.split_once(":=") {
        Some((name, value)) if !name.is_empty() => Ok((name.to_string(), value.to_string())),
        _ => Err(ArgsError::NotAssignment {
            option: option.into(),
            value: text.into(),
        }),
    }
}

impl RosArgs {
    /// The topic or service name after `-r from:=to` remapping (the last matching
    /// rule wins; `/name` and `name` match each other).
    pub fn remap(&self, name: &str) -> String {
        let bare = name.trim_start_matches('/');
        self.remaps
            .iter()
            .rev()
            .find(|(from, _)| from.trim_start_matches('/') == bare)
            .map(|(_, to)| to.clone())
            .unwrap_or_else(|| name.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn split(line: &str) -> Result<(Vec<String>, RosArgs), ArgsError> {
        split_args(line.split_whitespace().map(String::from))
    }

    #[test]
    fn separates_ros_arguments_from_the_nodes() {
        let (own, ros) = split(
            "node --fresh --ros-args -p lambda:=0.1 --param joint_names:=[a,b] -r /hsmm/model:=/m \
             -r __node:=op --params-file c.yaml --log-level debug --disable-rosout-logs -e /a \
             --enclave /lab/op -- --rate 5",
        )
        .unwrap();
        assert_eq!(own, ["node", "--fresh", "--rate", "5"]);
        assert_eq!(
            ros.params,
            [
                ParamSource::Param("lambda".into(), "0.1".into()),
                ParamSource::Param("joint_names".into(), "[a,b]".into()),
                ParamSource::File(PathBuf::from("c.yaml")),
            ]
        );
        assert_eq!(ros.remap("/hsmm/model"), "/m");
        assert_eq!(ros.remap("hsmm/model"), "/m");
        assert_eq!(ros.remap("/other"), "/other");
        assert_eq!(ros.node_name.as_deref(), Some("op"));
        assert_eq!(ros.log_level.as_deref(), Some("debug"));
        assert_eq!(ros.enclave.as_deref(), Some("/lab/op"));
    }

    #[test]
    fn rejects_malformed_ros_arguments() {
        assert_eq!(
            split("n --ros-args -p").unwrap_err(),
            ArgsError::MissingValue("-p".into())
        );
        assert!(matches!(
            split("n --ros-args -p lambda=0.1").unwrap_err(),
            ArgsError::NotAssignment { .. }
        ));
        assert_eq!(
            split("n --ros-args --bogus").unwrap_err(),
            ArgsError::Unknown("--bogus".into())
        );
        assert_eq!(
            split("n --ros-args --enclave").unwrap_err(),
            ArgsError::MissingValue("--enclave".into())
        );
    }
}
