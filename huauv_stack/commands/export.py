"""`huauv export --policy P --out F.onnx`: argparse and wiring for huauv_stack/learn/export.py
(a trained actor as an ONNX model for the companion computer)."""

from __future__ import annotations

from pathlib import Path

from huauv_stack.errors import UserError
from huauv_stack.learn.export import TOLERANCE


def add_parser(sub) -> None:
    p = sub.add_parser("export", help="export a trained policy to ONNX for the companion computer")
    p.add_argument("--policy", required=True, help="bundled:NAME, a run folder, a policy .npz or a checkpoint.pt")
    p.add_argument("--out", required=True, help="the .onnx file to write")
    p.add_argument("--check-windows", type=int, default=64, help="random windows in the parity check after export")
    p.add_argument("--tolerance", type=float, default=TOLERANCE, help="largest |onnx - torch| accepted")
    p.set_defaults(func=run)


def run(args) -> int:
    out = Path(args.out)
    if out.suffix != ".onnx":
        raise UserError(f"--out {args.out}: give a .onnx file name")
    from huauv_stack.learn.export import export_onnx, load_source

    params, meta, source = load_source(args.policy)
    import torch

    torch.set_num_threads(1)
    try:
        rep = export_onnx(params, meta, out, source, args.check_windows, args.tolerance)
    except ValueError as err:
        raise UserError(f"--policy {args.policy}: {err}") from None
    print(f"wrote {rep['out']} ({rep['bytes']} bytes): {rep['algo']} {rep['arch']} window {rep['window']}, "
          f"obs (1, {rep['window']}, {rep['obs_dim']}) + length -> action (1, {rep['act_dim']}); "
          f"onnxruntime vs torch on {rep['parity_windows']} windows: max |diff| {rep['max_abs_diff']:.2e}")
    return 0
