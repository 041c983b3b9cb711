"""`huauv sitl --scenario S --mavlink URL --task T [--speedup K]`: the simulated vehicle as a
MAVLink autopilot (firmware_bridge.sitl; protocol in docs/mavlink.md)."""

from __future__ import annotations

import errno
import json
import math
import signal
import socket
import sys

from huauv_stack.errors import UserError


def _speedup(text: str) -> float:
    if text in ("max", "inf"):
        return math.inf
    try:
        k = float(text)
    except ValueError:
        raise UserError(f"--speedup: {text!r} is not a number (or 'max')") from None
    if not (k > 0 and math.isfinite(k)):
        raise UserError(f"--speedup: {text!r} must be a positive number (or 'max')")
    return k


def _origin(text: str):
    from firmware_bridge.frames import GeoOrigin

    try:
        lat, lon, alt = (float(x) for x in text.split(","))
    except ValueError:
        raise UserError(f"--origin: {text!r} is not LAT,LON,ALT (degrees, degrees, metres)") from None
    if not (-90 < lat < 90 and -180 <= lon <= 180 and math.isfinite(alt) and -500 <= alt <= 9000):
        raise UserError(f"--origin: {text!r} out of range (latitude -90..90, longitude -180..180, "
                        f"altitude -500..9000 m)")
    return GeoOrigin(lat, lon, alt)


def _check_port_free(url: str) -> None:
    """A server URL (udpin:/tcpin:) whose port another process holds: one line, exit 2.
    pymavlink binds with SO_REUSEADDR, so a second SITL would otherwise start silently and
    share the port with the first."""
    scheme, _, rest = url.partition(":")
    if scheme not in ("udpin", "tcpin") or ":" not in rest:
        return
    host, _, port = rest.rpartition(":")
    try:
        port_n = int(port)
    except ValueError:
        return  # the link reports a bad URL itself
    kind = socket.SOCK_DGRAM if scheme == "udpin" else socket.SOCK_STREAM
    with socket.socket(socket.AF_INET, kind) as s:
        try:
            s.bind((host or "0.0.0.0", port_n))
        except OSError as err:
            if err.errno == errno.EADDRINUSE:
                raise UserError(f"--mavlink {url}: port {port_n} is already in use (another huauv sitl?)") from None
            raise UserError(f"--mavlink {url}: {err.strerror}") from None


