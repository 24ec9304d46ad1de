"""The ``planarpose`` command line.

    planarpose solve --camera CAM --object OBJ.csv --image IMG.csv [--square SIDE] [--json]
    planarpose demo
    planarpose reproduce ...      (the paper's experiments; needs matplotlib)
    planarpose markers | chessboard | template | track ...   (need opencv: planarpose[cv])

Every command has --help. Bad files or values give one clear message and a non-zero exit.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path
from typing import List, Optional

import numpy as np

from ._api import PlanarPoseError, solve, solve_square
from .camera_io import load_camera


class CliError(Exception):
    """A user-facing error: printed as one line, exit code 2."""


def _read_points(path: str, what: str, dims) -> np.ndarray:
    p = Path(path)
    if not p.exists():
        raise CliError(f"{what} file not found: {path}")
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise CliError(f"cannot read {what} file {path}: {e}") from None
    rows = []
    for lineno, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        fields = [f for f in line.replace(";", ",").replace("\t", ",").replace(" ", ",").split(",") if f]
        try:
            vals = [float(f) for f in fields]
        except ValueError:
            if not rows:  # a header line
                continue
            raise CliError(f"{path}:{lineno}: not a number in {line!r}") from None
        if len(vals) not in dims:
            raise CliError(f"{path}:{lineno}: expected {' or '.join(map(str, dims))} values per row, got {len(vals)}")
        rows.append(vals)
    if not rows:
        raise CliError(f"{what} file {path} has no points")
    if len({len(r) for r in rows}) != 1:
        raise CliError(f"{what} file {path}: every row must have the same number of values")
    return np.array(rows, dtype=np.float64)


def _candidate_record(c) -> dict:
    return {"rvec": c.rvec.tolist(), "tvec": c.t.tolist(), "R": c.R.tolist(), "rms_px": c.rms, "in_front": c.in_front}


def cmd_solve(args) -> int:
    K, dist = load_camera(args.camera)
    img = _read_points(args.image, "image", (2,))
    if args.square is not None:
        if img.shape[0] != 4:
            raise CliError(f"--square needs exactly 4 image corners, {args.image} has {img.shape[0]}")
        sol = solve_square(img, args.square, K, dist)
    else:
        if args.object is None:
            raise CliError("give --object OBJ.csv (or --square SIDE for a square marker)")
        obj = _read_points(args.object, "object", (2, 3))
        sol = solve(obj, img, K, dist, homography=args.homography)
    if args.json:
        json.dump({"candidates": [_candidate_record(c) for c in sol], "ambiguity": sol.ambiguity}, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    print(f"ambiguity (rms2 / rms1): {sol.ambiguity:.6g}")
    for i, c in enumerate(sol, 1):
        label = "best" if i == 1 else "alternative"
        print(f"candidate {i} ({label}):")
        print(f"  rvec     {np.array2string(c.rvec, precision=9, separator=', ')}")
        print(f"  tvec     {np.array2string(c.t, precision=9, separator=', ')}")
        print(f"  RMS      {c.rms:.6g} px")
        print(f"  in front {c.in_front}")
    return 0


def cmd_demo(args) -> int:
    from .demo import run

    return run(trials=args.trials, seed=args.seed, out=args.out, timing=not args.no_timing)


def _register_optional(sub, module: str, commands: List[str], extra: str) -> None:
    """Adds the subcommands of an optional module; if its dependencies are missing, the same
    commands print how to install them."""
    try:
        mod = importlib.import_module(module)
        mod.register(sub)
    except ImportError as e:
        reason = str(e)
        for name in commands:
            p = sub.add_parser(name, help=f"(unavailable: {reason}; install planarpose[{extra}])")
            p.set_defaults(func=lambda a, r=reason: _missing(r, extra))


def _missing(reason: str, extra: str) -> int:
    raise CliError(f"this command needs optional dependencies ({reason}): pip install 'planarpose[{extra}]'")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="planarpose",
        description="Exact, fast planar pose estimation (IPPE, Collins & Bartoli, IJCV 2014).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser(
        "solve",
        help="pose of a planar target from point correspondences",
        description="Prints both IPPE candidates (rvec, tvec, RMS in pixels, in front) and the ambiguity.",
    )
    p.add_argument(
        "--camera", required=True, help="OpenCV calibration file (YAML/XML), JSON, or inline fx,fy,cx,cy[,dist...]"
    )
    p.add_argument("--object", help="CSV of object points, one 'x,y[,z]' per row (coplanar, any units)")
    p.add_argument("--image", required=True, help="CSV of image points in pixels, one 'u,v' per row")
    p.add_argument(
        "--square",
        type=float,
        metavar="SIDE",
        help="square marker of this side: IMG holds its 4 corners in OpenCV's order",
    )
    p.add_argument("--homography", default="ho", help="homography estimator: ho (default) or dlt")
    p.add_argument("--json", action="store_true", help="print one JSON document instead of text")
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser(
        "demo",
        help="run the main job on embedded synthetic data",
        description="Seeded synthetic scenes (AR marker near and far, checkerboard, keypoint matches): accuracy "
        "against ground truth for both homography methods, and timing against OpenCV when installed.",
    )
    p.add_argument("--trials", type=int, default=500, help="scenes per configuration (default 500)")
    p.add_argument("--seed", type=int, default=2014, help="random seed (default 2014)")
    p.add_argument(
        "--out", default="planarpose_demo", help="folder for the annotated pipeline image (default planarpose_demo)"
    )
    p.add_argument("--no-timing", action="store_true", help="skip the timing against OpenCV")
    p.set_defaults(func=cmd_demo)

    _register_optional(sub, "planarpose.experiments.cli", ["reproduce"], "cv")
    _register_optional(sub, "planarpose.experiments.real", ["study"], "cv")
    _register_optional(sub, "planarpose.apps.cli", ["markers", "chessboard", "template", "track"], "cv")
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except (CliError, PlanarPoseError) as e:
        print(f"planarpose {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
