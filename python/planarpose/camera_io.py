"""Camera calibration files: every common format, read into one small record.

Formats (detected from the content; the file name does not matter):

* OpenCV ``FileStorage`` YAML, XML and JSON as OpenCV's calibration tools write them
  (``camera_matrix`` / ``distortion_coefficients``, also ``cameraMatrix``, ``K``, ``M1`` / ``D1``
  of stereo files, ...; ``fisheye_model: 1`` or ``distortion_model: fisheye`` marks a
  ``cv2.fisheye`` calibration), and plain JSON/YAML with the same keys;
* ROS ``camera_info`` YAML (``camera_calibration``'s output): ``distortion_model`` ``plumb_bob``
  or ``rational_polynomial`` (OpenCV's coefficients in OpenCV's order) or ``equidistant``
  (``cv2.fisheye``'s k1..k4);
* Kalibr camchain YAML: ``cam0``, ``cam1``, ... with ``camera_model: pinhole`` and
  ``distortion_model`` ``radtan`` ([k1, k2, r1, r2] = OpenCV's k1, k2, p1, p2), ``equidistant``
  (= ``cv2.fisheye``'s k1..k4) or ``none``; ``camera=`` picks one (default ``cam0``);
* COLMAP ``cameras.txt`` (``CAMERA_ID MODEL WIDTH HEIGHT PARAMS...``); ``camera=`` picks a
  CAMERA_ID (required when the file holds several). COLMAP puts the centre of the top-left
  pixel at (0.5, 0.5) and OpenCV at (0, 0), so cx and cy are shifted by −0.5. Models, mapped
  exactly: SIMPLE_PINHOLE (f, cx, cy), PINHOLE (fx, fy, cx, cy), SIMPLE_RADIAL (f, cx, cy, k →
  OpenCV [k, 0, 0, 0]), RADIAL (f, cx, cy, k1, k2 → [k1, k2, 0, 0]), OPENCV (fx, fy, cx, cy, k1,
  k2, p1, p2), FULL_OPENCV (fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6 → OpenCV's 8
  coefficients), OPENCV_FISHEYE (fx, fy, cx, cy, k1..k4 → fisheye), SIMPLE_RADIAL_FISHEYE
  (→ fisheye [k, 0, 0, 0]), RADIAL_FISHEYE (→ fisheye [k1, k2, 0, 0]). FOV and the thin-prism
  models have no OpenCV equivalent and are refused;
* inline intrinsics: ``[fisheye:]fx,fy,cx,cy[,skew=S][,d1,d2,...]`` (pixels; ``skew`` is K[0][1];
  the coefficients are OpenCV's, 4, 5, 8, 12 or 14 of them, or ``cv2.fisheye``'s 4).

Everything is validated: a camera matrix must be finite with positive focal lengths and the
last row (0, 0, 1); coefficients finite and as many as the model takes; a malformed entry is an
error, never skipped. Errors are :class:`planarpose.PlanarPoseError` naming the file and entry.
Files are read with a size cap, regular files only, and parsed in linear time without OpenCV or
PyYAML (see :mod:`planarpose._yaml`): no YAML aliases, no tags beyond OpenCV's, no XML DTDs.
"""

from __future__ import annotations

import json
import math
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np

from . import _files
from ._api import Camera, PlanarPoseError
from ._yaml import YamlError, load_yaml, parse_decimal, resolve_plain

#: Names of the intrinsic matrix and of the distortion vector in OpenCV-style files, first
#: match wins.
MATRIX_KEYS = ("camera_matrix", "cameraMatrix", "K", "intrinsic_matrix", "M1", "M", "mtx")
DIST_KEYS = (
    "distortion_coefficients",
    "dist_coeffs",
    "distCoeffs",
    "distortion",
    "D1",
    "D",
    "dist",
    "distortion_coeffs",
)
#: Coefficient counts of each distortion model.
OPENCV_COUNTS = (0, 4, 5, 8, 12, 14)
FISHEYE_COUNTS = (4,)

FORMATS_TRIED = "OpenCV YAML/XML/JSON, ROS camera_info, Kalibr camchain, COLMAP cameras.txt, inline fx,fy,cx,cy"

#: Structured formats are parsed in Python; COLMAP's line format is cheap enough for more.
_STRUCTURED_LIMIT = 2 << 20

