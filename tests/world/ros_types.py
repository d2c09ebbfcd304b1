"""ROS 2 message types and QoS profiles for Cyclone DDS peers, written by hand.

Each class is a `cyclonedds.idl.IdlStruct` whose fields follow the `.msg` file
field for field (CDR has no field names, so order is the wire format), with the
DDS type name ROS 2 uses, `pkg::msg::dds_::Type_`. Class names are the ROS type
names. Every field has a default, so `JointState(name=[...], position=[...])`
works; `obj.serialize()` gives the encapsulation header plus XCDR1 bytes a ROS 2
node (or RustDDS) reads.

Constants of a `.msg` are plain class attributes (`JointCommand.POSITION_MODE`);
they are not sent on the wire.

Also here: the QoS profiles ROS 2 programs use (all forced to XCDR1, the only
representation RustDDS reads), and small helpers to make a participant, writers and
readers by ROS topic name, and stamps.
"""

import threading
import time
from dataclasses import dataclass, field
from typing import Optional

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t
from cyclonedds.internal import InvalidSample
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

# --------------------------------------------------------------- builtin_interfaces


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    """builtin_interfaces/Time: seconds and nanoseconds since the epoch."""

    sec: t.int32 = 0
    nanosec: t.uint32 = 0


@dataclass
class Duration(IdlStruct, typename="builtin_interfaces::msg::dds_::Duration_"):
    """builtin_interfaces/Duration."""

    sec: t.int32 = 0
    nanosec: t.uint32 = 0


# ------------------------------------------------------------------------ std_msgs


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    """std_msgs/Header of ROS 2 (no `seq`)."""

    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Bool(IdlStruct, typename="std_msgs::msg::dds_::Bool_"):
    """std_msgs/Bool."""

    data: bool = False


@dataclass
class Int32(IdlStruct, typename="std_msgs::msg::dds_::Int32_"):
    """std_msgs/Int32."""

    data: t.int32 = 0


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    """std_msgs/String."""

    data: str = ""


# --------------------------------------------------------------------- sensor_msgs


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    """sensor_msgs/JointState."""

    header: Header = field(default_factory=Header)
    name: t.sequence[str] = field(default_factory=list)
    position: t.sequence[t.float64] = field(default_factory=list)
    velocity: t.sequence[t.float64] = field(default_factory=list)
    effort: t.sequence[t.float64] = field(default_factory=list)


# ----------------------------------------------------------------- trajectory_msgs


@dataclass
class JointTrajectoryPoint(
    IdlStruct, typename="trajectory_msgs::msg::dds_::JointTrajectoryPoint_"
):
    """trajectory_msgs/JointTrajectoryPoint."""

    positions: t.sequence[t.float64] = field(default_factory=list)
    velocities: t.sequence[t.float64] = field(default_factory=list)
    accelerations: t.sequence[t.float64] = field(default_factory=list)
    effort: t.sequence[t.float64] = field(default_factory=list)
    time_from_start: Duration = field(default_factory=Duration)


@dataclass
class JointTrajectory(IdlStruct, typename="trajectory_msgs::msg::dds_::JointTrajectory_"):
    """trajectory_msgs/JointTrajectory."""

    header: Header = field(default_factory=Header)
    joint_names: t.sequence[str] = field(default_factory=list)
    points: t.sequence[JointTrajectoryPoint] = field(default_factory=list)


# ---------------------------------------------------------------- baxter_core_msgs


@dataclass
class JointCommand(IdlStruct, typename="baxter_core_msgs::msg::dds_::JointCommand_"):
    """baxter_core_msgs/JointCommand; `names` and `command` have equal length."""

    POSITION_MODE = 1
    VELOCITY_MODE = 2
    TORQUE_MODE = 3
    RAW_POSITION_MODE = 4

    mode: t.int32 = 1
    command: t.sequence[t.float64] = field(default_factory=list)
    names: t.sequence[str] = field(default_factory=list)


