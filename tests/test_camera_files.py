"""Calibration files: every format read into the same CameraFile (pinned values, fixtures
under tests/data/cameras/ written from each format's documentation), COLMAP's models mapped
exactly onto OpenCV's (projections agree), inline intrinsics with skew, and every malformed
entry refused with a PlanarPoseError that names it."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import planarpose
from planarpose import PlanarPoseError
from planarpose.camera_io import load_camera, parse_camera, parse_inline_camera, read_camera_file

CAMERAS = Path(__file__).resolve().parent / "data" / "cameras"

K_OPENCV = [[912.34567890123451, 0.0, 640.125], [0.0, 918.76543210987654, 360.25], [0.0, 0.0, 1.0]]
D_OPENCV = [-0.21, 0.043, 0.0012, -0.0007, -0.005]


@pytest.mark.parametrize(
    "name, camera, K, dist, model, size, label, fmt",
    [
        ("opencv_calibration.yml", None, K_OPENCV, D_OPENCV, "opencv", (1280, 720), "camera_matrix", "OpenCV YAML"),
        ("opencv_calibration.xml", None, K_OPENCV, D_OPENCV, "opencv", (1280, 720), "camera_matrix", "OpenCV XML"),
        ("opencv_filestorage.json", None, K_OPENCV, D_OPENCV, "opencv", (1280, 720), "camera_matrix", "OpenCV JSON"),
        ("plain_rows.json", None, K_OPENCV, D_OPENCV, "opencv", None, "camera_matrix", "OpenCV JSON"),
        (
            "opencv_fisheye.yml",
            None,
            [[331.5, 0, 511.75], [0, 332.25, 383.5], [0, 0, 1]],
            [0.011, -0.0032, 0.0004, -5e-05],
            "fisheye",
            (1024, 768),
            "camera_matrix",
            "OpenCV YAML",
        ),
        (
            "ros_plumb_bob.yaml",
            None,
            [[476.25, 0, 351.5], [0, 478.75, 209.125], [0, 0, 1]],
            [-0.3125, 0.0925, -0.00041, 0.00035, 0.0],
            "opencv",
            (640, 480),
            "narrow_stereo/left",
            "ROS camera_info",
        ),
        (
            "ros_rational_polynomial.yaml",
            None,
            [[1012.5, 0, 959.5], [0, 1013.75, 539.5], [0, 0, 1]],
            [0.5, -0.04, 0.0003, -0.0002, 0.001, 0.9, 0.02, 0.003],
            "opencv",
            (1920, 1080),
            "wide",
            "ROS camera_info",
        ),
        (
            "ros_equidistant.yaml",
            None,
            [[286.25, 0, 424.5], [0, 286.5, 400.25], [0, 0, 1]],
            [-0.0105, 0.0475, -0.0445, 0.0085],
            "fisheye",
            (848, 800),
            "tracking_fisheye",
            "ROS camera_info",
        ),
        (
            "kalibr_camchain.yaml",
            None,
            [[458.625, 0, 367.125], [0, 457.25, 248.375], [0, 0, 1]],
            [-0.2834, 0.0739, 0.00019, 1.76e-05],
            "opencv",
            (752, 480),
            "cam0",
            "Kalibr camchain",
        ),
        (
            "kalibr_camchain.yaml",
            "cam1",
            [[190.875, 0, 254.75], [0, 190.5, 256.25], [0, 0, 1]],
            [0.0034, -0.0021, 0.00055, -0.00011],
            "fisheye",
            (512, 512),
            "cam1",
            "Kalibr camchain",
        ),
        (
            "colmap_cameras.txt",
            "3",
            [[2559.75, 0, 1535.0], [0, 2559.75, 1151.0], [0, 0, 1]],
            [-0.0218, 0, 0, 0],
            "opencv",
            (3072, 2304),
            "3",
            "COLMAP SIMPLE_RADIAL",
        ),
        (
            "colmap_cameras.txt",
            "6",
            [[1012.5, 0, 959.5], [0, 1013.75, 539.5], [0, 0, 1]],
            [0.5, -0.04, 0.0003, -0.0002, 0.001, 0.9, 0.02, 0.003],
            "opencv",
            (1920, 1080),
            "6",
            "COLMAP FULL_OPENCV",
        ),
    ],
)
def test_every_format_reads_into_the_same_record(name, camera, K, dist, model, size, label, fmt):
    cam = read_camera_file(CAMERAS / name, camera=camera)
    assert cam.K.tolist() == K and cam.dist.tolist() == dist  # exact: the file's decimal values
    assert (cam.model, cam.image_size, cam.name, cam.format) == (model, size, label, fmt)


def test_opencv_files_agree_with_cv2_filestorage():
    cv2 = pytest.importorskip("cv2")
    for name in ("opencv_calibration.yml", "opencv_calibration.xml", "opencv_filestorage.json", "opencv_fisheye.yml"):
        fs = cv2.FileStorage(str(CAMERAS / name), cv2.FILE_STORAGE_READ)
        K, D = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat().ravel()
        fs.release()
        cam = read_camera_file(CAMERAS / name)
        assert np.array_equal(cam.K, K) and np.array_equal(cam.dist, D), name


def _colmap_project(model: str, p: list, X: np.ndarray) -> np.ndarray:
    """COLMAP's CamToImg for the supported models, written from its documented equations, in
    COLMAP's pixel convention (top-left pixel centre at (0.5, 0.5))."""
    u, v = X[:, 0] / X[:, 2], X[:, 1] / X[:, 2]
    if model in ("SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL", "SIMPLE_RADIAL_FISHEYE", "RADIAL_FISHEYE"):
        fx = fy = p[0]
        cx, cy, extra = p[1], p[2], p[3:]
    else:
        fx, fy, cx, cy, extra = p[0], p[1], p[2], p[3], p[4:]
    r2 = u * u + v * v
    if model.endswith("FISHEYE"):
        k = list(extra) + [0.0] * (4 - len(extra))
        r = np.sqrt(r2)
        th = np.arctan(r)
        thd = th * (1 + k[0] * th**2 + k[1] * th**4 + k[2] * th**6 + k[3] * th**8)
        ud, vd = u * thd / r, v * thd / r
    elif model in ("SIMPLE_PINHOLE", "PINHOLE"):
        ud, vd = u, v
    elif model in ("SIMPLE_RADIAL", "RADIAL"):
        k = list(extra) + [0.0]
        radial = k[0] * r2 + k[1] * r2 * r2
        ud, vd = u + u * radial, v + v * radial
    else:
        k1, k2, p1, p2 = extra[:4]
        k3, k4, k5, k6 = list(extra[4:]) + [0.0] * (8 - len(extra))
        radial = (1 + k1 * r2 + k2 * r2**2 + k3 * r2**3) / (1 + k4 * r2 + k5 * r2**2 + k6 * r2**3)
        ud = u * radial + 2 * p1 * u * v + p2 * (r2 + 2 * u * u)
        vd = v * radial + 2 * p2 * u * v + p1 * (r2 + 2 * v * v)
    return np.c_[fx * ud + cx, fy * vd + cy]


