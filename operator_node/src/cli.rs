//! The command line and the parameters: files, `-p` overrides and clap flags
//! (strongest) become one validated [`Settings`], as `rcl` orders them.

use std::path::PathBuf;

use anyhow::{anyhow, Result};
use clap::Parser;
use operator_node::{Config, Settings};
use rosnode::{ParamSource, Parameters, RosArgs};
use serde_yaml_ng::Value;

use crate::NODE_NAME;

/// Command-line flags; each overrides the parameter of the same name.
#[derive(Parser, Debug)]
#[command(
    name = "operator_node",
    version,
    about = "Learns the HSMM online from the operator arm and publishes it when it changes"
)]
pub struct Cli {
    /// Start from scratch: an existing model file is kept aside (parameter `fresh`).
    #[arg(long)]
    pub fresh: bool,
    /// Model file (parameter `model_file`).
    #[arg(long)]
    model_file: Option<String>,
    /// DP-means distance threshold λ (parameter `lambda`).
    #[arg(long, allow_negative_numbers = true)]
    lambda: Option<f64>,
    /// Covariance regulariser γ (parameter `gamma`).
    #[arg(long, allow_negative_numbers = true)]
    gamma: Option<f64>,
    /// Sampling period of the model, seconds (parameter `dt`).
    #[arg(long, allow_negative_numbers = true)]
    dt: Option<f64>,
    /// Operator joints, comma-separated (parameter `joints`).
    #[arg(long, value_delimiter = ',')]
    joints: Option<Vec<String>>,
    /// Turn automatic segmentation by motion off (parameter `segmentation.enabled`).
    #[arg(long)]
    no_auto_segmentation: bool,
    /// Seed of the model-id generator (parameter `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// A ROS 2 parameter file, read before those given after `--ros-args`.
    #[arg(long)]
    pub params_file: Vec<PathBuf>,
    /// Print the parameters in effect as YAML and exit.
    #[arg(long)]
    pub print_parameters: bool,
}

/// Files, `-p` overrides, clap flags (strongest), remapping: one `Settings`.
pub fn parameters(cli: &Cli, ros: &RosArgs, node_name: &str) -> Result<(Config, Settings)> {
    let mut sources: Vec<ParamSource> = cli
        .params_file
        .iter()
        .cloned()
        .map(ParamSource::File)
        .collect();
    sources.extend(ros.params.iter().cloned());
    let mut p = Parameters::load_sources(node_name, &sources)?;
    rosnode::take_use_sim_time(&mut p)?;
    let f = |x: f64| Value::Number(x.into());
    if cli.fresh {
        p.set("fresh", Value::Bool(true));
    }
    if let Some(m) = &cli.model_file {
        p.set("model_file", Value::String(m.clone()));
    }
    for (name, value) in [("lambda", cli.lambda), ("gamma", cli.gamma), ("dt", cli.dt)] {
        if let Some(v) = value {
            p.set(name, f(v));
        }
    }
    if let Some(j) = &cli.joints {
        p.set(
            "joints",
            Value::Sequence(j.iter().cloned().map(Value::String).collect()),
        );
    }
    if cli.no_auto_segmentation {
        p.set("segmentation.enabled", Value::Bool(false));
    }
    if let Some(s) = cli.seed {
        p.set("seed", Value::Number(s.into()));
    }
    let mut config: Config = p.parse()?;
    for topic in config.topics_mut() {
        *topic = ros.remap(topic);
    }
    let settings = config.validate()?;
    Ok((config, settings))
}

/// The parameters as a ROS 2 parameter file holds them (dotted names nested).
pub fn printable(c: &Config) -> Result<Value> {
    use serde_yaml_ng::Mapping;
    let Value::Mapping(flat) = serde_yaml_ng::to_value(c)? else {
        return Err(anyhow!("parameters are not a mapping"));
    };
    let mut params = Mapping::new();
    for (key, value) in flat {
        let key = key.as_str().unwrap_or_default().to_string();
        let mut map = &mut params;
        let mut parts: Vec<&str> = key.split('.').collect();
        let last = parts.pop().unwrap_or_default();
        for part in parts {
            let entry = map
                .entry(Value::from(part))
                .or_insert_with(|| Value::Mapping(Mapping::new()));
            map = entry.as_mapping_mut().ok_or_else(|| anyhow!("{key}"))?;
        }
        map.insert(Value::from(last), value);
    }
    let mut node = Mapping::new();
    node.insert(Value::from("ros__parameters"), Value::Mapping(params));
    let mut top = Mapping::new();
    top.insert(Value::from(NODE_NAME), Value::Mapping(node));
    Ok(Value::Mapping(top))
}
