"""Packaging (issue 11 §4): the extras scheme, README links that work on a package index page,
``planarpose demo --quick``, and the one-line message where OpenCV is missing. The wheel itself
is built and installed without Rust by .ci/wheel-smoke."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from planarpose.cli import main

ROOT = Path(__file__).resolve().parents[1]
OPENCV_BUILDS = {"opencv-python", "opencv-python-headless", "opencv-contrib-python", "opencv-contrib-python-headless"}


def _project() -> dict:
    tomllib = pytest.importorskip("tomllib", reason="tomllib is in the standard library from Python 3.11")
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def _names(requirements: list[str]) -> list[str]:
    return [re.split(r"[<>=!~;\s]", r, maxsplit=1)[0] for r in requirements]


def test_each_extra_brings_at_most_one_opencv_and_test_refers_to_cv():
    """[apps] brings no OpenCV (for an environment that has one), each cv flavour exactly one
    and the rest through [apps]; [test] refers to [cv] instead of repeating it."""
    extras = _project()["optional-dependencies"]
    assert not OPENCV_BUILDS & set(_names(extras["apps"]))
    flavours = {
        "cv": "opencv-python-headless",
        "cv-gui": "opencv-python",
        "cv-contrib": "opencv-contrib-python-headless",
    }
    for extra, build in flavours.items():
        names = _names(extras[extra])
        assert "planarpose[apps]" in names, extra
        assert OPENCV_BUILDS & set(names) == {build}, extra
    assert "planarpose[cv]" in _names(extras["test"])
    assert not set(_names(extras["test"])) & (OPENCV_BUILDS | set(_names(extras["apps"])))


def test_metadata_names_one_project_and_every_supported_python():
    project = _project()
    urls = project["urls"]
    assert all(u.startswith("https://github.com/planarpose/planarpose") for u in urls.values()), urls
    assert {"Homepage", "Repository", "Documentation", "Issues"} <= set(urls)
    versions = [c.rsplit(" ", 1)[1] for c in project["classifiers"] if re.fullmatch(r".*Python :: 3\.\d+", c)]
    assert versions == ["3.9", "3.10", "3.11", "3.12", "3.13"] and project["requires-python"] == ">=3.9"
    # PEP 639: an SPDX expression and the licence file; no "License ::" classifier beside it.
    assert project["license"] == "BSD-3-Clause" and project["license-files"] == ["LICENSE"]
    assert (ROOT / "LICENSE").read_text().startswith("BSD 3-Clause License")
    assert not any(c.startswith("License ::") for c in project["classifiers"])
    assert project["authors"] == [{"name": "the planarpose developers"}]


def test_readme_links_are_absolute():
    """A package index shows the README without the repository around it: relative links and
    in-page anchors (which PyPI does not generate) would be dead there."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    targets = re.findall(r"\]\(([^)\s]+)\)", text) + re.findall(r"<(https?://[^>]+)>", text)
    assert len(targets) >= 10
    relative = [t for t in targets if not t.startswith("https://")]
    assert not relative, relative
    anchors = {t.split("#", 1)[1] for t in targets if t.startswith("https://github.com/planarpose/planarpose#")}
    headings = {re.sub(r"[^a-z0-9 -]", "", h.lower()).replace(" ", "-") for h in re.findall(r"(?m)^## (.+)$", text)}
    assert anchors and anchors <= headings, anchors - headings


def test_demo_quick_runs_every_section_on_fewer_scenes(capsys, tmp_path):
    assert main(["demo", "--quick", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "planarpose demo: 40 seeded scenes per configuration" in out
    for section in ("AR marker 5 cm, near", "AR marker 5 cm, far", "checkerboard", "keypoints", "IPPE+HO"):
        assert section in out
    try:
        import cv2  # noqa: F401
    except ImportError:
        return
    assert "Time per call, median of 3 blocks" in out and "board pose from" in out
    assert (tmp_path / "demo_markers.png").is_file()


def test_an_application_module_without_opencv_says_what_to_install():
    script = (
        "import sys; sys.modules['cv2'] = None\n"
        "import planarpose, planarpose.apps.tracking\n"  # the library and the numpy parts work
        "try:\n    import planarpose.apps.markers\n"
        "except ImportError as e:\n    print(type(e).__name__); print(e)\n"
    )
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    name, message = r.stdout.strip().split("\n")
    assert name == "OpenCVMissing", r.stderr
    assert "needs OpenCV >= 4.7" in message and "pip install 'planarpose[cv]'" in message
    assert "'planarpose[apps]' beside your own opencv-python" in message
