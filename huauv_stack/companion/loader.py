"""The one way to load a navigation policy (docs/design.md): the evaluation, the demo and the
companion's navigator all call `load_nav_policy(spec)`.

spec: "bba" (the paper's behaviour-based algorithm), "bba-glide" (its gliding variant, the
demonstrator), `bundled:NAME` (a folder of huauv_stack/bundled), a policy .npz, a training run
folder (its policy.npz) or an exported .onnx. Every policy answers `act(obs, context)`: the BBA
reads the NavContext, the learned ones look at the observation alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from huauv_stack.companion.bba import BBA, BbaParams, NavContext
from huauv_stack.companion.policy import POLICY_FILE, load_policy
from huauv_stack.errors import UserError

BUNDLED_DIR = Path(__file__).resolve().parents[1] / "bundled"
BBA_SPECS = ("bba", "bba-glide")  # the paper's BBA, and its gliding variant (the demonstrator)


class PolicySpecError(UserError):
    """A policy spec that names nothing loadable; the message says what and why (the CLI prints it
    as one line, as every UserError)."""


def bundled_names() -> list[str]:
    """The bundled policies that hold weights."""
    if not BUNDLED_DIR.exists():
        return []
    return sorted(p.name for p in BUNDLED_DIR.iterdir() if (p / POLICY_FILE).exists())


def resolve_policy_path(spec: str) -> Path | None:
    """The file or folder a spec names (None for the BBAs); PolicySpecError if there is none."""
    if spec in BBA_SPECS:
        return None
    if spec.startswith("bundled:"):
        name = spec.split(":", 1)[1]
        path = BUNDLED_DIR / name
        if not (path / POLICY_FILE).exists():
            have = ", ".join(bundled_names()) or "none"
            raise PolicySpecError(f"{spec}: no bundled policy {name!r} (bundled: {have})")
        return path
    path = Path(spec)
    if not path.exists():
        raise PolicySpecError(f"{spec}: no such file or directory (use bba, bba-glide, bundled:NAME or a path)")
    return path


@dataclass
class NavPolicy:
    """A loaded policy behind one calling convention. `learned` is False for the BBAs."""

    spec: str
    policy: object
    learned: bool
    path: Path | None = None

    def reset(self) -> None:
        self.policy.reset()

    def act(self, obs, context: NavContext) -> np.ndarray:
        return self.policy.act(obs) if self.learned else self.policy.act(obs, context)


def load_nav_policy(spec: str) -> NavPolicy:
    path = resolve_policy_path(spec)
    if path is None:
        return NavPolicy(spec, BBA(BbaParams(glide=spec == "bba-glide")), learned=False)
    try:
        if path.suffix == ".onnx":
            from huauv_stack.companion.onnx_policy import OnnxPolicy  # onnxruntime, only when asked for

            return NavPolicy(spec, OnnxPolicy(path), learned=True, path=path)
        return NavPolicy(spec, load_policy(path), learned=True, path=path)
    except ImportError as err:
        raise PolicySpecError(f"{spec}: ONNX runtime support missing ({err})") from None
    except (FileNotFoundError, ValueError) as err:
        raise PolicySpecError(f"{spec}: {err}") from None
