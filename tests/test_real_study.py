"""`planarpose study` (python/planarpose/experiments/real.py): the section 5 protocols on real
images — subsets, the camera conversion, the gold standard, the reports — on synthetic views with
a known pose, and on the third-party data in ../shared/data where present."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2", reason="OpenCV is not installed (planarpose[cv])")

import planarpose  # noqa: E402
from planarpose.cli import main as cli_main  # noqa: E402
from planarpose.experiments import real  # noqa: E402
from planarpose.experiments.metrics import rotation_error_deg  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("PLANARPOSE_DATA", ROOT.parent / "shared" / "data"))
if not DATA.exists():
    DATA = Path("/work/shared/data")
K = np.array([[800.0, 0.3, 320.0], [0.0, 790.0, 240.0], [0.0, 0.0, 1.0]])
DIST = np.array([-0.2, 0.05, 0.001, -0.0005, 0.0])


def need(path: Path):
    if not path.exists():
        pytest.skip(f"third-party data not found: {path}")


def _project(model, R, t, k=K, dist=DIST):
    """Pixels of plane points through the camera, skew included (OpenCV's projectPoints
    ignores K[0, 1], so the distortion is applied with K = I and K after)."""
    x = np.c_[model, np.zeros(len(model))] @ R.T + t
    d, _ = cv2.projectPoints(x.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), np.eye(3), dist)
    d = d.reshape(-1, 2)
    return np.c_[d, np.ones(len(d))] @ k[:2].T


def _grid_view(rng, rows=6, cols=9, square=25.0, sigma=0.0, name="view"):
    j, i = np.meshgrid(np.arange(cols), np.arange(rows))
    model = np.c_[j.ravel() * square, i.ravel() * square]
    R = planarpose.rodrigues(np.array([0.6, 0.8, 0.0]) * rng.uniform(0.2, 0.6))
    t = np.array([-100.0 + rng.uniform(-20, 20), -60.0, rng.uniform(500, 700)])
    img = _project(model, R, t) + rng.normal(0, sigma, (len(model), 2))
    return real.View(name, model, img, real.grid_of(model)), R, t


def test_ideal_pixels_undo_skew_and_distortion():
    rng = np.random.default_rng(1)
    model = rng.uniform(-150, 150, (200, 2))
    R = planarpose.rodrigues(np.array([0.0, 0.4, 0.0]))
    t = np.array([20.0, -10.0, 600.0])
    x = np.c_[model, np.zeros(200)] @ R.T + t
    k0 = real.pinhole(K)
    expected = x[:, :2] / x[:, 2:] * np.diag(k0)[:2] + k0[:2, 2]
    got = real.ideal_pixels(_project(model, R, t), K, DIST)
    assert np.abs(got - expected).max() < 1e-6
    assert np.allclose(real.ideal_pixels(expected, k0, None), expected, atol=1e-9)


def test_grids_and_subsets():
    j, i = np.meshgrid(np.arange(9), np.arange(6))
    model = np.c_[j.ravel() * 25.0, i.ravel() * 25.0]
    grid = real.grid_of(model)
    assert grid is not None and grid.max(axis=0).tolist() == [5, 8]
    subsets = real.subpattern_subsets(grid)
    # every m x m sub-grid, m = 2 ... 6: 8*5 + 7*4 + 6*3 + 5*2 + 4*1
    assert len(subsets) == 100 and {m for m, _ in subsets} == {2, 3, 4, 5, 6}
    for m, idx in subsets:
        assert len(idx) == m * m and len(set(grid[idx, 0])) == m and len(set(grid[idx, 1])) == m
    # Zhang's layout: squares' corners, two spacings.
    xs = np.sort(np.r_[np.arange(8) * 0.888889, np.arange(8) * 0.888889 + 0.5])
    zx, zy = np.meshgrid(xs, xs)
    zgrid = real.grid_of(np.c_[zx.ravel(), zy.ravel()])
    assert zgrid is not None and zgrid.max() == 15
    assert real.grid_of(np.random.default_rng(0).uniform(0, 1, (20, 2))) is None
    windows = real.window_subsets(model, [30.0, 60.0], max_centres=None)
    assert all(len(idx) >= 4 for _, idx in windows)
    small = {tuple(np.sort(idx)) for r, idx in windows if r == 30.0}
    assert all(np.linalg.norm(model[list(s)] - model[list(s)].mean(0), axis=1).max() <= 60.0 for s in small)


def test_the_study_recovers_a_known_pose_and_scores_every_method():
    """Noise-free synthetic views: the gold standard is the true pose, every exact method is
    exact on every sub-pattern, and the result has the simulations' layout."""
    rng = np.random.default_rng(2)
    views, truths = [], []
    for k in range(2):
        v, R, t = _grid_view(rng, name=f"v{k}")
        views.append(v)
        truths.append((R, t))
    result = real.run_study(views, (K, DIST), kind="points", sizes=[2, 4, 6], progress=False)
    assert result["values"] == [2, 4, 6] and result["sweep"] == "m"
    for im, (R, t) in zip(result["images"], truths):
        rv, tv = im["gold_rvec_t"]
        assert rotation_error_deg(cv2.Rodrigues(np.array(rv))[0], R) < 1e-6
        assert np.linalg.norm(np.array(tv) - t) < 1e-6 * np.linalg.norm(t)
    for pv in result["per_value"]:
        assert pv["samples"] == 2 * (10 - pv["value"]) * (7 - pv["value"])
        for lab in ("IPPE+HO", "EPnP+GN", "RPnP", "HDZh+DLT", "RPP-SP converged", "GEOMREF"):
            assert pv["stats"][lab]["rot"]["mean"] < 1e-5, (pv["value"], lab)


