#!/usr/bin/env python3
"""A small simulated vehicle written with pymavlink: the pattern for pairing
your own vehicle or simulator with the uavbeam ground station.

It flies a circle (or, with --pattern eight, a figure-eight) at constant
altitude above the ground station — or, with --pattern loiter|survey|patrol|
corridor|free, the very mission a `uavbeam-sim vehicle` flies (the same
trajectory for the same --seed and --sysid, Gauss–Markov noise included): its
true states come from `uavbeam-sim mission` (--sim-bin, default $UAVBEAM_SIM
or uavbeam-sim on PATH), so there is one definition of every mission — and sends
  * to the GS (--gcs):   HEARTBEAT 1 Hz, GLOBAL_POSITION_INT (noisy GPS, 20 Hz),
                         ATTITUDE (50 Hz); it honours MAV_CMD_SET_MESSAGE_INTERVAL
                         with a COMMAND_ACK and changes its rates;
  * to the front-end emulator's truth channel (--truth): its TRUE state as
    SIM_STATE (with the degE7 lat_int/lon_int extension fields) every 10 ms.

    python examples/pymavlink_vehicle.py --gcs udpout:127.0.0.1:14550 \
        --truth udpout:127.0.0.1:14560 --site=-35.363261,149.165230,609 --duration 20

Addresses are pymavlink connection strings for where it sends (udpout:HOST:PORT;
a bare HOST:PORT is accepted too).
"""
import argparse
import math
import os
import random
import socket
import subprocess
import sys
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

A = 6378137.0
F = 1 / 298.257223563
E2 = F * (2 - F)


def geodetic_to_ecef(lat, lon, h):
    lat, lon = math.radians(lat), math.radians(lon)
    n = A / math.sqrt(1 - E2 * math.sin(lat) ** 2)
    return ((n + h) * math.cos(lat) * math.cos(lon),
            (n + h) * math.cos(lat) * math.sin(lon),
            (n * (1 - E2) + h) * math.sin(lat))


def ecef_to_geodetic(x, y, z):
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    lat = math.atan2(z, p * (1 - E2))
    for _ in range(10):  # converges to < 1e-12 rad in a few steps
        n = A / math.sqrt(1 - E2 * math.sin(lat) ** 2)
        h = p / math.cos(lat) - n
        lat = math.atan2(z, p * (1 - E2 * n / (n + h)))
    n = A / math.sqrt(1 - E2 * math.sin(lat) ** 2)
    h = p / math.cos(lat) - n
    return math.degrees(lat), math.degrees(lon), h


def enu_to_geodetic(site, e, n, u):
    lat0, lon0 = math.radians(site[0]), math.radians(site[1])
    x0, y0, z0 = geodetic_to_ecef(*site)
    sl, cl, so, co = math.sin(lat0), math.cos(lat0), math.sin(lon0), math.cos(lon0)
    dx = -so * e - sl * co * n + cl * co * u
    dy = co * e - sl * so * n + cl * so * u
    dz = cl * n + sl * u
    return ecef_to_geodetic(x0 + dx, y0 + dy, z0 + dz)


def flight(t, pattern, radius, speed, centre=(50.0, 50.0)):
    """The true horizontal state at t: ENU position (m), NED velocity (m/s),
    NED yaw (rad, from north, clockwise), coordinated-turn roll and yaw rate."""
    if pattern == "eight":  # lemniscate of Gerono, 2R wide, R tall; `speed` at the crossing
        w = speed / (radius * math.sqrt(2))
        p = w * t
        e, n = centre[0] + radius * math.sin(p), centre[1] + radius / 2 * math.sin(2 * p)
        ve, vn = radius * w * math.cos(p), radius * w * math.cos(2 * p)
        ae, an = -radius * w * w * math.sin(p), -2 * radius * w * w * math.sin(2 * p)
    else:  # counter-clockwise circle
        w = speed / radius
        p = w * t
        e, n = centre[0] + radius * math.cos(p), centre[1] + radius * math.sin(p)
        ve, vn = -radius * w * math.sin(p), radius * w * math.cos(p)
        ae, an = -radius * w * w * math.cos(p), -radius * w * w * math.sin(p)
    v2 = ve * ve + vn * vn
    yaw_rate = (vn * ae - ve * an) / v2
    roll = math.atan(math.sqrt(v2) * yaw_rate / 9.80665)  # left turn: left wing down (< 0)
    return e, n, vn, ve, math.atan2(ve, vn), roll, yaw_rate


MISSIONS = ["loiter", "survey", "patrol", "corridor", "free"]


