"""Inputs, outputs and run bookkeeping shared by the application commands.

* :func:`load_image` reads one image and raises :class:`InputError` with a clear message when the
  file is missing, unreadable or empty.
* :func:`expand_inputs` turns an image, a folder or a video into work items.
* :func:`to_jsonable` / :func:`dumps` serialise the plain-data records (dataclasses, numpy arrays)
  to JSON; non-finite floats become ``null``.
* :class:`OutputSink` writes every finished item at once (per-item JSON file, JSON Lines log, CSV
  rows, annotated image), so an interrupted run keeps everything it has finished.
* :func:`run_parallel` / :func:`ordered_parallel` run work over a thread pool (OpenCV and the
  planarpose extension release the GIL) with a tqdm progress bar on standard error.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import sys
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Sequence, TextIO, TypeVar

import cv2
import numpy as np

T = TypeVar("T")
R = TypeVar("R")

IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm", ".pbm", ".gif"})
VIDEO_SUFFIXES = frozenset({".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm", ".mpg", ".mpeg", ".wmv"})


class InputError(Exception):
    """A problem with one input item (unreadable file, empty image, no target found).

    The run reports it for that item and goes on with the others.
    """


# --------------------------------------------------------------------------------------------
# Reading inputs
# --------------------------------------------------------------------------------------------


def load_image(path: str | os.PathLike, *, grayscale: bool = False) -> np.ndarray:
    """Reads an image file; raises :class:`InputError` if it is missing, unreadable or empty."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: file not found")
    if not p.is_file():
        raise InputError(f"{p}: not a regular file")
    if p.stat().st_size == 0:
        raise InputError(f"{p}: empty file")
    data = np.fromfile(str(p), dtype=np.uint8)
    flags = cv2.IMREAD_GRAYSCALE if grayscale else cv2.IMREAD_COLOR
    img = cv2.imdecode(data, flags)
    if img is None:
        raise InputError(f"{p}: cannot decode the file as an image")
    check_image(img, str(p))
    return img


def check_image(img: np.ndarray | None, name: str = "image") -> np.ndarray:
    """Raises :class:`InputError` for a missing or empty (zero-size) image array."""
    if img is None:
        raise InputError(f"{name}: no image")
    arr = np.asarray(img)
    if arr.size == 0 or arr.ndim < 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InputError(f"{name}: empty image")
    if arr.ndim == 3 and arr.shape[2] not in (1, 3, 4):
        raise InputError(f"{name}: unsupported channel count {arr.shape[2]}")
    return arr


def to_gray(img: np.ndarray) -> np.ndarray:
    """8-bit single-channel view of an image (BGR, BGRA or gray; 16-bit is rescaled)."""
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


def is_video(path: str | os.PathLike) -> bool:
    return Path(path).suffix.lower() in VIDEO_SUFFIXES


def is_image(path: str | os.PathLike) -> bool:
    return Path(path).suffix.lower() in IMAGE_SUFFIXES


def expand_inputs(inputs: Sequence[str | os.PathLike]) -> tuple[list[Path], list[Path], list[str]]:
    """Splits command-line inputs into (images, videos, problems).

    A folder contributes its image files (sorted, not recursive) and its videos. A path that does
    not exist is a problem (reported, the run goes on). An existing file with an unknown suffix is
    treated as an image, so that a bad file gets the usual "cannot decode" message.
    """
    images: list[Path] = []
    videos: list[Path] = []
    problems: list[str] = []
    for raw in inputs:
        p = Path(raw)
        if p.is_dir():
            entries = sorted(q for q in p.iterdir() if q.is_file())
            found = [q for q in entries if is_image(q) or is_video(q)]
            if not found:
                problems.append(f"{p}: folder contains no image or video files")
            for q in found:
                (videos if is_video(q) else images).append(q)
        elif p.exists():
            (videos if is_video(p) else images).append(p)
        else:
            problems.append(f"{p}: file not found")
    return images, videos, problems


