//! `hsmm`: learn, inspect, sample and reproduce models offline, in JSON.
//! Every failure exits non-zero with one line naming the problem.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use hsmm::structure::{jaccard, visited_states, Structure};
use hsmm::{
    DurationSettings, EmSettings, Generator, Init, LearnerParams, LqrSettings, Model,
    OnlineLearner, RestParams, Start, Tracker,
};
use nalgebra::DVector;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::collections::BTreeSet;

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
    ///
    /// Choosing the parameters: with no --lambda and --gamma both are `auto`,
    /// taken from the data's scale (λ = 0.2 × the median distance a
    /// demonstration goes from its first sample, γ = (λ/4)²), so that the same
    /// command gives the same model in radians, metres or cm (scaled). A smaller
    /// λ gives more, finer states; keep λ below the distance between poses that
    /// must stay apart. Without --rest-lambda this is Algorithm 1 exactly.
    /// Rest-aware learning (--rest-lambda auto or a number) gives end states at
    /// the poses the arm rested in; with `auto` its thresholds are relative to λ
    /// as well. The speed is measured over --rest-window seconds and its
    /// thresholds rise with the sensor noise measured online (docs/sensors.md).
    /// The resolved values are written into the model file.
    ///
    /// (`hsmm learn --bag FILE.mcap …`: from a ROS 2 recording instead, as
    /// operator_node learns it live; see `hsmm-bag learn --help`.)
    Learn {
        /// `{"dt": 0.01, "dimension_names": [...], "demonstrations": [[[D numbers], ...], ...]}`
        #[arg(long)]
        demos: PathBuf,
        /// DP-means distance threshold λ (Euclidean, units of the samples), or
        /// `auto` (the default): 0.2 × the data's scale `s`, the median over the
        /// demonstrations of how far each goes from its first sample (the same
        /// in any units: radians, metres, cm). λ sets how coarse the states are:
        /// about one state per λ of path (letters of 2 cm: 8–10 states). Set it
        /// below the distance between poses that must stay apart (goals).
        #[arg(long, default_value = "auto")]
        lambda: Scalar,
        /// Covariance regulariser γ (units²), or `auto` (the default): (λ/4)².
        #[arg(long, default_value = "auto")]
        gamma: Scalar,
        /// Resume learning from this model instead of starting from scratch.
        #[arg(long)]
        resume: Option<PathBuf>,
        /// Identity written into a new model.
        #[arg(long, default_value = "")]
        model_id: String,
        /// Where to write the model (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        rest: RestArgs,
        /// Also write, as JSON, the states each demonstration was assigned to
        /// while it was learned: `{"demonstrations": [[states], ...]}` (indices of
        /// the final model: a merged state counts as the one it went into).
        #[arg(long)]
        trace: Option<PathBuf>,
    },
    /// A human summary: states, terminal states, durations, transition graph,
    /// branch points; with --demos, the states each demonstration visits and how
    /// many it shares with the others.
    Info {
        model: PathBuf,
        /// A demonstrations file (as for `learn`) to trace through the model.
        #[arg(long)]
        demos: Option<PathBuf>,
        /// Print the structure as JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Batch explicit-duration HSMM EM on a demonstrations file (Fig. 7's baseline).
    Em {
        /// The demonstrations file (as for `learn`).
        #[arg(long)]
        demos: PathBuf,
        /// Number of states K (k-means++ start); ignored with --init.
        #[arg(long, required_unless_present = "init")]
        states: Option<usize>,
        /// Start from this model (e.g. the online one) instead of k-means.
        #[arg(long)]
        init: Option<PathBuf>,
        /// Seed of k-means++ (ChaCha8).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[command(flatten)]
        em: EmArgs,
        /// Where to write the model (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write `{"log_likelihoods": [...], "converged": ..., "seconds": ...}` here.
        #[arg(long)]
        report: Option<PathBuf>,
    },
    /// Two models of the same data side by side, as JSON: per-sample
    /// log-likelihoods (HSMM and GMM), matched states, their differences.
    Compare {
        a: PathBuf,
        b: PathBuf,
        #[arg(long)]
        demos: PathBuf,
        #[command(flatten)]
        em: EmArgs,
    },
    /// Baum–Welch of a Gaussian HMM (full covariances) from given parameters, a
    /// fixed number of iterations: the HMM special case, for checking against
    /// hmmlearn. Init file: `{"startprob", "transmat", "means", "covars"}`.
    HmmEm {
        #[arg(long)]
        demos: PathBuf,
        #[arg(long)]
        init: PathBuf,
        #[arg(long)]
        iterations: usize,
        /// γ of Σ = S/n + γI (0 allowed here).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        gamma: f64,
    },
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
        /// Begin the state sequence in this state (its stay fresh) instead of the
        /// situation of --start; the arm still starts at --start. For a task whose
        /// start and end share a pose (a closed stroke, a loop), where one sample
        /// cannot tell the start state from the end state.
        #[arg(long)]
        start_state: Option<usize>,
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
    /// The most likely state at each step (argmax of the duration-only forward
    /// variable) instead of a random sequence; it may leave out short states.
    #[arg(long, conflicts_with = "sequence")]
    deterministic: bool,
    /// The most likely state sequence (path through the chain), each state held
    /// for its expected duration: never leaves out a state of its path.
    #[arg(long)]
    sequence: bool,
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

/// The rest-aware extension of the learner (`hsmm::rest`); off unless
/// `--rest-lambda` is given, so that `learn` is Algorithm 1 exactly by default.
#[derive(Args)]
struct RestArgs {
    /// Turn the extension on: distance threshold among rest states, or `auto`:
    /// 0.7 λ, and then the speeds and β not given are relative to λ too
    /// (enter 0.15 λ/s, leave 0.3 λ/s, β 1.5 λ/s: at the node's λ = 0.2 rad its
    /// defaults). Numbers: the speeds default to 0.03 and 0.06.
    #[arg(long)]
    rest_lambda: Option<Scalar>,
    /// Speed below which the arm comes to rest (units/s; default 0.03, or
    /// 0.15 λ/s with --rest-lambda auto).
    #[arg(long, allow_negative_numbers = true)]
    rest_enter_speed: Option<f64>,
    /// Speed above which the arm leaves rest (units/s; default 0.06, or 0.3 λ/s
    /// with --rest-lambda auto).
    #[arg(long, allow_negative_numbers = true)]
    rest_leave_speed: Option<f64>,
    /// Time constant of the speed filter, s (only with --rest-window 0).
    #[arg(long, default_value_t = 0.05, allow_negative_numbers = true)]
    rest_time_constant: f64,
    /// The speed is the least-squares slope over this many seconds of samples,
    /// and the speed thresholds are raised when the measured sensor noise needs
    /// it (see --rest-noise-multiple); 0: the low-pass filtered one-step speed of
    /// models before issue 19 (noise of 0.2 mrad at 50 Hz hides every rest).
    #[arg(long, default_value_t = hsmm::rest::DEFAULT_WINDOW, allow_negative_numbers = true)]
    rest_window: f64,
    /// With --rest-window: both speed thresholds are raised to keep the enter
    /// threshold at least this many times the RMS speed that the measured noise
    /// alone shows (0: never raised).
    #[arg(long, default_value_t = hsmm::rest::DEFAULT_NOISE_MULTIPLE, allow_negative_numbers = true)]
    rest_noise_multiple: f64,
    /// Merge two states of one kind whose means come within the kind's threshold
    /// and that no transition joins (needs --rest-lambda).
    #[arg(long, requires = "rest_lambda")]
    rest_merge: bool,
    /// A sample never joins a state its demonstration has left, and states that
    /// the transitions join are never merged: a task that comes back to where it
    /// was (a valve turned once around, a stroke that crosses itself) keeps its
    /// pause and its end apart, and its graph acyclic (needs --rest-lambda).
    #[arg(long, requires = "rest_lambda")]
    rest_distinct_visits: bool,
    /// Progress-aware assignment: motion samples are assigned on [q, B·p], p the
    /// time since the motion began, s (rad/s for joints; 0: off, the default,
    /// or 1.5 λ/s with --rest-lambda auto; needs --rest-lambda).
    #[arg(long, allow_negative_numbers = true, requires = "rest_lambda")]
    rest_progress_beta: Option<f64>,
}

#[derive(Args)]
struct EmArgs {
    /// Most EM iterations (M-steps).
    #[arg(long, default_value_t = EmSettings::default().max_iter)]
    max_iter: usize,
    /// Stop when the log-likelihood changes by at most this fraction.
    #[arg(long, default_value_t = EmSettings::default().tolerance, allow_negative_numbers = true)]
    tolerance: f64,
    /// γ of Σ_i = S_i/n_i + γI.
    #[arg(long, default_value_t = EmSettings::default().gamma, allow_negative_numbers = true)]
    gamma: f64,
    /// Floor of the duration variances, steps².
    #[arg(long, default_value_t = EmSettings::default().min_duration_variance, allow_negative_numbers = true)]
    min_duration_variance: f64,
    /// d_max, steps (default: the longest demonstration).
    #[arg(long)]
    max_duration: Option<usize>,
}

impl EmArgs {
    fn settings(&self) -> EmSettings {
        EmSettings {
            max_iter: self.max_iter,
            tolerance: self.tolerance,
            gamma: self.gamma,
            min_duration_variance: self.min_duration_variance,
            max_duration: self.max_duration,
        }
    }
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

/// A number, or `auto` (chosen from the data's scale).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Scalar {
    Auto,
    Value(f64),
}

impl std::str::FromStr for Scalar {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        if s == "auto" {
            return Ok(Scalar::Auto);
        }
        s.parse::<f64>()
            .map(Scalar::Value)
            .map_err(|_| format!("{s:?} is neither a number nor auto"))
    }
}

