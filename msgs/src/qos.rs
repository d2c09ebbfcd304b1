//! QoS profiles both nodes use, set explicitly on every topic.
//!
//! ros2-client's own defaults are not ROS 2's (its subscription default is
//! best-effort, depth 1), so nothing here relies on them. Matching rules
//! (`shared/notes/ros2-wire.md`): a reliable reader does not match a best-effort
//! writer, and a transient-local reader does not match a volatile writer; history
//! depth does not affect matching.
//!
//! Reliable profiles use `WhenFull::DEFAULT`: a `publish` waits up to 100 ms for
//! space in the send window, then fails with `WouldBlock` (also before a reader has
//! matched; retry).

use ros2_client::qos::{Durability, History, QosProfile, WhenFull};

/// ROS 2's topic default (`rmw_qos_profile_default`): reliable, volatile,
/// keep-last 10. The profile of every topic not named otherwise below, and what
/// `ros2 topic pub` uses on Jazzy.
pub fn ros_default() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

/// A "latched" topic (`/hsmm/model`): reliable, transient-local, keep-last 1, on
/// both writer and reader. A reader that joins late gets the last sample.
///
/// Released RustDDS 0.15.1 writers handed a late reader every unacknowledged
/// sample, not the last one; the workspace's patched copy keeps only the newest
/// `depth` samples of a durable writer (`vendor/PATCHES.md`). Readers still take
/// the highest revision, for writers of other DDS stacks.
pub fn latched() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// What `ros2 topic pub` publishes with on Humble: reliable, transient-local,
/// depth 1 (the same as [`latched`]). A reliable, volatile reader
/// ([`ros_default`]) matches it as well as Jazzy's volatile one.
pub fn humble_topic_pub() -> QosProfile {
    latched()
}

/// Robot state (`/robot/joint_states`, also `/teleop/command`): reliable, volatile,
/// keep-last 10, as `architecture.md` prescribes (the test world's simulator
/// publishes reliable). Unlike rclcpp's best-effort `SensorDataQoS`: a reliable
/// reader does not match a best-effort writer, so a robot that publishes
/// best-effort would need a best-effort reader here.
pub fn sensor() -> QosProfile {
    ros_default()
}

/// The remote's readers of the operator's freshness streams (`/teleop/heartbeat`,
/// `/teleop/command`): best-effort, volatile, keep-last 1. Only the newest sample
/// matters, and on a long link a lost one must not hold back the ones behind it:
/// a reliable reader delivers in order, so one lost heartbeat would stall the
/// stream for a repair round trip (620 ms on DexROV, more than the heartbeat
/// timeout) and every repair would compete with fresh samples for the link. The
/// writers stay reliable (the topic's documented QoS; a reliable writer serves a
/// best-effort reader best-effort, so other reliable readers keep their repairs).
pub fn freshest() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 1 })
}

/// Joint commands (`/robot/limb/<side>/joint_command`): reliable, volatile,
/// keep-last 1. Only the newest command matters, so a writer never retransmits
/// one that has been superseded.
pub fn command() -> QosProfile {
    ros_default().history(History::KeepLast { depth: 1 })
}

#[cfg(test)]
mod tests {
    use ros2_client::qos::Reliability;

    use super::*;

    #[test]
    fn profiles() {
        let d = ros_default();
        assert!(matches!(d.reliability, Reliability::Reliable { .. }));
        assert_eq!(d.durability, Durability::Volatile);
        assert_eq!(d.history, History::KeepLast { depth: 10 });
        let l = latched();
        assert!(matches!(l.reliability, Reliability::Reliable { .. }));
        assert_eq!(l.durability, Durability::TransientLocal);
        assert_eq!(l.history, History::KeepLast { depth: 1 });
        assert_eq!(humble_topic_pub(), l);
        assert_eq!(sensor(), d);
        assert_eq!(command().history, History::KeepLast { depth: 1 });
        assert_eq!(command().durability, Durability::Volatile);
        let f = freshest();
        assert!(matches!(f.reliability, Reliability::BestEffort));
        assert_eq!(f.durability, Durability::Volatile);
        assert_eq!(f.history, History::KeepLast { depth: 1 });
    }
}
