"""A foreign DDS peer for the chaos campaign: for `--seconds`, publishes heartbeats
of another operator session, or one valid model under another model id (or the
paired id) with a revision far ahead, on the nodes' topics.

    python -m link.intruder --domain 50 --heartbeat --seconds 3
    python -m link.intruder --domain 50 --model FILE --model-id other --revision 18446744073709551615

Run inside a site's namespace (`Link.argv`); exits 0 when done.
"""

import argparse
import json
import sys
import time

from world import ros_types as rt


def model_message(m, revision, model_id):
    """An `hsmm-model/1` JSON model as hsmm_msgs/HsmmModel."""
    d = len(m["dimension_names"])
    cov = []
    for s in m["covariances"]:
        cov.extend(s[r][c] for r in range(d) for c in range(r + 1))
    return rt.HsmmModel(
        stamp=rt.now_stamp(), model_id=model_id, revision=revision, dt=m["dt"],
        dimension_names=list(m["dimension_names"]), distance_threshold=m["lambda"],
        covariance_regularizer=m["gamma"], priors=list(m["priors"]),
        initial=list(m["initial"]), means=[x for mu in m["means"] for x in mu],
        covariances=cov, **dict(zip(
            ("transition_from", "transition_to", "transition_probabilities"),
            rt.sparse_transitions(m["transitions"]))),
        end_probabilities=list(m["end_probabilities"]),
        duration_counts=list(m["duration_counts"]),
        duration_means=list(m["duration_means"]),
        duration_variances=list(m["duration_variances"]))


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m link.intruder", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--domain", type=int, required=True)
    p.add_argument("--seconds", type=float, default=3.0)
    p.add_argument("--heartbeat", action="store_true", help="heartbeats of a foreign session")
    p.add_argument("--session", default="1ntruder00000000")
    p.add_argument("--model", help="a model file to publish (latched) under --model-id")
    p.add_argument("--model-id", default="intruder-model")
    p.add_argument("--revision", type=int, default=2**64 - 1)
    args = p.parse_args(argv)
    dp = rt.participant(args.domain)
    try:
        end = time.monotonic() + args.seconds
        if args.model:
            m = json.loads(open(args.model, encoding="utf-8").read())
            w = rt.writer(dp, "/hsmm/model", rt.HsmmModel, rt.latched())
            msg = model_message(m, args.revision, args.model_id)
            while time.monotonic() < end:
                w.write(msg)
                time.sleep(0.5)
        if args.heartbeat:
            w = rt.writer(dp, "/teleop/heartbeat", rt.Header)
            while time.monotonic() < end:
                w.write(rt.Header(stamp=rt.now_stamp(),
                                  frame_id=f"{args.session};{args.model_id}"))
                time.sleep(0.05)
    finally:
        rt.close(dp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
