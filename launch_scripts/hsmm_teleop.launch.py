"""ROS 2 launch file, run by path from a checkout: operator_node and remote_node with
the parameter files of config/ and the binaries of target/release/.

The launch description is the hsmm_teleop package's
(`ros2/hsmm_teleop/launch/teleop.launch.py`, installed by `colcon build` as
`ros2 launch hsmm_teleop teleop.launch.py`): the same arguments (`operator_params`,
`remote_params`, `bin_dir`, `with_operator`, `with_remote`, `with_sim`,
`log_level`), its defaults taken from this checkout.

    ros2 launch launch_scripts/hsmm_teleop.launch.py
    ros2 launch launch_scripts/hsmm_teleop.launch.py \
        operator_params:=/path/op.yaml remote_params:=/path/remote.yaml \
        bin_dir:=/path/to/target/release with_remote:=false
"""

import importlib.util
import os

_PACKAGE_LAUNCH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                               "ros2", "hsmm_teleop", "launch", "teleop.launch.py")
_spec = importlib.util.spec_from_file_location("hsmm_teleop_launch", _PACKAGE_LAUNCH)
_module = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_module)

generate_launch_description = _module.generate_launch_description
