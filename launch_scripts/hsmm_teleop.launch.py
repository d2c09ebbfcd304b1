"""ROS 2 launch file: operator_node and remote_node with the parameter files of config/.

For a machine with ROS 2 (Humble or newer) and the robot, or a simulator such as
`baxter_simple_sim`, publishing `/robot/joint_states`. The nodes are plain
executables of this workspace (built with `cargo build --release`), started with
`ExecuteProcess` and `--ros-args --params-file ...`; `ROS_DOMAIN_ID` is inherited.

    ros2 launch launch_scripts/hsmm_teleop.launch.py
    ros2 launch launch_scripts/hsmm_teleop.launch.py \
        operator_params:=/path/op.yaml remote_params:=/path/remote.yaml \
        bin_dir:=/path/to/target/release with_remote:=false

Arguments: `operator_params`, `remote_params` (parameter files, default
`config/operator_node.yaml` and `config/remote_node.yaml`), `bin_dir` (where the
binaries are, default `target/release`), `with_operator`, `with_remote` (start that
node, default true; run them on two machines with one each), `log_level`.

Without a robot, `with_sim:=true` also starts the test world's Cyclone DDS Baxter
simulator (`tests/world/sim.py`); it needs the test world's Python venv, made by
`tests/setup_world.sh` (the launch stops with a line saying so when it is missing).
Mind that DDS then discovers over the machine's network like any ROS 2 program:
pick a ROS_DOMAIN_ID of your own.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import EnvironmentVariable, LaunchConfiguration, PathJoinSubstitution

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VENV_PYTHON = os.path.join(REPO, ".venv", "bin", "python")


def _check_sim(context):
    """with_sim:=true without the venv: say what to run instead of a bare ENOENT."""
    wanted = LaunchConfiguration("with_sim").perform(context).lower() in ("true", "1", "yes")
    if wanted and not os.access(VENV_PYTHON, os.X_OK):
        raise RuntimeError(f"with_sim:=true needs the test world's Python venv "
                           f"({VENV_PYTHON}): run {os.path.join(REPO, 'tests', 'setup_world.sh')} "
                           f"first")
    return []


def generate_launch_description():
    arg = LaunchConfiguration
    declared = [
        DeclareLaunchArgument("operator_params",
                              default_value=os.path.join(REPO, "config", "operator_node.yaml"),
                              description="parameter file of operator_node"),
        DeclareLaunchArgument("remote_params",
                              default_value=os.path.join(REPO, "config", "remote_node.yaml"),
                              description="parameter file of remote_node"),
        DeclareLaunchArgument("bin_dir", default_value=os.path.join(REPO, "target", "release"),
                              description="directory of the operator_node and remote_node binaries"),
        DeclareLaunchArgument("with_operator", default_value="true",
                              description="start operator_node"),
        DeclareLaunchArgument("with_remote", default_value="true",
                              description="start remote_node"),
        DeclareLaunchArgument("with_sim", default_value="false",
                              description="also start the test world's Baxter simulator"),
        DeclareLaunchArgument("log_level", default_value="info",
                              description="log level of both nodes"),
    ]
    operator = ExecuteProcess(
        name="operator_node",
        cmd=[PathJoinSubstitution([arg("bin_dir"), "operator_node"]), "--ros-args",
             "--params-file", arg("operator_params"), "--log-level", arg("log_level")],
        output="screen",
        condition=IfCondition(arg("with_operator")),
    )
    remote = ExecuteProcess(
        name="remote_node",
        cmd=[PathJoinSubstitution([arg("bin_dir"), "remote_node"]), "--ros-args",
             "--params-file", arg("remote_params"), "--log-level", arg("log_level")],
        output="screen",
        condition=IfCondition(arg("with_remote")),
    )
    sim = ExecuteProcess(
        name="baxter_sim",
        cmd=[VENV_PYTHON, "-m", "world.sim", "--rate", "100",
             "--domain", EnvironmentVariable("ROS_DOMAIN_ID", default_value="0")],
        additional_env={"PYTHONPATH": os.path.join(REPO, "tests")},
        output="screen",
        condition=IfCondition(arg("with_sim")),
    )
    return LaunchDescription(declared + [OpaqueFunction(function=_check_sim), sim, operator,
                                         remote])
