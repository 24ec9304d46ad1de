"""The bound types and helpers: Camera, BatchSolution, the rotation helpers, refine_pose, p3p,
square_object_points, and OpenCV's array layouts accepted by every function. The geometry is
checked against OpenCV's own (cv2.Rodrigues, cv2.projectPoints, cv2.undistortPoints)."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

import planarpose
from conftest import K, facing_pose, project_px
from planarpose import Camera, PlanarPoseError

cv2 = pytest.importorskip("cv2", reason="OpenCV (opencv-python-headless) is the reference here")

DISTS = {
    0: None,
    5: np.array([-0.28, 0.07, 0.001, -0.0005, 0.01]),
    8: np.array([-0.28, 0.07, 0.001, -0.0005, 0.01, 0.002, -0.001, 0.0005]),
    14: np.array([-0.28, 0.07, 1e-3, -5e-4, 0.01, 0.002, -0.001, 0.0005, 1e-3, -1e-4, 2e-3, 1e-4, 0.01, -0.02]),
}


def SQUARE(s):
    return planarpose.square_object_points(s)


def plane_points(rng, n):
    return np.hstack([rng.uniform(-1, 1, (n, 2)), np.zeros((n, 1))])


# ---- geometry helpers against OpenCV ------------------------------------------------------


def test_rodrigues_and_rotation_to_rvec_match_opencv_single_and_batched(rng):
    rvecs = rng.normal(0, 1.5, (200, 3))
    rvecs[:5] = [[0, 0, 0], [1e-9, 0, 0], [np.pi, 0, 0], [0, np.pi / np.sqrt(2), np.pi / np.sqrt(2)], [0, 0, -3.1]]
    Rs = planarpose.rodrigues(rvecs)
    assert Rs.shape == (200, 3, 3)
    for w, R in zip(rvecs, Rs):
        assert np.allclose(R, cv2.Rodrigues(w)[0], atol=1e-12)
        assert np.array_equal(planarpose.rodrigues(w), R)
        assert planarpose.rodrigues(w.reshape(3, 1)).shape == (3, 3)
    back = planarpose.rotation_to_rvec(Rs)
    assert back.shape == (200, 3)
    assert np.allclose(planarpose.rodrigues(back), Rs, atol=1e-12)
    assert np.all(np.linalg.norm(back, axis=1) <= np.pi + 1e-12)
    assert planarpose.rotation_to_rvec(Rs[3]).shape == (3,)
    # OpenCV's (M, 1, 3) rvecs, as estimatePoseSingleMarkers returned them.
    assert np.array_equal(planarpose.rodrigues(rvecs.reshape(-1, 1, 3)), Rs)


def test_rotation_angle_single_batched_and_broadcast(rng):
    a = planarpose.rodrigues(rng.normal(0, 1, (50, 3)))
    b = planarpose.rodrigues(rng.normal(0, 1, (50, 3)))
    angles = planarpose.rotation_angle(a, b)
    assert angles.shape == (50,)
    for i in range(50):
        rel = cv2.Rodrigues(a[i].T @ b[i])[0]
        assert angles[i] == pytest.approx(np.linalg.norm(rel), abs=1e-12)
        assert planarpose.rotation_angle(a[i], b[i]) == angles[i]
    assert np.array_equal(planarpose.rotation_angle(a, b[0]), [planarpose.rotation_angle(x, b[0]) for x in a])
    # Accurate near 0, where acos of the trace loses half the digits.
    assert planarpose.rotation_angle(np.eye(3), planarpose.rodrigues([1e-10, 0, 0])) == pytest.approx(1e-10, rel=1e-6)
    assert isinstance(planarpose.rotation_angle(a[0], a[0]), float)


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.eye(3) * 2, "not a rotation"),
        (np.diag([1.0, 1.0, -1.0]), "not a rotation"),
        (np.full((3, 3), np.nan), "non-finite"),
        (np.eye(4), "shape"),
    ],
)
def test_rotation_helpers_refuse_what_is_not_a_rotation(bad, match):
    with pytest.raises(PlanarPoseError, match=match):
        planarpose.rotation_to_rvec(bad)
    with pytest.raises(PlanarPoseError, match=match):
        planarpose.rotation_angle(np.eye(3), bad)
    with pytest.raises(PlanarPoseError, match="Ra and Rb"):
        planarpose.rotation_angle(np.stack([np.eye(3)] * 2), np.stack([np.eye(3)] * 3))


def test_square_object_points_are_opencvs_ippe_square_order():
    h = 0.025
    assert np.array_equal(planarpose.square_object_points(0.05), [[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]])
    for bad in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(PlanarPoseError, match="side_length"):
            planarpose.square_object_points(bad)


# ---- Camera -------------------------------------------------------------------------------


@pytest.mark.parametrize("ncoef", sorted(DISTS))
def test_camera_projection_matches_opencv(rng, ncoef):
    dist = DISTS[ncoef]
    cam = Camera(K, dist)
    for _ in range(20):
        R, t = facing_pose(rng)
        obj = plane_points(rng, 30)
        ours = cam.project_points(obj, R, t)
        theirs = cv2.projectPoints(obj, cv2.Rodrigues(R)[0], t, K, dist)[0].reshape(-1, 2)
        assert np.allclose(ours, theirs, rtol=0, atol=1e-9 * np.abs(theirs).max())
        via_rvec = cam.project_points(obj, planarpose.rotation_to_rvec(R), t)
        assert np.allclose(via_rvec, ours, rtol=0, atol=1e-10 * np.abs(ours).max())
        assert np.allclose(cam.project(obj @ R.T + t), ours, rtol=0, atol=1e-10 * np.abs(ours).max())


@pytest.mark.parametrize("ncoef", sorted(DISTS))
def test_camera_normalize_distort_undistort_round_trip(rng, ncoef):
    cam = Camera(K, DISTS[ncoef])
    q = rng.uniform(-0.4, 0.4, (100, 2))
    d = cam.distort(q)
    assert np.allclose(cam.undistort(d), q, atol=1e-13)
    px = d @ K[:2, :2].T + K[:2, 2]
    assert np.allclose(cam.normalize(px), q, atol=1e-12)
    theirs = cv2.undistortPoints(px.reshape(-1, 1, 2), K, DISTS[ncoef]).reshape(-1, 2)
    # OpenCV iterates a fixed number of times: it agrees to its own convergence.
    assert np.allclose(cam.normalize(px), theirs, atol=1e-5)


def test_camera_getters_equality_hash_repr_and_pickle():
    dist = DISTS[5]
    cam = Camera(K, dist, image_size=(640, 480))
    assert np.array_equal(cam.K, K) and np.array_equal(cam.dist, dist)
    assert cam.model == "opencv" and cam.image_size == (640, 480)
    assert Camera(K).dist.shape == (0,) and Camera(K).image_size is None
    for proto in range(2, pickle.HIGHEST_PROTOCOL + 1):
        back = pickle.loads(pickle.dumps(cam, protocol=proto))
        assert back == cam and hash(back) == hash(cam) and back.image_size == (640, 480)
    assert copy.deepcopy(cam) == cam
    assert cam != Camera(K, dist) and cam != Camera(K) and cam != "camera"
    assert Camera(K, [0.1, 0, 0, 0]) == Camera(K, [0.1, 0, 0, 0, 0])  # the same model
    assert len({cam, Camera(K, dist, image_size=(640, 480))}) == 1
    r = repr(cam)
    assert r.startswith("Camera(K=[[800.0, 0.0, 320.0]") and "image_size=(640, 480)" in r and "'opencv'" in r


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(K=np.eye(4)), r"K must have shape \(3, 3\)"),
        (dict(K=np.diag([800.0, 0.0, 1.0])), "camera_matrix is invalid"),
        (dict(K=K, dist=np.zeros(3)), "4, 5, 8, 12 or 14"),
        (dict(K=K, dist=[0.1, np.nan, 0, 0]), "non-finite"),
        (dict(K=K, model="omnidir"), 'unknown camera model "omnidir"'),  # fisheye is a model since main 029df80
        (dict(K=K, model=3), "model must be a string"),
        (dict(K=K, image_size=(640,)), "image_size"),
        (dict(K=K, image_size=(0, 480)), "image_size"),
        (dict(K=K, image_size=(640.5, 480)), "image_size width"),
        (dict(K=None), "K must be a numeric array"),
    ],
)
def test_camera_is_validated_once_with_clear_errors(kwargs, match):
    with pytest.raises(PlanarPoseError, match=match):
        Camera(**kwargs)


def test_camera_refuses_points_it_cannot_project():
    cam = Camera(K)
    with pytest.raises(PlanarPoseError, match="camera plane"):
        cam.project([[0.1, 0.2, 0.0]])
    with pytest.raises(PlanarPoseError, match="non-finite"):
        cam.project([[0.1, np.nan, 1.0]])
    with pytest.raises(PlanarPoseError, match="non-finite"):
        cam.normalize([[np.inf, 0.0]])


def test_a_camera_is_accepted_wherever_k_and_dist_are(rng):
    """Every public function gives bit-identical results with Camera(K, dist) and (K, dist)."""
    dist = DISTS[5]
    cam = Camera(K, dist)
    R, t = facing_pose(rng, depth=(0.5, 2.0))
    obj = plane_points(rng, 12) * 0.2
    img = cam.project_points(obj, R, t)
    corners = cam.project_points(SQUARE(0.1), R, t)

    def same(a, b):
        assert all(np.array_equal(x.R, y.R) and x.rms == y.rms for x, y in zip(a, b))

    same(planarpose.solve(obj, img, cam), planarpose.solve(obj, img, K, dist))
    same(planarpose.solve(obj, img, cam, refine=True), planarpose.solve(obj, img, K, dist, refine=True))
    same(planarpose.solve_square(corners, 0.1, cam), planarpose.solve_square(corners, 0.1, K, dist))
    same(planarpose.estimate("epnp", obj, img, cam), planarpose.estimate("epnp", obj, img, K, dist))
    b1, b2 = planarpose.solve_batch(obj, img[None], cam), planarpose.solve_batch(obj, img[None], K, dist)
    assert np.array_equal(b1.R, b2.R)
    b1, b2 = (
        planarpose.solve_square_batch(corners[None], 0.1, cam),
        planarpose.solve_square_batch(corners[None], 0.1, K, dist),
    )
    assert np.array_equal(b1.R, b2.R)
    c1, _ = planarpose.refine_pose(obj, img, cam, R, t)
    c2, _ = planarpose.refine_pose(obj, img, K, R, t, dist_coeffs=dist)
    assert np.array_equal(c1.R, c2.R)
    assert planarpose.solve_pnp(obj, img, cam)[1].tolist() == planarpose.solve_pnp(obj, img, K, dist)[1].tolist()
    with pytest.raises(PlanarPoseError, match=r"dist_coeffs must be None when camera_matrix is a planarpose\.Camera"):
        planarpose.solve(obj, img, cam, dist)
    with pytest.raises(PlanarPoseError, match="dist_coeffs must be None"):
        planarpose.solve_square(corners, 0.1, cam, dist)


# ---- refine_pose and p3p ------------------------------------------------------------------


def test_refine_pose_reaches_the_refined_solution_from_a_perturbed_start(rng):
    for _ in range(30):
        R, t = facing_pose(rng)
        obj = plane_points(rng, 15)
        px = project_px(obj, R, t) + rng.normal(0, 1.0, (15, 2))
        target = planarpose.solve(obj, px, K, refine=True).best
        start = planarpose.rodrigues(planarpose.rotation_to_rvec(target.R) + rng.normal(0, 0.02, 3))
        c, report = planarpose.refine_pose(obj, px, K, start, target.t * 1.01)
        assert planarpose.rotation_angle(c.R, target.R) < 1e-6
        assert c.rms == pytest.approx(target.rms, rel=1e-9)
        assert report["final_cost"] <= report["initial_cost"] and report["converged"]
        assert report["cost_units"] == "px^2"
        assert report["final_cost"] == pytest.approx(15 * c.rms**2, rel=1e-9)
        # The symmetric cost also refines, from the same start, and never rises.
        cs, rs = planarpose.refine_pose(obj, px, K, start, target.t * 1.01, cost="symmetric", max_iterations=50)
        assert rs["final_cost"] <= rs["initial_cost"] and cs.in_front
    q = (px - K[:2, 2]) / 800.0
    c, report = planarpose.refine_pose(obj, q, None, target.R, target.t)
    assert report["cost_units"] == "normalized^2" and c.rms == pytest.approx(target.rms / 800, rel=1e-6)
    with pytest.raises(PlanarPoseError, match="unknown cost"):
        planarpose.refine_pose(obj, px, K, R, t, cost="huber")


def test_p3p_is_public_and_scores_its_roots(rng):
    R, t = planarpose.rodrigues([0.3, -0.2, 0.1]), np.array([0.1, -0.2, 6.0])
    obj = rng.uniform(-1, 1, (3, 3))
    x = obj @ R.T + t
    cands = planarpose.p3p(obj, x[:, :2] / x[:, 2:])
    assert 1 <= len(cands) <= 4
    assert min(planarpose.rotation_angle(c.R, R) for c in cands) < 1e-8
    for c in cands:
        assert np.isfinite(c.rms) and c.rms < 1e-9 and c.in_front
    assert planarpose.p3p(np.zeros((3, 3)), x[:, :2] / x[:, 2:]) == []
    with pytest.raises(PlanarPoseError, match="exactly 3"):
        planarpose.p3p(rng.uniform(size=(4, 3)), rng.uniform(size=(4, 2)))


# ---- BatchSolution ------------------------------------------------------------------------


def test_batch_solution_is_a_rust_type_with_read_only_arrays(rng):
    M = 40
    corners = np.stack([project_px(SQUARE(0.2), *facing_pose(rng)) for _ in range(M)])
    corners[3] = np.nan
    b = planarpose.solve_square_batch(corners, 0.2, K)
    assert type(b).__module__ == "planarpose" and len(b) == M
    assert b.R.shape == (M, 2, 3, 3) and b.ambiguity.shape == (M,) and b.ok.dtype == bool
    assert b.R is b.R  # built once, not per access
    with pytest.raises(ValueError, match="read-only"):
        b.R[0, 0, 0, 0] = 1.0
    assert b.reasons[0] is None and "non-finite" in b.reasons[3] and len(b.reasons) == M
    assert np.isnan(b.ambiguity[3]) and not b.in_front[3].any()
    for i in (0, 7, -1):
        s = planarpose.solve_square(corners[i], 0.2, K)
        bs = b.solution(i)
        assert isinstance(bs, planarpose.Solution)
        assert np.array_equal(bs.best.R, s.best.R) and bs.ambiguity == s.ambiguity == b.ambiguity[i]
        assert np.array_equal(b.rvec[i, 1], s[1].rvec)
    with pytest.raises(PlanarPoseError, match="non-finite"):
        b.solution(3)
    with pytest.raises(IndexError):
        b.solution(M)
    assert repr(b) == f"BatchSolution(M={M}, failed=1)"


# ---- OpenCV layouts -----------------------------------------------------------------------


def test_opencv_layouts_lists_and_float32_are_accepted_everywhere(rng):
    R, t = facing_pose(rng)
    obj = plane_points(rng, 8)
    img = project_px(obj, R, t)
    base = planarpose.solve(obj, img, K)
    for o, i in [
        (obj.reshape(-1, 1, 3), img.reshape(-1, 1, 2)),
        (obj[None], img[None]),
        (obj.tolist(), tuple(map(tuple, img))),
        (obj.astype(np.float32), img.astype(np.float32)),
        (np.asfortranarray(obj), img[:, ::-1][:, ::-1]),
    ]:
        s = planarpose.solve(o, i, K)
        tol = 1e-4 if np.asarray(o).dtype == np.float32 else 1e-12
        assert planarpose.rotation_angle(s.best.R, base.best.R) < tol
    corners = project_px(SQUARE(0.1), R, t)
    marker = corners.reshape(1, 4, 2).astype(np.float32)  # one detectMarkers entry
    s = planarpose.solve_square(marker, 0.1, K)
    assert planarpose.rotation_angle(s.best.R, planarpose.solve_square(corners, 0.1, K).best.R) < 1e-4
    detected = (marker, marker + 1, marker - 1)  # detectMarkers' tuple of (1, 4, 2)
    b = planarpose.solve_square_batch(detected, 0.1, K)
    assert len(b) == 3 and b.ok.all()
    assert len(planarpose.solve_square_batch((), 0.1, K)) == 0
    assert len(planarpose.solve_square_batch(np.zeros((0, 4, 2)), 0.1, K)) == 0
    imgs = [img.reshape(-1, 1, 2), img.reshape(-1, 1, 2)]
    assert planarpose.solve_batch(obj.reshape(-1, 1, 3), imgs, K).ok.all()
    with pytest.raises(PlanarPoseError, match=r"corners must have shape \(M, 4, 2\)"):
        planarpose.solve_square_batch(np.zeros((3, 5, 2)), 0.1, K)
