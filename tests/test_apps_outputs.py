"""Outputs that scale (issue 11 §5, issue 8 items 8 and 11): output names that never collide
and never replace an input, --no-images, --skip-existing, CSV with one column per value in a
stable order, one spelling (t, as planarpose.Candidate) in Python, JSON and CSV, and JSON that
is always valid."""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest

import planarpose
from planarpose.apps.outputs import OutputPlan, dumps, json_record
from planarpose.cli import main

cv2 = pytest.importorskip("cv2")

K = np.array([[700.0, 0, 319.5], [0, 700.0, 239.5], [0, 0, 1]])


def _strict_json(text: str):
    """json.loads that refuses NaN and Infinity (what other JSON parsers do)."""

    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def _marker_png(path: Path, tilt: float, seed: int) -> None:
    from planarpose.apps.boards import BoardSpec
    from planarpose.apps.render import board_scene, look_at_pose, render

    board = BoardSpec("grid", (2, 1), marker_length=0.05, separation=0.01)
    R, t = look_at_pose(0.5, tilt, 10.0, 0.0, centre=(0.055, 0.025, 0))
    img = render(board_scene(board), K, R, t, (640, 480), rng=np.random.default_rng(seed))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(cv2.imencode(path.suffix, img)[1].tobytes())


@pytest.fixture
def photos(tmp_path):
    """Inputs that collide by stem: a/x.png, b/x.png, and x.png beside x.jpg."""
    cam = tmp_path / "cam.json"
    cam.write_text(json.dumps({"camera_matrix": K.tolist()}))
    for k, rel in enumerate(["in/a/x.png", "in/b/x.png", "in/c/x.png", "in/c/x.jpg"]):
        _marker_png(tmp_path / rel, 15.0 + 7 * k, k)
    return tmp_path, cam


def _hashes(folder: Path) -> dict:
    return {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()}


def _markers(tmp, cam, *extra, inputs=None):
    inputs = inputs or [tmp / "in/a/x.png", tmp / "in/b/x.png", tmp / "in/c"]
    return main(
        ["markers", *map(str, inputs), "--camera", str(cam), "--marker-length", "0.05", "--no-progress", *extra]
    )


def test_outputs_mirror_input_paths_and_never_collide(photos, capsys):
    tmp, cam = photos
    inputs_before = _hashes(tmp / "in")
    out = tmp / "out"
    assert _markers(tmp, cam, "--out", str(out), "--workers", "2") == 0
    written = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert written == [
        "a/x.png.json",
        "a/x.png.png",
        "b/x.png.json",
        "b/x.png.png",
        "c/x.jpg.json",
        "c/x.jpg.png",
        "c/x.png.json",
        "c/x.png.png",
        "markers.csv",
        "records.jsonl",
    ]
    assert _hashes(tmp / "in") == inputs_before
    # Each record names its own input, in input order (files first, then the folder's sorted files).
    sources = [json.loads(line)["source"] for line in (out / "records.jsonl").read_text().splitlines()]
    assert [Path(s).relative_to(tmp / "in").as_posix() for s in sources] == ["a/x.png", "b/x.png", "c/x.jpg", "c/x.png"]
    for rel in ("a/x.png", "c/x.jpg"):
        assert json.loads((out / f"{rel}.json").read_text())["source"] == str(tmp / "in" / rel)
    capsys.readouterr()


