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
//!
//! **Replies are sent three times** (at once, after 0.3 s and after 1.5 s).
//! Discovery is not symmetric: a new client (every `ros2 param` / `ros2 service
//! call` is one) may have matched our endpoints and sent its request before our
//! reply writer has matched its reply reader; a reply written then reaches nobody
//! and the client waits forever (seen about 1 call in 10 in the real-ROS 2 tier).
//! `rmw_cyclonedds_cpp` servers wait for the client's reader before replying;
//! ros2-client does not let us see the reply writer's matches, so we repeat the
//! reply instead. A client takes the first copy and drops the others: they carry
//! the request's sequence number, no longer pending.

use std::cell::RefCell;
use std::pin::pin;
use std::time::Duration;

use tokio::time::Instant;

use futures::stream::{FusedStream, StreamExt};
use ros2_client::rcl_interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParameterTypesRequest,
    GetParameterTypesResponse, GetParametersRequest, GetParametersResponse, ListParametersRequest,
    ListParametersResponse, SetParametersAtomicallyResponse, SetParametersRequest,
    SetParametersResponse,
};
use ros2_client::service::Server;
use ros2_client::{
    qos::QosProfile, Message, Name, Node, RmwRequestId, ServiceMapping, ServiceTypeName,
};
use serde::{Deserialize, Serialize};
use thiserror::Error;
use tokio::sync::mpsc;
use tracing::{debug, info, warn};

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
    for part in ["Request", "Response"] {
        crate::topics::warn_without_type_hash(&format!("{package}/srv/{service_type}_{part}"));
    }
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

/// Each reply is sent again after these delays (module docs).
const RESEND_AFTER: [Duration; 2] = [Duration::from_millis(300), Duration::from_millis(1500)];

/// A reply to send again.
struct Pending<T> {
    first: Instant,
    /// Copies sent after the first.
    resent: usize,
    id: RmwRequestId,
    response: T,
}

/// One server and its replies to repeat.
struct Replier<'s, Req: Message, Resp: Message> {
    server: &'s Server<Req, Resp>,
    pending: RefCell<Vec<Pending<Resp>>>,
}

impl<'s, Req, Resp> Replier<'s, Req, Resp>
where
    Req: Message + Clone + 'static,
    Resp: Message + Clone + 'static,
{
    fn new(server: &'s Server<Req, Resp>) -> Self {
        Self {
            server,
            pending: RefCell::new(Vec::new()),
        }
    }

    fn reply(&self, id: RmwRequestId, response: Resp) {
        reply(self.server, id, response.clone());
        self.pending.borrow_mut().push(Pending {
            first: Instant::now(),
            resent: 0,
            id,
            response,
        });
    }

    fn next_due(&self) -> Option<Instant> {
        self.pending
            .borrow()
            .iter()
            .map(|p| p.first + RESEND_AFTER[p.resent])
            .min()
    }

    fn resend_due(&self, now: Instant) {
        self.pending.borrow_mut().retain_mut(|p| {
            if p.first + RESEND_AFTER[p.resent] <= now {
                reply(self.server, p.id, p.response.clone());
                p.resent += 1;
            }
            p.resent < RESEND_AFTER.len()
        });
    }
}

/// What a set changed: the changes, and all parameters after them (what the node
/// re-reads its settings from).
#[derive(Debug, Clone)]
pub struct Applied {
    /// The parameters changed, in order.
    pub changes: Vec<Change>,
    /// All parameters after the changes.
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
        let all = table.list(&[], 0).names;
        let dynamic: Vec<&String> = all.iter().filter(|n| table.is_dynamic(n)).collect();
        debug!(
            declared = all.len(),
            ?dynamic,
            "parameter services of {}",
            node_private(node, "")
        );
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
        // Streams and repliers borrow the servers; the table and the validator are
        // used between.
        let list_r = Replier::new(&self.list);
        let get_r = Replier::new(&self.get);
        let types_r = Replier::new(&self.types);
        let describe_r = Replier::new(&self.describe);
        let set_r = Replier::new(&self.set);
        let atomic_r = Replier::new(&self.set_atomically);
        let mut list = pin!(self.list.receive_request_stream());
        let mut get = pin!(self.get.receive_request_stream());
        let mut types = pin!(self.types.receive_request_stream());
        let mut describe = pin!(self.describe.receive_request_stream());
        let mut set = pin!(self.set.receive_request_stream());
        let mut atomic = pin!(self.set_atomically.receive_request_stream());
        loop {
            let due = [
                list_r.next_due(),
                get_r.next_due(),
                types_r.next_due(),
                describe_r.next_due(),
                set_r.next_due(),
                atomic_r.next_due(),
            ]
            .into_iter()
            .flatten()
            .min();
            let resend = async {
                match due {
                    Some(t) => tokio::time::sleep_until(t).await,
                    None => std::future::pending().await,
                }
            };
            tokio::select! {
                Some(r) = list.next() => if let Some((id, req)) = ok(r) {
                    let result = self.table.list(&req.prefixes, req.depth);
                    list_r.reply(id, ListParametersResponse { result });
                },
                Some(r) = get.next() => if let Some((id, req)) = ok(r) {
                    let values = self.table.get(&req.names);
                    get_r.reply(id, GetParametersResponse { values });
                },
                Some(r) = types.next() => if let Some((id, req)) = ok(r) {
                    let values = self.table.types(&req.names);
                    types_r.reply(id, GetParameterTypesResponse { values });
                },
                Some(r) = describe.next() => if let Some((id, req)) = ok(r) {
                    let values = self.table.describe(&req.names);
                    describe_r.reply(id, DescribeParametersResponse { values });
                },
                Some(r) = set.next() => if let Some((id, req)) = ok(r) {
                    let mut applied = Vec::new();
                    let results = self.table.set_each(&req.parameter, &mut *self.validate, &mut applied);
                    log_results(&req, &results);
                    notify(&self.changes, &self.table, applied);
                    set_r.reply(id, SetParametersResponse { results });
                },
                Some(r) = atomic.next() => if let Some((id, req)) = ok(r) {
                    let mut applied = Vec::new();
                    let result = self.table.set_atomically(&req.parameter, &mut *self.validate, &mut applied);
                    log_results(&req, std::slice::from_ref(&result));
                    notify(&self.changes, &self.table, applied);
                    atomic_r.reply(id, SetParametersAtomicallyResponse { result });
                },
                _ = resend => {
                    let now = Instant::now();
                    list_r.resend_due(now);
                    get_r.resend_due(now);
                    types_r.resend_due(now);
                    describe_r.resend_due(now);
                    set_r.resend_due(now);
                    atomic_r.resend_due(now);
                },
                else => break,
            }
        }
    }
}

