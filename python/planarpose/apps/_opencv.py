"""OpenCV for the applications, with one message when it is missing.

planarpose does not depend on OpenCV: the applications use whichever OpenCV >= 4.7 the
environment has (``opencv-python``, ``opencv-contrib-python``, their headless builds, or a
system/conda build), so that no extra pulls a second OpenCV next to the user's own. Each module
that needs OpenCV imports it from here (``from ._opencv import cv2``); without it the import
raises :class:`OpenCVMissing`, an ImportError whose message is one line saying what to install.
"""

from __future__ import annotations

from typing import Any

#: What to install, for messages: the headless build, or the applications' other dependencies
#: beside an OpenCV that is already there.
INSTALL_HINT = (
    "pip install 'planarpose[cv]' (OpenCV's headless build), or 'planarpose[apps]' beside your own "
    "opencv-python / opencv-contrib-python"
)


class OpenCVMissing(ImportError):
    """OpenCV (with the ArucoDetector API of 4.7+) cannot be imported."""


def missing_message(what: str, reason: object) -> str:
    """``what`` needs OpenCV, in one line with the reason and what to install."""
    return f"{what} needs OpenCV >= 4.7 ({reason}): {INSTALL_HINT}"


def import_cv2(what: str = "planarpose.apps") -> Any:
    """The cv2 module, or :class:`OpenCVMissing` naming ``what`` needs it."""
    try:
        import cv2

        cv2.aruco.ArucoDetector  # noqa: B018 - the applications need OpenCV >= 4.7's aruco API
    except (ImportError, AttributeError) as e:
        raise OpenCVMissing(missing_message(what, " ".join(str(e).split()) or type(e).__name__)) from None
    return cv2


def __getattr__(name: str) -> Any:
    # ``from ._opencv import cv2`` imports OpenCV on first use, so that importing this module
    # for the message never fails.
    if name == "cv2":
        module = import_cv2()
        globals()["cv2"] = module
        return module
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
