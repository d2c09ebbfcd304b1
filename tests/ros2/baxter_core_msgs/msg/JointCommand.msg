# Test-only copy of the Baxter SDK's baxter_core_msgs/JointCommand (the same
# definition as baxter_common_ros2), so that the tests' rclpy simulator can take
# remote_node's commands. Not a package of this project's interface.
int32 mode
float64[] command
string[] names

int32 POSITION_MODE=1
int32 VELOCITY_MODE=2
int32 TORQUE_MODE=3
int32 RAW_POSITION_MODE=4
