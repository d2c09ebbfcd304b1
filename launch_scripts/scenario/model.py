"""An HSMM as the report needs it: numbers in numpy, and its Gaussians in Cartesian space.

`Model` reads either an `hsmm-model/1` JSON file (what `hsmm learn` and operator_node
write) or an `hsmm_msgs/HsmmModel` sample as collected from `/hsmm/model` (covariances
as packed lower triangles). The joint-space Gaussians of the arm are shown where a
person understands them, at the gripper tip: `tip_gaussians` pushes each state's mean
through forward kinematics and its covariance through the position Jacobian,
`Σ_tip = J Σ_q Jᵀ` (first-order, as in Fig. 4a of the paper).
"""

import json
import math

import numpy as np

from world import kinematics as kin


class Model:
    """A model's parameters: K states of dimension D (numpy arrays)."""

    def __init__(self, *, model_id, revision, dt, names, priors, initial, means, covs,
                 transitions, end_probabilities, duration_means, duration_variances,
                 duration_counts, lam=None, gamma=None):
        self.model_id = model_id
        self.revision = int(revision)
        self.dt = float(dt)
        self.names = list(names)
        self.priors = np.asarray(priors, dtype=float)
        self.initial = np.asarray(initial, dtype=float)
        self.means = np.asarray(means, dtype=float).reshape(len(self.priors), -1)
        self.covs = np.asarray(covs, dtype=float).reshape(len(self.priors), self.dim, self.dim)
        self.transitions = np.asarray(transitions, dtype=float).reshape(self.k, self.k)
        self.end_probabilities = np.asarray(end_probabilities, dtype=float)
        self.duration_means = np.asarray(duration_means, dtype=float)
        self.duration_variances = np.asarray(duration_variances, dtype=float)
        self.duration_counts = np.asarray(duration_counts, dtype=int)
        self.lam = lam
        self.gamma = gamma

    @property
    def k(self):
        return len(self.priors)

    @property
    def dim(self):
        return self.means.shape[1]

    @property
    def side(self):
        """'left' or 'right', from the dimension names."""
        return "right" if self.names and self.names[0].startswith("right_") else "left"

    # ------------------------------------------------------------ reading
    @classmethod
    def from_json(cls, data):
        """From the `hsmm-model/1` format (a dict, or JSON text)."""
        if isinstance(data, str):
            data = json.loads(data)
        return cls(model_id=data.get("model_id", ""), revision=data.get("revision", 0),
                   dt=data["dt"], names=data["dimension_names"], priors=data["priors"],
                   initial=data["initial"], means=data["means"], covs=data["covariances"],
                   transitions=data["transitions"],
                   end_probabilities=data.get("end_probabilities",
                                              [0.0] * len(data["priors"])),
                   duration_means=data["duration_means"],
                   duration_variances=data["duration_variances"],
                   duration_counts=data["duration_counts"], lam=data.get("lambda"),
                   gamma=data.get("gamma"))

    @classmethod
    def from_file(cls, path):
        with open(path, encoding="utf-8") as f:
            return cls.from_json(json.load(f))

    @classmethod
    def from_message(cls, msg):
        """From an `hsmm_msgs/HsmmModel` sample (or a dict with its field names)."""
        get = (lambda k: msg[k]) if isinstance(msg, dict) else (lambda k: getattr(msg, k))
        names = list(get("dimension_names"))
        d, k = len(names), len(get("priors"))
        packed = np.asarray(get("covariances"), dtype=float)
        tri = d * (d + 1) // 2
        if d == 0 or k == 0 or len(packed) != k * tri:
            raise ValueError(f"covariances: expected {k}*{tri} values, got {len(packed)}")
        covs = np.zeros((k, d, d))
        rows, cols = np.tril_indices(d)
        for i in range(k):
            covs[i][rows, cols] = packed[i * tri:(i + 1) * tri]
            covs[i] = covs[i] + np.tril(covs[i], -1).T
        # Sparse transitions: the non-zero a_ij as (from, to, probability).
        trans = np.zeros((k, k))
        frm, to, p = (list(get(f)) for f in
                      ("transition_from", "transition_to", "transition_probabilities"))
        if not len(frm) == len(to) == len(p) or any(i >= k for i in frm + to):
            raise ValueError(f"transitions: {len(frm)}/{len(to)}/{len(p)} entries, "
                             f"indices must be < {k}")
        trans[frm, to] = p
        return cls(model_id=get("model_id"), revision=get("revision"), dt=get("dt"),
                   names=names, priors=get("priors"), initial=get("initial"),
                   means=get("means"), covs=covs, transitions=trans,
                   end_probabilities=get("end_probabilities"),
                   duration_means=get("duration_means"),
                   duration_variances=get("duration_variances"),
                   duration_counts=get("duration_counts"),
                   lam=get("distance_threshold"), gamma=get("covariance_regularizer"))

    def to_summary(self):
        """A small JSON-able description for the report."""
        return {
            "model_id": self.model_id, "revision": self.revision, "states": self.k,
            "dimension_names": self.names, "dt": self.dt, "lambda": self.lam,
            "gamma": self.gamma, "initial_states": [int(i) for i in np.nonzero(self.initial)[0]],
            "end_states": self.end_states(),
            "duration_means_s": (self.duration_means * self.dt).round(3).tolist(),
        }

    # ------------------------------------------------------------ structure
    def end_states(self):
        """States where a task may end (end probability > 0, or no successor)."""
        return [i for i in range(self.k)
                if self.end_probabilities[i] > 0 or not self.transitions[i].any()]

    def successors(self, i):
        return [j for j in range(self.k) if self.transitions[i, j] > 0]

    def duration_pdf(self, i, steps, min_variance=1.0):
        """Duration density of state `i` (in steps) at `steps`, a normal as eq. (1)."""
        var = max(float(self.duration_variances[i]), min_variance)
        mu = float(self.duration_means[i])
        steps = np.asarray(steps, dtype=float)
        return np.exp(-0.5 * (steps - mu) ** 2 / var) / math.sqrt(2 * math.pi * var)

    # ------------------------------------------------------------ Cartesian
    def mirrored(self):
        """The model for the other arm (joint signs flipped: the reflection y -> -y)."""
        s = kin.MIRROR_SIGNS
        other = "right" if self.side == "left" else "left"
        m = Model(model_id=self.model_id, revision=self.revision, dt=self.dt,
                  names=[n.replace(self.side + "_", other + "_", 1) for n in self.names],
                  priors=self.priors, initial=self.initial, means=self.means * s,
                  covs=self.covs * np.outer(s, s), transitions=self.transitions,
                  end_probabilities=self.end_probabilities,
                  duration_means=self.duration_means,
                  duration_variances=self.duration_variances,
                  duration_counts=self.duration_counts, lam=self.lam, gamma=self.gamma)
        return m

    def tip_gaussians(self):
        """Per state: (tip mean (3,), tip covariance (3, 3)) by FK and its Jacobian."""
        if self.dim != 7:
            raise ValueError("tip_gaussians needs a 7-joint arm model")
        out = []
        for mu, cov in zip(self.means, self.covs):
            jac = kin.jacobian(mu, self.side)
            out.append((kin.fk(mu, self.side), jac @ cov @ jac.T))
        return out
