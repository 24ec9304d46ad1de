"""planarpose.solve_ransac from Python: accuracy against the maximum-likelihood pose of the true
inliers, the inlier mask, determinism, PROSAC, OpenCV layouts and cameras, the typed error
without consensus, covariances over the inliers, and Zhang's published corners with injected
outliers (issue 10, part 1)."""

from __future__ import annotations

import numpy as np
import pytest

import planarpose
from conftest import DATA, K, facing_pose
from planarpose import NoConsensusError, PlanarPoseError

ZHANG = DATA / "zhang_calibration"
DIST = np.array([-0.25, 0.08, 1e-3, -5e-4, 0.0])


def outlier_scene(rng, n=200, ratio=0.5, noise=1.0, camera=None):
    """(model (n, 2), image (n, 2), R, t, outlier mask): a 1 x 1 plane 2-4 units away, 1 px noise,
    a fraction of the image points replaced by points uniform over the 640 x 480 image."""
    camera = camera or planarpose.Camera(K)
    R, t = facing_pose(rng, depth=(2.0, 4.0), max_tilt_deg=50.0, fov=0.1)
    model = rng.uniform(-0.5, 0.5, (n, 2))
    image = camera.project_points(model, R, t) + rng.normal(0, noise, (n, 2))
    out = np.zeros(n, bool)
    out[rng.choice(n, round(ratio * n), replace=False)] = True
    image[out] = rng.uniform([0, 0], [640, 480], (out.sum(), 2))
    return model, image, R, t, out


def rot_deg(Ra, Rb):
    return np.degrees(planarpose.rotation_angle(Ra, Rb))


def test_the_pose_among_outliers_is_as_accurate_as_ml_on_the_true_inliers(rng):
    """20 scenes, n = 200, 50 % outliers, 1 px noise: the median rotation error is within 20 %
    of the oracle's (maximum likelihood on the true inliers), the inlier mask finds the true
    inliers within the threshold and almost no outlier."""
    ours, oracle = [], []
    for _ in range(20):
        model, image, R, _, out = outlier_scene(rng)
        rs = planarpose.solve_ransac(model, image, K)
        ml = planarpose.solve(model[~out], image[~out], K, refine=True)
        ours.append(rot_deg(rs.best.R, R))
        oracle.append(rot_deg(ml.best.R, R))
        inl = rs.inliers
        assert inl.shape == (200,) and inl.dtype == bool and inl.sum() == rs.num_inliers
        assert rs.inlier_ratio == rs.num_inliers / 200
        # Within 2 px of the truth a 1 px 2D Gaussian lies 1 - e^-2 = 86 % of the time.
        assert (inl & ~out).sum() >= 0.75 * (~out).sum()
        assert (inl & out).sum() <= 2
        assert 1 <= rs.iterations <= 10000
    print(f"\nmedian rotation error: solve_ransac {np.median(ours):.4f} deg, oracle {np.median(oracle):.4f} deg")
    assert np.median(ours) <= 1.2 * np.median(oracle)


def test_results_repeat_for_a_seed_and_the_seed_matters_little(rng):
    model, image, _, _, _ = outlier_scene(rng, ratio=0.6)
    a = planarpose.solve_ransac(model, image, K, seed=7)
    b = planarpose.solve_ransac(model, image, K, seed=7)
    c = planarpose.solve_ransac(model, image, K, seed=8)
    assert np.array_equal(a.best.R, b.best.R) and np.array_equal(a.inliers, b.inliers)
    assert a.iterations == b.iterations
    assert rot_deg(a.best.R, c.best.R) < 0.1 and abs(a.num_inliers - c.num_inliers) <= 3


