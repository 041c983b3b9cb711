"""The one way to load a navigation policy (docs/design.md): the evaluation, the demo and the
companion's navigator all call `load_nav_policy(spec)`.

spec: "bba" (the paper's behaviour-based algorithm) or another name of BBA_VARIANTS in
companion/bba.py (its gliding variants: the demonstrators and the probe teachers), `bundled:NAME` (a
folder of huauv_stack/bundled), a policy .npz, a training run folder (its policy.npz) or an
exported .onnx. Every policy answers `act(obs, context)`: the BBA reads the NavContext, the
learned ones look at the observation alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from huauv_stack.companion.bba import BBA_VARIANTS, NavContext, make_bba
from huauv_stack.companion.policy import POLICY_FILE, load_policy
from huauv_stack.errors import UserError

BUNDLED_DIR = Path(__file__).resolve().parents[1] / "bundled"
BBA_SPECS = tuple(BBA_VARIANTS)  # the paper's BBA and its observation-only variants (the demonstrators)
_BBA_NAMES = ", ".join(BBA_SPECS)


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
    if spec in BBA_VARIANTS:  # the registry itself: a benchmark may add a variant to sweep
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
        raise PolicySpecError(f"{spec}: no such file or directory (use {_BBA_NAMES}, bundled:NAME or a path)")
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


POLICY_SUFFIXES = (".npz", ".onnx")


def _check_policy_path(spec: str, path: Path) -> Path:
    """The policy file a path names, or a PolicySpecError that says what the path holds instead."""
    if path.is_dir():
        if (path / POLICY_FILE).is_file():
            return path / POLICY_FILE
        held = sorted(c.name for c in path.iterdir())
        if not held:
            raise PolicySpecError(f"{spec}: empty folder (a run folder holds {POLICY_FILE})")
        shown = ", ".join(held[:5]) + (", ..." if len(held) > 5 else "")
        hint = (f"; checkpoint.pt is the learner, export it: huauv export --policy {spec} --out F.onnx"
                if "checkpoint.pt" in held else "")
        raise PolicySpecError(f"{spec}: folder without {POLICY_FILE} (it holds {shown}){hint}")
    if path.suffix == ".pt":
        raise PolicySpecError(f"{spec}: a .pt checkpoint is not flown directly; give its run folder (policy.npz) "
                              f"or export it: huauv export --policy {spec} --out F.onnx")
    if path.suffix not in POLICY_SUFFIXES:
        raise PolicySpecError(f"{spec}: not a policy file (expected a policy .npz, an .onnx, a run folder, "
                              f"bundled:NAME or {_BBA_NAMES})")
    return path


def load_nav_policy(spec: str) -> NavPolicy:
    """The policy a spec names; PolicySpecError (one line: the spec and what is wrong) otherwise."""
    path = resolve_policy_path(spec)
    if path is None:
        return NavPolicy(spec, make_bba(spec), learned=False)
    file = _check_policy_path(spec, path)
    if file.suffix == ".onnx":
        try:
            from huauv_stack.companion.onnx_policy import OnnxPolicy  # onnxruntime, only when asked for
        except ImportError as err:
            raise PolicySpecError(f"{spec}: ONNX runtime support missing ({err})") from None
        try:
            return NavPolicy(spec, OnnxPolicy(file), learned=True, path=path)
        except (FileNotFoundError, ValueError) as err:
            reason = str(err).removeprefix(f"{file}: ").splitlines()[0]
            raise PolicySpecError(f"{spec}: {reason[:200]}") from None
    try:
        return NavPolicy(spec, load_policy(file), learned=True, path=path)
    except (FileNotFoundError, ValueError):
        raise PolicySpecError(f"{spec}: not a policy file (numpy cannot read it as a policy .npz written by "
                              f"huauv train)") from None
