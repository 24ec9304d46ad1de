"""Command-line front ends of the applications: ``markers``, ``chessboard``, ``template``,
``track``. :func:`register` adds them to the main ``planarpose`` parser; every handler returns
the exit code: 0 when every item succeeded, 1 when any input failed (or nothing was processed).
A usage error (bad camera file, board, dictionary, option, output folder) raises
:class:`planarpose.cli.CliError` or :class:`planarpose.PlanarPoseError`, which the main entry
point prints as one line with exit code 2.

This module imports without OpenCV (so ``--help`` works everywhere); each command checks for it
when it runs and says in one line how to install it.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import planarpose

from .._files import display_path, is_regular_file
from ..cli import (
    CliError,
    fraction,
    nonnegative_float,
    nonnegative_int,
    positive_float,
    positive_int,
    worker_count,
)
from .outputs import (
    RECORDS_NAME,
    OutputError,
    OutputPlan,
    OutputSink,
    Reporter,
    csv_cell,
    json_record,
    write_text_atomic,
)
from .parallel import default_workers, ordered_map

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2

_COMMON_EPILOG = """
inputs: image files, folders (their images and videos, not recursive) or videos. Items are
processed in parallel over cores; results come out in input order. Camera files: OpenCV
YAML/XML/JSON, ROS camera_info, Kalibr camchain (--camera-name cam1), COLMAP cameras.txt
(--camera-name ID), or inline fx,fy,cx,cy[,skew=S][,k1,...].

outputs: with --out DIR, for every finished item at once: DIR/<name>.json and an annotated
DIR/<name>.png, where <name> is the input's path below the deepest folder holding all inputs,
extension kept (a/x.png -> DIR/a/x.png.json), so outputs never collide; plus a line in
DIR/records.jsonl and rows in the CSV (one column per value, input order). Videos give
DIR/<name>.jsonl (one record per frame). --out may not be an input folder, and no input file is
ever written over. --skip-existing resumes a run: inputs whose outputs are complete are not
processed again (their records are replayed into records.jsonl, the CSV and standard output).
--no-images skips the annotated images. With --json, the records go to standard output (one
JSON document; one record per line for videos); messages and the progress bar go to standard
error. JSON never holds NaN or infinity: such a value is null and listed in the record's
"non_finite" object (JSON Pointer -> "inf", "-inf" or "nan").

exit status: 0 all items succeeded, 1 some input failed (unreadable, empty, no target), 2 usage
error (one line on standard error).
"""


def register(subparsers) -> None:
    """Adds the markers, chessboard, template and track subcommands."""
    fmt = argparse.RawDescriptionHelpFormatter

    p = subparsers.add_parser(
        "markers",
        formatter_class=fmt,
        help="pose of square markers (ArUco/AprilTag) and boards",
        description="Detects square markers (any OpenCV dictionary, AprilTag families included) with "
        "sub-pixel corners and gives both IPPE pose candidates of every marker with their RMS "
        "reprojection errors and the ambiguity rms2/rms1. With --board, also the board pose from its "
        "markers, wrong ones rejected by a consensus over the markers' poses (each marker's RMS residual "
        "under the board pose, in pixels, and its inlier flag are in the records), then refined; and each "
        "marker's error against it (the paper's §5.3). With a diamond board, the pose of every ChArUco "
        "diamond found.",
        epilog=_COMMON_EPILOG
        + """
boards: a JSON/YAML file, or OpenCV's parameters as a string:
  grid:5x7:0.04:0.01[:first_id]        GridBoard: markers x, y, marker length, separation
  charuco:5x7:0.04:0.02[:legacy]       ChArUco: squares x, y, square length, marker length
  diamond:0.04:0.024[:45,68,28,74]     ChArUco diamonds: square length, marker length, the ids
                                       of one diamond (else every diamond found)
files: type: grid|charuco (size: [x, y], marker_length, separation | square_length, dictionary,
first_id | legacy), type: layout (any layout: markers: {id: [[x, y], [x, y], [x, y], [x, y]]},
the 4 corners of each marker on the board plane in board units, in ArUco's order; [x, y, z] for
a plane other than z = 0; dictionary, marker_length optional) or type: diamond (square_length,
marker_length, ids). At most 1000 markers or squares a side.

example:
  planarpose markers photos/ --camera cam.yml --dictionary DICT_APRILTAG_36h11 --marker-length 0.16 --out out/