_DISTORTION_LIKE = re.compile(r"distort|^dist(?:_|coef|$)")


@dataclass(frozen=True)
class CameraFile:
    """One camera read from a calibration file.

    ``K``: (3, 3) intrinsics in pixels (OpenCV's convention: the centre of the top-left pixel
    is (0, 0)). ``dist``: distortion coefficients in OpenCV's order for ``model == "opencv"``
    (0, 4, 5, 8, 12 or 14 of them), ``cv2.fisheye``'s (k1, k2, k3, k4) for ``"fisheye"``.
    ``image_size``: (width, height) in pixels when the file gives it. ``name``: which camera
    (Kalibr's ``cam0``, COLMAP's CAMERA_ID, ROS's ``camera_name``, OpenCV's matrix key).
    ``format``: the format it was read as.
    """

    K: np.ndarray
    dist: np.ndarray
    model: str
    image_size: Optional[Tuple[int, int]]
    name: str
    format: str

    def opencv(self) -> Tuple[np.ndarray, np.ndarray]:
        """(K, dist) for the functions that take OpenCV's distortion model."""
        if self.model != "opencv":
            raise PlanarPoseError(
                f"fisheye calibration ({self.format}, {self.name}): (K, dist) would be read as OpenCV's "
                "pinhole distortion; use planarpose.Camera with the fisheye model"
            )
        return self.K, self.dist

    def camera(self) -> Camera:
        """The :class:`planarpose.Camera` of this calibration (either model), validated once."""
        return Camera(self.K, self.dist if self.dist.size else None, image_size=self.image_size, model=self.model)


def load_camera(path: Union[str, os.PathLike[str]], camera: Optional[str] = None) -> Camera:
    """The :class:`planarpose.Camera` of a calibration file (any format of
    :mod:`planarpose.camera_io`, OpenCV or fisheye model) or of inline intrinsics
    ``"[fisheye:]fx,fy,cx,cy[,skew=S][,k1,k2,p1,p2[,k3...]]"``. Pass it as ``camera_matrix`` to
    any solve function. ``K, dist = load_camera(...)`` still unpacks an OpenCV-model camera;
    a fisheye camera refuses to unpack (its coefficients are not OpenCV's pinhole ones).

    ``camera`` selects one camera of a Kalibr camchain (``"cam1"``), a COLMAP ``cameras.txt``
    (a CAMERA_ID) or a stereo OpenCV file (``"2"`` for ``M2``/``D2``).
    """
    return read_camera_file(path, camera=camera).camera()


def read_camera_file(path: Union[str, os.PathLike[str]], camera: Optional[str] = None) -> CameraFile:
    """The :class:`CameraFile` of a calibration file or inline intrinsics (see the module doc)."""
    if not isinstance(path, (str, bytes, os.PathLike)):
        raise PlanarPoseError(
            f"camera must be a file path or an inline 'fx,fy,cx,cy' string, not {type(path).__name__}"
        )
    if camera is not None and not isinstance(camera, str):
        raise PlanarPoseError(f"camera= selects a camera by name (a string), not {type(camera).__name__}")
    shown = _files.display_path(path)
    if not _files.is_regular_file(path) and not os.path.lexists(os.fsencode(path)):
        inline = path if isinstance(path, str) else None
        if inline is not None and _looks_inline(inline):
            if camera is not None:
                raise PlanarPoseError("camera= selects a camera of a file; an inline camera is one camera")
            return parse_inline_camera(inline)
        raise PlanarPoseError(f"camera file not found: {shown} (nor inline intrinsics 'fx,fy,cx,cy[,...]')")
    data = _files.read_regular_file(path, "camera file", _files.CAMERA_FILE_LIMIT)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise PlanarPoseError(
            f"{shown}: not a text file (byte {e.start} is not UTF-8); tried {FORMATS_TRIED}"
        ) from None
    try:
        return parse_camera(text, camera=camera)
    except PlanarPoseError as e:
        raise PlanarPoseError(f"{shown}: {e}") from None


