"""How the scenario starts the two nodes: binaries, parameter files, overrides.

The nodes are started as a ROS 2 launch would start them: the default parameter
files of `config/` (`--params-file`), plus a few `-p name:=value` overrides the
scenario needs (where the operator saves its model; the operator's own heartbeat
off, because the scenario's heartbeat peer stands for the link and is switched off
to drop it). `ROS_DOMAIN_ID` selects the domain.
"""

import os
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config"
# Where cargo put the binaries (`CARGO_TARGET_DIR`, as cargo reads it).
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
NODES = ("operator_node", "remote_node")


def binary(name, profile=None):
    """Path of a node binary: `target/<profile>/<name>` (`$CARGO_TARGET_DIR` for
    `target` if set); without a profile the release build if it exists, else the
    debug one."""
    if profile:
        return TARGET / profile / name
    for p in ("release", "debug"):
        path = TARGET / p / name
        if path.exists():
            return path
    return TARGET / "release" / name


def missing_binaries(profile=None):
    """The node binaries that are not built."""
    return [n for n in NODES if not binary(n, profile).exists()]


def params_file(name):
    """`config/<name>.yaml`, the node's default parameter file (if present)."""
    path = CONFIG / f"{name}.yaml"
    return path if path.exists() else None


def yaml_scalar(path, key, default=None):
    """The value of a top-level-ish `key: value` scalar line in a ROS 2 parameter
    file (enough to read a default without a YAML parser); `default` if absent."""
    if path is None or not Path(path).exists():
        return default
    pattern = re.compile(rf"^\s*{re.escape(key)}\s*:\s*([^#\n]+?)\s*(#.*)?$")
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        m = pattern.match(line)
        if m:
            text = m.group(1).strip().strip("'\"")
            try:
                return float(text) if re.match(r"^[-+.\d][\deE.+-]*$", text) else text
            except ValueError:
                return text
    return default


def snapshot_config(dest):
    """Copy config/<node>.yaml of both nodes into `dest` (a run directory's copy, so
    that restarts mid-run read the same parameters, and the run says what it used);
    returns {node: copied path}."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    out = {}
    for n in NODES:
        src = params_file(n)
        if src is not None:
            out[n] = dest / src.name
            out[n].write_bytes(src.read_bytes())
    return out


def _params(name, overrides, pf=None):
    args = ["--ros-args"]
    pf = pf or params_file(name)
    if pf is not None:
        args += ["--params-file", str(pf)]
    for key, value in overrides.items():
        if isinstance(value, bool):
            value = "true" if value else "false"
        args += ["-p", f"{key}:={value}"]
    return args


def operator_argv(model_file, fresh, profile=None, heartbeat=False, extra=None,
                  params=None):
    """operator_node: learns from the left arm, saves to `model_file`, publishes
    the model and `/teleop/command`; its heartbeat only if `heartbeat`. `params`:
    the parameter file (default config/operator_node.yaml)."""
    overrides = {"model_file": model_file, "fresh": fresh}
    if not heartbeat:
        overrides["heartbeat_rate"] = 0.0
    overrides.update(extra or {})
    return [str(binary("operator_node", profile))] + _params("operator_node", overrides, params)


def remote_argv(profile=None, extra=None, params=None):
    """remote_node: drives the right arm with the defaults of config/ (or `params`)."""
    return [str(binary("remote_node", profile))] + _params("remote_node", dict(extra or {}),
                                                           params)


def node_env(domain_id):
    """Environment of a node: the DDS domain (RUST_LOG is inherited if set)."""
    return {"ROS_DOMAIN_ID": str(domain_id), "RUST_BACKTRACE": "1", "NO_COLOR": "1"}


def remote_setting(key, default):
    """A remote_node parameter from config/remote_node.yaml (for timing decisions)."""
    return yaml_scalar(params_file("remote_node"), key, default)
