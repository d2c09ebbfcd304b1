"""Wire conformance: the Rust `msgs` types and the Cyclone DDS types agree on bytes.

For every message type, the same values are built on both sides: in Python with the
hand-written `IdlStruct` classes of `tests/world/ros_types.py` (Cyclone's own XCDR1
serialiser), and in Rust by the `msgs` crate's `wire_codec` example (the
serialiser ros2-client publishes with), fed the same values as JSON. The test
asserts that

* both produce identical bytes (encapsulation header included),
* Rust decodes Cyclone's bytes to the same values (compared bit for bit), and
* Cyclone decodes Rust's bytes to the same values,

including empty sequences, long and non-ASCII strings, and extreme finite doubles.
Our own package `hsmm_msgs` is checked against Cyclone classes generated here from
the `.msg` files themselves (so the reference cannot drift from the definition);
a separate test checks that `ros_types.py`'s copies match those files too.
No DDS traffic: this is pure serialisation, so it needs no network namespace.

    .venv/bin/python -m pytest tests/test_wire_conformance.py
"""

import dataclasses
import json
import math
import os
import struct
import subprocess
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t

from world import ros_types as rt

REPO = Path(__file__).resolve().parent.parent
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
MSG_DIR = REPO / "msgs" / "hsmm_msgs" / "msg"

# .msg field types -> Cyclone IDL types (those our .msg files use).
_IDL = {"bool": bool, "uint8": t.uint8, "int32": t.int32, "uint32": t.uint32,
        "int64": t.int64, "uint64": t.uint64, "float64": t.float64, "string": str,
        "builtin_interfaces/Time": rt.Time, "builtin_interfaces/Duration": rt.Duration}
_DEFAULT = {bool: False, str: "", t.float64: 0.0}


def parse_msg(path: Path):
    """Fields `[(name, type, is_sequence)]` and constants `{name: int}` of a .msg file."""
    fields, constants = [], {}
    for line in path.read_text().splitlines():
        line = line.split("#")[0].strip()
        if not line:
            continue
        ty, rest = line.split(None, 1)
        if "=" in rest:
            name, value = rest.split("=", 1)
            constants[name.strip()] = int(value)
            continue
        seq = ty.endswith("[]")
        fields.append((rest.strip(), _IDL[ty[:-2] if seq else ty], seq))
    return fields, constants


def msg_class(package: str, path: Path):
    """A Cyclone `IdlStruct` dataclass built from a .msg file, like ros_types' own."""
    name = path.stem
    fields, constants = parse_msg(path)

    def body(ns):
        ns["__annotations__"] = {}
        for fname, base, seq in fields:
            if seq:
                ns["__annotations__"][fname] = t.sequence[base]
                ns[fname] = field(default_factory=list)
            elif isinstance(base, type) and issubclass(base, IdlStruct):
                ns["__annotations__"][fname] = base
                ns[fname] = field(default_factory=base)
            else:
                ns["__annotations__"][fname] = base
                ns[fname] = _DEFAULT.get(base, 0)
        ns.update(constants)

    typename = f"{package}::msg::dds_::{name}_"
    return dataclass(types.new_class(name, (IdlStruct,), {"typename": typename}, body))


HsmmModel = msg_class("hsmm_msgs", MSG_DIR / "HsmmModel.msg")
RemoteStatus = msg_class("hsmm_msgs", MSG_DIR / "RemoteStatus.msg")

# Doubles at the edges of the finite range, and ones whose sign or last bit matters.
EXTREME = [
    1.7976931348623157e308,  # largest finite
    -1.7976931348623157e308,
    2.2250738585072014e-308,  # smallest normal
    5e-324,  # smallest subnormal
    -5e-324,
    -0.0,
    0.0,
    1e300,
    0.1,
    math.pi,
    1.0 + 2.0**-52,  # 1 + ulp
    -123456789.98765433,
]


def type_name(obj) -> str:
    """ROS name from the DDS type name: `sensor_msgs::msg::dds_::JointState_` ->
    `sensor_msgs/JointState`."""
    pkg, _, _, name = type(obj).__idl_typename__.split("::")
    return f"{pkg}/{name.rstrip('_')}"


def to_json(obj):
    return dataclasses.asdict(obj)


