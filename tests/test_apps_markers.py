"""Marker application: ChArUco board photos (§5.3 protocol), AprilTag photos, synthetic boards
with ground truth, board descriptions and dictionaries."""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

import planarpose
from conftest import DATA
from planarpose.apps import BoardSpec, MarkerDetector, detect_markers, get_dictionary, parse_board, to_jsonable
from planarpose.apps.boards import dictionary_names
from planarpose.apps.geometry import pose_error, rotation_deg
from planarpose.apps.render import board_scene, corner_truth, look_at_pose, marker_truth, render

ARUCO = DATA / "opencv_contrib_aruco"
APRIL = DATA / "apriltag_nasa_swarmathon"
CHARUCO_IMAGES = ["img_00.jpg", "img_01.jpg", "img_02.jpg", "img_03.jpg", "chocclusion_original.jpg"]


def need(folder: Path) -> None:
    if not folder.is_dir():
        pytest.skip(f"real data folder {folder} not found (expected /work/shared/data/{folder.name})")


def charuco_camera() -> tuple[np.ndarray, np.ndarray]:
    fs = cv2.FileStorage(str(ARUCO / "tutorial_camera_charuco.yml"), cv2.FILE_STORAGE_READ)
    K, D = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat().ravel()
    fs.release()
    return K, D


def test_charuco_markers_agree_with_board_pose():
    """Every 20 mm marker's single-marker pose against the board pose from all its markers and
    ChArUco corners (the §5.3 protocol), with the camera calibrated from these very images.

    Measured over 81 markers in 5 photos: one IPPE candidate of every marker lies within 9.2° of
    the board-implied pose (bound 12°), its translation within 7.6 % (bound 10 %); the best-RMS
    candidate is the right branch for 64 of the 81 (the two-fold ambiguity of ~20 px markers);
    board fits 0.69-0.83 px RMS (bound 1 px)."""
    need(ARUCO)
    det = MarkerDetector(charuco_camera(), board="charuco:5x7:0.04:0.02")
    nearest, trans, right, n = [], [], 0, 0
    for name in CHARUCO_IMAGES:
        rec = det.analyse(cv2.imread(str(ARUCO / name)), name)
        assert rec.board is not None and rec.board.charuco_corners >= 16, name
        assert rec.board.pose.rms < 1.0, name
        assert len(rec.markers) >= 13, name
        for m in rec.markers:
            e = m.board_error
            near = min(e["rotation_deg"], e["alternative_rotation_deg"])
            nearest.append(near)
            trans.append(e["translation_pct"])
            right += bool(e["branch_correct"])
            n += 1
            assert m.in_board and len(m.candidates) == 2
            assert m.candidates[0].rms <= m.candidates[1].rms
    print(
        f"\nChArUco: {n} markers; nearest candidate max {max(nearest):.2f} deg, median "
        f"{np.median(nearest):.2f} deg; translation max {max(trans):.2f} %; best-RMS right branch "
        f"{right}/{n}"
    )
    assert n == 81
    assert max(nearest) < 12.0
    assert max(trans) < 10.0
    assert right >= 0.7 * n


def apriltag_reference(path: Path) -> list[np.ndarray]:
    out = []
    for line in path.with_suffix(".txt").read_text().splitlines():
        nums = [float(x) for x in re.findall(r"[-\d.]+", line)]
        if len(nums) == 9:
            out.append(np.array(nums[1:]).reshape(4, 2))
    return out


def test_apriltag_photos_detected_with_low_rms():
    """tag36h11 photos with the assumed camera of the apriltag repository's pose test
    (f = 600 px, centre at the image centre, tag 0.16 m; no intrinsics are published).

    OpenCV 5.1 finds 36 of the 47 reference tags (12/12, 15/25, 9/10: the missing ones are
    12-16 px wide) plus 6 that the reference lacks; every detected tag gets a pose with
    reprojection RMS below 1.4 px (bound 2 px)."""
    need(APRIL)
    found = total = 0
    worst = 0.0
    for path in sorted(APRIL.glob("*.jpg")):
        img = cv2.imread(str(path))
        h, w = img.shape[:2]
        K = np.array([[600.0, 0, w / 2], [0, 600.0, h / 2], [0, 0, 1]])
        markers = detect_markers(img, (K, None), "DICT_APRILTAG_36h11", 0.16)
        ref = apriltag_reference(path)
        centres = np.array([m.corners.mean(0) for m in markers])
        d = np.linalg.norm(centres[:, None] - np.array([r.mean(0) for r in ref])[None], axis=2)
        found += int((d.min(0) < 5).sum())
        total += len(ref)
        assert all(m.id == 0 for m in markers)
        assert all(m.candidates[0].in_front for m in markers)
        worst = max(worst, max(m.candidates[0].rms for m in markers))
        if path.name.startswith("33369213973"):
            assert (d.min(0) < 5).all()  # every reference tag of the first photo
    print(f"\nAprilTag: {found}/{total} reference tags detected, worst best-candidate RMS {worst:.2f} px")
    assert found >= 34
    assert worst < 2.0


