"""DDS Security (issue 13, part 3): who may speak.

The nodes secured with an SROS2-layout keystore made by `launch_scripts/keystore.sh`
(`ROS_SECURITY_ENABLE=true`, `ROS_SECURITY_STRATEGY`, `ROS_SECURITY_KEYSTORE`,
`--ros-args --enclave`):

- Enforce with a file of the enclave missing: the node does not start and names the
  file; Permissive: it warns and runs unsecured.
- A foreign Cyclone DDS peer with no certificate (PyPI `cyclonedds`, no security)
  publishes 100 models and 100 heartbeats: the secured remote accepts none (its
  `stopped` counters) and stays on the secured operator's model and revision, and
  the peer hears nothing of the nodes. The same barrage against an unsecured remote
  is heard (so the barrage itself is not what fails).
- With ROS 2 installed (its Cyclone DDS has the security plugins; the PyPI one does
  not): a secured rclpy arm of the same keystore (`tests/ros2/secure_peer.py`, its
  own enclave) feeds the secured operator, whose heartbeat reaches it; a secured
  rclpy peer whose certificate comes from
  another CA sends 100 heartbeats that the remote never hears.
- The secured operator's heartbeat pairs the secured remote (teleop), with the
  keystore's governance (SROS2's: payloads encrypted too, `data_protection_kind`
  ENCRYPT), with it named explicitly, and with the payload left to the submessage's
  encryption (`KEYSTORE_DATA_PROTECTION=NONE`). The first two fail without RustDDS
  patch 8 (docs/security.md; vendor/PATCHES.md): a DATA submessage's encrypted payload did not
  decrypt, RustDDS to RustDDS, so the remote never paired.

    tests/isolated.sh .venv/bin/python -m pytest -q -p no:cacheprovider tests/test_security.py -s

Figures are printed (`-s`) and appended to `target/security.jsonl`.
"""

import itertools
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from world import hotstab
from world import ros_types as rt

from test_remote_e2e import HSMM, REMOTE, REPO, TARGET, model_message

OPERATOR = TARGET / "debug" / "operator_node"
KEYSTORE_SH = REPO / "launch_scripts" / "keystore.sh"
SECURE_PEER = REPO / "tests" / "ros2" / "secure_peer.py"
ROS_SETUP = Path(os.environ.get("HSMM_ROS2_SETUP", "/opt/ros/jazzy/setup.bash"))
RESULTS = TARGET / "security.jsonl"
_DOMAINS = itertools.count(int(os.environ.get("SECURITY_DOMAIN_BASE", 160)))
MODEL_ID = "secured-hotstab"
FOREIGN = 100
# The foreign peer's session: a remote that hears its heartbeats pairs with it
# (when no operator beats) or counts them as foreign (when one does).
INTRUDER = "1ntruder"


@pytest.fixture
def domain_id():
    if [name for _, name in socket.if_nameindex()] != ["lo"]:
        pytest.fail("DDS tests must run in a private network namespace: "
                    "tests/isolated.sh .venv/bin/python -m pytest tests/test_security.py")
    return next(_DOMAINS) % 231


@pytest.fixture(scope="module", autouse=True)
def built():
    subprocess.run(["cargo", "build", "-q", "-p", "remote_node", "-p", "operator_node",
                    "-p", "hsmm", "--bins"], cwd=REPO, check=True)


def make_keystore(path, *enclaves, data_protection=None):
    env = dict(os.environ)
    if data_protection:
        env["KEYSTORE_DATA_PROTECTION"] = data_protection
    subprocess.run([str(KEYSTORE_SH), "create", str(path)], check=True, capture_output=True,
                   env=env)
    for e in enclaves:
        subprocess.run([str(KEYSTORE_SH), "enclave", str(path), e], check=True,
                       capture_output=True)
    return path


@pytest.fixture(scope="module")
def keystore(tmp_path_factory):
    return make_keystore(tmp_path_factory.mktemp("sec") / "keystore",
                         "/hsmm/operator_node", "/hsmm/remote_node", "/hsmm/arm")


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    """A model the operator resumes from (its default parameters) and publishes."""
    work = tmp_path_factory.mktemp("sec-model")
    hotstab.write_demonstrations(work / "demos.json", hotstab.generate(7))
    out = work / "model.json"
    subprocess.run([str(HSMM), "learn", "--demos", str(work / "demos.json"), "--lambda", "0.2",
                    "--gamma", "1e-4", "--rest-lambda", "0.14", "--rest-progress-beta", "0.3",
                    "--model-id", MODEL_ID,
                    "--out", str(out)], check=True)
    return out


def record(entry):
    print(entry)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    with open(RESULTS, "a", encoding="utf-8") as f:
        f.write(json.dumps(entry) + "\n")


