"""Command-line front ends of the applications: ``markers``, ``chessboard``, ``template``,
``track``. :func:`register` adds them to the main ``planarpose`` parser; every handler returns
the exit code: 0 when every item succeeded, 1 when any input failed (or nothing was processed),
2 on a usage error (bad camera file, board, dictionary, option)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Callable

import planarpose

from .io import (
    InputError,
    OutputSink,
    Reporter,
    default_workers,
    expand_inputs,
    item_stem,
    iter_video,
    load_image,
    ordered_parallel,
    run_parallel,
    video_frame_count,
)

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2

_COMMON_EPILOG = """
inputs: image files, folders (their images and videos, not recursive) or videos. Folders are
processed in parallel over cores. Camera files: OpenCV calibration YAML/XML (camera_matrix,
distortion_coefficients) or JSON.

outputs: with --out DIR, for every finished item at once: DIR/<name>.json, an annotated
DIR/<name>.png, a line in DIR/records.jsonl and rows in the CSV, so an interrupted run keeps what
it finished. With --json, the records go to standard output (one JSON document; one record per
line for videos); messages and the progress bar go to standard error.

exit status: 0 all items succeeded, 1 some input failed (unreadable, empty, no target), 2 usage
error.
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
        "reprojection errors and the ambiguity rms2/rms1. With --board, also the board pose from all "
        "its markers (IPPE, then refinement) and each marker's error against it (the paper's §5.3).",
        epilog=_COMMON_EPILOG
        + """
boards: a JSON/YAML file (type: grid|charuco, size: [x, y], marker_length, separation |
square_length, dictionary, first_id | legacy) or OpenCV's parameters as a string:
grid:5x7:0.04:0.01[:first_id] (markers, marker length, separation) or
charuco:5x7:0.04:0.02[:legacy] (squares, square length, marker length).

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
        type=float,
        default=None,
        help="side of the markers' black square, in the unit wanted for translations "
        "(required unless --board gives it)",
    )
    p.add_argument("--board", default=None, help="board description file or parameter string (see below)")
    p.add_argument("--refine", action="store_true", help="also refine each marker's best pose")
    p.add_argument(
        "--corner-refinement",
        default="subpix",
        choices=["subpix", "contour", "apriltag", "none"],
        help="OpenCV corner refinement (default: %(default)s)",
    )
    p.add_argument(
        "--ambiguous-below",
        type=float,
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
    p.add_argument("inputs", nargs="+", metavar="IMAGE", help="image, folder or video")
    _camera_args(p)
    p.add_argument("--pattern", default="9x6", help="inner corners, COLSxROWS (default: %(default)s)")
    p.add_argument("--square", type=float, default=25.0, help="square size (default: %(default)s)")
    p.add_argument("--subpatterns", action="store_true", help="run the §5.2 sub-pattern protocol")
    p.add_argument("--sizes", default=None, help="sub-pattern sizes m, comma-separated (default: 2..min(cols, rows))")
    _methods_arg(p)
    _output_args(p)
    p.set_defaults(func=cmd_chessboard)

    p = subparsers.add_parser(
        "template",
        formatter_class=fmt,
        help="pose of a textured planar template (SIFT)",
        description="Matches SIFT keypoints of a template image with each image (Lowe's ratio test), keeps "
        "the inliers of a RANSAC homography and gives the template's pose from them (IPPE+HO, refined). "
        "--windows runs the paper's §5.1 protocol of circular sub-windows.",
        epilog=_COMMON_EPILOG
        + """
template frame: origin at the template's top-left, x right, y down, z into the template; the
template image spans W x H (--template-size) in the unit of the translations.

example:
  planarpose template cover.png photos/ --camera cam.yml --template-size 120 90 --out out/ --windows