def same(a, b) -> bool:
    """Structural equality with floats compared bit for bit (so -0.0 != 0.0)."""
    if isinstance(a, float) or isinstance(b, float):
        return struct.pack("<d", float(a)) == struct.pack("<d", float(b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


def baxter_names():
    names = [f"{side}_{j}" for side in ("left", "right")
             for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
    return names + ["head_pan", "l_gripper_l_finger_joint", "r_gripper_l_finger_joint"]


def hot_stab_model(k=14, d=7, seed=3):
    """A model-shaped message with arbitrary (not necessarily valid) values."""
    rng = np.random.default_rng(seed)
    return HsmmModel(
        stamp=rt.Time(sec=1_765_000_000, nanosec=123_456_789),
        model_id="0f8c2b1e-7d4a-4c3b-9e2f-5a6b7c8d9e0f",
        revision=2**64 - 1,
        dt=0.02,
        dimension_names=[f"left_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")][:d],
        distance_threshold=0.35,
        covariance_regularizer=1e-4,
        priors=rng.random(k).tolist(),
        initial=rng.random(k).tolist(),
        means=rng.normal(size=k * d).tolist(),
        covariances=rng.normal(size=k * d * (d + 1) // 2).tolist(),
        transition_from=[0, 0, 1, 2**32 - 1] + list(range(3, k)),
        transition_to=[1, 2, 0, 7] + list(range(4, k + 1)),
        transition_probabilities=rng.random(max(k + 1, 4)).tolist(),
        end_probabilities=rng.random(k).tolist(),
        duration_counts=[0, 1, 2**32, 2**63, 2**64 - 1] + list(range(k - 5)),
        duration_means=rng.random(k).tolist(),
        duration_variances=(EXTREME * 2)[:k],
    )


def cases():
    long = "x" * 10_000
    unicode = "base_ünïcødé_链接_🤖"
    return [
        # builtin_interfaces
        rt.Time(),
        rt.Time(sec=2**31 - 1, nanosec=2**32 - 1),
        rt.Time(sec=-(2**31), nanosec=999_999_999),
        rt.Duration(sec=-2, nanosec=500_000_000),
        # std_msgs
        rt.Header(),
        rt.Header(stamp=rt.Time(sec=1, nanosec=2), frame_id="base"),
        rt.Header(frame_id=long),
        rt.Header(frame_id=unicode),
        rt.Bool(data=True),
        rt.Bool(data=False),
        rt.Int32(data=-(2**31)),
        rt.Int32(data=2**31 - 1),
        rt.Int32(data=-1),
        # sensor_msgs
        rt.JointState(),
        rt.JointState(header=rt.Header(stamp=rt.Time(sec=5, nanosec=7), frame_id=""),
                      name=baxter_names(),
                      position=[0.1 * i for i in range(17)],
                      velocity=[-0.01 * i for i in range(17)],
                      effort=[]),
        rt.JointState(name=["a", "", long, unicode], position=EXTREME, velocity=[],
                      effort=[-0.0]),
        rt.JointState(position=[float(i) for i in range(5000)]),
        # trajectory_msgs
        rt.JointTrajectoryPoint(),
        rt.JointTrajectoryPoint(positions=EXTREME, velocities=[1.0], accelerations=[],
                                effort=[2.0, 3.0],
                                time_from_start=rt.Duration(sec=3, nanosec=1)),
        rt.JointTrajectory(),
        rt.JointTrajectory(joint_names=baxter_names()[:7], points=[]),
        rt.JointTrajectory(
            header=rt.Header(stamp=rt.Time(sec=9, nanosec=9), frame_id="world"),
            joint_names=baxter_names()[:7],
            points=[rt.JointTrajectoryPoint(
                positions=[0.01 * (i + j) for j in range(7)],
                velocities=[] if i % 2 else [0.5] * 7,
                time_from_start=rt.duration_from_sec(0.02 * i)) for i in range(50)]),
        rt.JointTrajectory(points=[rt.JointTrajectoryPoint(), rt.JointTrajectoryPoint()]),
        # baxter_core_msgs
        rt.JointCommand(),
        rt.JointCommand(mode=rt.JointCommand.VELOCITY_MODE, command=[0.1, -0.2],
                        names=["right_s0", "right_s1"]),
        rt.JointCommand(mode=rt.JointCommand.RAW_POSITION_MODE, command=EXTREME,
                        names=[str(i) for i in range(len(EXTREME))]),
        rt.JointCommand(mode=-7, command=[], names=[]),
        # hsmm_msgs
        HsmmModel(),
        hot_stab_model(),
        hot_stab_model(k=1, d=1, seed=4),
        RemoteStatus(),
        RemoteStatus(stamp=rt.Time(sec=1, nanosec=1), mode=RemoteStatus.MODE_AUTONOMOUS,
                        model_id="m", revision=17, current_state=13, since_heartbeat=0.25,
                        goal_state=13, goal_probability=0.875, goal_explicit=True),
        RemoteStatus(mode=255, revision=2**64 - 1, current_state=-(2**31),
                        since_heartbeat=-1.0, goal_state=2**31 - 1, goal_probability=5e-324),
    ]


class Codec:
    """The Rust `wire_codec` example, one process for the whole module."""

    def __init__(self):
        subprocess.run(["cargo", "build", "-q", "-p", "msgs", "--example", "wire_codec"],
                       cwd=REPO, check=True)
        self.proc = subprocess.Popen([str(TARGET / "debug" / "examples" / "wire_codec")],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def ask(self, request: dict) -> dict:
        self.proc.stdin.write(json.dumps(request) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        assert line, "wire_codec exited"
        return json.loads(line)

    def encode(self, obj) -> bytes:
        reply = self.ask({"op": "encode", "type": type_name(obj), "value": to_json(obj)})
        assert "hex" in reply, reply
        return bytes.fromhex(reply["hex"])

    def decode(self, type_: str, data: bytes) -> dict:
        return self.ask({"op": "decode", "type": type_, "hex": data.hex()})

    def close(self):
        self.proc.stdin.close()
        assert self.proc.wait(timeout=10) == 0


@pytest.fixture(scope="module")
def codec():
    c = Codec()
    yield c
    c.close()


CASES = cases()


@pytest.mark.parametrize("obj", CASES, ids=[f"{i}-{type(c).__name__}" for i, c in enumerate(CASES)])
def test_same_bytes_both_ways(codec, obj):
    cyclone = obj.serialize()
    rust = codec.encode(obj)
    assert rust[:4] == b"\x00\x01\x00\x00", "ros2-client writes CDR_LE, options 0"
    assert rust.hex() == cyclone.hex()

    # Rust reads Cyclone's bytes.
    reply = codec.decode(type_name(obj), cyclone)
    assert "value" in reply, reply
    assert same(reply["value"], to_json(obj))

    # Cyclone reads Rust's bytes.
    back = type(obj).deserialize(rust)
    assert same(to_json(back), to_json(obj))
    assert back.serialize() == cyclone


def test_every_message_type_is_covered():
    names = {type(c).__name__ for c in CASES}
    assert names == {"Time", "Duration", "Header", "Bool", "Int32", "JointState",
                     "JointTrajectoryPoint", "JointTrajectory", "JointCommand",
                     "HsmmModel", "RemoteStatus"}


@pytest.mark.parametrize("obj", [rt.Header(frame_id="base"), hot_stab_model(),
                                 rt.JointState(name=["a"], position=[1.0])],
                         ids=type_name)
def test_truncated_bytes_are_an_error_not_garbage(codec, obj):
    data = obj.serialize()
    for cut in (1, 2, 5, len(data) // 2):
        reply = codec.decode(type_name(obj), data[:-cut])
        assert "error" in reply, (cut, reply)


def test_xcdr2_is_refused(codec):
    # Cyclone's default for these types would be XCDR2 (00 07): RustDDS cannot
    # read it, so peers must be set to XCDR1 (ros_types does).
    data = rt.Int32(data=5).serialize(use_version_2=True)
    assert data[:2] != b"\x00\x01"
    reply = codec.decode("std_msgs/Int32", data)
    assert "error" in reply, reply


def test_codec_reports_bad_requests(codec):
    assert "error" in codec.ask({"op": "encode", "type": "no_pkg/Nope", "value": {}})
    assert "error" in codec.ask({"op": "encode", "type": "std_msgs/Int32",
                                 "value": {"data": 2**31}})
    assert "error" in codec.ask({"op": "decode", "type": "std_msgs/Int32", "hex": "zz"})


@pytest.mark.parametrize("ours", [HsmmModel, RemoteStatus], ids=lambda c: c.__name__)
def test_world_types_follow_our_msg_files(ours):
    """tests/world/ros_types.py's copy of an hsmm_msgs type has the .msg's fields,
    in order, with the same types, and the same constants."""
    theirs = getattr(rt, ours.__name__)
    assert theirs.__idl_typename__ == ours.__idl_typename__
    want = [(f.name, typing.get_type_hints(ours)[f.name]) for f in dataclasses.fields(ours)]
    got = [(f.name, typing.get_type_hints(theirs)[f.name]) for f in dataclasses.fields(theirs)]
    assert [n for n, _ in got] == [n for n, _ in want], (
        f"ros_types.{ours.__name__} does not follow msgs/hsmm_msgs/msg/{ours.__name__}.msg")
    assert got == want
    _, constants = parse_msg(MSG_DIR / f"{ours.__name__}.msg")
    for name, value in constants.items():
        assert getattr(theirs, name) == value, name
