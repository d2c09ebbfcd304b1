//! ROS 2 node plumbing that both nodes share and that `ros2-client` leaves out.
//!
//! # Layout
//! - [`args`]: splitting the ROS 2 command-line forms (`--ros-args -p name:=value
//!   -r from:=to --params-file FILE --log-level LEVEL`) from the node's own flags.
//! - [`params`]: ROS 2 parameter files (`node: ros__parameters: {...}`) merged with
//!   `-p` overrides and command-line flags, deserialised into a typed settings struct
//!   with errors that name the key.
//! - [`files`]: atomic saves of a node's model file, the leftovers of interrupted
//!   ones, `~/` in a configured path.
//! - [`text`]: [`escape`], untrusted strings made safe for one log line.
//! - [`param_table`]: the parameters of a running node as `ros2 param` sees
//!   them (pure): list/get/describe, and sets validated by the node, dynamic or
//!   read-only, never half-applied.
//! - [`services`]: the `rcl_interfaces` parameter services and
//!   `std_srvs/srv/Trigger` servers, with the service mapping of
//!   `rmw_cyclonedds_cpp`.
//! - [`surface`]: a node with its `/rosout`, parameter services and Trigger
//!   servers, served next to the node's own work.
//! - [`topics`]: publishers and subscriptions of typed messages, errors naming the
//!   topic, non-blocking reliable writers.
//! - [`logging`]: `tracing` to standard error and to `/rosout`, `--log-level`,
//!   the DDS stack kept quiet.
//! - [`discovery`]: `ROS_AUTOMATIC_DISCOVERY_RANGE`, `ROS_LOCALHOST_ONLY` and
//!   `ROS_STATIC_PEERS` combined as `rcl` and `rmw_cyclonedds_cpp` do, applied to
//!   the DDS participant.
//! - [`security`]: DDS Security as `rcl` switches it on (`ROS_SECURITY_ENABLE`,
//!   `_STRATEGY`, `_KEYSTORE`, `_ENCLAVE_OVERRIDE`, `--enclave`), and the DDS
//!   participant for it.
//! - [`shutdown_signal`], [`init_tracing`]: the rest of a node's start-up;
//!   [`domain_id_from_env`] is `msgs`'s, re-exported so that a node's start-up is
//!   in one place.

#![warn(missing_docs)]

pub mod args;
pub mod discovery;
pub mod files;
pub mod logging;
pub mod param_table;
pub mod params;
pub mod security;
pub mod services;
pub mod surface;
pub mod text;
pub mod topics;

pub use args::{split_args, ArgsError, RosArgs};
pub use msgs::context::{domain_id_from_env, parse_domain_id, DomainIdError};
pub use params::{ParamError, ParamSource, Parameters};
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

/// Takes `use_sim_time` out of `p` (every ROS 2 node accepts it, e.g. from a
/// launch file that sets it for all; the settings do not know it). The nodes run
/// on the system clock: `true` is accepted with a warning saying so, a value that
/// is not a bool is an error naming it.
pub fn take_use_sim_time(p: &mut Parameters) -> Result<(), ParamError> {
    match p.remove(param_table::USE_SIM_TIME) {
        None | Some(serde_yaml_ng::Value::Bool(false)) => Ok(()),
        Some(serde_yaml_ng::Value::Bool(true)) => {
            tracing::warn!(
                "use_sim_time is true, but this node runs on the system clock and does not \
                 follow /clock"
            );
            Ok(())
        }
        Some(other) => Err(ParamError::invalid(
            param_table::USE_SIM_TIME,
            format!(
                "{} is not a bool",
                serde_yaml_ng::to_string(&other).unwrap_or_default().trim()
            ),
        )),
    }
}

/// Ends a node in the order that leaves clean logs and tells peers at once: the
/// node first (the nodes run no ros2-client spinner: nothing else needs it); a
/// moment for the discovery update without the node to go out (`ros2 node list`
/// drops it then, not when the participant's lease runs out); then the runtime;
/// the context (the DDS participant) last. About 0.3 s in all.
pub fn shut_down(
    node: ros2_client::Node,
    runtime: tokio::runtime::Runtime,
    context: ros2_client::Context,
) {
    drop(node);
    std::thread::sleep(std::time::Duration::from_millis(200));
    // Blocking tasks still running (a remote's model preparation) are not waited
    // for beyond 100 ms.
    runtime.shutdown_timeout(std::time::Duration::from_millis(100));
    drop(context);
}

/// SIGINT (Ctrl-C) and SIGTERM, listened for from the moment this is made: their
/// default action (the process dies at once, exit status −2/−15) is replaced
/// then, and a signal that arrives while the node is still starting is kept
/// until [`ShutdownSignal::recv`] is first awaited, which then returns at once.
/// Make it early ([`install_shutdown_signal`]): a future that registered its
/// handlers only when first polled left the start-up, and the moment between
/// "running" and the loop's first turn, to the default action.
#[derive(Debug)]
pub struct ShutdownSignal {
    #[cfg(unix)]
    interrupt: tokio::signal::unix::Signal,
    #[cfg(unix)]
    terminate: tokio::signal::unix::Signal,
}

impl ShutdownSignal {
    /// Registers the handlers now. Must run inside a tokio runtime with its
    /// I/O driver (`Runtime::enter`).
    pub fn install() -> std::io::Result<ShutdownSignal> {
        #[cfg(unix)]
        {
            use tokio::signal::unix::{signal, SignalKind};
            Ok(ShutdownSignal {
                interrupt: signal(SignalKind::interrupt())?,
                terminate: signal(SignalKind::terminate())?,
            })
        }
        #[cfg(not(unix))]
        {
            Ok(ShutdownSignal {})
        }
    }

    /// Resolves at the first SIGINT or SIGTERM since [`ShutdownSignal::install`].
    pub async fn recv(&mut self) {
        #[cfg(unix)]
        {
            tokio::select! {
                _ = self.interrupt.recv() => {}
                _ = self.terminate.recv() => {}
            }
        }
        #[cfg(not(unix))]
        {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}

/// The process's handlers, installed early by [`install_shutdown_signal`] and
/// taken by [`shutdown_signal`].
static INSTALLED: std::sync::Mutex<Option<ShutdownSignal>> = std::sync::Mutex::new(None);

/// Installs the SIGINT/SIGTERM handlers now (inside `runtime`), for
/// [`shutdown_signal`] to use later: call it as soon as the runtime exists.
pub fn install_shutdown_signal(runtime: &tokio::runtime::Runtime) -> std::io::Result<()> {
    let _inside = runtime.enter();
    let signal = ShutdownSignal::install()?;
    *INSTALLED.lock().unwrap_or_else(|p| p.into_inner()) = Some(signal);
    Ok(())
}

/// Resolves when the process gets Ctrl-C (SIGINT) or SIGTERM: through the
/// handlers of [`install_shutdown_signal`] (a signal received since counts),
/// else through handlers registered at the first poll.
pub async fn shutdown_signal() {
    let installed = INSTALLED.lock().unwrap_or_else(|p| p.into_inner()).take();
    let mut signal = match installed {
        Some(s) => s,
        None => match ShutdownSignal::install() {
            Ok(s) => s,
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
                return;
            }
        },
    };
    signal.recv().await;
}

pub use logging::init_tracing;
