"""The method family through the Python API: exactness, OpenCV agreement for EPnP and P3P,
every homography estimator, and the same typed errors for every method."""

from __future__ import annotations

import numpy as np
import pytest

import planarpose
from conftest import K, facing_pose, project_px, rodrigues, rot_err
from planarpose import PlanarPoseError

METHODS = {m["name"]: m for m in planarpose.methods()}
EXACT = [name for name, m in METHODS.items() if m["exact"]]
EXPECTED = {
    "ippe",
    "hd_zhang",
    "hd_sturm",
    "ippe_paraperspective",
    "ippe_weak_perspective",
    "ippe_optimal_u0",
    "epnp",
    "rpnp",
    "rpp_sp",
    "p3p_random",
    "p3p_regular",
    "rpnp_virtual",
    "geomref",
}


def test_every_method_of_the_paper_is_listed_with_its_facts():
    assert set(METHODS) >= EXPECTED
    for m in METHODS.values():
        assert m["min_points"] >= 3 and m["max_solutions"] >= 1 and m["citation"]
    assert not METHODS["ippe_paraperspective"]["exact"] and not METHODS["ippe_weak_perspective"]["exact"]


def scene(rng, n, corners=False, w=2.0):
    R, t = facing_pose(rng, max_tilt_deg=70)
    u = rng.uniform(-w / 2, w / 2, (n, 2))
    if corners:
        u[:4] = [[w / 2, w / 2], [w / 2, -w / 2], [-w / 2, -w / 2], [-w / 2, w / 2]]
    obj = np.hstack([u, np.zeros((n, 1))])
    return obj, R, t


@pytest.mark.parametrize("method", EXACT)
def test_exact_methods_recover_the_pose_from_noise_free_data(rng, method):
    misses = 0
    for i in range(60):
        n = (4, 6, 10, 50)[i % 4]
        obj, R, t = scene(rng, n, corners=i % 2 == 0)
        cands = planarpose.estimate(method, obj, project_px(obj, R, t), K, seed=i)
        best = min(max(rot_err(c.R, R), np.linalg.norm(c.t - t) / np.linalg.norm(t)) for c in cands)
        misses += best > 1e-8
        assert all(cands[k].rms <= cands[k + 1].rms for k in range(len(cands) - 1))
    assert misses == 0


def test_affine_ippe_variants_are_exact_only_for_affine_images_and_improve_with_distance(rng):
    errs = {"ippe_paraperspective": [], "ippe_weak_perspective": []}
    for depth in (5.0, 50.0, 500.0):
        for _ in range(30):
            obj, R, _ = scene(rng, 10)
            t = np.array([0.0, 0.0, depth])
            for m in errs:
                c = planarpose.estimate(m, obj, project_px(obj, R, t), K)
                errs[m].append(min(rot_err(x.R, R) for x in c))
    for m, e in errs.items():
        e = np.array(e).reshape(3, 30).mean(axis=1)
        assert e[0] > e[1] > e[2], f"{m} must converge to the perspective pose as the target recedes: {e}"


cv2 = pytest.importorskip("cv2", reason="OpenCV is not installed")


def test_epnp_matches_opencv_epnp_where_well_conditioned(rng):
    ours, theirs, diff = [], [], []
    for _ in range(300):
        obj, R, t = scene(rng, int(rng.integers(6, 30)))
        img = project_px(obj, R, t) + rng.normal(0, 0.5, (len(obj), 2))
        ok, rv, _tv = cv2.solvePnP(obj, img, K, None, flags=cv2.SOLVEPNP_EPNP)
        if not ok:
            continue
        Rc = cv2.Rodrigues(rv)[0]
        c = planarpose.estimate("epnp", obj, img, K)[0]
        ours.append(rot_err(c.R, R))
        theirs.append(rot_err(Rc, R))
        diff.append(rot_err(c.R, Rc))
    ours, theirs, diff = map(np.array, (ours, theirs, diff))
    print(
        f"EPnP rotation error, median deg: planarpose {np.degrees(np.median(ours)):.3f}, OpenCV {np.degrees(np.median(theirs)):.3f}"
    )
    # The two implementations place planar control points differently, so they agree to the
    # noise level, and planarpose's is no less accurate.
    assert np.median(diff) < 2 * np.median(theirs)
    assert np.median(ours) <= 1.1 * np.median(theirs)