def test_a_solution_interface_with_the_consensus():
    rng = np.random.default_rng(3)
    model, image, _, _, _ = outlier_scene(rng)
    rs = planarpose.solve_ransac(model, image, K)
    assert len(rs) == 2 and [c.rms for c in rs] == [rs[0].rms, rs[1].rms] and rs[-1].rms == rs[1].rms
    assert "__iter__" in vars(planarpose.RobustSolution)  # iterable for type checkers too
    assert isinstance(rs.solution, planarpose.Solution)
    assert np.array_equal(rs.solution.best.R, rs.best.R) and rs.ambiguity == rs.solution.ambiguity >= 1
    assert rs.best.rms <= rs[1].rms and rs.best.covariance is None
    d = rs.to_dict()
    assert set(d) == {"candidates", "ambiguity", "plane_deviation", "num_inliers", "inlier_ratio", "iterations"}
    assert d["plane_deviation"] == rs.solution.plane_deviation
    assert d["num_inliers"] == rs.num_inliers and "covariance" not in d["candidates"][0]
    with pytest.raises(ValueError):
        rs.inliers[0] = not rs.inliers[0]  # read-only
    with pytest.raises(IndexError):
        rs[2]
    assert "RobustSolution(num_inliers=" in repr(rs)


def test_opencv_layouts_a_camera_and_distortion_give_the_same_pose():
    rng = np.random.default_rng(4)
    camera = planarpose.Camera(K, DIST)
    model, image, R, _, _ = outlier_scene(rng, ratio=0.3, camera=camera)
    a = planarpose.solve_ransac(model, image, camera)
    obj3 = np.c_[model, np.zeros(len(model))].reshape(-1, 1, 3).astype(np.float32)
    b = planarpose.solve_ransac(obj3, image.reshape(-1, 1, 2), K, DIST)
    assert rot_deg(a.best.R, R) < 0.5
    # float32 model points move the points by ~1e-8: the same consensus, nearly the same pose.
    assert np.array_equal(a.inliers, b.inliers) and rot_deg(a.best.R, b.best.R) < 1e-4
    # Without the distortion model the true inliers near the border no longer fit.
    c = planarpose.solve_ransac(model, image, K)
    assert c.num_inliers < a.num_inliers


def test_quality_orders_the_samples_prosac():
    """80 % outliers, a quality that ranks the true inliers first: with a cap of 50 draws PROSAC
    finds the pose where uniform sampling (an all-inlier sample every 625 draws on average)
    finds no consensus. The stopping rule stays RANSAC's, so the gain is in what a tight cap
    still finds."""
    rng = np.random.default_rng(5)
    for _ in range(3):
        model, image, R, _, out = outlier_scene(rng, ratio=0.8)
        quality = np.where(out, 0.0, 1.0) + rng.uniform(0, 0.5, len(out))
        ranked = planarpose.solve_ransac(model, image, K, seed=1, quality=quality, max_iterations=50)
        assert rot_deg(ranked.best.R, R) < 1.0 and ranked.iterations <= 50
        assert not (ranked.inliers & out).any()
        with pytest.raises(NoConsensusError):
            planarpose.solve_ransac(model, image, K, seed=1, max_iterations=50)
        full = planarpose.solve_ransac(model, image, K, seed=1)
        assert rot_deg(full.best.R, R) < 1.0


def test_no_consensus_is_a_typed_error():
    rng = np.random.default_rng(6)
    model = rng.uniform(-0.5, 0.5, (100, 2))
    image = rng.uniform([0, 0], [640, 480], (100, 2))
    with pytest.raises(NoConsensusError, match=r"no consensus: the best model has .* inliers, at least 20"):
        planarpose.solve_ransac(model, image, K, min_inliers=20)
    assert issubclass(NoConsensusError, PlanarPoseError) and issubclass(NoConsensusError, ValueError)
    with pytest.raises(PlanarPoseError, match="at least 4"):
        planarpose.solve_ransac(model[:3], image[:3], K)
    # Four correspondences cannot reach the default min_inliers = 5: said up front, not "no consensus".
    with pytest.raises(PlanarPoseError, match="min_inliers = 5 exceeds the 4 correspondences") as info:
        planarpose.solve_ransac(model[:4], image[:4], K)
    assert not isinstance(info.value, NoConsensusError)
    with pytest.raises(PlanarPoseError, match="sigma_px is used only with covariance=True"):
        planarpose.solve_ransac(model, image, K, sigma_px=1.0)


