#!/usr/bin/env python3
"""A MAVLink 2 signed vehicle written with pymavlink, driven by
tests/rel_signing.rs.

    rel_signed_peer.py GS_PORT KEY_HEX LAT LON ALT_M DURATION_S N_BAD

From its main socket it sends signed HEARTBEAT (1 Hz), GLOBAL_POSITION_INT
and ATTITUDE (20 Hz) and answers the GS's COMMAND_LONG with a signed
COMMAND_ACK; every datagram from the GS is parsed by pymavlink with the key
(unsigned frames not allowed) so their signatures are checked.
Half-way, from a second ("other") socket, it sends N_BAD of each: unsigned
frames, frames signed with a wrong key, replays of frames signed earlier with
the right key, and MAVLink 1 frames — all claiming the vehicle's sysid.
Prints one JSON document: what it sent, what it received on each socket and
pymavlink's signature counts.
"""
import json
import os
import select
import socket
import sys
import time

os.environ["MAVLINK20"] = "1"

from pymavlink.dialects.v10 import common as m1  # noqa: E402
from pymavlink.dialects.v20 import common as m2  # noqa: E402

EPOCH_2015 = 1420070400


def now_ts():
    return int((time.time() - EPOCH_2015) * 100000)


def signer(key, link_id):
    mav = m2.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.signing.secret_key = key
    mav.signing.link_id = link_id
    mav.signing.sign_outgoing = True
    mav.signing.timestamp = now_ts()
    return mav


def main():
    gs_port, key_hex, lat, lon, alt, duration, n_bad = sys.argv[1:8]
    gs = ("127.0.0.1", int(gs_port))
    key = bytes.fromhex(key_hex)
    lat, lon, alt, duration, n_bad = float(lat), float(lon), float(alt), float(duration), int(n_bad)

    main_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    main_sock.bind(("127.0.0.1", 0))
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    other.bind(("127.0.0.1", 0))

    good = signer(key, 1)
    wrong = signer(bytes(32), 1)  # right layout, wrong secret
    unsigned = m2.MAVLink(None, srcSystem=1, srcComponent=1)
    v1 = m1.MAVLink(None, srcSystem=1, srcComponent=1)
    rx = m2.MAVLink(None)
    rx.robust_parsing = True
    rx.signing.secret_key = key
    rx.signing.allow_unsigned_callback = lambda _mav, _msgid: False

    sent = {"signed": 0, "unsigned": 0, "wrong_key": 0, "replayed": 0, "v1": 0}
    got = {"main_datagrams": 0, "other_datagrams": 0, "types": {}, "acks_sent": 0}
    history = []
    t0 = time.time()
    boot = 0
    next_hb = next_pos = t0
    bad_sent = False

    def pos_msg(mod, t_ms):
        return mod.MAVLink_global_position_int_message(
            t_ms, int(lat * 1e7), int(lon * 1e7), int(alt * 1000), 100000, 0, 0, 0, 65535)

    while time.time() - t0 < duration:
        now = time.time()
        t_ms = int((now - t0) * 1000) + 1000
        if now >= next_hb:
            b = m2.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3).pack(good)
            main_sock.sendto(b, gs)
            sent["signed"] += 1
            next_hb += 1.0
        if now >= next_pos:
            for m in (pos_msg(m2, t_ms), m2.MAVLink_attitude_message(t_ms, 0.1, 0.05, 1.0, 0, 0, 0)):
                b = m.pack(good)
                main_sock.sendto(b, gs)
                sent["signed"] += 1
                if len(history) < 50:
                    history.append(b)
            next_pos += 0.05
        if not bad_sent and now - t0 > duration / 2:
            bad_sent = True
            for i in range(n_bad):
                tb = t_ms + 1 + i
                other.sendto(pos_msg(m2, tb).pack(unsigned), gs)
                sent["unsigned"] += 1
                other.sendto(pos_msg(m2, tb).pack(wrong), gs)
                sent["wrong_key"] += 1
                other.sendto(history[i % len(history)], gs)
                sent["replayed"] += 1
                other.sendto(pos_msg(m1, tb).pack(v1), gs)
                sent["v1"] += 1
                if i % 20 == 19:
                    time.sleep(0.005)
        r, _, _ = select.select([main_sock, other], [], [], 0.005)
        for s in r:
            data, _ = s.recvfrom(65536)
            if s is other:
                got["other_datagrams"] += 1
                continue
            got["main_datagrams"] += 1
            for m in rx.parse_buffer(data) or []:
                t = m.get_type()
                got["types"][t] = got["types"].get(t, 0) + 1
                if t == "COMMAND_LONG" and m.command == 511:
                    ack = m2.MAVLink_command_ack_message(511, 0, 0, 0, m.get_srcSystem(), m.get_srcComponent())
                    main_sock.sendto(ack.pack(good), gs)
                    sent["signed"] += 1
                    got["acks_sent"] += 1
    out = {
        "main_port": main_sock.getsockname()[1],
        "other_port": other.getsockname()[1],
        "sent": sent,
        "received": got,
        "goodsig": rx.signing.goodsig_count,
        "badsig": rx.signing.badsig_count,
        "unsigned_rejected": rx.signing.reject_count,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