# ------------------------------------------------------------------------ hsmm_msgs


@dataclass
class HsmmModel(IdlStruct, typename="hsmm_msgs::msg::dds_::HsmmModel_"):
    """hsmm_msgs/HsmmModel (msgs/hsmm_msgs/msg/HsmmModel.msg)."""

    stamp: Time = field(default_factory=Time)
    model_id: str = ""
    revision: t.uint64 = 0
    dt: t.float64 = 0.0
    dimension_names: t.sequence[str] = field(default_factory=list)
    distance_threshold: t.float64 = 0.0
    covariance_regularizer: t.float64 = 0.0
    priors: t.sequence[t.float64] = field(default_factory=list)
    initial: t.sequence[t.float64] = field(default_factory=list)
    means: t.sequence[t.float64] = field(default_factory=list)
    covariances: t.sequence[t.float64] = field(default_factory=list)
    transition_from: t.sequence[t.uint32] = field(default_factory=list)
    transition_to: t.sequence[t.uint32] = field(default_factory=list)
    transition_probabilities: t.sequence[t.float64] = field(default_factory=list)
    end_probabilities: t.sequence[t.float64] = field(default_factory=list)
    duration_counts: t.sequence[t.uint64] = field(default_factory=list)
    duration_means: t.sequence[t.float64] = field(default_factory=list)
    duration_variances: t.sequence[t.float64] = field(default_factory=list)
    goal_names: t.sequence[str] = field(default_factory=list)


def sparse_transitions(dense):
    """The message's `(transition_from, transition_to, transition_probabilities)`
    of a K×K transition matrix (nested lists or an array): its non-zero a_ij in
    row-major order, as `msgs::convert` sends them."""
    frm, to, p = [], [], []
    for i, row in enumerate(dense):
        for j, a in enumerate(row):
            if a != 0.0:
                frm.append(i)
                to.append(j)
                p.append(float(a))
    return frm, to, p


def set_transitions(msg, dense):
    """Sets the sparse transitions of an HsmmModel `msg` from a K×K matrix."""
    msg.transition_from, msg.transition_to, msg.transition_probabilities = \
        sparse_transitions(dense)
    return msg


def dense_transitions(msg):
    """The K×K transition matrix (nested lists; K = len(priors)) of an HsmmModel
    sample or of a dict with its field names; no validation beyond the indexing."""
    get = msg.get if isinstance(msg, dict) else (lambda f: getattr(msg, f))
    k = len(get("priors"))
    a = [[0.0] * k for _ in range(k)]
    for i, j, p in zip(get("transition_from"), get("transition_to"),
                       get("transition_probabilities")):
        a[i][j] = float(p)
    return a


@dataclass
class RemoteStatus(IdlStruct, typename="hsmm_msgs::msg::dds_::RemoteStatus_"):
    """hsmm_msgs/RemoteStatus (msgs/hsmm_msgs/msg/RemoteStatus.msg)."""

    MODE_WAITING = 0
    MODE_TELEOP = 1
    MODE_AUTONOMOUS = 2
    MODE_HOLD = 3

    stamp: Time = field(default_factory=Time)
    mode: t.uint8 = 0
    model_id: str = ""
    revision: t.uint64 = 0
    current_state: t.int32 = -1
    since_heartbeat: t.float64 = -1.0
    goal_state: t.int32 = -1
    goal_probability: t.float64 = 0.0
    goal_explicit: bool = False
    reason: str = ""



# ---------------------------------------------- geometry_msgs, visualization_msgs
# (Jazzy's .msg files; the Rust side is msgs/src/{geometry,visualization}_msgs.rs.)


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    """geometry_msgs/Point."""

    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    """geometry_msgs/Quaternion (the .msg's default is the identity)."""

    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0
    w: t.float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    """geometry_msgs/Pose."""

    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    """geometry_msgs/Vector3."""

    x: t.float64 = 0.0
    y: t.float64 = 0.0
    z: t.float64 = 0.0