def test_colmap_models_map_exactly_onto_opencv_and_fisheye():
    """Every supported COLMAP model projects points to the same pixels as OpenCV's model with
    the mapped K and coefficients (cv2.projectPoints or cv2.fisheye.projectPoints), once COLMAP's
    half-pixel origin is accounted for: agreement to 1e-9 px."""
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(20240601)
    X = np.c_[rng.uniform(-0.6, 0.6, (200, 2)), np.ones(200)] * rng.uniform(1, 5, (200, 1))
    lines = [ln.split() for ln in (CAMERAS / "colmap_cameras.txt").read_text().splitlines() if ln[:1].isdigit()]
    checked = []
    for fields in lines:
        cam_id, model, params = fields[0], fields[1], [float(v) for v in fields[4:]]
        if model == "FOV":
            with pytest.raises(PlanarPoseError, match="FOV has no OpenCV equivalent"):
                read_camera_file(CAMERAS / "colmap_cameras.txt", camera=cam_id)
            continue
        cam = read_camera_file(CAMERAS / "colmap_cameras.txt", camera=cam_id)
        expected = _colmap_project(model, params, X) - 0.5
        if cam.model == "fisheye":
            got, _ = cv2.fisheye.projectPoints(X.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, cam.dist)
        else:
            got, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), cam.K, cam.dist if cam.dist.size else None)
        np.testing.assert_allclose(got.reshape(-1, 2), expected, rtol=0, atol=1e-9, err_msg=model)
        checked.append(model)
    assert len(checked) == 9


def test_camera_selection_and_refusals():
    chain = CAMERAS / "kalibr_camchain.yaml"
    assert read_camera_file(chain, camera="1").name == "cam1"  # a bare index means camN
    with pytest.raises(PlanarPoseError, match=r"has no camera 'cam5' \(it holds cam0, cam1, cam2\)"):
        read_camera_file(chain, camera="cam5")
    with pytest.raises(PlanarPoseError, match="camera_model 'omni' is not supported"):
        read_camera_file(chain, camera="cam2")
    with pytest.raises(PlanarPoseError, match="holds cameras 1, 2, 3, 4, 5, 6, 7, 8, 9, 10: pick one with camera=ID"):
        read_camera_file(CAMERAS / "colmap_cameras.txt")
    with pytest.raises(PlanarPoseError, match="holds one camera"):
        read_camera_file(CAMERAS / "opencv_calibration.yml", camera="cam1")