class MissionTable:
    """The true flight of `uavbeam-sim mission`, sampled at 100 Hz and
    interpolated linearly in between (as the Rust vehicle samples its own)."""

    def __init__(self, sim_bin, pattern, seconds, seed, sysid, config=None, max_turn_rate=0.0):
        cmd = [sim_bin, "mission", "--pattern", pattern, "--seconds", str(seconds), "--rate", "100",
               "--seed", str(seed), "--sysid", str(sysid)]
        if config:
            cmd += ["--config", config]
        if max_turn_rate > 0:
            cmd += ["--max-turn-rate", str(max_turn_rate)]
        try:
            out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        except FileNotFoundError:
            sys.exit(f"error: --pattern {pattern} needs uavbeam-sim: {sim_bin} not found (give --sim-bin)")
        except subprocess.CalledProcessError as e:
            sys.exit(f"error: {' '.join(cmd)}: {e.stderr.strip()}")
        self.rows = [[float(x) for x in line.split(",")] for line in out.splitlines()[1:] if line]
        self.rate = 100.0

    def at(self, t):
        """(e, n, up, vn, ve, yaw, roll, yaw_rate) at t."""
        x = min(max(t * self.rate, 0.0), len(self.rows) - 1.0)
        i = min(int(x), len(self.rows) - 2)
        s = x - i
        a, b = self.rows[i], self.rows[i + 1]
        out = [a[k] + s * (b[k] - a[k]) for k in range(1, 9)]
        dyaw = (b[6] - a[6] + math.pi) % (2 * math.pi) - math.pi  # yaw along the shorter arc
        out[5] = a[6] + s * dyaw
        return out


class GpsError:
    """SPEC §9 GPS error per axis: e(k+1) = phi e(k) + sigma sqrt(1 - phi^2) eps, phi = exp(-dt/tau)
    (white when tau = 0), plus a constant offset; the vertical axis has its own sigma."""

    def __init__(self, rng, sigma, tau, sigma_z, offset):
        self.rng, self.sigma, self.tau, self.offset = rng, [sigma, sigma, sigma_z], tau, offset
        self.e, self.t = None, None

    def at(self, t):
        phi = math.exp(-(t - self.t) / self.tau) if (self.tau > 0 and self.e is not None) else 0.0
        prev = self.e or [0.0, 0.0, 0.0]
        q = math.sqrt(max(0.0, 1.0 - phi * phi))
        self.e = [phi * prev[i] + self.rng.gauss(0, self.sigma[i] * q) for i in range(3)]
        self.t = t
        return [self.e[i] + self.offset[i] for i in range(3)]


def udpout(s):
    """`udpout:HOST:PORT` (or `HOST:PORT`) -> (host, port)."""
    host, port = s.removeprefix("udpout:").rsplit(":", 1)
    return host, int(port)


