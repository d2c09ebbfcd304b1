//! Default topic names (`shared/notes/architecture.md`); every one is a node
//! parameter, these are only the defaults. The QoS of each is in [`crate::qos`].

/// `sensor_msgs/JointState` of the whole robot, robot/sim → both nodes
/// ([`crate::qos::sensor`]).
pub const JOINT_STATES: &str = "/robot/joint_states";
/// `baxter_core_msgs/JointCommand` for the right (remote) arm
/// ([`crate::qos::command`]).
pub const RIGHT_JOINT_COMMAND: &str = "/robot/limb/right/joint_command";
/// `baxter_core_msgs/JointCommand` for the left arm ([`crate::qos::command`]).
pub const LEFT_JOINT_COMMAND: &str = "/robot/limb/left/joint_command";
/// `visualization_msgs/MarkerArray` of the model over the operator arm, operator →
/// RViz ([`crate::qos::latched`]).
pub const MODEL_MARKERS: &str = "/hsmm/markers";
/// `visualization_msgs/MarkerArray` of the remote's plan, remote → RViz
/// ([`crate::qos::ros_default`]).
pub const REMOTE_MARKERS: &str = "/remote/markers";
/// `hsmm_msgs/HsmmModel`, operator → remote ([`crate::qos::latched`]).
pub const MODEL: &str = "/hsmm/model";
/// `std_msgs/Header` heartbeat, operator → remote ([`crate::qos::ros_default`]).
pub const HEARTBEAT: &str = "/teleop/heartbeat";
/// `sensor_msgs/JointState` of the operator arm, unmirrored, operator → remote
/// ([`crate::qos::sensor`]).
pub const TELEOP_COMMAND: &str = "/teleop/command";
/// `std_msgs/Bool`, user → operator: recording on/off ([`crate::qos::ros_default`]).
pub const RECORDING: &str = "/operator/recording";
/// `trajectory_msgs/JointTrajectory`, a whole demonstration, user → operator
/// ([`crate::qos::ros_default`], which also matches Humble's transient-local
/// `ros2 topic pub`).
pub const DEMONSTRATION: &str = "/operator/demonstration";
/// `std_msgs/Int32`, user → remote: the end state to reach, −1 = infer
/// ([`crate::qos::ros_default`]).
pub const GOAL: &str = "/remote/goal";
/// `std_msgs/Int32`, user → operator: the end state the operator is heading for,
/// −1 = none; sent to the remote as the intent in every heartbeat
/// ([`crate::qos::ros_default`]).
pub const OPERATOR_GOAL: &str = "/operator/goal";
/// `std_msgs/String`, user → operator: the name of the goal the operator heads for
/// (a known name declares it, like [`OPERATOR_GOAL`]; a new one names the end
/// state of the next demonstration) ([`crate::qos::ros_default`]).
pub const OPERATOR_GOAL_NAME: &str = "/operator/goal_name";
/// `std_msgs/String`, user → remote: the goal to reach by name, `""` = infer
/// ([`crate::qos::ros_default`]).
pub const GOAL_NAME: &str = "/remote/goal_name";
/// `hsmm_msgs/RemoteStatus`, remote → anyone ([`crate::qos::ros_default`]).
pub const REMOTE_STATUS: &str = "/remote/status";
/// `tf2_msgs/TFMessage`, dynamic transforms (e.g. a perception node's panel pose),
/// anyone → both nodes (tf2_ros: reliable, volatile, depth 100).
pub const TF: &str = "/tf";
/// `tf2_msgs/TFMessage`, static transforms (tf2_ros: reliable, transient-local;
/// a late subscriber gets every static broadcaster's last message).
pub const TF_STATIC: &str = "/tf_static";
