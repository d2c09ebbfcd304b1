"""What a link carries, by topic: a small RTPS reader for the relay's pcap captures
(`Control.capture`). Enough of RTPS 2.x (OMG DDSI-RTPS 2.5, 8.3 and 9.4) to say
which writer's data, repairs, heartbeats and acknowledgements filled the link.

    PYTHONPATH=tests python -m link.rtps CAPTURE.pcap [--seconds]

Every frame is attributed to one (topic, kind): the topic of the first DATA /
DATA_FRAG / HEARTBEAT / GAP / ACKNACK / NACK_FRAG submessage in it, by the
writer's entity id; topic names come from the SEDP publications and subscriptions
seen in the same capture (so start a capture before discovery, or names are
"writer 0x…"). Built-in endpoints are named by their fixed ids. IP fragments are
counted as "ip fragments" (the first fragment carries the RTPS header; it is
attributed as usual).
"""

import argparse
import struct
import sys
from collections import defaultdict

DATA, DATA_FRAG, HEARTBEAT, ACKNACK, GAP, NACK_FRAG, HEARTBEAT_FRAG = \
    0x15, 0x16, 0x07, 0x06, 0x08, 0x12, 0x13
KINDS = {DATA: "data", DATA_FRAG: "data_frag", HEARTBEAT: "heartbeat",
         ACKNACK: "acknack", GAP: "gap", NACK_FRAG: "nack_frag",
         HEARTBEAT_FRAG: "heartbeat_frag"}
BUILTIN = {
    0x000100C2: "SPDP", 0x000003C2: "SEDP publications", 0x000004C2: "SEDP subscriptions",
    0x000200C2: "participant message", 0x000003C7: "SEDP publications",
    0x000004C7: "SEDP subscriptions", 0x000100C7: "SPDP", 0x000200C7: "participant message",
    0x000003C4: "SEDP publications", 0x000004C4: "SEDP subscriptions",
    0x000100C4: "SPDP", 0x000200C4: "participant message",
}
PID_TOPIC_NAME, PID_ENDPOINT_GUID, PID_SENTINEL = 0x0005, 0x005A, 0x0001


def frames(path):
    """(t_ns, frame) from a pcap with nanosecond timestamps."""
    with open(path, "rb") as f:
        head = f.read(24)
        if len(head) < 24 or struct.unpack("<I", head[:4])[0] != 0xA1B23C4D:
            raise ValueError(f"{path}: not a nanosecond pcap")
        while True:
            rec = f.read(16)
            if len(rec) < 16:
                return
            sec, nsec, incl, _ = struct.unpack("<IIII", rec)
            data = f.read(incl)
            if len(data) < incl:
                return
            yield sec * 1_000_000_000 + nsec, data


def udp_payload(frame):
    """The UDP payload of an Ethernet/IPv4 frame, or None (with "ipfrag" for a
    non-first IP fragment)."""
    if len(frame) < 34 or frame[12:14] != b"\x08\x00" or frame[23] != 17:
        return None
    ihl = (frame[14] & 0x0F) * 4
    if int.from_bytes(frame[20:22], "big") & 0x1FFF:
        return "ipfrag"
    return frame[14 + ihl + 8:]


def _param_list(buf, little):
    """PID → value of a CDR parameter list."""
    out, i, fmt = {}, 0, "<HH" if little else ">HH"
    while i + 4 <= len(buf):
        pid, ln = struct.unpack(fmt, buf[i:i + 4])
        pid &= 0x3FFF
        if pid == PID_SENTINEL:
            break
        out.setdefault(pid, buf[i + 4:i + 4 + ln])
        i += 4 + ln
    return out


def _string(v, little):
    n = struct.unpack("<I" if little else ">I", v[:4])[0]
    return v[4:4 + n].rstrip(b"\0").decode(errors="replace")


