"""A Baxter simulator on rclpy (real ROS 2), for the real-ROS 2 test tier.

The rclpy twin of the Cyclone world's `tests/world/sim.py` (and of
`baxter_simple_sim`): it publishes `/robot/joint_states` (sensor_msgs/JointState,
`left_s0 … left_w2, right_s0 … right_w2`, position and velocity, ROS default QoS)
every step and takes `/robot/limb/{left,right}/joint_command`
(baxter_core_msgs/JointCommand, built by the tier from `tests/ros2/baxter_core_msgs`).
Per commanded joint and step of `dt = 1/rate`:

    vel = clamp(mode == VELOCITY_MODE ? cmd : (cmd - pos) / dt, ±vel_max)
    pos = clamp(pos + vel * dt, joint limits)

A command whose names and values differ in length, that names a joint of the other
arm or holds a non-finite value is ignored whole. `--record FILE` writes one JSON line
per published state: `{"stamp_ns", "left": [7], "right": [7]}`, so that a test can
resample exactly what the nodes received.

    python3 tests/ros2/baxter_sim.py [--rate 100] [--record states.jsonl]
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

from baxter_core_msgs.msg import JointCommand  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

VELOCITY_MODE = 2


class BaxterSim(Node):
    def __init__(self, rate, record):
        super().__init__("baxter_sim")
        self.dt = 1.0 / rate
        self.names = {side: kin.joint_names(side) for side in kin.SIDES}
        self.pos = {side: [float(x) for x in kin.neutral(side)] for side in kin.SIDES}
        self.vel = {side: [0.0] * 7 for side in kin.SIDES}
        self.cmd = {side: None for side in kin.SIDES}  # (mode, {joint index: value})
        self.record = open(record, "w") if record else None
        reliable = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.VOLATILE,
                              history=HistoryPolicy.KEEP_LAST, depth=10)
        self.pub = self.create_publisher(JointState, "/robot/joint_states", reliable)
        for side in kin.SIDES:
            self.create_subscription(JointCommand, f"/robot/limb/{side}/joint_command",
                                     lambda m, s=side: self.on_command(s, m), reliable)
        self.create_timer(self.dt, self.step)

    def on_command(self, side, msg):
        names = list(msg.names)
        values = list(msg.command)
        if len(names) != len(values) or len(set(names)) != len(names):
            self.get_logger().warning(f"{side} command ignored: names/command mismatch")
            return
        index = {}
        for name, value in zip(names, values):
            if name not in self.names[side] or not math.isfinite(value):
                self.get_logger().warning(f"{side} command ignored: {name}={value}")
                return
            index[self.names[side].index(name)] = value
        self.cmd[side] = (msg.mode, index)

    def step(self):
        for side in kin.SIDES:
            if self.cmd[side] is None:
                self.vel[side] = [0.0] * 7
                continue
            mode, index = self.cmd[side]
            for j in range(7):
                if j not in index:
                    self.vel[side][j] = 0.0
                    continue
                want = index[j] if mode == VELOCITY_MODE else (index[j] - self.pos[side][j]) / self.dt
                v = max(-kin.VEL_MAX[j], min(kin.VEL_MAX[j], want))
                p = max(kin.LOWER[j], min(kin.UPPER[j], self.pos[side][j] + v * self.dt))
                self.vel[side][j] = (p - self.pos[side][j]) / self.dt
                self.pos[side][j] = p
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = self.names["left"] + self.names["right"]
        msg.position = self.pos["left"] + self.pos["right"]
        msg.velocity = self.vel["left"] + self.vel["right"]
        self.pub.publish(msg)
        if self.record:
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            self.record.write(json.dumps({"stamp_ns": stamp, "left": self.pos["left"],
                                         "right": self.pos["right"]}) + "\n")
            self.record.flush()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--record")
    args = ap.parse_args()
    rclpy.init()
    sim = BaxterSim(args.rate, args.record)
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    try:
        rclpy.spin(sim)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
