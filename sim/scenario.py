"""Scenario files: the TOML schema of docs/design.md and docs/scenarios.md, loaded by name or path, validated strictly.

Every error is a ScenarioError whose message names the file, the key and the reason, on one line.
Geometry is world ENU-like, z up, metres.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

# The vehicle must fit at a start or target: half the hull diagonal (0.47 m square) is 0.33 m.
VEHICLE_CLEARANCE_M = 0.35
TASKS = ("air-water", "water-air")


class ScenarioError(ValueError):
    """A scenario file is wrong. str(err) is one line: 'file: key: reason'."""


@dataclass(frozen=True)
class Tank:
    size_xy: tuple[float, float]
    floor_z: float
    top_z: float
    water_z: float

    @property
    def half_xy(self) -> tuple[float, float]:
        return (self.size_xy[0] / 2.0, self.size_xy[1] / 2.0)


@dataclass(frozen=True)
class Cylinder:
    """Vertical column (riser) from z[0] to z[1]."""

    center: tuple[float, float]
    radius: float
    z: tuple[float, float]
    kind: str = "cylinder"

    def signed_distance(self, p: np.ndarray) -> float:
        radial = math.hypot(p[0] - self.center[0], p[1] - self.center[1]) - self.radius
        axial = max(self.z[0] - p[2], p[2] - self.z[1])
        return _combine(radial, axial)


@dataclass(frozen=True)
class Box:
    """Oriented box (wall, half wall): full extents `size`, rotated by yaw_deg about z."""

    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw_deg: float = 0.0
    kind: str = "box"

    def signed_distance(self, p: np.ndarray) -> float:
        c, s = math.cos(math.radians(self.yaw_deg)), math.sin(math.radians(self.yaw_deg))
        d = np.asarray(p, dtype=float) - np.asarray(self.center)
        local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
        q = np.abs(local) - np.asarray(self.size) / 2.0
        outside = float(np.linalg.norm(np.maximum(q, 0.0)))
        inside = float(min(max(q[0], q[1], q[2]), 0.0))
        return outside + inside


@dataclass(frozen=True)
class Pipe:
    """A cylinder of `radius` between two points, any orientation."""

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    radius: float
    kind: str = "pipe"

    def signed_distance(self, p: np.ndarray) -> float:
        a, b = np.asarray(self.start), np.asarray(self.end)
        ab = b - a
        t = float(np.clip(np.dot(np.asarray(p) - a, ab) / np.dot(ab, ab), 0.0, 1.0))
        return float(np.linalg.norm(np.asarray(p) - (a + t * ab))) - self.radius


def _combine(radial: float, axial: float) -> float:
    if radial > 0 and axial > 0:
        return math.hypot(radial, axial)
    return max(radial, axial)


Obstacle = Cylinder | Box | Pipe


@dataclass(frozen=True)
class Task:
    start: tuple[float, float, float]
    target: tuple[float, float, float]


@dataclass(frozen=True)
class Scenario:
    name: str
    tank: Tank
    obstacles: tuple[Obstacle, ...] = ()
    tasks: dict[str, Task] = field(default_factory=dict)
    goal_min: tuple[float, float, float] = (0.0, 0.0, 0.0)
    goal_max: tuple[float, float, float] = (0.0, 0.0, 0.0)
    source: str = "<memory>"

    def task(self, name: str) -> Task:
        if name not in self.tasks:
            raise ScenarioError(
                f"{self.source}: task.{name}: not defined (defined: {', '.join(self.tasks) or 'none'})"
            )
        return self.tasks[name]

    def obstacle_clearance(self, p: np.ndarray) -> float:
        """Distance from p to the nearest obstacle's surface (negative inside; inf with none)."""
        p = np.asarray(p, dtype=float)
        return float(min((ob.signed_distance(p) for ob in self.obstacles), default=np.inf))

    def clearance(self, p: np.ndarray) -> float:
        """Distance from p to the nearest obstacle or tank boundary (negative inside)."""
        p = np.asarray(p, dtype=float)
        hx, hy = self.tank.half_xy
        d = min(hx - abs(p[0]), hy - abs(p[1]), p[2] - self.tank.floor_z, self.tank.top_z - p[2])
        return float(min(d, self.obstacle_clearance(p)))

    def is_free(self, p: np.ndarray, margin_m: float = VEHICLE_CLEARANCE_M) -> bool:
        return self.clearance(p) >= margin_m


# --- parsing --------------------------------------------------------------------------------

_TOP_KEYS = {"name", "tank", "obstacle", "task", "training"}
_TANK_KEYS = {"size_xy", "floor_z", "top_z", "water_z"}
_OBSTACLE_KEYS = {
    "cylinder": {"kind", "center", "radius", "z"},
    "box": {"kind", "center", "size", "yaw_deg"},
    "pipe": {"kind", "start", "end", "radius"},
}
_OPTIONAL = {"box": {"yaw_deg"}}
_TASK_KEYS = {"start", "target"}
_TRAINING_KEYS = {"goal_min", "goal_max"}


