"""Where the commands write (issue 15): only where the user says, or under out/ in the current
folder; every output path is checked before any long work starts, so a bad one is one line and
exit 2 (a UserError) instead of a traceback after the trials ran. And JSON without NaN."""

from __future__ import annotations

import math
import time
from pathlib import Path

from huauv_stack.errors import UserError

OUT_DIR = Path("out")  # the default home of every output a user did not name


def output_file(path: str | None, flag: str, suffixes: tuple[str, ...] = ()) -> Path | None:
    """The file a flag names, checked: its folder exists (a folder under out/ is created) and is
    a folder, it is not a folder itself, and its suffix is one of `suffixes` (when given). None
    stays None."""
    if path is None:
        return None
    p = Path(path)
    if suffixes and p.suffix not in suffixes:
        raise UserError(f"{flag} {path}: give a {' or '.join(suffixes)} file name")
    if p.is_dir():
        raise UserError(f"{flag} {path}: is a folder, give a file name")
    parent = p.parent
    if not parent.is_absolute() and parent.parts[:1] == OUT_DIR.parts and not parent.exists():
        output_dir(str(parent), flag)  # out/...: the default home, made on demand
    if not parent.exists():
        raise UserError(f"{flag} {path}: folder {parent} does not exist (create it first)")
    if not parent.is_dir():
        raise UserError(f"{flag} {path}: {parent} is not a folder")
    return p


def output_dir(path: str, flag: str) -> Path:
    """A folder a flag names (created if missing); one line if it cannot be."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UserError(f"{flag} {path}: exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"{flag} {path}: cannot create the folder ({err.strerror})") from None
    return p


def default_file(kind: str, suffix: str) -> Path:
    """out/KIND/KIND-<local time>SUFFIX, its folder created: the default for an unnamed output."""
    folder = output_dir(str(OUT_DIR / kind), "out")
    return folder / time.strftime(f"{kind}-%Y%m%d-%H%M%S{suffix}")


def finite_json(obj):
    """obj with every NaN or infinity replaced by None (null): JSON has no NaN."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v) for v in obj]
    return obj


def fmt_xyz(v) -> str:
    """A 3-vector as '(x, y, z)' with plain numbers (no numpy reprs in messages)."""
    return "(" + ", ".join(f"{float(x):g}" for x in v) + ")"
