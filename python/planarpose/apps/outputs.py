"""Outputs of the application commands: JSON records, CSV rows, output names, messages.

* :func:`to_jsonable` / :func:`json_record` / :func:`dumps`: plain JSON from the records
  (dataclasses, numpy arrays). JSON has no infinity or NaN, so a non-finite number is written
  ``null`` and the record gains a ``non_finite`` object mapping the JSON Pointer of each such
  value to ``"inf"``, ``"-inf"`` or ``"nan"`` (e.g. ``{"/markers/0/ambiguity": "inf"}``: the best
  candidate fits exactly, so rms2/rms1 is unbounded). The output is always valid, ASCII JSON.
* :class:`OutputPlan`: the output names of a run. An input's outputs are named after its path
  relative to the deepest folder holding every input, extension kept (``a/x.png`` →
  ``a/x.png.json``, ``a/x.png.png``), so two inputs never share an output name (``x.png`` and
  ``x.jpg``, or ``a/x.png`` and ``b/x.png``). The plan refuses an output folder that is an input
  folder (its outputs would become inputs of the next run) or a file, and never writes over an
  input file.
* :class:`OutputSink`: the run-wide files — ``records.jsonl`` (one JSON record per line) and a
  CSV with one column per value — and the records on standard output. Rows come in input
  order, so the files are identical from run to run.
* :class:`Reporter`: messages on standard error that do not break the progress bar.

Per-item files are written atomically (a temporary name, then a rename), so an interrupted run
never leaves a truncated output under its final name.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import json
import math
import os
import sys
import threading
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence, TextIO

import numpy as np

from .._files import display_path
from ..cli import CliError

RECORDS_NAME = "records.jsonl"


class OutputError(CliError):
    """An output folder or file that cannot be used (a usage error of the whole run)."""


# --------------------------------------------------------------------------------------------
# JSON
# --------------------------------------------------------------------------------------------


def _pointer_token(key: str) -> str:
    return key.replace("~", "~0").replace("/", "~1")


def to_jsonable(obj: Any, non_finite: dict | None = None, pointer: str = "") -> Any:
    """Plain JSON data from records: dataclasses (or objects with ``to_dict``) → dicts, numpy →
    lists and numbers, paths and undecodable strings → printable text, non-finite floats →
    None (recorded in ``non_finite`` under their JSON Pointer when a dict is given)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        if hasattr(obj, "to_dict"):
            return to_jsonable(obj.to_dict(), non_finite, pointer)
        return {
            f.name: to_jsonable(getattr(obj, f.name), non_finite, f"{pointer}/{_pointer_token(f.name)}")
            for f in dataclasses.fields(obj)
            if not f.name.startswith("_")
        }
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v, non_finite, f"{pointer}/{_pointer_token(str(k))}") for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v, non_finite, f"{pointer}/{i}") for i, v in enumerate(obj)]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist(), non_finite, pointer)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        if math.isfinite(f):
            return f
        if non_finite is not None:
            non_finite[pointer] = "nan" if math.isnan(f) else ("inf" if f > 0 else "-inf")
        return None
    if isinstance(obj, (Path, bytes)):
        return display_path(obj)
    if isinstance(obj, str):
        try:
            obj.encode("utf-8")
        except UnicodeEncodeError:  # surrogate escapes of a non-UTF-8 file name
            return _printable(obj)
    return obj


def _printable(s: str) -> str:
    """``s`` with surrogate escapes (undecodable bytes of a file name) shown as ``\\xNN``."""
    try:
        return s.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    except UnicodeEncodeError:  # a lone surrogate that is not an escaped byte
        return s.encode("utf-8", "backslashreplace").decode("utf-8")


def json_record(obj: Any) -> Any:
    """:func:`to_jsonable` plus, on a dict with non-finite values, the ``non_finite`` field."""
    non_finite: dict = {}
    data = to_jsonable(obj, non_finite)
    if non_finite and isinstance(data, dict):
        data["non_finite"] = non_finite
    return data


def dumps(obj: Any, *, indent: int | None = None) -> str:
    """One valid JSON document (ASCII, no NaN or infinity) of a record."""
    return json.dumps(json_record(obj), indent=indent, allow_nan=False)


# --------------------------------------------------------------------------------------------
# CSV
# --------------------------------------------------------------------------------------------

AXES = ("x", "y", "z")


def vector_cells(prefix: str, values: Any, axes: Sequence[str] = AXES) -> dict:
    """``{prefix_x: v0, prefix_y: v1, prefix_z: v2}`` (empty cells when ``values`` is None)."""
    if values is None:
        return {f"{prefix}_{a}": None for a in axes}
    return {f"{prefix}_{a}": v for a, v in zip(axes, values)}


def vector_columns(prefix: str, axes: Sequence[str] = AXES) -> list[str]:
    return [f"{prefix}_{a}" for a in axes]


