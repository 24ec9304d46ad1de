"""Tracker: a synthetic video (rendered in memory) of a marker slowly turning through the
fronto-parallel view, and the branch-selection rule on hand-made candidates."""

from __future__ import annotations

import numpy as np

from planarpose import rodrigues
from planarpose.apps.boards import BoardSpec
from planarpose.apps.geometry import CandidateRecord, rotation_deg
from planarpose.apps.markers import MarkerDetector
from planarpose.apps.render import board_scene, look_at_pose, marker_truth, render
from planarpose.apps.tracking import Tracker, TrackerConfig

K = np.array([[700.0, 0, 319.5], [0, 700.0, 239.5], [0, 0, 1]])
L = 0.04


def turning_marker_video(n=120, distance=0.7, tilt=40.0, seed=1):
    """Frames of one 40 mm marker (~40 px) turning from +40° to −40° tilt, 0.67° per frame."""
    board = BoardSpec("grid", (1, 1), marker_length=L, separation=0.01)
    scene = board_scene(board, px_per_marker=160, margin_markers=0.4)
    rng = np.random.default_rng(seed)
    for f in range(n):
        a = tilt - 2 * tilt * f / (n - 1)
        R, t = look_at_pose(distance, a, 30.0, 15.0, centre=(L / 2, L / 2, 0), offset=(0.03, -0.02))
        img = render(scene, K, R, t, (640, 480), rng=rng, noise_sigma=3.0, blur_sigma=0.8)
        yield f, a, img, marker_truth(board, R, t)[0][0]


def test_tracker_never_flips_where_best_rms_does():
    """A wrong-branch frame: the chosen candidate is more than 5° further from the truth than the
    other one. Measured (seed 1): best RMS picks the wrong branch in 20 of 120 frames; the
    tracker in none, flagging 3 frames as ambiguous."""
    det = MarkerDetector((K, None), "DICT_6X6_250", L)
    tracker = Tracker()
    naive_wrong = tracker_wrong = ambiguous = frames = 0
    for f, _tilt, img, R_true in turning_marker_video():
        markers = det.poses(*det.detect(img))
        assert len(markers) == 1 and markers[0].id == 0, f"frame {f}"
        m = markers[0]
        err = [rotation_deg(c.R, R_true) for c in m.candidates]
        tp = tracker.update(f, markers)[0]
        naive_wrong += err[0] > err[1] + 5.0
        tracker_wrong += err[tp.choice] > err[1 - tp.choice] + 5.0
        ambiguous += tp.ambiguous
        frames += 1
    print(
        f"\n{frames} frames: best-RMS wrong branch in {naive_wrong}, tracker in {tracker_wrong}, "
        f"{ambiguous} flagged ambiguous"
    )
    assert frames == 120
    assert naive_wrong >= 1  # the test can fail: the naive choice does flip in this video
    assert tracker_wrong == 0


def cand(R, rms, t=(0.0, 0.0, 1.0)):
    return CandidateRecord(rvec=np.zeros(3), t=np.array(t, float), R=R, rms=rms, in_front=True)


def mirror_pair(angle_deg):
    """A true rotation tilted by angle about x and its mirror tilted by −angle."""
    return rodrigues([np.radians(angle_deg), 0, 0]), rodrigues([-np.radians(angle_deg), 0, 0])


def test_undecidable_first_frame_is_flagged_and_later_corrected():
    tracker = Tracker()
    R, M = mirror_pair(30.0)
    first = tracker.update_candidates(7, 0, [cand(M, 0.30), cand(R, 0.31)])
    assert first.ambiguous and first.choice == 0 and not first.predicted
    switched_at = None
    for f in range(1, 30):
        R, M = mirror_pair(30.0 + 0.5 * f)
        # RMS favours the true branch, mildly, every frame.
        tp = tracker.update_candidates(7, f, [cand(R, 0.20), cand(M, 0.45)])
        if tp.switched and switched_at is None:
            switched_at = f
    assert switched_at is not None and switched_at < 15
    assert rotation_deg(tp.pose.R, R) < 1e-9


def test_coinciding_candidates_are_not_ambiguous_and_margin_decides():
    tracker = Tracker(TrackerConfig(margin=3.0))
    R = rodrigues([0.01, 0.0, 0.0])
    tp = tracker.update_candidates(1, 0, [cand(R, 0.2), cand(rodrigues([0.0101, 0, 0]), 0.2)])
    assert not tp.ambiguous and tp.separation_deg < 1.0
    # Clear RMS difference decides without any history.
    tp = Tracker().update_candidates(2, 0, [cand(R, 0.1), cand(rodrigues([0.5, 0, 0]), 1.0)])
    assert not tp.ambiguous and tp.choice == 0 and tp.log_odds > 3.0


def test_hold_keeps_the_branch_through_an_undecided_frame():
    tracker = Tracker()
    for f in range(10):  # a decided track moving 1° per frame
        R, M = mirror_pair(20.0 + f)
        tracker.update_candidates(3, f, [cand(R, 0.1), cand(M, 0.6)])
    R, M = mirror_pair(30.0)
    # Equal RMS, mirror listed first: motion keeps the true branch.
    tp = tracker.update_candidates(3, 10, [cand(M, 0.3), cand(R, 0.3)])
    assert tp.choice == 1 and tp.predicted
    assert rotation_deg(tp.pose.R, R) < 1e-9
    assert tp.prediction_deg[1] < 1.0 < 50.0 < tp.prediction_deg[0]
    # A long gap restarts the track.
    tp = tracker.update_candidates(3, 100, [cand(M, 0.3), cand(R, 0.31)])
    assert not tp.predicted and tp.ambiguous
