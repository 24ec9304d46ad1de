"""Temporal disambiguation of the two IPPE candidates of square markers in video.

A single square marker has two plausible poses (IPPE returns both); when the marker is small or
nearly fronto-parallel their reprojection errors are close and noise decides which one has the
lower RMS, so choosing "best RMS" in every frame makes the pose flip between the two branches.
:class:`Tracker` keeps both candidates of every marker in every frame and chooses the branch
consistent with the recent frames.

The rule, per marker id and frame (all parameters in :class:`TrackerConfig`):

1. Prediction. Each marker has a constant-angular-velocity filter (an alpha-beta filter on the
   rotation group): a rotation R and a rate ω (rotation vector per frame, camera frame). The
   prediction for frame f is ``R_pred = exp((f − f_last)·ω)·R`` (``velocity=False``: ω = 0, i.e.
   the previous pose). A marker unseen for more than ``max_gap`` frames starts afresh (no
   prediction).
2. Score of candidate k (a log-likelihood):
   ``L_k = −n·rms_k² / (2·σ_px²) − d_k² / (2·σ_deg²·g)``, where n is the number of points (4),
   d_k the rotation distance (degrees) from candidate k to the prediction, and g ≥ 1 the number of
   frames since the last observation (the motion term is omitted without a prediction).
3. Decision. If the two candidates are within ``min_separation_deg`` of each other they are the
   same pose: take the best-RMS one, not ambiguous. Otherwise, if ``|L₀ − L₁| ≥ margin``
   (log-odds; 3 ≈ 20:1) take the higher score. Otherwise the pose is **ambiguous**
   (``ambiguous=True``): with ``hold=True`` (default) keep the branch nearest the prediction
   ("hold the previous branch"), or the best-RMS one when there is no prediction; with
   ``hold=False`` take the higher score anyway. The flag is reported either way: the tracker
   never guesses silently.
4. Filter update with the innovation ``r = log(R_chosen·R_predᵀ)``: ``R ← exp(α·w·r)·R_pred`` and,
   for decided frames, ``ω ← ω + max(β, 1/k)·w·r / g`` at the k-th rate update (a running mean
   while the track is young). Near a fronto-parallel crossing the two candidates meet, swap sides
   and are pulled towards each other (biased), so the gains are scaled by
   ``w = min(1, (s / coast_below_deg)²)`` with s the separation of the two candidates: the filter
   coasts through the crossing on the rate measured before it and comes out on the branch that
   continues the motion.
5. Recovery from a wrong start. The motion prior keeps whatever branch the track started on; if
   that start was ambiguous it may be the wrong one. The tracker therefore accumulates, with
   forgetting λ (``forgetting``), the RMS log-likelihood ratio of the unchosen over the chosen
   candidate, ``E ← λ·E + (L_rms,other − L_rms,chosen)``, over frames where the candidates are at
   least ``coast_below_deg`` apart (where RMS is informative). When E exceeds ``switch_margin``
   the other branch is consistently better: the filter restarts on it (``switched=True``).
6. Smoothing (``smooth=True``). The chosen candidate's pose and its covariance (the marker
   records must carry one: ``MarkerDetector(covariance=True, sigma_px=...)``) are fused by a
   constant-velocity Kalman filter on SE(3), :class:`planarpose.PoseFilter` (one per marker,
   time step = frames elapsed / ``fps``), which gives the smoothed pose (``TrackedPose.smoothed``).
   The branch logic above is unchanged and runs on the raw candidates. The filter starts afresh
   when the track does (first frame, a gap longer than ``max_gap``, a switch of branch); an
   ambiguous frame is not fused (its pose may be either branch): the smoothed pose is the
   prediction ("coasting"), and after more than ``max_gap`` ambiguous frames in a row the filter
   restarts from the next frame. A frame the filter finds inconsistent with the motion (outside
   its χ²₆ gate) is reported "rejected" and not fused; a second one in a row restarts it
   ("restarted": an abrupt change of motion).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from planarpose import PlanarPoseError, PoseFilter, rodrigues, rotation_to_rvec

from .geometry import CandidateRecord, rotation_deg
from .validation import flag, integer, nonnegative_finite, positive_finite


@dataclass
class TrackerConfig:
    """Parameters of the branch-selection rule (see the module documentation)."""

    sigma_px: float = 0.5  # corner noise, pixels, for the RMS likelihood
    sigma_deg: float = 4.0  # expected rotation deviation from the prediction per frame, degrees
    margin: float = 3.0  # log-odds needed to decide (3 ≈ 20:1)
    hold: bool = True  # when undecided, keep the branch nearest the prediction
    velocity: bool = True  # constant-angular-velocity prediction (else: the previous pose)
    max_gap: int = 10  # frames without the marker after which its history is dropped
    min_separation_deg: float = 1.0  # candidates closer than this are the same pose
    alpha: float = 0.3  # filter gain of the rotation
    beta: float = 0.05  # filter gain of the angular rate
    coast_below_deg: float = 40.0  # gains scale by (separation / this)² below this separation
    forgetting: float = 0.95  # decay per frame of the evidence for the unchosen branch
    switch_margin: float = 12.0  # accumulated log-odds for the other branch that forces a switch
    smooth: bool = False  # fuse the chosen poses with their covariances (rule 6)
    fps: float = 30.0  # frames per second: the smoothing filter's time step is frames / fps
    angular_acceleration: float = 0.3  # the filter's white angular acceleration, rad/s² per √Hz
    linear_acceleration: float = 0.15  # ... and linear acceleration, distances per s² per √Hz

    def __post_init__(self):
        for name in (
            "sigma_px",
            "sigma_deg",
            "coast_below_deg",
            "switch_margin",
            "fps",
            "angular_acceleration",
            "linear_acceleration",
        ):
            setattr(self, name, positive_finite(getattr(self, name), name))
        for name in ("margin", "min_separation_deg"):
            setattr(self, name, nonnegative_finite(getattr(self, name), name))
        for name in ("alpha", "beta", "forgetting"):
            value = nonnegative_finite(getattr(self, name), name)
            if value > 1:
                raise PlanarPoseError(f"{name} must be between 0 and 1, got {value:g}")
            setattr(self, name, value)
        self.hold = flag(self.hold, "hold")
        self.velocity = flag(self.velocity, "velocity")
        self.smooth = flag(self.smooth, "smooth")
        self.max_gap = integer(self.max_gap, "max_gap", 0, 1_000_000_000)


@dataclass
class SmoothedPose:
    """The filtered pose of a marker in a frame (rule 6): ``R`` (3, 3), ``t`` (3,), ``rvec`` (3,),
    ``covariance`` (6, 6) over (rvec, t); ``status``: "started" (the filter (re)started from this
    frame), "fused", "rejected" (outside the gate: the prediction), "restarted" (a second
    rejection: restarted from this frame) or "coasting" (an ambiguous frame, not fused: the
    prediction); ``mahalanobis2``: the frame's squared Mahalanobis distance to the prediction
    (NaN when coasting)."""

    R: np.ndarray
    t: np.ndarray
    rvec: np.ndarray
    covariance: np.ndarray
    status: str
    mahalanobis2: float


@dataclass
class TrackedPose:
    """The tracker's choice for one marker in one frame."""

    id: int
    frame: int
    choice: int  # index of the chosen candidate (0 = the best RMS)
    pose: CandidateRecord
    ambiguous: bool
    log_odds: float  # L(chosen) − L(other); nan with a single candidate
    predicted: bool  # a motion prediction was used
    prediction_deg: list[float] | None  # rotation distance of each candidate to the prediction
    separation_deg: float  # rotation distance between the two candidates
    held: bool  # ambiguous, and the branch nearest the prediction was kept
    switched: bool = False  # the track restarted on the other branch (rule 5)
    smoothed: SmoothedPose | None = None  # the filtered pose (rule 6), with smooth=True


