//! The operator's outputs on the wire and on disk: the model (published once its
//! save has finished, retried when the send window is full), the heartbeat with
//! the pairing's `frame_id`, and the teleoperation commands.

use std::path::PathBuf;

use anyhow::Result;
use hsmm::Model;
use markers::{MarkerSettings, ModelMarkers};
use msgs::{qos, Header, HsmmModel, JointState, MarkerArray, Time};
use operator_node::persist::{PublishGate, SaveDone, Saver};
use operator_node::settings::Topics;
use operator_node::{OperatorSession, Output};
use ros2_client::{Node, Publisher, WriteError};
use rosnode::topics::{non_blocking, publisher};
use tracing::{debug, error, warn};

/// A message whose payload did not decode (truncated, malformed) is refused:
/// counted, and logged with its topic (the 1st, 2nd, 4th, 8th, ... time).
pub fn refuse_undecodable(count: &mut u64, what: &str, topic: &str, e: impl std::fmt::Display) {
    *count += 1;
    if count.is_power_of_two() {
        warn!(topic, refused = *count, "{what} not decoded, refused: {e}");
    }
}

/// The outputs' side: publishers and the model file.
pub struct Link {
    model_pub: Publisher<HsmmModel>,
    heartbeat_pub: Publisher<Header>,
    teleop_pub: Publisher<JointState>,
    joints: Vec<String>,
    /// A model message that met a full send window; the newest replaces it.
    pending_model: Option<HsmmModel>,
    /// Heartbeats and teleop commands that met a full send window.
    dropped: u64,
    path: PathBuf,
    /// Writes the model file on its own thread.
    saver: Saver,
    /// Models to publish, each waiting for its save.
    gate: PublishGate<Box<Model>>,
    /// Model messages handed to DDS (fewer than the session's publications when
    /// a newer revision replaced one still waiting for its save or a send window).
    models_sent: u64,
    /// The operator session's id, in every heartbeat's `frame_id`
    /// ([`OperatorSession::heartbeat_frame`]).
    session_id: String,
    /// The model's markers, published with every model (`markers.enabled`).
    markers: Option<Markers>,
}

/// `/hsmm/markers`: its publisher, the builder and an array that met a full
/// send window (the newest replaces it).
pub struct Markers {
    publisher: Publisher<MarkerArray>,
    builder: ModelMarkers,
    pending: Option<MarkerArray>,
    /// The model cannot be drawn (not one arm's joints): said once.
    refused: bool,
}

impl Markers {
    /// Markers built by `builder`, published on `publisher`.
    pub fn new(publisher: Publisher<MarkerArray>, builder: ModelMarkers) -> Markers {
        Markers {
            publisher,
            builder,
            pending: None,
            refused: false,
        }
    }

    fn publish(&mut self, model: &Model, stamp: Time) {
        match self.builder.build(model, stamp) {
            Ok(array) => {
                self.pending = Some(array);
                self.retry();
            }
            Err(e) if !self.refused => {
                self.refused = true;
                warn!("no markers for this model: {e}");
            }
            Err(_) => {}
        }
    }

    fn retry(&mut self) {
        let Some(array) = self.pending.take() else {
            return;
        };
        match self.publisher.publish(array) {
            Ok(()) => {}
            Err(WriteError::WouldBlock { data }) => self.pending = Some(data),
            Err(e) => error!("cannot publish the markers: {e}"),
        }
    }
}

