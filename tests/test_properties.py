"""Property tests: any input of any shape gives a result or a PlanarPoseError (never a crash,
hang, other exception, or NaN reported as success)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import planarpose
from conftest import K
from planarpose import PlanarPoseError

floats = st.floats(allow_nan=True, allow_infinity=True, width=64) | st.floats(-1e3, 1e3)
SETTINGS = settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))


def _check(call):
    try:
        sol = call()
    except PlanarPoseError as e:
        assert str(e)
        return
    for c in sol:
        assert np.isfinite(c.R).all() and np.isfinite(c.t).all() and np.isfinite(c.rvec).all()
        assert c.rms >= 0 and (np.isfinite(c.rms) or not c.in_front)


@SETTINGS
@given(
    n=st.integers(0, 12),
    dim=st.sampled_from([1, 2, 3, 4]),
    data=st.data(),
)
def test_solve_never_crashes(n, dim, data):
    obj = data.draw(arrays(np.float64, (n, dim), elements=floats))
    img = data.draw(arrays(np.float64, (data.draw(st.sampled_from([n, max(n - 1, 0)])), 2), elements=floats))
    _check(lambda: planarpose.solve(obj, img, K))
    _check(lambda: planarpose.solve_normalized(obj, img, homography="dlt"))


@SETTINGS
@given(corners=arrays(np.float64, st.sampled_from([(4, 2), (3, 2), (4, 3), (8,)]), elements=floats), side=floats)
def test_solve_square_never_crashes(corners, side):
    _check(lambda: planarpose.solve_square(corners, side, K))


@SETTINGS
@given(
    k=arrays(np.float64, (3, 3), elements=floats),
    dist=st.none() | arrays(np.float64, st.sampled_from([3, 4, 5, 8, 12, 14, 15]), elements=floats),
)
def test_any_camera_is_accepted_or_rejected_cleanly(k, dist):
    corners = np.array([[300.0, 200], [340, 200], [340, 240], [300, 240]])
    _check(lambda: planarpose.solve_square(corners, 1.0, k, dist))


@SETTINGS
@given(v=arrays(np.float64, (2,), elements=floats), j=arrays(np.float64, (2, 2), elements=floats))
def test_ippe_never_crashes(v, j):
    try:
        gamma, R1, R2 = planarpose.ippe(v, j)
    except PlanarPoseError:
        return
    assert gamma > 0 and np.isfinite(R1).all() and np.isfinite(R2).all()


@pytest.mark.parametrize("m", [0, 1, 300])
def test_batch_of_random_garbage_never_crashes(m):
    rng = np.random.default_rng(m)
    corners = rng.normal(0, 1e3, (m, 4, 2))
    corners[rng.random((m, 4, 2)) < 0.05] = np.nan
    b = planarpose.solve_square_batch(corners, 0.1, K)
    assert len(b) == m
    assert np.isnan(b.R[~b.ok]).all() and all(b.reasons[i] for i in np.flatnonzero(~b.ok))
    assert np.isfinite(b.R[b.ok]).all()
