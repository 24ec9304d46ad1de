"""Square fiducial markers (ArUco, ArUco MIP, AprilTag families via OpenCV) and boards: §5.3.

OpenCV finds the markers and refines their corners (``CORNER_REFINE_SUBPIX`` by default);
every pose comes from planarpose:

* each marker: both IPPE candidates from its four corners (``solve_square_batch``), with their
  RMS reprojection errors and the ambiguity rms2/rms1; optionally the refined best pose;
* with a board: the board pose from all of its detected markers (and, for ChArUco, the
  interpolated chessboard corners) — IPPE start, then refinement — and every marker's error
  against that pose, as in the paper's §5.3 protocol (the board pose is the gold standard, each
  marker's single-marker pose is compared with it: rotation error, translation error and depth
  error of the marker centre).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any, Sequence

import cv2
import numpy as np

import planarpose

from .boards import BoardSpec, get_dictionary, parse_board
from .geometry import CandidateRecord, as_camera, batch_candidates, candidates_of, pose_error
from .media import InputError, check_image, to_gray
from .outputs import vector_cells, vector_columns
from .validation import positive_finite

REFINE_METHODS = {
    "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
    "contour": cv2.aruco.CORNER_REFINE_CONTOUR,
    "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
    "none": cv2.aruco.CORNER_REFINE_NONE,
}


@dataclass
class MarkerRecord:
    """One detected marker: corners (4, 2) in ArUco order, both IPPE candidates best first,
    ambiguity = rms2/rms1, the refined pose (if asked) and its error against the board pose."""

    id: int
    corners: np.ndarray
    candidates: list[CandidateRecord]
    ambiguity: float
    refined: CandidateRecord | None = None
    in_board: bool = False
    board_error: dict | None = None
    error: str | None = None

    @property
    def best(self) -> CandidateRecord | None:
        return self.candidates[0] if self.candidates else None


@dataclass
class BoardRecord:
    """The board pose from all its detected points: the IPPE candidates (start) and the refined
    ``pose``, with the ids used and the ids rejected as outliers."""

    kind: str
    marker_ids: list[int]
    rejected_ids: list[int]
    n_points: int
    charuco_corners: int
    initial: list[CandidateRecord]
    pose: CandidateRecord
    ambiguity: float


@dataclass
class MarkerImageRecord:
    """Everything found in one image or video frame."""

    source: str
    frame: int | None
    image_size: tuple[int, int]
    dictionary: str
    marker_length: float
    markers: list[MarkerRecord] = field(default_factory=list)
    board: BoardRecord | None = None
    status: str = "ok"


def _candidate_columns(k: int) -> list[str]:
    return vector_columns(f"rvec{k}") + vector_columns(f"t{k}") + [f"rms{k}", f"in_front{k}"]


#: Columns of the markers CSV: one row per marker, in image order then marker id order;
#: candidate 0 is the best RMS, 1 the other branch; board_* when a board is given (rotation in
#: degrees, translation in % of the distance, depth error in board units).
CSV_FIELDS = (
    ["source", "frame", "id", "ambiguity"]
    + _candidate_columns(0)
    + _candidate_columns(1)
    + ["board_rotation_deg", "board_translation_pct", "board_depth_error", "branch_correct"]
)


def csv_rows(record: dict) -> list[dict]:
    """CSV rows (one per marker) of a marker image record in its JSON form."""
    rows = []
    for m in record.get("markers", []):
        row = {"source": record["source"], "frame": record["frame"], "id": m["id"], "ambiguity": m["ambiguity"]}
        for k in range(2):
            c = m["candidates"][k] if k < len(m["candidates"]) else {}
            row.update(vector_cells(f"rvec{k}", c.get("rvec")))
            row.update(vector_cells(f"t{k}", c.get("t")))
            row.update({f"rms{k}": c.get("rms"), f"in_front{k}": c.get("in_front")})
        err = m.get("board_error") or {}
        row.update(
            {
                "board_rotation_deg": err.get("rotation_deg"),
                "board_translation_pct": err.get("translation_pct"),
                "board_depth_error": err.get("depth_error"),
                "branch_correct": err.get("branch_correct"),
            }
        )
        rows.append(row)
    return rows


class MarkerDetector:
    """Detection + pose of square markers; reusable over many images and threads.

    ``dictionary``: a name such as ``DICT_6X6_250`` / ``DICT_APRILTAG_36h11``, a dictionary file
    or a cv2 Dictionary. ``marker_length``: side of the black square, in the unit wanted for the
    translations (taken from the board when a board is given). ``refine``: also the refined pose
    of each marker. ``corner_refinement``: subpix (default), contour, apriltag or none.
    """

    def __init__(
        self,
        camera: Any,
        dictionary: Any = "DICT_6X6_250",
        marker_length: float | None = None,
        board: Any = None,
        *,
        refine: bool = False,
        corner_refinement: str = "subpix",
        detector_params: cv2.aruco.DetectorParameters | None = None,
        reject_px: float = 3.0,
    ):
        self.camera = as_camera(camera)
        self.board: BoardSpec | None = None
        if board is not None:
            self.board = parse_board(board, dictionary if isinstance(dictionary, str) else None)
            dictionary = self.board.dictionary
            marker_length = self.board.marker_length
        if marker_length is None:
            raise planarpose.PlanarPoseError(
                "marker_length is needed (the side of a marker's black square), or a board"
            )
        marker_length = positive_finite(marker_length, "marker_length")
        self.dictionary_name = dictionary if isinstance(dictionary, str) else "custom"
        self.dictionary = get_dictionary(dictionary)
        if self.board is not None:
            self.board.cv_board(self.dictionary)
        self.marker_length = float(marker_length)
        self.refine = refine
        self.reject_px = positive_finite(reject_px, "reject_px")
        if corner_refinement not in REFINE_METHODS:
            raise planarpose.PlanarPoseError(f"corner refinement must be one of {', '.join(REFINE_METHODS)}")
        if detector_params is None:
            detector_params = cv2.aruco.DetectorParameters()
            detector_params.cornerRefinementMethod = REFINE_METHODS[corner_refinement]
        self.params = detector_params
        self._local = threading.local()

    # One OpenCV detector per thread.
    def _detector(self) -> cv2.aruco.ArucoDetector:
        det = getattr(self._local, "det", None)
        if det is None:
            det = cv2.aruco.ArucoDetector(self.dictionary, self.params)
            self._local.det = det
        return det

    def _charuco(self) -> cv2.aruco.CharucoDetector:
        det = getattr(self._local, "charuco", None)
        if det is None:
            det = cv2.aruco.CharucoDetector(self.board.cv_board(self.dictionary))
            self._local.charuco = det
        return det

    def detect(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Marker corners (M, 4, 2) float64 and ids (M,) int, sorted by id (detection only)."""
        gray = to_gray(check_image(image))
        corners, ids, _ = self._detector().detectMarkers(gray)
        if ids is None or len(ids) == 0:
            return np.zeros((0, 4, 2)), np.zeros(0, dtype=int)
        c = np.asarray(corners, dtype=float).reshape(-1, 4, 2)
        i = np.asarray(ids).ravel().astype(int)
        order = np.lexsort((c[:, 0, 0], i))
        return c[order], i[order]

    def poses(self, corners: np.ndarray, ids: np.ndarray) -> list[MarkerRecord]:
        """Both IPPE candidates of every marker (and the refined pose when ``refine``)."""
        if len(ids) == 0:
            return []
        batch = planarpose.solve_square_batch(corners, self.marker_length, self.camera)
        records = []
        for m in range(len(ids)):
            if not bool(batch.ok[m]):
                records.append(
                    MarkerRecord(int(ids[m]), corners[m], [], float("nan"), error="pose failed (degenerate corners)")
                )
                continue
            rec = MarkerRecord(int(ids[m]), corners[m], batch_candidates(batch, m), float(batch.ambiguity[m]))
            if self.refine:
                try:
                    sol = planarpose.solve_square(corners[m], self.marker_length, self.camera, refine=True)
                    rec.refined = CandidateRecord.from_candidate(sol.best)
                except planarpose.PlanarPoseError as e:
                    rec.error = f"refinement failed: {e}"
            records.append(rec)
        return records

    def board_pose(self, image: np.ndarray | None, markers: Sequence[MarkerRecord]) -> BoardRecord | None:
        """Board pose from all detected markers of the board (IPPE start, then refinement), and
        each marker's error against it (fills ``MarkerRecord.board_error``). None if the board
        has fewer than one usable marker."""
        if self.board is None:
            return None
        layout = self.board.marker_corners()
        used = [m for m in markers if m.id in layout and m.candidates]
        for m in markers:
            m.in_board = m.id in layout
        if not used:
            return None
        n_charuco = 0
        extra_obj = np.zeros((0, 3))
        extra_img = np.zeros((0, 2))
        if self.board.kind == "charuco" and image is not None:
            mc = [m.corners.reshape(1, 4, 2).astype(np.float32) for m in used]
            mi = np.array([[m.id] for m in used], dtype=np.int32)
            ch_corners, ch_ids, _, _ = self._charuco().detectBoard(to_gray(image), markerCorners=mc, markerIds=mi)
            if ch_ids is not None and len(ch_ids) >= 4:
                allc = self.board.chessboard_corners()
                extra_obj = allc[np.asarray(ch_ids).ravel()]
                extra_img = np.asarray(ch_corners, dtype=float).reshape(-1, 2)
                n_charuco = len(extra_img)

        def solve(ms):
            obj = np.concatenate([layout[m.id] for m in ms] + [extra_obj])
            img = np.concatenate([m.corners for m in ms] + [extra_img])
            initial = planarpose.solve(obj, img, self.camera)
            refined = planarpose.solve(obj, img, self.camera, refine=True)
            return initial, refined, len(obj)

        initial, refined, n_points = solve(used)
        rejected: list[int] = []
        if len(used) >= 3:
            best = refined.best
            per = []
            for m in used:
                p = self.camera.project_points(layout[m.id], best.R, best.t)
                per.append(float(np.sqrt(np.mean(np.sum((p - m.corners) ** 2, 1)))))
            per = np.array(per)
            bound = max(self.reject_px, 5.0 * float(np.median(per)))
            keep = [m for m, e in zip(used, per) if e <= bound]
            if len(keep) < len(used) and keep:
                rejected = sorted(m.id for m, e in zip(used, per) if e > bound)
                used = keep
                initial, refined, n_points = solve(used)
        pose = CandidateRecord.from_candidate(refined.best)
        init = candidates_of(initial)
        for m in markers:
            if m.in_board and m.candidates:
                m.board_error = self.marker_error(m, pose)
        return BoardRecord(
            self.board.kind,
            [m.id for m in used],
            rejected,
            n_points,
            n_charuco,
            init,
            pose,
            initial.ambiguity,
        )

    def marker_error(self, marker: MarkerRecord, board_pose: CandidateRecord) -> dict:
        """Errors of a single-marker pose against the pose implied by the board (§5.3)."""
        R_ref, t_ref = self.board.marker_pose(marker.id, board_pose.R, board_pose.t)
        best = marker.candidates[0]
        err = pose_error(best.R, best.t, R_ref, t_ref)
        other = marker.candidates[1] if len(marker.candidates) > 1 else None
        if other is not None:
            alt = pose_error(other.R, other.t, R_ref, t_ref)
            err["alternative_rotation_deg"] = alt["rotation_deg"]
            err["branch_correct"] = err["rotation_deg"] <= alt["rotation_deg"]
        else:
            err["alternative_rotation_deg"] = float("nan")
            err["branch_correct"] = True
        if marker.refined is not None:
            ref = pose_error(marker.refined.R, marker.refined.t, R_ref, t_ref)
            err["refined_rotation_deg"] = ref["rotation_deg"]
            err["refined_translation_pct"] = ref["translation_pct"]
            err["refined_depth_error"] = ref["depth_error"]
        err["reference_R"] = R_ref
        err["reference_t"] = t_ref
        return err

    def analyse(self, image: np.ndarray, source: str = "<image>", frame: int | None = None) -> MarkerImageRecord:
        """Detection, per-marker poses and (with a board) the board pose of one image.

        Raises :class:`InputError` for an empty image and when no marker is found.
        """
        image = check_image(image, source)
        corners, ids = self.detect(image)
        rec = MarkerImageRecord(
            source, frame, (int(image.shape[1]), int(image.shape[0])), self.dictionary_name, self.marker_length
        )
        if len(ids) == 0:
            raise InputError(
                f"{source}{'' if frame is None else f' frame {frame}'}: no markers of {self.dictionary_name} found"
            )
        rec.markers = self.poses(corners, ids)
        if self.board is not None:
            rec.board = self.board_pose(image, rec.markers)
            if rec.board is None:
                rec.status = "no_board_markers"
        return rec


def detect_markers(
    image: np.ndarray,
    camera: Any,
    dictionary: Any = "DICT_6X6_250",
    marker_length: float | None = None,
    board: Any = None,
    *,
    refine: bool = False,
    corner_refinement: str = "subpix",
) -> list[MarkerRecord]:
    """Markers in one image with both IPPE candidates each; with ``board`` every record also
    carries its error against the board pose (use :func:`analyse_markers` to get that pose).
    Returns an empty list when no marker is found."""
    det = MarkerDetector(camera, dictionary, marker_length, board, refine=refine, corner_refinement=corner_refinement)
    image = check_image(image)
    markers = det.poses(*det.detect(image))
    if det.board is not None:
        det.board_pose(image, markers)
    return markers


def analyse_markers(
    image: np.ndarray,
    camera: Any,
    dictionary: Any = "DICT_6X6_250",
    marker_length: float | None = None,
    board: Any = None,
    *,
    refine: bool = False,
    source: str = "<image>",
    frame: int | None = None,
) -> MarkerImageRecord:
    """:meth:`MarkerDetector.analyse` in one call (markers, board pose, per-marker errors)."""
    return MarkerDetector(camera, dictionary, marker_length, board, refine=refine).analyse(image, source, frame)
