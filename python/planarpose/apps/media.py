"""Images and videos in and out, for any file name.

OpenCV's path-taking functions (``imread``, ``imwrite``, ``VideoCapture``, ``VideoWriter``) expect
UTF-8 and crash on names that are not (a POSIX file name is bytes; Python carries undecodable
bytes as surrogate escapes, which ``cv2.imwrite`` turns into a segmentation fault). So images
are read with Python file I/O and decoded from memory (``cv2.imdecode``), written by encoding
in memory (``cv2.imencode``) and writing the bytes; videos, which OpenCV must open by name, are
opened through a UTF-8 alias (a symbolic link in a private temporary folder) when their name is
not UTF-8, and written to a temporary UTF-8 name then moved into place.

* :func:`load_image` / :func:`write_image`, :func:`check_image`, :func:`to_gray`, :func:`to_bgr`;
* :func:`expand_inputs`: command-line inputs (files, folders) to image and video items;
* :func:`iter_video`, :func:`video_frame_count`, :class:`VideoOutput`.

Every failure of one input is an :class:`InputError` naming it.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from .._files import IMAGE_FILE_LIMIT, FileReadError, display_path, is_utf8_path, read_regular_file
from ._opencv import cv2

IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm", ".pbm", ".gif"})
VIDEO_SUFFIXES = frozenset({".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm", ".mpg", ".mpeg", ".wmv"})


class InputError(Exception):
    """A problem with one input item (unreadable file, empty image, no target found).

    The run reports it for that item and goes on with the others.
    """


# --------------------------------------------------------------------------------------------
# Images
# --------------------------------------------------------------------------------------------


def load_image(path: str | os.PathLike, *, grayscale: bool = False) -> np.ndarray:
    """Reads an image file (any file name); raises :class:`InputError` if it is missing, not a
    regular file, larger than 1 GiB, empty or not decodable."""
    shown = display_path(path)
    try:
        data = read_regular_file(path, "image", IMAGE_FILE_LIMIT)
    except FileReadError as e:
        message = str(e)
        if message.startswith("image not found"):
            message = f"{shown}: file not found"
        raise InputError(message) from None
    if not data:
        raise InputError(f"{shown}: empty file")
    flags = cv2.IMREAD_GRAYSCALE if grayscale else cv2.IMREAD_COLOR
    try:
        img = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), flags)
    except cv2.error as e:
        raise InputError(f"{shown}: cannot decode the file as an image ({_cv_reason(e)})") from None
    if img is None:
        raise InputError(f"{shown}: cannot decode the file as an image")
    return check_image(img, shown)


def encode_image(image: np.ndarray, suffix: str = ".png") -> bytes:
    """The bytes of ``image`` encoded as ``suffix`` (PNG by default)."""
    ok, buf = cv2.imencode(suffix, check_image(image, "image to write"))
    if not ok:
        raise InputError(f"OpenCV cannot encode a {image.shape} {image.dtype} image as {suffix}")
    return buf.tobytes()


def write_image(path: str | os.PathLike, image: np.ndarray) -> Path:
    """Writes ``image`` (encoded by the suffix of ``path``) atomically, for any file name."""
    from .outputs import write_bytes_atomic

    p = Path(os.fsdecode(path))
    write_bytes_atomic(p, encode_image(image, p.suffix or ".png"))
    return p


def check_image(img: np.ndarray | None, name: str = "image") -> np.ndarray:
    """Raises :class:`InputError` for a missing or empty (zero-size) image array."""
    if img is None:
        raise InputError(f"{name}: no image")
    arr = np.asarray(img)
    if arr.size == 0 or arr.ndim < 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InputError(f"{name}: empty image")
    if arr.ndim > 3 or (arr.ndim == 3 and arr.shape[2] not in (1, 3, 4)):
        raise InputError(f"{name}: unsupported image layout {arr.shape}")
    if arr.dtype.kind not in "uif" or arr.dtype.itemsize > 8:
        raise InputError(f"{name}: unsupported pixel type {arr.dtype}")
    return arr


def to_gray(img: np.ndarray) -> np.ndarray:
    """8-bit single-channel view of an image (BGR, BGRA or gray; other depths are rescaled)."""
    if img.dtype != np.uint8:
        img = cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    if img.ndim == 2:
        return img
    if img.shape[2] == 1:
        return img[:, :, 0]
    if img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY)
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)


def to_bgr(img: np.ndarray) -> np.ndarray:
    """8-bit BGR copy of an image, for drawing."""
    if img.dtype != np.uint8:
        img = cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    if img.ndim == 2 or img.shape[2] == 1:
        return cv2.cvtColor(img.reshape(img.shape[0], img.shape[1]), cv2.COLOR_GRAY2BGR)
    if img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    return img.copy()


def _cv_reason(e: cv2.error) -> str:
    text = str(e).strip().splitlines()
    return text[-1].strip() if text else "OpenCV error"


# --------------------------------------------------------------------------------------------
# Inputs
# --------------------------------------------------------------------------------------------


def is_video(path: str | os.PathLike) -> bool:
    return Path(os.fsdecode(path)).suffix.lower() in VIDEO_SUFFIXES


def is_image(path: str | os.PathLike) -> bool:
    return Path(os.fsdecode(path)).suffix.lower() in IMAGE_SUFFIXES


@dataclass
class Inputs:
    """Command-line inputs sorted into work items."""

    images: list[Path]
    videos: list[Path]
    folders: list[Path]  # the folders named on the command line
    problems: list[str]  # inputs that are not there (reported, the run goes on)


def expand_inputs(inputs: Sequence[str | os.PathLike]) -> Inputs:
    """Splits command-line inputs into images, videos and problems.

    A folder contributes its regular image and video files (sorted, not recursive). A file named
    twice is processed once. A path that does not exist is a problem. An existing file with an
    unknown suffix is treated as an image, so that a bad file gets the usual "cannot decode"
    message; a named pipe or device is a problem (it would block or never end).
    """
    out = Inputs([], [], [], [])
    seen: set[str] = set()

    def add(p: Path) -> None:
        key = os.path.realpath(os.fsencode(p)).decode("utf-8", "surrogateescape")
        if key in seen:
            return
        seen.add(key)
        (out.videos if is_video(p) else out.images).append(p)

    for raw in inputs:
        p = Path(os.fsdecode(raw))
        shown = display_path(p)
        try:
            p.stat()
        except FileNotFoundError:
            out.problems.append(f"{shown}: file not found")
            continue
        except OSError as e:
            out.problems.append(f"{shown}: {e.strerror or e}")
            continue
        if p.is_dir():
            out.folders.append(p)
            try:
                entries = sorted(p.iterdir(), key=lambda q: os.fsencode(q.name))
            except OSError as e:
                out.problems.append(f"{shown}: cannot list the folder ({e.strerror or e})")
                continue
            found = [q for q in entries if (is_image(q) or is_video(q)) and q.is_file()]
            if not found:
                out.problems.append(f"{shown}: folder contains no image or video files")
            for q in found:
                add(q)
        elif p.is_file():
            add(p)
        else:
            out.problems.append(f"{shown}: not a regular file (a pipe, socket or device)")
    return out


# --------------------------------------------------------------------------------------------
# Video
# --------------------------------------------------------------------------------------------


@contextlib.contextmanager
def _utf8_alias(path: Path) -> Iterator[str]:
    """A UTF-8 name OpenCV can open for ``path``: the path itself, or a symbolic link to it in
    a private temporary folder."""
    if is_utf8_path(path):
        yield str(path)
        return
    folder = tempfile.mkdtemp(prefix="planarpose-")
    try:
        suffix = path.suffix.lower() if path.suffix.lower() in VIDEO_SUFFIXES else ".video"
        alias = os.path.join(folder, "input" + suffix)
        try:
            os.symlink(os.path.abspath(os.fsencode(path)), os.fsencode(alias))
        except OSError as e:
            raise InputError(
                f"{display_path(path)}: the file name is not UTF-8 and no alias could be made ({e.strerror or e}); rename it"
            ) from None
        yield alias
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def iter_video(
    path: str | os.PathLike, *, step: int = 1, start: int = 0, max_frames: int | None = None
) -> Iterator[tuple[int, np.ndarray]]:
    """Yields (frame_index, image) from a video file; raises :class:`InputError` if unreadable."""
    p = Path(os.fsdecode(path))
    shown = display_path(p)
    if not p.exists():
        raise InputError(f"{shown}: file not found")
    if not p.is_file():
        raise InputError(f"{shown}: not a regular file")
    if step < 1 or start < 0 or (max_frames is not None and max_frames < 1):
        raise InputError(f"{shown}: step must be >= 1, start >= 0 and max_frames >= 1")
    with _utf8_alias(p) as name:
        cap = cv2.VideoCapture(name)
        if not cap.isOpened():
            cap.release()
            raise InputError(f"{shown}: cannot open the file as a video")
        try:
            index = 0
            yielded = 0
            any_frame = False
            while True:
                ok, frame = cap.read()
                if not ok:
                    break
                any_frame = True
                if index >= start and (index - start) % step == 0:
                    yield index, frame
                    yielded += 1
                    if max_frames is not None and yielded >= max_frames:
                        break
                index += 1
            if not any_frame:
                raise InputError(f"{shown}: the video has no readable frames")
        finally:
            cap.release()


def video_frame_count(path: str | os.PathLike) -> int | None:
    """The frame count the container declares (None when unknown or unreadable)."""
    p = Path(os.fsdecode(path))
    try:
        with _utf8_alias(p) as name:
            cap = cv2.VideoCapture(name)
            try:
                n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
            finally:
                cap.release()
    except InputError:
        return None
    return n if n > 0 else None


class VideoOutput:
    """An MJPG AVI written frame by frame to a temporary UTF-8 name, moved to ``path`` by
    :meth:`close` (so a run killed midway never leaves a truncated file under the final name)."""

    def __init__(self, path: str | os.PathLike, fps: float = 25.0):
        self.path = Path(os.fsdecode(path))
        self.fps = float(fps)
        self._folder: str | None = None
        self._writer: Any = None
        self._temp: str = ""
        self.frames = 0

    def write(self, frame: np.ndarray) -> None:
        frame = to_bgr(check_image(frame, "video frame"))
        if self._writer is None:
            self._folder = tempfile.mkdtemp(prefix="planarpose-")
            self._temp = os.path.join(self._folder, "video.avi")
            h, w = frame.shape[:2]
            self._writer = cv2.VideoWriter(self._temp, cv2.VideoWriter.fourcc(*"MJPG"), self.fps, (w, h))
            if not self._writer.isOpened():
                self.abort()
                raise InputError(f"{display_path(self.path)}: OpenCV cannot write an MJPG video")
        self._writer.write(frame)
        self.frames += 1

    def close(self) -> Path | None:
        """Finishes the file and moves it into place; None when no frame was written."""
        if self._writer is None:
            return None
        self._writer.release()
        self._writer = None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.replace(self._temp, self.path)
        except OSError:  # the temporary folder is on another file system: copy, then rename
            partial = self.path.with_name(f".{self.path.name}.{os.getpid()}.partial")
            shutil.copyfile(self._temp, partial)
            os.replace(partial, self.path)
        self.abort()
        return self.path

    def abort(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        if self._folder is not None:
            shutil.rmtree(self._folder, ignore_errors=True)
            self._folder = None