def add_parser(sub) -> None:
    p = sub.add_parser("sitl", help="the simulated vehicle as a MAVLink autopilot (SITL)")
    p.add_argument("--scenario", default="env1", help="built-in name (env1, env2) or a .toml path")
    p.add_argument("--mavlink", default="udpin:127.0.0.1:14550",
                   help="MAVLink URL as pymavlink opens it: udpin:HOST:PORT (default "
                        "udpin:127.0.0.1:14550; clients connect with udpout:), udpout:, tcpin:, tcp:, "
                        "or a serial device")
    p.add_argument("--task", default="air-water", choices=("air-water", "water-air"),
                   help="which task's start pose the vehicle spawns (and is held) at")
    p.add_argument("--speedup", default="1", metavar="K",
                   help="vehicle time per wall time: 1 = real time (default); K > 1 or 'max' runs "
                        "faster, in lockstep with a companion that stamps its setpoints")
    p.add_argument("--lockstep", choices=("auto", "on", "off"), default="auto",
                   help="auto (default): on when --speedup is not 1")
    p.add_argument("--lockstep-grace", type=float, default=3.0, metavar="S",
                   help="wall seconds lockstep waits for a stamped setpoint before running free (default 3)")
    p.add_argument("--sysid", type=int, default=1, help="MAVLink system id (default 1)")
    p.add_argument("--origin", default="-32.0750,-52.1650,0.0", metavar="LAT,LON,ALT",
                   help="geodetic position of world (0, 0, 0), the water surface at the tank centre: degrees, "
                        "degrees, metres AMSL (default -32.0750,-52.1650,0.0, FURG, Rio Grande; "
                        "GLOBAL_POSITION_INT, GPS_RAW_INT, GPS_GLOBAL_ORIGIN and HOME_POSITION use it)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--noise", default="tank", help="sensor noise profile (controllers.noise)")
    p.add_argument("--wind", action="store_true", help="OU wind gusts in air")
    p.add_argument("--control-hz", type=float, default=100.0, help="inner loop rate (divides 500)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="exit after S seconds of vehicle time (default: run until Ctrl-C)")
    p.add_argument("--summary-json", default=None, metavar="FILE", help="write counters at exit")
    p.add_argument("--list-params", action="store_true", help="print the parameter table and exit")
    p.add_argument("--quiet", action="store_true", help="no log lines")
    p.set_defaults(func=run)


def run(args) -> int:
    from firmware_bridge.params import ParamStore

    if args.list_params:
        for row in ParamStore().table():
            print(f"{row['name']:<16} {row['value']:>10g}  [{row['min']:g}, {row['max']:g}] {row['unit']:<9} "
                  f"{row['doc']}")
        return 0
    speedup = _speedup(args.speedup)
    origin = _origin(args.origin)
    _check_port_free(args.mavlink)
    if not 1 <= args.sysid <= 255:
        raise UserError(f"--sysid {args.sysid}: must be 1..255")
    if args.duration is not None and not args.duration > 0:
        raise UserError("--duration must be positive")

    from controllers.noise import profile
    from firmware_bridge.link import Link
    from firmware_bridge.sitl import SitlAutopilot, SitlConfig
    from firmware_bridge.telemetry import RangeLayout
    from sim.scenario import load_scenario
    from sim.sensors import beam_angles_rad
    from sim.simulator import SimConfig, Simulator

    scenario = load_scenario(args.scenario)
    task = scenario.task(args.task)
    try:
        noise = profile(args.noise)
    except (KeyError, ValueError) as err:
        raise UserError(f"--noise: {err}") from None
    try:
        sim = Simulator(scenario, SimConfig(control_hz=args.control_hz, wind=args.wind, noise=noise),
                        seed=args.seed)
    except ValueError as err:
        raise UserError(str(err)) from None
    lockstep = {"auto": None, "on": True, "off": False}[args.lockstep]
    if not args.lockstep_grace > 0:
        raise UserError("--lockstep-grace must be positive")
    cfg = SitlConfig(sysid=args.sysid, speedup=speedup, lockstep=lockstep, lockstep_grace_s=args.lockstep_grace,
                     origin=origin)
    try:
        link = Link(args.mavlink, cfg.sysid, cfg.compid)
    except ValueError as err:
        raise UserError(str(err)) from None
    layouts, azimuths = {}, {}
    for kind in ("lidar", "sonar"):
        az = beam_angles_rad(kind)
        azimuths[kind] = az
        frd = [-math.degrees(a) for a in az[::-1]]  # clockwise order
        layouts[kind] = RangeLayout(frd[0], (frd[-1] - frd[0]) / (len(frd) - 1))

    def log(text: str) -> None:
        if not args.quiet:
            print(f"[sitl {ap.t:8.2f} s] {text}", file=sys.stderr, flush=True)

    ap = SitlAutopilot(sim, link, task.start, 0.0, cfg, range_layouts=layouts, beam_azimuths=azimuths, log=log)
    log(f"{scenario.name} {args.task}: spawned at {tuple(task.start)}, held until armed; "
        f"MAVLink {args.mavlink} sysid {cfg.sysid}; speedup {args.speedup}"
        f"{' lockstep' if cfg.lockstep_on else ''}")

    def on_signal(signum, frame):
        ap.stop()

    old = signal.signal(signal.SIGTERM, on_signal)
    try:
        ap.run(until_sim_s=args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, old)
        summary = ap.summary()
        link.close()
        if args.summary_json:
            with open(args.summary_json, "w") as f:
                json.dump(summary, f, indent=1)
        log("stopped: " + ", ".join(f"{k} {v}" for k, v in summary.items()
                                    if k in ("sim_s", "wall_s", "speedup", "datagrams", "bad_datagrams",
                                             "mode_speedup", "rejected", "handler_errors")))
    return 0