def test_load_camera_returns_a_camera_of_either_model():
    cam = load_camera(CAMERAS / "ros_plumb_bob.yaml")
    assert isinstance(cam, planarpose.Camera) and cam.model == "opencv"
    K, dist = cam  # the former (K, dist) return still unpacks
    assert K.shape == (3, 3) and dist.size == 5 and K.flags.writeable
    file = read_camera_file(CAMERAS / "ros_plumb_bob.yaml")
    assert np.array_equal(K, file.K) and np.array_equal(dist, file.dist)
    assert cam.image_size == file.image_size
    for name, camera in (
        ("ros_equidistant.yaml", None),
        ("kalibr_camchain.yaml", "cam1"),
        ("opencv_fisheye.yml", None),
    ):
        fish = load_camera(CAMERAS / name, camera=camera)
        file = read_camera_file(CAMERAS / name, camera=camera)
        assert fish.model == "fisheye" and np.array_equal(fish.dist, file.dist) and np.array_equal(fish.K, file.K)
        with pytest.raises(PlanarPoseError, match="fisheye Camera does not unpack"):
            K, dist = fish
        with pytest.raises(PlanarPoseError, match=r"fisheye calibration .* use planarpose\.Camera"):
            file.opencv()
    assert planarpose.load_camera is load_camera


def test_inline_cameras_with_skew_and_fisheye():
    cam = parse_inline_camera("800, 810, 320, 240, skew=0.5, -0.1, 0.01, 0.001, -0.002")
    assert cam.K.tolist() == [[800, 0.5, 320], [0, 810, 240], [0, 0, 1]]
    assert cam.dist.tolist() == [-0.1, 0.01, 0.001, -0.002] and cam.model == "opencv"
    assert read_camera_file("800,800,320,240").dist.size == 0
    fish = read_camera_file("fisheye:300,301,320,240,0.01,0.002,0,0")
    assert fish.model == "fisheye" and fish.dist.tolist() == [0.01, 0.002, 0, 0]
    K, _ = load_camera("700,700,319.5,239.5,skew=1.25")
    assert K[0, 1] == 1.25


@pytest.mark.parametrize(
    "spec, message",
    [
        ("800,-800,320,240", "focal lengths must be positive"),
        ("0,800,320,240", "focal lengths must be positive"),
        ("nan,800,320,240", "not a finite number"),
        ("1e999,800,320,240", "not a finite number"),
        ("800,800,320,inf", "not a finite number"),
        ("800,800,320,240,skew=x", "'x' is not a number"),
        ("800,800,320,240,0.1,skew=1", "only skew= may be named"),
        ("800,800,320,240,0.1,0.2,0.3", "4, 5, 8, 12 or 14"),
        ("fisheye:800,800,320,240,0.1", "fisheye distortion takes 4"),
        ("800,800,320", "expected fx,fy,cx,cy"),
        ("cam.yml", "camera file not found: cam.yml"),
        ("800,800,1_0,240", "'1_0': digit separators"),
    ],
)
def test_inline_cameras_must_be_finite_and_positive(spec, message):
    with pytest.raises(PlanarPoseError, match=message):
        read_camera_file(spec)


