"""Synthetic planar pose problems as in section 4.1-4.2 of Collins & Bartoli (2014).

Camera 640x480 with K of Eq. (37). A pose is drawn by sending a ray through a uniformly drawn
pixel to a depth d ~ U(f/2, 2f) (t = d * K^-1 [p, 1], so the depth of the model centre is d),
then R = R(psi, r) R(theta): an in-plane rotation theta ~ U(0, 2 pi) followed by an out-of-plane
rotation by psi ~ U(0, psi_max) about the in-plane axis r = [q_x, q_y, 0] / |q|,
q ~ U(-1, 1)^2. psi_max is the first angle at which the angle between the rotated plane normal
and the viewing ray (the ray through t) reaches 80 degrees; it has a closed form (see
:func:`psi_max`). Model points are uniform on the zero-centred square of width w, or four on
its corners and n - 4 uniform. Image points get Gaussian noise sigma_I (pixels), model points
Gaussian noise sigma_M (model units). A sample is kept only if every noise-free point is in
front of the camera (z > 0) and projects inside the image [0, 640) x [0, 480).

Mode 1 additionally rejects ambiguous samples with the test D of Eq. (38) (:func:`ambiguity_d`).

Everything is vectorised over a batch of candidate samples and drawn from one
``numpy.random.Generator``, so a chunk of samples is a deterministic function of its seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import planarpose

from .experiments import HEIGHT, TAU_A, WIDTH

COS_MAX_TILT = math.cos(math.radians(80.0))


def camera_matrix(f: float) -> np.ndarray:
    return np.array([[f, 0.0, WIDTH / 2], [0.0, f, HEIGHT / 2], [0.0, 0.0, 1.0]])


def psi_max(ray_unit: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Largest psi such that the plane tilt to the viewing ray stays below 80 degrees.

    Rotating the normal e3 by psi about the in-plane unit axis r gives
    n(psi) = cos(psi) e3 + sin(psi) (r x e3), so n . w = A cos(psi) + B sin(psi) with
    A = w_z, B = (r x e3) . w = r_y w_x - r_x w_y. Writing it C cos(psi - phi), the first psi > 0
    where it falls to cos(80 deg) is phi + arccos(cos(80 deg) / C).
    """
    a = ray_unit[:, 2]
    b = axis[:, 1] * ray_unit[:, 0] - axis[:, 0] * ray_unit[:, 1]
    c = np.hypot(a, b)
    return np.arctan2(b, a) + np.arccos(np.clip(COS_MAX_TILT / c, -1.0, 1.0))


def sample_poses(rng: np.random.Generator, b: int, f: float):
    """b random poses (R (b,3,3), t (b,3)) of the model plane, section 4.1."""
    pix = rng.uniform((0.0, 0.0), (WIDTH, HEIGHT), size=(b, 2))
    ray = np.column_stack([(pix[:, 0] - WIDTH / 2) / f, (pix[:, 1] - HEIGHT / 2) / f, np.ones(b)])
    d = rng.uniform(f / 2, 2 * f, size=b)
    t = d[:, None] * ray
    theta = rng.uniform(0.0, 2 * math.pi, size=b)
    q = rng.uniform(-1.0, 1.0, size=(b, 2))
    axis = np.column_stack([q / np.linalg.norm(q, axis=1, keepdims=True), np.zeros(b)])
    ray_unit = ray / np.linalg.norm(ray, axis=1, keepdims=True)
    psi = rng.uniform(0.0, 1.0, size=b) * psi_max(ray_unit, axis)
    rz = planarpose.rodrigues(np.column_stack([np.zeros((b, 2)), theta]))
    r = planarpose.rodrigues(axis * psi[:, None]) @ rz
    return r, t


def sample_model_points(rng: np.random.Generator, b: int, n: int, w: float, corners: bool):
    """(b, n, 2) model points on the square [-w/2, w/2]^2."""
    pts = rng.uniform(-w / 2, w / 2, size=(b, n, 2))
    if corners:
        c = 0.5 * w * np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, -1.0], [-1.0, 1.0]])
        k = min(4, n)
        pts[:, :k] = c[:k]
    return pts


def project(r, t, uv, f):
    """Camera coordinates (b, n, 3) of model points uv (b, n, 2) on z = 0, and their pixels
    (b, n, 2) through the core's pinhole ``Camera.project`` (NaN for a sample with a point not in
    front of the camera, which the caller rejects)."""
    xc = np.einsum("bij,bnj->bni", r[:, :, :2], uv) + t[:, None, :]
    px = np.full(xc.shape[:2] + (2,), np.nan)
    front = np.all(xc[..., 2] > 0, axis=1)
    if np.any(front):
        px[front] = planarpose.Camera(camera_matrix(f)).project(xc[front].reshape(-1, 3)).reshape(-1, xc.shape[1], 2)
    return xc, px


