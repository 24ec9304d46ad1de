"""The Python API of the core: exactness, result objects, batches, errors, OpenCV interop."""

from __future__ import annotations

import collections.abc

import numpy as np
import pytest

import planarpose
from conftest import K, facing_pose, project_px, rodrigues, rot_err
from planarpose import PlanarPoseError


def SQUARE(s):
    return np.array([[-s / 2, s / 2, 0], [s / 2, s / 2, 0], [s / 2, -s / 2, 0], [-s / 2, -s / 2, 0]])


def true_among(sol, R, t, tol):
    """Index of the candidate equal to (R, t) to ``tol`` relative, or None."""
    for i, c in enumerate(sol):
        if rot_err(c.R, R) < tol and np.linalg.norm(c.t - t) / np.linalg.norm(t) < tol:
            return i
    return None


@pytest.mark.parametrize("n", [4, 5, 10, 100])
@pytest.mark.parametrize("homography", ["ho", "dlt"])
def test_noise_free_pose_is_recovered_exactly(rng, n, homography):
    for _ in range(300):
        R, t = facing_pose(rng)
        obj = np.hstack([rng.uniform(-1, 1, (n, 2)), np.zeros((n, 1))])
        sol = planarpose.solve(obj, project_px(obj, R, t), K, homography=homography)
        i = true_among(sol, R, t, 1e-9)
        assert i is not None
        if sol[1 - i].rms > sol[i].rms:
            assert i == 0, "the best candidate must be the true one when the other fits worse"
        for c in sol:
            assert np.isfinite(c.R).all() and np.isfinite(c.t).all() and np.isfinite(c.rms)


def test_result_objects(rng):
    R, t = facing_pose(rng)
    obj = SQUARE(0.1)
    sol = planarpose.solve_square(project_px(obj, R, t), 0.1, K)
    assert isinstance(sol, collections.abc.Sequence) and len(sol) == 2
    assert sol.best.rms == sol[0].rms <= sol[1].rms == sol[-1].rms
    best, alternative = sol  # an __iter__ of its own (type checkers see it), best first
    assert "__iter__" in vars(planarpose.Solution) and (best.rms, alternative.rms) == (sol[0].rms, sol[1].rms)
    assert sol.ambiguity >= 1
    c = sol.best
    assert c.R.shape == (3, 3) and c.t.shape == (3,) and c.rvec.shape == (3,)
    assert np.allclose(rodrigues(c.rvec), c.R, atol=1e-12)
    assert np.allclose(c.T[:3, :3], c.R) and np.allclose(c.T[:3, 3], c.t)
    assert isinstance(c.in_front, bool) and c.in_front
    d = sol.to_dict()
    assert set(d) == {"candidates", "ambiguity", "plane_deviation"} and len(d["candidates"]) == 2
    assert d["plane_deviation"] == sol.plane_deviation == 0.0
    assert set(d["candidates"][0]) == {"R", "t", "rvec", "rms", "in_front"}
    with pytest.raises(IndexError):
        sol[2]
    assert "Candidate(" in repr(c) and "Solution(" in repr(sol)


def test_rms_is_in_pixels_and_follows_the_definition(rng):
    R, t = facing_pose(rng)
    obj = np.hstack([rng.uniform(-1, 1, (30, 2)), np.zeros((30, 1))])
    px = project_px(obj, R, t) + rng.normal(0, 2.0, (30, 2))
    sol = planarpose.solve(obj, px, K)
    for c in sol:
        expected = np.sqrt(np.mean(np.sum((project_px(obj, c.R, c.t) - px) ** 2, axis=1)))
        assert c.rms == pytest.approx(expected, rel=1e-12)


def test_rvec_is_correct_at_180_degrees():
    # A pose rotated by exactly pi about an in-plane axis: the camera sees the back... so use
    # an axis tilted out of the plane, keeping the target in front.
    axis = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    R = rodrigues(axis * np.pi) @ rodrigues([0, 0, 0])  # z -> -z: plane seen from its back
    t = np.array([0.1, -0.2, 6.0])
    obj = SQUARE(1.0)
    sol = planarpose.solve_square(project_px(obj, R, t), 1.0, K)
    c = sol[true_among(sol, R, t, 1e-9)]
    assert np.linalg.norm(c.rvec) == pytest.approx(np.pi, abs=1e-9)
    assert np.allclose(rodrigues(c.rvec), R, atol=1e-9)