def parse_camera(text: str, fmt: str = "auto", camera: Optional[str] = None) -> CameraFile:
    """The :class:`CameraFile` in the text of a calibration file.

    ``fmt``: ``"auto"`` (from the content), ``"yaml"`` (OpenCV, ROS, Kalibr), ``"xml"``,
    ``"json"`` or ``"colmap"``.
    """
    if not isinstance(text, str):
        raise PlanarPoseError(f"camera file text must be a str, not {type(text).__name__}")
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as e:
        raise PlanarPoseError(
            f"camera file text holds a lone surrogate at character {e.start} (not valid Unicode)"
        ) from None
    body = text.lstrip("\ufeff \t\r\n")
    if fmt == "auto":
        if body.startswith("<"):
            fmt = "xml"
        elif body.startswith("{"):
            fmt = "json"
        elif _looks_colmap(body):
            fmt = "colmap"
        else:
            fmt = "yaml"
    if fmt == "colmap":
        return _parse_colmap(text, camera)
    if len(text) > _STRUCTURED_LIMIT:
        raise PlanarPoseError(
            f"{len(text)} characters: more than the {_STRUCTURED_LIMIT >> 20} MiB a calibration file may hold"
        )
    if fmt == "yaml":
        try:
            doc = load_yaml(text)
        except YamlError as e:
            raise PlanarPoseError(f"invalid YAML: {e}; tried {FORMATS_TRIED}") from None
        return _camera_from_document(doc, "YAML", camera)
    if fmt == "json":
        return _camera_from_document(_load_json(text), "JSON", camera)
    if fmt == "xml":
        return _camera_from_document(_load_opencv_xml(text), "XML", camera)
    raise PlanarPoseError(f"unknown camera file format {fmt!r}: expected auto, yaml, xml, json or colmap")


# ---------------------------------------------------------------------------------------------
# Syntaxes -> documents
# ---------------------------------------------------------------------------------------------


def _load_json(text: str) -> Any:
    def pairs(items: List[Tuple[str, Any]]) -> Dict[str, Any]:
        out: Dict[str, Any] = {}
        for k, v in items:
            if k in out:
                raise PlanarPoseError(f"duplicate key {k!r} in JSON")
            out[k] = v
        return out

    try:
        return json.loads(text, object_pairs_hook=pairs)
    except json.JSONDecodeError as e:
        raise PlanarPoseError(f"invalid JSON: {e}") from None
    except RecursionError:
        raise PlanarPoseError("invalid JSON: nested too deeply") from None
    except ValueError as e:  # e.g. an integer with more digits than Python converts
        raise PlanarPoseError(f"invalid JSON: {e}") from None


def _load_opencv_xml(text: str) -> Dict[str, Any]:
    head = text[:4096].lower()
    if "<!doctype" in head or "<!entity" in text.lower():
        raise PlanarPoseError("XML with a DOCTYPE or entities is not accepted (OpenCV never writes them)")
    try:
        root = ET.fromstring(text)
    except (ET.ParseError, ValueError) as e:
        raise PlanarPoseError(f"invalid XML: {e}") from None
    return {child.tag: _xml_value(child, 1) for child in root}


def _xml_value(node: ET.Element, depth: int) -> Any:
    if depth > 16:
        raise PlanarPoseError(f"XML element <{node.tag}> nested too deeply")
    children = list(node)
    if not children:
        text = (node.text or "").strip()
        return text if node.tag == "data" else resolve_plain(text)
    out: Dict[str, Any] = {}
    for child in children:
        if child.tag in out:
            raise PlanarPoseError(f"XML element <{node.tag}> has two <{child.tag}>")
        out[child.tag] = _xml_value(child, depth + 1)
    if "data" in out and isinstance(out["data"], str):
        out["data"] = [_number(tok, f"<{node.tag}> data") for tok in out["data"].split()]
    return out


# ---------------------------------------------------------------------------------------------
# Documents -> cameras
# ---------------------------------------------------------------------------------------------


def _camera_from_document(doc: Any, syntax: str, camera: Optional[str]) -> CameraFile:
    if not isinstance(doc, dict):
        raise PlanarPoseError(
            f"a camera file holds a mapping of named entries, this {syntax} holds a {_kind(doc)}; tried {FORMATS_TRIED}"
        )
    chain = sorted(
        (k for k, v in doc.items() if re.fullmatch(r"cam[0-9]+", str(k)) and isinstance(v, dict)), key=_cam_order
    )
    if chain and any("intrinsics" in doc[k] or "camera_model" in doc[k] for k in chain):
        name = "cam0" if camera is None else f"cam{camera}" if camera.isdigit() else camera
        if name not in chain:
            raise PlanarPoseError(
                f"Kalibr camchain has no camera {name!r} (it holds {', '.join(chain)}): pick one with camera="
            )
        return _kalibr_camera(doc[name], name)
    if "camera_model" in doc and "intrinsics" in doc:
        if camera is not None:
            raise PlanarPoseError(f"camera={camera!r}: this Kalibr file holds one camera")
        return _kalibr_camera(doc, "camera")
    return _opencv_camera(doc, syntax, camera)