@dataclass
class ColorRGBA(IdlStruct, typename="std_msgs::msg::dds_::ColorRGBA_"):
    """std_msgs/ColorRGBA."""

    r: t.float32 = 0.0
    g: t.float32 = 0.0
    b: t.float32 = 0.0
    a: t.float32 = 0.0


@dataclass
class CompressedImage(IdlStruct, typename="sensor_msgs::msg::dds_::CompressedImage_"):
    """sensor_msgs/CompressedImage."""

    header: Header = field(default_factory=Header)
    format: str = ""
    data: t.sequence[t.uint8] = field(default_factory=list)


@dataclass
class UVCoordinate(IdlStruct, typename="visualization_msgs::msg::dds_::UVCoordinate_"):
    """visualization_msgs/UVCoordinate."""

    u: t.float32 = 0.0
    v: t.float32 = 0.0


@dataclass
class MeshFile(IdlStruct, typename="visualization_msgs::msg::dds_::MeshFile_"):
    """visualization_msgs/MeshFile."""

    filename: str = ""
    data: t.sequence[t.uint8] = field(default_factory=list)


@dataclass
class Marker(IdlStruct, typename="visualization_msgs::msg::dds_::Marker_"):
    """visualization_msgs/Marker of Jazzy (with the texture and mesh fields)."""

    ARROW = 0
    CUBE = 1
    SPHERE = 2
    CYLINDER = 3
    LINE_STRIP = 4
    LINE_LIST = 5
    SPHERE_LIST = 7
    TEXT_VIEW_FACING = 9
    ADD = 0
    DELETE = 2
    DELETEALL = 3

    header: Header = field(default_factory=Header)
    ns: str = ""
    id: t.int32 = 0
    type: t.int32 = 0
    action: t.int32 = 0
    pose: Pose = field(default_factory=Pose)
    scale: Vector3 = field(default_factory=Vector3)
    color: ColorRGBA = field(default_factory=ColorRGBA)
    lifetime: Duration = field(default_factory=Duration)
    frame_locked: bool = False
    points: t.sequence[Point] = field(default_factory=list)
    colors: t.sequence[ColorRGBA] = field(default_factory=list)
    texture_resource: str = ""
    texture: CompressedImage = field(default_factory=CompressedImage)
    uv_coordinates: t.sequence[UVCoordinate] = field(default_factory=list)
    text: str = ""
    mesh_resource: str = ""
    mesh_file: MeshFile = field(default_factory=MeshFile)
    mesh_use_embedded_materials: bool = False


@dataclass
class MarkerArray(IdlStruct, typename="visualization_msgs::msg::dds_::MarkerArray_"):
    """visualization_msgs/MarkerArray."""

    markers: t.sequence[Marker] = field(default_factory=list)


# ------------------------------------------------------------------------------ QoS

_XCDR1 = Policy.DataRepresentation(use_cdrv0_representation=True)


def ros_default() -> Qos:
    """ROS 2 topic default: reliable, keep-last 10, volatile."""
    return Qos(
        Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(10),
        _XCDR1,
    )


def deep(depth: int = 1000) -> Qos:
    """ROS default but keep-last `depth`: a reader that keeps every sample of a 100 Hz
    stream while the thread taking them is starved for seconds (a test's record)."""
    return Qos(
        Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(depth),
        _XCDR1,
    )


def latched() -> Qos:
    """A "latched" topic (the model): reliable, transient-local, keep-last 1."""
    return Qos(
        Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(1),
        _XCDR1,
    )


def freshest() -> Qos:
    """A reader of a stream where only the newest sample matters (the remote's
    heartbeat and teleop-command readers): best-effort, volatile, keep-last 1. Matches
    reliable and best-effort writers; a lost sample never holds back the next."""
    return Qos(
        Policy.Reliability.BestEffort,
        Policy.Durability.Volatile,
        Policy.History.KeepLast(1),
        _XCDR1,
    )