# --- Ambiguity test, Eq. (38) -------------------------------------------------------------------


def ml_homography_sse(uv, xy):
    """SSE of the ML homography fit uv -> xy, per sample: the core's Gauss-Newton estimate
    (``planarpose.homography(method="mlgn")``). Coordinates should be normalised (order 1)."""
    return np.array(
        [planarpose.homography_transfer_error(planarpose.homography(u, x, method="mlgn"), u, x) for u, x in zip(uv, xy)]
    )


def affine_sse(uv, xy):
    """SSE of the least-squares affine fit uv -> xy, per sample (the ML affine estimate): the
    core's ``planarpose.affine_fit``."""
    return np.array([planarpose.affine_fit(u, x)[1] for u, x in zip(uv, xy)])


def ambiguity_d(uv_obs, px_obs, f, w, sigma_i):
    """The log-likelihood ratio D of Eq. (38) for each sample, and the two SSEs (pixels^2).

    H_p is the ML homography (the core's Gauss-Newton on the image reprojection error); H_a is
    the least-squares affine fit. With Gaussian image noise
    of standard deviation sigma_I, l = -SSE / (2 sigma_I^2) + const, so
    D = (SSE_a - SSE_p) / (2 sigma_I^2). For sigma_I = 0 we take the limit sigma_I -> 0:
    D = +inf when SSE_a > SSE_p (the perspective model explains the data strictly better, which
    is always the case for noise-free non-affine data) and D = -inf otherwise.
    """
    # Work in normalised coordinates: model / w, image (x - c) / f.
    uvn = uv_obs / w
    xyn = (px_obs - np.array([WIDTH / 2, HEIGHT / 2])) / f
    sse_p = ml_homography_sse(uvn, xyn)
    sse_a = affine_sse(uvn, xyn)
    sse_p, sse_a = sse_p * f * f, sse_a * f * f
    if sigma_i > 0:
        d = (sse_a - sse_p) / (2 * sigma_i**2)
    else:
        d = np.where(sse_a > sse_p, np.inf, -np.inf)
    return d, sse_p, sse_a


# --- Samples ------------------------------------------------------------------------------------


@dataclass
class Samples:
    """count accepted samples: ground truth and observations."""

    r: np.ndarray  # (count, 3, 3)
    t: np.ndarray  # (count, 3)
    model: np.ndarray  # (count, n, 2) observed (noisy) model points
    image: np.ndarray  # (count, n, 2) observed (noisy) pixels
    drawn: int  # candidates drawn
    rejected_geometry: int  # behind the camera or outside the image
    rejected_ambiguous: int  # Mode 1: D < tau_a
    accepted: int  # candidates that passed (>= count: the last batch overshoots)

    def __len__(self):
        return len(self.t)


def generate(rng, count, *, f, w, n, sigma_i, sigma_m, corners, mode, max_draws=None):
    """Draw candidates in batches until `count` samples pass the tests. Deterministic in `rng`."""
    keep = {"r": [], "t": [], "m": [], "i": []}
    have = drawn = rej_geo = rej_amb = 0
    max_draws = max_draws or max(100_000, 2000 * count)
    while have < count:
        b = max(16, int(1.5 * (count - have)) + 8)
        r, t = sample_poses(rng, b, f)
        uv = sample_model_points(rng, b, n, w, corners)
        img_noise = rng.standard_normal((b, n, 2))
        mod_noise = rng.standard_normal((b, n, 2))
        xc, px = project(r, t, uv, f)
        ok = np.all(xc[..., 2] > 0, axis=1)
        with np.errstate(invalid="ignore"):
            ok &= np.all((px[..., 0] >= 0) & (px[..., 0] < WIDTH) & (px[..., 1] >= 0) & (px[..., 1] < HEIGHT), axis=1)
        drawn += b
        rej_geo += int(np.sum(~ok))
        px_obs = px + sigma_i * img_noise
        uv_obs = uv + sigma_m * mod_noise
        if mode == 1 and np.any(ok):
            idx = np.flatnonzero(ok)
            d, _, _ = ambiguity_d(uv_obs[idx], px_obs[idx], f, w, sigma_i)
            amb = ~(d >= TAU_A)
            rej_amb += int(np.sum(amb))
            ok[idx[amb]] = False
        idx = np.flatnonzero(ok)
        keep["r"].append(r[idx])
        keep["t"].append(t[idx])
        keep["m"].append(uv_obs[idx])
        keep["i"].append(px_obs[idx])
        have += len(idx)
        if drawn > max_draws and have < count:
            raise RuntimeError(f"acceptance rate too low: {have} of {drawn} candidates kept")
    cat = {k: np.concatenate(v)[:count] for k, v in keep.items()}
    return Samples(cat["r"], cat["t"], cat["m"], cat["i"], drawn, rej_geo, rej_amb, have)