def test_the_output_folder_may_not_be_an_input_folder_nor_replace_an_input(photos, capsys):
    tmp, cam = photos
    before = _hashes(tmp / "in")
    assert _markers(tmp, cam, "--out", str(tmp / "in/c"), inputs=[tmp / "in/c"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is the input folder" in err
    # An output name that is a link to an input: refused for that item, the input untouched.
    out = tmp / "out"
    out.mkdir()
    os.symlink(tmp / "in/a/x.png", out / "x.png.png")
    assert _markers(tmp, cam, "--out", str(out), inputs=[tmp / "in/a/x.png"]) == 1
    err = capsys.readouterr().err
    assert "refusing to write" in err and "which is an input of this run" in err
    assert _hashes(tmp / "in") == before
    assert not (out / "x.png.json").exists()


def test_an_output_name_clash_fails_the_later_item_only(tmp_path, capsys):
    """An image literally named like a run-wide file's stem cannot take that name."""
    cam = tmp_path / "cam.json"
    cam.write_text(json.dumps({"camera_matrix": K.tolist()}))
    _marker_png(tmp_path / "in" / "good.png", 20.0, 1)
    (tmp_path / "in" / "records.jsonl").write_bytes((tmp_path / "in" / "good.png").read_bytes())
    plan = OutputPlan(tmp_path / "out", [tmp_path / "in" / "good.png"], reserved=["records.jsonl", "good.png.json"])
    from planarpose.apps.media import InputError

    with pytest.raises(InputError, match="already taken by a summary file of this run"):
        plan.path(plan.stem(tmp_path / "in" / "good.png"), ".json", "good.png")


def test_no_images_and_skip_existing_resume_a_run(photos, capsys):
    tmp, cam = photos
    out = tmp / "out"
    assert _markers(tmp, cam, "--out", str(out), "--no-images") == 0
    assert not list(out.rglob("*.png.png"))
    first = {name: (out / name).read_text() for name in ("records.jsonl", "markers.csv")}
    stored = (out / "b/x.png.json").read_text()
    # Simulate an interrupted run: one item's record is missing, and an input is now unreadable,
    # which only matters if the run processes it again.
    (out / "c/x.png.json").unlink()
    (tmp / "in/a/x.png").write_bytes(b"not an image any more")
    capsys.readouterr()
    assert _markers(tmp, cam, "--out", str(out), "--no-images", "--skip-existing", "--json") == 0
    captured = capsys.readouterr()
    assert captured.err.strip() == "planarpose markers: 4 succeeded, 0 failed, 3 skipped (outputs complete)"
    assert (out / "c/x.png.json").is_file()  # the missing item was processed again
    assert (out / "b/x.png.json").read_text() == stored
    for name, text in first.items():
        assert (out / name).read_text() == text, name  # replayed records: identical run-wide files
    streamed = _strict_json(captured.out)
    assert [Path(r["source"]).name for r in streamed] == ["x.png", "x.png", "x.jpg", "x.png"]
    # Asking for images now: the earlier outputs are incomplete, so items are processed again
    # (and the unreadable input fails).
    assert _markers(tmp, cam, "--out", str(out), "--skip-existing") == 1
    err = capsys.readouterr().err
    assert "a/x.png: cannot decode the file as an image" in err and "3 succeeded, 1 failed" in err


def test_csv_has_one_column_per_value_in_a_stable_order(photos, capsys):
    from planarpose.apps.markers import CSV_FIELDS

    tmp, cam = photos
    texts = []
    for workers in ("1", "2"):
        out = tmp / f"out{workers}"
        assert _markers(tmp, cam, "--out", str(out), "--no-images", "--workers", workers) == 0
        texts.append((out / "markers.csv").read_text().replace(str(out), ""))
    assert texts[0] == texts[1]  # same bytes whatever the scheduling
    rows = list(csv.DictReader(texts[0].splitlines()))
    assert list(rows[0].keys()) == CSV_FIELDS
    assert {"t0_x", "t0_y", "t0_z", "rvec1_z"} <= set(CSV_FIELDS) and not any("tvec" in f for f in CSV_FIELDS)
    assert len(rows) == 8 and [r["id"] for r in rows] == ["0", "1"] * 4
    records = [json.loads(line) for line in (tmp / "out1" / "records.jsonl").read_text().splitlines()]
    for row, m in zip(rows, [m for r in records for m in r["markers"]]):
        for k in range(2):
            c = m["candidates"][k]
            assert [float(row[f"t{k}_{a}"]) for a in "xyz"] == c["t"]  # shortest exact floats
            assert [float(row[f"rvec{k}_{a}"]) for a in "xyz"] == c["rvec"]
            assert row[f"in_front{k}"] == ("true" if c["in_front"] else "false")
        for value in row.values():
            assert " " not in value and "[" not in value
    capsys.readouterr()


def test_one_spelling_across_python_json_and_csv(photos, capsys):
    """Candidate records carry exactly planarpose.Candidate's names: R, t, rvec, rms, in_front."""
    tmp, cam = photos
    assert _markers(tmp, cam, "--json", inputs=[tmp / "in/a/x.png"]) == 0
    doc = _strict_json(capsys.readouterr().out)
    api_names = set(
        planarpose.solve_square(np.array([[300, 200], [340, 201], [341, 240], [299, 239.0]]), 1, K)[0].to_dict()
    )
    assert set(doc["markers"][0]["candidates"][0]) == api_names == {"R", "t", "rvec", "rms", "in_front"}
    from planarpose.apps.geometry import CandidateRecord

    rec = CandidateRecord.from_candidate(
        planarpose.solve_square(np.array([[300, 200], [340, 201], [341, 240], [299, 239.0]]), 1, K).best
    )
    assert set(json_record(rec)) == api_names and not hasattr(rec, "tvec")


def test_json_is_always_valid_with_non_finite_values_named():
    text = dumps({"ambiguity": math.inf, "markers": [{"x": -math.inf, "y": [1.0, math.nan]}], "ok": 1.5})
    doc = _strict_json(text)
    assert doc == {
        "ambiguity": None,
        "markers": [{"x": None, "y": [1.0, None]}],
        "ok": 1.5,
        "non_finite": {"/ambiguity": "inf", "/markers/0/x": "-inf", "/markers/0/y/1": "nan"},
    }
    assert text.isascii()


def test_solve_json_of_an_exact_fit_is_valid(tmp_path, capsys):
    """An exact, noise-free square: rms 0, so rms2/rms1 is unbounded: the largest float (finite)."""
    s = 0.05
    px = np.array([[300, 200], [340, 200], [340, 240], [300, 240.0]])  # fronto-parallel: rms exactly 0
    np.savetxt(tmp_path / "c.csv", px, delimiter=",")
    argv = ["solve", "--camera", "800,800,320,240", "--image", str(tmp_path / "c.csv"), "--square", str(s)]
    assert main([*argv, "--json"]) == 0
    doc = _strict_json(capsys.readouterr().out)
    assert doc["ambiguity"] == sys.float_info.max and not doc.get("non_finite")
    assert doc["candidates"][0]["rms"] == 0.0 and set(doc["candidates"][0]) == {"R", "t", "rvec", "rms", "in_front"}
    assert main(argv) == 0
    assert "ambiguity (rms2 / rms1): unbounded" in capsys.readouterr().out


def test_markers_on_video_write_one_record_file_per_video_and_resume(tmp_path, capsys):
    from planarpose.apps.boards import BoardSpec
    from planarpose.apps.render import board_scene, look_at_pose, render

    cam = tmp_path / "cam.json"
    cam.write_text(json.dumps({"camera_matrix": K.tolist()}))
    video = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (640, 480))
    scene = board_scene(BoardSpec("grid", (1, 1), marker_length=0.05, separation=0.01))
    rng = np.random.default_rng(4)
    for k in range(5):
        R, t = look_at_pose(0.5, 30.0 - 3 * k, 20.0, 0.0, centre=(0.025, 0.025, 0))
        writer.write(cv2.cvtColor(render(scene, K, R, t, (640, 480), rng=rng), cv2.COLOR_GRAY2BGR))
    writer.release()
    out = tmp_path / "out"
    argv = ["markers", str(video), "--camera", str(cam), "--marker-length", "0.05", "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    frames = [json.loads(line)["frame"] for line in (out / "clip.avi.jsonl").read_text().splitlines()]
    assert frames == [0, 1, 2, 3, 4]
    assert sorted(p.name for p in out.glob("clip.avi.frame*.png")) == [f"clip.avi.frame{k:06d}.png" for k in range(5)]
    records = (out / "records.jsonl").read_text()
    video.write_bytes(b"broken")  # only a reprocessing would notice
    assert main([*argv, "--skip-existing"]) == 0
    assert (out / "records.jsonl").read_text() == records
    # A missing annotated frame makes the video incomplete: it is processed again (and fails now).
    (out / "clip.avi.frame000003.png").unlink()
    capsys.readouterr()
    assert main([*argv, "--skip-existing"]) == 1
    assert "clip.avi: cannot open the file as a video" in capsys.readouterr().err


def test_an_interrupted_write_leaves_nothing_under_the_final_name(tmp_path, monkeypatch):
    from planarpose.apps import outputs

    target = tmp_path / "x.png.json"
    target.write_text("old")

    def killed(src, dst):
        raise KeyboardInterrupt  # the run is stopped between writing and renaming

    monkeypatch.setattr(outputs.os, "replace", killed)
    with pytest.raises(KeyboardInterrupt):
        outputs.write_text_atomic(target, "new and complete")
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["x.png.json"]


def test_an_annotated_video_moves_across_file_systems(tmp_path, monkeypatch):
    """The video is written under a temporary UTF-8 name; when that folder is on another file
    system (os.replace fails), it is copied beside the target and renamed."""
    from planarpose.apps import media

    real_replace = os.replace
    calls = []

    def replace(src, dst):
        calls.append(src)
        if len(calls) == 1:
            raise OSError(18, "Invalid cross-device link")
        return real_replace(src, dst)

    monkeypatch.setattr(media.os, "replace", replace)
    target = tmp_path / "v\udcff.avi"  # a non-UTF-8 name (surrogate-escaped byte)
    video = media.VideoOutput(target)
    for k in range(3):
        video.write(np.full((48, 64, 3), 40 * k, np.uint8))
    assert video.close() == target and len(calls) == 2
    assert [index for index, _ in media.iter_video(target)] == [0, 1, 2]  # through a UTF-8 alias
    assert sorted(os.listdir(tmp_path)) == ["v\udcff.avi"]
