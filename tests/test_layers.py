"""Layering: imports only point down, and the companion-side runtime needs neither mujoco nor torch."""

import subprocess
import sys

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
        ["controllers.geometric", "controllers.params", "controllers.types"],
        ["mujoco", "torch", "pymavlink", "gymnasium", "huauv_stack", "sim", "firmware_bridge"],
    )
    assert rc == 0, err


def test_companion_runtime_without_mujoco_or_torch():
    rc, err = _imports_without(
        ["huauv_stack.ekf", "huauv_stack.bba", "huauv_stack.supervisor", "huauv_stack.onnx_policy",
         "sim.observation", "sim.beams", "sim.measurements", "sim.noise"],
        ["mujoco", "torch", "gymnasium"],
    )
    assert rc == 0, err
