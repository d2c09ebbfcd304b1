"""The numbers of the report, from recorded runs (pure functions, numpy).

* end points: RMSE about a ground truth, successes within a tolerance (Table I);
* the simulator's record (`world.sim` JSON lines) as arrays, and the joint-limit
  check over every command and joint state in it;
* heartbeat-to-mode switch latencies from the heartbeat tool's switch log and the
  remote's status times (both CLOCK_MONOTONIC nanoseconds);
* percentiles.
"""

import json
import math

import numpy as np

from world import kinematics as kin

SUCCESS_RADIUS_M = 0.01
MODE_NAMES = {0: "waiting", 1: "teleop", 2: "autonomous", 3: "hold"}


# ------------------------------------------------------------------ end points
def rmse(points, truth):
    """Root mean squared Euclidean distance of `points` (N x 3) from `truth`, metres."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) == 0:
        return float("nan")
    return float(np.sqrt(np.mean(np.sum((pts - np.asarray(truth)) ** 2, axis=1))))


def spread(points):
    """RMSE of `points` about their own mean (the demonstrations' spread), metres."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    return rmse(pts, pts.mean(axis=0)) if len(pts) else float("nan")


def end_point_table(receptacles, demo_ends, reproductions, radius=SUCCESS_RADIUS_M):
    """Table I. `demo_ends[r]`: the right-arm (mirrored) tip end points of the
    demonstrations to receptacle r; `reproductions[r]`: the reproductions' end points.
    Ground truth per receptacle: the mean demonstrated end point."""
    rows = []
    for r in receptacles:
        demos = np.asarray(demo_ends.get(r, []), dtype=float).reshape(-1, 3)
        reps = np.asarray(reproductions.get(r, []), dtype=float).reshape(-1, 3)
        truth = demos.mean(axis=0) if len(demos) else np.full(3, np.nan)
        errors = np.linalg.norm(reps - truth, axis=1) if len(reps) else np.zeros(0)
        rows.append({
            "receptacle": r,
            "truth_m": truth.tolist(),
            "demonstrations": int(len(demos)),
            "demo_spread_cm": 100 * spread(demos),
            "trials": int(len(reps)),
            "rmse_cm": 100 * rmse(reps, truth) if len(reps) else float("nan"),
            "max_error_cm": 100 * float(errors.max()) if len(errors) else float("nan"),
            "successes": int(np.sum(errors <= radius)),
            "errors_cm": (100 * errors).round(4).tolist(),
        })
    return rows


def percentiles(values, qs=(50, 99)):
    """{"p50": .., "p99": .., "max": .., "n": ..} of `values` (nan when empty)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    out = {f"p{q}": float(np.percentile(v, q)) if len(v) else float("nan") for q in qs}
    out["max"] = float(v.max()) if len(v) else float("nan")
    out["mean"] = float(v.mean()) if len(v) else float("nan")
    out["n"] = int(len(v))
    return out


# ------------------------------------------------------------------ sim record
class SimRecord:
    """A `world.sim --record` file as arrays: states (N rows) and commands."""

    def __init__(self, path):
        self.meta = None
        mono, left, right, lvel, rvel, step = [], [], [], [], [], []
        self.commands = []
        with open(path, encoding="utf-8") as f:
            for line in f:
                line = line.strip()
                if not line:
                    continue
                try:
                    e = json.loads(line)
                except json.JSONDecodeError:  # a line cut by a kill: skip it
                    continue
                kind = e.get("kind")
                if kind == "meta":
                    self.meta = e
                elif kind == "state":
                    mono.append(e["mono_ns"])
                    step.append(e["step"])
                    left.append(e["left"]["position"])
                    right.append(e["right"]["position"])
                    lvel.append(e["left"]["velocity"])
                    rvel.append(e["right"]["velocity"])
                elif kind == "command":
                    self.commands.append(e)
        self.mono_ns = np.asarray(mono, dtype=np.int64)
        self.step = np.asarray(step, dtype=np.int64)
        self.left = np.asarray(left, dtype=float).reshape(-1, 7)
        self.right = np.asarray(right, dtype=float).reshape(-1, 7)
        self.left_vel = np.asarray(lvel, dtype=float).reshape(-1, 7)
        self.right_vel = np.asarray(rvel, dtype=float).reshape(-1, 7)
        self.dt = self.meta["dt"] if self.meta else 0.01

    def noisy(self, side):
        """Whether the simulator published `side`'s positions with sensor noise or
        quantisation (meta "sensors", world.sim --sensor)."""
        spec = ((self.meta or {}).get("sensors") or {}).get(side)
        return bool(spec) and (spec.get("sigma", 0) > 0 or spec.get("bits", 0) > 0)

    def index_at(self, mono_ns):
        """Index of the last state recorded at or before `mono_ns` (0 if none)."""
        return max(0, int(np.searchsorted(self.mono_ns, mono_ns, side="right")) - 1)

    def window(self, t0_ns, t1_ns):
        """Slice of the states recorded in [t0_ns, t1_ns]."""
        return slice(int(np.searchsorted(self.mono_ns, t0_ns, side="left")),
                     int(np.searchsorted(self.mono_ns, t1_ns, side="right")))

    def positions(self, side, t0_ns=None, t1_ns=None):
        arr = self.left if side == "left" else self.right
        if t0_ns is None:
            return arr
        return arr[self.window(t0_ns, t1_ns)]


def tip_path(q, side, every=1):
    """Tip positions (N x 3) of joint rows `q`, every `every`-th row (and the last)."""
    q = np.asarray(q, dtype=float)
    if len(q) == 0:
        return np.zeros((0, 3))
    idx = list(range(0, len(q), max(1, every)))
    if idx[-1] != len(q) - 1:
        idx.append(len(q) - 1)
    return np.array([kin.fk(q[i], side) for i in idx])


def limit_violations(record, side="right", tol=1e-9):
    """Every breach of Baxter's limits in `record` for `side`: commands outside the
    position limits (or velocity commands above the velocity limits), commands for
    unknown joints, and recorded joint states outside position or velocity limits.
    Also counts (not as violations) position commands the simulator had to
    rate-limit (a jump bigger than vel_max * dt). Returns a dict."""
    names = kin.joint_names(side)
    index = {n: i for i, n in enumerate(names)}
    bad = []
    saturated = 0
    pos = record.left if side == "left" else record.right
    vel = record.left_vel if side == "left" else record.right_vel
    for c in record.commands:
        if c.get("side") != side:
            continue
        if not c.get("accepted", True):
            bad.append({"kind": "rejected command", "mono_ns": c["mono_ns"],
                        "reason": c.get("reason")})
            continue
        for name, value in zip(c["names"], c["command"]):
            i = index.get(name)
            if i is None or value is None:
                bad.append({"kind": "bad joint", "mono_ns": c["mono_ns"], "joint": name})
                continue
            if c["mode"] == 2:
                if abs(value) > kin.VEL_MAX[i] + tol:
                    bad.append({"kind": "velocity command", "mono_ns": c["mono_ns"],
                                "joint": name, "value": value})
            elif not (kin.LOWER[i] - tol <= value <= kin.UPPER[i] + tol):
                bad.append({"kind": "position command", "mono_ns": c["mono_ns"],
                            "joint": name, "value": value})
        if c["mode"] != 2 and len(pos):
            here = pos[record.index_at(c["mono_ns"])]
            if any(abs(v - here[index[n]]) > kin.VEL_MAX[index[n]] * record.dt + 1e-9
                   for n, v in zip(c["names"], c["command"]) if n in index and v is not None):
                saturated += 1
    if len(pos):
        outside = (pos < kin.LOWER - tol) | (pos > kin.UPPER + tol)
        fast = np.abs(vel) > kin.VEL_MAX + 1e-6
        for k in np.nonzero(outside.any(axis=1) | fast.any(axis=1))[0][:50]:
            bad.append({"kind": "joint state", "mono_ns": int(record.mono_ns[k]),
                        "position": pos[k].tolist(), "velocity": vel[k].tolist()})
        n_states = int((outside.any(axis=1) | fast.any(axis=1)).sum())
    else:
        n_states = 0
    commands = sum(1 for c in record.commands if c.get("side") == side)
    return {"violations": len([b for b in bad if b["kind"] != "joint state"]) + n_states,
            "examples": bad[:20], "commands_checked": commands,
            "states_checked": int(len(pos)), "rate_limited_commands": saturated}


# ------------------------------------------------------------------ latencies
def switch_latencies(switches, statuses, from_state="off", to_modes=(2, 3),
                     horizon_s=5.0):
    """For each heartbeat switch to `from_state` (`{"state", "mono_ns", ...}`), the
    time until the first remote status at or after it whose mode is in `to_modes`
    (`statuses`: time-ordered `(mono_ns, mode)`), within `horizon_s`; None when the
    remote never switched in time. Seconds."""
    times = np.asarray([t for t, _ in statuses], dtype=np.int64)
    modes = [m for _, m in statuses]
    out = []
    for s in switches:
        if s["state"] != from_state:
            continue
        t0 = s["mono_ns"]
        k = int(np.searchsorted(times, t0, side="left"))
        found = None
        while k < len(times) and times[k] - t0 <= horizon_s * 1e9:
            if modes[k] in to_modes:
                found = (times[k] - t0) / 1e9
                break
            k += 1
        out.append(found)
    return out


def mode_segments(statuses, t_end_ns=None):
    """`[(t0_ns, t1_ns, mode), ...]` runs of equal mode in time-ordered statuses."""
    segs = []
    for t, m in statuses:
        if segs and segs[-1][2] == m:
            segs[-1][1] = t
        else:
            if segs:
                segs[-1][1] = t
            segs.append([t, t, m])
    if segs and t_end_ns is not None:
        segs[-1][1] = max(segs[-1][1], t_end_ns)
    return [tuple(s) for s in segs]
