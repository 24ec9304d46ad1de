"""Application commands end to end: error handling (unreadable, empty, no target → message,
non-zero exit, the run goes on), outputs written per item, JSON on standard output, video
tracking, the demo pipeline and the template pose on a real photo."""

from __future__ import annotations

import io
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

import planarpose
from conftest import DATA
from planarpose.apps.boards import BoardSpec
from planarpose.apps.markers import MarkerDetector
from planarpose.apps.media import InputError, load_image
from planarpose.apps.render import board_scene, look_at_pose, render
from planarpose.cli import main

ARUCO = DATA / "opencv_contrib_aruco"
K = np.array([[700.0, 0, 319.5], [0, 700.0, 239.5], [0, 0, 1]])


def run(argv) -> int:
    """The real entry point, in process: usage errors come back as exit code 2 and one line."""
    return main([str(a) for a in argv])


@pytest.fixture
def scene_files(tmp_path):
    """A camera JSON, a rendered marker image, a 0-byte file, a non-image file and a blank image."""
    cam = tmp_path / "cam.json"
    cam.write_text(json.dumps({"camera_matrix": K.tolist(), "distortion_coefficients": [0, 0, 0, 0, 0]}))
    board = BoardSpec("grid", (2, 1), marker_length=0.05, separation=0.01)
    R, t = look_at_pose(0.5, 25.0, 10.0, 0.0, centre=(0.055, 0.025, 0))
    good = tmp_path / "a_good.png"
    cv2.imwrite(str(good), render(board_scene(board), K, R, t, (640, 480), rng=np.random.default_rng(5)))
    empty = tmp_path / "b_empty.png"
    empty.write_bytes(b"")
    garbage = tmp_path / "c_garbage.jpg"
    garbage.write_text("not an image")
    blank = tmp_path / "d_blank.png"
    cv2.imwrite(str(blank), np.full((120, 160), 200, np.uint8))
    return {"cam": cam, "good": good, "empty": empty, "garbage": garbage, "blank": blank, "dir": tmp_path}


