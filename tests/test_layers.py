"""The import rules of docs/design.md, held two ways: statically (every import statement in the
four packages, function-local ones included, against the layer order) and at run time (the
companion imported with mujoco, torch and gymnasium made unimportable)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("controllers", "sim", "firmware_bridge", "huauv_stack")
# Layer rank by module prefix, most specific first: a module may import only ranks <= its own.
LAYERS = (
    ("huauv_stack.companion", 4),
    ("huauv_stack.learn", 5),
    ("huauv_stack.errors", 3),
    ("huauv_stack", 6),  # cli, commands, benches: argparse and wiring
    ("firmware_bridge", 2),
    ("sim", 1),
    ("controllers", 0),
)
COMPANION_FORBIDDEN = ("sim", "huauv_stack.learn", "huauv_stack.commands", "huauv_stack.benches", "huauv_stack.cli",
                       "torch", "mujoco", "gymnasium")


def rank(module: str) -> int | None:
    for prefix, r in LAYERS:
        if module == prefix or module.startswith(prefix + "."):
            return r
    return None


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) of every import in the file, relative ones resolved."""
    tree = ast.parse(path.read_text(), str(path))
    here = module_name(path).split(".")
    is_pkg = path.name == "__init__.py"
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here if is_pkg else here[:-1]
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((node.lineno, mod))
            # `from pkg import submodule` imports pkg.submodule
            out += [(node.lineno, f"{mod}.{a.name}") for a in node.names if rank(f"{mod}.{a.name}") is not None]
    return out


def dynamic_imports_of(path: Path) -> list[tuple[int, str]]:
    """Calls that import by string (importlib.import_module, __import__, a gym entry point string)."""
    tree = ast.parse(path.read_text(), str(path))
    out = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
        if name in ("import_module", "__import__", "find_spec"):
            out.append((node.lineno, name))
        for kw in node.keywords:
            if kw.arg == "entry_point" and isinstance(kw.value, ast.Constant) and isinstance(kw.value.value, str):
                out.append((node.lineno, f"entry_point={kw.value.value!r}"))
    return out


def project_files() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def violations(files) -> list[str]:
    bad = []
    for path in files:
        me = module_name(path)
        mine = rank(me)
        companion = me.startswith("huauv_stack.companion")
        for line, mod in imports_of(path):
            r = rank(mod)
            where = f"{path.relative_to(ROOT)}:{line}"
            if r is not None and r > mine:
                bad.append(f"{where}: upward import of {mod} (layer {r} > {mine})")
            if companion and any(mod == f or mod.startswith(f + ".") for f in COMPANION_FORBIDDEN):
                bad.append(f"{where}: companion code imports {mod}")
        bad += [f"{path.relative_to(ROOT)}:{line}: dynamic import ({what})" for line, what in dynamic_imports_of(path)]
    return bad


def test_no_upward_dynamic_or_forbidden_import():
    assert violations(project_files()) == []


@pytest.mark.parametrize("source, expected", [
    ("from huauv_stack.learn import env\n", "upward import"),  # sim reaching up
    ("import importlib\nimportlib.import_module('huauv_stack.learn.env')\n", "dynamic import"),
    ("import gymnasium as gym\ngym.register(id='x', entry_point='sim.model:Thing')\n", "dynamic import"),
])
def test_rules_catch_a_bad_sim_module(source, expected):
    """The checker itself: a sim module written each bad way is reported."""
    fake = ROOT / "sim" / "_rule_probe.py"
    fake.write_text(source)
    try:
        found = violations([fake])
    finally:
        fake.unlink()
    assert any(expected in v for v in found), found


@pytest.mark.parametrize("source", ["import torch\n", "from sim.scenario import load_scenario\n",
                                    "from huauv_stack.learn.env import NavEnv\n", "import mujoco\n"])
def test_rules_catch_companion_reaching_out(source):
    fake = ROOT / "huauv_stack" / "companion" / "_rule_probe.py"
    fake.write_text(source)
    try:
        found = violations([fake])
    finally:
        fake.unlink()
    assert any("companion code imports" in v for v in found), found


# --- at run time --------------------------------------------------------------------------
# A meta-path finder that refuses the blocked packages, as if they were not installed.
BLOCK = """
import sys
class _Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in {mods}:
            raise ImportError('blocked: ' + name)
sys.meta_path.insert(0, _Block())
"""


def _imports_without(modules, blocked):
    code = BLOCK.format(mods=blocked) + "\n".join(f"import {m}" for m in modules)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    return r.returncode, r.stderr


def test_controllers_import_numpy_and_casadi_only():
    rc, err = _imports_without(
        ["controllers.geometric", "controllers.params", "controllers.types", "controllers.measurements",
         "controllers.noise", "controllers.beams", "controllers.rotation"],
        ["mujoco", "torch", "pymavlink", "gymnasium", "huauv_stack", "sim", "firmware_bridge"],
    )
    assert rc == 0, err


def test_companion_runtime_without_mujoco_torch_or_gymnasium():
    companion = sorted(module_name(p) for p in (ROOT / "huauv_stack" / "companion").rglob("*.py")
                       if p.name not in ("model.py", "codegen.py"))  # generation-time CasADi scripts
    rc, err = _imports_without(companion, ["mujoco", "torch", "gymnasium", "sim"])
    assert rc == 0, err
