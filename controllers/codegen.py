"""Generate the C of the controller from the CasADi derivation.

    python -m controllers.codegen          # rewrite controllers/generated/huauv_controller.{c,h}
    python -m controllers.codegen --check  # exit 1 if the committed copy is not what it gives

The generated C is committed; tests/test_controller_codegen.py regenerates it and fails on any
difference. The vehicle and the gains are inputs of the functions, not constants, so the C does
not change when a parameter does; it changes only with the derivation (or the CasADi version,
which the file names in its first line).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import casadi as ca

from controllers.derivation import controller_functions

GENERATED_DIR = Path(__file__).parent / "generated"
BASENAME = "huauv_controller"
FUNCTIONS = ("huauv_ctrl_step", "huauv_allocate")
CODEGEN_OPTIONS = {"with_header": True, "casadi_int": "long long int", "casadi_real": "double"}


def generate_sources() -> dict[str, str]:
    """{file name: text} of the generated C and header."""
    funcs = controller_functions()
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{BASENAME}.c", dict(CODEGEN_OPTIONS))
        for name in FUNCTIONS:
            cg.add(funcs[name])
        cg.generate(str(Path(tmp)) + "/")
        return {p.name: p.read_text() for p in sorted(Path(tmp).iterdir())}


def write_sources(out_dir: Path = GENERATED_DIR) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in generate_sources().items():
        path = out_dir / name
        path.write_text(text)
        written.append(path)
    return written


def diff_committed(out_dir: Path = GENERATED_DIR) -> list[str]:
    """Names of generated files whose committed copy differs from a fresh generation."""
    bad = []
    for name, text in generate_sources().items():
        path = out_dir / name
        if not path.exists() or path.read_text() != text:
            bad.append(name)
    return bad


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare with the committed copy")
    args = ap.parse_args(argv)
    if args.check:
        bad = diff_committed()
        if bad:
            print(f"generated C is stale: {', '.join(bad)}; run python -m controllers.codegen",
                  file=sys.stderr)
            return 1
        print("generated C is current", file=sys.stderr)
        return 0
    for path in write_sources():
        print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