""",
    )
    p.add_argument("template", help="template image (fronto-parallel view of the planar surface)")
    p.add_argument("inputs", nargs="+", metavar="IMAGE", help="image, folder or video")
    _camera_args(p)
    p.add_argument(
        "--template-size",
        nargs=2,
        type=float,
        required=True,
        metavar=("W", "H"),
        help="physical width and height of the template image",
    )
    p.add_argument("--ratio", type=float, default=0.75, help="Lowe's ratio threshold (default: %(default)s)")
    p.add_argument(
        "--ransac-threshold",
        type=float,
        default=5.0,
        help="RANSAC inlier threshold, pixels (default: %(default)s, as in the paper)",
    )
    p.add_argument("--min-inliers", type=int, default=12, help="fewer inliers = not found (default: %(default)s)")
    p.add_argument("--windows", action="store_true", help="run the §5.1 circular-window protocol")
    p.add_argument(
        "--radii",
        default=None,
        help="window radii in template units, comma-separated (default: the paper's 5.22-41.1 mm "
        "scaled to the template width)",
    )
    p.add_argument(
        "--max-centres", type=int, default=200, help="window centres per image (seeded sample; default: %(default)s)"
    )
    _methods_arg(p)
    _output_args(p)
    p.set_defaults(func=cmd_template)

    p = subparsers.add_parser(
        "track",
        formatter_class=fmt,
        help="track markers in a video without pose flips",
        description="Detects markers in every frame, keeps both IPPE candidates of each, and chooses the "
        "branch consistent with the recent frames (constant-velocity prediction + RMS likelihood; see "
        "planarpose.apps.tracking). When the branch cannot be decided the record says ambiguous=true.",
        epilog=_COMMON_EPILOG
        + """
example:
  planarpose track clip.mp4 --camera cam.yml --dictionary DICT_6X6_250 --marker-length 0.05 --json > poses.jsonl
