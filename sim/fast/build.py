"""Compile the fast simulator kernel (sim/fast/kernel.c) against the MuJoCo that is installed.

    python -m sim.fast.build        # gcc/cc -> sim/fast/_build/libhuauv_simfast-<key>.so

The kernel reads mjModel/mjData through MuJoCo's own headers and calls mj_step in the same
libmujoco the Python bindings loaded (the wheel ships both the headers and the library), so the
key in the library name hashes the C source, the MuJoCo version and the flags: a library built
for another source or another MuJoCo is never loaded. Without a compiler, or without the
headers, it says so and exits 0: the simulator then runs its numpy path (same physics, slower).
The build directory is git-ignored; nothing here is committed.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

from controllers.build import compile_shared, find_compiler

SOURCE = Path(__file__).parent / "kernel.c"
BUILD_DIR = Path(os.environ.get("HUAUV_SIMFAST_BUILD_DIR", Path(__file__).parent / "_build"))
BASENAME = "huauv_simfast"
# No -ffast-math and no FP contraction: the kernel repeats the numpy reference's IEEE
# operations in the same order wherever that order is known.
CFLAGS = ("-O2", "-fPIC", "-shared", "-std=c99", "-ffp-contract=off", "-fno-fast-math")


def mujoco_paths() -> tuple[Path, Path, str]:
    """(include dir, libmujoco file, version) of the installed mujoco wheel."""
    import mujoco

    root = Path(mujoco.__file__).parent
    libs = sorted(p for p in root.glob("libmujoco.so*") if p.is_file())
    if not libs:
        libs = sorted(p for p in root.glob("libmujoco*.dylib") if p.is_file())
    if not libs:
        raise FileNotFoundError(f"no libmujoco in {root}")
    return root / "include", libs[-1], mujoco.__version__


def build_key() -> str:
    inc, lib, version = mujoco_paths()
    h = hashlib.sha256(SOURCE.read_bytes())
    h.update(f"{version}|{lib.name}|{' '.join(CFLAGS)}".encode())
    return h.hexdigest()[:12]


def library_path() -> Path:
    suffix = ".dylib" if sys.platform == "darwin" else ".so"
    return BUILD_DIR / f"lib{BASENAME}-{build_key()}{suffix}"


def build(verbose: bool = True) -> Path | None:
    """Compile if needed; return the library path, or None when it cannot be built here."""
    lib = library_path()
    if lib.exists():
        if verbose:
            print(f"up to date: {lib}", file=sys.stderr)
        return lib
    cc = find_compiler()
    inc, mjlib, _ = mujoco_paths()
    if cc is None or not (inc / "mujoco" / "mujoco.h").exists():
        if verbose:
            why = "no C compiler found" if cc is None else f"no MuJoCo headers in {inc}"
            print(f"{why}: the simulator will use its numpy path", file=sys.stderr)
        return None
    cmd = [cc, *CFLAGS, f"-I{inc}", "-o", "{out}", str(SOURCE), str(mjlib), f"-Wl,-rpath,{mjlib.parent}", "-lm"]
    return compile_shared(cmd, lib, BASENAME, verbose)


def main() -> int:
    try:
        build()
    except (subprocess.CalledProcessError, FileNotFoundError) as exc:
        print(f"compiling the fast simulator kernel failed ({exc}); the numpy path remains",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
