"""`hsmm learn --bag`: learning from ROS 2 recordings (MCAP) written by an
independent writer (`mcap` / `mcap-ros2-support` from PyPI).

* the model learned from a recording equals, byte for byte, the model file
  operator_node saves when it receives the same messages live over DDS (a
  scenario in a private network namespace, `tests/isolated.sh`: a Cyclone peer
  publishes the joint states and the recording gate and records them, as `ros2
  bag record` would, at the same moments);
* a recording with a missing schema, a wrong encoding, a truncated chunk or a CRC
  error is refused with a one-line error naming the channel or the offset, and
  no model file is written.

    tests/isolated.sh env .venv/bin/python -m pytest -q -p no:cacheprovider tests/test_bag_learn.py
"""

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
HSMM = TARGET / "debug" / "hsmm"
NODE = TARGET / "debug" / "operator_node"
ISOLATED = HERE / "isolated.sh"
CONFIG = REPO / "config" / "operator_node.yaml"
BASE_NS = 1_766_000_000_000_000_000  # a fixed day in December 2025

from world import bagfile  # noqa: E402


def learn_bag(bag, out, *extra):
    return subprocess.run([str(HSMM), "learn", "--bag", str(bag), "--params-file", str(CONFIG),
                           "-p", "seed:=7", "--out", str(out), *map(str, extra)],
                          capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def binaries():
    subprocess.run(["cargo", "build", "-q", "-p", "operator_node", "-p", "hsmm", "--bins"],
                   cwd=REPO, check=True)


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    path = tmp_path_factory.mktemp("bag") / "session.mcap"
    counts = bagfile.write_session(path, BASE_NS)
    return path, counts


def test_a_python_written_recording_is_learned(binaries, good, tmp_path):
    path, counts = good
    out = tmp_path / "model.json"
    r = learn_bag(path, out)
    assert r.returncode == 0, r.stderr
    model = json.loads(out.read_text())
    assert model["dimension_names"] == bagfile.LEFT
    assert "learned 3 demonstrations" in r.stderr, r.stderr
    n = counts["/robot/joint_states"]
    assert f"from {n} joint states" in r.stderr, r.stderr
    assert len(model["priors"]) >= 3
    # Two of the three reaches go to the same place: at most two goals.
    ends = [i for i, e in enumerate(model["end_probabilities"]) if e > 0]
    assert 1 <= len(ends) <= 2, ends
    # Learning twice gives the same bytes.
    again = tmp_path / "again.json"
    assert learn_bag(path, again).returncode == 0
    assert again.read_bytes() == out.read_bytes()


def raw_messages(path):
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        return [(c.topic, s.name, m.log_time, m.data)
                for s, c, m in make_reader(f).iter_messages()]


def rewrite(src, dst, *, schema_encoding="ros2msg", message_encoding="cdr", no_schema_for=None,
            compression="zstd"):
    """The messages of `src` written again with the low-level writer, with one
    thing changed."""
    from mcap.writer import CompressionType, Writer
    msgs = raw_messages(src)
    with open(dst, "wb") as f:
        w = Writer(f, compression={"zstd": CompressionType.ZSTD,
                                   "none": CompressionType.NONE}[compression])
        w.start(profile="ros2", library="test")
        channels = {}
        for topic, datatype, _, _ in msgs:
            if topic in channels:
                continue
            if topic == no_schema_for:
                schema = 0
            else:
                schema = w.register_schema(datatype, schema_encoding,
                                           bagfile.DEFS[datatype].encode())
            enc = message_encoding if topic == "/robot/joint_states" else "cdr"
            channels[topic] = w.register_channel(topic, enc, schema)
        for topic, _, t, data in msgs:
            w.add_message(channels[topic], t, data, t)
        w.finish()


def refused(binaries, path, tmp_path, *needles):
    out = tmp_path / "model.json"
    r = learn_bag(path, out)
    assert r.returncode != 0, r.stderr
    line = r.stderr.strip()
    assert "\n" not in line, line
    for n in needles:
        assert n in line, line
    assert not out.exists(), "a model was written from a refused recording"
    return line


def test_a_channel_without_schema_is_refused(binaries, good, tmp_path):
    bad = tmp_path / "noschema.mcap"
    rewrite(good[0], bad, no_schema_for="/robot/joint_states")
    refused(binaries, bad, tmp_path, "/robot/joint_states", "has no schema",
            "sensor_msgs/msg/JointState")


def test_a_wrong_message_encoding_is_refused(binaries, good, tmp_path):
    bad = tmp_path / "json.mcap"
    rewrite(good[0], bad, message_encoding="json")
    refused(binaries, bad, tmp_path, "/robot/joint_states", "message encoding", '"json"')


def test_a_wrong_schema_encoding_is_refused(binaries, good, tmp_path):
    bad = tmp_path / "ros2idl.mcap"
    rewrite(good[0], bad, schema_encoding="ros2idl")
    refused(binaries, bad, tmp_path, "/operator/recording", "schema encoding", "ros2idl")


def chunk_offsets(path):
    """Byte offsets of the chunk records (opcode 0x06), walking the records."""
    data = path.read_bytes()
    offsets, at = [], 8
    while at + 9 <= len(data):
        op = data[at]
        length = int.from_bytes(data[at + 1:at + 9], "little")
        if op == 0x06:
            offsets.append(at)
        if op == 0x02:
            break
        at += 9 + length
    return data, offsets


def test_a_truncated_chunk_is_refused_naming_its_offset(binaries, tmp_path):
    path = tmp_path / "small-chunks.mcap"
    bagfile.write_session(path, BASE_NS, chunk_size=64 * 1024)
    data, chunks = chunk_offsets(path)
    assert len(chunks) >= 3
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:chunks[2] + 500])  # in the middle of the third chunk
    refused(binaries, cut, tmp_path, f"truncated at offset {chunks[2]}", "runs past the end")


