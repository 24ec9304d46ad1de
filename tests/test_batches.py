"""Batches are the single calls, item for item: solve_square_batch and solve_batch give bit for
bit the poses, RMS and flags of solve_square / solve on each item (serial and parallel paths),
with and without distortion; a bad item fails alone with the single call's reason; and one
camera per item (a multi-camera rig: K of shape (M, 3, 3), dist of shape (M, k), or a sequence
of Cameras) is each item's own camera, validated per item."""

from __future__ import annotations

import numpy as np
import pytest

import planarpose
from conftest import K, facing_pose
from planarpose import PlanarPoseError

SIDE = 0.2
SQUARE = planarpose.square_object_points(SIDE)
DIST5 = np.array([-0.21, 0.05, 8e-4, -6e-4, 0.012])


def _corners(rng, m, camera):
    out = np.zeros((m, 4, 2))
    for i in range(m):
        R, t = facing_pose(rng)
        out[i] = camera.project_points(SQUARE, R, t * SIDE) + rng.normal(0, 0.5, (4, 2))
    return out


def _assert_item_is_single_call(b, i, s):
    for k, c in enumerate(s):
        assert np.array_equal(b.R[i, k], c.R) and np.array_equal(b.t[i, k], c.t)
        # rvec is computed from R on first access: still the single call's bits.
        assert np.array_equal(b.rvec[i, k], c.rvec)
        assert b.rms[i, k] == c.rms and b.in_front[i, k] == c.in_front
    assert b.ok[i] and b.ambiguity[i] == s.ambiguity


def _assert_item_failed(b, i, reason):
    """Every output of a failed item says so: NaN values, False flags, the single call's reason
    (the batch writes each slot of its uninitialised buffers; none may keep stale memory)."""
    assert not b.ok[i] and b.reasons[i] == reason and not b.in_front[i].any()
    for values in (b.R[i], b.t[i], b.rvec[i], b.rms[i], b.ambiguity[i], b.plane_deviation[i]):
        assert np.isnan(values).all()


@pytest.mark.parametrize("dist", [None, DIST5], ids=["pinhole", "k5"])
@pytest.mark.parametrize("m", [40, 700], ids=["serial", "parallel"])
def test_square_batch_is_the_single_call_bit_for_bit(rng, dist, m):
    cam = planarpose.Camera(K, dist)
    corners = _corners(rng, m, cam)
    corners[3, 2] = np.nan
    corners[5] = corners[5][[0, 0, 0, 0]]
    b = planarpose.solve_square_batch(corners, SIDE, cam)
    assert b.ok.sum() == m - 2
    for i in range(m):
        try:
            s = planarpose.solve_square(corners[i], SIDE, cam)
        except PlanarPoseError as e:
            _assert_item_failed(b, i, str(e))
            continue
        _assert_item_is_single_call(b, i, s)


def test_square_batch_with_one_camera_per_marker(rng):
    m = 300
    ks = np.repeat(K[None], m, axis=0)
    ks[:, 0, 0] = rng.uniform(500, 1200, m)
    ks[:, 1, 1] = ks[:, 0, 0] * rng.uniform(0.98, 1.02, m)
    ks[:, :2, 2] += rng.uniform(-40, 40, (m, 2))
    dists = DIST5 * rng.uniform(0.5, 1.5, (m, 5))
    cams = [planarpose.Camera(ks[i], dists[i]) for i in range(m)]
    corners = np.stack([_corners(rng, 1, c)[0] for c in cams])
    ks[7, 2, 2] = 2.0  # not a camera matrix: item 7 fails alone
    by_array = planarpose.solve_square_batch(corners, SIDE, ks, dists)
    by_cameras = planarpose.solve_square_batch(corners, SIDE, cams)
    assert "K[2,2]" in by_array.reasons[7] and by_array.ok.sum() == m - 1
    _assert_item_failed(by_array, 7, by_array.reasons[7])
    for i in range(m):
        s = planarpose.solve_square(corners[i], SIDE, cams[i])
        _assert_item_is_single_call(by_cameras, i, s)
        if i != 7:
            _assert_item_is_single_call(by_array, i, s)
    # Shared coefficients with per-marker matrices; no coefficients.
    shared = planarpose.solve_square_batch(corners, SIDE, ks, DIST5)
    s = planarpose.solve_square(corners[0], SIDE, ks[0], DIST5)
    _assert_item_is_single_call(shared, 0, s)
    pinhole = planarpose.solve_square_batch(corners, SIDE, ks)
    _assert_item_is_single_call(pinhole, 1, planarpose.solve_square(corners[1], SIDE, ks[1]))


def test_a_rig_batch_shares_each_camera_over_its_runs_of_markers(rng):
    """A rig's markers come in runs per camera: each run goes through the shared-camera kernel
    with that camera, still each marker's single call bit for bit; a bad camera fails its run
    only; K entries that differ only in the sign of a zero are compared as different inputs."""
    m = 260
    rig = [planarpose.Camera(K * [[s, 1, 1], [1, s, 1], [1, 1, 1]], DIST5 * s) for s in (0.8, 1.0, 1.3)]
    which = np.repeat([0, 1, 2, 1, 0, 2], [70, 5, 90, 1, 60, 34])  # runs of 1 to 90 markers
    cams = [rig[w] for w in which]
    corners = np.stack([_corners(rng, 1, c)[0] for c in cams])
    ks = np.stack([c.K for c in cams])
    dists = np.stack([c.dist for c in cams])
    ks[100:110] = K
    ks[100:105, 0, 1] = -0.0  # the same K but for a signed zero: its own run, its own camera
    ks[200:203, 2, 2] = 2.0  # not a camera matrix: these three fail alone
    by_cameras = planarpose.solve_square_batch(corners, SIDE, cams)
    by_array = planarpose.solve_square_batch(corners, SIDE, ks, dists)
    assert by_cameras.ok.all() and by_array.ok.sum() == m - 3
    for i in range(m):
        _assert_item_is_single_call(by_cameras, i, planarpose.solve_square(corners[i], SIDE, cams[i]))
        try:
            s = planarpose.solve_square(corners[i], SIDE, ks[i], dists[i])
        except PlanarPoseError as e:
            assert i in (200, 201, 202)
            _assert_item_failed(by_array, i, str(e))
            continue
        _assert_item_is_single_call(by_array, i, s)


