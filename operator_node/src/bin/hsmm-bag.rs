//! `hsmm-bag learn --bag FILE.mcap`: learn a model from a ROS 2 recording
//! (rosbag2 MCAP) exactly as `operator_node` learns it live from the same
//! messages (`operator_node::replay`). `hsmm learn --bag …` runs this program.
//!
//! The operator's parameters (`--params-file config/operator_node.yaml`, `-p
//! name:=value`) decide the learning as they do for the node: joints, `dt`, `λ`,
//! `γ`, rest-aware learning, segmentation, the topics. The model is written in
//! the node's model-file format (the same bytes the node would have saved).
//! Every failure exits non-zero with one line naming the problem; a refused
//! recording writes nothing.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{anyhow, bail, Context, Result};
use clap::{Parser, Subcommand};
use operator_node::{persist, replay, Config, Start};
use rand::SeedableRng;
use rosnode::params::{ParamSource, Parameters};
use serde_yaml_ng::Value;

#[derive(Parser)]
#[command(
    name = "hsmm-bag",
    version,
    about = "Learn an HSMM from a ROS 2 recording (MCAP), as operator_node learns it live"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Learn from the joint states (and gate or trajectory demonstrations) of an
    /// MCAP recording.
    Learn(LearnArgs),
}

#[derive(clap::Args)]
struct LearnArgs {
    /// The recording: an MCAP file (`ros2 bag record -s mcap`; the `.mcap` inside
    /// the bag's directory).
    #[arg(long)]
    bag: PathBuf,
    /// operator_node parameter files (ROS 2 format), in order.
    #[arg(long)]
    params_file: Vec<PathBuf>,
    /// A parameter, `name:=value` (after the files), e.g. `-p lambda:=0.1`.
    #[arg(short = 'p', long = "param", value_name = "NAME:=VALUE")]
    params: Vec<String>,
    /// DP-means distance threshold λ (parameter `lambda`).
    #[arg(long, allow_negative_numbers = true)]
    lambda: Option<f64>,
    /// Covariance regulariser γ (parameter `gamma`).
    #[arg(long, allow_negative_numbers = true)]
    gamma: Option<f64>,
    /// Joint-state topic (default: parameter `topics.joint_states`).
    #[arg(long)]
    joint_states: Option<String>,
    /// Recording-gate topic, `std_msgs/Bool` (default: `topics.recording`).
    #[arg(long)]
    recording: Option<String>,
    /// Demonstration topic, `trajectory_msgs/JointTrajectory` (default:
    /// `topics.demonstration`).
    #[arg(long)]
    demonstration: Option<String>,
    /// Do not read the recording gate.
    #[arg(long, conflicts_with = "recording")]
    no_recording: bool,
    /// Do not read trajectory demonstrations.
    #[arg(long, conflicts_with = "demonstration")]
    no_demonstration: bool,
    /// Identity of the new model (default: from parameter `seed` as the node
    /// derives it, else random).
    #[arg(long)]
    model_id: Option<String>,
    /// Resume learning from this model file (compatible with the parameters).
    #[arg(long)]
    resume: Option<PathBuf>,
    /// Where to write the model (default: standard output).
    #[arg(long)]
    out: Option<PathBuf>,
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    let Command::Learn(args) = cli.command;
    match learn(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hsmm: error: {}", format!("{e:#}").replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}

fn learn(a: LearnArgs) -> Result<()> {
    let mut sources: Vec<ParamSource> = a
        .params_file
        .iter()
        .cloned()
        .map(ParamSource::File)
        .collect();
    for p in &a.params {
        let (name, value) = p
            .split_once(":=")
            .ok_or_else(|| anyhow!("-p {p:?}: write name:=value"))?;
        sources.push(ParamSource::Param(name.into(), value.into()));
    }
    let mut p = Parameters::load_sources("operator_node", &sources)?;
    rosnode::take_use_sim_time(&mut p)?;
    for (name, value) in [("lambda", a.lambda), ("gamma", a.gamma)] {
        if let Some(v) = value {
            p.set(name, Value::Number(v.into()));
        }
    }
    let mut config: Config = p.parse()?;
    if let Some(t) = a.joint_states {
        config.joint_states_topic = t;
    }
    if let Some(t) = a.recording {
        config.recording_topic = t;
    }
    if let Some(t) = a.demonstration {
        config.demonstration_topic = t;
    }
    let settings = config.validate()?;
    let topics = bag::Topics {
        joint_states: settings.topics.joint_states.clone(),
        recording: (!a.no_recording).then(|| settings.topics.recording.clone()),
        demonstration: (!a.no_demonstration).then(|| settings.topics.demonstration.clone()),
    };
    let start = match &a.resume {
        Some(path) => match persist::load(path, &settings) {
            Ok(Some(model)) => Start::Resume(Box::new(model)),
            Ok(None) => bail!("--resume {}: no such file", path.display()),
            Err(e) => bail!("{}", e.one_line()),
        },
        None => Start::Fresh {
            model_id: match (a.model_id, settings.seed) {
                (Some(id), _) => id,
                (None, Some(seed)) => {
                    operator_node::new_model_id(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed))
                }
                (None, None) => operator_node::new_model_id(&mut rand::rng()),
            },
        },
    };
    let events = bag::read_file(&a.bag, &topics).with_context(|| format!("{}", a.bag.display()))?;
    let replayed = replay::learn(settings, start, &events)?;
    let s = &replayed.stats;
    let Some(model) = replayed.model else {
        bail!(
            "{}: nothing learned from {} joint states ({} dropped, {} recording messages, {} trajectories): \
             no demonstration (is the gate on the recording topic, or segmentation.enabled?)",
            a.bag.display(),
            s.joint_states,
            s.dropped.iter().sum::<u64>(),
            s.recording_messages,
            s.trajectories
        );
    };
    let text = persist::model_file_text(&model);
    match &a.out {
        Some(path) => std::fs::write(path, &text)
            .with_context(|| format!("cannot write {}", path.display()))?,
        None => {
            use std::io::Write as _;
            let mut out = std::io::stdout().lock();
            out.write_all(text.as_bytes())
                .and_then(|()| out.flush())
                .context("cannot write to standard output")?;
        }
    }
    eprintln!(
        "hsmm: learned {} demonstrations ({} samples) from {} joint states of {}: {} states, revision {}",
        s.demonstrations,
        s.learned_samples,
        s.joint_states,
        a.bag.display(),
        model.state_count(),
        model.revision
    );
    Ok(())
}