impl Link {
    /// Outputs on these publishers, saves through `saver` to `path`; the heartbeat
    /// names the operator session `session_id` (and the session's model id and
    /// revision, read at every beat: `~/reset` changes them).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        model_pub: Publisher<HsmmModel>,
        heartbeat_pub: Publisher<Header>,
        teleop_pub: Publisher<JointState>,
        joints: Vec<String>,
        path: PathBuf,
        saver: Saver,
        session_id: String,
    ) -> Link {
        Link {
            model_pub,
            heartbeat_pub,
            teleop_pub,
            joints,
            pending_model: None,
            dropped: 0,
            path,
            saver,
            gate: PublishGate::default(),
            models_sent: 0,
            session_id,
            markers: None,
        }
    }

    /// The outputs' publishers on `node` (`topics.markers` too when `markers` is
    /// set), saving through the saver to its path; the heartbeat names
    /// `session_id`.
    pub fn open(
        node: &mut Node,
        topics: &Topics,
        joints: Vec<String>,
        (path, saver): (PathBuf, Saver),
        session_id: String,
        markers: Option<MarkerSettings>,
    ) -> Result<Link> {
        let model_pub = publisher(node, &topics.model, non_blocking(qos::latched()))?;
        let heartbeat_pub = publisher(node, &topics.heartbeat, non_blocking(qos::ros_default()))?;
        let teleop_pub = publisher(node, &topics.teleop_command, non_blocking(qos::sensor()))?;
        let link = Link::new(
            model_pub,
            heartbeat_pub,
            teleop_pub,
            joints,
            path,
            saver,
            session_id,
        );
        Ok(match markers {
            Some(settings) => {
                let markers_pub = publisher(node, &topics.markers, non_blocking(qos::latched()))?;
                link.with_markers(Markers::new(markers_pub, ModelMarkers::new(settings)))
            }
            None => link,
        })
    }

    /// Also publishes the markers of every model.
    pub fn with_markers(mut self, markers: Markers) -> Link {
        self.markers = Some(markers);
        self
    }

    /// A model message waits for a send window (retry it soon).
    pub fn has_pending_model(&self) -> bool {
        self.pending_model.is_some() || self.markers.as_ref().is_some_and(|m| m.pending.is_some())
    }

    /// A save is still running.
    pub fn saving(&self) -> bool {
        self.gate.saving()
    }

    /// Model messages handed to DDS so far.
    pub fn models_sent(&self) -> u64 {
        self.models_sent
    }

    pub fn handle(&mut self, out: Output, session: &OperatorSession) {
        match out {
            Output::SaveModel(model) => {
                let ticket = self.saver.request(model);
                self.gate.save_requested(ticket);
            }
            Output::PublishModel(model) => {
                self.gate.publish(model);
                self.release_model();
            }
            Output::Heartbeat => {
                let beat = Header {
                    stamp: Time::now(),
                    // Read from the session at every beat: `~/reset` changes the
                    // model id (issue 20).
                    frame_id: session.heartbeat_frame(&self.session_id),
                };
                let r = self.heartbeat_pub.publish(beat);
                self.lossy(r);
            }
            Output::TeleopCommand(cmd) => {
                let stamp = if cmd.stamp == Time::ZERO {
                    Time::now()
                } else {
                    cmd.stamp
                };
                let msg = JointState {
                    header: Header {
                        stamp,
                        frame_id: String::new(),
                    },
                    name: self.joints.clone(),
                    position: cmd.positions,
                    velocity: cmd.velocities,
                    effort: Vec::new(),
                };
                let r = self.teleop_pub.publish(msg);
                self.lossy(r);
            }
        }
    }

    /// A save finished: log it, tell the session if it failed, publish what waited.
    pub fn saved(&mut self, session: &mut OperatorSession, done: SaveDone, now: u64) {
        self.gate.save_done(done.ticket);
        match done.result {
            Ok(took) => debug!(
                file = %self.path.display(),
                revision = done.revision,
                ms = took.as_secs_f64() * 1e3,
                "model saved"
            ),
            Err(e) => {
                // Not published (issue 20), and said once a minute.
                self.gate.save_failed(done.ticket);
                if let Some(line) = session.handle_save_failed(now, &e.to_string()) {
                    error!(file = %self.path.display(), revision = done.revision, "{line}");
                }
            }
        }
        self.release_model();
    }

    /// Publishes the model whose save has finished, if one waits.
    fn release_model(&mut self) {
        if let Some(model) = self.gate.release() {
            let msg = msgs::model_to_message(&model, Time::now());
            debug!(
                revision = msg.revision,
                states = model.state_count(),
                "publishing the model"
            );
            if let Some(markers) = self.markers.as_mut() {
                markers.publish(&model, msg.stamp);
            }
            self.pending_model = Some(msg);
            self.retry_model();
        }
    }

    pub fn retry_model(&mut self) {
        if let Some(markers) = self.markers.as_mut() {
            markers.retry();
        }
        let Some(msg) = self.pending_model.take() else {
            return;
        };
        match self.model_pub.publish(msg) {
            Ok(()) => self.models_sent += 1,
            Err(WriteError::WouldBlock { data }) => self.pending_model = Some(data),
            Err(e) => error!("cannot publish the model: {e}"),
        }
    }

    fn lossy<M>(&mut self, result: std::result::Result<(), WriteError<M>>) {
        match result {
            Ok(()) => {}
            Err(WriteError::WouldBlock { .. }) => {
                self.dropped += 1;
                if self.dropped.is_power_of_two() {
                    warn!(
                        dropped = self.dropped,
                        "a reader is too slow: heartbeats or commands dropped"
                    );
                }
            }
            Err(e) => warn!("publish failed: {e}"),
        }
    }
}