def test_a_crc_error_is_refused_naming_the_chunk(binaries, tmp_path):
    path = tmp_path / "plain.mcap"
    bagfile.write_session(path, BASE_NS, compression="none", chunk_size=64 * 1024)
    data, chunks = chunk_offsets(path)
    damaged = bytearray(data)
    damaged[chunks[1] + 4000] ^= 0x01  # one bit of a joint position
    bad = tmp_path / "crc.mcap"
    bad.write_bytes(bytes(damaged))
    refused(binaries, bad, tmp_path, "CRC error in the chunk", f"at offset {chunks[1]}")


def test_not_an_mcap_file_is_refused(binaries, tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"#ROSBAG V2.0\n" + bytes(100))
    refused(binaries, bad, tmp_path, "not an MCAP file")


def test_a_recording_without_the_joint_states_topic_names_the_topics(binaries, good, tmp_path):
    out = tmp_path / "m.json"
    r = learn_bag(good[0], out, "--joint-states", "/robot/other")
    assert r.returncode != 0
    assert "no channel of /robot/other" in r.stderr and "/robot/joint_states" in r.stderr, r.stderr
    assert not out.exists()


# ------------------------------------------- live over DDS (inside a namespace)


def live_equals_bag(domain):
    """Publishes the session over DDS to operator_node and records it; the node's
    saved model file and `hsmm learn --bag` of the recording are the same bytes."""
    from world import ros_types as rt
    work = Path(tempfile.mkdtemp(prefix="bag-live-"))
    model_file = work / "model.json"
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), NO_COLOR="1",
               RUST_LOG="info,rustdds=warn,ros2_client=error")
    log = open(work / "node.log", "w")
    node = subprocess.Popen([str(NODE), "--model-file", str(model_file), "--fresh",
                             "--seed", "7", "--params-file", str(CONFIG)],
                            stdout=log, stderr=subprocess.STDOUT, env=env)
    dp = rt.participant(domain)
    states = rt.writer(dp, "/robot/joint_states", rt.JointState, rt.ros_default())
    gate = rt.writer(dp, "/operator/recording", rt.Bool, rt.ros_default())
    deadline = time.monotonic() + 60
    while not (states.get_matched_subscriptions() and gate.get_matched_subscriptions()):
        assert node.poll() is None, (work / "node.log").read_text()
        assert time.monotonic() < deadline, "the node's subscriptions never matched"
        time.sleep(0.05)
    rec = bagfile.Recorder(work / "live.mcap")
    start_wall, start_mono = time.time_ns(), time.monotonic_ns()
    for item in bagfile.session():
        # Published at its nominal time (the node checks stamps against its clock).
        while time.monotonic_ns() - start_mono < item[0]:
            time.sleep(0.0005)
        topic, datatype, msg = bagfile.materialise(item, start_wall)
        if topic == "/robot/joint_states":
            h = msg["header"]["stamp"]
            states.write(rt.JointState(
                header=rt.Header(stamp=rt.Time(sec=h["sec"], nanosec=h["nanosec"]), frame_id=""),
                name=msg["name"], position=msg["position"], velocity=msg["velocity"], effort=[]))
        else:
            gate.write(rt.Bool(data=msg["data"]))
        rec.write(topic, datatype, msg, time.time_ns())
    rec.close()
    time.sleep(1.0)  # the last messages reach the node
    node.send_signal(2)
    assert node.wait(timeout=60) == 0, (work / "node.log").read_text()[-3000:]
    log.close()
    text = (work / "node.log").read_text()
    assert text.count("demonstration learned") == 3, text[-3000:]
    out = work / "bag-model.json"
    r = learn_bag(work / "live.mcap", out)
    assert r.returncode == 0, r.stderr
    live, bag = model_file.read_bytes(), out.read_bytes()
    assert live == bag, (
        f"the bag's model differs from the live one ({len(bag)} vs {len(live)} bytes)\n"
        f"{r.stderr}\n{text[-2000:]}")
    print(f"live and bag models equal: {len(live)} bytes, "
          f"{len(json.loads(live)['priors'])} states; {r.stderr.strip()}")
    rt.close(dp)


SCENARIOS = {"live_equals_bag": (live_equals_bag, 83, 240)}


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_live_over_dds_equals_the_recording(binaries, name):
    _, domain, timeout = SCENARIOS[name]
    env = dict(os.environ, PYTHONPATH=str(HERE))
    proc = subprocess.run([str(ISOLATED), sys.executable, str(Path(__file__).resolve()),
                           name, "--domain", str(domain)],
                          capture_output=True, text=True, timeout=timeout, env=env, cwd=REPO)
    if proc.returncode == 97:
        pytest.fail(f"no private network namespace, refusing to run DDS: {proc.stderr}")
    assert proc.returncode == 0, (
        f"scenario {name} failed (exit {proc.returncode})\n"
        f"--- stdout\n{proc.stdout[-6000:]}\n--- stderr\n{proc.stderr[-6000:]}")
    print(proc.stdout)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", choices=sorted(SCENARIOS))
    parser.add_argument("--domain", type=int, required=True)
    args = parser.parse_args()
    interfaces = [name for _, name in socket.if_nameindex()]
    if interfaces != ["lo"]:
        print(f"refusing to run DDS outside a private namespace (interfaces {interfaces})",
              file=sys.stderr)
        sys.exit(97)
    SCENARIOS[args.scenario][0](args.domain)


if __name__ == "__main__":
    main()