/// `λ = 0.2·s` of `auto`: `s` the median over the demonstrations of
/// `max_t ‖ξ_t − ξ_0‖` (how far each goes; noise moves it by a few σ only).
const AUTO_LAMBDA: f64 = 0.2;

/// The data's scale `s`: the median extent of the non-empty demonstrations.
fn data_scale(file: &Demonstrations) -> Option<f64> {
    let mut extents: Vec<f64> = file
        .demonstrations
        .iter()
        .filter(|d| !d.is_empty())
        .map(|d| {
            d.iter()
                .map(|x| {
                    x.iter()
                        .zip(&d[0])
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f64>()
                        .sqrt()
                })
                .fold(0.0, f64::max)
        })
        .collect();
    if extents.is_empty() {
        return None;
    }
    extents.sort_by(f64::total_cmp);
    let n = extents.len();
    let median = if n % 2 == 1 {
        extents[n / 2]
    } else {
        0.5 * (extents[n / 2 - 1] + extents[n / 2])
    };
    (median.is_finite() && median > 0.0).then_some(median)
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

/// `hsmm learn --bag FILE.mcap …` is `hsmm-bag learn --bag FILE.mcap …`: learning
/// from a ROS 2 recording goes through the operator node's session (the same
/// resampling and demonstrations as live), which this crate cannot depend on
/// (`operator_node` depends on it). Like `git` and `cargo` subcommands, the
/// program is looked up beside this one, then on `PATH`.
fn delegate_bag(args: &[std::ffi::OsString]) -> ExitCode {
    let beside = std::env::current_exe()
        .ok()
        .and_then(|exe| Some(exe.parent()?.join("hsmm-bag")))
        .filter(|p| p.is_file());
    let program = beside.unwrap_or_else(|| PathBuf::from("hsmm-bag"));
    match std::process::Command::new(&program).args(args).status() {
        Ok(status) => match status.code() {
            Some(0) => ExitCode::SUCCESS,
            Some(c) => ExitCode::from(u8::try_from(c).unwrap_or(1)),
            None => ExitCode::FAILURE,
        },
        Err(e) => {
            eprintln!(
                "hsmm: error: learn --bag runs hsmm-bag, which could not be started ({e}): \
                 build it with `cargo build -p operator_node --bin hsmm-bag`"
            );
            ExitCode::FAILURE
        }
    }
}

fn main() -> ExitCode {
    let args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if args.get(1).is_some_and(|a| a == "learn")
        && args[2..].iter().any(|a| {
            let a = a.to_string_lossy();
            a == "--bag" || a.starts_with("--bag=")
        })
    {
        return delegate_bag(&args[1..]);
    }
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => {
            // --help, --version: printed as clap prints them.
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // One line: clap's message up to its usage and hints, joined (a
            // missing argument is named on the line after "not provided:").
            let text = e.to_string();
            let line = text
                .lines()
                .take_while(|l| !l.starts_with("Usage:") && !l.trim_start().starts_with("tip:"))
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .collect::<Vec<_>>()
                .join(" ");
            let line = line.strip_prefix("error: ").unwrap_or(&line);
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
            rest,
            trace,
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
                    let scale = || {
                        data_scale(&file).with_context(|| {
                            format!(
                                "{}: no motion to take a scale from for `auto`; give --lambda and --gamma",
                                demos.display()
                            )
                        })
                    };
                    let lambda = match lambda {
                        Scalar::Value(v) => v,
                        Scalar::Auto => AUTO_LAMBDA * scale()?,
                    };
                    let gamma = match gamma {
                        Scalar::Value(v) => v,
                        Scalar::Auto => (lambda / 4.0).powi(2),
                    };
                    let mut params = LearnerParams::new(lambda, gamma)?;
                    if let Some(rest_lambda) = rest.rest_lambda {
                        let auto = rest_lambda == Scalar::Auto;
                        let relative = |given: Option<f64>, absolute: f64, per_lambda: f64| {
                            given.unwrap_or(if auto { per_lambda * lambda } else { absolute })
                        };
                        params = params.with_rest(
                            RestParams::new(
                                match rest_lambda {
                                    Scalar::Value(v) => v,
                                    Scalar::Auto => 0.7 * lambda,
                                },
                                relative(rest.rest_enter_speed, 0.03, 0.15),
                                relative(rest.rest_leave_speed, 0.06, 0.3),
                                rest.rest_time_constant,
                            )?
                            .with_merge(rest.rest_merge)
                            .with_progress(relative(rest.rest_progress_beta, 0.0, 1.5))?
                            .with_window(rest.rest_window, rest.rest_noise_multiple)?
                            .with_distinct_visits(rest.rest_distinct_visits)?,
                        );
                    }
                    let mut l = OnlineLearner::new(params, file.dimension_names, file.dt)
                        .with_context(|| demos.display().to_string())?;
                    l.set_model_id(model_id);
                    l
                }
            };
            let mut visited = Vec::with_capacity(file.demonstrations.len());
            for (n, demo) in file.demonstrations.iter().enumerate() {
                learner.begin_demonstration();
                let mut states = BTreeSet::new();
                for (t, sample) in demo.iter().enumerate() {
                    let a = learner.observe(sample).with_context(|| {
                        format!("{}: demonstration {n}, sample {t}", demos.display())
                    })?;
                    if let Some(m) = a.merged {
                        // The states visited so far, under the indices after the merge.
                        for set in visited.iter_mut().chain(std::iter::once(&mut states)) {
                            *set = set.iter().map(|&i| m.map(i)).collect();
                        }
                    }
                    states.insert(a.state);
                }
                learner.end_demonstration();
                visited.push(states);
            }
            if let Some(path) = trace {
                write_output(
                    Some(&path),
                    &json!({ "demonstrations": visited }).to_string(),
                )?;
            }
            let model = learner
                .model()
                .with_context(|| format!("{}: no samples to learn from", demos.display()))?;
            write_output(out.as_deref(), &model.to_json())
        }
        Command::Info { model, demos, json } => {
            let m = read_model(&model)?;
            let traced = match demos {
                Some(path) => {
                    let file: Demonstrations = read_json(&path)?;
                    if file.dimension_names != m.dimension_names {
                        bail!(
                            "{}: dimension names differ from the model's",
                            path.display()
                        );
                    }
                    for (n, demo) in file.demonstrations.iter().enumerate() {
                        if let Some(t) = demo.iter().position(|x| x.len() != m.dimension()) {
                            bail!(
                                "{}: demonstration {n}, sample {t}: expected {} values",
                                path.display(),
                                m.dimension()
                            );
                        }
                    }
                    file.demonstrations
                        .iter()
                        .map(|d| visited_states(&m, d))
                        .collect()
                }
                None => Vec::new(),
            };
            if json {
                emit(&format!("{}\n", structure_json(&m, &traced)))?;
            } else {
                emit(&describe(&m, &traced))?;
            }
            Ok(())
        }
        Command::Em {
            demos,
            states,
            init,
            seed,
            em,
            out,
            report,
        } => {
            let file: Demonstrations = read_json(&demos)?;
            let init_model = init.as_deref().map(read_model).transpose()?;
            let start = match (&init_model, states) {
                (Some(m), _) => Init::Model(m),
                (None, Some(k)) => Init::KMeans { states: k },
                (None, None) => bail!("give --states or --init"),
            };
            if let Some(m) = &init_model {
                if m.dimension_names != file.dimension_names || m.dt != file.dt {
                    bail!(
                        "{}: dimension names or dt differ from the model {}",
                        demos.display(),
                        init.as_deref().unwrap_or(Path::new("")).display()
                    );
                }
            }
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let began = std::time::Instant::now();
            let result = hsmm::em::fit(
                &file.demonstrations,
                &file.dimension_names,
                file.dt,
                start,
                &em.settings(),
                &mut rng,
            )
            .with_context(|| demos.display().to_string())?;
            let seconds = began.elapsed().as_secs_f64();
            let h = &result.log_likelihoods;
            eprintln!(
                "hsmm em: {} states, {} iterations ({}), log-likelihood {:.3} -> {:.3}, {seconds:.3} s",
                result.model.state_count(),
                h.len() - 1,
                if result.converged { "converged" } else { "max-iter reached" },
                h[0],
                h[h.len() - 1]
            );
            if let Some(path) = report {
                let text = serde_json::to_string_pretty(&json!({
                    "log_likelihoods": h, "converged": result.converged, "seconds": seconds,
                    "states": result.model.state_count(),
                }))?;
                write_output(Some(&path), &text)?;
            }
            write_output(out.as_deref(), &result.model.to_json())
        }
        Command::Compare { a, b, demos, em } => {
            let file: Demonstrations = read_json(&demos)?;
            let (ma, mb) = (read_model(&a)?, read_model(&b)?);
            for (m, path) in [(&ma, &a), (&mb, &b)] {
                if m.dimension_names != file.dimension_names {
                    bail!(
                        "{}: dimension names differ from {}",
                        path.display(),
                        demos.display()
                    );
                }
            }
            let c = hsmm::compare(&ma, &mb, &file.demonstrations, &em.settings())
                .with_context(|| demos.display().to_string())?;
            emit(&format!("{}\n", serde_json::to_string_pretty(&c)?))?;
            Ok(())
        }
        Command::HmmEm {
            demos,
            init,
            iterations,
            gamma,
        } => {
            let file: Demonstrations = read_json(&demos)?;
            let start: hsmm::hmm::GaussianHmm = read_json(&init)?;
            if let Err(e) = start.validate() {
                bail!("{}: {e}", init.display());
            }
            let r = hsmm::hmm::fit_hmm(&file.demonstrations, &start, iterations, gamma)
                .with_context(|| demos.display().to_string())?;
            emit(&format!("{}\n", serde_json::to_string(&r)?))?;
            Ok(())
        }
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
            start_state,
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
            let begin = match start_state {
                Some(s) => Start::State(s),
                None => Start::Situation(generator.situation(&[&start[..]]).context("--start")?),
            };
            let states = generate(&generator, &begin, steps, &generation)?;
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
    Ok(if args.sequence {
        generator.most_likely_sequence(start, steps, args.goal_state)?
    } else if args.deterministic {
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

/// For each traced demonstration, its Jaccard index with the most similar other one.
fn best_sharing(traced: &[BTreeSet<usize>]) -> Vec<f64> {
    (0..traced.len())
        .map(|a| {
            (0..traced.len())
                .filter(|&b| b != a)
                .map(|b| jaccard(&traced[a], &traced[b]))
                .fold(0.0, f64::max)
        })
        .collect()
}

/// `hsmm info --json`: the graph, the kinds, and the traced demonstrations.
fn structure_json(m: &Model, traced: &[BTreeSet<usize>]) -> String {
    let st = Structure::of(m);
    let kinds: Option<Vec<&str>> = m
        .statistics
        .as_ref()
        .and_then(|s| s.rest.as_ref())
        .map(|r| r.kinds.iter().map(|k| k.name()).collect());
    let out = json!({
        "states": m.state_count(),
        "start_states": st.start_states,
        "branch_points": st.branch_points.iter().map(|(i, next)| json!({"state": i, "successors": next})).collect::<Vec<_>>(),
        "end_states": st.end_states,
        "state_kinds": kinds,
        "duration_variances": m.duration_variances,
        "duration_counts": m.duration_counts,
        "demonstrations": traced.iter().zip(best_sharing(traced)).map(|(v, j)| json!({"states": v, "best_jaccard": j})).collect::<Vec<_>>(),
    });
    serde_json::to_string_pretty(&out).expect("plain JSON")
}

/// The text of `hsmm info`.
fn describe(m: &Model, traced: &[BTreeSet<usize>]) -> String {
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
    let named: Vec<String> = m
        .end_states()
        .into_iter()
        .filter_map(|g| m.goal_name(g).map(|n| format!("{g} = {n}")))
        .collect();
    if !named.is_empty() {
        let _ = writeln!(s, "goal names: {}", named.join(", "));
    }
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
    let st = Structure::of(m);
    let branches: Vec<String> = st
        .branch_points
        .iter()
        .map(|(i, next)| format!("{i} -> {next:?}"))
        .collect();
    let _ = writeln!(
        s,
        "branch points: {}",
        if branches.is_empty() {
            "none".to_string()
        } else {
            branches.join(", ")
        }
    );
    if let Some(rest) = m.statistics.as_ref().and_then(|s| s.rest.as_ref()) {
        let count = |kind: hsmm::StateKind| rest.kinds.iter().filter(|&&k| k == kind).count();
        let _ = writeln!(
            s,
            "state kinds: {} start, {} motion, {} rest (rest-aware learning, rest lambda = {})",
            count(hsmm::StateKind::Start),
            count(hsmm::StateKind::Motion),
            count(hsmm::StateKind::Rest),
            rest.params.lambda
        );
    }
    if !traced.is_empty() {
        let _ = writeln!(
            s,
            "demonstration  states visited  shared with the most similar other (Jaccard)"
        );
        for (n, (v, j)) in traced.iter().zip(best_sharing(traced)).enumerate() {
            let _ = writeln!(s, "{n:>13}  {:<14}  {j:.2}   {v:?}", v.len());
        }
    }
    s
}