def test_fronto_parallel_marker_centred_on_the_axis_is_exact():
    # v = 0 (the centroid on the optical axis) is a normal input for Algorithm 1.
    obj = SQUARE(0.05)
    R, t = np.eye(3), np.array([0.0, 0.0, 0.5])
    sol = planarpose.solve_square(project_px(obj, R, t), 0.05, K)
    for c in sol:
        # Exactly fronto-parallel the rank-1 completion of Eq. 24 keeps half the digits.
        assert rot_err(c.R, R) < 1e-7 and np.allclose(c.t, t, rtol=1e-9)
        assert np.isfinite(c.rvec).all()


def test_planes_at_z_equal_c_with_either_winding_are_not_reflected(rng):
    # OpenCV reflects these poses; planarpose uses a proper rotation for any plane.
    for flip in (False, True):
        for _ in range(100):
            R, t = facing_pose(rng)
            obj = np.hstack([rng.uniform(-1, 1, (8, 2)), np.full((8, 1), 0.7)])
            if flip:
                obj = obj[::-1].copy()
            sol = planarpose.solve(obj, project_px(obj, R, t), K)
            assert true_among(sol, R, t, 1e-9) is not None
            for c in sol:
                assert np.linalg.det(c.R) == pytest.approx(1.0, abs=1e-12)


def test_units_do_not_change_the_result(rng):
    R, t = facing_pose(rng)
    obj = np.hstack([rng.uniform(-1, 1, (12, 2)), np.zeros((12, 1))])
    px = project_px(obj, R, t) + rng.normal(0, 1.0, (12, 2))
    base = planarpose.solve(obj, px, K)
    for scale in (1e-3, 1e3, 1e6):  # km, mm, and beyond
        sol = planarpose.solve(obj * scale, px, K)
        for a, b in zip(base, sol):
            assert rot_err(a.R, b.R) < 1e-9
            assert np.allclose(a.t * scale, b.t, rtol=1e-9)
            assert a.rms == pytest.approx(b.rms, rel=1e-9)


def test_distortion_recovers_the_pose_as_exactly_as_without(rng):
    cv2 = pytest.importorskip("cv2", reason="OpenCV projects the ground truth independently of planarpose")
    dist = np.array([-0.28, 0.07, 0.001, -0.0005, 0.01])
    for _ in range(100):
        R, t = facing_pose(rng)
        obj = np.hstack([rng.uniform(-1, 1, (10, 2)), np.zeros((10, 1))])
        px = cv2.projectPoints(obj, cv2.Rodrigues(R)[0], t, K, dist)[0]
        sol = planarpose.solve(obj, px, K, dist)
        assert true_among(sol, R, t, 1e-9) is not None
        assert sol.best.rms < 1e-9


def test_normalized_and_pixel_paths_agree(rng):
    R, t = facing_pose(rng)
    obj = np.hstack([rng.uniform(-1, 1, (9, 2)), np.zeros((9, 1))])
    px = project_px(obj, R, t) + rng.normal(0, 0.5, (9, 2))
    q = (px - K[:2, 2]) / [K[0, 0], K[1, 1]]
    a, b = planarpose.solve(obj, px, K), planarpose.solve_normalized(obj, q)
    for ca, cb in zip(a, b):
        assert rot_err(ca.R, cb.R) < 1e-12 and np.allclose(ca.t, cb.t, rtol=1e-12)
        assert ca.rms == pytest.approx(cb.rms * 800, rel=1e-9)


