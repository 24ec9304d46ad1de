"""The README's Python snippets (quick start, switching from OpenCV, outliers) run as written."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks(start: str, stop: str) -> list[str]:
    text = README.read_text(encoding="utf-8")
    section = text[text.index(start) :]
    section = section[: section.index(stop, len(start))]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


@pytest.mark.parametrize(
    "start, stop",
    [
        ("## Python quick start", "Applications (needs"),
        ("## Switching from OpenCV", "\n## "),
        ("## Outliers, uncertainty and smoothing", "\n## "),
    ],
)
def test_readme_snippets_run(start, stop):
    blocks = python_blocks(start, stop)
    assert blocks, f"no Python block under {start!r}"
    if "import cv2" in "".join(blocks):
        pytest.importorskip("cv2", reason="the snippet uses OpenCV")
    for code in blocks:
        namespace: dict = {}
        exec(compile(code, str(README), "exec"), namespace)
