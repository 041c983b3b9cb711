"""`huauv fly --mavlink URL --policy P --target X,Y,Z`: the companion-side navigator
(huauv_stack/companion/navigator.py) against this project's SITL, ArduPilot (GUIDED) or PX4
(OFFBOARD) alike. This module is argparse and wiring only.
"""


from __future__ import annotations

import json
import signal
import sys
import time

import numpy as np

from huauv_stack.commands.outputs import default_file, finite_json, fmt_xyz, output_file
from huauv_stack.companion.navigator import FAILSAFE_GIVEUP_S, Navigator
from huauv_stack.errors import UserError


def _vector(text: str, what: str) -> np.ndarray:
    try:
        v = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise UserError(f"{what}: {text!r} is not X,Y,Z") from None
    if v.shape != (3,) or not np.isfinite(v).all():
        raise UserError(f"{what}: {text!r} must be three finite numbers X,Y,Z")
    return v


def _check_in_tank(target: np.ndarray, sc) -> None:
    """The target inside the scenario's tank (x, y within the walls, z between floor and top)."""
    hx, hy = sc.tank.half_xy
    lo = np.array([-hx, -hy, sc.tank.floor_z])
    hi = np.array([hx, hy, sc.tank.top_z])
    if np.any(target < lo) or np.any(target > hi):
        raise UserError(f"--target {fmt_xyz(target)} m is outside the tank of {sc.name} "
                        f"(x {lo[0]:g}..{hi[0]:g}, y {lo[1]:g}..{hi[1]:g}, z {lo[2]:g}..{hi[2]:g} m)")


def add_parser(sub) -> None:
    p = sub.add_parser("fly", help="companion-side navigator: fly a policy to a target over MAVLink")
    p.add_argument("--mavlink", default="udpout:127.0.0.1:14550",
                   help="autopilot URL (pymavlink): udpout:HOST:PORT (default udpout:127.0.0.1:14550, "
                        "the SITL's default), udpin:, tcp:HOST:PORT, or a serial device")
    p.add_argument("--policy", default="bba",
                   help="bba, bba-glide, bba-glide-late (or another BBA variant), bundled:NAME, a policy .npz, a run "
                        "folder (its policy.npz) or an .onnx")
    p.add_argument("--target", default=None, metavar="X,Y,Z",
                   help="target in the world frame (m; x east, y north, z up, origin on the water surface)")
    p.add_argument("--scenario", default=None, help="take the water level (and, with --task, the target) "
                                                  "from this scenario")
    p.add_argument("--task", default=None, choices=("air-water", "water-air"), help="with --scenario")
    p.add_argument("--water-z", type=float, default=None, help="water surface height, m (default 0)")
    p.add_argument("--noise", default="tank", help="sensor noise profile the EKF assumes (controllers.noise)")
    p.add_argument("--yaw", choices=("angle", "rate"), default="angle",
                   help="angle (default): the yaw change as a heading target relative to the current "
                        "heading (type_mask 0x09C7), the env's own semantics; rate: as a yaw rate "
                        "(0x05C7) held for the step")
    p.add_argument("--max-steps", type=int, default=500, help="navigation steps (0.2 s of vehicle time each) "
                   "before the mission ends as a timeout")
    p.add_argument("--pad-s", type=float, default=1.0, help="vehicle seconds of telemetry before arming")
    p.add_argument("--link-timeout", type=float, default=None,
                   help="wall seconds without telemetry before giving up (default 3; with the supervisor in "
                        f"flight {FAILSAFE_GIVEUP_S:g}, its failsafe holding and surfacing meanwhile)")
    p.add_argument("--no-supervisor", action="store_true", help="fly the policy without the supervisor")
    p.add_argument("--supervisor-param", action="append", default=[], metavar="NAME=VALUE",
                   help="override a supervisor parameter (docs/supervisor.md), repeatable")
    p.add_argument("--inject-fault", default=None, metavar="KIND@STEP[+N]",
                   help="failure injection for tests and drills: the learned policy fails from step STEP on "
                        "(for N steps; for ever without +N); KIND: nan, raise, late, range, shape")
    p.add_argument("--connect-timeout", type=float, default=60.0,
                   help="wall seconds to wait for the autopilot's first HEARTBEAT")
    p.add_argument("--tlog", default=None, help="telemetry log (default: out/fly/fly-<time>.tlog)")
    p.add_argument("--json", dest="json_out", default=None, metavar="FILE", help="write the mission summary")
    p.add_argument("--trace", default=None, metavar="FILE.npz", help="write the per-step trace")
    p.add_argument("--no-disarm", action="store_true", help="on exit only hold, never disarm")
    p.add_argument("--quiet", action="store_true", help="no log or progress lines on stderr")
    p.set_defaults(func=run)


