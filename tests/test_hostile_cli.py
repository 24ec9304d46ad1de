"""Hostile inputs against every command and the file readers (issue 8, items 7-11 and 13).

Each case runs the real ``planarpose`` command in a subprocess and asserts: the expected exit
code (2 for a usage error: a bad camera, board, dictionary, CSV, option or output folder; 1 when
an input item fails and the run goes on); every standard-error line is a ``planarpose ...:``
message, a usage error is exactly one line, and the message names the problem; no traceback, no
crash by signal (the segmentation faults of issue 8 item 7); no file created or changed outside
the case's --out folder; and an end within a generous subprocess timeout (a hang detector, not a
speed test). Random garbage files come from a fixed seed, so a failure replays exactly.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from planarpose import PlanarPoseError
from planarpose.camera_io import parse_camera, read_camera_file

cv2 = pytest.importorskip("cv2")
pytestmark = pytest.mark.skipif(
    not hasattr(os, "fork") or not hasattr(os, "mkfifo"), reason="needs POSIX fork and FIFOs"
)

CAMERAS = Path(__file__).resolve().parent / "data" / "cameras"
K = np.array([[700.0, 0, 319.5], [0, 700.0, 239.5], [0, 0, 1]])
HANG_SECONDS = 120  # far beyond any case's normal time: only a hang reaches it
SEED = 20240808


def _render_marker_image(path: Path) -> None:
    from planarpose.apps.boards import BoardSpec
    from planarpose.apps.render import board_scene, look_at_pose, render

    board = BoardSpec("grid", (2, 1), marker_length=0.05, separation=0.01)
    R, t = look_at_pose(0.5, 25.0, 10.0, 0.0, centre=(0.055, 0.025, 0))
    ok, buf = cv2.imencode(".png", render(board_scene(board), K, R, t, (640, 480), rng=np.random.default_rng(5)))
    assert ok
    path.write_bytes(buf.tobytes())


def _render_video(path: Path, frames: int = 4) -> None:
    from planarpose.apps.boards import BoardSpec
    from planarpose.apps.render import board_scene, look_at_pose, render

    scene = board_scene(BoardSpec("grid", (1, 1), marker_length=0.05, separation=0.01))
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (640, 480))
    rng = np.random.default_rng(3)
    for k in range(frames):
        R, t = look_at_pose(0.5, 30.0 - 3 * k, 20.0, 0.0, centre=(0.025, 0.025, 0))
        writer.write(cv2.cvtColor(render(scene, K, R, t, (640, 480), rng=rng), cv2.COLOR_GRAY2BGR))
    writer.release()


@pytest.fixture(scope="module")
def ws(tmp_path_factory) -> Path:
    """A workspace of good and hostile input files, shared by the cases (never modified by them)."""
    w = tmp_path_factory.mktemp("hostile")
    (w / "cam.json").write_text(json.dumps({"camera_matrix": K.tolist(), "distortion_coefficients": [0, 0, 0, 0, 0]}))
    _render_marker_image(w / "good.png")
    _render_video(w / "clip.avi")
    (w / "photos").mkdir()
    (w / "photos" / "good.png").write_bytes((w / "good.png").read_bytes())
    (w / "template.png").write_bytes((w / "good.png").read_bytes())
    # Points for solve: an exact view of a plane, and broken variants.
    rng = np.random.default_rng(SEED)
    obj = np.c_[rng.uniform(-1, 1, (8, 2)), np.zeros(8)]
    X = obj + [0, 0, 6.0]
    img = X[:, :2] / X[:, 2:] @ K[:2, :2].T + K[:2, 2]
    (w / "obj.csv").write_text("x,y,z\n" + "\n".join(",".join(f"{v:.17g}" for v in r) for r in obj) + "\n")
    (w / "img.csv").write_text("\n".join(",".join(f"{v:.17g}" for v in r) for r in img) + "\n")
    (w / "img_bom.csv").write_bytes(b"\xef\xbb\xbf" + (w / "img.csv").read_bytes())
    (w / "img_quoted.csv").write_text('"1.5","2.5"\n' + (w / "img.csv").read_text())
    (w / "img_underscore.csv").write_text("u,v\n1_0,20\n" + (w / "img.csv").read_text())
    (w / "img_nan.csv").write_text((w / "img.csv").read_text() + "nan,1\n")
    (w / "img_ragged.csv").write_text("1,2\n3,4,5\n")
    (w / "img_empty.csv").write_text("# nothing\n")
    (w / "img_binary.csv").write_bytes(bytes(range(256)) * 4)
    # Camera files: malformed entries of every syntax, denial of service, non-files.
    bad = {
        "cam_nonnumeric.json": '{"camera_matrix": [[700, 0, "x"], [0, 700, 239.5], [0, 0, 1]]}',
        "cam_ragged.json": '{"camera_matrix": [[700, 0, 319.5], [0, 700], [0, 0, 1]]}',
        "cam_wrongsize.json": '{"camera_matrix": [700, 0, 319.5, 0, 700, 239.5]}',
        "cam_baddist.json": '{"camera_matrix": [700, 0, 319.5, 0, 700, 239.5, 0, 0, 1], "dist": [0.1, "oops", 0, 0]}',
        "cam_nonnumeric.yml": "camera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n  data: [700, 0, a, 0, 700, 239.5, 0, 0, 1]\n",
        "cam_wrongsize.yml": "camera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n  data: [700, 0]\n",
        "cam_ragged.yml": "camera_matrix: [[700, 0, 319.5], [0, 700], [0, 0, 1]]\n",
        "cam_tag.yml": "camera_matrix: !!python/object/apply:os.system [echo]\n",
        "cam_nonnumeric.xml": "<opencv_storage><camera_matrix type_id='opencv-matrix'><rows>3</rows><cols>3</cols>"
        "<dt>d</dt><data>700 0 x 0 700 239.5 0 0 1</data></camera_matrix></opencv_storage>",
        "cam_wrongsize.xml": "<opencv_storage><camera_matrix type_id='opencv-matrix'><rows>3</rows><cols>3</cols>"
        "<dt>d</dt><data>700 0 0</data></camera_matrix></opencv_storage>",
        "cam_bomb.yml": 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
        + "".join(f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi"))
        + "camera_matrix: *i\n",
        "cam_unclosed.yml": ("m: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1\n") * 30000,
        "cam_deep.json": '{"K": ' + "[" * 50000 + "]" * 50000 + "}",
        "cam_text.yml": "this is not a calibration file\n",
        "cam_fov.txt": "1 FOV 640 480 300 301 320 240 0.9\n",
    }
    for name, text in bad.items():
        (w / name).write_text(text)
    (w / "cam_binary.yml").write_bytes(bytes(rng.integers(0, 256, 4096, dtype=np.uint8)))
    (w / "cam_big.yml").write_bytes(b"#" * (5 << 20))
    for name, size in (("board_big.yml", 2 << 20), ("img_big.csv", 300 << 20), ("big.png", 1100 << 20)):
        with open(w / name, "wb") as f:  # sparse: the size caps are checked before reading
            f.truncate(size)
    (w / "cam_dir").mkdir()
    os.mkfifo(w / "fifo")
    os.mkfifo(w / "fifo.yml")
    # Boards and dictionaries.
    boards = {
        "board_tag.yml": "type: !!python/name:os.system grid\nsize: [2, 1]\nmarker_length: 0.05\nseparation: 0.01\n",
        "board_types.yml": "type: grid\nsize: 5x7\nmarker_length: 0.05\nseparation: 0.01\n",
        "board_strlen.yml": "type: grid\nsize: [2, 1]\nmarker_length: '0.05'\nseparation: 0.01\n",
        "board_legacy.yml": "type: charuco\nsize: [5, 7]\nsquare_length: 0.04\nmarker_length: 0.02\nlegacy: yes\n",
        "board_huge.yml": "type: grid\nsize: [100000, 100000]\nmarker_length: 0.04\nseparation: 0.01\n",
        "board_unknown.json": '{"type": "grid", "size": [2, 1], "marker_length": 0.05, "separation": 0.01, "colour": 1}',
        "board_bool.json": '{"type": "grid", "size": [true, 1], "marker_length": 0.05, "separation": 0.01}',
        "dict_bad.yml": "nmarkers: 2\nmarkersize: 4\nmarker_0: '0101010101010101'\nmarker_1: '01x1'\n",
        "dict_huge.yml": "nmarkers: 100000000\nmarkersize: 4\n",
    }
    for name, text in boards.items():
        (w / name).write_text(text)
    # Images that fail one by one.
    (w / "empty.png").write_bytes(b"")
    (w / "garbage.png").write_bytes(bytes(rng.integers(0, 256, 2048, dtype=np.uint8)))
    (w / "bomb.png").write_bytes(_png_header(100_000, 100_000))
    (w / "garbage.avi").write_bytes(bytes(rng.integers(0, 256, 4096, dtype=np.uint8)))
    (w / "blank.png").write_bytes(cv2.imencode(".png", np.full((60, 80), 200, np.uint8))[1].tobytes())
    # A file name that is not UTF-8 (POSIX names are bytes).
    os.link(w / "good.png", os.fsencode(w) + b"/g\xff\xfe.png")
    os.link(w / "clip.avi", os.fsencode(w) + b"/v\xff.avi")
    return w


def _png_header(width: int, height: int) -> bytes:
    """A PNG whose header claims a huge image (a decompression bomb in miniature)."""
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


def _snapshot(root: Path, skip: Path | None) -> dict:
    out = {}
    for dirpath, dirnames, filenames in os.walk(os.fsencode(root)):
        if skip is not None:
            dirnames[:] = [d for d in dirnames if os.path.join(dirpath, d) != os.fsencode(skip)]
        for name in filenames:
            p = os.path.join(dirpath, name)
            st = os.lstat(p)
            digest = None
            if os.path.isfile(p) and not os.path.islink(p) and st.st_size < (1 << 22):
                with open(p, "rb") as f:
                    digest = hashlib.sha256(f.read()).hexdigest()
            out[p] = (st.st_size, st.st_mtime_ns, digest)
    return out


@dataclass
class Case:
    id: str
    argv: list  # "{ws}" is replaced by the workspace, "{out}" by the case's output folder
    code: int
    message: str  # a fragment of the error line (usage errors) or of one of the lines
    one_line: bool = True
    check: Callable[[Path, Path], None] | None = field(default=None, repr=False)


def _case(id, argv, code=2, message="", **kw) -> Case:
    return Case(id, argv.split() if isinstance(argv, str) else argv, code, message, **kw)


M = "markers {ws}/good.png --camera {ws}/cam.json --marker-length 0.05"
CH = "chessboard {ws}/good.png --camera {ws}/cam.json"
TR = "track {ws}/clip.avi --camera {ws}/cam.json --marker-length 0.05"
TP = "template {ws}/template.png {ws}/good.png --camera {ws}/cam.json --template-size 100 80"
SV = "solve --camera {ws}/cam.json --object {ws}/obj.csv --image {ws}/img.csv"


def _no_outputs_written(ws: Path, out: Path) -> None:
    """Only the run-wide files, empty of records."""
    assert sorted(p.name for p in out.iterdir()) == ["markers.csv", "records.jsonl"]
    assert (out / "records.jsonl").read_text() == ""


CASES = [
    # Camera files (item 9, 10): the same refusal from every command.
    *[
        _case(
            f"{cmd}-{name}",
            f"{base.replace('{ws}/cam.json', '{ws}/' + name)}" + ("" if cmd == "solve" else " --out {out}"),
            2,
            msg,
        )
        for cmd, base in (("markers", M), ("solve", SV), ("track", TR), ("chessboard", CH), ("template", TP))
        for name, msg in (("cam_nonnumeric.json", "'x' is not a number"), ("cam_bomb.yml", "anchors"))
    ],
    *[
        _case(f"camera-{name}", f"{SV.replace('{ws}/cam.json', '{ws}/' + name)}", 2, msg)
        for name, msg in (
            ("cam_ragged.json", "rows of different lengths"),
            ("cam_wrongsize.json", "must have 9 values"),
            ("cam_baddist.json", r"'oops' is not a number"),
            ("cam_nonnumeric.yml", "'a' is not a number"),
            ("cam_wrongsize.yml", "2 values for a 3x3 matrix"),
            ("cam_ragged.yml", "rows of different lengths"),
            ("cam_tag.yml", "tag !!python/object/apply:os.system is not accepted"),
            ("cam_nonnumeric.xml", "'x' is not a number"),
            ("cam_wrongsize.xml", "3 values for a 3x3 matrix"),
            ("cam_unclosed.yml", "unclosed ["),
            ("cam_deep.json", "nested too deeply"),
            ("cam_text.yml", "tried OpenCV YAML/XML/JSON, ROS camera_info, Kalibr camchain, COLMAP"),
            ("cam_fov.txt", "FOV has no OpenCV equivalent"),
            ("cam_binary.yml", "not a text file"),
            ("cam_big.yml", "more than the 4 MiB accepted"),
            ("cam_dir", "is a folder"),
            ("fifo", "not a regular file"),
            ("missing.yml", "camera file not found"),
        )
    ],
    _case("camera-devzero", SV.replace("{ws}/cam.json", "/dev/zero"), 2, "not a regular file"),
    _case(
        "camera-inline-negative", SV.replace("{ws}/cam.json", "700,-700,320,240"), 2, "focal lengths must be positive"
    ),
    _case("camera-inline-nan", SV.replace("{ws}/cam.json", "700,nan,320,240"), 2, "not a finite number"),
    _case(
        "camera-kalibr-missing",
        f"{SV.replace('{ws}/cam.json', str(CAMERAS / 'kalibr_camchain.yaml'))} --camera-name cam9",
        2,
        "no camera 'cam9'",
    ),
    # Since Camera(model="fisheye") (main 029df80), solve takes a fisheye calibration.
    _case("camera-fisheye-accepted", SV.replace("{ws}/cam.json", str(CAMERAS / "ros_equidistant.yaml")), 0),
    # Point CSVs (item 13).
    _case("csv-quoted", SV.replace("img.csv", "img_quoted.csv"), 2, "quoted number; write it without quotes"),
    _case("csv-underscore", SV.replace("img.csv", "img_underscore.csv"), 2, "digit separators"),
    _case("csv-nan", SV.replace("img.csv", "img_nan.csv"), 2, "not a finite number"),
    _case("csv-ragged", SV.replace("img.csv", "img_ragged.csv"), 2, "expected 2 values per row, got 3"),
    _case("csv-empty", SV.replace("img.csv", "img_empty.csv"), 2, "has no points"),
    _case("csv-binary", SV.replace("img.csv", "img_binary.csv"), 2, "not UTF-8 text"),
    _case("csv-fifo", SV.replace("img.csv", "fifo"), 2, "not a regular file"),
    _case("csv-too-big", SV.replace("img.csv", "img_big.csv"), 2, "more than the 256 MiB accepted"),
    _case("csv-devzero", SV.replace("{ws}/img.csv", "/dev/zero"), 2, "not a regular file"),
    _case("csv-bom-is-fine", SV.replace("img.csv", "img_bom.csv") + " --json", 0, "", one_line=False),
    _case("solve-homography", SV + " --homography xyz", 2, "unknown homography"),
    _case("solve-square-zero", SV + " --square 0", 2, "argument --square: must be > 0"),
    # Options (item 9): counts, radii, ratios, jobs, sizes.
    _case("track-sigma-px-0", TR + " --sigma-px 0", 2, "argument --sigma-px: must be > 0, got 0"),
    _case("track-sigma-deg-neg", TR + " --sigma-deg -1", 2, "argument --sigma-deg: must be > 0"),
    _case("track-margin-nan", TR + " --margin nan", 2, "argument --margin: 'nan' is not a finite number"),
    _case("track-step-0", TR + " --step 0", 2, "argument --step: must be >= 1"),
    _case("track-max-frames-0", TR + " --max-frames 0", 2, "argument --max-frames: must be >= 1"),
    _case("track-max-gap-neg", TR + " --max-gap -1", 2, "argument --max-gap: must be >= 0"),
    _case("track-no-length", "track {ws}/clip.avi --camera {ws}/cam.json", 2, "required: --marker-length"),
    _case("markers-no-length", "markers {ws}/good.png --camera {ws}/cam.json", 2, "--marker-length is required"),
    _case("markers-length-0", M.replace("0.05", "0"), 2, "argument --marker-length: must be > 0"),
    _case("markers-length-inf", M.replace("0.05", "inf"), 2, "argument --marker-length: 'inf' is not a finite number"),
    _case("markers-length-1_0", M.replace("0.05", "1_0"), 2, "digit separators"),
    _case("markers-workers-0", M + " --workers 0", 2, "argument --workers: must be between 1 and 256"),
    _case("markers-workers-huge", M + " --workers 100000", 2, "argument --workers: must be between 1 and 256"),
    _case("markers-ambiguous-0", M + " --ambiguous-below 0", 2, "must be > 0"),
    _case("markers-dictionary", M + " --dictionary DICT_NOPE", 2, "unknown dictionary 'DICT_NOPE'"),
    _case("markers-dictionary-bad-file", M + " --dictionary {ws}/dict_bad.yml", 2, "marker_1 must be a string of 16"),
    _case(
        "markers-dictionary-huge", M + " --dictionary {ws}/dict_huge.yml", 2, "nmarkers must be between 1 and 100000"
    ),
    _case("markers-board-huge-string", M + " --board grid:100000x100000:0.04:0.01", 2, "must be between 1 and 1000"),
    _case("markers-board-too-many-ids", M + " --board grid:100x100:0.04:0.01", 2, "the dictionary has 250 markers"),
    _case("markers-board-garbage", M + " --board grid:5x7:abc:0.01", 2, "'abc' is not a number"),
    _case("markers-board-tag", M + " --board {ws}/board_tag.yml", 2, "tag !!python/name:os.system is not accepted"),
    _case("markers-board-types", M + " --board {ws}/board_types.yml", 2, "board size must be [x, y]"),
    _case(
        "markers-board-strlen", M + " --board {ws}/board_strlen.yml", 2, "marker_length must be a number, got '0.05'"
    ),
    _case("markers-board-legacy", M + " --board {ws}/board_legacy.yml", 2, "legacy must be true or false, got 'yes'"),
    _case("markers-board-huge-file", M + " --board {ws}/board_huge.yml", 2, "must be between 1 and 1000"),
    _case("markers-board-unknown", M + " --board {ws}/board_unknown.json", 2, "unknown board entry 'colour'"),
    _case("markers-board-bool", M + " --board {ws}/board_bool.json", 2, "must be an integer, got True"),
    _case(
        "markers-board-fifo",
        ["markers", "{ws}/good.png", "--camera", "{ws}/cam.json", "--board", "{ws}/fifo.yml"],
        2,
        "not a regular file",
    ),
    _case("chessboard-pattern-huge", CH + " --pattern 100000x100000", 2, "pattern columns must be between 2 and 1000"),
    _case("chessboard-pattern-zero", CH + " --pattern 0x0", 2, "pattern columns must be between 2 and 1000, got 0"),
    _case("chessboard-pattern-text", CH + " --pattern nine-by-six", 2, "pattern must look like 9x6"),
    _case("chessboard-square-neg", CH + " --square -25", 2, "argument --square: must be > 0"),
    _case(
        "chessboard-sizes", CH + " --subpatterns --sizes 1,99", 2, "--sizes: sub-pattern sizes must be between 2 and 6"
    ),
    _case("chessboard-sizes-text", CH + " --subpatterns --sizes a", 2, "--sizes: 'a' is not a whole number"),
    _case("chessboard-methods", CH + " --subpatterns --methods ippe,nope", 2, "unknown method 'nope'"),
    _case("template-ratio-0", TP + " --ratio 0", 2, "argument --ratio: must be in (0, 1]"),
    _case("template-ratio-big", TP + " --ratio 1.5", 2, "argument --ratio: must be in (0, 1]"),
    _case("template-size-0", TP.replace("100 80", "0 80"), 2, "argument --template-size: must be > 0"),
    _case("template-threshold-0", TP + " --ransac-threshold 0", 2, "argument --ransac-threshold: must be > 0"),
    _case("template-min-inliers-0", TP + " --min-inliers 0", 2, "argument --min-inliers: must be >= 1"),
    _case("template-min-inliers-3", TP + " --min-inliers 3", 2, "min_inliers must be between 4 and 1000000"),
    _case("template-radii", TP + " --windows --radii 5,-1", 2, "--radii: must be > 0, got -1"),
    _case("template-max-centres-0", TP + " --max-centres 0", 2, "argument --max-centres: must be >= 1"),
    _case("template-missing", TP.replace("{ws}/template.png", "{ws}/none.png"), 2, "none.png: file not found"),
    _case("template-fifo", TP.replace("{ws}/template.png", "{ws}/fifo"), 2, "not a regular file"),
    _case("demo-trials-0", "demo --trials 0", 2, "argument --trials: must be >= 1"),
    _case("demo-seed-neg", "demo --seed -1", 2, "argument --seed: must be between 0"),
    _case("demo-out-file", "demo --trials 1 --no-timing --out {ws}/cam.json", 2, "is a file, not a folder"),
    _case("unknown-option", M + " --frobnicate", 2, "unrecognized arguments: --frobnicate"),
    _case("unknown-command", "frobnicate", 2, "invalid choice: 'frobnicate'"),
    _case("reproduce-bad-trials", "reproduce --trials many", 2, "argument --trials: invalid int value: 'many'"),
    # Output folders (items 8, 9).
    _case("out-is-a-file", M + " --out {ws}/cam.json", 2, "--out {ws}/cam.json is a file, not a folder"),
    _case(
        "out-is-the-input-folder",
        "markers {ws}/photos --camera {ws}/cam.json --marker-length 0.05 --out {ws}/photos",
        2,
        "is the input folder",
    ),
    _case("out-cannot-be-created", M + " --out /dev/null/out", 2, "cannot create the output folder"),
    _case("skip-existing-needs-out", M + " --skip-existing", 2, "--skip-existing needs --out"),
    # Inputs that fail one by one (exit 1, the run goes on; one error line each).
    _case(
        "image-fifo", M.replace("good.png", "fifo") + " --out {out}", 1, "not a regular file", check=_no_outputs_written
    ),
    _case("image-devzero", M.replace("{ws}/good.png", "/dev/zero") + " --out {out}", 1, "not a regular file"),
    _case("image-too-big", M.replace("good.png", "big.png") + " --out {out}", 1, "more than the 1 GiB accepted"),
    _case("image-empty", M.replace("good.png", "empty.png") + " --out {out}", 1, "empty.png: empty file"),
    _case(
        "image-garbage", M.replace("good.png", "garbage.png") + " --out {out}", 1, "cannot decode the file as an image"
    ),
    _case("image-bomb", M.replace("good.png", "bomb.png") + " --out {out}", 1, "cannot decode the file as an image"),
    _case("image-blank", M.replace("good.png", "blank.png") + " --out {out}", 1, "no markers of DICT_6X6_250 found"),
    _case("image-missing", M.replace("good.png", "nope.png") + " --out {out}", 1, "nope.png: file not found"),
    _case("track-image-input", TR.replace("clip.avi", "good.png"), 1, "not a video"),
    _case(
        "track-garbage-video",
        ["track", "{ws}/garbage.avi", "--camera", "{ws}/cam.json", "--marker-length", "1"],
        1,
        "cannot open the file as a video",
    ),
]


def _non_utf8_cases() -> list:
    """Issue 8 item 7: an input or output name that is not UTF-8 crashed cv2.imwrite."""

    def wrote_outputs(ws: Path, out: Path) -> None:
        names = sorted(os.listdir(os.fsencode(out)))
        assert b"records.jsonl" in names and any(n.endswith(b".png.png") for n in names), names

    return [
        _case(
            "non-utf8-input",
            [
                "markers",
                b"{ws}/g\xff\xfe.png",
                "--camera",
                "{ws}/cam.json",
                "--marker-length",
                "0.05",
                "--out",
                "{out}",
            ],
            0,
            "",
            one_line=False,
            check=wrote_outputs,
        ),
        _case("non-utf8-out", [*M.split(), "--out", b"{out}/\xff\xfe"], 0, "", one_line=False),
        _case(
            "non-utf8-video-input",
            ["track", b"{ws}/v\xff.avi", "--camera", "{ws}/cam.json", "--marker-length", "0.05", "--out", "{out}"],
            0,
            "",
            one_line=False,
        ),
        _case("non-utf8-track-out", [*TR.split(), "--out", b"{out}/\xe9"], 0, "", one_line=False),
        _case("non-utf8-chessboard-out", [*CH.split(), "--out", b"{out}/\xff"], 1, "no 9x6 chessboard found"),
    ]


def _expand(arg, ws: Path, out: Path):
    if isinstance(arg, bytes):
        return arg.replace(b"{ws}", os.fsencode(ws)).replace(b"{out}", os.fsencode(out))
    return arg.replace("{ws}", str(ws)).replace("{out}", str(out))


#: The fork server: one Python process imports planarpose (and OpenCV) once, then runs each
#: case in a forked child with its own standard output and error, the real entry point
#: (planarpose.cli.main), a timeout (a hang is killed and reported) and its exit status (a crash
#: by signal shows as a negative code). The parent never calls OpenCV, so no thread exists to
#: make the fork unsafe.
_SERVER = r"""
import base64, json, os, sys, tempfile, time, traceback
import cv2, numpy, planarpose.cli, planarpose.apps.cli  # imported once, before any fork
for line in sys.stdin:
    req = json.loads(line)
    argv = [os.fsdecode(base64.b64decode(a)) for a in req["argv"]]
    out = tempfile.TemporaryFile()
    err = tempfile.TemporaryFile()
    pid = os.fork()
    if pid == 0:
        try:
            os.chdir(req["cwd"])
            os.dup2(out.fileno(), 1)
            os.dup2(err.fileno(), 2)
            sys.stdout = os.fdopen(1, "w", closefd=False)
            sys.stderr = os.fdopen(2, "w", closefd=False, errors="backslashreplace")
            code = planarpose.cli.main(argv)
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else 1
        except BaseException:
            traceback.print_exc()
            code = 99
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)
    deadline = time.monotonic() + req["timeout"]
    status = None
    while status is None:
        done, raw = os.waitpid(pid, os.WNOHANG)
        if done:
            status = os.waitstatus_to_exitcode(raw)
        elif time.monotonic() > deadline:
            os.kill(pid, 9)
            os.waitpid(pid, 0)
            status = "hang"
        else:
            time.sleep(0.005)
    reply = {"code": status}
    for name, f in (("stdout", out), ("stderr", err)):
        f.seek(0)
        reply[name] = base64.b64encode(f.read()).decode()
        f.close()
    sys.stdout.write(json.dumps(reply) + "\n")
    sys.stdout.flush()