""",
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="image, folder or video")
    _camera_args(p)
    p.add_argument(
        "--dictionary",
        default="DICT_6X6_250",
        help="OpenCV dictionary name (DICT_6X6_250, DICT_APRILTAG_36h11, ...) or a dictionary "
        "YAML file (default: %(default)s)",
    )
    p.add_argument(
        "--marker-length",
        type=positive_float,
        default=None,
        help="side of the markers' black square, in the unit wanted for translations "
        "(required unless --board gives it)",
    )
    p.add_argument(
        "--board",
        default=None,
        metavar="FILE|grid:...|charuco:...|diamond:...",
        help="board or diamond: a description file or a parameter string (see below)",
    )
    p.add_argument(
        "--reject-px",
        type=positive_float,
        default=3.0,
        help="a board marker whose corners' RMS residual under the board pose exceeds this many pixels "
        "(or 5x the inliers' median) is rejected (default: %(default)s)",
    )
    p.add_argument("--refine", action="store_true", help="also refine each marker's best pose")
    p.add_argument(
        "--covariance",
        action="store_true",
        help="both candidates of every marker (and the board pose) refined to the maximum-likelihood pose, "
        "each with its 6x6 covariance over (rvec, t) in the JSON records (needs --sigma-px)",
    )
    p.add_argument(
        "--sigma-px",
        type=positive_float,
        default=None,
        metavar="S",
        help="corner noise for --covariance, pixels (four corners are too few to estimate it)",
    )
    p.add_argument(
        "--corner-refinement",
        default="subpix",
        choices=["subpix", "contour", "apriltag", "none"],
        help="OpenCV corner refinement (default: %(default)s)",
    )
    p.add_argument(
        "--ambiguous-below",
        type=positive_float,
        default=1.5,
        help="draw both candidates when rms2/rms1 is below this (default: %(default)s)",
    )
    _output_args(p)
    p.set_defaults(func=cmd_markers)

    p = subparsers.add_parser(
        "chessboard",
        formatter_class=fmt,
        help="pose of a checkerboard",
        description="Finds the inner corners of a checkerboard (sub-pixel refined) and gives its pose: "
        "both IPPE+HO candidates and the refined pose. --subpatterns runs the paper's §5.2 protocol: "
        "every m x m sub-grid of corners, each method's error against the all-corners gold standard, "
        "cumulative error plots per method.",
        epilog=_COMMON_EPILOG
        + """
object points follow OpenCV: corner k = i*cols + j at (j*square, i*square, 0).

example:
  planarpose chessboard left*.jpg --camera left_intrinsics.yml --pattern 9x6 --square 25 --out out/ --subpatterns
""",
    )
    p.add_argument("inputs", nargs="+", metavar="IMAGE", help="image or folder")
    _camera_args(p)
    p.add_argument("--pattern", default="9x6", help="inner corners, COLSxROWS, 2..1000 each (default: %(default)s)")
    p.add_argument("--square", type=positive_float, default=25.0, help="square size (default: %(default)s)")
    p.add_argument("--subpatterns", action="store_true", help="run the §5.2 sub-pattern protocol")
    p.add_argument("--sizes", default=None, help="sub-pattern sizes m, comma-separated (default: 2..min(cols, rows))")
    _methods_arg(p)
    _output_args(p)
    p.set_defaults(func=cmd_chessboard)

    p = subparsers.add_parser(
        "template",
        formatter_class=fmt,
        help="pose of a textured planar template (SIFT)",
        description="Matches SIFT keypoints of a template image with each image (Lowe's ratio test), finds "
        "the template's pose among the matches robustly (planarpose.solve_ransac: LO-MSAC around the "
        "4-point homography + IPPE, threshold in pixels through the camera model) and gives it from the "
        "inliers (IPPE+HO, refined); the records count the matches and inliers. --windows runs the "
        "paper's §5.1 protocol of circular sub-windows.",
        epilog=_COMMON_EPILOG
        + """
template frame: origin at the template's top-left, x right, y down, z into the template; the
template image spans W x H (--template-size) in the unit of the translations.

example:
  planarpose template cover.png photos/ --camera cam.yml --template-size 120 90 --out out/ --windows
