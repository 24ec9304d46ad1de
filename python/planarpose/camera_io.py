"""Camera files: OpenCV calibration files (YAML or XML, as OpenCV's calibration tools write
them, with camera_matrix and distortion_coefficients) and JSON.

No OpenCV or PyYAML needed: OpenCV's FileStorage matrices are parsed directly.
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Dict, List, Tuple, Union

import numpy as np

from ._api import PlanarPoseError

#: Accepted names of the intrinsic matrix and of the distortion vector, first match wins.
MATRIX_KEYS = ("camera_matrix", "cameraMatrix", "K", "intrinsics", "M1", "M", "mtx")
DIST_KEYS = ("distortion_coefficients", "dist_coeffs", "distCoeffs", "distortion", "D1", "D", "dist")

_YAML_MATRIX = re.compile(
    r"^(?P<name>[A-Za-z_][\w]*)\s*:\s*!!opencv-matrix\s*"
    r"rows\s*:\s*(?P<rows>\d+)\s*cols\s*:\s*(?P<cols>\d+)\s*dt\s*:\s*\w+\s*"
    r"data\s*:\s*\[(?P<data>[^\]]*)\]",
    re.MULTILINE,
)


def _numbers(text: str) -> List[float]:
    try:
        return [float(x) for x in re.split(r"[\s,]+", text.strip()) if x]
    except ValueError as e:
        raise PlanarPoseError(f"bad number in matrix data: {e}") from None


def _parse_yaml(text: str) -> Dict[str, np.ndarray]:
    out = {}
    for m in _YAML_MATRIX.finditer(text):
        vals = _numbers(m.group("data"))
        rows, cols = int(m.group("rows")), int(m.group("cols"))
        if len(vals) != rows * cols:
            raise PlanarPoseError(f"matrix {m.group('name')} has {len(vals)} values, expected {rows}x{cols}")
        out[m.group("name")] = np.array(vals, dtype=np.float64).reshape(rows, cols)
    if not out:
        # Plain YAML (no OpenCV tags): fall back to PyYAML when it is installed.
        try:
            import yaml  # type: ignore
        except ImportError:
            raise PlanarPoseError("no !!opencv-matrix entries found (install PyYAML to read plain YAML)") from None
        try:
            doc = yaml.safe_load(re.sub(r"^%YAML.*$", "", text, flags=re.MULTILINE))
        except yaml.YAMLError as e:
            raise PlanarPoseError(f"invalid YAML: {e}") from None
        if isinstance(doc, dict):
            out = {k: np.asarray(v, dtype=np.float64) for k, v in doc.items() if isinstance(v, (list, tuple))}
    return out


def _parse_xml(text: str) -> Dict[str, np.ndarray]:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise PlanarPoseError(f"invalid XML: {e}") from None
    out = {}
    for node in root:
        data = node.find("data")
        if data is None or data.text is None:
            continue
        vals = _numbers(data.text)
        rows, cols = node.findtext("rows"), node.findtext("cols")
        a = np.array(vals, dtype=np.float64)
        if rows and cols:
            if len(vals) != int(rows) * int(cols):
                raise PlanarPoseError(f"matrix {node.tag} has {len(vals)} values, expected {rows}x{cols}")
            a = a.reshape(int(rows), int(cols))
        out[node.tag] = a
    return out


def _parse_json(text: str) -> Dict[str, np.ndarray]:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise PlanarPoseError(f"invalid JSON: {e}") from None
    if not isinstance(doc, dict):
        raise PlanarPoseError("a JSON camera file must be an object with camera_matrix (and distortion_coefficients)")
    out = {}
    for k, v in doc.items():
        if isinstance(v, dict) and "data" in v:  # OpenCV's own JSON FileStorage layout
            a = np.asarray(v["data"], dtype=np.float64)
            if "rows" in v and "cols" in v:
                a = a.reshape(int(v["rows"]), int(v["cols"]))
            out[k] = a
        elif isinstance(v, (list, tuple)):
            try:
                out[k] = np.asarray(v, dtype=np.float64)
            except (TypeError, ValueError):
                continue
    return out


def parse_camera(text: str, fmt: str = "auto") -> Tuple[np.ndarray, np.ndarray]:
    """(K (3, 3), dist (k,)) from the text of a camera file; ``fmt`` is yaml, xml, json or auto."""
    s = text.lstrip()
    if fmt == "auto":
        fmt = "xml" if s.startswith("<") else "json" if s.startswith("{") else "yaml"
    entries = {"yaml": _parse_yaml, "xml": _parse_xml, "json": _parse_json}[fmt](text)
    K = next((entries[k] for k in MATRIX_KEYS if k in entries), None)
    if K is None:
        raise PlanarPoseError(f"no camera matrix found (looked for {', '.join(MATRIX_KEYS)})")
    K = np.asarray(K, dtype=np.float64)
    if K.size != 9:
        raise PlanarPoseError(f"the camera matrix must have 9 values, got {K.size}")
    K = K.reshape(3, 3)
    d = next((entries[k] for k in DIST_KEYS if k in entries), None)
    dist = np.zeros(0) if d is None else np.asarray(d, dtype=np.float64).ravel()
    if dist.size not in (0, 4, 5, 8, 12, 14):
        raise PlanarPoseError(f"distortion coefficients must number 4, 5, 8, 12 or 14, got {dist.size}")
    if not (np.isfinite(K).all() and np.isfinite(dist).all()):
        raise PlanarPoseError("the camera file contains non-finite values")
    return K, dist


def load_camera(path: Union[str, Path]) -> Tuple[np.ndarray, np.ndarray]:
    """(K (3, 3), dist (k,)) from an OpenCV YAML/XML calibration file or a JSON file.

    ``path`` may also be inline intrinsics ``"fx,fy,cx,cy[,k1,k2,p1,p2[,k3...]]"``.
    """
    p = Path(path)
    if not p.exists():
        inline = str(path)
        if re.fullmatch(r"\s*[-+0-9.eE]+(\s*,\s*[-+0-9.eE]+){3,}\s*", inline):
            vals = _numbers(inline)
            fx, fy, cx, cy = vals[:4]
            K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
            dist = np.array(vals[4:], dtype=np.float64)
            if dist.size not in (0, 4, 5, 8, 12, 14):
                raise PlanarPoseError(f"inline camera: distortion must have 4, 5, 8, 12 or 14 values, got {dist.size}")
            return K, dist
        raise PlanarPoseError(f"camera file not found: {path}")
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise PlanarPoseError(f"cannot read camera file {path}: {e}") from None
    suffix = p.suffix.lower()
    fmt = {".yml": "yaml", ".yaml": "yaml", ".xml": "xml", ".json": "json"}.get(suffix, "auto")
    try:
        return parse_camera(text, fmt)
    except PlanarPoseError as e:
        raise PlanarPoseError(f"{path}: {e}") from None
