"""The command line: solve with every camera-file format, demo, help, and clear failures."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest

import planarpose
from conftest import DATA, K, facing_pose, project_px
from planarpose import PlanarPoseError
from planarpose.camera_io import load_camera, parse_camera
from planarpose.cli import main

YAML = """%YAML:1.0
---
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 800., 0., 320., 0.,
       800., 240., 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
"""

XML = """<?xml version="1.0"?>
<opencv_storage>
<camera_matrix type_id="opencv-matrix">
  <rows>3</rows><cols>3</cols><dt>d</dt>
  <data>800. 0. 320. 0. 800. 240. 0. 0. 1.</data></camera_matrix>
<distortion_coefficients type_id="opencv-matrix">
  <rows>5</rows><cols>1</cols><dt>d</dt>
  <data>0. 0. 0. 0. 0.</data></distortion_coefficients>
</opencv_storage>
"""

JSON = json.dumps({"camera_matrix": K.tolist(), "distortion_coefficients": [0, 0, 0, 0, 0]})


@pytest.fixture
def scene(tmp_path, rng):
    R, t = facing_pose(rng)
    obj = np.hstack([rng.uniform(-1, 1, (8, 2)), np.zeros((8, 1))])
    img = project_px(obj, R, t)
    np.savetxt(tmp_path / "obj.csv", obj, delimiter=",", header="x,y,z", comments="")
    np.savetxt(tmp_path / "img.csv", img, delimiter=",")
    return tmp_path, obj, img, R, t


@pytest.mark.parametrize("name, text", [("cam.yml", YAML), ("cam.xml", XML), ("cam.json", JSON)])
def test_solve_reads_every_camera_format_and_prints_json(scene, capsys, name, text):
    tmp, _obj, _img, R, t = scene
    (tmp / name).write_text(text)
    rc = main(
        [
            "solve",
            "--camera",
            str(tmp / name),
            "--object",
            str(tmp / "obj.csv"),
            "--image",
            str(tmp / "img.csv"),
            "--json",
        ]
    )
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    best = doc["candidates"][0]
    assert np.allclose(best["t"], t, rtol=1e-9) and np.allclose(best["R"], R, atol=1e-9)
    assert best["rms"] < 1e-9 and best["in_front"] and doc["ambiguity"] > 1


def test_solve_text_output_and_square(scene, capsys, rng):
    tmp, _obj, _img, R, t = scene
    (tmp / "cam.yml").write_text(YAML)
    s = 0.1
    corners = project_px(
        np.array([[-s / 2, s / 2, 0], [s / 2, s / 2, 0], [s / 2, -s / 2, 0], [-s / 2, -s / 2, 0]]), R, t
    )
    np.savetxt(tmp / "corners.csv", corners, delimiter=",")
    assert (
        main(["solve", "--camera", str(tmp / "cam.yml"), "--image", str(tmp / "corners.csv"), "--square", str(s)]) == 0
    )
    out = capsys.readouterr().out
    assert (
        "candidate 1 (best)" in out and "RMS" in out and "px" in out and "ambiguity" in out and "in front True" in out
    )


def test_inline_camera(scene, capsys):
    tmp, *_ = scene
    assert (
        main(
            ["solve", "--camera", "800,800,320,240", "--object", str(tmp / "obj.csv"), "--image", str(tmp / "img.csv")]
        )
        == 0
    )


@pytest.mark.parametrize(
    "argv_tail, message",
    [
        (["--camera", "missing.yml"], "camera file not found"),
        (["--camera", "{cam}", "--image", "nope.csv"], "image file not found"),
        (["--camera", "{bad}"], "no camera matrix found"),
        (["--camera", "{cam}", "--image", "{garbage}"], "not a number"),
        (["--camera", "{cam}", "--image", "{img}", "--square", "-1"], "argument --square: must be > 0"),
        (["--camera", "{cam}", "--image", "{img}", "--square", "0.1"], "4 image corners"),
        (["--camera", "{cam}", "--image", "{img}"], "give --object"),
        (["--camera", "{cam}", "--image", "{img}", "--object", "{img}", "--homography", "xyz"], "unknown homography"),
    ],
)
def test_bad_files_and_values_give_one_clear_message_and_exit_2(scene, capsys, argv_tail, message):
    tmp, *_ = scene
    (tmp / "cam.yml").write_text(YAML)
    (tmp / "bad.yml").write_text("%YAML:1.0\nfoo: 1\n")
    (tmp / "garbage.csv").write_text("1,2\n3,abc\n")
    subs = {"cam": tmp / "cam.yml", "bad": tmp / "bad.yml", "garbage": tmp / "garbage.csv", "img": tmp / "img.csv"}
    argv = ["solve"] + [a.format(**subs) for a in argv_tail]
    if "--image" not in argv:
        argv += ["--image", str(tmp / "img.csv"), "--object", str(tmp / "obj.csv")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_every_command_has_help():
    for cmd in ([], ["solve"], ["demo"], ["markers"], ["chessboard"], ["template"], ["track"]):
        r = subprocess.run([sys.executable, "-m", "planarpose.cli", *cmd, "--help"], capture_output=True, text=True)
        assert r.returncode == 0 and "usage:" in r.stdout, cmd


def test_application_help_works_without_opencv():
    """The applications' options are documented even where OpenCV is missing."""
    script = (
        "import sys; sys.modules['cv2'] = None; from planarpose.cli import main; sys.exit(main(['track', '--help']))"
    )
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert r.returncode == 0 and "--sigma-px" in r.stdout and "--skip-existing" in r.stdout, r.stderr


def test_demo_runs_and_reports_accuracy_and_timing(capsys, tmp_path):
    assert main(["demo", "--trials", "20", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for scene in ("AR marker 5 cm, near", "AR marker 5 cm, far", "checkerboard", "keypoints"):
        assert scene in out
    assert "IPPE+HO" in out and "IPPE+DLT" in out and "rot median" in out
    if _has_cv2():
        assert "IPPE_SQUARE" in out and "ratio" in out


def _has_cv2() -> bool:
    return importlib.util.find_spec("cv2") is not None


def test_camera_files_of_the_shared_data_parse():
    if not DATA.exists():
        pytest.skip(f"shared data not found at {DATA}")
    K1, d1 = load_camera(DATA / "opencv_samples_chessboard" / "left_intrinsics.yml")
    assert K1.shape == (3, 3) and K1[0, 0] == pytest.approx(535.91573396163199) and d1.size == 5
    K2, d2 = load_camera(DATA / "opencv_samples_chessboard" / "intrinsics.yml")  # M1 / D1 keys
    assert K2[0, 0] == pytest.approx(534.80326845051309) and d2.size == 5
    K3, d3 = load_camera(DATA / "opencv_contrib_aruco" / "tutorial_camera_params.yml")
    assert K3[1, 1] == pytest.approx(628.156) and d3[1] == pytest.approx(-0.206384)


def test_parse_camera_rejects_wrong_sizes():
    with pytest.raises(PlanarPoseError, match="9 values"):
        parse_camera(json.dumps({"K": [1, 2, 3]}))
    with pytest.raises(PlanarPoseError, match="4, 5, 8, 12 or 14"):
        parse_camera(json.dumps({"K": K.tolist(), "dist": [0.1, 0.2, 0.3]}))
    with pytest.raises(PlanarPoseError, match="invalid JSON"):
        parse_camera("{nope", "json")
    assert planarpose.load_camera is load_camera