def test_synthetic_board_poses_match_ground_truth():
    """A rendered GridBoard: every marker's right-branch candidate and the board pose agree with
    the ground truth."""
    board = BoardSpec("grid", (3, 2), marker_length=0.05, separation=0.01)
    K = np.array([[700.0, 0, 319.5], [0, 700.0, 239.5], [0, 0, 1]])
    R, t = look_at_pose(0.5, 30.0, 40.0, 5.0, centre=(0.08, 0.055, 0.0))
    img = render(board_scene(board), K, R, t, (640, 480), rng=np.random.default_rng(3))
    det = MarkerDetector((K, None), board=board)
    rec = det.analyse(img)
    assert sorted(m.id for m in rec.markers) == list(range(6))
    truth, corners = marker_truth(board, R, t), corner_truth(board, R, t, K)
    for m in rec.markers:
        assert np.sqrt(np.mean(np.sum((m.corners - corners[m.id]) ** 2, 1))) < 0.5
        near = min(rotation_deg(c.R, truth[m.id][0]) for c in m.candidates)
        assert near < 3.0
    e = pose_error(rec.board.pose.R, rec.board.pose.t, R, t)
    assert e["rotation_deg"] < 0.5 and e["translation_pct"] < 1.5
    # Records are plain data: JSON round trip keeps candidates, R/t/rvec/rms/in_front.
    data = json.loads(json.dumps(to_jsonable(rec)))
    c0 = data["markers"][0]["candidates"][0]
    assert set(c0) == {"rvec", "t", "R", "rms", "in_front"}
    assert data["board"]["kind"] == "grid" and len(data["markers"]) == 6


def test_board_descriptions_and_dictionaries(tmp_path):
    g = parse_board("grid:5x7:0.04:0.01:3", "DICT_4X4_50")
    assert g.kind == "grid" and g.first_id == 3 and g.dictionary == "DICT_4X4_50"
    assert sorted(g.marker_corners())[:2] == [3, 4]
    (tmp_path / "b.yaml").write_text("type: charuco\nsize: [5, 7]\nsquare_length: 0.04\nmarker_length: 0.02\n")
    c = parse_board(str(tmp_path / "b.yaml"))
    assert c.kind == "charuco" and c.square_length == 0.04 and len(c.marker_corners()) == 17
    (tmp_path / "g.json").write_text(
        json.dumps({"type": "grid", "size": [2, 2], "marker_length": 1.0, "separation": 0.5})
    )
    assert parse_board(str(tmp_path / "g.json")).extent() == (2.5, 2.5)
    # The marker frame sits in the board frame as x → x, y → −y, z → −z at the marker centre.
    Rbm, tbm = parse_board(str(tmp_path / "g.json")).marker_in_board(0)
    assert np.allclose(Rbm, np.diag([1, -1, -1])) and np.allclose(tbm, [0.5, 0.5, 0])
    for bad in ("grid:5x7:0.04", "hex:5x7:1:1", "charuco:5x7:0.02:0.04"):
        with pytest.raises(planarpose.PlanarPoseError):
            parse_board(bad)
    names = dictionary_names()
    assert "DICT_APRILTAG_36h11" in names and "DICT_ARUCO_ORIGINAL" in names
    for n in ("DICT_6X6_250", "6x6_250", "apriltag_36h11", "DICT_APRILTAG_36H11"):
        assert get_dictionary(n).markerSize in (6,)
    with pytest.raises(planarpose.PlanarPoseError, match="unknown dictionary"):
        get_dictionary("DICT_9X9_1")
    if (ARUCO / "tutorial_dict.yml").is_file():
        assert get_dictionary(str(ARUCO / "tutorial_dict.yml")).bytesList.shape[0] == 35


def test_custom_dictionary_gridboard_photo():
    """gboriginal.png: all 35 markers of the custom tutorial dictionary are found, and the board
    pose from all of them fits within 3 px RMS (the published camera file does not match this
    photo well, see SOURCE.md)."""
    need(ARUCO)
    K = np.array([[628.158, 0, 324.099], [0, 628.156, 260.908], [0, 0, 1]])
    D = np.array([0.0995485, -0.206384, 0.00754589, 0.00336531, 0])
    board = BoardSpec("grid", (5, 7), marker_length=0.04, separation=0.01, dictionary=str(ARUCO / "tutorial_dict.yml"))
    rec = MarkerDetector((K, D), board=board).analyse(cv2.imread(str(ARUCO / "gboriginal.png")))
    assert sorted(m.id for m in rec.markers) == list(range(35))
    print(f"\ngboriginal board rms {rec.board.pose.rms:.2f} px")
    assert rec.board.pose.rms < 3.0
