//! ROS 2 services as `rmw_cyclonedds_cpp` speaks them: the six `rcl_interfaces`
//! parameter services of a node ([`ParamService`], answering from a
//! [`ParamTable`]) and `std_srvs/srv/Trigger` servers ([`Triggers`]) for what users
//! ask a running node to do.
//!
//! ros2-client's own parameter services use the "Enhanced" service mapping, which
//! `rmw_cyclonedds_cpp` (the RMW of rclpy here) does not answer to
//! (`shared/notes/ros2-wire.md`): start nodes with
//! `NodeOptions::start_parameter_services(false)` and serve these instead, with
//! [`ServiceMapping::Cyclone`]. QoS: `rmw_qos_profile_services_default` (reliable,
//! volatile, keep last 10).

use std::pin::pin;

use futures::stream::{FusedStream, Stream, StreamExt};
use ros2_client::rcl_interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParameterTypesRequest,
    GetParameterTypesResponse, GetParametersRequest, GetParametersResponse,
    ListParametersRequest, ListParametersResponse, SetParametersAtomicallyResponse,
    SetParametersRequest, SetParametersResponse,
};
use ros2_client::service::Server;
use ros2_client::{
    qos::QosProfile, Message, Name, Node, RmwRequestId, ServiceMapping, ServiceTypeName,
};
use serde::{Deserialize, Serialize};
use thiserror::Error;
use tokio::sync::mpsc;
use tracing::{info, warn};

use crate::param_table::{Change, ParamTable, Validator};
use crate::params::Parameters;

/// A service that could not be made.
#[derive(Debug, Error)]
#[error("service {service}: {reason}")]
pub struct ServiceError {
    service: String,
    reason: String,
}

/// `rmw_qos_profile_services_default`: reliable, volatile, keep last 10.
fn service_qos() -> QosProfile {
    msgs::qos::ros_default()
}

fn server<Req, Resp>(
    node: &mut Node,
    name: &str,
    package: &str,
    service_type: &str,
) -> Result<Server<Req, Resp>, ServiceError>
where
    Req: Message + Clone + 'static,
    Resp: Message + 'static,
{
    let full = node_private(node, name);
    let err = |reason: String| ServiceError {
        service: full.clone(),
        reason,
    };
    let parsed = Name::parse(&full).map_err(|e| err(format!("{e:?}")))?;
    node.create_server(
        ServiceMapping::Cyclone,
        &parsed,
        &ServiceTypeName::new(package, service_type),
        service_qos(),
        service_qos(),
    )
    .map_err(|e| err(e.to_string()))
}

/// `~/name`: the node's fully qualified name, then `name`.
pub fn node_private(node: &Node, name: &str) -> String {
    let fqn = node.fully_qualified_name();
    format!("{}/{name}", fqn.trim_end_matches('/'))
}

/// What a set changed: the changes, and all parameters after them (what the node
/// re-reads its settings from).
#[derive(Debug, Clone)]
pub struct Applied {
    pub changes: Vec<Change>,
    pub parameters: Parameters,
}

/// The six parameter services of one node.
pub struct ParamService<'v> {
    table: ParamTable,
    validate: Box<Validator<'v>>,
    changes: mpsc::UnboundedSender<Applied>,
    list: Server<ListParametersRequest, ListParametersResponse>,
    get: Server<GetParametersRequest, GetParametersResponse>,
    types: Server<GetParameterTypesRequest, GetParameterTypesResponse>,
    describe: Server<DescribeParametersRequest, DescribeParametersResponse>,
    set: Server<SetParametersRequest, SetParametersResponse>,
    set_atomically: Server<SetParametersRequest, SetParametersAtomicallyResponse>,
}

impl<'v> ParamService<'v> {
    /// Creates the services of `node` answering from `table`; `validate` judges
    /// every candidate change. Applied changes arrive on the receiver.
    pub fn new(
        node: &mut Node,
        table: ParamTable,
        validate: Box<Validator<'v>>,
    ) -> Result<(Self, mpsc::UnboundedReceiver<Applied>), ServiceError> {
        let (tx, rx) = mpsc::unbounded_channel();
        let rcl = "rcl_interfaces";
        Ok((
            Self {
                list: server(node, "list_parameters", rcl, "ListParameters")?,
                get: server(node, "get_parameters", rcl, "GetParameters")?,
                types: server(node, "get_parameter_types", rcl, "GetParameterTypes")?,
                describe: server(node, "describe_parameters", rcl, "DescribeParameters")?,
                set: server(node, "set_parameters", rcl, "SetParameters")?,
                set_atomically: server(
                    node,
                    "set_parameters_atomically",
                    rcl,
                    "SetParametersAtomically",
                )?,
                table,
                validate,
                changes: tx,
            },
            rx,
        ))
    }