def test_bad_inputs_are_reported_and_the_run_goes_on(scene_files, capsys):
    f = scene_files
    out = f["dir"] / "out"
    rc = run(
        [
            "markers",
            str(f["good"]),
            str(f["empty"]),
            str(f["garbage"]),
            str(f["blank"]),
            str(f["dir"] / "missing.png"),
            "--camera",
            str(f["cam"]),
            "--marker-length",
            "0.05",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 1
    assert "b_empty.png: empty file" in err
    assert "c_garbage.jpg: cannot decode the file as an image" in err
    assert "d_blank.png: no markers of DICT_6X6_250 found" in err
    assert "missing.png: file not found" in err
    assert "1 succeeded, 4 failed" in err
    # The good image was fully processed despite the failures.
    rec = json.loads((out / "a_good.png.json").read_text())
    assert [m["id"] for m in rec["markers"]] == [0, 1]
    assert (out / "a_good.png.png").is_file()
    assert len((out / "records.jsonl").read_text().splitlines()) == 1
    assert len((out / "markers.csv").read_text().splitlines()) == 3  # header + 2 markers


def test_all_good_exits_zero_and_json_goes_to_stdout(scene_files, capsys):
    f = scene_files
    rc = run(
        ["markers", str(f["good"]), "--camera", str(f["cam"]), "--marker-length", "0.05", "--json", "--no-progress"]
    )
    captured = capsys.readouterr()
    assert rc == 0
    doc = json.loads(captured.out)
    assert doc["source"].endswith("a_good.png") and doc["frame"] is None
    c = doc["markers"][0]["candidates"]
    assert len(c) == 2 and {"rvec", "t", "R", "rms", "in_front"} <= set(c[0])
    assert c[0]["rms"] <= c[1]["rms"]
    assert "ambiguity" in doc["markers"][0]


def test_usage_errors_exit_two(scene_files, capsys):
    f = scene_files
    assert run(["markers", str(f["good"]), "--camera", str(f["dir"] / "nope.yml"), "--marker-length", "1"]) == 2
    assert run(["markers", str(f["good"]), "--camera", str(f["cam"])]) == 2  # no marker length
    assert (
        run(["markers", str(f["good"]), "--camera", str(f["cam"]), "--marker-length", "1", "--dictionary", "DICT_NOPE"])
        == 2
    )
    err = capsys.readouterr().err
    assert "unknown dictionary" in err and "nope.yml" in err


def test_empty_and_missing_images_raise_input_error(tmp_path):
    det = MarkerDetector((K, None), "DICT_6X6_250", 0.05)
    with pytest.raises(InputError, match="empty image"):
        det.analyse(np.zeros((0, 0), np.uint8), "zero.png")
    with pytest.raises(InputError, match="no markers"):
        det.analyse(np.full((50, 50), 255, np.uint8), "white.png")
    with pytest.raises(InputError, match="file not found"):
        load_image(tmp_path / "none.png")


def test_chessboard_command_without_board_fails_but_continues(scene_files, capsys):
    f = scene_files
    rc = run(["chessboard", str(f["blank"]), "--camera", str(f["cam"]), "--pattern", "9x6", "--no-progress"])
    assert rc == 1
    assert "no 9x6 chessboard found" in capsys.readouterr().err


def test_track_command_streams_json_lines(scene_files, capsys):
    f = scene_files
    board = BoardSpec("grid", (1, 1), marker_length=0.05, separation=0.01)
    scene = board_scene(board)
    video = f["dir"] / "clip.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (640, 480))
    assert writer.isOpened()
    rng = np.random.default_rng(11)
    for k in range(12):
        R, t = look_at_pose(0.5, 35.0 - 2.0 * k, 20.0, 0.0, centre=(0.025, 0.025, 0))
        writer.write(cv2.cvtColor(render(scene, K, R, t, (640, 480), rng=rng), cv2.COLOR_GRAY2BGR))
    writer.release()
    out = f["dir"] / "track"
    rc = run(
        [
            "track",
            str(video),
            "--camera",
            str(f["cam"]),
            "--marker-length",
            "0.05",
            "--json",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    lines = capsys.readouterr().out.splitlines()
    assert rc == 0
    recs = [json.loads(s) for s in lines]
    assert [r["frame"] for r in recs] == list(range(12))
    assert all(r["source"].endswith("clip.avi") and len(r["markers"]) == 1 for r in recs)
    m = recs[5]["markers"][0]
    assert {"chosen", "ambiguous", "pose", "candidates"} <= set(m)
    assert (
        (out / "track.csv").is_file()
        and (out / "clip.avi.tracked.avi").is_file()
        and (out / "clip.avi.jsonl").is_file()
    )
    # An image given to track is an error for that input only.
    assert (
        run(
            ["track", str(f["good"]), str(video), "--camera", str(f["cam"]), "--marker-length", "0.05", "--no-progress"]
        )
        == 1
    )


def test_demo_pipeline_matches_ground_truth(tmp_path):
    from planarpose.apps.demo_pipeline import run as demo

    buf = io.StringIO()
    s = demo(tmp_path, buf)
    text = buf.getvalue()
    print("\n" + text)
    assert s["markers_detected"] == s["markers_total"] == 12
    assert s["right_branch"] == 12
    assert s["max_ippe_rot_deg_right_branch"] < 2.0
    assert s["board_rot_deg"] < 0.5 and s["board_trans_pct"] < 1.5
    assert Path(s["image"]).is_file() and "board pose from 48 corners" in text


def test_template_pose_agrees_with_the_markers_printed_on_it():
    """singlemarkerssource.png is the sheet printed for singlemarkersoriginal.jpg: its SIFT pose
    must agree with the six ArUco markers on it. Unit: one marker side (200 template pixels).
    Measured: the best candidate of each marker within 1.8° and 1.9 % of the pose implied by the
    template pose (bounds 4° and 4 %)."""
    if not ARUCO.is_dir():
        pytest.skip(f"real data folder {ARUCO} not found (expected /work/shared/data/opencv_contrib_aruco)")
    from planarpose.apps.geometry import compose, pose_error, rigid_fit
    from planarpose.apps.template import TemplateMatcher, window_errors

    fs = cv2.FileStorage(str(ARUCO / "tutorial_camera_charuco.yml"), cv2.FILE_STORAGE_READ)
    cam = (fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat().ravel())
    fs.release()
    tpl = cv2.imread(str(ARUCO / "singlemarkerssource.png"))
    photo = cv2.imread(str(ARUCO / "singlemarkersoriginal.jpg"))
    matcher = TemplateMatcher(tpl, (tpl.shape[1] / 200, tpl.shape[0] / 200), cam)
    rec = matcher.pose(photo, "singlemarkersoriginal.jpg")
    assert rec.n_inliers >= 30 and rec.pose.rms < 2.0
    det = MarkerDetector(cam, "DICT_6X6_250", 1.0)
    t_corners, t_ids = det.detect(tpl)
    worst_r = worst_t = 0.0
    for m in det.poses(*det.detect(photo)):
        k = list(t_ids).index(m.id)
        marker_in_template = rigid_fit(planarpose.square_object_points(1.0), matcher.to_object(t_corners[k]))
        R_ref, t_ref = compose(rec.pose.R, rec.pose.t, *marker_in_template)
        e = pose_error(m.candidates[0].R, m.candidates[0].t, R_ref, t_ref)
        worst_r, worst_t = max(worst_r, e["rotation_deg"]), max(worst_t, e["translation_pct"])
    print(f"\ntemplate vs markers: rotation max {worst_r:.2f} deg, translation max {worst_t:.2f} %")
    assert worst_r < 4.0 and worst_t < 4.0
    rows = window_errors(
        rec.object_points, rec.image_points, cam, [1.0, 3.0], methods=["ippe"], gold=rec.pose, max_centres=30
    )
    big = [r["rotation_deg"] for r in rows if r["r"] == 3.0]
    assert rows and np.median(big) < 5.0