fn notify(tx: &mpsc::UnboundedSender<Applied>, table: &ParamTable, changes: Vec<Change>) {
    if !changes.is_empty() {
        let _ = tx.send(Applied {
            changes,
            parameters: table.parameters(),
        });
    }
}

/// One log line for one set call (`ros2 param set` is one call, `ros2 param
/// load` another, with every parameter of the file): which parameters were set
/// (info) or, when any was refused, which and why (warn). `results` has one
/// entry per parameter (`set_parameters`) or one for all (`..._atomically`).
fn log_results(
    req: &SetParametersRequest,
    results: &[ros2_client::parameters::raw::SetParametersResult],
) {
    let names: Vec<&str> = req.parameter.iter().map(|p| p.name.as_str()).collect();
    if let Some(line) = set_call_line(&names, results) {
        match line {
            SetLine::Set(text) => info!("{text}"),
            // About the user's input: they asked for it.
            SetLine::Refused(text) => warn!("{text}"),
        }
    }
}

/// The line of [`log_results`].
#[derive(Debug, PartialEq)]
enum SetLine {
    Set(String),
    Refused(String),
}

/// Names listed in a line, at most; the rest counted.
const NAMES_IN_LINE: usize = 8;

fn name_list(names: &[&str]) -> String {
    let mut text = names
        .iter()
        .take(NAMES_IN_LINE)
        .copied()
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > NAMES_IN_LINE {
        text.push_str(&format!(" and {} more", names.len() - NAMES_IN_LINE));
    }
    text
}

fn set_call_line(
    names: &[&str],
    results: &[ros2_client::parameters::raw::SetParametersResult],
) -> Option<SetLine> {
    if names.is_empty() {
        return None;
    }
    if results.len() == 1 && names.len() > 1 {
        // set_parameters_atomically: all or none.
        let r = &results[0];
        let n = names.len();
        return Some(if r.successful {
            SetLine::Set(format!(
                "{n} parameters set atomically: {}",
                name_list(names)
            ))
        } else {
            SetLine::Refused(format!(
                "{n} parameters refused atomically ({}): {}",
                name_list(names),
                r.reason
            ))
        });
    }
    let set: Vec<&str> = names
        .iter()
        .zip(results)
        .filter(|(_, r)| r.successful)
        .map(|(n, _)| *n)
        .collect();
    let set_text = match set.len() {
        0 => String::new(),
        1 => format!("parameter set: {}", set[0]),
        n => format!("{n} parameters set: {}", name_list(&set)),
    };
    // Refusals grouped by reason (the parameter's own name in it as `<name>`):
    // a file of read-only parameters gives one reason, not one per parameter.
    let mut groups: Vec<(String, Vec<&str>)> = Vec::new();
    let mut refused = 0;
    for (n, r) in names.iter().zip(results).filter(|(_, r)| !r.successful) {
        refused += 1;
        let reason = r.reason.replace(n, "<name>");
        match groups.iter_mut().find(|(g, _)| *g == reason) {
            Some((_, members)) => members.push(n),
            None => groups.push((reason, vec![n])),
        }
    }
    if refused == 0 {
        return Some(SetLine::Set(set_text));
    }
    let shown: Vec<String> = groups
        .iter()
        .take(NAMES_IN_LINE)
        .map(|(reason, members)| format!("{} ({reason})", name_list(members)))
        .collect();
    let mut text = format!(
        "{refused} parameter change{} refused: {}",
        if refused == 1 { "" } else { "s" },
        shown.join("; ")
    );
    if groups.len() > NAMES_IN_LINE {
        text.push_str(&format!(
            "; and {} other reasons",
            groups.len() - NAMES_IN_LINE
        ));
    }
    if !set_text.is_empty() {
        text = format!("{text}; {set_text}");
    }
    Some(SetLine::Refused(text))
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
    /// Whether the call did what it was asked.
    pub success: bool,
    /// One line saying what was done, or why not.
    pub message: String,
}
impl Message for TriggerResponse {}