""",
    )
    p.add_argument("template", help="template image (fronto-parallel view of the planar surface)")
    p.add_argument("inputs", nargs="+", metavar="IMAGE", help="image or folder")
    _camera_args(p)
    p.add_argument(
        "--template-size",
        nargs=2,
        type=positive_float,
        required=True,
        metavar=("W", "H"),
        help="physical width and height of the template image",
    )
    p.add_argument(
        "--ratio", type=fraction, default=0.75, help="Lowe's ratio threshold, in (0, 1] (default: %(default)s)"
    )
    p.add_argument(
        "--ransac-threshold",
        type=positive_float,
        default=5.0,
        help="inlier threshold of the robust pose, reprojection error in pixels (default: %(default)s, "
        "the paper's RANSAC threshold)",
    )
    p.add_argument(
        "--min-inliers", type=positive_int, default=12, help="fewer inliers = not found, >= 4 (default: %(default)s)"
    )
    p.add_argument("--windows", action="store_true", help="run the §5.1 circular-window protocol")
    p.add_argument(
        "--radii",
        default=None,
        help="window radii in template units, comma-separated (default: the paper's 5.22-41.1 mm "
        "scaled to the template width)",
    )
    p.add_argument(
        "--max-centres",
        type=positive_int,
        default=200,
        help="window centres per image (seeded sample; default: %(default)s)",
    )
    _methods_arg(p)
    _output_args(p)
    p.set_defaults(func=cmd_template)

    p = subparsers.add_parser(
        "track",
        formatter_class=fmt,
        help="track markers in a video without pose flips (and smooth them)",
        description="Detects markers in every frame, keeps both IPPE candidates of each, and chooses the "
        "branch consistent with the recent frames (constant-velocity prediction + RMS likelihood; see "
        "planarpose.apps.tracking). When the branch cannot be decided the record says ambiguous=true. "
        "--smooth also fuses each marker's chosen pose and its covariance (corner noise --sigma-px) with a "
        "constant-velocity Kalman filter on SE(3) (planarpose.PoseFilter): the records gain 'smoothed' "
        "(R, t, rvec, covariance, status: started, fused, rejected, restarted or coasting). --plot draws "
        "the most-tracked marker's raw vs smoothed (vs --truth) rotation and translation.",
        epilog=_COMMON_EPILOG
        + """
truth CSV (for --plot): a header line frame,rvec_x,rvec_y,rvec_z,t_x,t_y,t_z and one row per frame,
the marker's true pose (planarpose.apps.video.write_truth_csv writes it for rendered video).

example:
  planarpose track clip.mp4 --camera cam.yml --dictionary DICT_6X6_250 --marker-length 0.05 --json > poses.jsonl
  planarpose track clip.mp4 --camera cam.yml --marker-length 0.05 --smooth --fps 30 --plot track.png --out out/
