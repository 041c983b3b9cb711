"""`huauv check-scenario FILE|NAME`: validate a scenario file and summarise it."""

from __future__ import annotations


def add_parser(sub) -> None:
    p = sub.add_parser("check-scenario", help="validate a scenario TOML (by name or path)")
    p.add_argument("scenario", help="built-in name (env1, env2) or path to a .toml file")
    p.set_defaults(func=run)


def run(args) -> int:
    from sim.scenario import load_scenario

    s = load_scenario(args.scenario)
    kinds = {}
    for ob in s.obstacles:
        kinds[ob.kind] = kinds.get(ob.kind, 0) + 1
    print(f"{s.source}: ok: scenario {s.name!r}, tank {s.tank.size_xy[0]} x {s.tank.size_xy[1]} m, "
          f"{len(s.obstacles)} obstacles {kinds}, tasks {', '.join(s.tasks) or 'none'}")
    return 0