/// A call of one of the [`Triggers`]: its index in the names given, and the id to
/// answer with.
#[derive(Debug)]
pub struct TriggerCall {
    /// Index of the service in the names given to [`Triggers`].
    pub index: usize,
    id: RmwRequestId,
}

/// `std_srvs/srv/Trigger` services `~/<name>` of a node, answered by the node's
/// loop; [`resend`](Self::resend) must run beside it (module docs).
pub struct Triggers {
    names: Vec<String>,
    servers: Vec<Server<TriggerRequest, TriggerResponse>>,
    pending: RefCell<Vec<(usize, Pending<TriggerResponse>)>>,
    answered: tokio::sync::Notify,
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
            pending: RefCell::new(Vec::new()),
            answered: tokio::sync::Notify::new(),
        })
    }

    /// The name of call `call`'s service.
    pub fn name(&self, call: &TriggerCall) -> &str {
        &self.names[call.index]
    }

    /// Every call to any of the services, in arrival order per service.
    pub fn calls(&self) -> impl FusedStream<Item = TriggerCall> + '_ {
        futures::stream::select_all(self.servers.iter().enumerate().map(|(index, s)| {
            s.receive_request_stream()
                .filter_map(move |r| async move { ok(r).map(|(id, _)| TriggerCall { index, id }) })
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
        let response = TriggerResponse { success, message };
        reply(&self.servers[call.index], call.id, response.clone());
        self.pending.borrow_mut().push((
            call.index,
            Pending {
                first: Instant::now(),
                resent: 0,
                id: call.id,
                response,
            },
        ));
        self.answered.notify_one();
    }

    /// Sends the answers again when due; never returns.
    pub async fn resend(&self) {
        loop {
            let due = self
                .pending
                .borrow()
                .iter()
                .map(|(_, p)| p.first + RESEND_AFTER[p.resent])
                .min();
            match due {
                Some(t) => tokio::select! {
                    _ = tokio::time::sleep_until(t) => {}
                    _ = self.answered.notified() => continue,
                },
                None => {
                    self.answered.notified().await;
                    continue;
                }
            }
            let now = Instant::now();
            self.pending.borrow_mut().retain_mut(|(i, p)| {
                if p.first + RESEND_AFTER[p.resent] <= now {
                    reply(&self.servers[*i], p.id, p.response.clone());
                    p.resent += 1;
                }
                p.resent < RESEND_AFTER.len()
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ros2_client::parameters::raw::SetParametersResult;

    fn ok() -> SetParametersResult {
        SetParametersResult {
            successful: true,
            reason: String::new(),
        }
    }

    fn no(why: &str) -> SetParametersResult {
        SetParametersResult {
            successful: false,
            reason: why.to_string(),
        }
    }

    #[test]
    fn one_line_per_set_call() {
        // A `ros2 param load` of 38 parameters: one line, 8 names and a count.
        let names: Vec<String> = (0..38).map(|i| format!("p{i}")).collect();
        let refs: Vec<&str> = names.iter().map(String::as_str).collect();
        let results = vec![ok(); 38];
        let Some(SetLine::Set(line)) = set_call_line(&refs, &results) else {
            panic!("not a set line");
        };
        assert_eq!(
            line,
            "38 parameters set: p0, p1, p2, p3, p4, p5, p6, p7 and 30 more"
        );
        assert!(line.len() < 120, "{line}");
        assert_eq!(
            set_call_line(&["lambda"], &[ok()]),
            Some(SetLine::Set("parameter set: lambda".into()))
        );
        // Refusals: which and why, in the same line as what was set.
        assert_eq!(
            set_call_line(&["a", "lambda", "b"], &[ok(), no("read-only"), ok()]),
            Some(SetLine::Refused(
                "1 parameter change refused: lambda (read-only); 2 parameters set: a, b".into()
            ))
        );
        // The same reason once for all it refused, other reasons apart.
        let ro = |n: &str| no(&format!("parameter {n} is read-only: restart"));
        assert_eq!(
            set_call_line(
                &["seed", "x", "fresh", "rate"],
                &[ro("seed"), ok(), ro("fresh"), no("rate: -1 is negative")]
            ),
            Some(SetLine::Refused(
                "3 parameter changes refused: seed, fresh (parameter <name> is read-only: \
                 restart); rate (<name>: -1 is negative); parameter set: x"
                    .into()
            ))
        );
        // Atomically: one result for all.
        assert_eq!(
            set_call_line(&["a", "b"], &[no("b: not a number")]),
            Some(SetLine::Refused(
                "2 parameters refused atomically (a, b): b: not a number".into()
            ))
        );
        assert_eq!(set_call_line(&[], &[]), None);
    }
}