def iter_video(
    path: str | os.PathLike, *, step: int = 1, start: int = 0, max_frames: int | None = None
) -> Iterator[tuple[int, np.ndarray]]:
    """Yields (frame_index, image) from a video file; raises :class:`InputError` if unreadable."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: file not found")
    cap = cv2.VideoCapture(str(p))
    if not cap.isOpened():
        raise InputError(f"{p}: cannot open the file as a video")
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
            raise InputError(f"{p}: the video has no readable frames")
    finally:
        cap.release()


def video_frame_count(path: str | os.PathLike) -> int | None:
    cap = cv2.VideoCapture(str(path))
    try:
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
    finally:
        cap.release()
    return n if n > 0 else None


# --------------------------------------------------------------------------------------------
# JSON
# --------------------------------------------------------------------------------------------


def to_jsonable(obj: Any) -> Any:
    """Plain JSON data from records: dataclasses -> dicts, numpy -> lists, non-finite -> None."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        if hasattr(obj, "to_dict"):
            return to_jsonable(obj.to_dict())
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dumps(obj: Any, *, indent: int | None = None) -> str:
    return json.dumps(to_jsonable(obj), indent=indent, allow_nan=False)


# --------------------------------------------------------------------------------------------
# Messages and progress
# --------------------------------------------------------------------------------------------


class Reporter:
    """Messages to standard error that do not break the tqdm progress bar; counts failures."""

    def __init__(self, prog: str = "planarpose", stream: TextIO | None = None, quiet: bool = False):
        self.prog = prog
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.failures = 0
        self.successes = 0
        self.messages: list[str] = []

    def _write(self, text: str) -> None:
        try:
            from tqdm import tqdm

            tqdm.write(text, file=self.stream)
        except ImportError:  # pragma: no cover - tqdm is a dependency
            print(text, file=self.stream)

    def error(self, message: str) -> None:
        self.failures += 1
        self.messages.append(message)
        self._write(f"{self.prog}: error: {message}")

    def warning(self, message: str) -> None:
        self.messages.append(message)
        if not self.quiet:
            self._write(f"{self.prog}: warning: {message}")

    def info(self, message: str) -> None:
        if not self.quiet:
            self._write(f"{self.prog}: {message}")

    def ok(self) -> None:
        self.successes += 1

    @property
    def exit_code(self) -> int:
        """0 when every item succeeded, 1 when any failed (including "nothing processed")."""
        return 1 if self.failures or self.successes == 0 else 0


def progress(total: int | None, desc: str, enabled: bool | None = None):
    """A tqdm bar on stderr (``enabled=None``: only when stderr is a terminal)."""
    from tqdm import tqdm

    disable = None if enabled is None else (not enabled)
    return tqdm(total=total, desc=desc, file=sys.stderr, disable=disable, unit="item", dynamic_ncols=True, leave=False)


def default_workers() -> int:
    return max(1, min(32, os.cpu_count() or 1))


def run_parallel(
    func: Callable[[T], R],
    items: Sequence[T],
    *,
    workers: int | None = None,
    desc: str = "",
    show_progress: bool | None = None,
) -> Iterator[tuple[T, R | None, BaseException | None]]:
    """Runs ``func`` over ``items`` on a thread pool; yields (item, result, error) as each finishes.

    Errors are returned, not raised, so one bad item never stops the run.
    """
    workers = workers or default_workers()
    with progress(len(items), desc, show_progress) as bar:
        if workers <= 1 or len(items) <= 1:
            for it in items:
                try:
                    res, err = func(it), None
                except Exception as e:
                    res, err = None, e
                bar.update(1)
                yield it, res, err
            return
        with ThreadPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(func, it): it for it in items}
            try:
                for fut in as_completed(futures):
                    err = fut.exception()
                    bar.update(1)
                    yield futures[fut], (None if err else fut.result()), err
            finally:
                for fut in futures:
                    fut.cancel()


def ordered_parallel(
    func: Callable[[T], R],
    items: Iterable[T],
    *,
    workers: int | None = None,
    total: int | None = None,
    desc: str = "",
    show_progress: bool | None = None,
    window: int | None = None,
) -> Iterator[tuple[T, R | None, BaseException | None]]:
    """Like :func:`run_parallel` but over a stream, yielding results in input order.

    At most ``window`` items are in flight (default 2 × workers), so a long video is never held
    in memory.
    """
    workers = workers or default_workers()
    window = window or 2 * workers
    with progress(total, desc, show_progress) as bar:
        if workers <= 1:
            for it in items:
                try:
                    res, err = func(it), None
                except Exception as e:
                    res, err = None, e
                bar.update(1)
                yield it, res, err
            return
        pending: deque[tuple[T, Future]] = deque()
        with ThreadPoolExecutor(max_workers=workers) as pool:
            try:
                for it in items:
                    pending.append((it, pool.submit(func, it)))
                    while len(pending) >= window:
                        yield _pop_done(pending, bar)
                while pending:
                    yield _pop_done(pending, bar)
            finally:
                for _, fut in pending:
                    fut.cancel()


