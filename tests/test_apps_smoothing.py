"""Tracker(smooth=True) on rendered video with ground truth (issue 10, part 3): a marker moving
at constant angular and linear velocity, its corners rendered with sub-pixel noise, then an
abrupt stop. Against the raw per-frame poses the smoothed ones have at most half the jitter, lag
at most one frame on the constant-velocity motion, and recover within 3 frames after the stop.

Run as a script (``python tests/test_apps_smoothing.py``) it prints the README's figures.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

import planarpose  # noqa: E402
from planarpose.apps.markers import MarkerDetector  # noqa: E402
from planarpose.apps.render import Motion, moving_marker_frames  # noqa: E402
from planarpose.apps.tracking import Tracker  # noqa: E402

K = np.array([[700.0, 0, 319.5], [0, 700.0, 239.5], [0, 0, 1]])
L = 0.05  # 5 cm marker at 0.5 m: ~70 px
FPS = 30.0
FRAMES, STOP = 80, 50  # constant velocity for frames 0-50, at rest from frame 50
CORNER_NOISE = 0.3  # px, rendered into the geometry


def motion(deg_per_s=45.0, m_per_s=0.1):
    """Seen from the front (the marker's z axis towards the camera), turning mostly in its plane
    (no fronto-parallel crossing, so no ambiguity) while sliding sideways."""
    axis = np.array([0.2, 0.3, 1.0]) / np.linalg.norm([0.2, 0.3, 1.0])
    return Motion(
        planarpose.rodrigues([np.pi, 0, 0]) @ planarpose.rodrigues([0.2, -0.3, 0.1]),
        np.array([-0.1, 0.02, 0.5]),
        np.radians(deg_per_s) * axis,
        np.array([m_per_s, 0.0, 0.0]),
        stop=STOP / FPS,
    )


def track(seed=1, exposure=0.0, **tracker):
    """(raw, smoothed, truth, statuses): per frame the raw chosen pose, the smoothed pose and the
    true pose as (R, t)."""
    det = MarkerDetector((K, None), "DICT_6X6_250", L, covariance=True, sigma_px=CORNER_NOISE)
    tr = Tracker(smooth=True, sigma_px=CORNER_NOISE, fps=FPS, **tracker)
    raw, smoothed, truth, statuses = [], [], [], []
    for f, image, R, t in moving_marker_frames(
        motion(), FRAMES, K, fps=FPS, marker_length=L, corner_noise_px=CORNER_NOISE, exposure=exposure, seed=seed
    ):
        markers = det.poses(*det.detect(image))
        assert len(markers) == 1, f"frame {f}"
        tp = tr.update(f, markers)[0]
        raw.append((tp.pose.R, tp.pose.t))
        smoothed.append((tp.smoothed.R, tp.smoothed.t))
        truth.append((R, t))
        statuses.append(tp.smoothed.status)
    return raw, smoothed, truth, statuses


def errors(poses, truth):
    """Per frame the rotation error vector (deg, log(R R_true^T)) and translation error (mm)."""
    rot = np.array([np.degrees(planarpose.rotation_to_rvec(R @ Rt.T)) for (R, _), (Rt, _) in zip(poses, truth)])
    tr = np.array([1000 * (t - tt) for (_, t), (_, tt) in zip(poses, truth)])
    return rot, tr


def jitter(e):
    """RMS frame-to-frame change of the error: noise around the true motion."""
    return float(np.sqrt(np.mean(np.sum(np.diff(e, axis=0) ** 2, axis=1))))


def lag(e, velocity):
    """The delay (frames) that best explains the error as -velocity x delay (least squares)."""
    return float(-np.sum(e @ velocity) / (len(e) * velocity @ velocity))


def figures(seed=1, exposure=0.0):
    raw, smoothed, truth, statuses = track(seed, exposure)
    (rr, rt), (sr, st) = errors(raw, truth), errors(smoothed, truth)
    moving = slice(10, STOP)  # after the filter has converged, before the stop
    w = np.degrees(planarpose.rotation_to_rvec(truth[1][0] @ truth[0][0].T))  # deg per frame
    v = 1000 * (truth[1][1] - truth[0][1])  # mm per frame
    after = slice(STOP + 3, FRAMES)
    return {
        "jitter_rot": (jitter(rr[moving]), jitter(sr[moving])),
        "jitter_t": (jitter(rt[moving]), jitter(st[moving])),
        "lag": (lag(sr[moving], w), lag(st[moving], v)),
        "raw_lag": (lag(rr[moving], w), lag(rt[moving], v)),
        # Mean error norms from the 3rd frame after the stop, smoothed and raw.
        "after_stop_rot": (
            float(np.linalg.norm(sr[after], axis=1).mean()),
            float(np.linalg.norm(rr[after], axis=1).mean()),
        ),
        "after_stop_t": (
            float(np.linalg.norm(st[after], axis=1).mean()),
            float(np.linalg.norm(rt[after], axis=1).mean()),
        ),
        "worst_after_stop": (
            float(np.linalg.norm(sr[after], axis=1).max()),
            float(np.linalg.norm(st[after], axis=1).max()),
        ),
        "raw_rms": (float(np.sqrt(np.mean(np.sum(rr**2, 1)))), float(np.sqrt(np.mean(np.sum(rt**2, 1))))),
        "statuses": statuses[STOP - 1 : STOP + 4],
        "speed": (float(np.linalg.norm(w)), float(np.linalg.norm(v))),
    }


def test_smoothing_halves_jitter_without_lag_and_recovers_after_a_stop():
    f = figures()
    print("\n" + json.dumps(f, indent=1))
    (jr_raw, jr), (jt_raw, jt) = f["jitter_rot"], f["jitter_t"]
    assert jr <= 0.5 * jr_raw and jt <= 0.5 * jt_raw
    assert all(abs(x) <= 1.0 for x in f["lag"])
    # From the 3rd frame after the stop the smoothed error is at the raw per-frame level (its mean
    # within 20 % of the raw one's; the translation error is mostly a slow depth error that no
    # smoothing removes) and no frame there is off by more than 3x the raw RMS error: the
    # overshoot of the constant-velocity prediction is gone.
    assert f["after_stop_rot"][0] <= 1.2 * f["after_stop_rot"][1]
    assert f["after_stop_t"][0] <= 1.2 * f["after_stop_t"][1]
    assert f["worst_after_stop"][0] <= 3 * f["raw_rms"][0] and f["worst_after_stop"][1] <= 3 * f["raw_rms"][1]


if __name__ == "__main__":
    for exposure in (0.0, 0.5):
        print(f"exposure {exposure}:", json.dumps(figures(exposure=exposure)))