    /// Answers requests until the future is dropped.
    pub async fn run(mut self) {
        // Streams borrow the servers; the table and the validator are used between.
        let servers = Servers {
            list: &self.list,
            get: &self.get,
            types: &self.types,
            describe: &self.describe,
            set: &self.set,
            set_atomically: &self.set_atomically,
        };
        let mut list = pin!(servers.list.receive_request_stream());
        let mut get = pin!(servers.get.receive_request_stream());
        let mut types = pin!(servers.types.receive_request_stream());
        let mut describe = pin!(servers.describe.receive_request_stream());
        let mut set = pin!(servers.set.receive_request_stream());
        let mut atomic = pin!(servers.set_atomically.receive_request_stream());
        loop {
            tokio::select! {
                Some(r) = list.next() => if let Some((id, req)) = ok(r) {
                    let result = self.table.list(&req.prefixes, req.depth);
                    reply(servers.list, id, ListParametersResponse { result });
                },
                Some(r) = get.next() => if let Some((id, req)) = ok(r) {
                    let values = self.table.get(&req.names);
                    reply(servers.get, id, GetParametersResponse { values });
                },
                Some(r) = types.next() => if let Some((id, req)) = ok(r) {
                    let values = self.table.types(&req.names);
                    reply(servers.types, id, GetParameterTypesResponse { values });
                },
                Some(r) = describe.next() => if let Some((id, req)) = ok(r) {
                    let values = self.table.describe(&req.names);
                    reply(servers.describe, id, DescribeParametersResponse { values });
                },
                Some(r) = set.next() => if let Some((id, req)) = ok(r) {
                    let mut applied = Vec::new();
                    let results = self.table.set_each(&req.parameter, &mut *self.validate, &mut applied);
                    log_results(&req, results.iter());
                    self.notify(applied);
                    reply(servers.set, id, SetParametersResponse { results });
                },
                Some(r) = atomic.next() => if let Some((id, req)) = ok(r) {
                    let mut applied = Vec::new();
                    let result = self.table.set_atomically(&req.parameter, &mut *self.validate, &mut applied);
                    log_results(&req, std::iter::once(&result));
                    self.notify(applied);
                    reply(servers.set_atomically, id, SetParametersAtomicallyResponse { result });
                },
                else => break,
            }
        }
    }

    fn notify(&self, changes: Vec<Change>) {
        if !changes.is_empty() {
            let _ = self.changes.send(Applied {
                changes,
                parameters: self.table.parameters(),
            });
        }
    }
}

struct Servers<'a> {
    list: &'a Server<ListParametersRequest, ListParametersResponse>,
    get: &'a Server<GetParametersRequest, GetParametersResponse>,
    types: &'a Server<GetParameterTypesRequest, GetParameterTypesResponse>,
    describe: &'a Server<DescribeParametersRequest, DescribeParametersResponse>,
    set: &'a Server<SetParametersRequest, SetParametersResponse>,
    set_atomically: &'a Server<SetParametersRequest, SetParametersAtomicallyResponse>,
}

fn log_results<'a>(
    req: &SetParametersRequest,
    results: impl Iterator<Item = &'a ros2_client::parameters::raw::SetParametersResult>,
) {
    let names: Vec<&str> = req.parameter.iter().map(|p| p.name.as_str()).collect();
    for r in results {
        if r.successful {
            info!(parameters = ?names, "parameters set");
        } else {
            // About the user's input: they asked for it.
            warn!(parameters = ?names, "parameter change refused: {}", r.reason);
        }
    }
}

fn ok<T>(r: ros2_client::ReadResult<(RmwRequestId, T)>) -> Option<(RmwRequestId, T)> {
    match r {
        Ok(x) => Some(x),
        Err(e) => {
            warn!("a service request could not be read: {e}");
            None
        }
    }
}

fn reply<Req: Message + Clone + 'static, Resp: Message + 'static>(
    server: &Server<Req, Resp>,
    id: RmwRequestId,
    response: Resp,
) {
    if let Err(e) = server.send_response(id, response) {
        warn!("a service response could not be sent: {e}");
    }
}

/// `std_srvs/srv/Trigger` request (an empty message: rosidl gives it one byte).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct TriggerRequest {
    structure_needs_at_least_one_member: u8,
}
impl Message for TriggerRequest {}

/// `std_srvs/srv/Trigger` response.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct TriggerResponse {
    pub success: bool,
    pub message: String,
}
impl Message for TriggerResponse {}

/// A call of one of the [`Triggers`]: its index in the names given, and the id to
/// answer with.
#[derive(Debug)]
pub struct TriggerCall {
    pub index: usize,
    id: RmwRequestId,
}

/// `std_srvs/srv/Trigger` services `~/<name>` of a node, answered by the node's loop.
pub struct Triggers {
    names: Vec<String>,
    servers: Vec<Server<TriggerRequest, TriggerResponse>>,
}

impl Triggers {
    /// `~/<name>` for each of `names`.
    pub fn new(node: &mut Node, names: &[&str]) -> Result<Self, ServiceError> {
        let servers = names
            .iter()
            .map(|n| server(node, n, "std_srvs", "Trigger"))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            names: names.iter().map(|n| n.to_string()).collect(),
            servers,
        })
    }

    /// The name of call `call`'s service.
    pub fn name(&self, call: &TriggerCall) -> &str {
        &self.names[call.index]
    }

    /// Every call to any of the services, in arrival order per service.
    pub fn calls(&self) -> impl Stream<Item = TriggerCall> + FusedStream + '_ {
        futures::stream::select_all(self.servers.iter().enumerate().map(|(index, s)| {
            s.receive_request_stream()
                .filter_map(move |r| async move {
                    ok(r).map(|(id, _)| TriggerCall { index, id })
                })
                .boxed_local()
        }))
    }

    /// Answers `call`: `success` and a one-line `message`.
    pub fn answer(&self, call: TriggerCall, success: bool, message: impl Into<String>) {
        let message = message.into();
        if success {
            info!(service = %self.names[call.index], "{message}");
        } else {
            warn!(service = %self.names[call.index], "refused: {message}");
        }
        reply(
            &self.servers[call.index],
            call.id,
            TriggerResponse { success, message },
        );
    }
}
