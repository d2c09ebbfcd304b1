"""ROS 2 launch file: operator_node and remote_node with the parameter files of config/.

For a machine with ROS 2 (Humble or newer) and the robot, or a simulator, publishing
the arm's joint states. Installed by the `hsmm_teleop` package (`colcon build`):

    ros2 launch hsmm_teleop teleop.launch.py
    ros2 launch hsmm_teleop teleop.launch.py remote_params:=/path/remote.yaml with_operator:=false

It finds the binaries and the parameter files where it is: installed, in the
package (`lib/hsmm_teleop/`, `share/hsmm_teleop/config/`); run by path from a
checkout (`ros2 launch ros2/hsmm_teleop/launch/teleop.launch.py`, or
`launch_scripts/hsmm_teleop.launch.py`), in the repository (`target/release/`,
`config/`). The nodes are started with `--ros-args --params-file … --log-level …`;
`ROS_DOMAIN_ID` and the other `ROS_*` variables are inherited.

Arguments: `operator_params`, `remote_params` (parameter files, default the
package's or the checkout's `config/operator_node.yaml`, `config/remote_node.yaml`),
`bin_dir` (where the binaries are), `with_operator`, `with_remote` (start that node,
default true; run them on two machines with one each), `log_level`.

Without a robot, `with_sim:=true` also starts the test world's Cyclone DDS Baxter
simulator (`tests/world/sim.py` of the checkout the package was built from); it
needs the test world's Python venv, made by `tests/setup_world.sh` (the launch
stops with a line saying so when it is missing). Mind that DDS then discovers over
the machine's network like any ROS 2 program: pick a ROS_DOMAIN_ID of your own.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import EnvironmentVariable, LaunchConfiguration, PathJoinSubstitution

HERE = os.path.dirname(os.path.abspath(__file__))


def layout():
    """(config directory, binaries directory, repository or None) for where this
    file is: `<prefix>/share/hsmm_teleop/launch/` (installed) or a checkout's
    `ros2/hsmm_teleop/launch/`."""
    share = os.path.dirname(HERE)
    if (os.path.basename(share) == "hsmm_teleop"
            and os.path.basename(os.path.dirname(share)) == "share"):
        prefix = os.path.dirname(os.path.dirname(share))
        repo = None
        marker = os.path.join(share, "repository")
        if os.path.isfile(marker):
            with open(marker, encoding="utf-8") as f:
                repo = f.read().strip() or None
        return (os.path.join(share, "config"), os.path.join(prefix, "lib", "hsmm_teleop"), repo)
    repo = os.path.dirname(os.path.dirname(share))
    return (os.path.join(repo, "config"), os.path.join(repo, "target", "release"), repo)


CONFIG, BIN_DIR, REPO = layout()
VENV_PYTHON = os.path.join(REPO, ".venv", "bin", "python") if REPO else ""


def _check_sim(context):
    """with_sim:=true without the venv: say what to run instead of a bare ENOENT."""
    wanted = LaunchConfiguration("with_sim").perform(context).lower() in ("true", "1", "yes")
    if wanted and not (VENV_PYTHON and os.access(VENV_PYTHON, os.X_OK)):
        where = REPO or "the checkout the package was built from"
        raise RuntimeError(f"with_sim:=true needs the test world's Python venv "
                           f"({VENV_PYTHON or where}): run "
                           f"{os.path.join(where, 'tests', 'setup_world.sh')} first")
    return []


def generate_launch_description():
    arg = LaunchConfiguration
    declared = [
        DeclareLaunchArgument("operator_params",
                              default_value=os.path.join(CONFIG, "operator_node.yaml"),
                              description="parameter file of operator_node"),
        DeclareLaunchArgument("remote_params",
                              default_value=os.path.join(CONFIG, "remote_node.yaml"),
                              description="parameter file of remote_node"),
        DeclareLaunchArgument("bin_dir", default_value=BIN_DIR,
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
        cmd=[VENV_PYTHON or "python3", "-m", "world.sim", "--rate", "100",
             "--domain", EnvironmentVariable("ROS_DOMAIN_ID", default_value="0")],
        additional_env={"PYTHONPATH": os.path.join(REPO or "", "tests")},
        output="screen",
        condition=IfCondition(arg("with_sim")),
    )
    return LaunchDescription(declared + [OpaqueFunction(function=_check_sim), sim, operator,
                                         remote])
