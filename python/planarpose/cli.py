"""The ``planarpose`` command line.

    planarpose solve --camera CAM --object OBJ.csv --image IMG.csv [--square SIDE] [--covariance [--sigma-px S]] [--json]
    planarpose demo
    planarpose reproduce ...      (the paper's experiments; needs matplotlib)
    planarpose markers | chessboard | template | track ...   (need OpenCV: planarpose[cv])

Every command has --help. Whatever the input, the command never shows a traceback: a usage
error (a bad file, value or option) prints one line ``planarpose COMMAND: error: ...`` and exits
with status 2; output cut short by the reader (``| head``) ends quietly with status 141.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
from typing import Any, Dict, List, NoReturn, Optional, Sequence

import numpy as np

from . import _files
from ._api import PlanarPoseError, solve, solve_square
from ._yaml import parse_decimal
from .camera_io import read_camera_file

EXIT_USAGE = 2
EXIT_BROKEN_PIPE = 128 + 13  # what a shell reports for a command killed by SIGPIPE


class CliError(Exception):
    """A user-facing error: printed as one line, exit code 2."""


# ---------------------------------------------------------------------------------------------
# Values
# ---------------------------------------------------------------------------------------------


def parse_number(text: str) -> float:
    """A finite float from strictly numeric text (see :func:`planarpose._yaml.parse_decimal`)."""
    return parse_decimal(text)


def _number_arg(text: str) -> float:
    try:
        return parse_number(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    v = _number_arg(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return v


def nonnegative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    v = _number_arg(text)
    if not v >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return v


def fraction(text: str) -> float:
    """argparse type: a number in (0, 1]."""
    v = _number_arg(text)
    if not 0 < v <= 1:
        raise argparse.ArgumentTypeError(f"must be in (0, 1], got {text}")
    return v


def _int_arg(text: str) -> int:
    s = text.strip()
    if not re.fullmatch(r"[-+]?[0-9]{1,18}", s):
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number")
    return int(s)


def positive_int(text: str) -> int:
    """argparse type: a whole number >= 1."""
    v = _int_arg(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return v


def nonnegative_int(text: str) -> int:
    """argparse type: a whole number >= 0."""
    v = _int_arg(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return v


def worker_count(text: str) -> int:
    """argparse type: 1 … 256 worker threads."""
    v = _int_arg(text)
    if not 1 <= v <= 256:
        raise argparse.ArgumentTypeError(f"must be between 1 and 256, got {text}")
    return v


def seed_value(text: str) -> int:
    """argparse type: a seed, 0 … 2**63 - 1."""
    v = _int_arg(text)
    if not 0 <= v < 2**63:
        raise argparse.ArgumentTypeError(f"must be between 0 and 2**63 - 1, got {text}")
    return v


# ---------------------------------------------------------------------------------------------
# Point files
# ---------------------------------------------------------------------------------------------


def read_points(path: str, what: str, dims: Sequence[int]) -> np.ndarray:
    """(N, d) points of a CSV/whitespace file: one point per row, ``d`` in ``dims``; ``#``
    comments; one optional header line first. A UTF-8 byte-order mark is ignored; quoted
    numbers, digit separators (``1_0``), NaN and infinity are refused naming the line."""
    shown = _files.display_path(path)
    try:
        text = _files.read_text_file(path, f"{what} file", _files.POINTS_FILE_LIMIT)
    except PlanarPoseError as e:
        raise CliError(str(e)) from None
    rows = []
    seen_content = False
    for lineno, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        fields = [f for f in re.split(r"[,;\t ]+", line) if f]
        values = []
        problem = None
        for f in fields:
            try:
                values.append(parse_number(f))
            except ValueError as e:
                problem = str(e)
                break
        if problem is not None:
            if not seen_content and all(_is_header_word(f) for f in fields):
                seen_content = True  # a header line: column names
                continue
            raise CliError(f"{shown}:{lineno}: {problem}")
        seen_content = True
        if len(values) not in dims:
            raise CliError(
                f"{shown}:{lineno}: expected {' or '.join(map(str, dims))} values per row, got {len(values)}"
            )
        rows.append(values)
    if not rows:
        raise CliError(f"{what} file {shown} has no points")
    if len({len(r) for r in rows}) != 1:
        raise CliError(f"{what} file {shown}: every row must have the same number of values")
    return np.array(rows, dtype=np.float64)


def _is_header_word(field: str) -> bool:
    """A column name: starts with a letter and holds no digit-like number in disguise."""
    word = field.strip("\"'")
    return bool(re.fullmatch(r"[A-Za-z][A-Za-z0-9_ .()/-]*", word)) and word.lower() not in ("nan", "inf", "infinity")


# ---------------------------------------------------------------------------------------------
# Commands
# ---------------------------------------------------------------------------------------------


def _covariance_options(args: argparse.Namespace, n_points: int) -> Dict[str, Any]:
    """The solve options of ``--covariance [--sigma-px S]``: the candidates refined to the ML
    pose, where the first-order covariance is calibrated, and sigma given or estimated."""
    if not args.covariance:
        if args.sigma_px is not None:
            raise CliError("--sigma-px is used only with --covariance")
        return {}
    if args.sigma_px is None and 2 * n_points - 6 < 8:
        what = "a square marker" if args.square is not None else f"{n_points} points"
        raise CliError(
            f"--covariance needs --sigma-px S (the image noise, pixels) for {what}: "
            f"2N - 6 = {max(0, 2 * n_points - 6)} residual degrees of freedom are too few to estimate it"
        )
    return {"refine": True, "covariance": True, "sigma_px": args.sigma_px}


def cmd_solve(args: argparse.Namespace) -> int:
    camera = read_camera_file(args.camera, camera=args.camera_name).camera()
    img = read_points(args.image, "image", (2,))
    if args.square is not None:
        if img.shape[0] != 4:
            raise CliError(
                f"--square needs exactly 4 image corners, {_files.display_path(args.image)} has {img.shape[0]}"
            )
        sol = solve_square(img, args.square, camera, **_covariance_options(args, 4))
    else:
        if args.object is None:
            raise CliError("give --object OBJ.csv (or --square SIDE for a square marker)")
        obj = read_points(args.object, "object", (2, 3))
        sol = solve(obj, img, camera, homography=args.homography, **_covariance_options(args, len(obj)))
    if args.json:
        from .apps.outputs import dumps

        record = sol.to_dict()
        if args.covariance:
            record["sigma_px"] = args.sigma_px  # null: estimated from the residuals
        sys.stdout.write(dumps(record, indent=2) + "\n")
        sys.stdout.flush()
        return 0
    ambiguity = (
        "unbounded (the best candidate fits exactly)" if sol.ambiguity >= sys.float_info.max else f"{sol.ambiguity:.6g}"
    )
    print(f"ambiguity (rms2 / rms1): {ambiguity}")
    for i, c in enumerate(sol, 1):
        label = "best" if i == 1 else "alternative"
        print(f"candidate {i} ({label}):")
        print(f"  rvec     {np.array2string(c.rvec, precision=9, separator=', ')}")
        print(f"  t        {np.array2string(c.t, precision=9, separator=', ')}")
        print(f"  RMS      {c.rms:.6g} px")
        print(f"  in front {c.in_front}")
        if c.covariance is not None:
            std = np.sqrt(np.diag(c.covariance))
            print(f"  std rvec {np.array2string(std[:3], precision=3, separator=', ')} rad")
            print(f"  std t    {np.array2string(std[3:], precision=3, separator=', ')}")
    sys.stdout.flush()
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from .demo import run

    if args.out:
        out = args.out
        if os.path.exists(os.fsencode(out)) and not os.path.isdir(os.fsencode(out)):
            raise CliError(f"--out {_files.display_path(out)} is a file, not a folder")
    return run(trials=args.trials, seed=args.seed, out=args.out, timing=not args.no_timing, quick=args.quick)


def _register_optional(
    sub: argparse._SubParsersAction[OneLineParser], module: str, commands: List[str], extra: str
) -> None:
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


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line (``prog: error: message``), exit 2."""

    def error(self, message: str) -> NoReturn:
        hint = f" (see {self.prog} --help)"
        sys.stderr.write(f"{self.prog}: error: {_printable(message)}{hint}\n")
        sys.exit(EXIT_USAGE)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="planarpose",
        description="Exact, fast planar pose estimation (IPPE, Collins & Bartoli, IJCV 2014).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser(
        "solve",
        help="pose of a planar target from point correspondences",
        description="Prints both IPPE candidates (rvec, t, RMS in pixels, in front) and the ambiguity. "
        "--json prints the same fields as planarpose.Solution.to_dict(): candidates (R, t, rvec, rms in "
        "pixels, in_front, and with --covariance the 6x6 covariance over (rvec, t)), ambiguity (the "
        "largest float, 1.7976931348623157e308, when the best candidate fits exactly) and plane_deviation.",
    )
    p.add_argument(
        "--camera",
        required=True,
        help="calibration file (OpenCV YAML/XML/JSON, ROS, Kalibr, COLMAP) or inline fx,fy,cx,cy[,skew=S][,k1,...]",
    )
    p.add_argument("--camera-name", default=None, help="which camera of a Kalibr camchain (cam1) or COLMAP file (ID)")
    p.add_argument("--object", help="CSV of object points, one 'x,y[,z]' per row (coplanar, any units)")
    p.add_argument("--image", required=True, help="CSV of image points in pixels, one 'u,v' per row")
    p.add_argument(
        "--square",
        type=positive_float,
        metavar="SIDE",
        help="square marker of this side: IMG holds its 4 corners in OpenCV's order",
    )
    p.add_argument("--homography", default="ho", help="homography estimator: ho (default), dlt, taubin, mlgn, stgn")
    p.add_argument(
        "--covariance",
        action="store_true",
        help="refine both candidates to the maximum-likelihood pose and give each its 6x6 covariance over "
        "(rvec, t) (text: standard deviations; JSON: the matrix)",
    )
    p.add_argument(
        "--sigma-px",
        type=positive_float,
        metavar="S",
        help="image noise for --covariance, pixels (default: estimated from the residuals; required below 7 points)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON document instead of text")
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser(
        "demo",
        help="run the main job on embedded synthetic data",
        description="Seeded synthetic scenes (AR marker near and far, checkerboard, keypoint matches): accuracy "
        "against ground truth for both homography methods, and timing against OpenCV when installed.",
    )
    p.add_argument("--trials", type=positive_int, default=500, help="scenes per configuration (default 500)")
    p.add_argument("--seed", type=seed_value, default=2014, help="random seed (default 2014)")
    p.add_argument(
        "--out", default="planarpose_demo", help="folder for the annotated pipeline image (default planarpose_demo)"
    )
    p.add_argument("--no-timing", action="store_true", help="skip the timing against OpenCV")
    p.add_argument("--quick", action="store_true", help="the same checks on 40 scenes and short timing (seconds)")
    p.set_defaults(func=cmd_demo)

    _register_optional(sub, "planarpose.experiments.cli", ["reproduce"], "cv")
    _register_optional(sub, "planarpose.experiments.real", ["study"], "cv")
    _register_optional(sub, "planarpose.apps.cli", ["markers", "chessboard", "template", "track"], "cv")
    return parser