def test_batches_match_single_calls_and_isolate_bad_items(rng):
    M, n = 600, 8  # above the parallel threshold
    objs = np.zeros((M, n, 3))
    imgs = np.zeros((M, n, 2))
    for i in range(M):
        R, t = facing_pose(rng)
        objs[i, :, :2] = rng.uniform(-1, 1, (n, 2))
        imgs[i] = project_px(objs[i], R, t) + rng.normal(0, 0.5, (n, 2))
    imgs[7, 3] = np.nan
    objs[11, :, :2] = 0.0  # coincident
    b = planarpose.solve_batch(objs, imgs, K)
    assert b.R.shape == (M, 2, 3, 3) and b.t.shape == (M, 2, 3) and b.rvec.shape == (M, 2, 3)
    assert b.rms.shape == (M, 2) and b.in_front.shape == (M, 2) and b.ok.shape == (M,)
    assert not b.ok[7] and not b.ok[11] and b.ok.sum() == M - 2
    assert np.isnan(b.R[7]).all() and "non-finite" in b.reasons[7]
    assert "coincident" in b.reasons[11] and b.reasons[0] is None
    for i in (0, 1, 300, M - 1):
        s = planarpose.solve(objs[i], imgs[i], K)
        assert np.allclose(b.R[i, 0], s.best.R) and np.allclose(b.t[i, 1], s[1].t)
        assert b.solution(i).best.rms == pytest.approx(s.best.rms)
        assert isinstance(b.solution(i), planarpose.Solution) and b.solution(i).ambiguity == pytest.approx(s.ambiguity)
    with pytest.raises(PlanarPoseError, match="non-finite"):
        b.solution(7)
    shared = planarpose.solve_batch(objs[0], imgs[:3], K)
    assert shared.ok.all() and np.allclose(shared.R[0], b.R[0])


def test_square_batch(rng):
    M = 1000
    corners = np.zeros((M, 4, 2))
    for i in range(M):
        R, t = facing_pose(rng)
        corners[i] = project_px(SQUARE(0.2), R, t)
    corners[5] = corners[5][[0, 0, 0, 0]]
    b = planarpose.solve_square_batch(corners, 0.2, K)
    assert b.ok.sum() == M - 1 and not b.ok[5]
    s = planarpose.solve_square(corners[9], 0.2, K)
    assert np.allclose(b.R[9, 0], s.best.R) and b.ambiguity[9] == pytest.approx(s.ambiguity)


def test_solve_pnp_generic_is_shaped_like_opencv(rng):
    R, t = facing_pose(rng)
    obj = np.hstack([rng.uniform(-1, 1, (10, 2)), np.zeros((10, 1))])
    px = project_px(obj, R, t)
    n, rvecs, tvecs, errs = planarpose.solve_pnp_generic(obj.reshape(-1, 1, 3), px.reshape(-1, 1, 2), K, None)
    assert n == 2 and len(rvecs) == 2 and rvecs[0].shape == (3, 1) and tvecs[1].shape == (3, 1)
    assert errs.shape == (2, 1) and errs[0, 0] <= errs[1, 0]
    n, rvecs, tvecs, errs = planarpose.solve_pnp_generic(
        SQUARE(0.3), project_px(SQUARE(0.3), R, t), K, np.zeros(5), flags=planarpose.SOLVEPNP_IPPE_SQUARE
    )
    assert np.allclose(rodrigues(rvecs[0].ravel()), R, atol=1e-9)
    with pytest.raises(PlanarPoseError, match="SOLVEPNP_IPPE_SQUARE needs objectPoints"):
        planarpose.solve_pnp_generic(
            SQUARE(0.3)[[1, 0, 2, 3]], project_px(SQUARE(0.3), R, t), K, None, flags=planarpose.SOLVEPNP_IPPE_SQUARE
        )


def test_ippe_and_homography_functions(rng):
    gamma, R1, R2 = planarpose.ippe(np.zeros(2), np.array([[0.5, 0.1], [0.0, 0.4]]))
    assert gamma > 0
    for Rm in (R1, R2):
        assert np.allclose(Rm.T @ Rm, np.eye(3), atol=1e-12) and np.linalg.det(Rm) == pytest.approx(1, abs=1e-12)
    u = rng.uniform(-1, 1, (20, 2))
    H = np.array([[1.1, 0.2, 0.3], [-0.1, 0.9, 0.2], [0.05, -0.02, 1.0]])
    q = np.c_[u, np.ones(20)] @ H.T
    q = q[:, :2] / q[:, 2:]
    for method in ("ho", "dlt"):
        Hh = planarpose.homography(u, q, method=method)
        assert Hh[2, 2] == 1.0 and np.allclose(Hh, H, atol=1e-10)
    with pytest.raises(PlanarPoseError, match="unknown homography"):
        planarpose.homography(u, q, method="nope")


