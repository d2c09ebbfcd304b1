//! The [`RosMessage`] trait: a wire type together with its ROS 2 type name.

use ros2_client::MessageTypeName;

/// A ROS 2 message type: serialisable with CDR (field for field in `.msg` order)
/// and named `package/msg/Name`.
///
/// `type_name()` is what `ros2_client::Node::create_topic` takes; the DDS type name
/// on the wire is then `package::msg::dds_::Name_`.
pub trait RosMessage: ros2_client::Message + Clone + std::fmt::Debug + PartialEq {
    /// The ROS 2 package, e.g. `sensor_msgs`.
    const PACKAGE: &'static str;
    /// The type within the package, e.g. `JointState`.
    const NAME: &'static str;

    /// The name for `create_topic`.
    fn type_name() -> MessageTypeName {
        MessageTypeName::new(Self::PACKAGE, Self::NAME)
    }

    /// `package/msg/Name`, the ROS 2 spelling (as in `ros2 topic pub`).
    fn ros_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }

    /// `package::msg::dds_::Name_`, the DDS type name peers must match.
    fn dds_type_name() -> String {
        Self::type_name().dds_msg_type()
    }
}

/// Implements `ros2_client::Message` and [`RosMessage`] for a type.
macro_rules! ros_message {
    ($ty:ty, $package:literal, $name:literal) => {
        impl ros2_client::Message for $ty {}
        impl $crate::message::RosMessage for $ty {
            const PACKAGE: &'static str = $package;
            const NAME: &'static str = $name;
        }
    };
}
pub(crate) use ros_message;
