"""A "ros2_control-like" 7-joint arm on rclpy (real ROS 2), for the real-ROS 2 tier.

What a ROS 2 arm under ros2_control shows the remote, without ros2_control itself
(rclcpp is not in the tests' ROS 2 bundle):

- `joint_state_broadcaster`: `/joint_states` (sensor_msgs/JointState, position and
  velocity) every step, its joints in the *hardware* order `--hardware-joints`
  (another order than the model's, with an extra joint, e.g. a gripper, that the
  remote must ignore);
- one controller, `--controller`:
  - `forward_position`: a `forward_command_controller`
    (`position_controllers/JointGroupPositionController`) taking
    `std_msgs/Float64MultiArray` on `/<name>/commands`, one value per joint of its
    `joints` parameter (`--controller-joints`), in that order; a command of
    another length is refused (as the controller does: "command size does not
    match"), the arm keeps its last one;
  - `joint_trajectory`: a `joint_trajectory_controller` taking
    `trajectory_msgs/JointTrajectory` on `/<name>/joint_trajectory`; a new
    trajectory replaces the one running, from the arm's position when it arrives
    (zero stamp: start now); between points, and from that position to the
    first point at its `time_from_start`, positions are interpolated linearly
    (what the controller does for points without velocities); after the last
    point it holds it. Joint names must be the controller's joints (any order);
    a trajectory with a non-zero velocity at its end is refused, as
    `allow_nonzero_velocity_at_trajectory_end: false` (Jazzy's default) does.

Both take QoS `SystemDefaultsQoS` (reliable, volatile, depth 10), as ros2_control.
The hardware under them: per joint and step of `dt = 1/rate`,
`vel = clamp((cmd - pos) / dt, ±vel_max)`, `pos = clamp(pos + vel·dt, limits)`,
Baxter's right-arm limits (`tests/world/kinematics.py`), the arm joints being the
model's `s0 … w2` under the names `--joints`.

`--record FILE` writes one JSON line per published state:
`{"stamp_ns", "arm": [7 positions in --joints order]}`.

    python3 tests/ros2/ros2_control_sim.py --controller forward_position \
        --joints a1,a2,a3,a4,a5,a6,a7 --controller-joints a4,a1,a7,a2,a6,a3,a5 \
        --hardware-joints a7,gripper,a3,a1,a5,a2,a6,a4 [--name forward_position_controller]
"""

import argparse
import json
import math
import signal
import sys
from pathlib import Path

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from world import kinematics as kin  # noqa: E402  (limits and the neutral pose)

from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

EXTRA_POSITION = 0.01  # the extra (non-arm) joint: never commanded, never moves


class Ros2ControlSim(Node):
    def __init__(self, args):
        super().__init__("ros2_control_sim")
        self.dt = 1.0 / args.rate
        self.joints = args.joints.split(",")
        self.controller_joints = args.controller_joints.split(",")
        self.hardware = args.hardware_joints.split(",")
        assert len(self.joints) == 7 and sorted(self.controller_joints) == sorted(self.joints)
        assert set(self.joints) <= set(self.hardware)
        self.kind = args.controller
        self.pos = [float(x) for x in kin.neutral("right")]
        self.vel = [0.0] * 7
        self.target = None  # forward: positions in --joints order
        self.trajectory = None  # jtc: (t0, start positions, [(t, positions)])
        self.refused = 0
        self.record = open(args.record, "w") if args.record else None
        system_default = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                                    durability=DurabilityPolicy.VOLATILE,
                                    history=HistoryPolicy.KEEP_LAST, depth=10)
        self.pub = self.create_publisher(JointState, "/joint_states", system_default)
        name = args.name or f"{self.kind}_controller"
        if self.kind == "forward_position":
            self.create_subscription(Float64MultiArray, f"/{name}/commands", self.on_forward,
                                     system_default)
        else:
            self.create_subscription(JointTrajectory, f"/{name}/joint_trajectory",
                                     self.on_trajectory, system_default)
        self.create_timer(self.dt, self.step)

    def now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def refuse(self, why):
        self.refused += 1
        self.get_logger().warning(f"command refused: {why}")

    def on_forward(self, msg):
        data = list(msg.data)
        if len(data) != len(self.controller_joints):
            return self.refuse(f"command size ({len(data)}) does not match number of "
                               f"interfaces ({len(self.controller_joints)})")
        if not all(math.isfinite(x) for x in data):
            return self.refuse("non-finite value")
        by_name = dict(zip(self.controller_joints, data))
        self.target = [by_name[j] for j in self.joints]

    def on_trajectory(self, msg):
        names = list(msg.joint_names)
        if sorted(names) != sorted(self.controller_joints):
            return self.refuse(f"joints {names} are not the controller's")
        if not msg.points:
            return self.refuse("empty trajectory")
        points, last_t = [], 0.0
        for p in msg.points:
            if len(p.positions) != len(names) or not all(math.isfinite(x) for x in p.positions):
                return self.refuse("a point's positions do not fit the joints")
            t = p.time_from_start.sec + p.time_from_start.nanosec * 1e-9
            if t <= last_t and points:
                return self.refuse("time_from_start not increasing")
            by_name = dict(zip(names, p.positions))
            points.append((t, [by_name[j] for j in self.joints]))
            last_t = t
        end = msg.points[-1]
        if any(abs(v) > 0.0 for v in end.velocities):
            return self.refuse("velocity of the last point is not zero")
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        t0 = self.now() if stamp == 0.0 else stamp
        self.trajectory = (t0, list(self.pos), points)

    def sampled(self):
        t0, start, points = self.trajectory
        t = self.now() - t0
        prev_t, prev = 0.0, start
        for pt, q in points:
            if t < pt:
                w = (t - prev_t) / (pt - prev_t) if pt > prev_t else 1.0
                w = max(0.0, min(1.0, w))
                return [a + (b - a) * w for a, b in zip(prev, q)]
            prev_t, prev = pt, q
        return list(points[-1][1])

    def step(self):
        want = None
        if self.kind == "forward_position":
            want = self.target
        elif self.trajectory is not None:
            want = self.sampled()
        for j in range(7):
            if want is None:
                self.vel[j] = 0.0
                continue
            v = max(-kin.VEL_MAX[j], min(kin.VEL_MAX[j], (want[j] - self.pos[j]) / self.dt))
            p = max(kin.LOWER[j], min(kin.UPPER[j], self.pos[j] + v * self.dt))
            self.vel[j] = (p - self.pos[j]) / self.dt
            self.pos[j] = p
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = self.hardware
        at = {n: i for i, n in enumerate(self.joints)}
        msg.position = [self.pos[at[n]] if n in at else EXTRA_POSITION for n in self.hardware]
        msg.velocity = [self.vel[at[n]] if n in at else 0.0 for n in self.hardware]
        self.pub.publish(msg)
        if self.record:
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            self.record.write(json.dumps({"stamp_ns": stamp, "arm": self.pos,
                                          "refused": self.refused}) + "\n")
            self.record.flush()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", choices=["forward_position", "joint_trajectory"],
                    required=True)
    ap.add_argument("--name", help="controller name (default <controller>_controller)")
    ap.add_argument("--joints", required=True, help="the arm's joints, model order s0 … w2")
    ap.add_argument("--controller-joints", required=True,
                    help="the controller's `joints` parameter (its command order)")
    ap.add_argument("--hardware-joints", required=True,
                    help="/joint_states order: the arm's joints and extra ones")
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--record")
    args = ap.parse_args()
    rclpy.init()
    sim = Ros2ControlSim(args)
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    try:
        rclpy.spin(sim)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
