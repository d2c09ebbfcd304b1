//! The ROS 2 surface both nodes show besides their topics: the node itself
//! (ros2-client's own `/rosout` and parameter services off), our `/rosout`
//! writer, the `rcl_interfaces` parameter services and the `std_srvs/Trigger`
//! servers; and serving them next to the node's own work until that work ends.
//!
//! ```ignore
//! let (mut node, surface, param_changes, triggers) =
//!     rosnode::surface::open(&context, &namespace, name, table, validate, TRIGGERS)?;
//! let result = runtime.block_on(async {
//!     // No ros2-client spinner: nothing here needs one.
//!     surface.serve(&triggers, work(&mut node, param_changes, &triggers)).await
//! });
//! drop(triggers); // the servers before the node (rosnode::shut_down)
//! ```

use ros2_client::{Context, Node, NodeName, NodeOptions};
use thiserror::Error;
use tokio::sync::mpsc;

use crate::logging::{logger_name, Rosout};
use crate::param_table::{ParamTable, Validator};
use crate::services::{Applied, ParamService, ServiceError, Triggers};
use crate::topics::TopicError;

/// Opening the surface failed; the message names the part.
#[derive(Debug, Error)]
pub enum SurfaceError {
    /// The node name or namespace is not a valid ROS 2 name.
    #[error("node name {namespace}/{name}: {reason}")]
    Name {
        /// The namespace.
        namespace: String,
        /// The node name.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// The node could not be created.
    #[error("cannot create the node: {0}")]
    Node(String),
    /// The `/rosout` writer could not be created.
    #[error("/rosout: {0}")]
    Rosout(#[from] TopicError),
    /// A service could not be created.
    #[error(transparent)]
    Service(#[from] ServiceError),
}

/// What is served next to the node's work (see [`open`]).
pub struct Surface<'v> {
    rosout: Option<Rosout>,
    params: ParamService<'v>,
}

/// Creates the node `name` in `namespace` on `context` with its `/rosout`
/// writer, the parameter services answering from `table` (every candidate
/// change judged by `validate`) and one Trigger server per name of `triggers`.
/// Parameter changes that were applied arrive on the receiver; the Trigger
/// servers are the node's work's to take calls from.
///
/// The parameter services are ours (`rosnode::services`): ros2-client's speak a
/// service mapping `rmw_cyclonedds_cpp` does not.
pub fn open<'v>(
    context: &Context,
    namespace: &str,
    name: &str,
    table: ParamTable,
    validate: Box<Validator<'v>>,
    triggers: &[&str],
) -> Result<
    (
        Node,
        Surface<'v>,
        mpsc::UnboundedReceiver<Applied>,
        Triggers,
    ),
    SurfaceError,
> {
    let node_name = NodeName::new(namespace, name).map_err(|e| SurfaceError::Name {
        namespace: namespace.to_string(),
        name: name.to_string(),
        reason: e.to_string(),
    })?;
    let mut node = context
        .new_node(
            node_name,
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .map_err(|e| SurfaceError::Node(e.to_string()))?;
    let rosout = Rosout::new(&mut node, &logger_name(namespace, name))?;
    let (params, changes) = ParamService::new(&mut node, table, validate)?;
    let triggers = Triggers::new(&mut node, triggers)?;
    Ok((node, Surface { rosout, params }, changes, triggers))
}

/// Creates a hidden helper node `_<name>` in `namespace` on `context`: no
/// `/rosout`, no parameter services, only what ros2-client makes for every node
/// (`/parameter_events`) and the endpoints its owner adds. Hidden (the leading
/// `_`, the ROS 2 convention): `ros2 node list` and `ros2 param list` skip it
/// unless asked for hidden nodes (`-a` / `--include-hidden-nodes`), so nothing
/// waits for services it does not offer. For a second participant that exists
/// only to receive on an event loop of its own; each endpoint fewer is one
/// discovery announcement fewer to every peer, over a thin link too.
pub fn open_hidden(context: &Context, namespace: &str, name: &str) -> Result<Node, SurfaceError> {
    let hidden = format!("_{name}");
    let node_name = NodeName::new(namespace, &hidden).map_err(|e| SurfaceError::Name {
        namespace: namespace.to_string(),
        name: hidden.clone(),
        reason: e.to_string(),
    })?;
    context
        .new_node(
            node_name,
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .map_err(|e| SurfaceError::Node(e.to_string()))
}

impl<'v> Surface<'v> {
    /// Runs `work` (the node's own loop) while answering parameter requests,
    /// resending the replies of `triggers` and writing `/rosout`; returns what
    /// `work` returns. Call it inside the runtime.
    pub async fn serve<E>(
        self,
        triggers: &Triggers,
        work: impl std::future::Future<Output = Result<(), E>>,
    ) -> Result<(), E> {
        let rosout = async {
            match self.rosout {
                Some(r) => r.run().await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            r = work => r,
            _ = self.params.run() => Ok(()),
            _ = triggers.resend() => Ok(()),
            _ = rosout => Ok(()),
        }
    }
}
