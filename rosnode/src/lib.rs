//! ROS 2 node plumbing that both nodes share and that `ros2-client` leaves out.
//!
//! # Layout
//! - [`args`]: splitting the ROS 2 command-line forms (`--ros-args -p name:=value
//!   -r from:=to --params-file FILE --log-level LEVEL`) from the node's own flags.
//! - [`params`]: ROS 2 parameter files (`node: ros__parameters: {...}`) merged with
//!   `-p` overrides and command-line flags, deserialised into a typed settings struct
//!   with errors that name the key.
//! - [`domain_id_from_env`], [`shutdown_signal`], [`init_tracing`]: the rest of a
//!   node's start-up.

pub mod args;
pub mod params;

pub use args::{split_args, ArgsError, RosArgs};
pub use params::{ParamError, Parameters};

/// The DDS domain from `ROS_DOMAIN_ID` (0 when unset or empty), as `rclcpp` reads it.
/// `ros2-client`'s `Context::new()` ignores the variable, so nodes call this.
pub fn domain_id_from_env() -> Result<u16, ParamError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(v) if v.trim().is_empty() => Ok(0),
        Ok(v) => parse_domain_id(&v),
    }
}

/// Parses a domain id: an integer in `0..=232` (the range RTPS port mapping allows).
pub fn parse_domain_id(text: &str) -> Result<u16, ParamError> {
    match text.trim().parse::<u16>() {
        Ok(id) if id <= 232 => Ok(id),
        _ => Err(ParamError::Invalid {
            name: "ROS_DOMAIN_ID".into(),
            reason: format!("{text:?} is not a domain id (an integer from 0 to 232)"),
        }),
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
/// (a ROS level name: debug, info, warn, error, fatal), otherwise info.
pub fn init_tracing(level: Option<&str>) {
    use tracing_subscriber::EnvFilter;
    let level = match level.map(str::to_ascii_lowercase).as_deref() {
        Some("debug") => "debug",
        Some("warn") => "warn",
        Some("error") | Some("fatal") => "error",
        _ => "info",
    };
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(level));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domain_ids() {
        assert_eq!(parse_domain_id("7").unwrap(), 7);
        assert_eq!(parse_domain_id(" 232 ").unwrap(), 232);
        for bad in ["233", "-1", "x", "1.5"] {
            let e = parse_domain_id(bad).unwrap_err().to_string();
            assert!(e.contains("ROS_DOMAIN_ID"), "{e}");
        }
    }
}