def test_methods_and_estimate(rng):
    names = [m["name"] for m in planarpose.methods()]
    assert "ippe" in names
    info = next(m for m in planarpose.methods() if m["name"] == "ippe")
    assert info["min_points"] == 4 and info["max_solutions"] == 2 and info["exact"]
    R, t = facing_pose(rng)
    obj = np.hstack([rng.uniform(-1, 1, (10, 2)), np.zeros((10, 1))])
    cands = planarpose.estimate("ippe", obj, project_px(obj, R, t), K)
    assert rot_err(cands[0].R, R) < 1e-9 and cands[0].rms <= cands[1].rms
    with pytest.raises(PlanarPoseError, match="unknown method"):
        planarpose.estimate("nope", obj, project_px(obj, R, t), K)
    with pytest.raises(PlanarPoseError, match="unknown option"):
        planarpose.estimate("ippe", obj, project_px(obj, R, t), K, colour="red")


GOOD_OBJ = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.3, 0]], dtype=float)


def _good_img():
    return project_px(GOOD_OBJ, rodrigues([0.1, 0.2, 0.0]), np.array([0.0, 0.0, 5.0]))


@pytest.mark.parametrize(
    "obj, img, Kmat, dist, match",
    [
        (GOOD_OBJ[:3], _good_img()[:3], K, None, "at least 4"),
        (GOOD_OBJ, _good_img()[:4], K, None, "has 5 points but image_points has 4"),
        (
            np.where(np.eye(5, 3, dtype=bool), np.nan, GOOD_OBJ),
            _good_img(),
            K,
            None,
            "object_points contains a non-finite",
        ),
        (GOOD_OBJ, np.vstack([_good_img()[:4], [np.inf, 0]]), K, None, "image_points contains a non-finite"),
        (np.c_[np.arange(5.0), np.arange(5.0), np.zeros(5)], _good_img(), K, None, "collinear"),
        (np.zeros((5, 3)), _good_img(), K, None, "coincident"),
        (np.c_[GOOD_OBJ[:, :2], [0, 0, 0, 0, 0.2]], _good_img(), K, None, "not coplanar"),
        (GOOD_OBJ, np.tile([[100.0, 100.0]], (5, 1)), K, None, "degenerate homography"),
        (GOOD_OBJ, _good_img(), np.diag([800.0, 0.0, 1.0]), None, "camera_matrix is invalid"),
        (
            GOOD_OBJ,
            _good_img(),
            np.array([[800, 0, 320], [0, 800, 240], [0, 0, np.nan]]),
            None,
            "camera_matrix contains a non-finite",
        ),
        (GOOD_OBJ, _good_img(), K, np.zeros(3), "4, 5, 8, 12 or 14"),
        (GOOD_OBJ, _good_img(), K, np.array([0.1, np.nan, 0, 0]), "dist_coeffs contains a non-finite"),
        (GOOD_OBJ[:, :1], _good_img(), K, None, r"shape \(N, 3\) or \(N, 2\)"),
        (GOOD_OBJ, _good_img().T, K, None, r"image_points must have shape \(N, 2\)"),
        (GOOD_OBJ, _good_img(), np.eye(4), None, r"camera_matrix must have shape \(3, 3\)"),
        (np.array([["a", "b", "c"]] * 5), _good_img(), K, None, "object_points must be a numeric array"),
    ],
)
def test_bad_input_raises_planarpose_error_naming_it(obj, img, Kmat, dist, match):
    with pytest.raises(PlanarPoseError, match=match):
        planarpose.solve(obj, img, Kmat, dist)


def test_planarpose_error_is_a_value_error():
    assert issubclass(PlanarPoseError, ValueError)


@pytest.mark.parametrize("side", [0.0, -1.0, np.nan, np.inf])
def test_bad_side_length(side):
    with pytest.raises(PlanarPoseError, match="side_length"):
        planarpose.solve_square(project_px(SQUARE(1.0), np.eye(3), np.array([0, 0, 5.0])), side, K)


def test_unknown_keyword_arguments_are_errors():
    with pytest.raises(TypeError):
        planarpose.solve(GOOD_OBJ, _good_img(), K, homograph="ho")


