#!/usr/bin/env python3
"""pymavlink wire-compatibility helper, driven by tests/link_pymavlink.rs.

Subcommands (all print one JSON document on stdout):

  read-tlog PATH            read a tlog with pymavlink's mavutil (MAVLink 2
                            parser, common dialect); list every message
  parse [--key HEX] HEX...  parse datagrams (hex) with the pymavlink MAVLink 2
                            parser; with --key, verify MAVLink 2 signatures
  build                     build HEARTBEAT, GLOBAL_POSITION_INT, ATTITUDE and
                            COMMAND_ACK frames with pymavlink, MAVLink 1 and 2
"""
import json
import os
import sys

os.environ["MAVLINK20"] = "1"  # before mavutil is imported: use the v2.0 parser

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v10 import common as m1  # noqa: E402
from pymavlink.dialects.v20 import common as m2  # noqa: E402


def fields(m):
    d = m.to_dict()
    if "type" in d:  # HEARTBEAT.type (MAV_TYPE) would clash with the message type
        d["mav_type"] = d.pop("type")
    d["type"] = d.pop("mavpackettype")
    d["sysid"] = m.get_srcSystem()
    d["compid"] = m.get_srcComponent()
    return d


def read_tlog(path):
    conn = mavutil.mavlink_connection(path, dialect="common", robust_parsing=True)
    size = os.path.getsize(path)
    out, bad = [], 0
    while True:
        m = conn.recv_msg()
        if m is None:
            if conn.f.tell() >= size:
                break
            continue
        if m.get_type() == "BAD_DATA":
            bad += 1
            continue
        d = fields(m)
        d["t_us"] = round(m._timestamp * 1e6)
        d["mavlink2"] = m._msgbuf[0] == 0xFD
        out.append(d)
    return {"messages": out, "bad": bad}


def parse(args):
    key = None
    if args and args[0] == "--key":
        key = bytes.fromhex(args[1])
        args = args[2:]
    mav = m2.MAVLink(None)
    mav.robust_parsing = True
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.allow_unsigned_callback = lambda _mav, _msgid: False
    out = []
    for h in args:
        for m in mav.parse_buffer(bytes.fromhex(h)) or []:
            d = fields(m) if m.get_type() != "BAD_DATA" else {"type": "BAD_DATA", "reason": m.reason}
            d["signed"] = bool(getattr(m, "_signed", False))
            d["mavlink2"] = m._msgbuf[0] == 0xFD if hasattr(m, "_msgbuf") else None
            out.append(d)
    return {"messages": out, "goodsig": mav.signing.goodsig_count, "badsig": mav.signing.badsig_count}


def build():
    out = []
    for version, mod in ((1, m1), (2, m2)):
        mav = mod.MAVLink(None, srcSystem=7, srcComponent=1)
        msgs = [
            mod.MAVLink_heartbeat_message(type=2, autopilot=3, base_mode=0, custom_mode=0, system_status=4, mavlink_version=3),
            mod.MAVLink_global_position_int_message(
                time_boot_ms=1000 * version, lat=-353632610, lon=1491652300, alt=584000,
                relative_alt=12000, vx=150, vy=-20, vz=5, hdg=9000),
            mod.MAVLink_attitude_message(
                time_boot_ms=1010 * version, roll=0.1, pitch=-0.2, yaw=3.0,
                rollspeed=0.01, pitchspeed=0.02, yawspeed=0.03),
            mod.MAVLink_command_ack_message(command=511, result=0),
        ]
        for m in msgs:
            buf = m.pack(mav)
            d = fields(m)
            d["sysid"], d["compid"] = 7, 1
            out.append({"version": version, "hex": bytes(buf).hex(), "fields": d})
    return {"frames": out}


def main(argv):
    if not argv:
        print(__doc__, file=sys.stderr)
        return 2
    cmd, rest = argv[0], argv[1:]
    if cmd == "read-tlog":
        res = read_tlog(rest[0])
    elif cmd == "parse":
        res = parse(rest)
    elif cmd == "build":
        res = build()
    else:
        print(f"unknown subcommand {cmd!r}", file=sys.stderr)
        return 2
    json.dump(res, sys.stdout, default=lambda o: bytes(o).hex())
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
