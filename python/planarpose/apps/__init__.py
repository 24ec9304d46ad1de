"""Applications of planar pose estimation over real images and video (the paper's §5).

OpenCV (cv2) does detection only (markers, checkerboard corners, SIFT matches); every pose comes
from planarpose. Each command line tool has a Python function returning plain data that serialises
to the same JSON (:func:`planarpose.apps.io.to_jsonable`):

* markers: :func:`detect_markers`, :func:`analyse_markers`, :class:`MarkerDetector` (§5.3)
* chessboard: :func:`chessboard_pose`, :func:`subpattern_errors` (§5.2)
* template: :func:`template_pose`, :class:`TemplateMatcher`, :func:`window_errors` (§5.1)
* video: :class:`Tracker` (branch selection without flips), :func:`track_video`
* :mod:`planarpose.apps.demo_pipeline`: the whole pipeline on a rendered board with ground truth
"""

from .boards import BoardSpec, dictionary_names, get_dictionary, parse_board
from .chessboard import ChessboardRecord, chessboard_pose, subpattern_errors
from .geometry import Camera, CandidateRecord, as_camera, pose_error, rotation_angle_deg
from .io import InputError, load_image, to_jsonable
from .markers import BoardRecord, MarkerDetector, MarkerImageRecord, MarkerRecord, analyse_markers, detect_markers
from .template import TemplateMatcher, TemplateRecord, template_pose, window_errors
from .tracking import TrackedPose, Tracker, TrackerConfig
from .video import FrameRecord, track_video

__all__ = [
    "BoardRecord",
    "BoardSpec",
    "Camera",
    "CandidateRecord",
    "ChessboardRecord",
    "FrameRecord",
    "InputError",
    "MarkerDetector",
    "MarkerImageRecord",
    "MarkerRecord",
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
    "get_dictionary",
    "load_image",
    "parse_board",
    "pose_error",
    "rotation_angle_deg",
    "subpattern_errors",
    "template_pose",
    "to_jsonable",
    "track_video",
    "window_errors",
]