def _cam_order(name: str) -> int:
    return int(name[3:])


def _kalibr_camera(cam: Dict[str, Any], name: str) -> CameraFile:
    where = f"Kalibr {name}"
    model = cam.get("camera_model")
    if model != "pinhole":
        raise PlanarPoseError(
            f"{where}: camera_model {model!r} is not supported (only pinhole, with radtan, equidistant or none distortion)"
        )
    intr = _vector(cam.get("intrinsics"), f"{where} intrinsics")
    if intr.size != 4:
        raise PlanarPoseError(f"{where} intrinsics: pinhole takes [fu, fv, pu, pv], got {intr.size} values")
    fu, fv, pu, pv = intr
    K = np.array([[fu, 0.0, pu], [0.0, fv, pv], [0.0, 0.0, 1.0]])
    dmodel = cam.get("distortion_model", "none")
    coeffs = cam.get("distortion_coeffs", [])
    d = _vector(coeffs, f"{where} distortion_coeffs") if coeffs is not None else np.zeros(0)
    if dmodel == "radtan":
        model_name, expected = "opencv", (4,)
    elif dmodel in ("equidistant", "equi"):
        model_name, expected = "fisheye", (4,)
    elif dmodel in ("none", None):
        model_name, expected = "opencv", (0,)
    else:
        raise PlanarPoseError(f"{where}: distortion_model {dmodel!r} is not supported (radtan, equidistant or none)")
    if d.size not in expected:
        raise PlanarPoseError(f"{where}: {dmodel} distortion takes {expected[0]} coefficients, got {d.size}")
    size = _image_size(cam.get("resolution"), f"{where} resolution") if "resolution" in cam else None
    return _validated(K, d, model_name, size, name, "Kalibr camchain")


def _opencv_camera(doc: Dict[str, Any], syntax: str, camera: Optional[str]) -> CameraFile:
    d_key: Optional[str]
    if camera is not None:
        k_key, d_key = f"M{camera}", f"D{camera}"
        if k_key not in doc:
            stereo = sorted(k for k in doc if re.fullmatch(r"M[0-9]+", str(k)))
            if not stereo:
                raise PlanarPoseError(
                    f"camera={camera!r}: this {syntax} file holds one camera (camera= picks a Kalibr cam0, cam1..., "
                    "a COLMAP CAMERA_ID or a stereo file's M1, M2)"
                )
            raise PlanarPoseError(f"camera={camera!r}: no matrix {k_key} in this file (it holds {', '.join(stereo)})")
    else:
        found = next((k for k in MATRIX_KEYS if k in doc), None)
        if found is None:
            raise PlanarPoseError(
                f"no camera matrix found (looked for {', '.join(MATRIX_KEYS)}); tried {FORMATS_TRIED}"
            )
        k_key = found
        d_key = next((k for k in DIST_KEYS if k in doc), None)
    K = _matrix(doc[k_key], k_key)
    if K.size != 9:
        raise PlanarPoseError(f"{k_key}: the camera matrix must have 9 values (3x3), got {K.size}")
    K = K.reshape(3, 3)
    if d_key is not None and d_key in doc and doc[d_key] is not None:
        d = _matrix(doc[d_key], d_key).ravel()
    else:
        unknown = [k for k in doc if _DISTORTION_LIKE.search(str(k).lower()) and "model" not in str(k).lower()]
        if unknown:
            raise PlanarPoseError(
                f"distortion entry {unknown[0]!r} is not one of {', '.join(DIST_KEYS)}: refusing to read the camera without it"
            )
        d = np.zeros(0)
    model = _opencv_model(doc, d_key or "distortion")
    size = None
    if "image_width" in doc or "image_height" in doc:
        size = _image_size([doc.get("image_width"), doc.get("image_height")], "image_width/image_height")
    elif "resolution" in doc:
        size = _image_size(doc["resolution"], "resolution")
    name = doc.get("camera_name")
    fmt = "ROS camera_info" if "distortion_model" in doc and isinstance(doc.get(k_key), dict) else f"OpenCV {syntax}"
    return _validated(K, d, model, size, str(name) if isinstance(name, str) and name else k_key, fmt)