@pytest.mark.parametrize(
    "text, message",
    [
        # JSON: non-numeric, ragged, wrong size, booleans, strings, a malformed distortion entry.
        (
            '{"camera_matrix": [[800, 0, "a"], [0, 800, 240], [0, 0, 1]]}',
            r"camera_matrix\[0\]\[2\]: 'a' is not a number",
        ),
        ('{"camera_matrix": [[800, 0, 320], [0, 800], [0, 0, 1]]}', "rows of different lengths"),
        ('{"camera_matrix": [800, 0, 320, 0, 800, 240, 0, 0]}', "must have 9 values"),
        ('{"camera_matrix": [true, 0, 320, 0, 800, 240, 0, 0, 1]}', "expected a number, got True"),
        ('{"K": [800, 0, 320, 0, 800, 240, 0, 0, 1], "dist": [0.1, "x", 0, 0]}', r"dist\[1\]: 'x' is not a number"),
        ('{"K": [800, 0, 320, 0, 800, 240, 0, 0, 1], "dist": {"rows": 1}}', "dist: a matrix mapping needs data"),
        ('{"K": [800, 0, 320, 0, 800, 240, 0, 0, 1], "dist": [[0.1, 0], [0]]}', "rows of different lengths"),
        ('{"K": [800, 0, 320, 0, 800, 240, 0, 0, 1], "dist": "0.1 0 0 0"}', "dist: expected a matrix"),
        (
            '{"K": [800, 0, 320, 0, 800, 240, 0, 0, 1], "distortion_coefs": [0.1, 0, 0, 0]}',
            "distortion entry 'distortion_coefs'",
        ),
        ('{"K": [800, 0, 320, 0, 800, 240, 0, 0, 1], "D": [0.1, 0, 0]}', "4, 5, 8, 12 or 14"),
        ('{"K": [800, 0, 320, 0, 800, 240, 0, 0, 2]}', r"must be \[\[fx, s, cx\], \[0, fy, cy\], \[0, 0, 1\]\]"),
        ('{"K": [800, 0, 320, 0, 800, 240, 0, 0, 1], "K": [1]}', "duplicate key 'K'"),
        ('{"camera_matrix": {"rows": 3, "cols": 3, "data": [1, 2]}}', "2 values for a 3x3 matrix"),
        ('{"camera_matrix": {"rows": "3", "cols": -3, "data": [1, 2]}}', "cols: expected a positive integer"),
        ('{"camera_matrix": [800, 0, 320, 0, 800, 240, 0, 0, NaN]}', "not a finite number"),
        ("[1, 2, 3]", "holds a list"),
        ("{nope", "invalid JSON"),
        # YAML (OpenCV and plain): the same entries.
        ("camera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n  data: [1, 2, 3]\n", "3 values for a 3x3"),
        ("camera_matrix: [[800, 0, 320], [0, 800, 240], [0, 0, one]]\n", r"\[2\]\[2\]: 'one' is not a number"),
        ("camera_matrix: [800, 0, 320, 0, 800, 240, 0, 0, 1]\ndistortion_coefficients: [0.1, 0.2, abc, 0]\n", "'abc'"),
        ("camera_matrix: [800, 0, 320, 0, 800, 240, 0, 0, 1]\ndistortion_model: fov\n", "distortion_model 'fov'"),
        ("camera_matrix: !!python/object:os.system [ls]\n", "tag !!python/object:os.system is not accepted"),
        ("camera_matrix: &k [800, 0, 320, 0, 800, 240, 0, 0, 1]\nK: *k\n", "anchors"),
        ("just a sentence, nothing more\n", "holds a string; tried OpenCV YAML/XML/JSON, ROS camera_info, Kalibr"),
        ("image_width: 640\n", "no camera matrix found"),
        # XML.
        (
            "<opencv_storage><camera_matrix type_id='opencv-matrix'><rows>3</rows><cols>3</cols><dt>d</dt>"
            "<data>1 2 x 4 5 6 7 8 9</data></camera_matrix></opencv_storage>",
            "'x' is not a number",
        ),
        (
            "<opencv_storage><camera_matrix><rows>three</rows><cols>3</cols><data>1 2 3 4 5 6 7 8 9</data>"
            "</camera_matrix></opencv_storage>",
            "rows: expected a positive integer",
        ),
        ("<opencv_storage><camera_matrix><data>1 2 3</data></camera_matrix></opencv_storage>", "must have 9 values"),
        ('<!DOCTYPE x [<!ENTITY a "b">]><opencv_storage></opencv_storage>', "DOCTYPE or entities"),
        ("<opencv_storage><camera_matrix>", "invalid XML"),
        # COLMAP.
        ("1 PINHOLE 640 480 800 800 320\n", "PINHOLE takes 4 parameters"),
        ("1 PINHOLE 640 480 800 800 320 2_40\n", "'2_40': digit separators"),
        ("1 BROWN 640 480 800 800 320 240\n", "unknown COLMAP model 'BROWN'"),
        ("1 PINHOLE 640 480 800 800 320 240\n1 PINHOLE 640 480 800 800 320 240\n", "camera 1 appears twice"),
    ],
)
def test_malformed_entries_are_errors_naming_them(text, message):
    with pytest.raises(PlanarPoseError, match=message):
        parse_camera(text)