""",
    )
    p.add_argument("inputs", nargs="+", metavar="VIDEO", help="video file(s)")
    _camera_args(p)
    p.add_argument("--dictionary", default="DICT_6X6_250", help="OpenCV dictionary (default: %(default)s)")
    p.add_argument("--marker-length", type=float, required=True, help="marker side length")
    p.add_argument("--corner-refinement", default="subpix", choices=["subpix", "contour", "apriltag", "none"])
    p.add_argument(
        "--sigma-px", type=float, default=0.5, help="corner noise for the RMS likelihood, px (default: %(default)s)"
    )
    p.add_argument(
        "--sigma-deg",
        type=float,
        default=4.0,
        help="rotation deviation from the prediction per frame, deg (default: %(default)s)",
    )
    p.add_argument(
        "--margin", type=float, default=3.0, help="log-odds needed to decide a branch (default: %(default)s)"
    )
    p.add_argument(
        "--no-hold", action="store_true", help="when undecided, take the higher score instead of holding the branch"
    )
    p.add_argument(
        "--no-velocity", action="store_true", help="predict with the previous pose instead of constant velocity"
    )
    p.add_argument("--max-gap", type=int, default=10, help="frames a marker may be missing before its track restarts")
    p.add_argument("--step", type=int, default=1, help="process every STEP-th frame")
    p.add_argument("--max-frames", type=int, default=None, help="stop after this many processed frames")
    p.add_argument("--no-video", action="store_true", help="with --out, do not write the annotated video")
    _output_args(p)
    p.set_defaults(func=cmd_track)


def _camera_args(p):
    p.add_argument("--camera", required=True, help="camera calibration file (OpenCV YAML/XML or JSON)")


def _methods_arg(p):
    p.add_argument(
        "--methods",
        default="ippe,hd_zhang,epnp,rpnp,rpp_sp,geomref",
        help="compared methods (those this build lacks are skipped; default: %(default)s)",
    )


def _output_args(p):
    p.add_argument("--out", type=Path, default=None, help="output folder")
    p.add_argument("--json", action="store_true", help="write the records to standard output")
    p.add_argument("--workers", type=int, default=None, help=f"parallel workers (default: cores = {default_workers()})")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--quiet", action="store_true", help="errors only on standard error")


# ---------------------------------------------------------------------------------------------


def _load_camera(args, rep: Reporter):
    from .geometry import as_camera

    try:
        return as_camera(args.camera)
    except (OSError, ValueError, KeyError) as e:  # PlanarPoseError is a ValueError
        rep.error(f"camera file {args.camera}: {e}")
        return None


def _progress(args):
    return False if args.no_progress else None


def _process_images(
    images,
    func: Callable[[Path], Any],
    draw: Callable[[Any, Path], Any] | None,
    sink: OutputSink,
    rep: Reporter,
    args,
    desc: str,
) -> list:
    """Runs ``func`` over images in parallel; writes each finished record; returns the records."""
    done = []
    for path, rec, err in run_parallel(func, images, workers=args.workers, desc=desc, show_progress=_progress(args)):
        if err is not None:
            _report(rep, path, err)
            continue
        image = None
        if draw is not None and sink.out_dir is not None:
            try:
                image = draw(rec, path)
            except Exception as e:
                rep.warning(f"{path}: could not draw the annotated image: {e}")
        sink.write(rec, stem=item_stem(path), rows=rec.csv_rows(), image=image)
        rep.ok()
        done.append(rec)
    return done


def _report(rep: Reporter, path, err: BaseException) -> None:
    if isinstance(err, InputError):
        rep.error(str(err))
    elif isinstance(err, planarpose.PlanarPoseError):
        rep.error(f"{path}: pose estimation failed: {err}")
    else:
        rep.error(f"{path}: {type(err).__name__}: {err}")


def _sink(args, *, csv_fields, n_items: int, lines: bool, csv_name: str) -> OutputSink:
    return OutputSink(
        args.out,
        json_stream=sys.stdout if args.json else None,
        lines=lines,
        single=(n_items == 1 and not lines),
        csv_fields=csv_fields,
        csv_name=csv_name,
    )


def _inputs(args, rep: Reporter):
    images, videos, problems = expand_inputs(args.inputs)
    for msg in problems:
        rep.error(msg)
    return images, videos


def _methods(args) -> list[str]:
    from .protocol import available_methods

    wanted = [m.strip() for m in args.methods.split(",") if m.strip()]
    return available_methods(wanted)


# ---------------------------------------------------------------------------------------------


def cmd_markers(args) -> int:
    from .draw import draw_marker_record
    from .markers import CSV_FIELDS, MarkerDetector

    rep = Reporter("planarpose markers", quiet=args.quiet)
    cam = _load_camera(args, rep)
    if cam is None:
        return EXIT_USAGE
    try:
        det = MarkerDetector(
            cam,
            args.dictionary,
            args.marker_length,
            args.board,
            refine=args.refine,
            corner_refinement=args.corner_refinement,
        )
    except (planarpose.PlanarPoseError, OSError) as e:
        rep.error(str(e))
        return EXIT_USAGE
    images, videos = _inputs(args, rep)

    def draw(rec, _path):
        return draw_marker_record(_image_cache.pop(rec.source, None), rec, cam, ambiguous_below=args.ambiguous_below)

    _image_cache: dict = {}

    def work(path: Path):
        img = load_image(path)
        rec = det.analyse(img, str(path))
        if args.out is not None:
            _image_cache[rec.source] = img
        return rec

    with _sink(
        args, csv_fields=CSV_FIELDS, n_items=len(images) + len(videos), lines=bool(videos), csv_name="markers.csv"
    ) as sink:
        _process_images(images, work, draw, sink, rep, args, "markers")
        for v in videos:
            _markers_video(v, det, cam, sink, rep, args)
    _summary(rep)
    return rep.exit_code


def _markers_video(path: Path, det, cam, sink: OutputSink, rep: Reporter, args) -> None:
    from .draw import draw_marker_record

    def work(item):
        idx, img = item
        return det.analyse(img, str(path), idx)

    found = 0
    try:
        for (idx, img), rec, err in ordered_parallel(
            work,
            iter_video(path),
            workers=args.workers,
            total=video_frame_count(path),
            desc=path.name,
            show_progress=_progress(args),
        ):
            if err is not None:
                if isinstance(err, InputError):
                    rep.warning(str(err))
                    continue
                raise err
            found += 1
            image = draw_marker_record(img, rec, cam) if args.out is not None else None
            sink.write(rec, stem=item_stem(path, idx), rows=rec.csv_rows(), image=image)
    except InputError as e:
        rep.error(str(e))
        return
    if found == 0:
        rep.error(f"{path}: no markers of {det.dictionary_name} found in any frame")
    else:
        rep.ok()


def cmd_chessboard(args) -> int:
    from .chessboard import CSV_FIELDS, chessboard_pose, object_points, parse_pattern, subpattern_errors
    from .draw import draw_reprojection
    from .protocol import cumulative_plots, summarise

    rep = Reporter("planarpose chessboard", quiet=args.quiet)
    cam = _load_camera(args, rep)
    if cam is None:
        return EXIT_USAGE
    try:
        pattern = parse_pattern(args.pattern)
        sizes = [int(v) for v in args.sizes.split(",")] if args.sizes else None
    except (planarpose.PlanarPoseError, ValueError) as e:
        rep.error(str(e))
        return EXIT_USAGE
    methods = _methods(args) if args.subpatterns else []
    if args.subpatterns and not methods:
        rep.error("none of the --methods is available in this planarpose build")
        return EXIT_USAGE
    images, videos = _inputs(args, rep)
    for v in videos:
        rep.error(f"{v}: videos are not supported by chessboard; extract frames first")
    obj = object_points(pattern, args.square)
    cache: dict = {}

    def work(path: Path):
        img = load_image(path)
        rec = chessboard_pose(img, cam, pattern, args.square, source=str(path))
        if args.subpatterns:
            rec.subpatterns = subpattern_errors(
                rec.corners, pattern, args.square, cam, methods=methods, sizes=sizes, gold=rec.pose, source=str(path)
            )
        if args.out is not None:
            cache[rec.source] = img
        return rec

    def draw(rec, _path):
        img = cache.pop(rec.source)
        p = rec.pose
        return draw_reprojection(
            img,
            cam,
            obj,
            rec.corners,
            p.R,
            p.tvec,
            axis_length=3 * args.square,
            lines=[f"{Path(rec.source).name}: rms {p.rms:.3f} px, ambiguity {rec.ambiguity:.1f}"],
        )

    with _sink(args, csv_fields=CSV_FIELDS, n_items=len(images), lines=False, csv_name="chessboard.csv") as sink:
        recs = _process_images(images, work, draw, sink, rep, args, "chessboard")
    if args.subpatterns and recs:
        rows = [r for rec in recs for r in rec.subpatterns]
        _protocol_outputs(
            args,
            rep,
            rows,
            "m",
            "sub-pattern m",
            "§5.2 checkerboard sub-patterns",
            "subpatterns",
            cumulative_plots,
            summarise,
        )
    _summary(rep)
    return rep.exit_code


def _protocol_outputs(args, rep, rows, key, label, title, stem, plot, summarise) -> None:
    import csv

    table = summarise(rows, key)
    for t in table:
        rep.info(
            f"{key}={t[key]:g} {t['method']:>8}: rotation mean {t['rotation_mean_deg']:.3f}° "
            f"median {t['rotation_median_deg']:.3f}°, translation mean {t['translation_mean_pct']:.3f}% "
            f"median {t['translation_median_pct']:.3f}% ({t['samples']} samples)"
        )
    if args.out is None:
        return
    with open(args.out / f"{stem}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)
    with open(args.out / f"{stem}_summary.csv", "w", newline="") as f:
        if table:
            w = csv.DictWriter(f, fieldnames=list(table[0].keys()))
            w.writeheader()
            w.writerows(table)
    path = plot(rows, key, args.out / f"{stem}.png", group_label=label, title=title)
    if path:
        rep.info(f"wrote {path}")


def cmd_template(args) -> int:
    from .draw import draw_reprojection
    from .protocol import cumulative_plots, summarise
    from .template import CSV_FIELDS, TemplateMatcher, default_radii, window_errors

    rep = Reporter("planarpose template", quiet=args.quiet)
    cam = _load_camera(args, rep)
    if cam is None:
        return EXIT_USAGE
    try:
        tpl = load_image(args.template)
        matcher = TemplateMatcher(
            tpl,
            args.template_size,
            cam,
            ratio=args.ratio,
            ransac_threshold=args.ransac_threshold,
            min_inliers=args.min_inliers,
        )
        radii = [float(v) for v in args.radii.split(",")] if args.radii else default_radii(args.template_size)
    except InputError as e:
        rep.error(f"template: {e}")
        return EXIT_USAGE
    except (planarpose.PlanarPoseError, ValueError) as e:
        rep.error(str(e))
        return EXIT_USAGE
    methods = _methods(args) if args.windows else []
    images, videos = _inputs(args, rep)
    for v in videos:
        rep.error(f"{v}: videos are not supported by template; extract frames first")
    cache: dict = {}

    def work(path: Path):
        img = load_image(path)
        rec = matcher.pose(img, str(path))
        if args.windows:
            rec.windows = window_errors(
                rec.object_points,
                rec.image_points,
                cam,
                radii,
                methods=methods,
                gold=rec.pose,
                max_centres=args.max_centres,
                source=str(path),
            )
        if args.out is not None:
            cache[rec.source] = img
        return rec

    def draw(rec, _path):
        p = rec.pose
        return draw_reprojection(
            cache.pop(rec.source),
            cam,
            rec.object_points,
            rec.image_points,
            p.R,
            p.tvec,
            axis_length=0.3 * min(args.template_size),
            outline=matcher.outline(),
            lines=[f"{rec.n_inliers}/{rec.n_matches} inliers, rms {p.rms:.2f} px"],
        )

    with _sink(args, csv_fields=CSV_FIELDS, n_items=len(images), lines=False, csv_name="template.csv") as sink:
        recs = _process_images(images, work, draw, sink, rep, args, "template")
    if args.windows and recs:
        rows = [r for rec in recs for r in rec.windows]
        if rows:
            _protocol_outputs(
                args, rep, rows, "r", "radius r", "§5.1 circular windows", "windows", cumulative_plots, summarise
            )
    _summary(rep)
    return rep.exit_code


def cmd_track(args) -> int:
    import cv2

    from .markers import MarkerDetector
    from .tracking import Tracker, TrackerConfig
    from .video import CSV_FIELDS, draw_frame, track_frames

    rep = Reporter("planarpose track", quiet=args.quiet)
    cam = _load_camera(args, rep)
    if cam is None:
        return EXIT_USAGE
    try:
        det = MarkerDetector(cam, args.dictionary, args.marker_length, corner_refinement=args.corner_refinement)
        config = TrackerConfig(
            sigma_px=args.sigma_px,
            sigma_deg=args.sigma_deg,
            margin=args.margin,
            hold=not args.no_hold,
            velocity=not args.no_velocity,
            max_gap=args.max_gap,
        )
    except planarpose.PlanarPoseError as e:
        rep.error(str(e))
        return EXIT_USAGE
    if args.step < 1:
        rep.error("--step must be >= 1")
        return EXIT_USAGE
    images, videos = _inputs(args, rep)
    for im in images:
        rep.error(f"{im}: not a video (track reads video files)")
    with _sink(args, csv_fields=CSV_FIELDS, n_items=len(videos), lines=True, csv_name="track.csv") as sink:
        sink.per_item_json = False
        for v in videos:
            tracker = Tracker(config)
            writer = None
            n_frames = n_found = n_amb = 0
            try:
                for rec, img in track_frames(
                    iter_video(v, step=args.step, max_frames=args.max_frames),
                    det,
                    tracker,
                    source=str(v),
                    workers=args.workers,
                    total=video_frame_count(v),
                    show_progress=_progress(args),
                ):
                    n_frames += 1
                    n_found += bool(rec.markers)
                    n_amb += sum(m.ambiguous for m in rec.markers)
                    sink.write(rec, rows=rec.csv_rows())
                    if args.out is not None and not args.no_video:
                        frame = draw_frame(img, rec, det)
                        if writer is None:
                            h, w = frame.shape[:2]
                            writer = cv2.VideoWriter(
                                str(args.out / f"{v.stem}_tracked.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (w, h)
                            )
                        writer.write(frame)
            except InputError as e:
                rep.error(str(e))
                continue
            finally:
                if writer is not None:
                    writer.release()
            if n_found == 0:
                rep.error(f"{v}: no markers of {det.dictionary_name} found in any of {n_frames} frames")
            else:
                rep.ok()
                rep.info(f"{v}: {n_frames} frames, markers in {n_found}, {n_amb} ambiguous marker poses")
    _summary(rep)
    return rep.exit_code


def _summary(rep: Reporter) -> None:
    if rep.failures:
        rep.info(f"{rep.successes} succeeded, {rep.failures} failed")


def main(argv=None) -> int:
    """Stand-alone entry point (``python -m planarpose.apps.cli``)."""
    parser = argparse.ArgumentParser(prog="planarpose")
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