def _opencv_model(doc: Dict[str, Any], d_key: str) -> str:
    """The distortion model of an OpenCV/ROS mapping: ROS's distortion_model, OpenCV's
    fisheye_model flag."""
    ros = doc.get("distortion_model")
    if ros is not None:
        if ros in ("plumb_bob", "rational_polynomial", "radtan", "radial-tangential", "opencv", "pinhole"):
            return "opencv"
        if ros in ("equidistant", "fisheye", "kannala_brandt", "equi"):
            return "fisheye"
        raise PlanarPoseError(
            f"distortion_model {ros!r} is not supported (plumb_bob, rational_polynomial or equidistant)"
        )
    flag = doc.get("fisheye_model")
    if flag is not None:
        if flag in (1, True):
            return "fisheye"
        if flag in (0, False):
            return "opencv"
        raise PlanarPoseError(f"fisheye_model must be 0 or 1, got {flag!r}")
    return "opencv"


# ---------------------------------------------------------------------------------------------
# COLMAP cameras.txt
# ---------------------------------------------------------------------------------------------

#: COLMAP model -> (parameter names, planarpose model, how params map to (fx, fy, cx, cy, dist)).
_COLMAP_MODELS: Dict[str, Tuple[Tuple[str, ...], str]] = {
    "SIMPLE_PINHOLE": (("f", "cx", "cy"), "opencv"),
    "PINHOLE": (("fx", "fy", "cx", "cy"), "opencv"),
    "SIMPLE_RADIAL": (("f", "cx", "cy", "k"), "opencv"),
    "RADIAL": (("f", "cx", "cy", "k1", "k2"), "opencv"),
    "OPENCV": (("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"), "opencv"),
    "FULL_OPENCV": (("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"), "opencv"),
    "OPENCV_FISHEYE": (("fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4"), "fisheye"),
    "SIMPLE_RADIAL_FISHEYE": (("f", "cx", "cy", "k"), "fisheye"),
    "RADIAL_FISHEYE": (("f", "cx", "cy", "k1", "k2"), "fisheye"),
}
_COLMAP_UNSUPPORTED = ("FOV", "THIN_PRISM_FISHEYE", "RAD_TAN_THIN_PRISM_FISHEYE")
_COLMAP_LINE = re.compile(r"\s*[0-9]+\s+[A-Z][A-Z0-9_]*\s+[0-9]+\s+[0-9]+(\s|\Z)")


def _looks_colmap(body: str) -> bool:
    for line in body.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        return bool(_COLMAP_LINE.match(line))
    return False


def _parse_colmap(text: str, camera: Optional[str]) -> CameraFile:
    cameras: Dict[str, Tuple[int, List[str]]] = {}
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.split()
        if len(fields) < 4 or not fields[0].isdigit():
            raise PlanarPoseError(
                f"COLMAP cameras.txt line {lineno}: expected 'CAMERA_ID MODEL WIDTH HEIGHT PARAMS...'"
            )
        if fields[0] in cameras:
            raise PlanarPoseError(f"COLMAP cameras.txt line {lineno}: camera {fields[0]} appears twice")
        cameras[fields[0]] = (lineno, fields)
    if not cameras:
        raise PlanarPoseError("COLMAP cameras.txt holds no camera")
    if camera is None:
        if len(cameras) > 1:
            raise PlanarPoseError(f"COLMAP cameras.txt holds cameras {', '.join(cameras)}: pick one with camera=ID")
        camera = next(iter(cameras))
    if camera not in cameras:
        raise PlanarPoseError(f"COLMAP cameras.txt has no camera {camera!r} (it holds {', '.join(cameras)})")
    lineno, fields = cameras[camera]
    where = f"COLMAP cameras.txt line {lineno}"
    model = fields[1]
    if model in _COLMAP_UNSUPPORTED:
        raise PlanarPoseError(
            f"{where}: COLMAP model {model} has no OpenCV equivalent (supported: {', '.join(_COLMAP_MODELS)})"
        )
    if model not in _COLMAP_MODELS:
        raise PlanarPoseError(f"{where}: unknown COLMAP model {model!r} (supported: {', '.join(_COLMAP_MODELS)})")
    names, kind = _COLMAP_MODELS[model]
    width, height = (_positive_int(v, f"{where} {what}") for v, what in ((fields[2], "WIDTH"), (fields[3], "HEIGHT")))
    params = fields[4:]
    if len(params) != len(names):
        raise PlanarPoseError(f"{where}: {model} takes {len(names)} parameters ({', '.join(names)}), got {len(params)}")
    p = {n: _number(v, f"{where} {model} {n}") for n, v in zip(names, params)}
    fx = p.get("fx", p.get("f"))
    fy = p.get("fy", p.get("f"))
    # COLMAP's pixel centres sit at half-integers, OpenCV's at integers.
    K = np.array([[fx, 0.0, p["cx"] - 0.5], [0.0, fy, p["cy"] - 0.5], [0.0, 0.0, 1.0]])
    if model in ("SIMPLE_RADIAL", "SIMPLE_RADIAL_FISHEYE"):
        d = [p["k"], 0.0, 0.0, 0.0]
    elif model in ("RADIAL", "RADIAL_FISHEYE"):
        d = [p["k1"], p["k2"], 0.0, 0.0]
    else:
        d = [p[n] for n in names[4:]]
    return _validated(K, np.array(d, dtype=np.float64), kind, (width, height), camera, f"COLMAP {model}")


