#!/usr/bin/env python3
"""A pymavlink ground-control station, driven by tests/link_forward.rs and tests/link_gcs.rs.

It opens `--connect` (e.g. udpin:127.0.0.1:14551, the port a GS forwards
to, or udpout:127.0.0.1:14550, straight at a GS's vehicle port), sends a
HEARTBEAT as QGroundControl does (MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, from
255/190) once a second, and with --request SYSID sends MAV_CMD_REQUEST_MESSAGE
(param1 = 24, GPS_RAW_INT) to that vehicle every 0.5 s until the vehicle's
COMMAND_ACK comes back. At the end it prints one JSON object on stdout: the
messages it received per (sysid, type), the GS's stream requests it got
(COMMAND_LONG 511 from any sender: there must be none) and whether the ack came.
"""
import argparse
import json
import os
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--request", type=int, default=0, help="vehicle sysid to send MAV_CMD_REQUEST_MESSAGE to")
    a = ap.parse_args()

    conn = mavutil.mavlink_connection(a.connect, source_system=255, source_component=190, dialect="common")
    counts = {}
    got = {"set_interval_511": 0, "ack": None, "requests_sent": 0}
    due_hb = due_req = 0.0
    t0 = time.monotonic()
    while time.monotonic() - t0 < a.duration:
        t = time.monotonic() - t0
        if t >= due_hb:
            conn.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, mavlink2.MAV_STATE_ACTIVE)
            due_hb = t + 1.0
        # udpin learns its peer from the first datagram: request once traffic flows.
        if a.request and got["ack"] is None and t >= due_req and counts:
            conn.mav.command_long_send(a.request, 1, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0, 24, 0, 0, 0, 0, 0, 0)
            got["requests_sent"] += 1
            due_req = t + 0.5
        while True:
            m = conn.recv_match(blocking=False)
            if m is None:
                break
            typ = m.get_type()
            key = f"{m.get_srcSystem()}:{typ}"
            counts[key] = counts.get(key, 0) + 1
            if typ == "COMMAND_LONG" and m.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
                got["set_interval_511"] += 1
            if (typ == "COMMAND_ACK" and m.command == mavlink2.MAV_CMD_REQUEST_MESSAGE
                    and m.get_srcSystem() == a.request and got["ack"] is None):
                got["ack"] = {"result": m.result, "target_system": m.target_system, "target_component": m.target_component}
        time.sleep(0.002)
    got["counts"] = counts
    got["seq_lost"] = conn.mav_loss
    print(json.dumps(got))


if __name__ == "__main__":
    main()