def submessages(rtps):
    """(kind id, flags, body) of an RTPS message."""
    if len(rtps) < 20 or rtps[:4] != b"RTPS":
        return
    i = 20
    while i + 4 <= len(rtps):
        sid, flags = rtps[i], rtps[i + 1]
        little = flags & 1
        ln = struct.unpack("<H" if little else ">H", rtps[i + 2:i + 4])[0]
        body = rtps[i + 4:i + 4 + ln] if ln else rtps[i + 4:]
        yield sid, flags, body
        if ln == 0:
            return
        i += 4 + ln


def entity(body, offset):
    return int.from_bytes(body[offset:offset + 4], "big")


class Census:
    """Bytes and frames per (topic, kind), and the writer → topic map."""

    def __init__(self):
        self.topic = dict(BUILTIN)
        self.rows = defaultdict(lambda: [0, 0])  # (topic, kind) -> [frames, bytes]
        self.first_ns = self.last_ns = None

    def name(self, eid):
        return self.topic.get(eid, f"writer 0x{eid:08x}")

    def add(self, t_ns, frame):
        self.first_ns = t_ns if self.first_ns is None else self.first_ns
        self.last_ns = t_ns
        p = udp_payload(frame)
        if p is None:
            key = ("other", "-")
        elif p == "ipfrag":
            key = ("ip fragments", "-")
        else:
            key = None
            for sid, flags, body in submessages(p):
                if sid in (DATA, DATA_FRAG):
                    self._learn(sid, flags, body)
                if sid in (DATA, DATA_FRAG):  # extraFlags, octetsToInlineQos, reader, writer
                    key = key or (self.name(entity(body, 8)), KINDS[sid])
                elif sid in KINDS:  # reader, writer first
                    key = key or (self.name(entity(body, 4)), KINDS[sid])
            key = key or ("rtps other", "-")
        r = self.rows[key]
        r[0] += 1
        r[1] += len(frame)

    def _learn(self, sid, flags, body):
        """Topic names from SEDP DATA (unfragmented only)."""
        if sid != DATA or entity(body, 8) not in (0x000003C2, 0x000004C2):
            return
        little = flags & 1
        octets = struct.unpack("<H" if little else ">H", body[2:4])[0]
        i = 4 + octets
        if flags & 0x02:  # inline QoS: a parameter list up to its sentinel
            fmt = "<HH" if little else ">HH"
            while i + 4 <= len(body):
                pid, ln = struct.unpack(fmt, body[i:i + 4])
                i += 4 + ln
                if pid == PID_SENTINEL:
                    break
        payload = body[i:]
        if len(payload) < 4 or not flags & 0x04:  # no serialized data
            return
        plittle = payload[1] in (0x03, 0x01)  # PL_CDR_LE / CDR_LE
        params = _param_list(payload[4:], plittle)
        if PID_TOPIC_NAME in params and PID_ENDPOINT_GUID in params:
            guid = params[PID_ENDPOINT_GUID]
            self.topic[int.from_bytes(guid[12:16], "big")] = _string(params[PID_TOPIC_NAME],
                                                                     plittle)

    def table(self):
        """Rows (topic, kind, frames, bytes, bit/s), largest first."""
        span = max(1e-9, ((self.last_ns or 0) - (self.first_ns or 0)) / 1e9)
        rows = [(t, k, n, b, b * 8 / span) for (t, k), (n, b) in self.rows.items()]
        return sorted(rows, key=lambda r: -r[3]), span


def census(path):
    c = Census()
    for t, f in frames(path):
        c.add(t, f)
    return c


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m link.rtps", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("pcap")
    args = p.parse_args(argv)
    rows, span = census(args.pcap).table()
    total = sum(r[3] for r in rows)
    print(f"{args.pcap}: {span:.1f} s, {total} bytes, {total * 8 / span / 1000:.1f} kb/s")
    print(f"{'topic':40s} {'kind':14s} {'frames':>8s} {'bytes':>10s} {'kb/s':>8s}")
    for t, k, n, b, bps in rows:
        print(f"{t[:40]:40s} {k:14s} {n:8d} {b:10d} {bps / 1000:8.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
