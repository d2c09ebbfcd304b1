"""The link emulator: two private network namespaces (operator site, remote site)
joined by a user-space relay between a TAP device in each, with delay, jitter,
Bernoulli / Gilbert–Elliott loss, a token-bucket rate with a bounded queue and
cut/restore per direction, changed at run time through a control socket. See
tests/link/README.md.

    from link import Link
    with Link(run_dir, seed=1, config=PROFILES["dexrov"]) as link:
        link.popen("op", [...]); link.cut(); link.stats()
"""

from .ctl import Control
from .netns import Link
from .profiles import PROFILES
