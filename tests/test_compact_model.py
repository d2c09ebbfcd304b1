"""Issue 9's bounds on what the operator's default learner generalises, seeded.

Learns with the parameters of config/operator_node.yaml (the operator node's
defaults, through `hsmm learn`, the same learner code) and checks, on the hot-stab
generator, seeds 1-10:

* 6 demonstrations -> K <= 16, one start state, at least three goals, every goal's
  end state within 1 cm of the mean demonstrated end point, an LQR reproduction from
  the middle of a new demonstration finishing within 1 cm;
* the two demonstrations of each receptacle share their states (Jaccard of the
  state sets they were assigned to while learning: >= 0.8 for every pair, >= 0.9 on
  average; with progress-aware assignment, `rest.progress_beta`: without it four of
  the ten seeds have a pair at 0.75). The per-pair 0.8 is a regression guard on
  these ten seeds, not a general property: on seeds 11-30 four of twenty have a
  pair below it (the mean stays >= 0.9);
* states visited by several demonstrations have a duration spread;
* 60 demonstrations -> K <= 24 and the model message <= 16 KiB;
* the second skill (reach-and-turn, four goals), same defaults: one start state,
  four goals, precision within 1 cm, K <= 26 (seeds 1-3: 22, 24, 26; it was
  <= 24 before progress-aware assignment, which adds motion states here; a guard
  against regressions only); at 60 demonstrations K <= 26 (26 on seed 1) and
  the message <= 16 KiB too (13.9 KiB; with online merging, `rest.merge`:
  without it 30+ states and 17-21 KiB);
* merging is what makes the second skill compact: without it, more states and
  less sharing on the same demonstrations.

No DDS here: the learner is the one the node runs; the node itself is checked by
launch_scripts/evaluate.sh.
"""

import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent / "research"), str(HERE.parent / "launch_scripts")]

import compact  # noqa: E402
from world import hotstab, reachturn  # noqa: E402

HSMM = compact.REPO / "target" / "debug" / "hsmm"
DEFAULTS = compact.operator_defaults()


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("compact")


@pytest.mark.parametrize("seed", range(1, 11))
def test_six_hotstab_demonstrations_give_a_compact_shared_model(seed, work):
    r = compact.measure(HSMM, hotstab, 2, seed, DEFAULTS, work)
    assert r["K"] <= 16, r
    assert r["start_states"] == 1, r
    assert r["end_states"] >= 3, r
    assert r["jaccard_min"] >= 0.8, r
    assert r["shared_zero_variance"] == 0, r
    assert max(r["end_state_error_cm"].values()) <= 1.0, r
    assert max(r["reproduction_error_cm"].values()) <= 1.0, r


def test_sharing_on_average_over_seeds(work):
    rows = [compact.measure(HSMM, hotstab, 2, s, DEFAULTS, work, reproduce=False)
            for s in range(1, 11)]
    mean = sum(r["jaccard_mean"] for r in rows) / len(rows)
    assert mean >= 0.9, [r["jaccard_mean"] for r in rows]


def test_sixty_demonstrations_stay_small(work):
    r = compact.measure(HSMM, hotstab, 20, 1, DEFAULTS, work)
    assert r["demonstrations"] == 60
    assert r["K"] <= 24, r
    assert r["message_bytes"] <= 16 * 1024, r
    assert max(r["reproduction_error_cm"].values()) <= 1.0, r


def test_the_old_default_memorises(work):
    """The measurement is able to fail: Algorithm 1 at lambda 0.04 gives one chain
    per demonstration."""
    r = compact.measure(HSMM, hotstab, 2, 1, ["--lambda", "0.04", "--gamma", "1e-4"], work,
                        reproduce=False)
    assert r["K"] > 16 and r["start_states"] > 1 and r["jaccard_mean"] < 0.5, r


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_second_skill_with_the_same_defaults(seed, work):
    r = compact.measure(HSMM, reachturn, 3, seed, DEFAULTS, work)
    assert r["K"] <= 26, r
    assert r["start_states"] == 1, r
    assert r["end_states"] >= 4, r
    assert max(r["end_state_error_cm"].values()) <= 1.0, r
    assert max(r["reproduction_error_cm"].values()) <= 1.0, r


def test_the_second_skill_stays_small_at_sixty(work):
    r = compact.measure(HSMM, reachturn, 15, 1, DEFAULTS, work)
    assert r["demonstrations"] == 60
    assert r["K"] <= 26, r
    assert r["message_bytes"] <= 16 * 1024, r
    assert max(r["reproduction_error_cm"].values()) <= 1.0, r


def test_merging_compacts_the_second_skill(work):
    """The defaults merge (`rest.merge`); the same learner without merging keeps
    more states and shares less, on the same demonstrations."""
    assert "--rest-merge" in DEFAULTS
    without = [a for a in DEFAULTS if a != "--rest-merge"]
    on = [compact.measure(HSMM, reachturn, 3, s, DEFAULTS, work, reproduce=False)
          for s in (2, 3)]
    off = [compact.measure(HSMM, reachturn, 3, s, without, work, reproduce=False)
           for s in (2, 3)]
    for a, b in zip(on, off):
        assert a["K"] < b["K"] and a["jaccard_mean"] > b["jaccard_mean"], (a, b)
        assert a["message_bytes"] < b["message_bytes"], (a, b)