def test_solve_batch_with_one_camera_per_problem(rng):
    m, n = 50, 12
    ks = np.repeat(K[None], m, axis=0)
    ks[:, 0, 0] = ks[:, 1, 1] = rng.uniform(500, 1200, m)
    objs = np.zeros((m, n, 3))
    imgs = np.zeros((m, n, 2))
    dists = DIST5 * rng.uniform(0.5, 1.5, (m, 5))
    for i in range(m):
        R, t = facing_pose(rng)
        objs[i, :, :2] = rng.uniform(-1, 1, (n, 2))
        imgs[i] = planarpose.Camera(ks[i], dists[i]).project_points(objs[i], R, t)
    b = planarpose.solve_batch(objs, imgs, ks, dists)
    assert b.ok.all()
    for i in (0, 17, m - 1):
        _assert_item_is_single_call(b, i, planarpose.solve(objs[i], imgs[i], ks[i], dists[i]))


@pytest.mark.parametrize(
    "camera, dist, match",
    [
        (np.repeat(K[None], 3, axis=0), None, r"\(4, 3, 3\)"),
        (np.repeat(K[None], 4, axis=0), np.zeros((3, 5)), r"\(4, k\)"),
        ([planarpose.Camera(K)] * 3, None, "3 cameras for 4 items"),
        ([planarpose.Camera(K)] * 4, DIST5, "must be None"),
        ([planarpose.Camera(K), K, K, K], None, r"camera_matrix\[1\]"),
    ],
)
def test_per_item_camera_shapes_are_checked(rng, camera, dist, match):
    corners = _corners(rng, 4, planarpose.Camera(K))
    with pytest.raises(PlanarPoseError, match=match):
        planarpose.solve_square_batch(corners, SIDE, camera, dist)


def test_empty_batches_with_one_camera_per_item():
    """M = 0 with per-item shapes (K (0, 3, 3), dist (0, k)) is an empty batch, not an error."""
    empty_k, empty_d = np.zeros((0, 3, 3)), np.zeros((0, 5))
    assert len(planarpose.solve_square_batch(np.zeros((0, 4, 2)), SIDE, empty_k, empty_d)) == 0
    b = planarpose.solve_batch(np.zeros((0, 6, 3)), np.zeros((0, 6, 2)), empty_k, empty_d)
    assert len(b) == 0 and b.R.shape == (0, 2, 3, 3)


def _pinhole_pixels(obj, R, t):
    """Pixels of (N, 3) object points under (R, t) through the tests' K (no distortion)."""
    x = obj @ R.T + t
    return (x[:, :2] / x[:, 2:]) * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]


@pytest.mark.parametrize("shared_objects", [True, False], ids=["shared", "per-item"])
def test_a_batch_of_many_blocks_is_the_single_calls(rng, shared_objects):
    """A large batch is copied and solved a block of items at a time (512 items of 1100
    points here, so three blocks): every item, at the block boundaries too, is its single call
    bit for bit, and a failed item in the second block fails alone."""
    m, n = 1100, 1100
    shared = np.zeros((n, 3))
    shared[:, :2] = rng.uniform(-1, 1, (n, 2))
    objs = np.repeat(shared[None], m, axis=0)
    if not shared_objects:
        objs[:, :, :2] += rng.uniform(-0.01, 0.01, (m, n, 2))
    imgs = np.stack([_pinhole_pixels(objs[i], *facing_pose(rng)) for i in range(m)])
    imgs += rng.normal(0, 0.3, imgs.shape)
    imgs[700, 3] = np.nan
    b = planarpose.solve_batch(shared if shared_objects else objs, imgs, K)
    assert b.ok.sum() == m - 1
    for i in (0, 1, 511, 512, 513, 700, 1023, 1024, 1025, m - 1):
        try:
            s = planarpose.solve(objs[i], imgs[i], K)
        except PlanarPoseError as e:
            assert i == 700
            _assert_item_failed(b, i, str(e))
            continue
        _assert_item_is_single_call(b, i, s)


def test_a_square_batch_of_many_blocks_is_the_single_calls(rng):
    """Square markers are copied and solved 65,536 at a time: a batch of 70,000 with one camera
    per marker in runs that cross the block boundary is each marker's single call bit for bit."""
    m = 70_000
    base = _corners(rng, 1000, planarpose.Camera(K))
    corners = base[np.arange(m) % 1000] + rng.normal(0, 0.2, (m, 4, 2))
    ks = np.repeat(K[None], m, axis=0)
    ks[:, 0, 0] *= 1 + 1e-12 * ((np.arange(m) // 300) % 3)  # three cameras, runs of 300
    b = planarpose.solve_square_batch(corners, SIDE, ks)
    assert b.ok.all()
    for i in (0, 65_399, 65_400, 65_535, 65_536, 65_537, 65_699, 65_700, m - 1):
        _assert_item_is_single_call(b, i, planarpose.solve_square(corners[i], SIDE, ks[i]))