def test_non_contiguous_and_integer_and_list_inputs_work():
    img = _good_img()
    base = planarpose.solve(GOOD_OBJ, img, K)
    obj_nc = np.asfortranarray(GOOD_OBJ)
    img_nc = np.hstack([img, img])[:, :2]
    assert not img_nc.flags.c_contiguous
    s = planarpose.solve(obj_nc, img_nc, K.astype(np.float32))
    assert np.allclose(s.best.R, base.best.R, atol=1e-6)
    s = planarpose.solve((GOOD_OBJ * 10).astype(int).tolist(), img.tolist(), K.tolist())
    assert s.best.in_front


def test_2d_object_points_equal_3d_on_z0(rng):
    R, t = facing_pose(rng)
    obj = np.hstack([rng.uniform(-1, 1, (7, 2)), np.zeros((7, 1))])
    px = project_px(obj, R, t) + rng.normal(0, 1, (7, 2))
    a, b = planarpose.solve(obj, px, K), planarpose.solve(obj[:, :2], px, K)
    for ca, cb in zip(a, b):
        assert np.array_equal(ca.R, cb.R) and np.array_equal(ca.t, cb.t)


def test_refine_never_worsens_the_fit_and_keeps_both_candidates(rng):
    for _ in range(100):
        R, t = facing_pose(rng)
        obj = np.hstack([rng.uniform(-1, 1, (8, 2)), np.zeros((8, 1))])
        px = project_px(obj, R, t) + rng.normal(0, 1.5, (8, 2))
        plain, refined = planarpose.solve(obj, px, K), planarpose.solve(obj, px, K, refine=True)
        assert len(refined) == 2 and refined[0].rms <= refined[1].rms
        assert refined.best.rms <= plain.best.rms * (1 + 1e-12)
        corners = project_px(SQUARE(0.3), R, t) + rng.normal(0, 1.0, (4, 2))
        ps, rs = planarpose.solve_square(corners, 0.3, K), planarpose.solve_square(corners, 0.3, K, refine=True)
        assert rs.best.rms <= ps.best.rms * (1 + 1e-12)


def test_affine_fit_is_the_least_squares_affine_map(rng):
    u = rng.uniform(-1, 1, (30, 2))
    A_true = np.array([[1.3, -0.4, 0.2], [0.7, 0.9, -0.5]])
    q = u @ A_true[:, :2].T + A_true[:, 2] + rng.normal(0, 0.01, (30, 2))
    A, sse = planarpose.affine_fit(u, q)
    design = np.c_[u, np.ones(30)]
    sol, res, *_ = np.linalg.lstsq(design, q, rcond=None)
    assert A.shape == (2, 3) and np.allclose(A, sol.T, atol=1e-12)
    assert sse == pytest.approx(float(res.sum()), rel=1e-10)
    with pytest.raises(planarpose.PlanarPoseError, match="at least 3"):
        planarpose.affine_fit(u[:2], q[:2])
    with pytest.raises(planarpose.PlanarPoseError, match="image_points"):
        planarpose.affine_fit(u, np.r_[q[:-1], [[np.nan, 0.0]]])


def test_homography_transfer_error_is_the_sum_of_squared_transfer_residuals(rng):
    u = rng.uniform(-1, 1, (20, 2))
    H = np.array([[1.1, 0.2, 0.3], [-0.1, 0.9, 0.2], [0.05, -0.02, 1.0]])
    p = np.c_[u, np.ones(20)] @ H.T
    q = p[:, :2] / p[:, 2:] + rng.normal(0, 0.01, (20, 2))
    expected = float(np.sum((p[:, :2] / p[:, 2:] - q) ** 2))
    assert planarpose.homography_transfer_error(H, u, q) == pytest.approx(expected, rel=1e-12)
    # The ML estimator ("mlgn") minimises this cost: its homography does no worse than the truth.
    assert planarpose.homography_transfer_error(planarpose.homography(u, q, method="mlgn"), u, q) <= expected
    # A point mapped to infinity: an infinite cost, not NaN.
    u_inf = u.copy()
    u_inf[0] = [0.5, 0.25]
    H_inf = H.copy()
    H_inf[2] = [2.0, 0.0, -1.0]  # w = 2 * 0.5 - 1 = 0 exactly at the first point
    assert planarpose.homography_transfer_error(H_inf, u_inf, q) == np.inf
    with pytest.raises(planarpose.PlanarPoseError, match="image_points"):
        planarpose.homography_transfer_error(H, u, q[:-1])
