"""Marker tracking over video: detection of every frame in parallel (in order), then the
:class:`~planarpose.apps.tracking.Tracker` choosing each marker's IPPE branch frame by frame."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator

import numpy as np

from .draw import CYAN, RED, YELLOW, axes, polygon, text
from .geometry import CandidateRecord
from .markers import MarkerDetector, MarkerRecord
from .media import InputError, iter_video, to_bgr
from .outputs import vector_cells, vector_columns
from .parallel import ordered_map
from .tracking import Tracker, TrackerConfig


@dataclass
class TrackedMarkerRecord:
    """One marker in one frame: both candidates (best RMS first), the tracker's choice and flags."""

    id: int
    corners: np.ndarray
    candidates: list[CandidateRecord]
    ambiguity: float
    chosen: int
    pose: CandidateRecord
    ambiguous: bool
    held: bool
    switched: bool
    log_odds: float
    separation_deg: float


@dataclass
class FrameRecord:
    source: str
    frame: int
    markers: list[TrackedMarkerRecord] = field(default_factory=list)
    status: str = "ok"


#: Columns of the track CSV: one row per tracked marker per frame, in frame then id order; the
#: chosen candidate's pose (RMS in pixels) and the tracker's flags.
CSV_FIELDS = (
    ["source", "frame", "id", "chosen", "ambiguous", "held", "switched"]
    + vector_columns("rvec")
    + vector_columns("t")
    + ["rms", "ambiguity", "log_odds"]
)


def csv_rows(record: dict) -> list[dict]:
    """CSV rows (one per tracked marker) of a frame record in its JSON form."""
    return [
        {
            "source": record["source"],
            "frame": record["frame"],
            "id": m["id"],
            "chosen": m["chosen"],
            "ambiguous": m["ambiguous"],
            "held": m["held"],
            "switched": m["switched"],
            **vector_cells("rvec", m["pose"]["rvec"]),
            **vector_cells("t", m["pose"]["t"]),
            "rms": m["pose"]["rms"],
            "ambiguity": m["ambiguity"],
            "log_odds": m["log_odds"],
        }
        for m in record["markers"]
    ]


def track_frames(
    frames: Iterable[tuple[int, np.ndarray]],
    detector: MarkerDetector,
    tracker: Tracker,
    *,
    source: str = "<video>",
    workers: int | None = None,
    total: int | None = None,
    show_progress: bool | None = None,
) -> Iterator[tuple[FrameRecord, np.ndarray]]:
    """Yields (FrameRecord, image) per frame, in order. Detection and IPPE run in parallel over
    a bounded window of frames; the tracker runs in order."""

    def work(item):
        _idx, img = item
        return detector.poses(*detector.detect(img))

    for (idx, img), markers, err in ordered_map(
        work, frames, workers=workers, total=total, desc=source, show_progress=show_progress
    ):
        if err is not None:
            yield FrameRecord(source, idx, [], status=f"error: {err}"), img
            continue
        yield tracked_record(source, idx, markers, tracker), img


def tracked_record(source: str, frame: int, markers: list[MarkerRecord], tracker: Tracker) -> FrameRecord:
    rec = FrameRecord(source, frame, status="ok" if markers else "no_markers")
    by_id = {m.id: m for m in markers}
    for tp in tracker.update(frame, markers):
        m = by_id[tp.id]
        rec.markers.append(
            TrackedMarkerRecord(
                m.id,
                m.corners,
                m.candidates,
                m.ambiguity,
                tp.choice,
                tp.pose,
                tp.ambiguous,
                tp.held,
                tp.switched,
                tp.log_odds,
                tp.separation_deg,
            )
        )
    return rec


def track_video(
    path: Any,
    camera: Any,
    dictionary: Any = "DICT_6X6_250",
    marker_length: float | None = None,
    *,
    config: TrackerConfig | None = None,
    workers: int | None = None,
    step: int = 1,
    max_frames: int | None = None,
    corner_refinement: str = "subpix",
    show_progress: bool | None = False,
) -> Iterator[FrameRecord]:
    """FrameRecords of a video file (raises :class:`InputError` if it cannot be read)."""
    det = MarkerDetector(camera, dictionary, marker_length, corner_refinement=corner_refinement)
    tracker = Tracker(config)
    for rec, _ in track_frames(
        iter_video(path, step=step, max_frames=max_frames),
        det,
        tracker,
        source=str(path),
        workers=workers,
        show_progress=show_progress,
    ):
        yield rec


def draw_frame(image: np.ndarray, rec: FrameRecord, detector: MarkerDetector) -> np.ndarray:
    """Tracked markers: chosen axes; yellow outline and "?" when ambiguous, red "S" on a switch."""
    out = to_bgr(image)
    L = detector.marker_length
    for m in rec.markers:
        col = YELLOW if m.ambiguous else (40, 200, 40)
        polygon(out, m.corners, col, 1)
        axes(out, detector.camera, m.pose.R, m.pose.t, 0.75 * L, 2, in_front=m.pose.in_front)
        label = f"{m.id}{'?' if m.ambiguous else ''}{' S' if m.switched else ''}"
        text(out, label, m.corners.mean(0) + [-8, -8], RED if m.switched else col)
    text(out, f"frame {rec.frame}", (10, 22), CYAN)
    return out


__all__ = ["FrameRecord", "InputError", "TrackedMarkerRecord", "csv_rows", "draw_frame", "track_frames", "track_video"]