def test_p3p_candidate_sets_match_opencv(rng):
    compared = 0
    for _ in range(400):
        R = rodrigues(rng.normal(0, 1, 3))
        t = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(4, 8)])
        obj = rng.uniform(-1, 1, (3, 3))
        x = obj @ R.T + t
        if (x[:, 2] <= 0.5).any():
            continue
        q = x[:, :2] / x[:, 2:]
        _n, rvecs, tvecs = cv2.solveP3P(obj, q @ K[:2, :2].T + K[:2, 2], K, None, flags=cv2.SOLVEPNP_P3P)
        ours = planarpose._planarpose.p3p(np.ascontiguousarray(obj), np.ascontiguousarray(q))
        assert any(rot_err(c.R, R) < 1e-8 for c in ours), "the true pose is a P3P solution"
        for rv, tv in zip(rvecs, tvecs):
            Rc, tc = cv2.Rodrigues(rv)[0], tv.ravel()
            if rot_err(Rc, R) > 1e-6:  # compare OpenCV's accurate roots only
                continue
            assert min(rot_err(c.R, Rc) + np.linalg.norm(c.t - tc) for c in ours) < 1e-6
            compared += 1
    assert compared > 300


@pytest.mark.parametrize("method", ["ho", "dlt", "taubin", "mlgn", "stgn"])
def test_every_homography_estimator_is_exact_and_usable_by_ippe(rng, method):
    u = rng.uniform(-1, 1, (20, 2))
    H = np.array([[1.1, 0.2, 0.3], [-0.1, 0.9, 0.2], [0.05, -0.02, 1.0]])
    q = np.c_[u, np.ones(20)] @ H.T
    q = q[:, :2] / q[:, 2:]
    assert np.allclose(planarpose.homography(u, q, method=method), H, atol=1e-9)
    obj, R, t = scene(rng, 12)
    sol = planarpose.solve(obj, project_px(obj, R, t), K, homography=method)
    assert min(rot_err(c.R, R) for c in sol) < 1e-9


def test_mlgn_lowers_the_image_error_below_ho_on_noisy_data(rng):
    better = 0
    for _ in range(100):
        obj, R, t = scene(rng, 15)
        q = project_px(obj, R, t) + rng.normal(0, 2, (15, 2))

        def err(H):
            p = np.c_[obj[:, :2], np.ones(15)] @ H.T
            return np.sum((p[:, :2] / p[:, 2:] - q) ** 2)

        e_ho, e_ml = err(planarpose.homography(obj[:, :2], q, "ho")), err(planarpose.homography(obj[:, :2], q, "mlgn"))
        assert e_ml <= e_ho * (1 + 1e-12)
        better += e_ml < e_ho
    assert better >= 95


@pytest.mark.parametrize("method", sorted(EXPECTED))
def test_degenerate_inputs_give_the_same_typed_errors_for_every_method(method):
    good = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.4, 0.7, 0], [0.8, 0.2, 0]], dtype=float)
    img = project_px(good, rodrigues([0.2, 0.1, 0]), np.array([0, 0, 5.0]))
    cases = [
        (np.c_[np.arange(6.0), np.arange(6.0), np.zeros(6)], img, "collinear"),
        (np.zeros((6, 3)), img, "coincident"),
        (good, np.where(np.eye(6, 2, dtype=bool), np.nan, img), "non-finite"),
        (good[:2], img[:2], "at least"),
        (good, img[:5], "object_points has 6 points but image_points has 5"),
    ]
    for obj, im, match in cases:
        with pytest.raises(PlanarPoseError, match=match):
            planarpose.estimate(method, obj, im, K)


def test_geomref_is_never_worse_than_ippe(rng):
    for _ in range(50):
        obj, R, t = scene(rng, 10)
        img = project_px(obj, R, t) + rng.normal(0, 2, (10, 2))
        g = planarpose.estimate("geomref", obj, img, K)[0]
        i = planarpose.estimate("ippe", obj, img, K)[0]
        assert g.rms <= i.rms * (1 + 1e-9)


def test_sampling_methods_are_deterministic_from_their_seed(rng):
    obj, R, t = scene(rng, 12)
    img = project_px(obj, R, t) + rng.normal(0, 1, (12, 2))
    a = planarpose.estimate("p3p_random", obj, img, K, seed=7)
    b = planarpose.estimate("p3p_random", obj, img, K, seed=7)
    assert len(a) == len(b) and all(np.array_equal(x.R, y.R) for x, y in zip(a, b))


def test_virtual_point_strategies_fail_with_an_honest_reason(rng):
    """With 4 noisy points the fitted homography's horizon can cross the model's bounding box;
    the virtual-correspondence strategies then have no valid problem (the paper's §4.6 point),
    while IPPE, which needs only the centroid, still solves. The error must say so."""
    failures = 0
    for _ in range(600):
        obj, R, t = scene(rng, 4)
        img = project_px(obj, R, t) + rng.normal(0, 0.5, (4, 2))
        planarpose.estimate("ippe", obj, img, K)
        for m in ("p3p_regular", "p3p_random", "rpnp_virtual"):
            try:
                planarpose.estimate(m, obj, img, K)
            except PlanarPoseError as e:
                failures += 1
                assert "beyond the horizon" in str(e) or "no real solution" in str(e), str(e)
    assert failures > 0
