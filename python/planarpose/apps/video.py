"""Marker tracking over video: detection of every frame in parallel (in order), then the
:class:`~planarpose.apps.tracking.Tracker` choosing each marker's IPPE branch frame by frame,
and with ``smooth`` filtering its pose (:func:`plot_track` draws raw vs smoothed vs truth)."""

from __future__ import annotations

import dataclasses
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import numpy as np

from .draw import CYAN, RED, YELLOW, axes, polygon, text
from .geometry import CandidateRecord
from .markers import MarkerDetector, MarkerRecord
from .media import InputError, iter_video, to_bgr
from .outputs import to_jsonable, vector_cells, vector_columns, write_bytes_atomic
from .parallel import ordered_map
from .tracking import SmoothedPose, Tracker, TrackerConfig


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
    smoothed: SmoothedPose | None = None  # Tracker(smooth=True) only

    def to_dict(self) -> dict:
        """The fields, ``smoothed`` only when smoothing (records without it are unchanged)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        if self.smoothed is None:
            del d["smoothed"]
        return d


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


#: Columns added with smoothing: the smoothed pose and the filter's status.
SMOOTHED_CSV_FIELDS = vector_columns("smoothed_rvec") + vector_columns("smoothed_t") + ["smoothed_status"]


def csv_rows(record: dict) -> list[dict]:
    """CSV rows (one per tracked marker) of a frame record in its JSON form (with the
    :data:`SMOOTHED_CSV_FIELDS` when the marker has a smoothed pose)."""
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
            **_smoothed_cells(m.get("smoothed")),
        }
        for m in record["markers"]
    ]


def _smoothed_cells(s: dict | None) -> dict:
    if s is None:
        return {}
    return {
        **vector_cells("smoothed_rvec", s["rvec"]),
        **vector_cells("smoothed_t", s["t"]),
        "smoothed_status": s["status"],
    }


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
        assert markers is not None  # ordered_map gives work's result when there is no error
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
                tp.smoothed,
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
    """FrameRecords of a video file (raises :class:`InputError` if it cannot be read). With
    ``config.smooth`` the markers are posed with covariances (corner noise ``config.sigma_px``)
    and each tracked marker has its smoothed pose."""
    tracker = Tracker(config)
    smooth = tracker.config.smooth
    det = MarkerDetector(
        camera,
        dictionary,
        marker_length,
        corner_refinement=corner_refinement,
        covariance=smooth,
        sigma_px=tracker.config.sigma_px if smooth else None,
    )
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
    """Tracked markers: chosen axes (the smoothed pose's when smoothing); yellow outline and "?"
    when ambiguous, red "S" on a switch."""
    out = to_bgr(image)
    L = detector.marker_length
    for m in rec.markers:
        col = YELLOW if m.ambiguous else (40, 200, 40)
        polygon(out, m.corners, col, 1)
        R, t = (m.pose.R, m.pose.t) if m.smoothed is None else (m.smoothed.R, m.smoothed.t)
        axes(out, detector.camera, R, t, 0.75 * L, 2, in_front=m.pose.in_front)
        label = f"{m.id}{'?' if m.ambiguous else ''}{' S' if m.switched else ''}"
        text(out, label, m.corners.mean(0) + [-8, -8], RED if m.switched else col)
    text(out, f"frame {rec.frame}", (10, 22), CYAN)
    return out


def plot_track(
    records: Iterable[FrameRecord | dict],
    path: str | Path,
    *,
    marker_id: int | None = None,
    truth: dict[int, tuple[np.ndarray, np.ndarray]] | None = None,
    title: str = "",
) -> int:
    """One figure of a marker's track, raw (the chosen candidate per frame) vs smoothed vs truth,
    written as a PNG to ``path`` (atomically): a rotation panel (the rotation vector of
    ``R·R₀ᵀ`` in degrees, so no component wraps at 180°) and a translation panel (``t − t₀``, in
    the marker's units), against the frame; (R₀, t₀) is the first frame's true pose when the
    truth is given, else its raw one. ``records``: FrameRecords or
    their JSON form (as ``track --json`` writes them). ``marker_id``: the marker (default: the
    one tracked in the most frames); ``truth``: frame → (R (3, 3) or rvec (3,), t), when known.
    Returns the marker id plotted."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from planarpose import rodrigues, rotation_to_rvec

    rows: dict[int, list[tuple[int, dict]]] = {}
    for rec in records:
        data = rec if isinstance(rec, dict) else to_jsonable(rec)
        for m in data["markers"]:
            rows.setdefault(int(m["id"]), []).append((int(data["frame"]), m))
    if not rows:
        raise InputError("no tracked marker to plot")
    if marker_id is None:
        marker_id = max(rows, key=lambda k: (len(rows[k]), -k))
    track = rows.get(int(marker_id))
    if not track:
        raise InputError(f"marker {marker_id} is not in the track")

    def rotation(R):
        R = np.asarray(R, float)
        return rodrigues(R) if R.size == 3 else R

    first = track[0][0]
    if truth and first in truth:
        R0, t0 = rotation(truth[first][0]), np.asarray(truth[first][1], float).reshape(3)
    else:
        R0, t0 = rotation(track[0][1]["pose"]["R"]), np.asarray(track[0][1]["pose"]["t"], float)

    def relative_deg(R):
        return np.degrees(rotation_to_rvec(rotation(R) @ R0.T))

    series = {"raw": ([f for f, _ in track], [m["pose"] for _, m in track])}
    smooth = [(f, m["smoothed"]) for f, m in track if m.get("smoothed") is not None]
    if smooth:
        series["smoothed"] = ([f for f, _ in smooth], [s for _, s in smooth])
    fig, panels = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    colours = ("tab:red", "tab:green", "tab:blue")
    for name, (frames, poses) in series.items():
        rot = np.array([relative_deg(p["R"]) for p in poses])
        tr = np.array([np.asarray(p["t"], float) for p in poses]) - t0
        style = dict(ls="none", marker=".", ms=4, alpha=0.45) if name == "raw" else dict(ls="-", lw=1.4)
        for k, axis in enumerate("xyz"):
            panels[0].plot(frames, rot[:, k], color=colours[k], label=f"{axis} {name}", **style)
            panels[1].plot(frames, tr[:, k], color=colours[k], label=f"{axis} {name}", **style)
    if truth:
        frames = sorted(truth)
        rot = np.array([relative_deg(truth[f][0]) for f in frames])
        tr = np.array([np.asarray(truth[f][1], float).reshape(3) for f in frames]) - t0
        for k in range(3):
            panels[0].plot(frames, rot[:, k], "--", color="black", lw=0.9, label=None if k else "truth")
            panels[1].plot(frames, tr[:, k], "--", color="black", lw=0.9, label=None if k else "truth")
    panels[0].set_ylabel("rotation from frame 0 (deg)")
    panels[1].set_ylabel("translation from frame 0")
    panels[1].set_xlabel("frame")
    what = " vs ".join(
        ["raw (dots)"] + (["smoothed (lines)"] if smooth else []) + (["truth (dashed)"] if truth else [])
    )
    panels[0].set_title(title or f"marker {marker_id}: {what}")
    for ax in panels:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=3, loc="best")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    write_bytes_atomic(Path(path), buffer.getvalue())
    return int(marker_id)


def read_truth_csv(path: str | Path) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Ground-truth poses for :func:`plot_track` from a CSV with a header ``frame, rvec_x,
    rvec_y, rvec_z, t_x, t_y, t_z`` (as :func:`write_truth_csv` writes it): frame → (rvec, t)."""
    import csv

    from .._files import read_text_file

    text = read_text_file(path, "truth", 256 << 20)
    rows = list(csv.DictReader(io.StringIO(text)))
    names = ["frame"] + vector_columns("rvec") + vector_columns("t")
    if not rows or any(n not in rows[0] for n in names):
        raise InputError(f"{path}: a truth CSV needs the columns {', '.join(names)}")
    out = {}
    for i, row in enumerate(rows, 2):
        try:
            v = [float(row[n]) for n in names]
        except ValueError:
            raise InputError(f"{path} line {i}: not a number") from None
        if not all(np.isfinite(v)) or v[0] != int(v[0]):
            raise InputError(f"{path} line {i}: frame must be an integer and every value finite")
        out[int(v[0])] = (np.array(v[1:4]), np.array(v[4:7]))
    return out


def write_truth_csv(path: str | Path, poses: Sequence[tuple[int, np.ndarray, np.ndarray]]) -> None:
    """Writes (frame, R, t) ground-truth poses as the CSV :func:`read_truth_csv` reads."""
    from planarpose import rotation_to_rvec

    lines = [",".join(["frame"] + vector_columns("rvec") + vector_columns("t"))]
    for f, R, t in poses:
        values = [*rotation_to_rvec(R), *np.asarray(t, float).reshape(3)]
        lines.append(",".join([str(int(f))] + [repr(float(x)) for x in values]))
    write_bytes_atomic(Path(path), ("\n".join(lines) + "\n").encode())


__all__ = [
    "SMOOTHED_CSV_FIELDS",
    "FrameRecord",
    "InputError",
    "TrackedMarkerRecord",
    "csv_rows",
    "draw_frame",
    "plot_track",
    "read_truth_csv",
    "track_frames",
    "track_video",
    "write_truth_csv",
]
