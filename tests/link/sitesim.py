"""`world.sim` with its topics under a prefix, for a second robot in another site:
`python -m link.sitesim --prefix /rov --domain N ...` publishes `/rov/joint_states`
and takes `/rov/limb/{left,right}/joint_command` (every other flag as world.sim)."""

import sys

from world import sim


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    prefix = ""
    if "--prefix" in argv:
        i = argv.index("--prefix")
        prefix = argv[i + 1].rstrip("/")
        del argv[i:i + 2]
    sim.STATE_TOPIC = f"{prefix}/joint_states" if prefix else sim.STATE_TOPIC
    sim.COMMAND_TOPIC = f"{prefix}/limb/{{side}}/joint_command" if prefix else sim.COMMAND_TOPIC
    return sim.main(argv)


if __name__ == "__main__":
    raise SystemExit(main())