def heading_cdeg(yaw):
    """GLOBAL_POSITION_INT.hdg in centidegrees, 0..35999: rounding first, then
    wrapping (a yaw a hair below 0 would otherwise round to 36000, invalid)."""
    return int(round(math.degrees(yaw) * 100)) % 36000


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gcs", default="udpout:127.0.0.1:14550", help="the GS's MAVLink address")
    ap.add_argument("--truth", default="udpout:127.0.0.1:14560", help="the front-end emulator's truth channel")
    ap.add_argument("--site", default="-35.363261,149.165230,609")
    ap.add_argument("--sysid", type=int, default=42)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--gps-sigma", type=float, default=5.0, help="GPS noise per horizontal axis (m)")
    ap.add_argument("--height", type=float, default=175.0, help="above the array (m)")
    ap.add_argument("--radius", type=float, default=60.0)
    ap.add_argument("--speed", type=float, default=25.0, help="m/s")
    ap.add_argument("--pattern", choices=["circle", "eight"] + MISSIONS, default="circle")
    ap.add_argument("--sim-bin", default=os.environ.get("UAVBEAM_SIM", "uavbeam-sim"),
                    help="uavbeam-sim, for the mission patterns")
    ap.add_argument("--world", help="world file for the mission patterns ([mission], [motion])")
    ap.add_argument("--seed", type=int, default=1)
    # The world as it is (SPEC §9): what a real GPS, radio and pilot do to the telemetry.
    ap.add_argument("--gps-tau", type=float, default=0.0,
                    help="GPS error correlation time (s, first-order Gauss-Markov); 0 = white")
    ap.add_argument("--gps-offset", default="0,0,0", help="constant GPS offset E,N,U (m)")
    ap.add_argument("--gps-vertical-sigma", type=float, default=0.0, help="GPS vertical error (m)")
    ap.add_argument("--latency-ms", type=float, default=0.0,
                    help="telemetry delay: fixes keep their sample time and arrive this much later")
    ap.add_argument("--jitter-ms", type=float, default=0.0, help="uniform ± jitter on the delay (ms)")
    ap.add_argument("--max-turn-rate", type=float, default=0.0,
                    help="manoeuvres: turns up to this rate (deg/s) on the mission patterns")
    a = ap.parse_args()
    for name, v in [("--gps-tau", a.gps_tau), ("--gps-vertical-sigma", a.gps_vertical_sigma),
                    ("--latency-ms", a.latency_ms), ("--jitter-ms", a.jitter_ms), ("--max-turn-rate", a.max_turn_rate)]:
        if not (v >= 0.0 and math.isfinite(v)):
            sys.exit(f"error: {name}: expected a finite value >= 0, found {v}")
    if a.jitter_ms > a.latency_ms:
        sys.exit(f"error: --jitter-ms {a.jitter_ms} exceeds --latency-ms {a.latency_ms}")
    try:
        offset = [float(x) for x in a.gps_offset.split(",")]
        assert len(offset) == 3
    except (ValueError, AssertionError):
        sys.exit(f"error: --gps-offset: expected E,N,U in metres, found {a.gps_offset!r}")
    if a.max_turn_rate > 0 and a.pattern not in MISSIONS:
        sys.exit(f"error: --max-turn-rate needs a mission pattern ({', '.join(MISSIONS)})")

    site = tuple(float(x) for x in a.site.split(","))
    gcs, truth = udpout(a.gcs), udpout(a.truth)
    rng = random.Random(a.seed)
    table = (MissionTable(a.sim_bin, a.pattern, a.duration + 1, a.seed, a.sysid, a.world, a.max_turn_rate)
             if a.pattern in MISSIONS else None)
    gps_err = GpsError(rng, a.gps_sigma, a.gps_tau, a.gps_vertical_sigma, offset)
    delayed = []  # (arrival time, send function), in arrival order
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setblocking(False)

    class Out:
        def __init__(self, dest):
            self.dest = dest

        def write(self, b):
            sock.sendto(b, self.dest)

    mav = mavlink2.MAVLink(Out(gcs), srcSystem=a.sysid, srcComponent=1)
    mav_truth = mavlink2.MAVLink(Out(truth), srcSystem=a.sysid, srcComponent=1)
    intervals = {33: 0.05, 30: 0.02}  # GLOBAL_POSITION_INT, ATTITUDE
    due = {33: 0.0, 30: 0.0, "hb": 0.0, "truth": 0.0}
    t0 = time.monotonic()
    acks = 0
    while True:
        t = time.monotonic() - t0
        if t > a.duration:
            break
        if table:
            e, n, up, vn, ve, yaw, roll, omega = table.at(t)
        else:
            e, n, vn, ve, yaw, roll, omega = flight(t, a.pattern, a.radius, a.speed)
            up = a.height
        boot_ms = int(t * 1000)
        if t >= due["hb"]:
            mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_GENERIC, 0, 0, mavlink2.MAV_STATE_ACTIVE)
            due["hb"] = t + 1.0
        def later(send):
            # Telemetry keeps its sample time (boot_ms) and arrives L +- J later, in order.
            d = a.latency_ms + (rng.uniform(-a.jitter_ms, a.jitter_ms) if a.jitter_ms > 0 else 0.0)
            arrival = max(t + d / 1000.0, delayed[-1][0] if delayed else 0.0)
            delayed.append((arrival, send))

        if intervals[33] > 0 and t >= due[33]:
            de, dn, du = gps_err.at(t)
            gn = enu_to_geodetic(site, e + de, n + dn, up + du)
            vel = (vn, ve)
            later(lambda gn=gn, boot_ms=boot_ms, up=up, vel=vel, yaw=yaw: mav.global_position_int_send(
                boot_ms, int(round(gn[0] * 1e7)), int(round(gn[1] * 1e7)), int(round(gn[2] * 1000)),
                int(round(up * 1000)), int(round(vel[0] * 100)), int(round(vel[1] * 100)), 0, heading_cdeg(yaw)))
            due[33] = t + intervals[33]
        if intervals[30] > 0 and t >= due[30]:
            later(lambda boot_ms=boot_ms, roll=roll, yaw=yaw, omega=omega:
                  mav.attitude_send(boot_ms, roll, 0.0, yaw, 0.0, 0.0, omega))
            due[30] = t + intervals[30]
        while delayed and delayed[0][0] <= t:
            delayed.pop(0)[1]()
        if t >= due["truth"]:
            g = enu_to_geodetic(site, e, n, up)
            cy, sy, cr, sr = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(roll / 2), math.sin(roll / 2)
            mav_truth.sim_state_send(cr * cy, sr * cy, sr * sy, cr * sy, roll, 0.0, yaw, 0, 0, -9.81, 0, 0, omega,
                                     g[0], g[1], g[2], 0, 0, vn, ve, 0.0,
                                     int(round(g[0] * 1e7)), int(round(g[1] * 1e7)))
            due["truth"] = t + 0.01
        # Answer stream requests.
        try:
            while True:
                data, _ = sock.recvfrom(65536)
                for m in mav.parse_buffer(data) or []:
                    if m.get_type() == "COMMAND_LONG" and m.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
                        msg_id, us = int(m.param1), m.param2
                        if msg_id in intervals:
                            intervals[msg_id] = -1 if us < 0 else (us / 1e6 if us > 0 else intervals[msg_id])
                        mav.command_ack_send(m.command, mavlink2.MAV_RESULT_ACCEPTED)
                        acks += 1
        except BlockingIOError:
            pass
        time.sleep(0.002)
    print(f"vehicle {a.sysid}: flew {a.duration:.0f} s, acknowledged {acks} stream requests", file=sys.stderr)


if __name__ == "__main__":
    main()
