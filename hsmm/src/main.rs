//! `hsmm`: learn, inspect, sample and reproduce models offline, in JSON.
//! Every failure exits non-zero with one line naming the problem.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use hsmm::{
    DurationSettings, Generator, LearnerParams, LqrSettings, Model, OnlineLearner, Start, Tracker,
};
use nalgebra::DVector;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::json;

#[derive(Parser)]
#[command(
    name = "hsmm",
    version,
    about = "Online HSMM learning, sampling and LQR reproduction"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Learn a model from a demonstrations file, online, sample by sample.
    Learn {
        /// `{"dt": 0.01, "dimension_names": [...], "demonstrations": [[[D numbers], ...], ...]}`
        #[arg(long)]
        demos: PathBuf,
        /// DP-means distance threshold λ (Euclidean, units of the samples).
        #[arg(long, allow_negative_numbers = true)]
        lambda: f64,
        /// Covariance regulariser γ.
        #[arg(long, allow_negative_numbers = true)]
        gamma: f64,
        /// Resume learning from this model instead of starting from scratch.
        #[arg(long)]
        resume: Option<PathBuf>,
        /// Identity written into a new model.
        #[arg(long, default_value = "")]
        model_id: String,
        /// Where to write the model (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// A human summary: states, terminal states, durations, transition graph.
    Info { model: PathBuf },
    /// Generate a state sequence, as JSON.
    Sample {
        model: PathBuf,
        #[arg(long)]
        steps: usize,
        #[command(flatten)]
        generation: GenerationArgs,
        /// Start in this state (default: the initial distribution).
        #[arg(long, conflicts_with = "from_observations")]
        start_state: Option<usize>,
        /// Start from the situation estimated from these observations: a JSON list
        /// of samples, or `{"observations": [...]}`, oldest first, one every dt.
        #[arg(long)]
        from_observations: Option<PathBuf>,
    },
    /// The per-state stiffness K^P and damping K^V of the infinite-horizon LQR.
    Gains {
        model: PathBuf,
        #[command(flatten)]
        lqr: LqrArgs,
    },
    /// Sample from the situation of a start point and track it with LQR.
    Reproduce {
        model: PathBuf,
        #[arg(long)]
        steps: usize,
        /// Start position, D numbers (the start state is the most likely one for it).
        #[arg(long, num_args = 1.., allow_negative_numbers = true, required = true)]
        start: Vec<f64>,
        #[command(flatten)]
        generation: GenerationArgs,
        #[command(flatten)]
        lqr: LqrArgs,
    },
}

#[derive(Args)]
struct GenerationArgs {
    /// Seed of the random generator (ChaCha8) for stochastic sampling.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Most likely sequence instead of a random one.
    #[arg(long)]
    deterministic: bool,
    /// Only sequences that end in this terminal state.
    #[arg(long)]
    goal_state: Option<usize>,
    /// Floor of the duration variances, steps².
    #[arg(long, default_value_t = DurationSettings::default().min_variance)]
    min_duration_variance: f64,
    /// Cap of the longest modelled duration, steps.
    #[arg(long, default_value_t = DurationSettings::default().max_duration)]
    max_duration: usize,
}

#[derive(Args)]
struct LqrArgs {
    /// Control cost r of R = r·I (> 0).
    #[arg(long, allow_negative_numbers = true)]
    r: f64,
    /// Velocity cost q_v (≥ 0).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    qv: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Demonstrations {
    dt: f64,
    dimension_names: Vec<String>,
    demonstrations: Vec<Vec<Vec<f64>>>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum Observations {
    Plain(Vec<Vec<f64>>),
    Wrapped { observations: Vec<Vec<f64>> },
}

#[derive(Serialize)]
struct Trajectory {
    dt: f64,
    dimension_names: Vec<String>,
    states: Vec<usize>,
    positions: Vec<Vec<f64>>,
    velocities: Vec<Vec<f64>>,
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help, --version: printed as clap prints them.
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // One line: clap's first, without its usage and hints.
            let text = e.to_string();
            let line = text.lines().next().unwrap_or("bad arguments");
            let line = line.strip_prefix("error: ").unwrap_or(line);
            eprintln!("hsmm: error: {line} (see hsmm --help)");
            return ExitCode::from(2);
        }
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let text = format!("{e:#}").replace('\n', " ");
            eprintln!("hsmm: error: {text}");
            ExitCode::FAILURE
        }
    }
}