def humble_topic_pub() -> Qos:
    """What `ros2 topic pub` uses on Humble: reliable, transient-local, depth 1."""
    return latched()


def jazzy_topic_pub() -> Qos:
    """What `ros2 topic pub` uses on Jazzy: reliable, volatile, depth 10."""
    return ros_default()


# -------------------------------------------------------------------------- helpers


def participant(domain_id: int) -> DomainParticipant:
    """A DDS participant on `domain_id` (a ROS 2 `ROS_DOMAIN_ID`)."""
    return DomainParticipant(domain_id)


def dds_topic_name(ros_topic: str) -> str:
    """`/robot/joint_states` -> `rt/robot/joint_states`."""
    return "rt/" + ros_topic.lstrip("/")


def writer(dp: DomainParticipant, ros_topic: str, msg_type: type,
           qos: Optional[Qos] = None) -> DataWriter:
    """A writer of `msg_type` on the ROS topic `ros_topic` (default QoS: ROS default)."""
    qos = qos or ros_default()
    topic = Topic(dp, dds_topic_name(ros_topic), msg_type, qos=qos)
    return DataWriter(dp, topic, qos=qos)


def reader(dp: DomainParticipant, ros_topic: str, msg_type: type,
           qos: Optional[Qos] = None) -> DataReader:
    """A reader of `msg_type` on the ROS topic `ros_topic` (default QoS: ROS default)."""
    qos = qos or ros_default()
    topic = Topic(dp, dds_topic_name(ros_topic), msg_type, qos=qos)
    return DataReader(dp, topic, qos=qos)


def take(rdr: DataReader, n: int = 256) -> list:
    """Up to `n` pending samples of `rdr`, without blocking, leaving out the
    data-less samples DDS delivers when a writer goes away."""
    return [s for s in rdr.take(N=n) if not isinstance(s, InvalidSample)]


def stamp_from_ns(ns: int) -> Time:
    """A builtin_interfaces/Time from nanoseconds since the epoch."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def now_stamp() -> Time:
    """The current wall-clock time as builtin_interfaces/Time (what ROS 2 nodes stamp)."""
    return stamp_from_ns(time.time_ns())


def stamp_to_sec(stamp: Time) -> float:
    """builtin_interfaces/Time (or Duration) in seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def duration_from_sec(seconds: float) -> Duration:
    """A builtin_interfaces/Duration from seconds (>= 0)."""
    ns = int(round(seconds * 1e9))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def close(entity) -> None:
    """Delete a DDS entity now (a participant takes its readers and writers with it),
    so peers see it leave instead of waiting for the garbage collector. Idempotent."""
    if entity is not None:
        entity.__del__()


class Collector:
    """Collects everything a reader receives, from a background thread, with the
    monotonic time of arrival: `samples` is a list of `(mono_ns, sample)`.

    (`DataReader.take_iter(timeout)` restarts its timeout on every sample, so it never
    returns while data flows; this polls instead, and `wait_for` has a deadline.)
    """

    def __init__(self, rdr: DataReader, poll_s: float = 0.002):
        self.reader = rdr
        self.samples = []
        self._poll = poll_s
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="collector", daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            got = take(self.reader)
            if got:
                now = time.monotonic_ns()
                with self._lock:
                    self.samples.extend((now, s) for s in got)
            else:
                self._stop.wait(self._poll)

    def values(self) -> list:
        """The samples received so far (without arrival times)."""
        with self._lock:
            return [s for _, s in self.samples]

    def wait_for(self, predicate, timeout: float) -> bool:
        """Wait until `predicate(values())` is true, at most `timeout` seconds."""
        deadline = time.monotonic() + timeout
        while True:
            if predicate(self.values()):
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
