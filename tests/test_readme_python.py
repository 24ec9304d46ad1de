"""Every Python block of the README runs as written, on data the package ships or makes."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks() -> list[tuple[str, str]]:
    """(the heading above it, code) for each ```python block, in order."""
    text = README.read_text(encoding="utf-8")
    blocks = []
    for m in re.finditer(r"```python\n(.*?)```", text, flags=re.S):
        headings = re.findall(r"^## (.+)$", text[: m.start()], flags=re.M)
        blocks.append((headings[-1] if headings else "top", m.group(1)))
    return blocks


BLOCKS = python_blocks()


def test_the_readme_has_the_expected_python_blocks():
    # The quick start, the applications, switching from OpenCV, outliers/uncertainty/smoothing.
    sections = [h for h, _ in BLOCKS]
    assert len(BLOCKS) >= 4, sections
    for wanted in ("Python quick start", "Switching from OpenCV", "Outliers, uncertainty and smoothing"):
        assert wanted in sections, sections


@pytest.mark.parametrize("index", range(len(BLOCKS)), ids=[f"{i}-{h}" for i, (h, _) in enumerate(BLOCKS)])
def test_readme_block_runs(index):
    _, code = BLOCKS[index]
    if re.search(r"^import cv2|^from planarpose\.apps", code, flags=re.M):
        pytest.importorskip("cv2", reason="the snippet uses OpenCV")
    namespace: dict = {}
    exec(compile(code, f"{README}:block{index}", "exec"), namespace)