def test_covariance_over_the_inliers_is_the_solve_covariance_of_the_inliers():
    """Without refinement the final model is IPPE + HO on the inliers: its candidates and
    covariances are those of ``solve`` on the inlier correspondences."""
    rng = np.random.default_rng(7)
    model, image, _, _, _ = outlier_scene(rng, ratio=0.4)
    rs = planarpose.solve_ransac(model, image, K, refine=False, covariance=True)
    keep = rs.inliers
    s = planarpose.solve(model[keep], image[keep], K, covariance=True)
    for k in range(2):
        assert np.allclose(rs[k].R, s[k].R, atol=1e-12) and np.allclose(rs[k].t, s[k].t, atol=1e-12)
        assert np.allclose(rs[k].covariance, s[k].covariance, rtol=1e-9, atol=0)
    # A given sigma scales the covariance by (sigma / sigma_hat)^2 exactly.
    given = planarpose.solve_ransac(model, image, K, refine=False, covariance=True, sigma_px=2.0)
    ratio = given.best.covariance / rs.best.covariance
    assert np.allclose(ratio, ratio[0, 0], rtol=1e-9)


def zhang():
    if not (ZHANG / "Model.txt").exists():
        pytest.skip(f"Zhang's calibration data not found under {DATA} (set PLANARPOSE_DATA)")
    lines = [ln.split() for ln in (ZHANG / "calibration-result-zhang-withdistortion.txt").read_text().splitlines()]
    lines = [ln for ln in lines if ln]
    a, c, b, u0, v0 = map(float, lines[0])
    camera = planarpose.Camera([[a, c, u0], [0, b, v0], [0, 0, 1.0]], [*map(float, lines[1]), 0.0, 0.0])
    model = np.loadtxt(ZHANG / "Model.txt").reshape(-1, 2)
    views = []
    for i in range(5):
        R = np.array(lines[2 + 4 * i : 5 + 4 * i], float)
        u, _, vt = np.linalg.svd(R)  # the published rotations have 6 digits: orthonormalise
        views.append((u @ vt, np.array(lines[5 + 4 * i], float), np.loadtxt(ZHANG / f"data{i + 1}.txt").reshape(-1, 2)))
    return camera, model, views


def test_zhang_corners_with_injected_outliers():
    """Zhang's 256 published corners per view with 10, 30 and 50 % replaced by points anywhere in
    the image (at least 5 px from the corner): every outlier rejected, at least 97 % of the true
    corners kept, the pose within 0.15 deg of Zhang's published one (the issue found plain
    ``solve`` 0.71 deg off at 10 %). Measured: worst 0.07 deg."""
    camera, model, views = zhang()
    rng = np.random.default_rng(10)
    worst = 0.0
    for R, t, clean in views:
        for ratio in (0.1, 0.3, 0.5):
            image = clean.copy()
            out = np.zeros(256, bool)
            out[rng.choice(256, int(ratio * 256), replace=False)] = True
            for i in np.flatnonzero(out):
                while np.hypot(*(image[i] - clean[i])) <= 5.0:
                    image[i] = rng.uniform([0, 0], [640, 480])
            rs = planarpose.solve_ransac(model, image, camera)
            e = rot_deg(rs.best.R, R)
            worst = max(worst, e)
            assert not (rs.inliers & out).any()
            assert (rs.inliers & ~out).sum() >= 0.97 * (~out).sum()
            assert e < 0.15 and np.linalg.norm(rs.best.t - t) < 6e-4 * np.linalg.norm(t)
    print(f"\nZhang views with outliers: worst rotation error {worst:.4f} deg")
