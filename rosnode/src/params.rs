//! ROS 2 parameters: files, `-p` overrides and command-line flags, merged into one
//! flat map and deserialised into a node's settings.
//!
//! A parameter file is YAML with a section per node:
//! ```yaml
//! operator_node:            # or /operator_node, or /** for every node
//!   ros__parameters:
//!     lambda: 0.1
//!     topics:               # nested maps flatten to dotted names: topics.model
//!       model: /hsmm/model
//! ```
//! Later sources override earlier ones, in command-line order as in `rcl`
//! (`--params-file a.yaml -p lambda:=0.1 --params-file b.yaml`: b's lambda wins;
//! the value of `-p` is YAML, as `ros2 run` reads it), then [`Parameters::set`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde_yaml_ng::{Mapping, Value};
use thiserror::Error;

/// A bad parameter file or value. The message names the file or the key.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParamError {
    /// A parameter file that cannot be read or is not a ROS 2 parameter file.
    #[error("parameter file {}: {reason}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A parameter with a value the node cannot use.
    #[error("parameter {name}: {reason}")]
    Invalid {
        /// The parameter.
        name: String,
        /// Why its value cannot be used.
        reason: String,
    },
}

impl ParamError {
    /// A bad value of `name`.
    pub fn invalid(name: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            name: name.into(),
            reason: reason.into(),
        }
    }
}

/// One source of parameters on the command line.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamSource {
    /// `--params-file FILE`.
    File(PathBuf),
    /// `-p name:=value` (the value as typed: YAML).
    Param(String, String),
}

/// Merged parameters of one node: dotted name → YAML value.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Parameters {
    values: BTreeMap<String, Value>,
}

impl Parameters {
    /// The files in order, then the overrides (`name`, YAML text): for callers
    /// that hold them apart; a command line is [`load_sources`](Self::load_sources).
    pub fn load(
        node_name: &str,
        files: &[PathBuf],
        overrides: &[(String, String)],
    ) -> Result<Parameters, ParamError> {
        let sources: Vec<ParamSource> = files
            .iter()
            .cloned()
            .map(ParamSource::File)
            .chain(
                overrides
                    .iter()
                    .map(|(n, v)| ParamSource::Param(n.clone(), v.clone())),
            )
            .collect();
        Self::load_sources(node_name, &sources)
    }

    /// Applies `sources` in order: the `node_name` (also `/node_name` and `/**`)
    /// sections of each file, each `-p` value.
    pub fn load_sources(
        node_name: &str,
        sources: &[ParamSource],
    ) -> Result<Parameters, ParamError> {
        let mut p = Parameters::default();
        for source in sources {
            match source {
                ParamSource::File(file) => p.merge_file(node_name, file)?,
                ParamSource::Param(name, text) => p.set(name, parse_value(text)),
            }
        }
        Ok(p)
    }

    /// Every parameter, by dotted name.
    pub fn values(&self) -> &BTreeMap<String, Value> {
        &self.values
    }

    /// Takes `name` out (e.g. `use_sim_time`, which the settings do not know).
    pub fn remove(&mut self, name: &str) -> Option<Value> {
        self.values.remove(name)
    }

    /// Sets one parameter (command-line flags use this: they override everything).
    pub fn set(&mut self, name: &str, value: Value) {
        self.values.insert(name.to_string(), value);
    }

    /// The value of one parameter, if set.
    pub fn get(&self, name: &str) -> Option<&Value> {
        self.values.get(name)
    }

