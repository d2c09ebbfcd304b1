//! `/remote/markers`: the plan's `visualization_msgs/MarkerArray`, every
//! `1 / markers.rate` s (binary side; what is drawn is
//! `remote_node::plan_view` and `markers::PlanMarkers`).

use anyhow::Result;
use markers::{ArmMap, PlanMarkers};
use msgs::{qos, MarkerArray, Time};
use remote_node::{plan_view, Nanos, PlanMarkerSettings, RemoteController};
use ros2_client::{Node, Publisher, WriteError};
use rosnode::topics::{non_blocking, publisher};

/// The publisher, the builder and when the next array is due.
pub struct PlanMarkerPublisher {
    publisher: Publisher<MarkerArray>,
    builder: PlanMarkers,
    map: ArmMap,
    period: Nanos,
    next: Nanos,
    /// Arrays sent.
    pub sent: u64,
}

impl PlanMarkerPublisher {
    /// On `topic` (reliable, volatile, depth 10, like the status), the first
    /// array due at `now`.
    pub fn new(
        node: &mut Node,
        topic: &str,
        settings: &PlanMarkerSettings,
        map: ArmMap,
        now: Nanos,
    ) -> Result<Self> {
        Ok(Self {
            publisher: publisher(node, topic, non_blocking(qos::ros_default()))?,
            builder: PlanMarkers::new(settings.draw.clone()),
            map,
            period: settings.period.max(1),
            next: now,
            sent: 0,
        })
    }

    /// When the next array is due (node clock, ns).
    pub fn next_due(&self) -> Nanos {
        self.next
    }

    /// If due: the plan's markers now. An array with nothing in it (no plan, and
    /// nothing drawn before) is not sent; the first one after a plan is gone is
    /// a `DELETEALL`.
    pub fn poll(
        &mut self,
        controller: &RemoteController,
        now: Nanos,
    ) -> Result<(), WriteError<MarkerArray>> {
        if now < self.next {
            return Ok(());
        }
        // The next slot after now (a late loop does not burst).
        self.next += ((now - self.next) / self.period + 1) * self.period;
        let plan = plan_view::plan_view(controller).unwrap_or_default();
        let array = self.builder.build(&self.map, &plan, Time::now());
        if array.markers.is_empty() {
            return Ok(());
        }
        self.publisher.publish(array)?;
        self.sent += 1;
        Ok(())
    }
}
