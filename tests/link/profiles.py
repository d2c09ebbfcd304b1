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
    "clear": _both({}, rate=0, delay=0.0, jitter=0.0, loss=0.0, ge=None, up=True),
    "dexrov": DEXROV,
    "dexrov-10pct": _both({"rate": 768 * KB}, {"rate": 256 * KB}, delay=0.310, jitter=0.020,
                          loss=0.10, bucket=3028, queue_bytes=65536),
    "dexrov-64k": _both({"rate": 64 * KB}, {"rate": 64 * KB}, delay=0.310, jitter=0.020,
                        loss=0.01, bucket=3028, queue_bytes=65536),
    "dexrov-16k": _both({"rate": 16 * KB}, {"rate": 16 * KB}, delay=0.310, jitter=0.020,
                        loss=0.01, bucket=3028, queue_bytes=65536),
}