"""


class _ForkServer:
    def __init__(self):
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _SERVER], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1
        )

    def run(self, argv: list, cwd: Path) -> subprocess.CompletedProcess:
        import base64
        import select

        request = {"argv": [base64.b64encode(os.fsencode(a)).decode() for a in argv], "cwd": str(cwd)}
        request["timeout"] = HANG_SECONDS
        self.proc.stdin.write(json.dumps(request) + "\n")
        self.proc.stdin.flush()
        ready, _, _ = select.select([self.proc.stdout], [], [], HANG_SECONDS + 30)
        assert ready, "the fork server itself stopped answering"
        reply = json.loads(self.proc.stdout.readline())
        assert reply["code"] != "hang", f"hang: no end within {HANG_SECONDS} s"
        return subprocess.CompletedProcess(
            argv, reply["code"], base64.b64decode(reply["stdout"]), base64.b64decode(reply["stderr"])
        )

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


@pytest.fixture(scope="module")
def server():
    s = _ForkServer()
    yield s
    s.close()


def _run(argv: list, cwd: Path, stdout=subprocess.PIPE) -> subprocess.CompletedProcess:
    """The installed entry point in a fresh interpreter (for what a fork cannot show)."""
    env = {k: v for k, v in os.environ.items() if k != "PLANARPOSE_TRACEBACK"}
    return subprocess.run(
        [sys.executable, "-m", "planarpose.cli", *argv],
        stdout=stdout,
        stderr=subprocess.PIPE,
        cwd=cwd,
        timeout=HANG_SECONDS,
        env=env,
    )


@pytest.mark.parametrize("case", CASES + _non_utf8_cases(), ids=lambda c: c.id)
def test_hostile_input(case: Case, ws: Path, tmp_path: Path, server: _ForkServer):
    out = tmp_path / "out"
    argv = [_expand(a, ws, out) for a in case.argv]
    before = _snapshot(ws, None), _snapshot(tmp_path, out)
    r = server.run(argv, cwd=tmp_path)
    err = r.stderr.decode("utf-8", "replace")
    assert r.returncode >= 0, f"killed by signal {-r.returncode}: {err[-2000:]}"
    assert "Traceback" not in err and "internal error" not in err, err
    assert r.returncode == case.code, (r.returncode, err)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert all(ln.startswith("planarpose") for ln in lines), err
    expected = _expand(case.message, ws, out)
    if case.code == 2:
        assert len(lines) == 1 and "error:" in lines[0], err
    if expected:
        assert any(expected in ln for ln in lines), (expected, err)
    if case.one_line and case.code == 1:
        assert len(lines) == 1, err
    assert _snapshot(ws, None) == before[0], "an input file was created or changed"
    assert _snapshot(tmp_path, out) == before[1], "a file was written outside --out"
    if case.check is not None:
        case.check(ws, out)


def test_broken_pipe_ends_quietly(ws: Path, tmp_path: Path):
    """``| head``: the reader is gone before the first write; the command ends without a
    traceback or message, with status 141 (SIGPIPE's). Run through the installed entry point."""
    for argv in (
        ["solve", "--camera", f"{ws}/cam.json", "--object", f"{ws}/obj.csv", "--image", f"{ws}/img.csv", "--json"],
        ["solve", "--camera", f"{ws}/cam.json", "--object", f"{ws}/obj.csv", "--image", f"{ws}/img.csv"],
        ["track", f"{ws}/clip.avi", "--camera", f"{ws}/cam.json", "--marker-length", "0.05", "--json", "--no-progress"],
        [
            "markers",
            f"{ws}/good.png",
            f"{ws}/photos",
            "--camera",
            f"{ws}/cam.json",
            "--marker-length",
            "0.05",
            "--json",
        ],
    ):
        read_end, write_end = os.pipe()
        os.close(read_end)  # no reader at all: the first write fails with EPIPE
        try:
            r = _run(argv, cwd=tmp_path, stdout=write_end)
        finally:
            os.close(write_end)
        err = r.stderr.decode()
        assert "Traceback" not in err and "Exception ignored" not in err and not err.strip(), err
        assert r.returncode == 141, (argv[0], r.returncode, err)


def test_random_garbage_files_are_refused_by_every_reader(ws: Path, tmp_path: Path, server: _ForkServer):
    """Seeded random bytes and seeded mutations of valid files as camera files (each suffix),
    boards, point CSVs and images: exit 2 with one line (or 1 for an image), never a traceback."""
    rng = np.random.default_rng(SEED)
    texts = [p.read_text() for p in sorted(CAMERAS.iterdir())]
    cases = []
    for k in range(6):
        blob = bytes(rng.integers(0, 256, int(rng.integers(1, 3000)), dtype=np.uint8))
        base = texts[k % len(texts)]
        cut = int(rng.integers(0, len(base)))
        mutated = base[:cut] + "".join(chr(int(c)) for c in rng.integers(32, 127, 8)) + base[cut + 1 :]
        for suffix, data in ((".yml", blob), (".json", mutated.encode()), (".xml", blob), (".txt", mutated.encode())):
            cases.append((f"cam{k}{suffix}", data))
    for name, data in cases:
        (tmp_path / name).write_bytes(data)
        argv = ["solve", "--camera", str(tmp_path / name), "--object", f"{ws}/obj.csv", "--image", f"{ws}/img.csv"]
        r = server.run(argv, cwd=tmp_path)
        err = r.stderr.decode("utf-8", "replace")
        assert "Traceback" not in err and "internal error" not in err, (name, err)
        # A mutation can leave a valid camera: then solve succeeds, which is fine.
        assert r.returncode in (0, 2) and err.count("\n") <= 1, (name, r.returncode, err)
    for k in range(3):
        blob = bytes(rng.integers(0, 256, 500, dtype=np.uint8))
        (tmp_path / f"board{k}.yml").write_bytes(blob)
        (tmp_path / f"pts{k}.csv").write_bytes(blob)
        (tmp_path / f"img{k}.png").write_bytes(blob)
        for argv, code in (
            ([*M.replace("{ws}", str(ws)).split(), "--board", str(tmp_path / f"board{k}.yml")], 2),
            (["solve", "--camera", f"{ws}/cam.json", "--image", str(tmp_path / f"pts{k}.csv"), "--square", "1"], 2),
            (["markers", str(tmp_path / f"img{k}.png"), "--camera", f"{ws}/cam.json", "--marker-length", "1"], 1),
        ):
            r = server.run(argv, cwd=tmp_path)
            err = r.stderr.decode("utf-8", "replace")
            assert r.returncode == code and "Traceback" not in err and err.count("\n") == 1, (argv, err)


def test_load_camera_never_raises_anything_but_planarpose_error():
    """Seeded mutations of every fixture (cut, spliced, bytes replaced, lines duplicated),
    parsed in process: each gives a CameraFile or a PlanarPoseError."""
    rng = np.random.default_rng(SEED + 1)
    texts = [p.read_text() for p in sorted(CAMERAS.iterdir())]
    alphabet = list("[]{}:,-#&*!|>'\"\n\t .0123456789eE+abc_xyz%<>/=") + ["\udcff", "\ufeff", "\x00"]
    outcomes = {"ok": 0, "error": 0}
    for trial in range(3000):
        text = texts[trial % len(texts)]
        for _ in range(int(rng.integers(1, 4))):
            i = int(rng.integers(0, len(text) + 1))
            op = int(rng.integers(0, 4))
            if op == 0:
                text = text[:i]
            elif op == 1:
                text = text[:i] + "".join(rng.choice(alphabet, int(rng.integers(1, 6)))) + text[i:]
            elif op == 2:
                text = text[:i] + text[i + int(rng.integers(1, 20)) :]
            else:
                line_start = text.rfind("\n", 0, i) + 1
                line_end = text.find("\n", i)
                line = text[line_start : line_end if line_end >= 0 else len(text)]
                text = text[:line_start] + line + "\n" + text[line_start:]
        try:
            cam = parse_camera(text, camera=str(rng.choice(["", "cam1", "3"])) or None)
            assert cam.K.shape == (3, 3) and np.isfinite(cam.K).all() and np.isfinite(cam.dist).all()
            outcomes["ok"] += 1
        except PlanarPoseError:
            outcomes["error"] += 1
    assert outcomes["ok"] > 100 and outcomes["error"] > 1000, outcomes
    with pytest.raises(PlanarPoseError):
        read_camera_file(b"/nonexistent/\xff.yml")