# ---------------------------------------------------------------------------------------------
# Inline intrinsics
# ---------------------------------------------------------------------------------------------

_INLINE_START = re.compile(r"\s*(?:(?:opencv|fisheye)\s*:)?\s*[-+.0-9]")


def _looks_inline(s: str) -> bool:
    """Comma-separated values that are not a path: inline intrinsics, perhaps mistyped."""
    if "," not in s or "/" in s or "\\" in s:
        return False
    return bool(_INLINE_START.match(s)) or s.count(",") >= 3


def parse_inline_camera(spec: str) -> CameraFile:
    """``[opencv:|fisheye:]fx,fy,cx,cy[,skew=S][,d1,d2,...]`` (pixels) as a :class:`CameraFile`."""
    model = "opencv"
    body = spec.strip()
    m = re.match(r"(opencv|fisheye)\s*:", body)
    if m:
        model = m.group(1)
        body = body[m.end() :]
    fields = [f.strip() for f in body.split(",")]
    where = f"inline camera {spec!r}"
    if len(fields) < 4:
        raise PlanarPoseError(f"{where}: expected fx,fy,cx,cy[,skew=S][,d1,...], got {len(fields)} values")
    fx, fy, cx, cy = (_number(v, f"{where} {n}") for v, n in zip(fields[:4], ("fx", "fy", "cx", "cy")))
    rest = fields[4:]
    skew = 0.0
    if rest and rest[0].startswith("skew"):
        key, eq, value = rest[0].partition("=")
        if key.strip() != "skew" or not eq:
            raise PlanarPoseError(f"{where}: write the skew as skew=S")
        skew = _number(value.strip(), f"{where} skew")
        rest = rest[1:]
    for f in rest:
        if "=" in f:
            raise PlanarPoseError(f"{where}: {f!r}: only skew= may be named, and it comes right after cy")
    d = np.array([_number(v, f"{where} distortion coefficient {i + 1}") for i, v in enumerate(rest)], dtype=np.float64)
    K = np.array([[fx, skew, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    return _validated(K, d, model, None, "inline", "inline")


# ---------------------------------------------------------------------------------------------
# Values
# ---------------------------------------------------------------------------------------------


def _kind(v: Any) -> str:
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, (int, float)):
        return "number"
    if isinstance(v, str):
        return "string"
    if isinstance(v, list):
        return "list"
    if isinstance(v, dict):
        return "mapping"
    return "null" if v is None else type(v).__name__


def _number(v: Any, what: str) -> float:
    """A float from a number or a strictly numeric string (no ``1_0``, no quotes, no words)."""
    if isinstance(v, bool):
        raise PlanarPoseError(f"{what}: expected a number, got {v!r}")
    if isinstance(v, int):
        f = float(v) if abs(v) < 1 << 1023 else math.inf
    elif isinstance(v, float):
        f = v
    elif isinstance(v, str):
        try:
            f = parse_decimal(v)
        except ValueError as e:
            raise PlanarPoseError(f"{what}: {e}") from None
    else:
        raise PlanarPoseError(f"{what}: expected a number, got a {_kind(v)}")
    if not math.isfinite(f):
        raise PlanarPoseError(f"{what}: {f} is not a finite number")
    return f


def _vector(v: Any, what: str) -> np.ndarray:
    if not isinstance(v, list):
        raise PlanarPoseError(f"{what}: expected a list of numbers, got a {_kind(v)}")
    return np.array([_number(x, f"{what}[{i}]") for i, x in enumerate(v)], dtype=np.float64)


def _matrix(v: Any, what: str) -> np.ndarray:
    """A matrix entry: an OpenCV/ROS ``{rows, cols, data}`` mapping, a flat list, or a list of
    equal-length rows."""
    if isinstance(v, dict):
        if "data" not in v:
            raise PlanarPoseError(f"{what}: a matrix mapping needs data (and rows, cols)")
        data = _vector(v["data"], f"{what} data")
        if "rows" in v or "cols" in v:
            rows = _positive_int(v.get("rows"), f"{what} rows")
            cols = _positive_int(v.get("cols"), f"{what} cols")
            if rows * cols != data.size:
                raise PlanarPoseError(f"{what}: {data.size} values for a {rows}x{cols} matrix")
            return data.reshape(rows, cols)
        return data
    if isinstance(v, list):
        if v and all(isinstance(r, list) for r in v):
            widths = {len(r) for r in v}
            if len(widths) != 1:
                raise PlanarPoseError(f"{what}: rows of different lengths ({', '.join(str(len(r)) for r in v)})")
            return np.array(
                [[_number(x, f"{what}[{i}][{j}]") for j, x in enumerate(r)] for i, r in enumerate(v)], dtype=np.float64
            )
        return _vector(v, what)
    raise PlanarPoseError(f"{what}: expected a matrix (a list of numbers or rows, or rows/cols/data), got a {_kind(v)}")


def _positive_int(v: Any, what: str) -> int:
    if isinstance(v, str) and v.isdigit() and len(v) < 10:
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, int):
        raise PlanarPoseError(f"{what}: expected a positive integer, got {v!r}")
    if not 0 < v < 1 << 31:
        raise PlanarPoseError(f"{what}: expected a positive integer, got {v}")
    return v


def _image_size(v: Any, what: str) -> Tuple[int, int]:
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise PlanarPoseError(f"{what}: expected [width, height]")
    return _positive_int(v[0], f"{what} width"), _positive_int(v[1], f"{what} height")


def _validated(
    K: np.ndarray, dist: np.ndarray, model: str, size: Optional[Tuple[int, int]], name: str, fmt: str
) -> CameraFile:
    K = np.asarray(K, dtype=np.float64).reshape(3, 3)
    dist = np.asarray(dist, dtype=np.float64).ravel()
    if not np.isfinite(K).all():
        raise PlanarPoseError("the camera matrix has non-finite values")
    if not np.isfinite(dist).all():
        raise PlanarPoseError("the distortion coefficients have non-finite values")
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise PlanarPoseError(f"focal lengths must be positive, got fx={K[0, 0]:g}, fy={K[1, 1]:g}")
    scale = max(abs(K[0, 0]), abs(K[1, 1]))
    if abs(K[1, 0]) > 1e-12 * scale or K[2, 0] != 0 or K[2, 1] != 0 or abs(K[2, 2] - 1.0) > 1e-12:
        raise PlanarPoseError(
            f"the camera matrix must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got rows 2-3 {K[1].tolist()} {K[2].tolist()}"
        )
    if model == "opencv" and dist.size not in OPENCV_COUNTS:
        raise PlanarPoseError(f"OpenCV distortion takes 4, 5, 8, 12 or 14 coefficients (or none), got {dist.size}")
    if model == "fisheye" and dist.size not in FISHEYE_COUNTS:
        raise PlanarPoseError(f"fisheye distortion takes 4 coefficients (k1, k2, k3, k4), got {dist.size}")
    K = K.copy()
    K[1, 0] = K[2, 0] = K[2, 1] = 0.0
    K[2, 2] = 1.0
    return CameraFile(K, dist.copy(), model, size, name, fmt)


__all__ = [
    "DIST_KEYS",
    "MATRIX_KEYS",
    "CameraFile",
    "load_camera",
    "parse_camera",
    "parse_inline_camera",
    "read_camera_file",
]