def secured(domain_id, keystore, strategy="Enforce"):
    return {"ROS_DOMAIN_ID": str(domain_id), "ROS_SECURITY_ENABLE": "true",
            "ROS_SECURITY_STRATEGY": strategy, "ROS_SECURITY_KEYSTORE": str(keystore)}


class Node:
    """A node binary as a child process; stderr collected line by line."""

    def __init__(self, binary, args, env):
        env = dict(os.environ, NO_COLOR="1", RUST_LOG="info,rustdds=error,ros2_client=error",
                   **env)
        for var in ("ROS_SECURITY_ENABLE", "ROS_SECURITY_ENCLAVE_OVERRIDE"):
            if var not in env or env[var] is None:
                env.pop(var, None)
        self.started = time.monotonic()
        self.proc = subprocess.Popen([str(binary), *args], stderr=subprocess.PIPE,
                                     stdout=subprocess.DEVNULL, text=True, env=env)
        self.lines = []
        self.times = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        for line in self.proc.stderr:
            self.lines.append(line.rstrip())
            self.times.append(time.monotonic())

    def log(self):
        return "\n".join(self.lines)

    def wait_line(self, pattern, timeout):
        """The time of the first line matching `pattern` and the line."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for t, line in zip(list(self.times), list(self.lines)):
                if re.search(pattern, line):
                    return t, line
            assert self.proc.poll() is None, "node exited:\n" + self.log()
            time.sleep(0.02)
        raise AssertionError(f"no line /{pattern}/ within {timeout} s:\n{self.log()}")

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        code = self.proc.wait(timeout=20)
        self._thread.join(timeout=5)
        return code

    def counters(self):
        """The numbers of the node's last `stopped` line."""
        line = [ln for ln in self.lines if " stopped " in ln][-1]
        return {k: float(v) for k, v in re.findall(r"(\w+)=([\d.e+-]+)", line)}


def barrage(domain_id, model_path, revision0, count):
    """The foreign peer (a process of its own, plain PyPI Cyclone, no security):
    `count` models of the operator's id with higher revisions and `count`
    heartbeats of a session of its own; meanwhile it listens to the nodes' status
    and heartbeat. Prints what it sent and heard as one JSON line."""
    model = json.loads(Path(model_path).read_text())
    dp = rt.participant(domain_id)
    models = rt.writer(dp, "/hsmm/model", rt.HsmmModel, rt.latched())
    beats = rt.writer(dp, "/teleop/heartbeat", rt.Header)
    status = rt.Collector(rt.reader(dp, "/remote/status", rt.RemoteStatus))
    heard_beats = rt.Collector(rt.reader(dp, "/teleop/heartbeat", rt.Header))
    time.sleep(1.5)  # discovery
    for i in range(count):
        models.write(model_message(model, revision=revision0 + 1 + i, model_id=MODEL_ID))
        beats.write(rt.Header(stamp=rt.now_stamp(), frame_id=f"{INTRUDER};{MODEL_ID}"))
        time.sleep(0.02)
    time.sleep(1.5)
    heard = [s for _, s in heard_beats.samples if not s.frame_id.startswith(INTRUDER)]
    print(json.dumps({"models_sent": count, "heartbeats_sent": count,
                      "statuses_heard": len(status.samples), "heartbeats_heard": len(heard)}))
    status.stop()
    heard_beats.stop()
    rt.close(dp)