class _Ctx:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, reason: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {key}: {reason}")

    def table(self, value: object, key: str) -> dict:
        if not isinstance(value, dict):
            raise self.fail(key, f"must be a table, got {type(value).__name__}")
        return value

    def keys(self, table: dict, key: str, allowed: set[str], optional: set[str] = frozenset()) -> None:
        for k in table:
            if k not in allowed:
                raise self.fail(f"{key}.{k}" if key else k, f"unknown key (allowed: {', '.join(sorted(allowed))})")
        for k in sorted(allowed - optional):
            if k not in table:
                raise self.fail(f"{key}.{k}" if key else k, "missing required key")

    def number(self, value: object, key: str, positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise self.fail(key, f"must be a finite number, got {value!r}")
        if positive and value <= 0:
            raise self.fail(key, f"must be > 0, got {value!r}")
        return float(value)

    def vector(self, value: object, key: str, n: int) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != n:
            raise self.fail(key, f"must be a list of {n} numbers, got {value!r}")
        return tuple(self.number(v, f"{key}[{i}]") for i, v in enumerate(value))


def parse_scenario(data: dict, source: str = "<memory>") -> Scenario:
    """Validate a parsed TOML document and build the Scenario."""
    ctx = _Ctx(source)
    ctx.keys(data, "", _TOP_KEYS, optional={"obstacle", "task", "training"})
    name = data["name"]
    if not isinstance(name, str) or not name:
        raise ctx.fail("name", "must be a non-empty string")

    t = ctx.table(data["tank"], "tank")
    ctx.keys(t, "tank", _TANK_KEYS)
    size_xy = ctx.vector(t["size_xy"], "tank.size_xy", 2)
    if min(size_xy) <= 0:
        raise ctx.fail("tank.size_xy", f"must be positive, got {list(size_xy)}")
    tank = Tank(
        size_xy=size_xy,  # type: ignore[arg-type]
        floor_z=ctx.number(t["floor_z"], "tank.floor_z"),
        top_z=ctx.number(t["top_z"], "tank.top_z"),
        water_z=ctx.number(t["water_z"], "tank.water_z"),
    )
    if not tank.floor_z < tank.water_z < tank.top_z:
        raise ctx.fail("tank.water_z", "must lie between floor_z and top_z")

    raw_obs = data.get("obstacle", [])
    if not isinstance(raw_obs, list):
        raise ctx.fail("obstacle", "must be an array of tables ([[obstacle]])")
    obstacles = tuple(_parse_obstacle(ctx, o, f"obstacle[{i}]", tank) for i, o in enumerate(raw_obs))

    tasks: dict[str, Task] = {}
    raw_tasks = ctx.table(data.get("task", {}), "task")
    for tname, tv in raw_tasks.items():
        key = f"task.{tname}"
        if tname not in TASKS:
            raise ctx.fail(key, f"unknown task (allowed: {', '.join(TASKS)})")
        tv = ctx.table(tv, key)
        ctx.keys(tv, key, _TASK_KEYS)
        tasks[tname] = Task(
            start=ctx.vector(tv["start"], f"{key}.start", 3),  # type: ignore[arg-type]
            target=ctx.vector(tv["target"], f"{key}.target", 3),  # type: ignore[arg-type]
        )

    hx, hy = tank.half_xy
    m = VEHICLE_CLEARANCE_M
    if "training" in data:
        tr = ctx.table(data["training"], "training")
        ctx.keys(tr, "training", _TRAINING_KEYS)
        gmin = ctx.vector(tr["goal_min"], "training.goal_min", 3)
        gmax = ctx.vector(tr["goal_max"], "training.goal_max", 3)
        if any(a >= b for a, b in zip(gmin, gmax, strict=True)):
            raise ctx.fail("training.goal_max", "must exceed goal_min on every axis")
    else:
        gmin = (-hx + 2 * m, -hy + 2 * m, tank.floor_z + 2 * m)
        gmax = (hx - 2 * m, hy - 2 * m, tank.top_z - 3 * m)

    scen = Scenario(name, tank, obstacles, tasks, gmin, gmax, source)  # type: ignore[arg-type]
    for tname, task in tasks.items():
        for which in ("start", "target"):
            p = np.asarray(getattr(task, which))
            key = f"task.{tname}.{which}"
            if not (abs(p[0]) < hx and abs(p[1]) < hy and tank.floor_z < p[2] < tank.top_z):
                raise ctx.fail(key, f"point {list(p)} is outside the tank")
            c = scen.clearance(p)
            if c < m:
                raise ctx.fail(
                    key,
                    f"point {list(p)} overlaps an obstacle or wall (clearance {c:.2f} m < {m} m)",
                )
        if np.linalg.norm(np.subtract(task.start, task.target)) < 1.0:
            raise ctx.fail(f"task.{tname}.target", "must be at least 1 m from start")
    return scen


def _parse_obstacle(ctx: _Ctx, raw: object, key: str, tank: Tank) -> Obstacle:
    o = ctx.table(raw, key)
    kind = o.get("kind")
    if kind not in _OBSTACLE_KEYS:
        raise ctx.fail(f"{key}.kind", f"must be one of {', '.join(_OBSTACLE_KEYS)}, got {kind!r}")
    ctx.keys(o, key, _OBSTACLE_KEYS[kind], _OPTIONAL.get(kind, set()))
    hx, hy = tank.half_xy
    if kind == "cylinder":
        ob: Obstacle = Cylinder(
            center=ctx.vector(o["center"], f"{key}.center", 2),  # type: ignore[arg-type]
            radius=ctx.number(o["radius"], f"{key}.radius", positive=True),
            z=ctx.vector(o["z"], f"{key}.z", 2),  # type: ignore[arg-type]
        )
        if ob.z[0] >= ob.z[1]:
            raise ctx.fail(f"{key}.z", "must be [bottom, top] with bottom < top")
        pts = [(*ob.center, ob.z[0]), (*ob.center, ob.z[1])]
    elif kind == "box":
        ob = Box(
            center=ctx.vector(o["center"], f"{key}.center", 3),  # type: ignore[arg-type]
            size=ctx.vector(o["size"], f"{key}.size", 3),  # type: ignore[arg-type]
            yaw_deg=ctx.number(o.get("yaw_deg", 0.0), f"{key}.yaw_deg"),
        )
        if min(ob.size) <= 0:
            raise ctx.fail(f"{key}.size", "extents must be positive")
        pts = [ob.center]
    else:
        ob = Pipe(
            start=ctx.vector(o["start"], f"{key}.start", 3),  # type: ignore[arg-type]
            end=ctx.vector(o["end"], f"{key}.end", 3),  # type: ignore[arg-type]
            radius=ctx.number(o["radius"], f"{key}.radius", positive=True),
        )
        if np.allclose(ob.start, ob.end):
            raise ctx.fail(f"{key}.end", "must differ from start")
        pts = [ob.start, ob.end]
    for p in pts:
        if not (abs(p[0]) <= hx and abs(p[1]) <= hy and tank.floor_z <= p[2] <= tank.top_z):
            raise ctx.fail(f"{key}", f"obstacle point {list(p)} is outside the tank")
    return ob


def builtin_names() -> list[str]:
    root = resources.files("sim") / "scenarios"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name ("env1") or any TOML file of the same schema by path."""
    s = str(name_or_path)
    if s in builtin_names():
        path = Path(str(resources.files("sim") / "scenarios" / f"{s}.toml"))
    else:
        path = Path(s)
        if not path.exists():
            raise ScenarioError(
                f"{s}: -: no such file, and not a built-in (built-ins: {', '.join(builtin_names())})"
            )
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{path}: -: not valid TOML ({err})") from None
    return parse_scenario(data, source=str(path))


def scenario_to_toml(s: Scenario) -> str:
    """Write a scenario in the schema (used by the procedural generator; round-trips)."""

    def v(x: tuple[float, ...]) -> str:
        return "[" + ", ".join(f"{float(a):.4f}" for a in x) + "]"

    t = s.tank
    lines = [
        f'name = "{s.name}"',
        "[tank]",
        f"size_xy = {v(t.size_xy)}",
        f"floor_z = {t.floor_z}",
        f"top_z = {t.top_z}",
        f"water_z = {t.water_z}",
    ]
    for ob in s.obstacles:
        lines.append("[[obstacle]]")
        lines.append(f'kind = "{ob.kind}"')
        if isinstance(ob, Cylinder):
            lines += [f"center = {v(ob.center)}", f"radius = {ob.radius}", f"z = {v(ob.z)}"]
        elif isinstance(ob, Box):
            lines += [f"center = {v(ob.center)}", f"size = {v(ob.size)}", f"yaw_deg = {ob.yaw_deg}"]
        else:
            lines += [f"start = {v(ob.start)}", f"end = {v(ob.end)}", f"radius = {ob.radius}"]
    for name, task in s.tasks.items():
        lines += [f"[task.{name}]", f"start = {v(task.start)}", f"target = {v(task.target)}"]
    lines += ["[training]", f"goal_min = {v(s.goal_min)}", f"goal_max = {v(s.goal_max)}"]
    return "\n".join(lines) + "\n"


def write_scenario_file(s: Scenario, folder: str | Path) -> Path:
    """`folder`/NAME.toml holding scenario_to_toml(s), rewritten (atomically) only when its text
    differs: a row's scenario_sha256 is the file's, and an unchanged file keeps its cache hits."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{s.name}.toml"
    text = scenario_to_toml(s)
    if not path.is_file() or path.read_text() != text:
        tmp = path.with_suffix(".toml.tmp")
        tmp.write_text(text)
        tmp.replace(path)
    return path
