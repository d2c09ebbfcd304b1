//! ROS 2 node plumbing that both nodes share and that `ros2-client` leaves out.
//!
//! # Layout
//! - [`args`]: splitting the ROS 2 command-line forms (`--ros-args -p name:=value
//!   -r from:=to --params-file FILE --log-level LEVEL`) from the node's own flags.
//! - [`params`]: ROS 2 parameter files (`node: ros__parameters: {...}`) merged with
//!   `-p` overrides and command-line flags, deserialised into a typed settings struct
//!   with errors that name the key.
//! - [`text`]: [`escape`], untrusted strings made safe for one log line.
//! - [`topics`]: publishers and subscriptions of typed messages, errors naming the
//!   topic, non-blocking reliable writers.
//! - [`shutdown_signal`], [`init_tracing`]: the rest of a node's start-up;
//!   [`domain_id_from_env`] is `msgs`'s, re-exported so that a node's start-up is
//!   in one place.

pub mod args;
pub mod params;
pub mod text;
pub mod topics;

pub use args::{split_args, ArgsError, RosArgs};
pub use msgs::context::{domain_id_from_env, parse_domain_id, DomainIdError};
pub use params::{ParamError, Parameters};
pub use text::escape;

/// Ends a node's `main`: on an error, one line `<node>: error: <what>` (the whole
/// cause chain, `{:#}`) on standard error and exit status 1.
pub fn exit_on_error<E: std::fmt::Display>(node: &str, result: Result<(), E>) {
    if let Err(e) = result {
        let text = format!("{e:#}").replace('\n', " ");
        eprintln!("{node}: error: {text}");
        std::process::exit(1);
    }
}

/// Resolves when the process gets Ctrl-C (SIGINT) or SIGTERM.
pub async fn shutdown_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {}
                    _ = term.recv() => {}
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

/// Logs to standard error through `tracing`: `RUST_LOG` if set, otherwise `level`
/// (a ROS level name: debug, info, warn, error, fatal), otherwise info — with the
/// DDS stack (RustDDS, ros2-client), which logs every discovery event at info,
/// kept to warnings. Colours only on a terminal, so log files stay plain text.
pub fn init_tracing(level: Option<&str>) {
    use tracing_subscriber::EnvFilter;
    let level = match level.map(str::to_ascii_lowercase).as_deref() {
        Some("debug") => "debug",
        Some("warn") => "warn",
        Some("error") | Some("fatal") => "error",
        _ => "info",
    };
    let filter = EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| EnvFilter::new(format!("{level},rustdds=warn,ros2_client=warn")));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .try_init();
}