    /// Deserialises the parameters into `T` (use `#[serde(default,
    /// deny_unknown_fields)]` so that a missing key takes its default and a
    /// misspelt one is an error). The error names the key.
    pub fn parse<T: DeserializeOwned>(&self) -> Result<T, ParamError> {
        let map: Mapping = self
            .values
            .iter()
            .map(|(k, v)| (Value::String(k.clone()), v.clone()))
            .collect();
        serde_path_to_error::deserialize(Value::Mapping(map)).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner().to_string();
            if path == "." || path.is_empty() {
                ParamError::invalid("(parameters)", inner)
            } else {
                ParamError::invalid(path, inner)
            }
        })
    }

    fn merge_file(&mut self, node_name: &str, path: &Path) -> Result<(), ParamError> {
        let bad = |reason: String| ParamError::File {
            path: path.to_path_buf(),
            reason,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        let doc: Value = serde_yaml_ng::from_str(&text).map_err(|e| bad(e.to_string()))?;
        let Value::Mapping(nodes) = doc else {
            return Err(bad("expected a mapping of node names".into()));
        };
        let bare = node_name.trim_start_matches('/');
        for (key, section) in &nodes {
            let Some(key) = key.as_str() else {
                return Err(bad("node names must be strings".into()));
            };
            let key = key.trim_start_matches('/');
            if key != bare && key != "**" {
                continue;
            }
            let params = section
                .as_mapping()
                .and_then(|m| m.get("ros__parameters"))
                .ok_or_else(|| bad(format!("section {key:?} has no ros__parameters")))?;
            let Value::Mapping(params) = params else {
                return Err(bad(format!("{key}.ros__parameters must be a mapping")));
            };
            self.flatten("", params);
        }
        Ok(())
    }

    fn flatten(&mut self, prefix: &str, map: &Mapping) {
        for (k, v) in map {
            let key = match k {
                Value::String(s) => s.clone(),
                other => serde_yaml_ng::to_string(other)
                    .unwrap_or_default()
                    .trim()
                    .to_string(),
            };
            let name = if prefix.is_empty() {
                key
            } else {
                format!("{prefix}.{key}")
            };
            match v {
                Value::Mapping(inner) => self.flatten(&name, inner),
                _ => self.set(&name, v.clone()),
            }
        }
    }
}

/// A `-p` value: YAML, as `rcl` reads it; text that is not YAML stays a string.
fn parse_value(text: &str) -> Value {
    serde_yaml_ng::from_str(text).unwrap_or_else(|_| Value::String(text.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    struct Settings {
        lambda: f64,
        joint_names: Vec<String>,
        #[serde(rename = "topics.model")]
        model_topic: String,
        fresh: bool,
    }

    impl Default for Settings {
        fn default() -> Self {
            Self {
                lambda: 1.0,
                joint_names: vec![],
                model_topic: "/hsmm/model".into(),
                fresh: false,
            }
        }
    }

    fn file(text: &str) -> PathBuf {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!("rosnode-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("{}.yaml", NEXT.fetch_add(1, Ordering::Relaxed)));
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn files_then_overrides_then_flags() {
        let a = file("operator_node:\n  ros__parameters:\n    lambda: 0.2\n    topics:\n      model: /m\nremote_node:\n  ros__parameters:\n    lambda: 9.0\n");
        let b = file("/**:\n  ros__parameters:\n    joint_names: [a, b]\n");
        let mut p = Parameters::load_sources(
            "operator_node",
            &[
                ParamSource::File(a.clone()),
                ParamSource::File(b),
                ParamSource::Param("lambda".into(), "0.3".into()),
            ],
        )
        .unwrap();
        let s: Settings = p.parse().unwrap();
        assert_eq!(s.lambda, 0.3);
        assert_eq!(s.joint_names, ["a", "b"]);
        assert_eq!(s.model_topic, "/m");
        p.set("fresh", Value::Bool(true));
        assert!(p.parse::<Settings>().unwrap().fresh);
        assert_eq!(
            Parameters::default().parse::<Settings>().unwrap(),
            Settings::default()
        );
        // Command-line order, the later winning (as rcl): a file after -p wins.
        let later = Parameters::load_sources(
            "operator_node",
            &[
                ParamSource::Param("lambda".into(), "0.3".into()),
                ParamSource::File(a),
            ],
        )
        .unwrap();
        assert_eq!(later.parse::<Settings>().unwrap().lambda, 0.2);
    }

    #[test]
    fn errors_name_the_key_or_the_file() {
        let p =
            Parameters::load_sources("n", &[ParamSource::Param("lambda".into(), "fast".into())])
                .unwrap();
        let e = p.parse::<Settings>().unwrap_err().to_string();
        assert!(e.starts_with("parameter lambda:"), "{e}");
        let p = Parameters::load_sources("n", &[ParamSource::Param("lamda".into(), "1".into())])
            .unwrap();
        let e = p.parse::<Settings>().unwrap_err().to_string();
        assert!(e.contains("lamda"), "{e}");
        let bad = file("n: [1, 2");
        let e = Parameters::load_sources("n", &[ParamSource::File(bad.clone())]).unwrap_err();
        assert!(
            matches!(e, ParamError::File { ref path, .. } if *path == bad),
            "{e}"
        );
        let e = Parameters::load_sources("n", &[ParamSource::File("/nonexistent.yaml".into())])
            .unwrap_err();
        assert!(e.to_string().contains("/nonexistent.yaml"));
        let e = Parameters::load_sources("n", &[ParamSource::File(file("n:\n  params: {}\n"))])
            .unwrap_err();
        assert!(e.to_string().contains("ros__parameters"));
    }
}