#: Columns of an image's final (refined) pose and of the IPPE+HO pose it started from.
REFINED_POSE_COLUMNS = (
    vector_columns("rvec")
    + vector_columns("t")
    + ["rms"]
    + vector_columns("ippe_rvec")
    + vector_columns("ippe_t")
    + ["ippe_rms", "ambiguity"]
)


def refined_pose_cells(record: dict) -> dict:
    """The :data:`REFINED_POSE_COLUMNS` of a record (JSON form) with ``refined``, ``candidates``
    (best first) and ``ambiguity``."""
    final = record["refined"] or record["candidates"][0]
    ippe = record["candidates"][0]
    return {
        **vector_cells("rvec", final["rvec"]),
        **vector_cells("t", final["t"]),
        "rms": final["rms"],
        **vector_cells("ippe_rvec", ippe["rvec"]),
        **vector_cells("ippe_t", ippe["t"]),
        "ippe_rms": ippe["rms"],
        "ambiguity": record["ambiguity"],
    }


def csv_cell(v: Any) -> str:
    """A CSV cell: shortest exact float, lower-case booleans, empty for null."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    if isinstance(v, (list, tuple, dict)):
        raise TypeError("a CSV cell holds one value")
    return str(v)


# --------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Writes ``data`` to a temporary name beside ``path``, then renames it into place (which
    replaces a link at ``path`` rather than writing through it)."""
    path = Path(path)
    temp = path.with_name(f".{path.name}.{os.getpid()}-{threading.get_ident()}.tmp")
    try:
        with open(temp, "wb") as f:
            f.write(data)
        os.replace(temp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temp)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    write_bytes_atomic(path, text.encode("utf-8"))


def _real(path: Any) -> bytes:
    return os.path.realpath(os.fsencode(path))


class OutputPlan:
    """Output names and the safety checks of one run (see the module documentation).

    ``out_dir`` None means no output folder (records only on standard output). ``items``: every
    input image and video. ``folders``: input folders given on the command line.
    ``protected``: every other file the run reads (camera, board, template...). ``reserved``:
    the run-wide file names (``records.jsonl``, the CSV, plots).
    """

    def __init__(
        self,
        out_dir: str | os.PathLike | None,
        items: Sequence[Path],
        *,
        folders: Sequence[Path] = (),
        protected: Iterable[Any] = (),
        reserved: Iterable[str] = (),
    ):
        self.out_dir = None if out_dir is None else Path(os.fsdecode(out_dir))
        self._inputs = {_real(p) for p in list(items) + [q for q in protected if q is not None]}
        self._claimed: dict[str, str] = {}
        self._lock = threading.Lock()
        parents = [os.path.dirname(os.path.abspath(os.fsencode(p))) for p in items]
        self._root = os.path.commonpath(parents) if parents else b""
        if self.out_dir is None:
            return
        shown = display_path(self.out_dir)
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise OutputError(f"--out {shown} is a file, not a folder")
        for folder in folders:
            if self.out_dir.exists() and os.path.samefile(os.fsencode(folder), os.fsencode(self.out_dir)):
                raise OutputError(
                    f"--out {shown} is the input folder {display_path(folder)}: its outputs would be read as "
                    "inputs next time; write them to another folder"
                )
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OutputError(f"cannot create the output folder {shown}: {e.strerror or e}") from None
        for name in reserved:
            self._claimed[name] = "a summary file of this run"

    def stem(self, item: Path) -> str:
        """The output name of an input, relative to the output folder, without a suffix: its
        path below the deepest common folder of all inputs, extension kept."""
        rel = os.path.relpath(os.path.abspath(os.fsencode(item)), self._root or b"/")
        return os.fsdecode(rel).replace(os.sep, "/")

    def path(self, stem: str, suffix: str, owner: str) -> Path:
        """Claims ``stem + suffix`` for ``owner`` and returns its path (creating folders).

        Raises :class:`~planarpose.apps.media.InputError` if another item already claimed
        the name, or if the file is one of the run's inputs."""
        from .media import InputError

        if self.out_dir is None:
            raise OutputError("no output folder")
        name = stem + suffix
        with self._lock:
            previous = self._claimed.get(name)
            if previous is not None and previous != owner:
                raise InputError(f"{owner}: its output name {name} is already taken by {previous}; rename the input")
            self._claimed[name] = owner
        target = self.out_dir / name
        entry = os.path.join(_real(target.parent), os.fsencode(target.name))
        if entry in self._inputs or (target.exists() and _real(target) in self._inputs):
            raise InputError(f"{owner}: refusing to write {display_path(target)}, which is an input of this run")
        target.parent.mkdir(parents=True, exist_ok=True)
        return target

    def existing(self, stem: str, suffix: str) -> Path | None:
        """The path of an already written output (for --skip-existing), or None."""
        if self.out_dir is None:
            return None
        p = self.out_dir / (stem + suffix)
        return p if p.is_file() else None