/// Most steps `sample` and `reproduce` generate (80 MB of states).
const MAX_STEPS: usize = 10_000_000;

/// Most cells of the duration tables, `K × d_max` (400 MB each).
const MAX_DURATION_CELLS: usize = 50_000_000;

/// Writes to standard output, flushed; a write error (a closed pipe, a full
/// disk, `/dev/full`) is an error, not a panic.
fn emit(text: &str) -> Result<()> {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .context("cannot write to standard output")
}

fn check_steps(steps: usize) -> Result<()> {
    if steps == 0 || steps > MAX_STEPS {
        bail!("--steps {steps}: give 1 to {MAX_STEPS}");
    }
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Learn {
            demos,
            lambda,
            gamma,
            resume,
            model_id,
            out,
        } => {
            let file: Demonstrations = read_json(&demos)?;
            let mut learner = match resume {
                Some(path) => {
                    let model = read_model(&path)?;
                    if model.dimension_names != file.dimension_names || model.dt != file.dt {
                        bail!(
                            "{}: dimension names or dt differ from the model {}",
                            demos.display(),
                            path.display()
                        );
                    }
                    OnlineLearner::from_model(&model)
                        .with_context(|| format!("resuming from {}", path.display()))?
                }
                None => {
                    let params = LearnerParams::new(lambda, gamma)?;
                    let mut l = OnlineLearner::new(params, file.dimension_names, file.dt)
                        .with_context(|| demos.display().to_string())?;
                    l.set_model_id(model_id);
                    l
                }
            };
            for (n, demo) in file.demonstrations.iter().enumerate() {
                learner.begin_demonstration();
                for (t, sample) in demo.iter().enumerate() {
                    learner.observe(sample).with_context(|| {
                        format!("{}: demonstration {n}, sample {t}", demos.display())
                    })?;
                }
                learner.end_demonstration();
            }
            let model = learner
                .model()
                .with_context(|| format!("{}: no samples to learn from", demos.display()))?;
            write_output(out.as_deref(), &model.to_json())
        }
        Command::Info { model } => emit(&describe(&read_model(&model)?)),
        Command::Sample {
            model,
            steps,
            generation,
            start_state,
            from_observations,
        } => {
            let m = read_model(&model)?;
            let generator = generator(&m, &generation)?;
            let start = match (start_state, from_observations) {
                (Some(s), _) => Start::State(s),
                (None, Some(path)) => {
                    let obs = match read_json::<Observations>(&path)? {
                        Observations::Plain(o) | Observations::Wrapped { observations: o } => o,
                    };
                    Start::Situation(
                        generator
                            .situation(&obs)
                            .with_context(|| path.display().to_string())?,
                    )
                }
                (None, None) => Start::Initial,
            };
            let states = generate(&generator, &start, steps, &generation)?;
            emit(&format!("{}\n", json!({ "states": states })))
        }
        Command::Gains { model, lqr } => {
            let m = read_model(&model)?;
            let tracker = Tracker::new(&m, LqrSettings::new(lqr.r, lqr.qv)?)?;
            let rows = |a: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> {
                (0..a.nrows())
                    .map(|r| a.row(r).iter().copied().collect())
                    .collect()
            };
            let states: Vec<_> = tracker
                .gains()
                .iter()
                .enumerate()
                .map(|(i, g)| json!({"state": i, "stiffness": rows(&g.stiffness), "damping": rows(&g.damping)}))
                .collect();
            emit(&format!(
                "{}\n",
                serde_json::to_string_pretty(
                    &json!({"dt": m.dt, "r": lqr.r, "qv": lqr.qv, "states": states})
                )?
            ))
        }
        Command::Reproduce {
            model,
            steps,
            start,
            generation,
            lqr,
        } => {
            let m = read_model(&model)?;
            if start.len() != m.dimension() {
                bail!(
                    "--start has {} values, the model has {} dimensions",
                    start.len(),
                    m.dimension()
                );
            }
            let generator = generator(&m, &generation)?;
            let situation = generator.situation(&[&start[..]]).context("--start")?;
            let states = generate(&generator, &Start::Situation(situation), steps, &generation)?;
            let tracker = Tracker::new(&m, LqrSettings::new(lqr.r, lqr.qv)?)?;
            let x0 = DVector::from_vec(start);
            let rollout = tracker.rollout(&states, &x0, &DVector::zeros(x0.len()))?;
            let vecs = |v: &[DVector<f64>]| -> Vec<Vec<f64>> {
                v.iter().map(|x| x.iter().copied().collect()).collect()
            };
            let out = Trajectory {
                dt: m.dt,
                dimension_names: m.dimension_names.clone(),
                positions: vecs(&rollout.positions),
                velocities: vecs(&rollout.velocities),
                states: rollout.states,
            };
            emit(&format!("{}\n", serde_json::to_string(&out)?))
        }
    }
}

