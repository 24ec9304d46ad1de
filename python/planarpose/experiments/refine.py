"""GEOMREF as section 4.5 of the paper defines it, computed in the harness.

The Levenberg-Marquardt below (numpy, finite differences) is to be replaced by the Rust
refinement (``refine_pose(cost="reprojection" | "symmetric")``) once its bindings land; only the
candidate-pool logic of :func:`geomref` stays here.

"GEOMREF is used as the gold standard. This is initialised using the compared method which gives
the solution with the lowest residual error, and refined with Gauss-Newton iterations. When
sigma_M = 0 we use the ML error as the geometric cost. When sigma_M > 0 we use the symmetric
transfer error."

planarpose's own ``geomref`` pools only IPPE, HDZh and HDSt candidates and always minimises the
reprojection error, so it is reported beside this one as "GEOMREF (planarpose)". Here the pool is
every candidate returned by the compared non-iterative methods of the trial (IPPE+HO, RPP-SP,
EPnP, RPnP, HDZh+DLT); the one with the lowest cost is refined by Levenberg-Marquardt (Gauss-Newton
with adaptive damping) on

* sigma_M = 0: the ML cost, sum over points of |x_i - pi(K (R u_i + t))|^2 (pixels^2);
* sigma_M > 0: the symmetric transfer error, that sum plus sum |u_i - b_i|^2, where b_i is the
  image point x_i back-projected onto the model plane by the pose (model units^2).

In Mode 2 the IPPE+HO candidate on the other branch (the one farther in rotation from the chosen
start) is refined too, and both results are returned, like planarpose's geomref.
"""

from __future__ import annotations

import numpy as np

_H_ROT = 1e-7


def _exp(w):
    th = float(np.sqrt(w @ w))
    k = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if th < 1e-12:
        return np.eye(3) + k
    return np.eye(3) + np.sin(th) / th * k + (1 - np.cos(th)) / th**2 * (k @ k)


_E = np.stack([_exp(_H_ROT * np.eye(3)[k]) for k in range(3)])


def residuals(r, t, uv, xy, k, symmetric):
    """Residual vectors (P, m) of P poses r (P,3,3), t (P,3) for model uv (n,2) and pixels xy (n,2)."""
    f, c = np.array([k[0, 0], k[1, 1]]), k[:2, 2]
    xc = np.einsum("pij,nj->pni", r[:, :, :2], uv) + t[:, None, :]
    proj = f * xc[..., :2] / xc[..., 2:3] + c
    res = (proj - xy).reshape(len(r), -1)
    if not symmetric:
        return res
    d = np.column_stack([(xy - c) / f, np.ones(len(xy))])  # rays, (n, 3)
    nrm = r[:, :, 2]  # plane normal in the camera frame, (P, 3)
    s = np.sum(nrm * t, axis=1)[:, None] / (d @ nrm.T).T  # (P, n)
    xp = s[..., None] * d[None] - t[:, None, :]
    back = np.einsum("pji,pnj->pni", r, xp)[..., :2]
    return np.concatenate([res, (back - uv).reshape(len(r), -1)], axis=1)


def cost(r, t, uv, xy, k, symmetric):
    res = residuals(r, t, uv, xy, k, symmetric)
    out = np.sum(res * res, axis=1)
    return np.where(np.isfinite(out), out, np.inf)


def refine(r0, t0, uv, xy, k, symmetric, max_iterations=50):
    """Levenberg-Marquardt from (r0, t0) with R = exp(w) R0 updates; returns (R, t, cost)."""
    r, t = np.array(r0, dtype=float), np.array(t0, dtype=float)
    c0 = cost(r[None], t[None], uv, xy, k, symmetric)[0]
    if not np.isfinite(c0):
        return r, t, c0
    lam = 1e-3
    for _ in range(max_iterations):
        ht = 1e-7 * max(1.0, float(np.linalg.norm(t)))
        rs = np.concatenate([r[None], _E @ r, np.repeat(r[None], 3, axis=0)])
        ts = np.concatenate([np.repeat(t[None], 4, axis=0), t[None] + ht * np.eye(3)])
        res = residuals(rs, ts, uv, xy, k, symmetric)
        if not np.all(np.isfinite(res)):
            break
        base = res[0]
        jac = (res[1:] - base) / np.array([_H_ROT] * 3 + [ht] * 3)[:, None]  # (6, m)
        a = jac @ jac.T
        g = jac @ base
        improved = False
        for _ in range(10):
            try:
                step = np.linalg.solve(a + lam * np.diag(np.diag(a) + 1e-300), -g)
            except np.linalg.LinAlgError:
                lam *= 10
                continue
            rn, tn = _exp(step[:3]) @ r, t + step[3:]
            cn = cost(rn[None], tn[None], uv, xy, k, symmetric)[0]
            if cn < c0:
                converged = c0 - cn <= 1e-14 * c0
                r, t, c0 = rn, tn, cn
                lam = max(lam / 10, 1e-12)
                improved = True
                break
            lam *= 10
        if not improved or converged:
            break
    u, _, vt = np.linalg.svd(r)  # re-orthonormalise against drift
    return u @ vt, t, c0


class Pose:
    """A refined pose with the attributes the scorer reads."""

    __slots__ = ("R", "rms", "t")

    def __init__(self, r, t, c, m):
        self.R, self.t, self.rms = r, t, float(np.sqrt(c / max(1, m)))


def geomref(pool, ippe_cands, uv, xy, k, symmetric, mode):
    """The paper's GEOMREF on one trial. pool: every candidate of the compared methods;
    ``symmetric``: minimise the symmetric transfer error (the paper's choice when sigma_M > 0)
    instead of the ML reprojection error."""
    cands = [c for c in pool if getattr(c, "in_front", True)] or list(pool)
    if not cands:
        return []
    rs = np.stack([c.R for c in cands])
    ts = np.stack([c.t for c in cands])
    costs = cost(rs, ts, uv, xy, k, symmetric)
    i = int(np.argmin(costs))
    m = len(uv)
    out = [Pose(*refine(rs[i], ts[i], uv, xy, k, symmetric), m)]
    if mode == 2 and len(ippe_cands) > 1:
        far = max(ippe_cands, key=lambda c: np.linalg.norm(c.R - rs[i]))
        out.append(Pose(*refine(far.R, far.t, uv, xy, k, symmetric), m))
    return out