def _printable(message: str) -> str:
    """One line of printable text (undecodable file-name bytes as ``\\xNN``)."""
    text = " ".join(str(message).split())
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        text = text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    return text


def _quiet_stdout() -> None:
    """After a broken pipe: point standard output at /dev/null so the interpreter's final flush
    does not raise again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help, or a usage error already printed on one line
        return e.code if isinstance(e.code, int) else EXIT_USAGE
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    prog = f"planarpose {args.command}"
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except (CliError, PlanarPoseError) as e:
        message = str(e)
    except MemoryError:
        message = "out of memory"
    except OSError as e:
        where = f" ({_files.display_path(e.filename)})" if getattr(e, "filename", None) else ""
        message = f"{e.strerror or e}{where}"
    except Exception as e:  # one line even for a bug, with what to report
        message = f"internal error {type(e).__name__}: {e} (please report it)"
        if os.environ.get("PLANARPOSE_TRACEBACK"):
            raise
    try:
        sys.stderr.write(f"{prog}: error: {_printable(message)}\n")
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    return EXIT_USAGE


if __name__ == "__main__":
    # Run the imported module's main, not this __main__ copy: the applications raise the
    # planarpose.cli.CliError class, which a second copy of this module would not catch.
    from planarpose.cli import main as _main

    sys.exit(_main())
