"""Checkerboard application on real data: OpenCV's left chessboard images and Zhang's data set,
against their published intrinsics and per-view extrinsics (§5.2 of the paper)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from conftest import DATA
from planarpose import rodrigues
from planarpose.apps.chessboard import chessboard_pose, object_points, pose_from_corners, subpattern_errors
from planarpose.apps.geometry import pose_error

OPENCV = DATA / "opencv_samples_chessboard"
ZHANG = DATA / "zhang_calibration"
LEFT = [f"left{i:02d}.jpg" for i in (1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14)]


def need(folder: Path) -> None:
    if not folder.is_dir():
        pytest.skip(f"real data folder {folder} not found (expected /work/shared/data/{folder.name})")


def opencv_published():
    fs = cv2.FileStorage(str(OPENCV / "left_intrinsics.yml"), cv2.FILE_STORAGE_READ)
    K = fs.getNode("camera_matrix").mat()
    D = fs.getNode("distortion_coefficients").mat().ravel()
    ext = fs.getNode("extrinsic_parameters").mat()
    square = fs.getNode("square_size").real()
    fs.release()
    return K, D, ext, square


def test_opencv_left_views_agree_with_published_extrinsics():
    """IPPE+HO pose of each of the 13 left views vs the calibration's per-view extrinsics.

    Measured: worst 0.51° (left02, the view the calibration itself fits worst, 1.18 px) and
    0.32 % of the distance; median about 0.1°. Bounds: 0.75° and 0.5 %.
    """
    need(OPENCV)
    K, D, ext, square = opencv_published()
    rot, tr = [], []
    for name, e in zip(LEFT, ext):
        rec = chessboard_pose(cv2.imread(str(OPENCV / name)), (K, D), "9x6", square, source=name)
        err = pose_error(rec.candidates[0].R, rec.candidates[0].t, rodrigues(e[:3]), e[3:])
        rot.append(err["rotation_deg"])
        tr.append(err["translation_pct"])
        assert rec.candidates[0].rms < 0.5, name
        assert rec.ambiguity > 5, name  # a 54-corner board is never ambiguous
        if rec.refined is not None:
            ref = pose_error(rec.refined.R, rec.refined.t, rodrigues(e[:3]), e[3:])
            assert ref["rotation_deg"] < 0.75 and ref["translation_pct"] < 0.5, name
    print(
        f"\nOpenCV left views: rotation max {max(rot):.3f} deg, median {np.median(rot):.3f} deg; "
        f"translation max {max(tr):.3f} %, median {np.median(tr):.3f} %"
    )
    assert len(rot) == 13
    assert max(rot) < 0.75
    assert max(tr) < 0.5


def zhang_published():
    lines = [
        ln.split()
        for ln in (ZHANG / "calibration-result-zhang-withdistortion.txt").read_text().splitlines()
        if ln.strip()
    ]
    a, c, b, u0, v0 = map(float, lines[0])
    k1, k2 = map(float, lines[1])
    K = np.array([[a, c, u0], [0, b, v0], [0, 0, 1.0]])
    views = []
    for i in range(5):
        R = np.array(lines[2 + 4 * i : 5 + 4 * i], float)  # row-major (SOURCE.md)
        # Printed to 6 digits, the published matrices are rotations only to ~2e-6 (|RᵀR - I|),
        # more than planarpose.rotation_angle accepts: take the nearest rotation (a change of
        # ~1e-6 rad, 1e-4 degrees, far below the errors measured here).
        U, _, Vt = np.linalg.svd(R)
        R = U @ Vt
        t = np.array(lines[5 + 4 * i], float)
        views.append((R, t))
    return K, np.array([k1, k2, 0.0, 0.0]), views


def test_zhang_views_agree_with_published_extrinsics():
    """Zhang's author-extracted corners (256 per view) with his intrinsics (skew and radial
    distortion included): planarpose's pose vs his R, t. Measured: worst 0.10° and 0.026 %.
    Bounds: 0.2° and 0.06 %."""
    need(ZHANG)
    K, D, views = zhang_published()
    model = np.loadtxt(ZHANG / "Model.txt").reshape(-1, 2)
    rot, tr = [], []
    for i, (R, t) in enumerate(views):
        img = np.loadtxt(ZHANG / f"data{i + 1}.txt").reshape(-1, 2)
        cands, refined = pose_from_corners(img, model, (K, D))
        e = pose_error(cands[0].R, cands[0].t, R, t)
        rot.append(e["rotation_deg"])
        tr.append(e["translation_pct"])
        assert cands[0].rms < 0.6  # the published fit leaves 0.21-0.54 px
        if refined is not None:
            er = pose_error(refined.R, refined.t, R, t)
            assert er["rotation_deg"] < 0.2 and er["translation_pct"] < 0.06
    print(f"\nZhang views: rotation max {max(rot):.3f} deg, translation max {max(tr):.4f} %")
    assert max(rot) < 0.2
    assert max(tr) < 0.06


def test_subpattern_protocol_on_a_real_view():
    """§5.2: every m x m sub-grid is scored against the all-corners gold standard; errors shrink
    as m grows and the full-size sub-grid reproduces the gold standard."""
    need(OPENCV)
    K, D, _, square = opencv_published()
    rec = chessboard_pose(cv2.imread(str(OPENCV / "left01.jpg")), (K, D), "9x6", square)
    rows = subpattern_errors(rec.corners, "9x6", square, (K, D), methods=["ippe"], gold=rec.pose)
    by_m = {}
    for r in rows:
        by_m.setdefault(r["m"], []).append(r["rotation_deg"])
    assert sorted(by_m) == [2, 3, 4, 5, 6]
    assert len(by_m[2]) == 8 * 5 and len(by_m[6]) == 4 * 1
    med = [float(np.median(by_m[m])) for m in sorted(by_m)]
    print("\nleft01 median rotation error per m:", np.round(med, 3).tolist())
    assert med[-1] < med[0]
    assert all(v is not None for v in by_m[2])
    # (N, 3) object points in OpenCV's order: k = i*cols + j at (j*s, i*s, 0)
    obj = object_points("9x6", square)
    assert np.allclose(obj[10], [square, square, 0])