class OutputSink:
    """The run-wide outputs: ``records.jsonl`` and the CSV in the output folder, and the records
    on ``json_stream`` — one JSON document (a single object for a single item, an array
    otherwise, written incrementally) or JSON Lines (``lines=True``). ``csv_rows`` turns one JSON
    record into its CSV rows (so records replayed from an earlier run give the same rows).
    Every write is flushed."""

    def __init__(
        self,
        out_dir: Path | None,
        *,
        json_stream: TextIO | None = None,
        lines: bool = False,
        single: bool = False,
        csv_name: str | None = None,
        csv_fields: Sequence[str] = (),
        csv_rows: Callable[[dict], list[dict]] | None = None,
    ):
        self.out_dir = out_dir
        self.json_stream = json_stream
        self.lines = lines
        self.single = single
        self._count = 0
        self._jsonl: TextIO | None = None
        self._csv_file: TextIO | None = None
        self._csv: csv.DictWriter | None = None
        self._csv_rows = csv_rows
        if out_dir is not None:
            # Long-lived handles: every record is written as it arrives, closed by close().
            self._jsonl = open(out_dir / RECORDS_NAME, "w", encoding="utf-8")  # noqa: SIM115
            if csv_name and csv_rows is not None:
                self._csv_file = open(out_dir / csv_name, "w", newline="", encoding="utf-8")  # noqa: SIM115
                self._csv = csv.DictWriter(self._csv_file, fieldnames=list(csv_fields), extrasaction="raise")
                self._csv.writeheader()
                self._csv_file.flush()

    def emit(self, data: dict) -> None:
        """Writes one JSON record (as made by :func:`json_record`) everywhere it goes."""
        text = json.dumps(data, allow_nan=False)
        if self._jsonl is not None:
            self._jsonl.write(text + "\n")
            self._jsonl.flush()
        if self._csv is not None and self._csv_file is not None and self._csv_rows is not None:
            for row in self._csv_rows(data):
                self._csv.writerow({k: csv_cell(v) for k, v in row.items()})
            self._csv_file.flush()
        if self.json_stream is not None:
            if self.lines:
                self.json_stream.write(text + "\n")
            elif self.single:
                self.json_stream.write(json.dumps(data, indent=2, allow_nan=False) + "\n")
            else:
                self.json_stream.write(("[\n" if self._count == 0 else ",\n") + text)
            self.json_stream.flush()
        self._count += 1

    def close(self) -> None:
        try:
            if self.json_stream is not None and not self.lines and not self.single:
                self.json_stream.write("[]\n" if self._count == 0 else "\n]\n")
                self.json_stream.flush()
        finally:
            for f in (self._jsonl, self._csv_file):
                if f is not None:
                    f.close()
            self._jsonl = self._csv_file = self._csv = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if exc[0] is not None and issubclass(exc[0], BrokenPipeError):
            self.json_stream = None  # the reader left: nothing more to say there
        self.close()
        return False


# --------------------------------------------------------------------------------------------
# Messages
# --------------------------------------------------------------------------------------------


class Reporter:
    """Messages to standard error that do not break the tqdm progress bar; counts outcomes."""

    def __init__(self, prog: str = "planarpose", stream: TextIO | None = None, quiet: bool = False):
        self.prog = prog
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.failures = 0
        self.successes = 0
        self.skipped = 0
        self.messages: list[str] = []

    def _write(self, text: str) -> None:
        try:
            from tqdm import tqdm  # type: ignore[import-untyped]

            tqdm.write(text, file=self.stream)
        except ImportError:  # pragma: no cover - tqdm is a dependency of the [cv] extra
            print(text, file=self.stream)

    def error(self, message: str) -> None:
        self.failures += 1
        self.messages.append(message)
        self._write(f"{self.prog}: error: {_printable(message)}")

    def warning(self, message: str) -> None:
        self.messages.append(message)
        if not self.quiet:
            self._write(f"{self.prog}: warning: {_printable(message)}")

    def info(self, message: str) -> None:
        if not self.quiet:
            self._write(f"{self.prog}: {_printable(message)}")

    def ok(self) -> None:
        self.successes += 1

    def summary(self) -> None:
        """One line of counts when the run had several items and something failed or was skipped."""
        if self.successes + self.failures > 1 and (self.failures or self.skipped):
            skipped = f", {self.skipped} skipped (outputs complete)" if self.skipped else ""
            self.info(f"{self.successes} succeeded, {self.failures} failed{skipped}")

    @property
    def exit_code(self) -> int:
        """0 when every item succeeded, 1 when any failed (including "nothing processed")."""
        return 1 if self.failures or self.successes == 0 else 0
