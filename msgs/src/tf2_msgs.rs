//! `tf2_msgs/TFMessage` (ROS 2 `tf2_msgs/msg/TFMessage.msg`, Jazzy): what is
//! published on `/tf` (dynamic transforms, volatile) and `/tf_static` (static
//! transforms, transient-local).

use serde::{Deserialize, Serialize};

use crate::geometry_msgs::TransformStamped;
use crate::message::ros_message;

/// `tf2_msgs/TFMessage`: `geometry_msgs/TransformStamped[] transforms`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TFMessage {
    /// The transforms, each parent → child and stamped.
    pub transforms: Vec<TransformStamped>,
}
ros_message!(TFMessage, "tf2_msgs", "TFMessage");

impl TFMessage {
    /// The transforms as the tf buffer takes them (stamps in nanoseconds).
    pub fn to_tf(&self) -> impl Iterator<Item = tf::Transform> + '_ {
        self.transforms.iter().map(TransformStamped::to_tf)
    }
}

impl TransformStamped {
    /// As the tf buffer takes it: parent `header.frame_id`, child
    /// `child_frame_id`, the stamp in nanoseconds, rotation `[x, y, z, w]`.
    /// Not checked here: [`tf::TfBuffer::insert`] refuses a bad one, naming it.
    pub fn to_tf(&self) -> tf::Transform {
        let t = &self.transform.translation;
        let q = &self.transform.rotation;
        tf::Transform::new(
            self.header.frame_id.clone(),
            self.child_frame_id.clone(),
            self.header.stamp.to_nanos(),
            [t.x, t.y, t.z],
            [q.x, q.y, q.z, q.w],
        )
    }

    /// A message of a tf transform (e.g. a perception node's panel pose).
    pub fn from_tf(t: &tf::Transform) -> Self {
        let [x, y, z] = t.translation;
        let [qx, qy, qz, qw] = t.rotation;
        TransformStamped {
            header: crate::std_msgs::Header {
                stamp: crate::builtin_interfaces::Time::from_nanos(t.stamp),
                frame_id: t.parent.clone(),
            },
            child_frame_id: t.child.clone(),
            transform: crate::geometry_msgs::Transform {
                translation: crate::geometry_msgs::Vector3 { x, y, z },
                rotation: crate::geometry_msgs::Quaternion {
                    x: qx,
                    y: qy,
                    z: qz,
                    w: qw,
                },
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{from_cdr, to_cdr};

    #[test]
    fn round_trips_through_cdr_and_the_buffer_type() {
        let t = tf::Transform::new(
            "base",
            "panel",
            1_700_000_000_123_456_789,
            [0.5, -0.25, 0.125],
            [0.0, 0.0, 0.6, 0.8],
        );
        let msg = TFMessage {
            transforms: vec![TransformStamped::from_tf(&t)],
        };
        let bytes = to_cdr(&msg).unwrap();
        let back: TFMessage = from_cdr(&bytes).unwrap();
        assert_eq!(back, msg);
        assert_eq!(back.to_tf().collect::<Vec<_>>(), vec![t]);
        // CDR: encapsulation 4, then count 0..4, stamp ..12, "base\0" ..21,
        // pad ..24, "panel\0" ..34, pad ..40, 7 doubles ..96.
        assert_eq!(bytes.len(), 4 + 96);
    }
}
