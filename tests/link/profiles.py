"""Named link settings (per direction; `up` = operator site → remote site).

DexROV (Birk et al., 2018): Ku-band VSAT, 768 kb/s operator→vessel, 256 kb/s back,
about 620 ms round trip; here 310 ms each way ± 20 ms (uniform) and 1 % loss.
"""

KB = 1000


def _both(first, second=None, **common):
    second = dict(first if second is None else second)
    return {"up": {**common, **first}, "down": {**common, **second}}


DEXROV = _both({"rate": 768 * KB}, {"rate": 256 * KB}, delay=0.310, jitter=0.020, loss=0.01,
               bucket=3028, queue_bytes=65536)

PROFILES = {
    "clear": _both({}, rate=0, delay=0.0, jitter=0.0, loss=0.0, ge=None, up=True,
                   mcast_ports=None),
    "dexrov": DEXROV,
    "dexrov-unlimited": _both({}, delay=0.310, jitter=0.020, loss=0.01, rate=0),
    "dexrov-10pct": _both({"rate": 768 * KB}, {"rate": 256 * KB}, delay=0.310, jitter=0.020,
                          loss=0.10, bucket=3028, queue_bytes=65536),
    "dexrov-64k": _both({"rate": 64 * KB}, {"rate": 64 * KB}, delay=0.310, jitter=0.020,
                        loss=0.01, bucket=3028, queue_bytes=65536),
    "dexrov-16k": _both({"rate": 16 * KB}, {"rate": 16 * KB}, delay=0.310, jitter=0.020,
                        loss=0.01, bucket=3028, queue_bytes=65536),
}


def spdp_port(domain_id):
    """The DDS discovery (SPDP) multicast port of a domain: 7400 + 250·d (RTPS 9.6.1.1)."""
    return 7400 + 250 * int(domain_id)


def discovery_only_multicast(domain_id):
    """`mcast_ports` for both directions: multicast crosses the link for discovery
    only. RustDDS sends every user sample to a reader's unicast *and* multicast
    locators; without this the multicast copy (port 7401 + 250·d) doubles the user
    traffic on the link (and the acknowledgements coming back)."""
    return {"mcast_ports": [spdp_port(domain_id)]}
