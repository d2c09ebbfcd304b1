"""A recording of a run, the way `ros2 bag record -s mcap` leaves it: every
message of the run's topics, received by a Cyclone DDS peer and written to an
MCAP file by PyPI's `mcap` writer (Foxglove's), one channel per topic, ROS 2
CDR messages (`cdr`: the encapsulation header and the XCDR1 bytes, as rmw hands
them to rosbag2) and `ros2msg` schemas (the concatenated `.msg` texts, each
dependency after a line of 80 `=` and `MSG: pkg/Type`).

The schemas are derived from the same hand-written `ros_types` classes that
decode the wire (field order is the CDR layout; constants are left out, a
reader needs none), so what a reader decodes with the schema is what the peer
received. `hsmm learn --bag` and `tests/world/bagfile.py`'s reader read it.

    python -m world.recorder --domain 42 --out run.mcap [--topic /robot/joint_states ...]

SIGTERM or SIGINT ends it: the file is finished (summary, footer) and the
message count of every topic is printed as one JSON line on stdout.
"""

import argparse
import json
import signal
import sys
import threading
import time
import typing

from cyclonedds.core import Policy, Qos
from cyclonedds.idl import IdlStruct
from cyclonedds.util import duration

from . import ros_types as rt

SEP = "\n" + "=" * 80 + "\n"

# Topic -> (type, QoS kind). "latched": reliable, transient-local (the model and
# its markers: a recorder started late still gets the last one); "stream":
# best-effort (matches reliable and best-effort writers; high rate);
# "reliable": reliable, volatile.
TOPICS = {
    "/robot/joint_states": (rt.JointState, "stream"),
    "/robot/limb/left/joint_command": (rt.JointCommand, "stream"),
    "/robot/limb/right/joint_command": (rt.JointCommand, "stream"),
    "/teleop/command": (rt.JointState, "stream"),
    "/teleop/heartbeat": (rt.Header, "stream"),
    "/hsmm/model": (rt.HsmmModel, "latched"),
    "/hsmm/markers": (rt.MarkerArray, "latched"),
    "/remote/markers": (rt.MarkerArray, "reliable"),
    "/remote/status": (rt.RemoteStatus, "reliable"),
    "/remote/goal": (rt.Int32, "reliable"),
    "/operator/recording": (rt.Bool, "reliable"),
    "/operator/demonstration": (rt.JointTrajectory, "reliable"),
}

_DEPTH = 1000


def qos(kind: str) -> Qos:
    """The reader QoS of a topic kind (see `TOPICS`)."""
    xcdr1 = Policy.DataRepresentation(use_cdrv0_representation=True)
    if kind == "stream":
        return Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile,
                   Policy.History.KeepLast(_DEPTH), xcdr1)
    durability = Policy.Durability.TransientLocal if kind == "latched" else Policy.Durability.Volatile
    return Qos(Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)), durability,
               Policy.History.KeepLast(_DEPTH), xcdr1)


def ros_name(cls) -> str:
    """`pkg/msg/Type` of a `ros_types` class (its DDS name `pkg::msg::dds_::Type_`)."""
    pkg, _, _, name = cls.__idl_typename__.split("::")
    return f"{pkg}/msg/{name.rstrip('_')}"


def _field_type(hint, deps):
    """The `.msg` type of one annotation; nested message classes go to `deps`."""
    if isinstance(hint, type) and issubclass(hint, IdlStruct):
        deps.append(hint)
        return ros_name(hint).replace("/msg/", "/")
    if hint is str:
        return "string"
    if hint is bool:
        return "bool"
    if typing.get_origin(hint) is typing.Annotated:
        base, meta = typing.get_args(hint)[0], typing.get_args(hint)[1]
        if isinstance(meta, str):
            return meta
        if typing.get_origin(base) in (typing.Sequence, list) or "sequence" in type(meta).__name__:
            inner = typing.get_args(base)[0]
            return _field_type(inner, deps) + "[]"
    raise ValueError(f"no .msg type for the annotation {hint!r}")


def _own_text(cls, deps):
    hints = typing.get_type_hints(cls, include_extras=True)
    return "".join(f"{_field_type(h, deps)} {name}\n" for name, h in hints.items())


def schema(cls) -> str:
    """The `ros2msg` schema text of `cls`: its fields, then every message type
    it uses (depth first, each once) as `MSG: pkg/Type` sections."""
    deps = []
    text = _own_text(cls, deps)
    seen = {cls}
    while deps:
        dep = deps.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        text += SEP + "MSG: " + ros_name(dep).replace("/msg/", "/") + "\n" + _own_text(dep, deps)
    return text


class Recorder:
    """Readers of `topics` on `domain_id`, written to `path` from one thread."""

    def __init__(self, domain_id, path, topics=None, poll_s=0.002):
        from mcap.writer import CompressionType, Writer
        self.topics = {t: TOPICS[t] for t in (topics or TOPICS)}
        self.file = open(path, "wb")
        self.writer = Writer(self.file, compression=CompressionType.ZSTD)
        self.writer.start(profile="ros2", library="hsmm-teleop tests/world/recorder.py")
        self.dp = rt.participant(domain_id)
        self.readers, self.channels, self.counts = {}, {}, {}
        schemas = {}
        for topic, (cls, kind) in self.topics.items():
            if cls not in schemas:
                schemas[cls] = self.writer.register_schema(
                    name=ros_name(cls), encoding="ros2msg", data=schema(cls).encode())
            self.channels[topic] = self.writer.register_channel(
                topic=topic, message_encoding="cdr", schema_id=schemas[cls],
                metadata={"offered_qos_profiles": "", "topic_type_hash": ""})
            self.readers[topic] = rt.reader(self.dp, topic, cls, qos(kind))
            self.counts[topic] = 0
        self._poll = poll_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="recorder", daemon=True)

    def start(self):
        self._thread.start()
        return self

    def _run(self):
        while not self._stop.is_set():
            got = False
            for topic, rdr in self.readers.items():
                for sample in rt.take(rdr):
                    now = time.time_ns()
                    self.writer.add_message(channel_id=self.channels[topic], log_time=now,
                                            publish_time=now, sequence=self.counts[topic],
                                            data=sample.serialize())
                    self.counts[topic] += 1
                    got = True
            if not got:
                self._stop.wait(self._poll)

    def stop(self):
        """Stop reading, finish the file; the message count of every topic."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=10)
        self.writer.finish()
        self.file.close()
        rt.close(self.dp)
        return dict(self.counts)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m world.recorder", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--domain", type=int, required=True)
    parser.add_argument("--out", required=True)
    parser.add_argument("--topic", action="append", choices=sorted(TOPICS),
                        help="a topic to record (default: all of them)")
    args = parser.parse_args(argv)
    done = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: done.set())
    rec = Recorder(args.domain, args.out, args.topic).start()
    print(f"recording {len(rec.topics)} topics to {args.out}", file=sys.stderr, flush=True)
    while not done.wait(0.5):
        pass
    print(json.dumps(rec.stop()), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
