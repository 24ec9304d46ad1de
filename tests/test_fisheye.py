"""The fisheye (Kannala-Brandt, cv2.fisheye) camera from Python: the Camera type against
cv2.fisheye, exact poses through fisheye projections in every solve function, and the CLI on a
fisheye calibration file."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import planarpose
from conftest import facing_pose, rot_err
from planarpose import PlanarPoseError

cv2 = pytest.importorskip("cv2")

CAMERAS = Path(__file__).parent / "data" / "cameras"
K_FISH = np.array([[331.5, 0.4, 511.75], [0.0, 332.25, 383.5], [0.0, 0.0, 1.0]])
D_FISH = np.array([0.011, -0.0032, 0.0004, -0.00005])


def fisheye_pixels(obj, R, t):
    """cv2.fisheye's projection (its skew alpha is K[0, 1] / fx in our K)."""
    rvec = cv2.Rodrigues(R)[0]
    alpha = K_FISH[0, 1] / K_FISH[0, 0]
    K0 = K_FISH.copy()
    K0[0, 1] = 0.0
    px, _ = cv2.fisheye.projectPoints(obj.reshape(-1, 1, 3), rvec, t.reshape(3, 1), K0, D_FISH, alpha=alpha)
    return px.reshape(-1, 2)


def test_camera_fisheye_matches_cv2_fisheye(rng):
    cam = planarpose.Camera(K_FISH, D_FISH, model="fisheye")
    assert cam.model == "fisheye" and np.array_equal(cam.dist, D_FISH)
    pts = np.column_stack([rng.uniform(-1.5, 1.5, (200, 2)), rng.uniform(0.5, 3.0, 200)])
    ours = cam.project(pts)
    theirs = fisheye_pixels(pts, np.eye(3), np.zeros(3))
    assert np.abs(ours - theirs).max() < 1e-9
    # Pixels -> undistorted normalised coordinates, as cv2.fisheye.undistortPoints (no skew there).
    K0 = K_FISH.copy()
    K0[0, 1] = 0.0
    cam0 = planarpose.Camera(K0, D_FISH, model="fisheye")
    px = cam0.project(pts)
    theirs = cv2.fisheye.undistortPoints(px.reshape(-1, 1, 2), K0, D_FISH).reshape(-1, 2)
    ours = cam0.normalize(px)
    assert np.abs(ours - pts[:, :2] / pts[:, 2:]).max() < 1e-12
    assert np.abs(ours - theirs).max() < 1e-6  # cv2 iterates to its own default tolerance


def test_fisheye_camera_is_validated_picklable_and_refuses_to_unpack():
    cam = planarpose.Camera(K_FISH, D_FISH, model="fisheye")
    assert pickle.loads(pickle.dumps(cam)) == cam
    assert cam != planarpose.Camera(K_FISH, D_FISH[:4] * 0, model="fisheye")
    with pytest.raises(PlanarPoseError, match="does not unpack"):
        K, dist = cam
    with pytest.raises(PlanarPoseError, match="4 coefficients"):
        planarpose.Camera(K_FISH, [0.1, 0.2, 0.0, 0.0, 0.1], model="fisheye")
    with pytest.raises(PlanarPoseError, match="unknown camera model"):
        planarpose.Camera(K_FISH, D_FISH, model="omnidir")
    K, dist = planarpose.Camera(K_FISH, [0.1, 0.01, 0.0, 0.0])  # the OpenCV model unpacks
    assert np.array_equal(K, K_FISH) and dist.tolist() == [0.1, 0.01, 0.0, 0.0]


def test_every_solve_function_is_exact_through_fisheye_projections(rng):
    cam = planarpose.Camera(K_FISH, D_FISH, model="fisheye")
    worst = 0.0
    for _ in range(200):
        R, t = facing_pose(rng, depth=(0.4, 2.0), max_tilt_deg=60, fov=0.9)
        obj = np.column_stack([rng.uniform(-0.3, 0.3, (8, 2)), np.zeros(8)])
        img = fisheye_pixels(obj, R, t)
        for sol in (planarpose.solve(obj, img, cam), planarpose.solve(obj, img, cam, refine=True)):
            worst = max(worst, rot_err(sol.best.R, R))
            assert np.linalg.norm(sol.best.t - t) < 1e-9 * np.linalg.norm(t)
            assert sol.best.rms < 1e-8
        best = planarpose.estimate("ippe", obj, img, cam)[0]
        assert rot_err(best.R, R) < 1e-9
        square = planarpose.square_object_points(0.1)
        sq = planarpose.solve_square(fisheye_pixels(square, R, t), 0.1, cam)
        assert rot_err(sq.best.R, R) < 1e-9
    assert worst < 1e-9
    batch = planarpose.solve_square_batch(np.stack([fisheye_pixels(square, R, t)] * 3), 0.1, cam)
    assert batch.ok.all() and rot_err(batch.R[0, 0], R) < 1e-9


def test_cli_solves_with_a_fisheye_calibration_file(tmp_path, rng):
    cam = planarpose.load_camera(CAMERAS / "opencv_fisheye.yml")
    assert cam.model == "fisheye"
    R, t = facing_pose(rng, depth=(0.5, 1.0), max_tilt_deg=50, fov=0.8)
    square = planarpose.square_object_points(0.1)
    img = cam.project_points(square, R, t)
    corners = tmp_path / "corners.csv"
    np.savetxt(corners, img, delimiter=",")
    out = subprocess.run(
        [sys.executable, "-m", "planarpose.cli", "solve", "--camera", str(CAMERAS / "opencv_fisheye.yml")]
        + ["--image", str(corners), "--square", "0.1", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    best = json.loads(out.stdout)["candidates"][0]
    assert rot_err(np.array(best["R"]), R) < 1e-9
    assert np.allclose(best["t"], t, rtol=0, atol=1e-9 * np.linalg.norm(t))
