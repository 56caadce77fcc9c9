#!/usr/bin/env python3
"""A simulated vehicle written with MAVSDK: pairing a MAVSDK-based vehicle
(or companion computer) with the uavbeam ground station.

MAVSDK for Python >= 4 (PyPI `mavsdk`) is the native binding: the C++ library
runs inside this process, no mavsdk_server. This script is an autopilot-type
MAVSDK instance (`Configuration.create_manual(sysid, 1, True)`, component 1)
with an outgoing UDP connection to the GS (`udpout://HOST:PORT`). It flies the
same circle (or `--pattern eight`) as `pymavlink_vehicle.py` and, through
`TelemetryServer`, publishes
  * GLOBAL_POSITION_INT (`publish_position`, noisy GPS, 20 Hz) and
  * ATTITUDE (`publish_attitude`, 50 Hz).
MAVSDK itself sends HEARTBEAT at 1 Hz (MAV_TYPE_GENERIC, MAV_AUTOPILOT_GENERIC,
base_mode 0) and answers the GS's MAV_CMD_SET_MESSAGE_INTERVAL with
COMMAND_ACK ACCEPTED without changing any rate: the rates are whatever this
script publishes at.

Two MAVSDK details the script handles:
  * ATTITUDE's time_boot_ms is taken from `EulerAngle.timestamp_us` (default 0:
    every attitude after the first would carry the same timestamp and the GS
    would drop it as a duplicate). GLOBAL_POSITION_INT gets MAVSDK's own clock
    (ms since the Mavsdk instance was made), so we stamp attitudes with the
    time since then too.
  * MAVSDK has no API for SIM_STATE, and a second MAVSDK connection would get
    all the telemetry as well. The truth the front-end emulator needs
    (SIM_STATE with lat_int/lon_int, docs/truth-channel.md) is therefore
    encoded with pymavlink and sent on a plain UDP socket to --truth.

    python examples/mavsdk_vehicle.py --gcs udpout:127.0.0.1:14550 \\
        --truth udpout:127.0.0.1:14560 --site=-35.363261,149.165230,609 --duration 20
"""
import argparse
import math
import os
import random
import socket
import sys
import threading
import time

sys.dont_write_bytecode = True  # no examples/__pycache__ from the import below
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
# Geodesy, the flight path and the pymavlink MAVLink 2 dialect (for SIM_STATE).
from pymavlink_vehicle import enu_to_geodetic, flight, mavlink2  # noqa: E402

import mavsdk  # noqa: E402
from mavsdk import ConnectionResult, LogLevel, Mavsdk, Configuration, log_subscribe  # noqa: E402
from mavsdk.plugins.telemetry_server import (  # noqa: E402
    AngularVelocityBody, EulerAngle, Heading, Position, TelemetryServer, VelocityNed)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    # pymavlink-style connection strings (udpout:HOST:PORT; a bare HOST:PORT works too).
    ap.add_argument("--gcs", default="udpout:127.0.0.1:14550", help="the GS's MAVLink address")
    ap.add_argument("--truth", default="udpout:127.0.0.1:14560", help="the front-end emulator's truth channel")
    ap.add_argument("--site", default="-35.363261,149.165230,609")
    ap.add_argument("--sysid", type=int, default=43)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--gps-sigma", type=float, default=5.0, help="GPS noise per horizontal axis (m)")
    ap.add_argument("--height", type=float, default=175.0, help="above the array (m)")
    ap.add_argument("--radius", type=float, default=60.0)
    ap.add_argument("--speed", type=float, default=25.0, help="m/s")
    ap.add_argument("--pattern", choices=["circle", "eight"], default="circle")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--verbose", action="store_true", help="show MAVSDK's debug log")
    a = ap.parse_args()

    site = tuple(float(x) for x in a.site.split(","))
    gcs = a.gcs.removeprefix("udpout:")
    host, port = a.truth.removeprefix("udpout:").rsplit(":", 1)
    truth = (host, int(port))
    rng = random.Random(a.seed)

    # MAVSDK logs through a callback: count the stream requests it answers
    # (it logs each SET_MESSAGE_INTERVAL it accepts) and keep its debug chatter quiet.
    requests = []
    lock = threading.Lock()

    def on_log(level, message, _file, _line):
        if message.startswith("Setting interval for msg id"):
            with lock:
                requests.append(message)
        return level < LogLevel.INFO and not a.verbose  # True = suppress

    log_subscribe(on_log)

    with Mavsdk(Configuration.create_manual(a.sysid, 1, True)) as drone:
        t0 = time.monotonic()  # ~ MAVSDK's own boot clock (GLOBAL_POSITION_INT's time_boot_ms)
        result = drone.add_any_connection(f"udpout://{gcs}")
        if result != ConnectionResult.SUCCESS:
            sys.exit(f"cannot connect udpout://{gcs}: {result.name}")
        telemetry = TelemetryServer(drone.server_component())

        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        mav_truth = mavlink2.MAVLink(None, srcSystem=a.sysid, srcComponent=1)
        due = {"pos": 0.0, "att": 0.0, "truth": 0.0}
        while True:
            t = time.monotonic() - t0
            if t > a.duration:
                break
            e, n, vn, ve, yaw, roll, yaw_rate = flight(t, a.pattern, a.radius, a.speed)
            if t >= due["pos"]:
                g = enu_to_geodetic(site, e + rng.gauss(0, a.gps_sigma), n + rng.gauss(0, a.gps_sigma), a.height)
                telemetry.publish_position(Position(g[0], g[1], g[2], a.height), VelocityNed(vn, ve, 0.0),
                                           # hdg must be 0..35999 cdeg: round, then wrap
                                           Heading((round(math.degrees(yaw) * 100) % 36000) / 100))
                due["pos"] = t + 0.05
            if t >= due["att"]:
                telemetry.publish_attitude(
                    EulerAngle(math.degrees(roll), 0.0, math.degrees(yaw), int(t * 1e6)),
                    AngularVelocityBody(0.0, 0.0, yaw_rate))
                due["att"] = t + 0.02
            if t >= due["truth"]:
                g = enu_to_geodetic(site, e, n, a.height)
                cy, sy, cr, sr = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(roll / 2), math.sin(roll / 2)
                msg = mavlink2.MAVLink_sim_state_message(
                    cr * cy, sr * cy, sr * sy, cr * sy, roll, 0.0, yaw, 0, 0, -9.81, 0, 0, yaw_rate,
                    g[0], g[1], g[2], 0, 0, vn, ve, 0.0, int(round(g[0] * 1e7)), int(round(g[1] * 1e7)))
                sock.sendto(msg.pack(mav_truth), truth)
                due["truth"] = t + 0.01
            time.sleep(0.002)
    with lock:
        n_req = len(requests)
    print(f"vehicle {a.sysid} (MAVSDK {mavsdk.__version__}): flew {a.duration:.0f} s, "
          f"acknowledged {n_req} stream requests (rates unchanged)", file=sys.stderr)


if __name__ == "__main__":
    main()
