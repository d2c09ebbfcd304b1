"""`python -m scenario {demo,evaluate,faults,report,diagnose-goals}` — the DDS ones
run inside tests/isolated.sh.

    PYTHONPATH=tests:launch_scripts tests/isolated.sh .venv/bin/python -m scenario demo
    python -m scenario report out/demo          # (re)build a report; no DDS needed

The shell wrappers `launch_scripts/{demo,evaluate,faults}.sh` set everything up and
call this.
"""

import argparse
import json
import socket
import sys

from . import suites


def only_loopback():
    """True inside a private network namespace that holds only `lo`."""
    return [name for _, name in socket.if_nameindex()] == ["lo"]


ARMS = {"operator": "left", "left": "left", "remote": "right", "right": "right"}


def parse_sensors(specs):
    """`--sensor ARM SIGMA BITS` triples as {"left"|"right": (sigma, bits)}, checked
    (world.sim.check_sensors); ValueError naming what was wrong."""
    from world.sim import check_sensors
    out = {}
    for arm, sigma, bits in specs:
        if arm not in ARMS:
            raise ValueError(f"--sensor: the arm must be one of {', '.join(ARMS)}, not {arm!r}")
        if ARMS[arm] in out:
            raise ValueError(f"--sensor: the {ARMS[arm]} arm is given twice")
        out[ARMS[arm]] = (sigma, bits)
    return check_sensors(out)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m scenario", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="cmd", required=True)

    def common(p, out, domain):
        p.add_argument("--out", default=out, help=f"run directory (default {out})")
        p.add_argument("--seed", type=int, default=1, help="seed of demonstrations and trials")
        p.add_argument("--domain", type=int, default=domain, help="DDS domain id")
        p.add_argument("--profile", choices=["release", "debug"],
                       help="which build of the nodes (default: release if built)")
        p.add_argument("--learn", choices=["stream", "topic"], default="stream",
                       help="demonstrations kinesthetic (stream) or as JointTrajectory (topic)")
        p.add_argument("--quiet", action="store_true")
        p.add_argument("--allow-network", action="store_true",
                       help="run even outside a private network namespace (don't)")

    p = sub.add_parser("demo", help="the whole story once")
    common(p, "out/demo", 42)
    p.add_argument("--goal", choices=["inferred", "explicit", "intent"], default="explicit",
                   help="the remote is told the receptacle (default), or infers it")
    p = sub.add_parser("evaluate", help="Table I through the nodes")
    common(p, "out/evaluate", 43)
    p.add_argument("--trials", type=int, default=10, help="reproductions per receptacle")
    p.add_argument("--goal", choices=["inferred", "explicit", "intent"], default="explicit",
                   help="the remote is told the target receptacle on /remote/goal (default: "
                        "the paper's protocol, 10 motions sampled *for each target receptacle*), "
                        "or infers it from its own motion (harder: see launch_scripts/README.md)")
    p.add_argument("--phases", type=float, nargs=2, default=(0.2, 0.8), metavar=("LO", "HI"),
                   help="range of the drop phase along the reach")
    p.add_argument("--operator-param", action="append", default=[], metavar="NAME:=VALUE",
                   help="override an operator_node parameter (diagnostics, e.g. lambda:=0.05)")
    p.add_argument("--sensor", nargs=3, action="append", default=[],
                   metavar=("ARM", "SIGMA", "BITS"),
                   help="the simulator publishes ARM's joint positions (operator|left, "
                        "remote|right) with white noise of SIGMA rad and BITS-bit "
                        "quantisation (0: none), e.g. --sensor operator 0.001 14")
    p = sub.add_parser("faults", help="the fault-injection suite")
    common(p, "out/faults", 44)
    p.add_argument("--drops", type=int, default=30, help="link drops at random phases")
    p = sub.add_parser("report", help="rebuild the report of a recorded run")
    p.add_argument("run_dir")
    p = sub.add_parser("diagnose-goals", help="offline: how early can the goal be told")
    p.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)

    if args.cmd == "diagnose-goals":
        from . import diagnose
        diagnose.main(seed=args.seed)
        return 0

    if args.cmd == "report":
        s = suites.build_report(args.run_dir)
        suites.print_table(s)
        print(f"report: {args.run_dir}/report.md")
        return 0
    if not only_loopback() and not args.allow_network:
        print("scenario: refusing to run DDS outside a private network namespace; start "
              "it through tests/isolated.sh (or the launch_scripts/*.sh wrappers)",
              file=sys.stderr)
        return 97
    command = " ".join(["launch_scripts/" + {"demo": "demo.sh", "evaluate": "evaluate.sh",
                                             "faults": "faults.sh"}[args.cmd]] + sys.argv[2:])
    kw = dict(seed=args.seed, domain_id=args.domain, profile=args.profile,
              learn_mode=args.learn, command=command, quiet=args.quiet)
    if args.cmd == "demo":
        s = suites.demo(args.out, goal=args.goal, **kw)
    elif args.cmd == "evaluate":
        ops = dict(a.split(":=", 1) for a in args.operator_param)
        try:
            sensors = parse_sensors(args.sensor)
        except ValueError as e:
            parser.error(str(e))
        s = suites.evaluate(args.out, trials=args.trials, goal=args.goal,
                            phases=tuple(args.phases), operator_params=ops or None,
                            sensors=sensors or None, **kw)
    else:
        s = suites.faults(args.out, drops=args.drops, **kw)
    suites.print_table(s)
    for text, ok in s.get("checks", []):
        print(f"{'PASS' if ok else 'FAIL'}: {text}")
    print(f"report: {args.out}/report.md (and report.json, fig_*.svg)")
    print(json.dumps({"successes": s.get("successes"), "trials": s.get("trials")}))
    return 0 if all(ok for _, ok in s.get("checks", [])) else 1


if __name__ == "__main__":
    raise SystemExit(main())
