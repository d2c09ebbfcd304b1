"""The independent ROS 2 test world: Python peers on Eclipse Cyclone DDS.

They speak ROS 2's wire names and QoS, as rclpy/rclcpp programs and the `ros2` CLI
do, and share no code with our Rust DDS side. Modules:

* `ros_types`    hand-written IdlStruct message types, QoS profiles, DDS helpers
* `kinematics`   Baxter FK/IK, limits, neutral pose, left -> right mirror (numpy)
* `sim`          a Baxter simulator like ROS 2 `baxter_simple_sim`
* `demonstrator` kinesthetic demonstrations into the simulator, or `ros2 topic pub`
* `heartbeat`    the operator's heartbeat, with stop / resume / flap
* `hotstab`      seeded hot-stabbing demonstrations, `hsmm learn` file format

Set up with `tests/setup_world.sh`; run anything that touches DDS inside a private
network namespace: `PYTHONPATH=tests tests/isolated.sh .venv/bin/python -m world.sim`.
"""
