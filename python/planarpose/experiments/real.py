"""``planarpose study``: section 5 of Collins & Bartoli (IJCV 2014) on real images — every
method of the family against a per-image gold standard, on subsets of the correspondences.

- ``study chessboard IMAGES --camera C --pattern 9x6 --square 25`` (section 5.2): OpenCV finds
  the corners (``apps.chessboard.find_corners``); ``study points --model M --image-points F...``
  takes given correspondences instead (e.g. Zhang's published corners). The gold standard of an
  image is GEOMREF on all its correspondences with the ML cost (reprojection error); every
  method then runs on every m x m sub-grid of the points (m = 2 ... the grid's size).
- ``study template TEMPLATE IMAGES --camera C --template-size W H`` (section 5.1): SIFT matches
  between the fronto-parallel template and each image, RANSAC inliers (``apps.template``'s
  matcher); optionally the template is first rectified from a view (``--rectify-charuco`` or
  ``--rectify-quad``), as the paper built its model image. The gold standard is GEOMREF on all
  inliers with the symmetric transfer error; every method then runs on the inliers inside every
  circular window of radius r around each inlier (at least 4 points, i.e. 3 neighbours).
- ``study paper --data DIR`` runs the paper's protocols on the third-party data this project
  keeps (OpenCV's chessboards, Zhang's set, OpenCV's ArUco photos) and writes one report each
  plus an index — the committed docs/reproduction/real/.

The methods are those of the simulations (RPP-SP and EPnP as the toolbox runs them, this
project's variants beside them, GEOMREF as section 4.5 defines it), run by the same harness
(``methods.evaluate_samples``); the apps' own sub-pattern and window scorers are not used because
GEOMREF needs every method's candidates on each subset. Detection, matching and the template
frame are the apps' (``apps.chessboard``, ``apps.template``); the cumulative plots are
``apps.protocol.cumulative_plots``.

Image points are converted once to ideal (undistorted) pixels of the pinhole camera K without
skew, so every method and the GEOMREF cost see the same data. The conversion uses OpenCV's
iterative undistortion (to 1e-12) after removing K's skew; it moves to the bindings' camera
undistortion when that lands.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DESCRIPTION = __doc__.split("\n\n")[0]

#: Window radii as fractions of the template width: the paper's 5.22 mm steps on its 120 mm
#: surface (r = 5.22, 10.4, 15.7, 20.9 | 26.1 ... 41 mm), k * 0.0435 w for k = 1 ... 8.
RADIUS_FRACTIONS = tuple(round(0.0435 * k, 4) for k in range(1, 9))
#: Largest number of window centres per image (a seeded sample beyond that).
MAX_CENTRES = 400


# --- correspondences ---------------------------------------------------------------------------


@dataclass
class View:
    """One image's correspondences: model points on the plane (n, 2), observed pixels (n, 2),
    and for grids the (row, column) of each point (n, 2) or None."""

    source: str
    model: np.ndarray
    image: np.ndarray
    grid: np.ndarray | None = None
    #: Width of the surface (template views): the unit of the window radii.
    width: float | None = None


def read_xy(path) -> np.ndarray:
    """All numbers of a text file as (x, y) pairs, whatever the number per line (Zhang's files
    hold four corners per line). Raises PlanarPoseError naming the file on bad content."""
    import planarpose

    p = Path(path)
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise planarpose.PlanarPoseError(f"cannot read points file {p}: {e}") from None
    try:
        vals = np.array([float(t) for t in text.replace(",", " ").split()], dtype=float)
    except ValueError as e:
        raise planarpose.PlanarPoseError(f"{p}: not a number ({e})") from None
    if vals.size == 0 or vals.size % 2 or not np.all(np.isfinite(vals)):
        raise planarpose.PlanarPoseError(f"{p}: expected finite x y pairs, got {vals.size} numbers")
    return vals.reshape(-1, 2)


def grid_of(model: np.ndarray) -> np.ndarray | None:
    """(row, column) of each model point when the points lie on a (possibly irregular)
    rectilinear grid — distinct x and y coordinates, one point per node; else None."""
    scale = float(np.ptp(model)) or 1.0
    xs = np.unique(np.round(model[:, 0] / scale, 9))
    ys = np.unique(np.round(model[:, 1] / scale, 9))
    if len(xs) * len(ys) != len(model):
        return None
    col = np.searchsorted(xs, np.round(model[:, 0] / scale, 9))
    row = np.searchsorted(ys, np.round(model[:, 1] / scale, 9))
    grid = np.c_[row, col]
    if len({(r, c) for r, c in grid}) != len(model):
        return None
    return grid


def chessboard_views(paths, pattern, square):
    """Views of detected chessboards (apps.chessboard); images without the pattern are skipped
    and named in the second value."""
    from planarpose.apps.chessboard import find_corners, object_points, parse_pattern
    from planarpose.apps.media import InputError, load_image

    cols, rows = parse_pattern(pattern)
    obj = object_points((cols, rows), square)[:, :2]
    grid = np.c_[np.repeat(np.arange(rows), cols), np.tile(np.arange(cols), rows)]
    views, skipped = [], []
    for path in paths:
        try:
            corners = find_corners(load_image(path), (cols, rows))
        except InputError as e:
            skipped.append(f"{path}: {e}")
            continue
        if corners is None:
            skipped.append(f"{path}: no {cols}x{rows} chessboard found")
            continue
        views.append(View(Path(path).name, obj, corners, grid))
    return views, skipped


def point_views(model_path, image_paths):
    """Views of given correspondences: one model file, one image-points file per view."""
    import planarpose

    model = read_xy(model_path)
    grid = grid_of(model)
    views = []
    for p in image_paths:
        img = read_xy(p)
        if len(img) != len(model):
            raise planarpose.PlanarPoseError(f"{p}: {len(img)} points, the model {model_path} has {len(model)}")
        views.append(View(Path(p).name, model, img, grid))
    return views


def rectified_template(image, camera, size, *, charuco=None, quad=None, px_per_unit=None):
    """The fronto-parallel model image of a planar surface from one view of it, as the paper
    built its model image: the view undistorted and rectified onto the plane.

    ``size`` = (W, H) of the surface in the user's unit; template pixel (x, y) shows the plane
    point ((x + 1/2) W/w, (y + 1/2) H/h) (``apps.template``'s frame). The plane is located by a
    ChArUco board (``charuco`` = (cols, rows, square, marker, dictionary name); the plane frame is
    OpenCV's board frame) or by the four image corners of the surface ``quad`` (4, 2) pixels,
    top-left, top-right, bottom-right, bottom-left.
    """
    import cv2

    import planarpose

    W, H = (float(v) for v in size)
    K, dist = camera
    if charuco is not None:
        cols, rows, square, marker, dict_name = charuco
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dict_name))
        board = cv2.aruco.CharucoBoard((cols, rows), square, marker, dictionary)
        corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(image)
        if ids is None or len(ids) < 4:
            raise planarpose.PlanarPoseError("rectification: fewer than 4 ChArUco corners found in the template view")
        plane = np.asarray(board.getChessboardCorners(), float)[np.ravel(ids), :2]
        pixels = np.asarray(corners, float).reshape(-1, 2)
    else:
        plane = np.array([[0.0, 0.0], [W, 0.0], [W, H], [0.0, H]])
        pixels = np.asarray(quad, float).reshape(4, 2)
    h_plane = planarpose.homography(plane, ideal_normalized(pixels, K, dist), method="ho")
    scale = px_per_unit or max(1.0, 1000.0 / max(W, H))
    w, h = round(W * scale), round(H * scale)
    gx, gy = np.meshgrid((np.arange(w) + 0.5) * W / w, (np.arange(h) + 0.5) * H / h)
    q = np.c_[gx.ravel(), gy.ravel(), np.ones(gx.size)] @ h_plane.T
    px = planarpose.Camera(np.asarray(K, float), dist).project(q / q[:, 2:])
    maps = px.reshape(h, w, 2).astype(np.float32)
    return cv2.remap(image, maps[..., 0], maps[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)


def template_views(template, paths, camera, size, *, ratio=0.75, ransac_threshold=5.0, min_inliers=12, seed=0):
    """Views of a template matched in each image (apps.template's matcher: SIFT, Lowe's ratio;
    then the inliers of planarpose.solve_ransac at ``ransac_threshold`` pixels, as the matcher's
    own ``pose`` selects them); images where it is not found are skipped and named."""
    import planarpose
    from planarpose.apps.media import InputError, load_image
    from planarpose.apps.template import TemplateMatcher

    matcher = TemplateMatcher(
        template,
        size,
        camera,
        ratio=ratio,
        ransac_threshold=ransac_threshold,
        min_inliers=min_inliers,
        refine=False,
        seed=seed,
    )
    views, skipped = [], []
    for path in paths:
        try:
            t_px, img_px, quality, _ = matcher.match(load_image(path), str(path))
            robust = planarpose.solve_ransac(
                matcher.to_object(t_px),
                img_px,
                matcher.camera,
                threshold=ransac_threshold,
                seed=seed,
                quality=quality,
                refine=False,
                min_inliers=min_inliers,
            )
        except InputError as e:
            skipped.append(str(e))
            continue
        except planarpose.NoConsensusError as e:
            skipped.append(f"{path}: {e}")
            continue
        t_px, img_px = t_px[robust.inliers], img_px[robust.inliers]
        if len(t_px) < min_inliers:
            # RANSAC can settle on a degenerate homography that sends many template keypoints of
            # a repetitive pattern to one image point; its inliers collapse to a few distinct ones.
            skipped.append(f"{path}: RANSAC's inliers are only {len(t_px)} distinct points (degenerate homography)")
            continue
        views.append(View(Path(path).name, matcher.to_object(t_px)[:, :2], img_px, width=float(size[0])))
    return views, skipped


# --- the camera ------------------------------------------------------------------------------


def ideal_normalized(pixels, K, dist) -> np.ndarray:
    """Undistorted normalised image coordinates of observed pixels (n, 2), by the core's
    ``Camera.normalize`` (K's skew included)."""
    import planarpose

    return planarpose.Camera(np.asarray(K, float), dist).normalize(np.asarray(pixels, float))


def pinhole(K) -> np.ndarray:
    """K without its skew: the camera of the ideal pixels."""
    K = np.asarray(K, float)
    return np.array([[K[0, 0], 0.0, K[0, 2]], [0.0, K[1, 1], K[1, 2]], [0.0, 0.0, 1.0]])


def ideal_pixels(pixels, K, dist) -> np.ndarray:
    """Observed pixels as the pinhole ``pinhole(K)`` would have seen them without distortion."""
    q = ideal_normalized(pixels, K, dist)
    K0 = pinhole(K)
    return q * np.diag(K0)[:2] + K0[:2, 2]


# --- the protocol ------------------------------------------------------------------------------


def study_specs():
    """The compared methods: the paper's five, this project's variants, GEOMREF (harness)."""
    from .experiments import GEOMREF, PNP_NONITER, VARIANTS

    return list(PNP_NONITER) + list(VARIANTS.values()) + [GEOMREF]


@dataclass
class _Subsets:
    """evaluate_samples' view of a list of subsets of one image (len, model, image, r, t)."""

    model: list
    image: list
    r: list
    t: list

    def __len__(self):
        return len(self.model)


def gold_standard(view, K0, symmetric):
    """GEOMREF on all of a view's correspondences: the lowest-cost candidate of the paper's
    compared methods, refined on the ML (or symmetric transfer) cost. Returns (R, t, errors of
    every spec on all the points against it: label -> (rotation deg, translation %)), or None
    when no method returns a candidate."""
    from .experiments import IPPE_HO, PNP_NONITER
    from .methods import MethodFailed, estimate_candidates, evaluate_samples
    from .refine import geomref

    pool, ippe = [], []
    for spec in PNP_NONITER:
        try:
            cands = estimate_candidates(spec, view.model, view.image, K0, 0)
        except MethodFailed:
            continue
        pool += cands
        if spec.label == IPPE_HO.label:
            ippe = cands
    best = geomref(pool, ippe, view.model, view.image, K0, symmetric, 1)
    if not best:
        return None
    r, t = best[0].R, best[0].t
    specs = study_specs()
    rot, tra, _, _ = evaluate_samples(specs, _Subsets([view.model], [view.image], [r], [t]), K0, 1, [0], symmetric)
    return r, t, {s.label: (float(rot[i, 0]), float(tra[i, 0])) for i, s in enumerate(specs)}


def subpattern_subsets(grid, sizes=None):
    """[(m, indices)] of every m x m sub-grid of a grid of points (rows, columns from grid_of)."""
    rows, cols = int(grid[:, 0].max()) + 1, int(grid[:, 1].max()) + 1
    index = -np.ones((rows, cols), dtype=int)
    index[grid[:, 0], grid[:, 1]] = np.arange(len(grid))
    out = []
    for m in sizes or range(2, min(rows, cols) + 1):
        for i0 in range(rows - m + 1):
            for j0 in range(cols - m + 1):
                idx = index[i0 : i0 + m, j0 : j0 + m].ravel()
                if np.all(idx >= 0):
                    out.append((m, idx))
    return out


def window_subsets(model, radii, max_centres=MAX_CENTRES, seed=0):
    """[(r, indices)] of the points within r of each (sampled) point, kept with >= 4 points."""
    centres = np.arange(len(model))
    if max_centres is not None and len(centres) > max_centres:
        centres = np.sort(np.random.default_rng(seed).choice(centres, max_centres, replace=False))
    d = np.linalg.norm(model[:, None, :] - model[None, :, :], axis=2)
    out = []
    for r in radii:
        for c in centres:
            idx = np.flatnonzero(d[c] <= r)
            if len(idx) >= 4:
                out.append((float(r), idx))
    return out


def run_study(views, camera, *, kind, sizes=None, radii=None, max_centres=MAX_CENTRES, seed=0, progress=True):
    """The protocol on every view. Returns a JSON-ready result: per group (m or r) and method,
    the statistics in the simulations' layout (so their figures and claim tests apply), the
    per-image gold-standard comparison on all points (Table 11), and the per-subset errors."""
    from .methods import evaluate_samples
    from .metrics import summarize
    from .runner import paired_differences

    K, dist = camera
    K0 = pinhole(K)
    symmetric = kind == "template"
    specs = study_specs()
    labels = [s.label for s in specs]
    groups: dict = {}
    table11, images, rows = {lab: [] for lab in labels}, [], []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(views), desc=f"study {kind}", unit="image", file=sys.stderr, dynamic_ncols=True)
    for view in views:
        image = ideal_pixels(view.image, K, dist)
        ideal = View(view.source, view.model, image, view.grid, view.width)
        gold = gold_standard(ideal, K0, symmetric)
        if bar is not None:
            bar.update(1)
        if gold is None:
            images.append({"source": view.source, "n": len(view.model), "gold": None})
            continue
        r_gold, t_gold, all_points = gold
        for lab, e in all_points.items():
            table11[lab].append(e)
        if kind == "template":
            width = view.width or float(np.ptp(view.model[:, 0]))
            subsets = window_subsets(view.model, radii or [f * width for f in RADIUS_FRACTIONS], max_centres, seed)
        else:
            subsets = subpattern_subsets(view.grid, sizes) if view.grid is not None else []
        # A subset holding every point is the gold standard's own data (GEOMREF's error is 0 by
        # construction), not a test of anything.
        subsets = [(g, idx) for g, idx in subsets if len(idx) < len(view.model)]
        images.append(
            {
                "source": view.source,
                "n": len(view.model),
                "subsets": len(subsets),
                "gold_rvec_t": [_rvec(r_gold).tolist(), np.asarray(t_gold).tolist()],
            }
        )
        if not subsets:
            continue
        sub = _Subsets(
            [view.model[i] for _, i in subsets],
            [image[i] for _, i in subsets],
            [r_gold] * len(subsets),
            [t_gold] * len(subsets),
        )
        rot, tra, _, _ = evaluate_samples(specs, sub, K0, 1, np.arange(len(subsets)), symmetric=symmetric)
        for k, (g, idx) in enumerate(subsets):
            entry = groups.setdefault(g, {"rot": [], "tra": [], "n": []})
            entry["rot"].append(rot[:, k])
            entry["tra"].append(tra[:, k])
            entry["n"].append(len(idx))
            for i, lab in enumerate(labels):
                rows.append(
                    {
                        "source": view.source,
                        "group": g,
                        "n": len(idx),
                        "method": lab,
                        "rotation_deg": None if math.isnan(rot[i, k]) else float(rot[i, k]),
                        "translation_pct": None if math.isnan(tra[i, k]) else float(tra[i, k]),
                    }
                )
    if bar is not None:
        bar.close()
    per_value = []
    for g in sorted(groups):
        rot = np.array(groups[g]["rot"]).T
        tra = np.array(groups[g]["tra"]).T
        per_value.append(
            {
                "value": g,
                "n_mean": float(np.mean(groups[g]["n"])),
                "samples": int(rot.shape[1]),
                "stats": {
                    lab: {
                        "rot": summarize(rot[i]),
                        "trans": summarize(tra[i]),
                        "rot_below_10deg": float(np.mean(np.nan_to_num(rot[i], nan=np.inf) < 10.0)),
                    }
                    for i, lab in enumerate(labels)
                },
                "paired": paired_differences(specs, rot, tra),
            }
        )
    return {
        "kind": kind,
        "sweep": "m" if kind != "template" else "r",
        "values": [pv["value"] for pv in per_value],
        "methods": labels,
        "per_value": per_value,
        "all_points": {
            lab: {
                "rot": summarize(np.array([e[0] for e in v])) if v else summarize(np.array([np.nan])),
                "trans": summarize(np.array([e[1] for e in v])) if v else summarize(np.array([np.nan])),
            }
            for lab, v in table11.items()
        },
        "images": images,
        "rows": rows,
        "gold_cost": "symmetric transfer error" if symmetric else "ML reprojection error",
    }


def _rvec(R):
    import cv2

    return cv2.Rodrigues(np.asarray(R, float))[0].ravel()


# --- reports -----------------------------------------------------------------------------------


def write_study(out, result, *, title, setup, skipped=(), group_unit=""):
    """report.md / report.html, figures, results.json and rows.csv of one study into ``out``."""
    import csv

    from planarpose.apps.protocol import cumulative_plots

    from .claims.real import evaluate_real
    from .report.content import claims_section
    from .report.data import clean_json
    from .report.document import Doc
    from .report.document import fmt_number as f
    from .report.figures import VARIANT_NOTE, plot_rows

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    claims = evaluate_real(result)
    sweep_label = "sub-pattern size m (points per side)" if result["sweep"] == "m" else f"window radius r {group_unit}"
    labels = [m for m in result["methods"]]
    if result["per_value"]:
        plottable = {**result, "sweep": sweep_label, "name": title}
        plot_rows(
            [(plottable, labels, title)], out / "errors.png", f"{title}: error against the gold standard", VARIANT_NOTE
        )
        cumulative_plots(
            result["rows"],
            "group",
            out / "cumulative.png",
            group_label="m" if result["sweep"] == "m" else "r",
            title=f"{title}: cumulative error distributions",
        )
    (out / "results.json").write_text(
        json.dumps(clean_json({k: v for k, v in result.items() if k != "rows"} | {"claims": claims}))
    )
    with open(out / "rows.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["source", "group", "n", "method", "rotation_deg", "translation_pct"])
        w.writeheader()
        w.writerows(result["rows"])

    d = Doc()
    d.h(1, title)
    d.p(setup)
    d.p(
        f"Gold standard per image: GEOMREF on all its correspondences ({result['gold_cost']}), started from the "
        "best of the paper's compared methods. Every method then runs on every subset; errors are against the "
        f"gold standard (rotation in degrees, translation in % of the distance). {VARIANT_NOTE}."
    )
    if skipped:
        d.p("Images skipped: " + "; ".join(skipped) + ".")
    d.h(2, "Claims")
    claims_section(
        d,
        claims,
        "The paper's claims about this experiment, tested on these images with the thresholds of the simulation "
        "report (close = within 10 %, as good = at most 5 % worse, significantly = at least 1.5x).",
    )
    d.h(2, "All correspondences (Table 11)")
    d.p("Each method on all correspondences of an image against the gold standard, mean / median over the images.")
    d.table(
        ["Method", "R error (deg)", "t error (%)"],
        [
            [
                lab,
                f"{f(s['rot']['mean'], 4)} / {f(s['rot']['median'], 4)}",
                f"{f(s['trans']['mean'], 4)} / {f(s['trans']['median'], 4)}",
            ]
            for lab, s in result["all_points"].items()
        ],
    )
    if result["per_value"]:
        d.h(2, "Against the subset size (Figures 8, 10, 11)")
        d.img("errors.png", f"{title}: mean and median rotation and translation error against {sweep_label}")
        d.img("cumulative.png", f"{title}: cumulative distributions of the errors per {sweep_label}")
        from .report.content import table_per_value

        groups = ", ".join(f"{_g(pv['value'])}: {pv['n_mean']:.1f}" for pv in result["per_value"])
        d.p(
            f"Subsets per value: {', '.join(str(pv['samples']) for pv in result['per_value'])}; mean points n̄: {groups}."
        )
        for metric, name in (("rot", "Rotation error (deg)"), ("trans", "Translation error (%)")):
            d.p(f"{name}, mean / median ± std per {sweep_label}; best non-GEOMREF mean in **bold**.")
            table_per_value(d, {**result, "per_value": _rounded(result["per_value"])}, metric, labels, sweep_label)
    d.h(2, "Images")
    d.table(
        ["Image", "Correspondences", "Subsets", "Gold standard rvec", "Gold standard t"],
        [
            [
                im["source"],
                im["n"],
                im.get("subsets", 0),
                ", ".join(f"{x:.5f}" for x in im["gold_rvec_t"][0]) if im.get("gold_rvec_t") else "none",
                ", ".join(f"{x:.4g}" for x in im["gold_rvec_t"][1]) if im.get("gold_rvec_t") else "",
            ]
            for im in result["images"]
        ],
    )
    (out / "report.md").write_text(d.markdown())
    (out / "report.html").write_text(d.html(title))
    return claims


def _g(v):
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def _rounded(per_value):
    return [{**pv, "value": _g(pv["value"])} for pv in per_value]


# --- the command line --------------------------------------------------------------------------


def _camera(args):
    from planarpose.camera_io import load_camera

    K, dist = load_camera(args.camera)
    return np.asarray(K, float), np.asarray(dist if dist is not None else [], float)


def _parse_sizes(s):
    import planarpose

    if not s:
        return None
    try:
        sizes = [int(x) for x in s.split(",")]
    except ValueError:
        raise planarpose.PlanarPoseError(f"--sizes must be comma-separated integers, not {s!r}") from None
    if any(m < 2 for m in sizes):
        raise planarpose.PlanarPoseError("--sizes: every m must be at least 2")
    return sizes


def cmd_chessboard(args) -> int:
    import planarpose

    if not args.square > 0:
        raise planarpose.PlanarPoseError("--square must be positive")
    camera = _camera(args)
    views, skipped = chessboard_views(args.images, args.pattern, args.square)
    if not views:
        raise planarpose.PlanarPoseError("no chessboard found in any image")
    result = run_study(views, camera, kind="chessboard", sizes=_parse_sizes(args.sizes), progress=not args.no_progress)
    title = args.title or f"Chessboard study ({len(views)} images, {args.pattern})"
    setup = f"Section 5.2 protocol on {len(views)} image(s), pattern {args.pattern}, square {args.square}, camera {args.camera}."
    write_study(args.out, result, title=title, setup=setup, skipped=skipped)
    print(f"wrote {Path(args.out) / 'report.md'}", file=sys.stderr)
    return 0


def cmd_points(args) -> int:
    import planarpose

    camera = _camera(args)
    views = point_views(args.model, args.image_points)
    if views[0].grid is None:
        raise planarpose.PlanarPoseError(f"{args.model}: the model points do not form a grid (no sub-patterns)")
    result = run_study(views, camera, kind="points", sizes=_parse_sizes(args.sizes), progress=not args.no_progress)
    title = args.title or f"Sub-pattern study ({len(views)} views of {args.model})"
    setup = f"Section 5.2 protocol on given correspondences: model {args.model}, camera {args.camera}."
    write_study(args.out, result, title=title, setup=setup)
    print(f"wrote {Path(args.out) / 'report.md'}", file=sys.stderr)
    return 0


def _parse_charuco(s):
    import planarpose

    try:
        grid, square, marker, dict_name = s.split(":")
        cols, rows = (int(v) for v in grid.lower().split("x"))
        return cols, rows, float(square), float(marker), dict_name
    except ValueError:
        raise planarpose.PlanarPoseError(
            f"--rectify-charuco wants COLSxROWS:SQUARE:MARKER:DICTIONARY (e.g. 5x7:40:20:DICT_6X6_250), not {s!r}"
        ) from None


def cmd_template(args) -> int:
    import planarpose
    from planarpose.apps.media import load_image

    W, H = args.template_size
    if not (W > 0 and H > 0):
        raise planarpose.PlanarPoseError("--template-size must be positive")
    camera = _camera(args)
    template = load_image(args.template)
    note = f"template {args.template} of {W:g} x {H:g}"
    if args.rectify_charuco or args.rectify_quad:
        quad = None
        if args.rectify_quad:
            vals = [float(v) for v in args.rectify_quad.split(",")]
            if len(vals) != 8:
                raise planarpose.PlanarPoseError("--rectify-quad wants 8 numbers: x,y of TL, TR, BR, BL")
            quad = np.array(vals).reshape(4, 2)
        charuco = _parse_charuco(args.rectify_charuco) if args.rectify_charuco else None
        template = rectified_template(template, camera, (W, H), charuco=charuco, quad=quad)
        note += ", undistorted and rectified from that view"
    views, skipped = template_views(template, args.images, camera, (W, H), seed=args.seed)
    if not views:
        raise planarpose.PlanarPoseError("the template was not found in any image")
    radii = [f * W for f in (args.radius_fractions or RADIUS_FRACTIONS)]
    result = run_study(
        views,
        camera,
        kind="template",
        radii=radii,
        max_centres=args.max_centres,
        seed=args.seed,
        progress=not args.no_progress,
    )
    title = args.title or f"Template study ({len(views)} images)"
    setup = (
        f"Section 5.1 protocol: {note}; SIFT, Lowe's ratio 0.75, RANSAC inliers at 5 px; windows of radius "
        f"{', '.join(f'{r:.3g}' for r in radii)} around up to {args.max_centres} inliers per image; camera {args.camera}."
    )
    write_study(args.out, result, title=title, setup=setup, skipped=skipped, group_unit="(template units)")
    print(f"wrote {Path(args.out) / 'report.md'}", file=sys.stderr)
    return 0


def register(subparsers) -> argparse.ArgumentParser:
    """Adds the ``study`` subcommand (chessboard, points, template, paper)."""
    p = subparsers.add_parser(
        "study",
        help="the paper's section 5 on real images: every method against a per-image gold standard",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="study", metavar="KIND", required=True)

    def common(q):
        q.add_argument("--camera", required=True, help="camera calibration file (OpenCV YAML/XML, JSON, or inline)")
        q.add_argument("--out", type=Path, required=True, help="output folder (report.md, figures, results.json)")
        q.add_argument("--title", default=None, help="report title")
        q.add_argument("--no-progress", action="store_true", help="no progress bar")

    q = sub.add_parser("chessboard", help="section 5.2: every m x m sub-pattern of detected chessboards")
    q.add_argument("images", nargs="+", help="chessboard images")
    q.add_argument("--pattern", default="9x6", help="inner corners COLSxROWS (default: %(default)s)")
    q.add_argument("--square", type=float, default=25.0, help="square size (default: %(default)s)")
    q.add_argument("--sizes", default=None, help="sub-pattern sizes m, comma-separated (default: all)")
    common(q)
    q.set_defaults(func=cmd_chessboard)

    q = sub.add_parser("points", help="section 5.2 on given correspondences (a model file, image-point files)")
    q.add_argument("--model", required=True, help="model points: x y pairs, any number per line")
    q.add_argument("--image-points", nargs="+", required=True, help="image points per view, same order as the model")
    q.add_argument("--sizes", default=None, help="sub-pattern sizes m, comma-separated (default: all)")
    common(q)
    q.set_defaults(func=cmd_points)

    q = sub.add_parser("template", help="section 5.1: circular windows of SIFT matches to a planar template")
    q.add_argument("template", help="template image (fronto-parallel), or a view of the surface with --rectify-*")
    q.add_argument("images", nargs="+", help="images of the surface")
    q.add_argument("--template-size", type=float, nargs=2, required=True, metavar=("W", "H"), help="surface size")
    q.add_argument(
        "--rectify-charuco", default=None, help="rectify TEMPLATE from the ChArUco board COLSxROWS:SQUARE:MARKER:DICT"
    )
    q.add_argument(
        "--rectify-quad", default=None, help="rectify TEMPLATE from the surface's corners x,y of TL,TR,BR,BL"
    )
    q.add_argument("--radius-fractions", type=float, nargs="+", default=None, help="window radii / template width")
    q.add_argument(
        "--max-centres", type=int, default=MAX_CENTRES, help="window centres per image (default: %(default)s)"
    )
    q.add_argument("--seed", type=int, default=0, help="seed of the centre sample and RANSAC (default: %(default)s)")
    common(q)
    q.set_defaults(func=cmd_template)

    q = sub.add_parser(
        "paper", help="every section 5 protocol on the project's third-party data (docs/reproduction/real)"
    )
    q.add_argument("--data", type=Path, required=True, help="the data folder (with opencv_samples_chessboard/ ...)")
    q.add_argument("--out", type=Path, required=True, help="output folder")
    q.add_argument(
        "--max-centres", type=int, default=MAX_CENTRES, help="window centres per image (default: %(default)s)"
    )
    q.add_argument("--no-progress", action="store_true", help="no progress bar")
    q.set_defaults(func=cmd_paper)
    return p


def cmd_paper(args) -> int:
    from .real_paper import run_paper

    return run_paper(args.data, args.out, max_centres=args.max_centres, progress=not args.no_progress)