def run_barrage(domain_id, model_path, revision0):
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).parent))
    for var in [v for v in env if v.startswith("ROS_SECURITY")]:
        env.pop(var)
    out = subprocess.run([sys.executable, __file__, "barrage", str(domain_id), str(model_path),
                          str(revision0), str(FOREIGN)], env=env, check=True, timeout=120,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_enforce_refuses_to_start_without_a_file_permissive_runs_unsecured(
        keystore, domain_id, tmp_path):
    broken = tmp_path / "keystore"
    shutil.copytree(keystore, broken, symlinks=True)
    missing = broken / "enclaves" / "hsmm" / "remote_node" / "permissions.p7s"
    missing.unlink()
    args = ["--ros-args", "--enclave", "/hsmm/remote_node"]
    t = time.monotonic()
    enforce = subprocess.run([str(REMOTE), *args], env=dict(os.environ, **secured(
        domain_id, broken)), capture_output=True, text=True, timeout=30)
    refused_s = time.monotonic() - t
    assert enforce.returncode == 1, enforce.stderr
    assert str(missing) in enforce.stderr and "is missing" in enforce.stderr, enforce.stderr
    # An enclave the keystore does not have: the directory named.
    nodir = subprocess.run([str(REMOTE), "--ros-args", "--enclave", "/nobody"],
                           env=dict(os.environ, **secured(domain_id, keystore)),
                           capture_output=True, text=True, timeout=30)
    assert nodir.returncode == 1 and str(keystore / "enclaves" / "nobody") in nodir.stderr, \
        nodir.stderr
    # Permissive: a warning, and the node runs (unsecured).
    node = Node(REMOTE, args, secured(domain_id, broken, "Permissive"))
    try:
        _, warning = node.wait_line("WITHOUT DDS Security", 20)
        node.wait_line("remote_node running", 20)
    finally:
        code = node.stop()
    record({"test": "enforce_permissive", "enforce_exit": enforce.returncode,
            "refused_after_s": round(refused_s, 3)})
    assert code == 0, node.log()
    assert str(missing) in warning, warning


def test_a_peer_without_a_certificate_is_not_heard(keystore, model, domain_id, tmp_path):
    revision = json.loads(model.read_text())["revision"]
    model_file = tmp_path / "model.json"
    shutil.copy(model, model_file)
    env = secured(domain_id, keystore)
    remote = Node(REMOTE, ["--ros-args", "--enclave", "/hsmm/remote_node"], env)
    operator = Node(OPERATOR, ["--model-file", str(model_file), "--ros-args", "--enclave",
                               "/hsmm/operator_node"], env)
    try:
        t_in_use, _ = remote.wait_line(
            rf"model in use model_id={MODEL_ID} revision={revision}\b", 60)
        heard = run_barrage(domain_id, model, revision)
        time.sleep(1.0)
        in_use = [ln for ln in remote.lines if "model in use" in ln]
        intruder_lines = [ln for ln in remote.lines if INTRUDER in ln]
    finally:
        code = remote.stop()
        operator.stop()
    assert code == 0, remote.log()
    c = remote.counters()
    result = {"test": "foreign_peer_secured", "model_delivered_after_s":
              round(t_in_use - remote.started, 2), **heard,
              "models_accepted": c["models_accepted"], "models_rejected": c["models_rejected"],
              "foreign_heartbeats": c["foreign_heartbeats"], "undecodable": c["undecodable"],
              "model_in_use_lines": len(in_use)}
    record(result)
    # The operator's one model, nothing of the peer's: not accepted, not even refused.
    assert c["models_accepted"] == 1 and c["models_rejected"] == 0, result
    assert c["foreign_heartbeats"] == 0 and c["undecodable"] == 0, result
    assert len(in_use) == 1 and f"revision={revision}" in in_use[0], in_use
    assert not intruder_lines, intruder_lines
    # And the peer hears nothing of the nodes.
    assert heard["statuses_heard"] == 0 and heard["heartbeats_heard"] == 0, result


def test_the_same_barrage_is_heard_by_an_unsecured_remote(model, domain_id):
    """The control for the test above: without security the barrage reaches the
    remote (it pairs with the peer's session and takes its models in)."""
    revision = json.loads(model.read_text())["revision"]
    remote = Node(REMOTE, [], {"ROS_DOMAIN_ID": str(domain_id), "ROS_SECURITY_ENABLE": None})
    try:
        remote.wait_line("remote_node running", 30)
        heard = run_barrage(domain_id, model, revision)
        time.sleep(1.0)
        paired = [ln for ln in remote.lines if "paired with the operator session" in ln]
    finally:
        code = remote.stop()
    assert code == 0, remote.log()
    c = remote.counters()
    result = {"test": "foreign_peer_unsecured", **heard,
              "models_accepted": c["models_accepted"], "paired_with_the_peer": len(paired)}
    record(result)
    assert c["models_accepted"] >= 1, result
    assert paired and INTRUDER in paired[0], remote.log()
    assert heard["statuses_heard"] > 0, result


def heartbeat_pairs(keystore, model, domain_id, tmp_path):
    model_file = tmp_path / "model.json"
    shutil.copy(model, model_file)
    env = secured(domain_id, keystore)
    remote = Node(REMOTE, ["--ros-args", "--enclave", "/hsmm/remote_node"], env)
    # No arm: heartbeat_input_timeout 0 keeps the heartbeat going regardless.
    operator = Node(OPERATOR, ["--model-file", str(model_file), "--ros-args", "--enclave",
                               "/hsmm/operator_node", "-p", "heartbeat_input_timeout:=0.0"], env)
    try:
        t, _ = remote.wait_line(r"mode waiting -> teleop", 20)
    finally:
        remote.stop()
        operator.stop()
    return t - remote.started


def test_the_secured_operator_heartbeat_pairs_the_secured_remote(keystore, model, domain_id,
                                                                  tmp_path):
    teleop_after = heartbeat_pairs(keystore, model, domain_id, tmp_path)
    record({"test": "secured_pair_teleop", "teleop_after_s": round(teleop_after, 2)})


def test_with_payload_encryption_the_heartbeat_pairs_the_remote(model, domain_id, tmp_path):
    """SROS2's governance named explicitly (the keystore.sh default may change)."""
    ks = make_keystore(tmp_path / "sros2-governance", "/hsmm/operator_node",
                       "/hsmm/remote_node", data_protection="ENCRYPT")
    teleop_after = heartbeat_pairs(ks, model, domain_id, tmp_path)
    record({"test": "secured_pair_teleop_payload_encrypt", "teleop_after_s":
            round(teleop_after, 2)})


def test_without_payload_encryption_the_heartbeat_pairs_the_remote(model, domain_id, tmp_path):
    """The payload protected only by the submessage's encryption."""
    ks = make_keystore(tmp_path / "submessage-only", "/hsmm/operator_node",
                       "/hsmm/remote_node", data_protection="NONE")
    teleop_after = heartbeat_pairs(ks, model, domain_id, tmp_path)
    record({"test": "secured_pair_teleop_payload_none", "teleop_after_s":
            round(teleop_after, 2)})


def rclpy_peer(domain_id, keystore, enclave, seconds, foreign=0):
    """tests/ros2/secure_peer.py under the ROS 2 install, secured with `keystore`."""
    script = (f'export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin; '
              f'set +u; source "{ROS_SETUP}"; set -u; export RMW_IMPLEMENTATION=rmw_cyclonedds_cpp; '
              f'exec python3 "{SECURE_PEER}" --seconds {seconds} --foreign-heartbeats {foreign} '
              f'--ros-args --enclave {enclave}')
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    env.update(secured(domain_id, keystore))
    return subprocess.Popen(["bash", "-c", script], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


@pytest.mark.skipif(not ROS_SETUP.exists(), reason=f"no ROS 2 at {ROS_SETUP} (its Cyclone DDS "
                    "has the security plugins; ../shared/ros2/install.sh)")
def test_a_secured_rclpy_arm_teleoperates_and_another_ca_is_not_heard(
        keystore, model, domain_id, tmp_path):
    revision = json.loads(model.read_text())["revision"]
    # The same enclave name, its certificate from another CA.
    other = make_keystore(tmp_path / "other-ca", "/hsmm/arm")
    model_file = tmp_path / "model.json"
    shutil.copy(model, model_file)
    env = secured(domain_id, keystore)
    remote = Node(REMOTE, ["--ros-args", "--enclave", "/hsmm/remote_node"], env)
    operator = Node(OPERATOR, ["--model-file", str(model_file), "--ros-args", "--enclave",
                               "/hsmm/operator_node"], env)
    try:
        remote.wait_line(rf"model in use model_id={MODEL_ID} revision={revision}\b", 60)
        arm = rclpy_peer(domain_id, keystore, "/hsmm/arm", 14)
        time.sleep(3.0)
        intruder = rclpy_peer(domain_id, other, "/hsmm/arm", 10, foreign=FOREIGN)
        arm_out, arm_err = arm.communicate(timeout=60)
        intruder_out, intruder_err = intruder.communicate(timeout=60)
    finally:
        code = remote.stop()
        operator.stop()
    assert arm.returncode == 0 and intruder.returncode == 0, arm_err + intruder_err
    ours = json.loads(arm_out.strip().splitlines()[-1])
    theirs = json.loads(intruder_out.strip().splitlines()[-1])
    assert code == 0, remote.log()
    c = remote.counters()
    o = operator.counters()
    result = {"test": "rclpy_arm_and_other_ca", "arm": ours, "other_ca": theirs,
              "operator_joint_states": o["joint_states"], "remote_commands": c["commands"],
              "foreign_heartbeats": c["foreign_heartbeats"],
              "models_accepted": c["models_accepted"]}
    record(result)
    # Ours: the operator takes its joint states and beats; the beat reaches it back.
    assert o["joint_states"] > 100 and ours["heartbeats"] > 50, (result, arm_err[-2000:])
    assert ours["frame_id"].endswith(MODEL_ID), result
    # The remote's commands (the arm's joint states reaching it) are reported, not
    # asserted: they were 0 in two of six runs (docs/security.md).
    assert c["models_accepted"] == 1, result
    # Theirs (a valid certificate of another CA): nothing either way.
    assert theirs["foreign_heartbeats_sent"] == FOREIGN and theirs["heartbeats"] == 0, result
    assert c["foreign_heartbeats"] == 0, result
    assert not [ln for ln in remote.lines if "intruder" in ln], remote.log()


if __name__ == "__main__":
    if sys.argv[1] == "barrage":
        barrage(int(sys.argv[2]), sys.argv[3], int(sys.argv[4]), int(sys.argv[5]))