def _pop_done(pending, bar):
    it, fut = pending.popleft()
    err = fut.exception()
    bar.update(1)
    return it, (None if err else fut.result()), err


# --------------------------------------------------------------------------------------------
# Outputs
# --------------------------------------------------------------------------------------------


def item_stem(source: str | os.PathLike, frame: int | None = None) -> str:
    stem = Path(source).stem or "item"
    return stem if frame is None else f"{stem}_{frame:06d}"


class OutputSink:
    """Writes each finished item immediately.

    With ``out_dir``: ``<stem>.json`` per item, ``records.jsonl`` (one line per item), a CSV of
    flat rows (``<csv_name>``) and annotated images. With ``json_stream``: the records to that
    stream, either as one JSON document (a single object for a single item, an array otherwise,
    written incrementally) or as JSON Lines (``lines=True``, for video streams). Every write is
    flushed.
    """

    def __init__(
        self,
        out_dir: str | os.PathLike | None = None,
        *,
        json_stream: TextIO | None = None,
        lines: bool = False,
        single: bool = False,
        csv_name: str = "poses.csv",
        csv_fields: Sequence[str] | None = None,
        per_item_json: bool = True,
    ):
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.json_stream = json_stream
        self.lines = lines
        self.single = single
        self.per_item_json = per_item_json
        self._count = 0
        self._jsonl = None
        self._csv_file = None
        self._csv = None
        self._csv_fields = list(csv_fields) if csv_fields else None
        if self.out_dir is not None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            # The sink writes each record as it arrives and is closed by close(): a long-lived handle.
            self._jsonl = open(self.out_dir / "records.jsonl", "w", encoding="utf-8")  # noqa: SIM115
            if self._csv_fields:
                self._csv_file = open(self.out_dir / csv_name, "w", newline="", encoding="utf-8")  # noqa: SIM115
                self._csv = csv.DictWriter(self._csv_file, fieldnames=self._csv_fields, extrasaction="ignore")
                self._csv.writeheader()
                self._csv_file.flush()

    def write(
        self, record: Any, *, stem: str | None = None, rows: Iterable[dict] = (), image: np.ndarray | None = None
    ) -> None:
        data = to_jsonable(record)
        text = json.dumps(data, allow_nan=False)
        if self.out_dir is not None:
            if stem is not None and self.per_item_json:
                (self.out_dir / f"{stem}.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
            if image is not None and stem is not None:
                cv2.imwrite(str(self.out_dir / f"{stem}.png"), image)
            self._jsonl.write(text + "\n")
            self._jsonl.flush()
            if self._csv is not None:
                for row in rows:
                    self._csv.writerow({k: _csv_value(v) for k, v in row.items()})
                self._csv_file.flush()
        if self.json_stream is not None:
            if self.lines:
                self.json_stream.write(text + "\n")
            elif self.single:
                self.json_stream.write(json.dumps(data, indent=2) + "\n")
            else:
                self.json_stream.write(("[\n" if self._count == 0 else ",\n") + text)
            self.json_stream.flush()
        self._count += 1

    def write_image(self, name: str, image: np.ndarray) -> Path | None:
        if self.out_dir is None:
            return None
        path = self.out_dir / name
        cv2.imwrite(str(path), image)
        return path

    def close(self) -> None:
        if self.json_stream is not None and not self.lines and not self.single:
            self.json_stream.write("[]\n" if self._count == 0 else "\n]\n")
            self.json_stream.flush()
        for f in (self._jsonl, self._csv_file):
            if f is not None:
                f.close()
        self._jsonl = self._csv_file = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _csv_value(v: Any) -> Any:
    v = to_jsonable(v)
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.10g}"
    if isinstance(v, list):
        return " ".join(f"{x:.10g}" if isinstance(x, float) else str(x) for x in np.ravel(v))
    return v
