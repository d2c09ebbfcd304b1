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
    /// `--log-level LEVEL`: the default level (the last one given).
    pub log_level: Option<String>,
    /// `--log-level logger:=LEVEL`, one per logger name (a later one for the
    /// same name replaces the earlier, as in `rcl`), in order.
    pub logger_levels: Vec<(String, String)>,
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
    /// A `--log-level` that is not `LEVEL` or `logger:=LEVEL` with a ROS
    /// severity.
    #[error(
        "--ros-args: --log-level {0:?}: not LEVEL or logger:=LEVEL with LEVEL one of debug, info, \
         warn, error, fatal, unset"
    )]
    BadLogLevel(String),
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
                    parse_log_level(&v, &mut ros)?;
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

/// The severities `rcutils` reads (any case; `warning` too).
pub fn is_severity(text: &str) -> bool {
    matches!(
        text.to_ascii_lowercase().as_str(),
        "unset" | "debug" | "info" | "warn" | "warning" | "error" | "fatal"
    )
}

/// One `--log-level` value as `rcl` parses it (`_rcl_parse_log_level`):
/// `LEVEL` sets the default, `name:=LEVEL` the logger `name` (dot-separated
/// tokens, not empty); a severity `rcutils` does not know is an error.
fn parse_log_level(text: &str, ros: &mut RosArgs) -> Result<(), ArgsError> {
    let bad = || ArgsError::BadLogLevel(text.to_string());
    match text.split_once(":=") {
        None if is_severity(text) => ros.log_level = Some(text.to_string()),
        None => return Err(bad()),
        Some((name, level)) => {
            let name_ok = !name.is_empty()
                && name.split('.').all(|t| {
                    !t.is_empty() && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                });
            if !name_ok || !is_severity(level) {
                return Err(bad());
            }
            ros.logger_levels.retain(|(n, _)| n != name);
            ros.logger_levels
                .push((name.to_string(), level.to_string()));
        }
    }
    Ok(())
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
    /// The levels to log at, for a node called `default_node` unless
    /// `-r __node:=` renames it: its logger (rcl's name, the namespace as dots,
    /// [`crate::logging::logger_name`]) takes the level set for it or for its
    /// nearest ancestor (`lab` for `lab.op`), else the default level, as rcutils
    /// resolves a logger's level. `rustdds` and `ros2_client` name the DDS
    /// stack's loggers; other names are other programs' loggers and change
    /// nothing here.
    pub fn log_levels(&self, default_node: &str) -> crate::logging::LogLevels {
        let node = self.node_name.as_deref().unwrap_or(default_node);
        let logger = crate::logging::logger_name(self.namespace.as_deref().unwrap_or("/"), node);
        let named = |name: &str| {
            self.logger_levels
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, l)| l.clone())
                .filter(|l| !l.eq_ignore_ascii_case("unset"))
        };
        // The logger, then its ancestors (`a.b.c`, `a.b`, `a`).
        let mut node_level = None;
        let mut prefix = logger.as_str();
        loop {
            if let Some(l) = named(prefix) {
                node_level = Some(l);
                break;
            }
            match prefix.rsplit_once('.') {
                Some((parent, _)) => prefix = parent,
                None => break,
            }
        }
        let default = self
            .log_level
            .clone()
            .filter(|l| !l.eq_ignore_ascii_case("unset"));
        crate::logging::LogLevels {
            logger,
            node: node_level.or(default),
            stack: ["rustdds", "ros2_client"]
                .into_iter()
                .filter_map(|t| named(t).map(|l| (t.to_string(), l)))
                .collect(),
        }
    }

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
    fn log_levels_as_rcl_parses_them() {
        // The default, then named loggers; the same name again replaces.
        let (_, ros) = split(
            "n --ros-args --log-level warn --log-level other:=debug --log-level lab.op:=error \
             --log-level other:=info --log-level rustdds:=WARN",
        )
        .unwrap();
        assert_eq!(ros.log_level.as_deref(), Some("warn"));
        assert_eq!(
            ros.logger_levels,
            [
                ("lab.op".to_string(), "error".to_string()),
                ("other".to_string(), "info".to_string()),
                ("rustdds".to_string(), "WARN".to_string()),
            ]
        );
        // Another logger's level leaves the node at the default.
        let l = ros.log_levels("operator_node");
        assert_eq!(l.logger, "operator_node");
        assert_eq!(l.node.as_deref(), Some("warn"));
        assert_eq!(l.stack, [("rustdds".to_string(), "WARN".to_string())]);
        // The node's own logger (with its namespace), or an ancestor of it.
        let (_, ros) =
            split("n --ros-args -r __ns:=/lab -r __node:=op --log-level lab.op:=debug").unwrap();
        assert_eq!(
            ros.log_levels("operator_node").node.as_deref(),
            Some("debug")
        );
        let (_, ros) = split("n --ros-args -r __ns:=/lab/a --log-level lab:=error").unwrap();
        let l = ros.log_levels("remote_node");
        assert_eq!(
            (l.logger.as_str(), l.node.as_deref()),
            ("lab.a.remote_node", Some("error"))
        );
        // unset: as if not given.
        let (_, ros) =
            split("n --ros-args --log-level debug --log-level remote_node:=unset").unwrap();
        assert_eq!(ros.log_levels("remote_node").node.as_deref(), Some("debug"));
        let (_, ros) = split("n --ros-args").unwrap();
        assert_eq!(ros.log_levels("remote_node").node, None);
        // Malformed: an unknown severity, an empty or bad name.
        for bad in ["loud", "op:=loud", ":=debug", "a..b:=debug", "a b:=info"] {
            let args = ["n", "--ros-args", "--log-level", bad].map(String::from);
            assert_eq!(
                split_args(args).unwrap_err(),
                ArgsError::BadLogLevel(bad.into()),
                "{bad}"
            );
        }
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