fn generator(model: &Model, args: &GenerationArgs) -> Result<Generator> {
    // The tables' size, before they are allocated: K × min(d_max, --max-duration).
    let longest = (0..model.state_count())
        .map(|i| hsmm::bounds::stay_steps(model, i, args.min_duration_variance))
        .fold(1.0_f64, f64::max)
        .min(args.max_duration as f64);
    let cells = longest * model.state_count() as f64;
    if cells.is_nan() || cells > MAX_DURATION_CELLS as f64 {
        bail!(
            "the duration tables would hold {cells:e} cells ({} states × {longest:e} steps), more than {MAX_DURATION_CELLS}: lower --max-duration",
            model.state_count()
        );
    }
    let settings = DurationSettings {
        min_variance: args.min_duration_variance,
        max_duration: args.max_duration,
    };
    Ok(Generator::new(model, settings)?)
}

fn generate(
    generator: &Generator,
    start: &Start,
    steps: usize,
    args: &GenerationArgs,
) -> Result<Vec<usize>> {
    check_steps(steps)?;
    Ok(if args.deterministic {
        generator.deterministic(start, steps, args.goal_state)?
    } else {
        let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
        generator.stochastic(start, steps, args.goal_state, &mut rng)?
    })
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut de = serde_json::Deserializer::from_str(&text);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let at = e.path().to_string();
        anyhow::anyhow!("{}: at {at}: {}", path.display(), e.into_inner())
    })
}

fn read_model(path: &Path) -> Result<Model> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    Model::from_json(&text).with_context(|| format!("{}", path.display()))
}

fn write_output(out: Option<&Path>, text: &str) -> Result<()> {
    match out {
        Some(path) => std::fs::write(path, format!("{text}\n"))
            .with_context(|| format!("cannot write {}", path.display())),
        None => emit(&format!("{text}\n")),
    }
}

/// The text of `hsmm info`.
fn describe(m: &Model) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let k = m.state_count();
    let _ = writeln!(
        s,
        "model {:?} revision {}: {k} states, {} dimensions ({}), dt = {} s, lambda = {}, gamma = {}",
        m.model_id,
        m.revision,
        m.dimension(),
        m.dimension_names.join(", "),
        m.dt,
        m.lambda,
        m.gamma
    );
    let starts: Vec<String> = (0..k)
        .filter(|&i| m.initial[i] > 0.0)
        .map(|i| format!("{i} ({:.2})", m.initial[i]))
        .collect();
    let _ = writeln!(s, "initial states: {}", starts.join(", "));
    let _ = writeln!(s, "terminal states: {:?}", m.terminal_states());
    let _ = writeln!(s, "end states (goals): {:?}", m.end_states());
    let _ = writeln!(
        s,
        "state  prior   duration mean ± sd (steps, runs)   ends   next states (probability)"
    );
    for i in 0..k {
        let next: Vec<String> = (0..k)
            .filter(|&j| m.transitions[(i, j)] > 0.0)
            .map(|j| format!("{j} ({:.2})", m.transitions[(i, j)]))
            .collect();
        let _ = writeln!(
            s,
            "{i:>5}  {:.3}   {:>8.1} ± {:<6.1} ({:>3})          {:.2}   {}",
            m.priors[i],
            m.duration_means[i],
            m.duration_variances[i].sqrt(),
            m.duration_counts[i],
            m.end_probabilities[i],
            if next.is_empty() {
                "terminal".to_string()
            } else {
                next.join(", ")
            }
        );
    }
    s
}
