"""Compile the committed generated C into a shared library loaded by controllers.native.

    python -m controllers.build            # gcc/cc -> controllers/_build/libhuauv_controller-<sha>.so

The library name carries the first 12 hex digits of the SHA-256 of the C source, so a library
built from another version of the source is never loaded. Without a compiler it says so and
exits 0: the controller then runs on the casadi.Function path (same outputs, slower).
The build directory is git-ignored; nothing here is committed.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

from controllers.codegen import BASENAME, GENERATED_DIR

BUILD_DIR = Path(os.environ.get("HUAUV_CONTROLLER_BUILD_DIR", Path(__file__).parent / "_build"))
# No -ffast-math and no FP contraction: the library must reproduce the casadi.Function path
# to 1e-9 (it does to the last bits in practice).
CFLAGS = ("-O2", "-fPIC", "-shared", "-std=c99", "-ffp-contract=off", "-fno-fast-math")


def source_path() -> Path:
    return GENERATED_DIR / f"{BASENAME}.c"


def source_digest() -> str:
    return hashlib.sha256(source_path().read_bytes()).hexdigest()[:12]


def library_path(build_dir: Path | None = None) -> Path:
    suffix = ".dll" if sys.platform == "win32" else ".dylib" if sys.platform == "darwin" else ".so"
    return Path(build_dir or BUILD_DIR) / f"lib{BASENAME}-{source_digest()}{suffix}"


def find_compiler() -> str | None:
    for cand in (os.environ.get("CC"), sysconfig.get_config_var("CC"), "gcc", "cc", "clang"):
        if cand:
            exe = shutil.which(cand.split()[0])
            if exe:
                return exe
    return None


def build(verbose: bool = True, build_dir: Path | None = None) -> Path | None:
    """Compile if needed; return the library path, or None when no compiler exists."""
    build_dir = Path(build_dir or BUILD_DIR)
    lib = library_path(build_dir)
    if lib.exists():
        if verbose:
            print(f"up to date: {lib}", file=sys.stderr)
        return lib
    cc = find_compiler()
    if cc is None:
        if verbose:
            print("no C compiler found: the controller will use the casadi.Function path",
                  file=sys.stderr)
        return None
    return compile_shared([cc, *CFLAGS, "-o", "{out}", str(source_path()), "-lm"], lib, BASENAME, verbose)


def compile_shared(cmd: list[str], lib: Path, basename: str, verbose: bool = True) -> Path:
    """Run a compiler command ("{out}" marks the output) into a temporary file, move it into
    place atomically (a concurrent loader sees the old state or the whole library) and remove
    stale builds of the same basename. Shared by the controller and the sim kernel builds."""
    lib.parent.mkdir(parents=True, exist_ok=True)
    tmp = lib.with_suffix(lib.suffix + f".tmp{os.getpid()}")
    subprocess.run([str(tmp) if a == "{out}" else a for a in cmd], check=True)
    os.replace(tmp, lib)
    for old in lib.parent.glob(f"lib{basename}-*"):
        if old != lib and ".tmp" not in old.name:
            old.unlink(missing_ok=True)
    if verbose:
        print(f"built {lib}", file=sys.stderr)
    return lib


def main() -> int:
    try:
        build()
    except subprocess.CalledProcessError as exc:
        print(f"compiling the controller failed ({exc}); the casadi.Function path remains",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
