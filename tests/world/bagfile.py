"""ROS 2 recordings written by an independent MCAP writer (`mcap` and
`mcap-ros2-support` from PyPI, the writer Foxglove maintains): the messages a
robot's day in the lab leaves in `ros2 bag record -s mcap`, with rosbag2's
schema conventions (`ros2msg` schemas holding the concatenated `.msg` texts,
`cdr` messages).

Also the data: joint states of Baxter's whole robot at ~100 Hz with jittered
stamps, encoder quantisation and noise, three reaches of the left arm delimited
by the recording gate.
"""

import math
import random

SEP = "\n" + "=" * 80 + "\n"
TIME = "int32 sec\nuint32 nanosec\n"
HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
DEFS = {
    "sensor_msgs/msg/JointState": (
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
        "float64[] effort\n"
        + SEP + "MSG: std_msgs/Header\n" + HEADER
        + SEP + "MSG: builtin_interfaces/Time\n" + TIME),
    "std_msgs/msg/Bool": "bool data\n",
    "trajectory_msgs/msg/JointTrajectory": (
        "std_msgs/Header header\nstring[] joint_names\nJointTrajectoryPoint[] points\n"
        + SEP + "MSG: std_msgs/Header\n" + HEADER
        + SEP + "MSG: builtin_interfaces/Time\n" + TIME
        + SEP + "MSG: trajectory_msgs/JointTrajectoryPoint\n"
        "float64[] positions\nfloat64[] velocities\nfloat64[] accelerations\n"
        "float64[] effort\nbuiltin_interfaces/Duration time_from_start\n"
        + SEP + "MSG: builtin_interfaces/Duration\n" + TIME),
}

LEFT = [f"left_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
RIGHT = [f"right_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
NEUTRAL = [0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0]


class Recorder:
    """An MCAP file being written the way rosbag2 does (one channel per topic)."""

    def __init__(self, path, compression="zstd", chunk_size=1 << 20):
        from mcap.writer import CompressionType
        from mcap_ros2.writer import Writer
        self.file = open(path, "wb")
        kind = {"zstd": CompressionType.ZSTD, "none": CompressionType.NONE}[compression]
        self.writer = Writer(self.file, compression=kind, chunk_size=chunk_size)
        self.schemas = {}
        self.counts = {}

    def write(self, topic, datatype, message, log_time_ns, publish_time_ns=None):
        if datatype not in self.schemas:
            self.schemas[datatype] = self.writer.register_msgdef(datatype, DEFS[datatype])
        self.writer.write_message(topic, self.schemas[datatype], message,
                                  log_time=log_time_ns,
                                  publish_time=publish_time_ns or log_time_ns,
                                  sequence=self.counts.get(topic, 0))
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def close(self):
        self.writer.finish()
        self.file.close()


def smooth(s):
    """Minimum-jerk profile on [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


def reach_poses(goal_offsets, rng, rest_s=0.8, move_s=2.0, dt=0.01):
    """Left-arm poses of one reach: rest, move, rest, every `dt` of nominal time."""
    goal = [q + d for q, d in zip(NEUTRAL, goal_offsets)]
    n_rest, n_move = int(rest_s / dt), int(move_s / dt)
    poses = []
    for k in range(2 * n_rest + n_move):
        s = smooth((k - n_rest) / n_move)
        poses.append([a + s * (b - a) for a, b in zip(NEUTRAL, goal)])
    return poses


GOALS = [
    [0.35, -0.20, 0.10, 0.40, -0.10, -0.30, 0.20],
    [-0.30, 0.15, -0.20, 0.30, 0.20, -0.20, -0.30],
    [0.36, -0.19, 0.09, 0.41, -0.11, -0.31, 0.21],
]


def joint_state(stamp_ns, left, right, velocities=None):
    """A dict for the mcap_ros2 writer: the whole robot, names in SDK order."""
    q = [round(x / 1e-5) * 1e-5 for x in left]  # encoder quantisation
    return {
        "header": {"stamp": {"sec": stamp_ns // 1_000_000_000,
                             "nanosec": stamp_ns % 1_000_000_000},
                   "frame_id": ""},
        "name": LEFT + RIGHT,
        "position": q + list(right),
        "velocity": (velocities or [0.0] * 7) + [0.0] * 7,
        "effort": [],
    }


def session(rng=None, jitter_ns=2_000_000, noise=5e-4, period_ns=10_000_000):
    """The messages of a lab session: for each of three reaches, the gate on,
    joint states, the gate off; as (offset ns from the start, topic, type, dict),
    offsets the nominal publication times (jitter in the stamps, not the order)."""
    rng = rng or random.Random(7)
    out = []
    t = 0
    right = [0.0] * 7
    for goal in GOALS:
        out.append((t, "/operator/recording", "std_msgs/msg/Bool", {"data": True}))
        t += 300_000_000
        prev = None
        for pose in reach_poses(goal, rng):
            q = [x + rng.gauss(0.0, noise) for x in pose]
            v = [0.0] * 7 if prev is None else [(a - b) / (period_ns * 1e-9)
                                                for a, b in zip(q, prev)]
            prev = q
            stamp = t + rng.randint(-jitter_ns, jitter_ns)
            out.append((t, "/robot/joint_states", "sensor_msgs/msg/JointState",
                        ("stamp", stamp, q, right, v)))
            t += period_ns
        t += 300_000_000
        out.append((t, "/operator/recording", "std_msgs/msg/Bool", {"data": False}))
        t += 300_000_000
    return out


def materialise(item, base_ns):
    """A session item as the message dict, stamps at `base_ns` + offset."""
    offset, topic, datatype, payload = item
    if isinstance(payload, tuple):
        _, stamp, q, right, v = payload
        return topic, datatype, joint_state(base_ns + stamp, q, right, v)
    return topic, datatype, payload


def write_session(path, base_ns, compression="zstd", chunk_size=1 << 20):
    """The whole session into an MCAP at log times `base_ns` + offset."""
    rec = Recorder(path, compression, chunk_size)
    for item in session():
        topic, datatype, msg = materialise(item, base_ns)
        rec.write(topic, datatype, msg, base_ns + item[0])
    rec.close()
    return rec.counts


def hours_of_joint_states(path, seconds, rate_hz=100, base_ns=1_700_000_000_000_000_000):
    """A long recording: `seconds` of joint states at `rate_hz` with the gate on
    around each 12 s reach (for the size and time figures)."""
    rng = random.Random(3)
    rec = Recorder(path)
    period = int(1e9 / rate_hz)
    n = int(seconds * rate_hz)
    per_demo = int(12 * rate_hz)
    for k in range(n):
        t = base_ns + k * period
        phase = k % per_demo
        if phase == 0:
            rec.write("/operator/recording", "std_msgs/msg/Bool", {"data": True}, t - 1)
        goal = GOALS[(k // per_demo) % 2]
        s = smooth((phase / per_demo - 0.2) / 0.5)
        q = [a + s * d + rng.gauss(0, 5e-4) for a, d in zip(NEUTRAL, goal)]
        rec.write("/robot/joint_states", "sensor_msgs/msg/JointState",
                  joint_state(t + rng.randint(-2_000_000, 2_000_000), q, [0.0] * 7), t)
        if phase == per_demo - 1:
            rec.write("/operator/recording", "std_msgs/msg/Bool", {"data": False}, t + 1)
    rec.close()
    return rec.counts