def test_denial_of_service_inputs_are_refused_without_expanding_them(tmp_path):
    """The YAML alias bomb of issue 8 (255 bytes here, GiBs once expanded), an unclosed
    !!opencv-matrix repeated over 1.9 MB (quadratic for the old regex), deep nesting, and a file
    beyond the size cap all give one error; a FIFO and /dev/zero are refused without blocking."""
    bomb = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + "".join(
        f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n" for p, c in zip("abcde", "bcdef")
    )
    with pytest.raises(PlanarPoseError, match="anchors"):
        parse_camera(bomb + "camera_matrix: *f\n")
    unclosed = ("m: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1\n") * 30000
    with pytest.raises(PlanarPoseError, match="unclosed"):
        parse_camera(unclosed)
    for deep in ("camera_matrix: " + "[" * 5000 + "]" * 5000, '{"K": ' + "[" * 100000 + "]" * 100000 + "}"):
        with pytest.raises(PlanarPoseError, match="nested"):
            parse_camera(deep)
    big = tmp_path / "big.yml"
    big.write_bytes(b"#" * (5 << 20))
    with pytest.raises(PlanarPoseError, match="more than the 4 MiB accepted"):
        load_camera(big)
    fifo = tmp_path / "fifo.yml"
    import os

    os.mkfifo(fifo)
    with pytest.raises(PlanarPoseError, match="not a regular file"):
        load_camera(fifo)
    if Path("/dev/zero").exists():
        with pytest.raises(PlanarPoseError, match="not a regular file"):
            load_camera("/dev/zero")
    with pytest.raises(PlanarPoseError, match="is a folder"):
        load_camera(tmp_path)
    with pytest.raises(PlanarPoseError, match="not a text file"):
        (tmp_path / "bin.yml").write_bytes(b"\xff\xfe\x00garbage")
        load_camera(tmp_path / "bin.yml")


def test_wrong_argument_types_are_planarpose_errors():
    with pytest.raises(PlanarPoseError, match="must be a file path"):
        load_camera(None)
    with pytest.raises(PlanarPoseError, match="selects a camera by name"):
        load_camera(CAMERAS / "kalibr_camchain.yaml", camera=1)
    with pytest.raises(PlanarPoseError, match="unknown camera file format"):
        parse_camera("{}", fmt="toml")


def test_shared_data_calibration_files_still_parse():
    from conftest import DATA

    if not DATA.exists():
        pytest.skip(f"shared data not found at {DATA}")
    K1, d1 = load_camera(DATA / "opencv_samples_chessboard" / "left_intrinsics.yml")
    assert K1[0, 0] == 535.91573396163199 and d1.size == 5
    K2, d2 = load_camera(DATA / "opencv_samples_chessboard" / "intrinsics.yml")  # stereo: M1/D1
    K3, d3 = load_camera(DATA / "opencv_samples_chessboard" / "intrinsics.yml", camera="2")
    assert K2[0, 2] == 3.3568643204394891e02 and K3[0, 2] == 3.3455744527912015e02
    assert d2[0] == 2.9589439552724328e-01 and d3[0] == -1.6916358306948096e-01


def test_pure_numpy_parts_import_without_opencv(tmp_path):
    """With cv2 unimportable: camera files read, the Tracker runs, and an OpenCV command says in
    one line what to install."""
    script = textwrap.dedent(
        f"""
        import sys
        sys.modules["cv2"] = None  # import cv2 now raises ImportError
        import numpy as np
        from planarpose.camera_io import read_camera_file
        from planarpose.apps.tracking import Tracker
        from planarpose.apps.geometry import CandidateRecord
        from planarpose.apps.outputs import dumps
        cam = read_camera_file({str(CAMERAS / "kalibr_camchain.yaml")!r})
        c = CandidateRecord(np.eye(3), np.array([0, 0, 1.0]), np.zeros(3), 0.1, True)
        tp = Tracker().update_candidates(7, 0, [c, c])
        print(cam.name, tp.id, tp.choice, dumps({{"a": float("inf")}}))
        assert "cv2" not in sys.modules or sys.modules["cv2"] is None
        from planarpose.cli import main
        sys.exit(main(["markers", "x.png", "--camera", "800,800,320,240", "--marker-length", "1"]))
        """
    )
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.stdout.strip() == 'cam0 7 0 {"a": null, "non_finite": {"/a": "inf"}}', r.stderr
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.count("\n") == 1 and "needs OpenCV" in r.stderr and "pip install 'planarpose[cv]'" in r.stderr


def test_json_fixture_round_trip_matches_the_yaml():
    """The same camera written in three syntaxes is the same record."""
    a = read_camera_file(CAMERAS / "opencv_calibration.yml")
    b = read_camera_file(CAMERAS / "opencv_filestorage.json")
    c = read_camera_file(CAMERAS / "opencv_calibration.xml")
    for other in (b, c):
        assert np.array_equal(a.K, other.K) and np.array_equal(a.dist, other.dist)
    assert json.loads((CAMERAS / "plain_rows.json").read_text())["camera_matrix"] == a.K.tolist()
