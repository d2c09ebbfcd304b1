"""An rclpy peer for the DDS Security checks: the operator's arm and a listener.

Publishes `/robot/joint_states` (sensor_msgs/JointState, both Baxter arms at the
neutral pose, 100 Hz) and counts what it hears on `/teleop/heartbeat`
(std_msgs/Header) and, with `--foreign-heartbeats N`, also publishes N heartbeats
of a session of its own ("intruder;evil") on that topic. Secured or not by the
environment, as any rclpy node: `ROS_SECURITY_ENABLE`, `ROS_SECURITY_KEYSTORE`,
`--ros-args --enclave /x`. Prints one JSON line at the end:

    {"heartbeats": n, "first_heartbeat_s": t or null, "frame_id": "...",
     "joint_states_sent": m, "foreign_heartbeats_sent": k}

    python3 tests/ros2/secure_peer.py --seconds 8 [--foreign-heartbeats 100] \
        --ros-args --enclave /hsmm/peer
"""

import argparse
import json
import sys
import time
from pathlib import Path

import rclpy
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from world import kinematics as kin  # noqa: E402


def main():
    args = rclpy.utilities.remove_ros_args(sys.argv)[1:]
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--foreign-heartbeats", type=int, default=0)
    opts = parser.parse_args(args)

    rclpy.init(args=sys.argv)
    node = rclpy.create_node("secure_peer")
    states = node.create_publisher(JointState, "/robot/joint_states", 10)
    beats_out = node.create_publisher(Header, "/teleop/heartbeat", 10)
    heard = []
    node.create_subscription(
        Header, "/teleop/heartbeat",
        lambda m: heard.append((time.monotonic(), m.frame_id))
        if not m.frame_id.startswith("intruder") else None, 10)
    names = kin.joint_names("left") + kin.joint_names("right")
    position = [float(x) for x in kin.neutral("left")] + [float(x) for x in kin.neutral("right")]
    t0 = time.monotonic()
    sent = foreign = 0
    while time.monotonic() - t0 < opts.seconds:
        msg = JointState()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.name = names
        msg.position = position
        msg.velocity = [0.0] * len(names)
        states.publish(msg)
        sent += 1
        if foreign < opts.foreign_heartbeats and time.monotonic() - t0 > 1.0:
            beat = Header(frame_id="intruder;evil")
            beat.stamp = node.get_clock().now().to_msg()
            beats_out.publish(beat)
            foreign += 1
        rclpy.spin_once(node, timeout_sec=0.01)
    print(json.dumps({
        "heartbeats": len(heard),
        "first_heartbeat_s": round(heard[0][0] - t0, 3) if heard else None,
        "frame_id": heard[-1][1] if heard else "",
        "joint_states_sent": sent,
        "foreign_heartbeats_sent": foreign,
    }), flush=True)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
