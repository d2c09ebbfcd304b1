//! Publishers and subscriptions of typed ROS 2 messages, with errors that name the
//! topic. ros2-client needs a topic object first; both nodes want the same three
//! steps and the same non-blocking writers.

use msgs::RosMessage;
use ros2_client::qos::{QosProfile, WhenFull};
use ros2_client::{Name, Node, Publisher, Subscription};
use thiserror::Error;

/// A topic, publisher or subscription that could not be made.
#[derive(Debug, Error)]
#[error("{what} {topic}: {reason}")]
pub struct TopicError {
    what: &'static str,
    topic: String,
    reason: String,
}

/// Reliable writers that never block the caller's loop: a full send window is an
/// error (`WouldBlock`) at once, not a 100 ms wait.
pub fn non_blocking(profile: QosProfile) -> QosProfile {
    profile.reliability_reliable(WhenFull::Fail)
}

fn topic<M: RosMessage>(
    node: &mut Node,
    name: &str,
    profile: &QosProfile,
) -> Result<ros2_client::dds::rustdds::Topic, TopicError> {
    let err = |what, reason: String| TopicError {
        what,
        topic: name.to_string(),
        reason,
    };
    let parsed = Name::parse(name).map_err(|e| err("topic name", format!("{e:?}")))?;
    warn_without_type_hash(&M::ros_name());
    node.create_topic(&parsed, M::type_name(), profile)
        .map_err(|e| err("topic", e.to_string()))
}

/// A publisher of `M` on `name` with `profile`.
pub fn publisher<M: RosMessage + serde::Serialize>(
    node: &mut Node,
    name: &str,
    profile: QosProfile,
) -> Result<Publisher<M>, TopicError> {
    let t = topic::<M>(node, name, &profile)?;
    node.create_publisher::<M>(&t, Some(profile))
        .map_err(|e| TopicError {
            what: "publisher of",
            topic: name.to_string(),
            reason: e.to_string(),
        })
}

/// A subscription to `M` on `name` with `profile`.
pub fn subscription<M: RosMessage + serde::de::DeserializeOwned + 'static>(
    node: &mut Node,
    name: &str,
    profile: QosProfile,
) -> Result<Subscription<M>, TopicError> {
    let t = topic::<M>(node, name, &profile)?;
    node.create_subscription::<M>(&t, Some(profile))
        .map_err(|e| TopicError {
            what: "subscription to",
            topic: name.to_string(),
            reason: e.to_string(),
        })
}

/// Our endpoints announce their ROS 2 type hash ([`msgs::type_hash`]); a type that
/// has no definition there would make every `ros2` call warn about it, so say so
/// at once (`type_name` as `pkg/msg/Type` or `pkg/srv/Service_Request`).
pub(crate) fn warn_without_type_hash(type_name: &str) {
    if let Err(e) = msgs::type_hash::type_hash(type_name) {
        tracing::warn!("{e}: its endpoints announce no type hash (add it to msgs::type_hash)");
    }
}