""",
    )
    p.add_argument("inputs", nargs="+", metavar="VIDEO", help="video file(s)")
    _camera_args(p)
    p.add_argument("--dictionary", default="DICT_6X6_250", help="OpenCV dictionary (default: %(default)s)")
    p.add_argument("--marker-length", type=positive_float, required=True, help="marker side length")
    p.add_argument("--corner-refinement", default="subpix", choices=["subpix", "contour", "apriltag", "none"])
    p.add_argument(
        "--sigma-px",
        type=positive_float,
        default=0.5,
        help="corner noise for the RMS likelihood and the covariances of --smooth, px, > 0 (default: %(default)s)",
    )
    p.add_argument(
        "--sigma-deg",
        type=positive_float,
        default=4.0,
        help="rotation deviation from the prediction per frame, deg, > 0 (default: %(default)s)",
    )
    p.add_argument(
        "--margin",
        type=nonnegative_float,
        default=3.0,
        help="log-odds needed to decide a branch (default: %(default)s)",
    )
    p.add_argument(
        "--no-hold", action="store_true", help="when undecided, take the higher score instead of holding the branch"
    )
    p.add_argument(
        "--no-velocity", action="store_true", help="predict with the previous pose instead of constant velocity"
    )
    p.add_argument(
        "--max-gap", type=nonnegative_int, default=10, help="frames a marker may be missing before its track restarts"
    )
    p.add_argument("--smooth", action="store_true", help="fuse each marker's poses with a constant-velocity filter")
    p.add_argument(
        "--fps",
        type=positive_float,
        default=30.0,
        help="frames per second of the video, for the smoothing filter's time step (default: %(default)s)",
    )
    p.add_argument("--plot", default=None, metavar="FILE", help="one video: a PNG of raw vs smoothed vs truth poses")
    p.add_argument("--truth", default=None, metavar="CSV", help="ground-truth poses for --plot (see below)")
    p.add_argument("--step", type=positive_int, default=1, help="process every STEP-th frame")
    p.add_argument("--max-frames", type=positive_int, default=None, help="stop after this many processed frames")
    p.add_argument("--no-video", action="store_true", help="with --out, do not write the annotated video")
    _output_args(p)
    p.set_defaults(func=cmd_track)


def _camera_args(p):
    p.add_argument(
        "--camera",
        required=True,
        help="calibration file (OpenCV YAML/XML/JSON, ROS, Kalibr, COLMAP) or inline fx,fy,cx,cy[,skew=S][,k1,...]",
    )
    p.add_argument(
        "--camera-name",
        default=None,
        help="which camera of a multi-camera file: Kalibr cam0 (default), cam1...; a COLMAP CAMERA_ID",
    )


def _methods_arg(p):
    p.add_argument(
        "--methods",
        default="ippe,hd_zhang,epnp,rpnp,rpp_sp,geomref",
        help="compared methods, names of planarpose.methods() (default: %(default)s)",
    )


def _output_args(p):
    p.add_argument("--out", default=None, help="output folder (created; may not be an input folder)")
    p.add_argument("--json", action="store_true", help="write the records to standard output")
    p.add_argument("--no-images", action="store_true", help="with --out, no annotated images")
    p.add_argument(
        "--skip-existing",
        action="store_true",
        help="with --out, skip inputs whose outputs are complete (resume an interrupted run)",
    )
    p.add_argument(
        "--workers",
        type=worker_count,
        default=None,
        help=f"parallel workers, 1..256 (default: cores = {default_workers()})",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--quiet", action="store_true", help="errors only on standard error")


# ---------------------------------------------------------------------------------------------
# Shared steps
# ---------------------------------------------------------------------------------------------


def require_opencv(command: str) -> None:
    """CliError in one line when OpenCV (the ``[cv]`` extra, or the user's own) is missing."""
    from ._opencv import OpenCVMissing, import_cv2

    try:
        import_cv2(f"planarpose {command}")
    except OpenCVMissing as e:
        raise CliError(str(e)) from None


def _camera(args) -> planarpose.Camera:
    from planarpose.camera_io import read_camera_file

    return read_camera_file(args.camera, camera=args.camera_name).camera()


def _progress(args):
    return False if args.no_progress else None


def _file_inputs(*values: Any) -> list:
    """The command-line values that name files (the plan never writes over them)."""
    return [v for v in values if isinstance(v, (str, os.PathLike)) and is_regular_file(v)]


class _Run:
    """One command run: its reporter, inputs, output plan and sink."""

    def __init__(self, args, command: str, *, videos_ok: bool, protected: Sequence[Any], reserved: Sequence[str]):
        from .media import expand_inputs

        self.args = args
        self.command = command
        self.rep = Reporter(f"planarpose {command}", quiet=args.quiet)
        if args.skip_existing and args.out is None:
            raise CliError("--skip-existing needs --out (the folder holding the earlier outputs)")
        inputs = expand_inputs(args.inputs)
        for message in inputs.problems:
            self.rep.error(message)
        self.images = inputs.images
        self.videos = inputs.videos
        if not videos_ok:
            for v in self.videos:
                self.rep.error(f"{display_path(v)}: videos are not supported by {command}; extract frames first")
            self.videos = []
        try:
            self.plan = OutputPlan(
                args.out,
                self.images + self.videos,
                folders=inputs.folders,
                protected=protected,
                reserved=[RECORDS_NAME, *reserved],
            )
        except OutputError as e:
            raise CliError(str(e)) from None
        self.images_wanted = args.out is not None and not args.no_images

    def sink(self, *, lines: bool, csv_name: str, csv_fields, csv_rows) -> OutputSink:
        n_items = len(self.images) + len(self.videos)
        return OutputSink(
            self.plan.out_dir,
            json_stream=sys.stdout if self.args.json else None,
            lines=lines,
            single=(n_items == 1 and not lines),
            csv_name=csv_name,
            csv_fields=csv_fields,
            csv_rows=csv_rows,
        )

    def claim(self, items: Iterable[Path], suffixes: Sequence[str]) -> dict[Path, _ItemOutputs]:
        """Output paths of every item, claimed in input order (so a name clash always fails the
        same, later item); an item that cannot have its outputs is reported and dropped."""
        from .media import InputError

        claimed = {}
        for item in items:
            if self.plan.out_dir is None:
                claimed[item] = _ItemOutputs("", {})
                continue
            try:
                stem = self.plan.stem(item)
                claimed[item] = _ItemOutputs(stem, {s: self.plan.path(stem, s, display_path(item)) for s in suffixes})
            except InputError as e:
                self.rep.error(str(e))
        return claimed

    def stored_records(self, item: Path, outputs: _ItemOutputs, record_suffix: str) -> list[dict] | None:
        """With --skip-existing: the records an earlier run wrote for ``item`` (a JSON file, or
        JSON Lines for videos) when all its outputs are there and name this input; else None."""
        if not self.args.skip_existing or not outputs.files:
            return None
        if any(not p.is_file() for p in outputs.files.values()):
            return None
        try:
            text = outputs.files[record_suffix].read_text(encoding="utf-8")
            if record_suffix == ".jsonl":
                records = [json.loads(line) for line in text.splitlines() if line.strip()]
            else:
                records = [json.loads(text)]
        except (OSError, ValueError):
            return None  # unreadable: an interrupted write; process the input again
        source = display_path(item)
        if not records or any(not isinstance(r, dict) or r.get("source") != source for r in records):
            return None
        return records


@dataclass
class _ItemOutputs:
    """An input's output name (``stem``) and its claimed files by suffix (none without --out)."""

    stem: str
    files: dict


def _report(rep: Reporter, path, err: BaseException) -> None:
    from .media import InputError

    shown = display_path(path)
    if isinstance(err, InputError):
        rep.error(str(err))
    elif isinstance(err, planarpose.PlanarPoseError):
        rep.error(f"{shown}: pose estimation failed: {err}")
    elif isinstance(err, MemoryError):
        rep.error(f"{shown}: out of memory")
    elif isinstance(err, OSError):
        rep.error(f"{shown}: {err.strerror or err}")
    else:
        rep.error(f"{shown}: internal error {type(err).__name__}: {err}")


def _write_record(path: Path, data: dict) -> None:
    write_text_atomic(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


def _image_items(
    run: _Run,
    sink: OutputSink,
    analyse: Callable[[Any, str], Any],
    draw: Callable[[Any, Any], Any] | None,
    desc: str,
) -> list[dict]:
    """Runs ``analyse(image, source)`` over the image items in parallel, writes each item's
    outputs (the JSON record last: it marks the item complete), emits the records in input
    order; returns them."""
    from .media import load_image, write_image

    suffixes = [".json"] + ([".png"] if run.images_wanted and draw is not None else [])
    paths = run.claim(run.images, suffixes)
    items = [p for p in run.images if p in paths]

    def work(path: Path):
        files = paths[path].files
        stored = run.stored_records(path, paths[path], ".json")
        if stored is not None:
            return True, stored[0]
        image = load_image(path)
        rec = analyse(image, display_path(path))
        data = json_record(rec)
        if files:
            if ".png" in files:
                assert draw is not None  # .png is claimed only with a draw function
                write_image(files[".png"], draw(rec, image))
            _write_record(files[".json"], data)  # last: its presence marks the item complete
        return False, data

    done = []
    for path, result, err in ordered_map(
        work, items, workers=run.args.workers, total=len(items), desc=desc, show_progress=_progress(run.args)
    ):
        if err is not None:
            _report(run.rep, path, err)
            continue
        assert result is not None  # ordered_map gives work's result when there is no error
        replayed, data = result
        sink.emit(data)
        run.rep.skipped += replayed
        run.rep.ok()
        done.append(data)
    return done


class _PartialLines:
    """A JSON Lines file written under a temporary name and renamed into place by
    :meth:`commit`, so a video's record file exists only when the video is complete."""

    def __init__(self, path: Path | None):
        self.path = path
        self._temp = None if path is None else path.with_name(f".{path.name}.{os.getpid()}.partial")
        self._file = None if self._temp is None else open(self._temp, "w", encoding="utf-8")  # noqa: SIM115

    def write(self, data: dict) -> None:
        if self._file is not None:
            self._file.write(json.dumps(data, allow_nan=False) + "\n")

    def commit(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
            assert self._temp is not None and self.path is not None  # a file is opened only with a path
            os.replace(self._temp, self.path)

    def abort(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
            assert self._temp is not None  # a file is opened only with a path
            with contextlib.suppress(OSError):
                os.unlink(self._temp)


def _replay(run: _Run, sink: OutputSink, records: list[dict]) -> None:
    for data in records:
        sink.emit(data)
    run.rep.skipped += 1
    run.rep.ok()


def _protocol_outputs(run: _Run, records: list[dict], stem: str, key: str, label: str, title: str) -> None:
    """The paper's protocol over every record's ``stem`` rows (sub-patterns or windows): the
    summary on standard error; with --out, ``stem.csv``, ``stem_summary.csv`` and the plots."""
    import csv
    import io

    from .protocol import summarise

    rows = [r for rec in records for r in rec.get(stem, [])]
    if not rows:
        return
    table = summarise(rows, key)
    for t in table:
        run.rep.info(
            f"{key}={t[key]:g} {t['method']:>8}: rotation mean {t['rotation_mean_deg']:.3f}° "
            f"median {t['rotation_median_deg']:.3f}°, translation mean {t['translation_mean_pct']:.3f}% "
            f"median {t['translation_median_pct']:.3f}% ({t['samples']} samples)"
        )
    out = run.plan.out_dir
    if out is None:
        return
    for name, content in ((f"{stem}.csv", rows), (f"{stem}_summary.csv", table)):
        buffer = io.StringIO()
        if content:
            writer = csv.DictWriter(buffer, fieldnames=list(content[0].keys()), lineterminator="\n")
            writer.writeheader()
            writer.writerows({k: csv_cell(v) for k, v in r.items()} for r in content)
        write_text_atomic(out / name, buffer.getvalue())
    try:
        from .protocol import cumulative_plots

        path = cumulative_plots(rows, key, out / f"{stem}.png", group_label=label, title=title)
    except ImportError as e:
        run.rep.warning(f"plots skipped: {e} (pip install matplotlib)")
        return
    if path:
        run.rep.info(f"wrote {display_path(path)}")


def _number_list(text: str, what: str, convert: Callable[[str], Any]) -> list:
    try:
        values = [convert(v.strip()) for v in text.split(",") if v.strip()]
    except argparse.ArgumentTypeError as e:
        raise CliError(f"{what}: {e}") from None
    if not values:
        raise CliError(f"{what}: give at least one value")
    return values


# ---------------------------------------------------------------------------------------------
# Commands
# ---------------------------------------------------------------------------------------------


def cmd_markers(args) -> int:
    require_opencv("markers")
    from .markers import CSV_FIELDS, MarkerDetector, csv_rows

    if args.marker_length is None and args.board is None:
        raise CliError(
            "--marker-length is required (the side of a marker's black square, in the unit wanted for "
            "translations), unless --board gives it"
        )
    if args.covariance and args.sigma_px is None:
        raise CliError(
            "--covariance needs --sigma-px S (the corner noise, pixels): four corners are too few to estimate it"
        )
    if args.sigma_px is not None and not args.covariance:
        raise CliError("--sigma-px is used only with --covariance")
    cam = _camera(args)
    det = MarkerDetector(
        cam,
        args.dictionary,
        args.marker_length,
        args.board,
        refine=args.refine,
        corner_refinement=args.corner_refinement,
        reject_px=args.reject_px,
        covariance=args.covariance,
        sigma_px=args.sigma_px,
    )
    run = _Run(
        args,
        "markers",
        videos_ok=True,
        protected=_file_inputs(args.camera, args.board, args.dictionary),
        reserved=["markers.csv"],
    )
    from .draw import draw_marker_record

    def draw(rec, image):
        return draw_marker_record(image, rec, cam, ambiguous_below=args.ambiguous_below)

    with run.sink(lines=bool(run.videos), csv_name="markers.csv", csv_fields=CSV_FIELDS, csv_rows=csv_rows) as sink:
        _image_items(run, sink, det.analyse, draw, "markers")
        video_paths = run.claim(run.videos, [".jsonl"])
        for v in run.videos:
            if v in video_paths:
                _markers_video(run, sink, v, video_paths[v], det, draw)
    run.rep.summary()
    return run.rep.exit_code


def _markers_video(run: _Run, sink: OutputSink, path: Path, outputs: _ItemOutputs, det, draw) -> None:
    from .media import InputError, iter_video, video_frame_count, write_image

    shown = display_path(path)
    stored = run.stored_records(path, outputs, ".jsonl")
    if stored is not None and run.images_wanted:
        # Complete only if every frame's annotated image is there too (an earlier --no-images run).
        frames = (run.plan.existing(outputs.stem, f".frame{r.get('frame', -1):06d}.png") for r in stored)
        if not all(frames):
            stored = None
    if stored is not None:
        _replay(run, sink, stored)
        return

    def work(item):
        index, image = item
        rec = det.analyse(image, shown, index)
        if run.images_wanted:
            write_image(run.plan.path(outputs.stem, f".frame{index:06d}.png", shown), draw(rec, image))
        return json_record(rec)

    lines = _PartialLines(outputs.files.get(".jsonl"))
    found = 0
    try:
        for (index, _image), data, err in ordered_map(
            work,
            iter_video(path),
            workers=run.args.workers,
            total=video_frame_count(path),
            desc=path.name,
            show_progress=_progress(run.args),
        ):
            if err is not None:
                if isinstance(err, (InputError, planarpose.PlanarPoseError)):
                    run.rep.warning(str(err) if isinstance(err, InputError) else f"{shown} frame {index}: {err}")
                    continue
                raise err
            assert data is not None  # ordered_map gives work's result when there is no error
            found += 1
            lines.write(data)
            sink.emit(data)
    except InputError as e:
        lines.abort()
        run.rep.error(str(e))
        return
    except BaseException:
        lines.abort()
        raise
    if found == 0:
        lines.abort()
        run.rep.error(f"{shown}: no markers of {det.dictionary_name} found in any frame")
        return
    lines.commit()
    run.rep.ok()


def cmd_chessboard(args) -> int:
    require_opencv("chessboard")
    from .chessboard import CSV_FIELDS, chessboard_pose, csv_rows, object_points, parse_pattern, subpattern_errors
    from .draw import draw_reprojection
    from .protocol import check_methods

    pattern = parse_pattern(args.pattern)
    sizes = _number_list(args.sizes, "--sizes", positive_int) if args.sizes else None
    largest = min(pattern)
    if sizes and any(not 2 <= m <= largest for m in sizes):
        raise CliError(f"--sizes: sub-pattern sizes must be between 2 and {largest} for a {args.pattern} pattern")
    methods = check_methods(args.methods.split(",")) if args.subpatterns else []
    cam = _camera(args)
    obj = object_points(pattern, args.square)
    reserved = ["chessboard.csv", "subpatterns.csv", "subpatterns_summary.csv", "subpatterns.png"]
    run = _Run(args, "chessboard", videos_ok=False, protected=_file_inputs(args.camera), reserved=reserved)

    def analyse(image, source):
        rec = chessboard_pose(image, cam, pattern, args.square, source=source)
        if args.subpatterns:
            rec.subpatterns = subpattern_errors(
                rec.corners, pattern, args.square, cam, methods=methods, sizes=sizes, gold=rec.pose, source=source
            )
        return rec

    def draw(rec, image):
        p = rec.pose
        return draw_reprojection(
            image,
            cam,
            obj,
            rec.corners,
            p.R,
            p.t,
            axis_length=3 * args.square,
            lines=[f"{Path(rec.source).name}: rms {p.rms:.3f} px, ambiguity {rec.ambiguity:.1f}"],
            in_front=p.in_front,
        )

    with run.sink(lines=False, csv_name="chessboard.csv", csv_fields=CSV_FIELDS, csv_rows=csv_rows) as sink:
        records = _image_items(run, sink, analyse, draw, "chessboard")
    if args.subpatterns:
        _protocol_outputs(run, records, "subpatterns", "m", "sub-pattern m", "§5.2 checkerboard sub-patterns")
    run.rep.summary()
    return run.rep.exit_code


def cmd_template(args) -> int:
    require_opencv("template")
    from .draw import draw_reprojection
    from .media import InputError, load_image
    from .protocol import check_methods
    from .template import CSV_FIELDS, TemplateMatcher, csv_rows, default_radii, window_errors

    cam = _camera(args)
    try:
        template_image = load_image(args.template)
        matcher = TemplateMatcher(
            template_image,
            args.template_size,
            cam,
            ratio=args.ratio,
            ransac_threshold=args.ransac_threshold,
            min_inliers=args.min_inliers,
        )
    except InputError as e:
        raise CliError(f"template: {e}") from None
    radii = _number_list(args.radii, "--radii", positive_float) if args.radii else default_radii(args.template_size)
    methods = check_methods(args.methods.split(",")) if args.windows else []
    reserved = ["template.csv", "windows.csv", "windows_summary.csv", "windows.png"]
    run = _Run(args, "template", videos_ok=False, protected=_file_inputs(args.camera, args.template), reserved=reserved)

    def analyse(image, source):
        rec = matcher.pose(image, source)
        if args.windows:
            rec.windows = window_errors(
                rec.object_points,
                rec.image_points,
                cam,
                radii,
                methods=methods,
                gold=rec.pose,
                max_centres=args.max_centres,
                source=source,
            )
        return rec

    def draw(rec, image):
        p = rec.pose
        return draw_reprojection(
            image,
            cam,
            rec.object_points,
            rec.image_points,
            p.R,
            p.t,
            axis_length=0.3 * min(args.template_size),
            outline=matcher.outline(),
            lines=[f"{rec.n_inliers}/{rec.n_matches} inliers, rms {p.rms:.2f} px"],
            in_front=p.in_front,
        )

    with run.sink(lines=False, csv_name="template.csv", csv_fields=CSV_FIELDS, csv_rows=csv_rows) as sink:
        records = _image_items(run, sink, analyse, draw, "template")
    if args.windows:
        _protocol_outputs(run, records, "windows", "r", "radius r", "§5.1 circular windows")
    run.rep.summary()
    return run.rep.exit_code


def cmd_track(args) -> int:
    require_opencv("track")
    from .markers import MarkerDetector
    from .media import InputError, VideoOutput, iter_video, video_frame_count
    from .tracking import Tracker, TrackerConfig
    from .video import CSV_FIELDS, SMOOTHED_CSV_FIELDS, csv_rows, draw_frame, plot_track, read_truth_csv, track_frames

    cam = _camera(args)
    if args.truth is not None and args.plot is None:
        raise CliError("--truth is used only with --plot")
    truth = read_truth_csv(args.truth) if args.truth is not None else None
    det = MarkerDetector(
        cam,
        args.dictionary,
        args.marker_length,
        corner_refinement=args.corner_refinement,
        covariance=args.smooth,
        sigma_px=args.sigma_px if args.smooth else None,
    )
    config = TrackerConfig(
        sigma_px=args.sigma_px,
        sigma_deg=args.sigma_deg,
        margin=args.margin,
        hold=not args.no_hold,
        velocity=not args.no_velocity,
        max_gap=args.max_gap,
        smooth=args.smooth,
        fps=args.fps,
    )
    run = _Run(
        args,
        "track",
        videos_ok=True,
        protected=_file_inputs(args.camera, args.dictionary, args.truth),
        reserved=["track.csv"],
    )
    if args.plot is not None:
        if len(run.videos) != 1:
            raise CliError(f"--plot draws one video's track; {len(run.videos)} videos were given")
        plot_path = Path(os.fsdecode(args.plot))
        if plot_path.suffix.lower() != ".png":
            raise CliError(f"--plot {display_path(plot_path)}: the plot is a PNG file (name it .png)")
        if any(
            plot_path.resolve() == Path(os.fsdecode(v)).resolve() for v in [*run.videos, args.camera, args.truth] if v
        ):
            raise CliError(f"--plot {display_path(plot_path)} would write over an input")
    plotted: list[dict] = []
    fields = CSV_FIELDS + (SMOOTHED_CSV_FIELDS if args.smooth else [])
    for image_path in run.images:
        run.rep.error(f"{display_path(image_path)}: not a video (track reads video files)")
    annotate = run.images_wanted and not args.no_video
    suffixes = [".jsonl"] + ([".tracked.avi"] if annotate else [])
    paths = run.claim(run.videos, suffixes)
    with run.sink(lines=True, csv_name="track.csv", csv_fields=fields, csv_rows=csv_rows) as sink:
        for v in run.videos:
            if v not in paths:
                continue
            files = paths[v].files
            shown = display_path(v)
            stored = run.stored_records(v, paths[v], ".jsonl")
            if stored is not None:
                _replay(run, sink, stored)
                plotted.extend(stored)
                continue
            tracker = Tracker(config)
            video_out = VideoOutput(files[".tracked.avi"]) if annotate and files else None
            lines = _PartialLines(files.get(".jsonl"))
            n_frames = n_found = n_ambiguous = 0
            try:
                for rec, image in track_frames(
                    iter_video(v, step=args.step, max_frames=args.max_frames),
                    det,
                    tracker,
                    source=shown,
                    workers=args.workers,
                    total=video_frame_count(v),
                    show_progress=_progress(args),
                ):
                    n_frames += 1
                    n_found += bool(rec.markers)
                    n_ambiguous += sum(m.ambiguous for m in rec.markers)
                    data = json_record(rec)
                    lines.write(data)
                    sink.emit(data)
                    if args.plot is not None:
                        plotted.append(data)
                    if video_out is not None:
                        video_out.write(draw_frame(image, rec, det))
            except InputError as e:
                lines.abort()
                if video_out is not None:
                    video_out.abort()
                run.rep.error(str(e))
                continue
            except BaseException:
                lines.abort()
                if video_out is not None:
                    video_out.abort()
                raise
            if video_out is not None:
                video_out.close()
            if n_found == 0:
                lines.abort()
                run.rep.error(f"{shown}: no markers of {det.dictionary_name} found in any of {n_frames} frames")
                continue
            lines.commit()
            run.rep.ok()
            run.rep.info(f"{shown}: {n_frames} frames, markers in {n_found}, {n_ambiguous} ambiguous marker poses")
    if args.plot is not None and any(r.get("markers") for r in plotted):
        marker = plot_track(plotted, plot_path, truth=truth)
        run.rep.info(f"plot of marker {marker}: {display_path(plot_path)}")
    run.rep.summary()
    return run.rep.exit_code


def main(argv=None) -> int:
    """Stand-alone entry point (``python -m planarpose.apps.cli``): the ``planarpose`` command."""
    from ..cli import main as planarpose_main

    return planarpose_main(argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