def test_the_study_on_noisy_views_writes_its_report(tmp_path):
    rng = np.random.default_rng(3)
    views = [_grid_view(rng, sigma=0.5, name=f"v{k}")[0] for k in range(3)]
    result = real.run_study(views, (K, DIST), kind="points", progress=False)
    claims = real.write_study(tmp_path, result, title="Synthetic grid", setup="three noisy views")
    assert [c["id"] for c in claims] == ["R1", "R2"]
    assert all("variant" in c for c in claims)
    for name in ("report.md", "report.html", "errors.png", "cumulative.png", "results.json", "rows.csv"):
        assert (tmp_path / name).stat().st_size > 100
    md = (tmp_path / "report.md").read_text()
    assert "## All correspondences (Table 11)" in md and "| R1 |" in md
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["gold_cost"] == "ML reprojection error" and len(doc["claims"]) == 2
    # GEOMREF on all points is the gold standard: zero error there; IPPE+HO close to it.
    assert doc["all_points"]["GEOMREF"]["rot"]["mean"] < 1e-9
    assert doc["all_points"]["IPPE+HO"]["rot"]["mean"] < 0.5


def test_study_cli_errors_are_one_line(tmp_path, capsys):
    assert (
        cli_main(
            [
                "study",
                "points",
                "--model",
                str(tmp_path / "none.txt"),
                "--image-points",
                "x",
                "--camera",
                "800,800,320,240",
                "--out",
                str(tmp_path),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "none.txt" in err[0]
    (tmp_path / "m.txt").write_text("0 0 1 0\n0 1 1 1\n")
    (tmp_path / "i.txt").write_text("1 2 3 4\n")
    assert (
        cli_main(
            [
                "study",
                "points",
                "--model",
                str(tmp_path / "m.txt"),
                "--image-points",
                str(tmp_path / "i.txt"),
                "--camera",
                "800,800,320,240",
                "--out",
                str(tmp_path),
            ]
        )
        == 2
    )
    assert "2 points" in capsys.readouterr().err


# --- third-party data --------------------------------------------------------------------------


def test_study_chessboard_on_opencv_samples(tmp_path):
    d = DATA / "opencv_samples_chessboard"
    need(d / "left01.jpg")
    args = [
        "study",
        "chessboard",
        str(d / "left01.jpg"),
        str(d / "left02.jpg"),
        "--camera",
        str(d / "left_intrinsics.yml"),
    ]
    args += ["--pattern", "9x6", "--square", "25", "--out", str(tmp_path), "--no-progress"]
    assert cli_main(args) == 0
    doc = json.loads((tmp_path / "results.json").read_text())
    assert [im["n"] for im in doc["images"]] == [54, 54] and doc["values"] == [2, 3, 4, 5, 6]
    # Published extrinsics of left01 (left_intrinsics.yml, row 1): the gold standard agrees.
    rv, tv = doc["images"][0]["gold_rvec_t"]
    published = cv2.Rodrigues(np.array([0.16866673, 0.27567195, 0.01346367]))[0]
    assert rotation_error_deg(cv2.Rodrigues(np.array(rv))[0], published) < 0.5
    assert np.linalg.norm(np.array(tv) / 1000 - [-0.0752179, -0.1089594, 0.3997021]) < 0.005
    assert (tmp_path / "report.html").exists()


def test_rectified_charuco_template_puts_the_board_where_the_template_frame_says(tmp_path):
    d = DATA / "opencv_contrib_aruco"
    need(d / "img_00.jpg")
    from planarpose.apps.media import load_image
    from planarpose.experiments.real_paper import _load_camera

    cam = _load_camera(d / "tutorial_camera_charuco.yml")
    size, scale = (200.0, 280.0), 2.5
    template = real.rectified_template(
        load_image(d / "img_00.jpg"), cam, size, charuco=(5, 7, 40.0, 20.0, "DICT_6X6_250"), px_per_unit=scale
    )
    assert template.shape[:2] == (700, 500)
    board = cv2.aruco.CharucoBoard((5, 7), 40.0, 20.0, cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_6X6_250))
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(template)
    assert ids is not None and len(ids) >= 20
    plane = np.asarray(board.getChessboardCorners(), float)[np.ravel(ids), :2]
    # Template pixel (x, y) shows the plane point ((x + 1/2) / scale, (y + 1/2) / scale).
    expected = plane * scale - 0.5
    assert np.abs(np.asarray(corners).reshape(-1, 2) - expected).max() < 1.5


def test_template_views_are_ransac_inliers_fitting_one_pose():
    """The template study's correspondences are the robust estimator's inliers: every method's
    best pose on them reprojects sub-pixel, and the ChArUco view's pose agrees with the board's
    own detection. (Taking the ratio-test matches themselves, outliers included, put every
    method tens of degrees from the gold standard.)"""
    d = DATA / "opencv_contrib_aruco"
    need(d / "img_01.jpg")
    import planarpose
    from planarpose.apps.media import load_image
    from planarpose.experiments.real_paper import _load_camera

    cam = _load_camera(d / "tutorial_camera_charuco.yml")
    size, spec = (200.0, 280.0), (5, 7, 40.0, 20.0, "DICT_6X6_250")
    template = real.rectified_template(load_image(d / "img_00.jpg"), cam, size, charuco=spec, px_per_unit=2.5)
    views, skipped = real.template_views(template, [d / "img_01.jpg"], cam, size)
    assert not skipped and len(views) == 1 and len(views[0].model) >= 100
    view = views[0]
    K, dist = cam
    sol = planarpose.solve(np.c_[view.model, np.zeros(len(view.model))], view.image, K, dist, refine=True)
    assert sol.best.rms < 1.5  # pixels, against the 5 px RANSAC threshold
    board = cv2.aruco.CharucoBoard((5, 7), 40.0, 20.0, cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_6X6_250))
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(load_image(d / "img_01.jpg"))
    plane = np.asarray(board.getChessboardCorners(), float)[np.ravel(ids)]
    ref = planarpose.solve(plane, np.asarray(corners, float).reshape(-1, 2), K, dist, refine=True)
    assert rotation_error_deg(sol.best.R, ref.best.R) < 1.0