@dataclass
class _Smoother:
    filter: PoseFilter
    frame: int  # the frame the filter's state is at
    coasting: int = 0  # ambiguous frames in a row, not fused


@dataclass
class _Track:
    R: np.ndarray
    frame: int
    omega: np.ndarray = field(default_factory=lambda: np.zeros(3))
    updates: int = 0  # rate updates so far
    against: float = 0.0  # accumulated RMS evidence for the unchosen branch


class Tracker:
    """Per-marker branch selection over a video; see the module documentation for the rule.

    >>> tracker = Tracker()
    >>> for frame, markers in enumerate(per_frame_marker_records):   # doctest: +SKIP
    ...     for tp in tracker.update(frame, markers):
    ...         print(tp.id, tp.pose.rvec, tp.ambiguous)

    ``Tracker(smooth=True)`` also gives ``tp.smoothed`` (rule 6), from markers detected with
    covariances (``MarkerDetector(covariance=True, sigma_px=...)``).
    """

    def __init__(self, config: TrackerConfig | None = None, **overrides):
        self.config = config or TrackerConfig()
        if overrides:
            unknown = sorted(set(overrides) - set(self.config.__dict__))
            if unknown:
                raise PlanarPoseError(f"unknown tracker parameter {unknown[0]!r}; see TrackerConfig")
            self.config = TrackerConfig(**{**self.config.__dict__, **overrides})
        self._tracks: dict[int, _Track] = {}
        self._smoothers: dict[int, _Smoother] = {}

    def reset(self, marker_id: int | None = None) -> None:
        if marker_id is None:
            self._tracks.clear()
            self._smoothers.clear()
        else:
            self._tracks.pop(int(marker_id), None)
            self._smoothers.pop(int(marker_id), None)

    def predict(self, marker_id: int, frame: int) -> np.ndarray | None:
        """Predicted rotation of a marker at ``frame`` (None without recent history)."""
        tr = self._tracks.get(int(marker_id))
        if tr is None or frame - tr.frame > self.config.max_gap:
            return None
        if not self.config.velocity:
            return tr.R
        return rodrigues(tr.omega * (frame - tr.frame)) @ tr.R

    def update(self, frame: int, markers: Iterable) -> list[TrackedPose]:
        """Chooses a candidate for every marker record (anything with ``id``, ``candidates`` and
        optionally ``corners``) seen in ``frame``; frames must come in increasing order."""
        out = []
        for m in markers:
            if not getattr(m, "candidates", None):
                continue
            n = len(getattr(m, "corners", ())) or 4
            out.append(self.update_candidates(m.id, frame, m.candidates, n_points=n))
        return out

    def update_candidates(
        self, marker_id: int, frame: int, candidates: Sequence[CandidateRecord], n_points: int = 4
    ) -> TrackedPose:
        cfg = self.config
        mid = int(marker_id)
        cands = list(candidates)[:2]
        tr = self._tracks.get(mid)
        if tr is not None and frame - tr.frame > cfg.max_gap:
            tr = None
            self._tracks.pop(mid, None)
        R_pred = self.predict(mid, frame) if tr is not None else None
        gap = max(1, frame - tr.frame) if tr is not None else 1

        dists = None
        switched = False
        if len(cands) < 2:
            choice, ambiguous, log_odds, sep, held = 0, False, float("nan"), 0.0, False
        else:
            rms_ll = [-n_points * c.rms**2 / (2.0 * cfg.sigma_px**2) for c in cands]
            scores = list(rms_ll)
            if R_pred is not None:
                dists = [rotation_deg(R_pred, c.R) for c in cands]
                scores = [s - d**2 / (2.0 * cfg.sigma_deg**2 * gap) for s, d in zip(scores, dists)]
            sep = rotation_deg(cands[0].R, cands[1].R)
            top = int(np.argmax(scores))
            held = False
            if sep < cfg.min_separation_deg:
                choice, ambiguous = 0, False
            elif abs(scores[0] - scores[1]) >= cfg.margin:
                choice, ambiguous = top, False
            else:
                ambiguous = True
                if cfg.hold and dists is not None:
                    choice = int(np.argmin(dists))
                    held = True
                else:
                    choice = top
            if tr is not None and sep >= cfg.coast_below_deg:
                tr.against = (cfg.forgetting**gap) * tr.against + (rms_ll[1 - choice] - rms_ll[choice])
                if tr.against > cfg.switch_margin:
                    choice, switched, ambiguous, held = 1 - choice, True, False, False
            log_odds = scores[choice] - scores[1 - choice]

        chosen = cands[choice]
        Rc = np.asarray(chosen.R, float)
        if tr is None or switched:
            self._tracks[mid] = _Track(Rc, int(frame))
        else:
            assert R_pred is not None  # a live track (tr kept, gap within max_gap) always predicts
            r = rotation_to_rvec(Rc @ R_pred.T)
            w = 1.0 if len(cands) < 2 else min(1.0, (sep / cfg.coast_below_deg) ** 2)
            tr.R = rodrigues(cfg.alpha * w * r) @ R_pred
            tr.frame = int(frame)
            if cfg.velocity and not ambiguous and w > 0.0:
                tr.updates += 1
                tr.omega = tr.omega + max(cfg.beta, 1.0 / tr.updates) * w * r / gap
        smoothed = None
        if cfg.smooth:
            smoothed = self._smooth(mid, int(frame), chosen, ambiguous, restart=tr is None or switched)
        return TrackedPose(
            mid,
            int(frame),
            choice,
            chosen,
            ambiguous,
            float(log_odds),
            R_pred is not None,
            dists,
            float(sep),
            held,
            switched,
            smoothed,
        )

    def _smooth(self, mid: int, frame: int, chosen: CandidateRecord, ambiguous: bool, restart: bool) -> SmoothedPose:
        """Rule 6: the chosen pose through the marker's filter."""
        cfg = self.config
        covariance = getattr(chosen, "covariance", None)
        if covariance is None:
            raise PlanarPoseError(
                "Tracker(smooth=True) needs each candidate's covariance: detect with "
                "MarkerDetector(covariance=True, sigma_px=...) (or solve with covariance=True)"
            )
        s = self._smoothers.get(mid)
        if s is None or restart or frame - s.frame > cfg.max_gap or s.coasting > cfg.max_gap:
            s = _Smoother(
                PoseFilter(angular_acceleration=cfg.angular_acceleration, linear_acceleration=cfg.linear_acceleration),
                frame,
            )
            self._smoothers[mid] = s
        else:
            s.filter.predict((frame - s.frame) / cfg.fps)
            s.frame = frame
        if ambiguous and s.filter.is_started:
            s.coasting += 1
            estimate = s.filter.estimate()
            assert estimate is not None  # started
            R, t, cov = estimate
            return SmoothedPose(R, t, rotation_to_rvec(R), cov, "coasting", float("nan"))
        s.coasting = 0
        out = s.filter.update(chosen.R, chosen.t, covariance)
        return SmoothedPose(out.R, out.t, out.rvec, out.covariance, out.status, out.mahalanobis2)


def naive_choice(candidates: Sequence[CandidateRecord]) -> int:
    """The per-frame "best RMS" choice the tracker replaces (always candidate 0)."""
    return int(np.argmin([c.rms for c in candidates]))


def count_flips(rotations: Sequence[np.ndarray], threshold_deg: float) -> int:
    """Number of consecutive-frame jumps of the chosen rotation larger than ``threshold_deg``."""
    return sum(1 for a, b in zip(rotations, rotations[1:]) if rotation_deg(a, b) > threshold_deg)


__all__ = ["SmoothedPose", "TrackedPose", "Tracker", "TrackerConfig", "count_flips", "naive_choice"]