def run(args) -> int:
    from controllers.noise import profile
    from firmware_bridge.companion import VehicleLink
    from firmware_bridge.telemetry import DecoderConfig

    water_z = 0.0
    target = None
    if args.scenario:
        from sim.scenario import load_scenario

        sc = load_scenario(args.scenario)
        water_z = sc.tank.water_z
        if args.task:
            target = np.asarray(sc.task(args.task).target, float)
    elif args.task:
        raise UserError("--task needs --scenario (the target comes from the scenario's task)")
    if args.water_z is not None:
        water_z = args.water_z
    if args.target is not None:
        target = _vector(args.target, "--target")
    if target is None:
        raise UserError("give --target X,Y,Z (or --scenario S --task T)")
    if args.scenario:
        _check_in_tank(target, sc)
    if args.max_steps < 1:
        raise UserError(f"--max-steps must be >= 1, got {args.max_steps}")
    for flag, v in (("--connect-timeout", args.connect_timeout), ("--pad-s", args.pad_s),
                    ("--link-timeout", args.link_timeout)):
        if v is not None and not (np.isfinite(v) and v > 0):
            raise UserError(f"{flag} must be a positive number of seconds, got {v:g}")
    json_out = output_file(args.json_out, "--json")
    trace_out = output_file(args.trace, "--trace", (".npz",))
    tlog_given = output_file(args.tlog, "--tlog")
    try:
        noise = profile(args.noise)
    except (KeyError, ValueError) as err:
        raise UserError(f"--noise: {err}") from None
    from huauv_stack.companion.loader import PolicySpecError, load_nav_policy

    try:
        policy = load_nav_policy(args.policy)
    except PolicySpecError as err:
        raise UserError(f"--policy {err}") from None
    if args.inject_fault:
        from huauv_stack.companion.supervisor import FaultyPolicy

        if not policy.learned:
            raise UserError("--inject-fault: give a learned policy (the BBA is the fallback itself)")
        try:
            policy.policy = FaultyPolicy.from_spec(policy.policy, args.inject_fault)
        except ValueError as err:
            raise UserError(f"--inject-fault: {err}") from None
    supervised = None
    if not args.no_supervisor:
        from huauv_stack.companion.supervisor import SupervisedPolicy, SupervisorParams

        params = SupervisorParams.from_cli(args.supervisor_param)
        # a learned policy flies with the paper's BBA as its fallback; a BBA spec (bba, bba-glide)
        # is itself what flies, under the same checks and failsafe
        supervised = (SupervisedPolicy(policy.policy, params) if policy.learned
                      else SupervisedPolicy(None, params, bba=policy.policy))
    link_timeout = 3.0 if args.link_timeout is None else args.link_timeout
    tlog = tlog_given or default_file("fly", ".tlog")  # never unasked into the current folder
    decoder = DecoderConfig(baro_sigma_m=noise.baro.sigma_m, depth_sigma_m=noise.depth.sigma_m)

    def log(text: str) -> None:
        if not args.quiet:
            print(f"[fly] {text}", file=sys.stderr, flush=True)

    tty = sys.stderr.isatty()
    last_print = [0.0]

    def progress(text: str) -> None:
        if args.quiet:
            return
        now = time.monotonic()
        if tty:
            print("\r" + text, end="", file=sys.stderr, flush=True)
        elif now - last_print[0] >= 1.0:
            last_print[0] = now
            print(text, file=sys.stderr, flush=True)

    try:
        vehicle = VehicleLink(args.mavlink, tlog_path=str(tlog), decoder=decoder)
    except ValueError as err:
        raise UserError(str(err)) from None
    if supervised is not None:
        supervised.log = log
    nav = Navigator(vehicle, policy, target, water_z, args.noise, args.yaw, args.max_steps, args.pad_s,
                    link_timeout, log, progress, not args.no_disarm, supervised)

    def on_term(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, on_term)
    # Ctrl-C (SIGINT) means hold, wherever the navigator was started: a shell starts a background
    # job with SIGINT ignored, and Python then leaves it ignored, so the handler is set here
    old_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    code = 1
    try:
        log(f"connecting to {args.mavlink}; target {fmt_xyz(np.round(target, 3))} m; policy {args.policy}; tlog {tlog}")
        vehicle.wait_heartbeat(args.connect_timeout)
        hb = vehicle.heartbeat
        log(f"autopilot {vehicle.target_system}:{vehicle.target_component} type {hb.type} autopilot {hb.autopilot}")
        result = nav.run()
        code = 0 if result.outcome == "arrived" else 1
    except TimeoutError as err:
        nav.result.outcome = "link_lost"
        nav.result.notes.append(str(err))
        log(f"no autopilot: {err}")
    finally:
        signal.signal(signal.SIGTERM, old)
        signal.signal(signal.SIGINT, old_int)
        if tty and not args.quiet:
            print(file=sys.stderr)
        summary = finite_json(nav.result.__dict__)  # NaN (not measured) is null: JSON has no NaN
        vehicle.close()
        log("mission: " + json.dumps(summary, allow_nan=False))
        if json_out:
            json_out.write_text(json.dumps(summary, indent=1, allow_nan=False) + "\n")
        if trace_out:
            np.savez(trace_out, trace=np.array(nav.trace), target=nav.target)
    return code
