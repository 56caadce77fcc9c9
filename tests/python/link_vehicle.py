#!/usr/bin/env python3
"""A pymavlink vehicle on any pymavlink connection string, driven by tests/link_*.rs.

It flies examples/pymavlink_vehicle.py's circle and sends the same telemetry
(HEARTBEAT 1 Hz, GLOBAL_POSITION_INT 20 Hz, ATTITUDE 50 Hz) over
`--connect` (udpout:H:P, tcp:H:P, tcpin:H:P, a serial device with --baud),
and its true state as SIM_STATE over UDP to --truth. It acknowledges
MAV_CMD_SET_MESSAGE_INTERVAL and MAV_CMD_REQUEST_MESSAGE addressed to it.
At the end it prints one JSON object on stdout: the commands it got, the
ground station's heartbeats it heard and pymavlink's own sequence-loss count.
"""
import argparse
import json
import math
import os
import random
import socket
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "examples"))
from pymavlink_vehicle import enu_to_geodetic, flight  # noqa: E402


class SerialFd(mavutil.mavfile):
    """A serial device (here a socat pty) through pymavlink's own mavfile
    machinery, opened with termios: pymavlink's `mavserial` needs pyserial,
    which the venv does not carry."""

    def __init__(self, path, baud, source_system, source_component):
        import termios
        import tty
        fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(fd)
        attrs = termios.tcgetattr(fd)
        speed = getattr(termios, f"B{baud}")
        attrs[4] = attrs[5] = speed
        termios.tcsetattr(fd, termios.TCSANOW, attrs)
        mavutil.mavfile.__init__(self, fd, path, source_system=source_system, source_component=source_component)

    def recv(self, n=None):
        try:
            return os.read(self.fd, n or 256)
        except BlockingIOError:
            return b""

    def write(self, buf):
        view = memoryview(buf)
        while len(view):
            try:
                view = view[os.write(self.fd, view):]
            except BlockingIOError:
                time.sleep(0.001)

    def close(self):
        os.close(self.fd)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--baud", type=int, default=57600)
    ap.add_argument("--truth", required=True)
    ap.add_argument("--site", required=True)
    ap.add_argument("--sysid", type=int, default=42)
    ap.add_argument("--duration", type=float, default=6.0)
    ap.add_argument("--gps-sigma", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()

    site = tuple(float(x) for x in a.site.split(","))
    truth = (a.truth.rsplit(":", 1)[0], int(a.truth.rsplit(":", 1)[1]))
    rng = random.Random(a.seed)
    if a.connect.startswith("/"):
        conn = SerialFd(a.connect, a.baud, a.sysid, 1)
    else:
        conn = mavutil.mavlink_connection(a.connect, baud=a.baud, source_system=a.sysid, source_component=1,
                                          dialect="common", autoreconnect=True)
    tsock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    class Out:
        def write(self, b):
            tsock.sendto(b, truth)

    mav_truth = mavlink2.MAVLink(Out(), srcSystem=a.sysid, srcComponent=1)
    intervals = {33: 0.05, 30: 0.02}
    due = {33: 0.0, 30: 0.0, "hb": 0.0, "truth": 0.0}
    report = {"set_interval": 0, "request_message": [], "gs_heartbeats": 0, "sent": 0, "other_commands": []}
    height = 175.0
    t0 = time.monotonic()
    while True:
        t = time.monotonic() - t0
        if t > a.duration:
            break
        e, n, vn, ve, yaw, roll, omega = flight(t, "circle", 60.0, 25.0)
        boot_ms = int(t * 1000)
        m = conn.mav
        if t >= due["hb"]:
            m.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_GENERIC, 0, 0, mavlink2.MAV_STATE_ACTIVE)
            report["sent"] += 1
            due["hb"] = t + 1.0
        if intervals[33] > 0 and t >= due[33]:
            g = enu_to_geodetic(site, e + rng.gauss(0, a.gps_sigma), n + rng.gauss(0, a.gps_sigma), height)
            m.global_position_int_send(boot_ms, int(round(g[0] * 1e7)), int(round(g[1] * 1e7)), int(round(g[2] * 1000)),
                                       int(round(height * 1000)), int(round(vn * 100)), int(round(ve * 100)), 0,
                                       int(round(math.degrees(yaw) % 360 * 100)) % 36000)
            report["sent"] += 1
            due[33] = t + intervals[33]
        if intervals[30] > 0 and t >= due[30]:
            m.attitude_send(boot_ms, roll, 0.0, yaw, 0.0, 0.0, omega)
            report["sent"] += 1
            due[30] = t + intervals[30]
        if t >= due["truth"]:
            g = enu_to_geodetic(site, e, n, height)
            cy, sy, cr, sr = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(roll / 2), math.sin(roll / 2)
            mav_truth.sim_state_send(cr * cy, sr * cy, sr * sy, cr * sy, roll, 0.0, yaw, 0, 0, -9.81, 0, 0, omega,
                                     g[0], g[1], g[2], 0, 0, vn, ve, 0.0, int(round(g[0] * 1e7)), int(round(g[1] * 1e7)))
            due["truth"] = t + 0.01
        while True:
            msg = conn.recv_match(blocking=False)
            if msg is None:
                break
            typ = msg.get_type()
            if typ == "HEARTBEAT" and msg.get_srcSystem() == 250:
                report["gs_heartbeats"] += 1
            elif typ == "COMMAND_LONG" and msg.target_system in (0, a.sysid):
                if msg.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
                    mid, us = int(msg.param1), msg.param2
                    if mid in intervals:
                        intervals[mid] = -1 if us < 0 else (us / 1e6 if us > 0 else intervals[mid])
                    report["set_interval"] += 1
                elif msg.command == mavlink2.MAV_CMD_REQUEST_MESSAGE:
                    report["request_message"].append([msg.get_srcSystem(), msg.get_srcComponent(), int(msg.param1)])
                else:
                    report["other_commands"].append(msg.command)
                m.command_ack_send(msg.command, mavlink2.MAV_RESULT_ACCEPTED, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        time.sleep(0.002)
    report["seq_lost"] = conn.mav_loss
    report["received"] = conn.mav_count
    print(json.dumps(report))
    conn.close()


if __name__ == "__main__":
    main()
