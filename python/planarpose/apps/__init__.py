"""Applications of planar pose estimation over real images and video (the paper's §5).

OpenCV (cv2, the ``planarpose[cv]`` extra) does detection only (markers, checkerboard corners,
SIFT matches); every pose comes from planarpose. Each command line tool has a Python function
returning plain data that serialises to the same JSON (:func:`planarpose.apps.outputs.json_record`):

* markers: :func:`detect_markers`, :func:`analyse_markers`, :class:`MarkerDetector` (§5.3);
  boards of any layout (:class:`LayoutBoard`), ChArUco diamonds (:class:`DiamondSpec`), the
  board pose that rejects wrong markers (:func:`marker_consensus`, :func:`fit_board`)
* chessboard: :func:`chessboard_pose`, :func:`subpattern_errors` (§5.2)
* template: :func:`template_pose`, :class:`TemplateMatcher`, :func:`window_errors` (§5.1)
* video: :class:`Tracker` (branch selection without flips; ``smooth=True`` filters the poses),
  :func:`track_video`, :func:`plot_track`; rendered video with ground truth: :class:`Motion`,
  :func:`moving_marker_frames`
* :mod:`planarpose.apps.demo_pipeline`: the whole pipeline on a rendered board with ground truth

Modules: ``media`` (image and video files), ``outputs`` (JSON, CSV, output names), ``parallel``
(ordered thread-pool map), ``validation`` (checks of user values), ``geometry``, ``fusion``, ``tracking``,
``protocol``, ``draw``, ``render``, and one per application.

Names are imported on first use, so the parts that need only numpy (:class:`Tracker`,
:mod:`~planarpose.apps.outputs`, :mod:`~planarpose.apps.validation`) work without OpenCV.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: Public name -> the submodule defining it.
_EXPORTS = {
    "BoardRecord": "markers",
    "BoardSpec": "boards",
    "CandidateRecord": "geometry",
    "ChessboardRecord": "chessboard",
    "DiamondRecord": "markers",
    "DiamondSpec": "boards",
    "FrameRecord": "video",
    "InputError": "media",
    "LayoutBoard": "boards",
    "MarkerDetector": "markers",
    "MarkerImageRecord": "markers",
    "MarkerRecord": "markers",
    "Motion": "render",
    "SmoothedPose": "tracking",
    "TemplateMatcher": "template",
    "TemplateRecord": "template",
    "TrackedPose": "tracking",
    "Tracker": "tracking",
    "TrackerConfig": "tracking",
    "analyse_markers": "markers",
    "as_camera": "geometry",
    "chessboard_pose": "chessboard",
    "detect_markers": "markers",
    "dictionary_names": "boards",
    "fit_board": "fusion",
    "get_dictionary": "boards",
    "json_record": "outputs",
    "load_image": "media",
    "marker_consensus": "fusion",
    "moving_marker_frames": "render",
    "parse_board": "boards",
    "plot_track": "video",
    "pose_error": "geometry",
    "rotation_deg": "geometry",
    "subpattern_errors": "chessboard",
    "template_pose": "template",
    "to_jsonable": "outputs",
    "track_video": "video",
    "window_errors": "template",
}

if TYPE_CHECKING:
    # The same names spelled out for type checkers, which cannot see through __getattr__;
    # stubtest (.ci/run) fails when this __all__ and the runtime's differ.
    from .boards import BoardSpec, DiamondSpec, LayoutBoard, dictionary_names, get_dictionary, parse_board
    from .chessboard import ChessboardRecord, chessboard_pose, subpattern_errors
    from .fusion import fit_board, marker_consensus
    from .geometry import CandidateRecord, as_camera, pose_error, rotation_deg
    from .markers import (
        BoardRecord,
        DiamondRecord,
        MarkerDetector,
        MarkerImageRecord,
        MarkerRecord,
        analyse_markers,
        detect_markers,
    )
    from .media import InputError, load_image
    from .outputs import json_record, to_jsonable
    from .render import Motion, moving_marker_frames
    from .template import TemplateMatcher, TemplateRecord, template_pose, window_errors
    from .tracking import SmoothedPose, TrackedPose, Tracker, TrackerConfig
    from .video import FrameRecord, plot_track, track_video

    __all__ = [
        "BoardRecord",
        "BoardSpec",
        "CandidateRecord",
        "ChessboardRecord",
        "DiamondRecord",
        "DiamondSpec",
        "FrameRecord",
        "InputError",
        "LayoutBoard",
        "MarkerDetector",
        "MarkerImageRecord",
        "MarkerRecord",
        "Motion",
        "SmoothedPose",
        "TemplateMatcher",
        "TemplateRecord",
        "TrackedPose",
        "Tracker",
        "TrackerConfig",
        "analyse_markers",
        "as_camera",
        "chessboard_pose",
        "detect_markers",
        "dictionary_names",
        "fit_board",
        "get_dictionary",
        "json_record",
        "load_image",
        "marker_consensus",
        "moving_marker_frames",
        "parse_board",
        "plot_track",
        "pose_error",
        "rotation_deg",
        "subpattern_errors",
        "template_pose",
        "to_jsonable",
        "track_video",
        "window_errors",
    ]
else:
    __all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'planarpose.apps' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
