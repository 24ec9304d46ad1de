//! IPPE at the point `u0` minimising the first-order uncertainty of `J`, `trace(Σ_J(u0))`
//! (Collins & Bartoli, IJCV 2014, §3.2.2, Lemmas 1–2 and Appendix C; the first-order
//! propagation through the normalised DLT of Chen & Suter, JMIV 33, 2009).
//!
//! Contract: n ≥ 4 canonical points → 2 poses: Algorithm 2 with the homography of the options,
//! `v` and `J` taken at `u0*`, the minimiser of Lemma 2's convex quadratic (a 2×2 solve). Exact
//! on noise-free data (IPPE is exact at any `u0`). `MethodOptions::u0` is not read: this method
//! chooses its own.
//!
//! Derivation, on Hartley-normalised data `a = N_u·u`, `b = N_q·q` (Lemma 2 shows the
//! normalisation does not move the minimiser). The DLT `h` is the unit eigenvector of the
//! smallest eigenvalue λ of `M = Σ rᵢrᵢᵀ`; to first order `∂h/∂b_k = −(M − λI)⁺·(∂M/∂b_k)·h`,
//! and `Σ_k (∂h/∂b_k)(∂h/∂b_k)ᵀ = C`, an 8×8 (after rescaling to `H33 = 1`) positive
//! semi-definite matrix. With `J(u0)` linearised in the perspective terms `(H31, H32)` about 0
//! (Eq. 45-b, derived afresh: `J ≈ A·(1 − g·u0) − (A·u0 + t)·gᵀ`, `H = [A t; gᵀ 1]`),
//! `D(u0) = ∂vec(J)/∂h` is affine in `u0` and `‖∂vec(J)/∂b‖²_F = trace(D·C·Dᵀ)` is the
//! quadratic `u0ᵀQu0 + βᵀu0 + c` of Eq. 46 with `Q ⪰ 0`: its minimiser solves `2Q·u0 = −β`.
//! The minimiser is used when `Q` is positive definite and it lies within the model's extent
//! (the linearisation is local); otherwise the centroid, the paper's default, is used.

use super::{MethodInfo, MethodOptions, Poses, Problem};
use crate::error::{Error, Result};
use crate::homography::dlt::equations;
use crate::homography::{self, check_inputs, normalization::Normalization};
use nalgebra::{Matrix2, SMatrix, SVector, SymmetricEigen, Vector2};

/// Name, minimum points, maximum solutions, exactness and citation of this method.
pub const INFO: MethodInfo = MethodInfo {
    name: "ippe_optimal_u0",
    min_points: 4,
    max_solutions: 2,
    exact: true,
    citation: "Collins & Bartoli, Infinitesimal Plane-based Pose Estimation, IJCV 2014, §3.2.2",
};

/// Up to `INFO.max_solutions` poses of the canonical points `p.u` (centred, z = 0) seen at
/// the undistorted normalised image points `p.q`, unscored ([`crate::methods::estimate`]
/// scores, sorts and maps them back to the user's frame).
pub fn solve(p: &Problem<'_>, opts: &MethodOptions) -> Result<Poses> {
    let h = homography::estimate(opts.homography, p.u, p.q)?;
    let u0 = optimal_u0(p.u, p.q)?;
    let [a, b] = crate::ippe::solve_canonical(p.u, p.q, &h, &u0)
        .or_else(|_| crate::ippe::solve_canonical(p.u, p.q, &h, &Vector2::zeros()))?;
    let mut out = Poses::new();
    out.push(a);
    out.push(b);
    Ok(out)
}

type Mat8 = SMatrix<f64, 8, 8>;
type D48 = SMatrix<f64, 4, 8>;

/// The first-order covariance structure of the DLT on normalised data.
struct Propagation {
    na: Normalization,
    /// The normalised homography with `H'33 = 1`, row-major.
    h: [f64; 9],
    /// `C = Σ_k (∂ĥ/∂b_k)(∂ĥ/∂b_k)ᵀ` over the 8 free entries of `ĥ`.
    c: Mat8,
    /// Largest distance of a normalised model point from the origin.
    radius: f64,
}

impl Propagation {
    fn new(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Result<Self> {
        check_inputs(u, q)?;
        let na = Normalization::of(u)?;
        let nb = Normalization::of(q)?;
        let mut m = SMatrix::<f64, 9, 9>::zeros();
        let mut radius = 0.0f64;
        for (ui, qi) in u.iter().zip(q) {
            let (a, b) = (na.apply(ui), nb.apply(qi));
            radius = radius.max(a.norm());
            let (rx, ry) = equations(&a, &b);
            m += rx * rx.transpose() + ry * ry.transpose();
        }
        let eig = SymmetricEigen::new(m);
        let k = eig.eigenvalues.imin();
        let h: SVector<f64, 9> = eig.eigenvectors.column(k).into_owned();
        if !(h[8].abs() > 1e-12) {
            return Err(Error::DegenerateHomography);
        }
        // (M − λI)⁺, without the eigenvector h itself.
        let top = eig.eigenvalues.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let mut pinv = SMatrix::<f64, 9, 9>::zeros();
        for j in 0..9 {
            let gap = eig.eigenvalues[j] - eig.eigenvalues[k];
            if j != k && gap > 1e-14 * top {
                let vj = eig.eigenvectors.column(j);
                pinv += vj * vj.transpose() / gap;
            }
        }
        // S = Σ_k (∂M/∂b_k·h)(∂M/∂b_k·h)ᵀ: ∂M/∂b_x·h = e_x·∂r_x + (∂r_xᵀh)·r_x, likewise for y.
        let mut s = SMatrix::<f64, 9, 9>::zeros();
        for (ui, qi) in u.iter().zip(q) {
            let (a, b) = (na.apply(ui), nb.apply(qi));
            let (rx, ry) = equations(&a, &b);
            let w = a.x * h[6] + a.y * h[7] + h[8];
            let dr = SVector::<f64, 9>::from([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -a.x, -a.y, -1.0]);
            for r in [rx, ry] {
                let g = dr * r.dot(&h) - r * w;
                s += g * g.transpose();
            }
        }
        let c9 = pinv * s * pinv;
        // ĥ = h/h9: dĥ = (dh − ĥ·dh9)/h9, keep the 8 free entries.
        let hh: SVector<f64, 9> = h / h[8];
        let mut t = SMatrix::<f64, 8, 9>::zeros();
        for i in 0..8 {
            t[(i, i)] = 1.0 / h[8];
            t[(i, 8)] = -hh[i] / h[8];
        }
        let c = t * c9 * t.transpose();
        let mut hv = [0.0; 9];
        hv.copy_from_slice(hh.as_slice());
        Ok(Propagation {
            na,
            h: hv,
            c,
            radius,
        })
    }

    /// `∂vec(J)/∂ĥ` at the normalised point `p`: of the linearised `J` (Eq. 45-b) or the exact one.
    fn d(&self, p: &Vector2<f64>, linearised: bool) -> D48 {
        let h = &self.h;
        let a = Matrix2::new(h[0], h[1], h[3], h[4]);
        let t = Vector2::new(h[2], h[5]);
        let g = Vector2::new(h[6], h[7]);
        let n = a * p + t;
        let gu = g.dot(p);
        let w = 1.0 + gu;
        // Column index in the 8 free entries of A_rc, t_r, g_c.
        let ia = |r: usize, c: usize| 3 * r + c;
        let it = |r: usize| 3 * r + 2;
        let ig = |c: usize| 6 + c;
        let mut d = D48::zeros();
        for r in 0..2 {
            for c in 0..2 {
                let row = 2 * c + r;
                let same = |c2: usize| if c == c2 { 1.0 } else { 0.0 };
                for c2 in 0..2 {
                    if linearised {
                        // J_rc ≈ A_rc·(1 − g·u) − n_r·g_c.
                        d[(row, ia(r, c2))] = same(c2) * (1.0 - gu) - p[c2] * g[c];
                        d[(row, ig(c2))] = -a[(r, c)] * p[c2] - same(c2) * n[r];
                    } else {
                        // J_rc = (A_rc·w − n_r·g_c)/w², w = 1 + g·u.
                        let num = a[(r, c)] * w - n[r] * g[c];
                        let dnum_dg = a[(r, c)] * p[c2] - same(c2) * n[r];
                        d[(row, ia(r, c2))] = (same(c2) * w - p[c2] * g[c]) / (w * w);
                        d[(row, ig(c2))] = dnum_dg / (w * w) - 2.0 * num * p[c2] / (w * w * w);
                    }
                }
                d[(row, it(r))] = if linearised { -g[c] } else { -g[c] / (w * w) };
            }
        }
        d
    }

    fn trace(&self, d: &D48, e: &D48) -> f64 {
        (d * self.c * e.transpose()).trace()
    }
}

/// The `u0` (model coordinates) minimising Lemma 2's quadratic approximation of
/// `trace(Σ_J(u0))`; the model centroid when the quadratic has no reliable minimiser.
pub fn optimal_u0(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Result<Vector2<f64>> {
    let pr = Propagation::new(u, q)?;
    let d0 = pr.d(&Vector2::zeros(), true);
    let dx = pr.d(&Vector2::x(), true) - d0;
    let dy = pr.d(&Vector2::y(), true) - d0;
    let qm = Matrix2::new(
        pr.trace(&dx, &dx),
        pr.trace(&dx, &dy),
        pr.trace(&dy, &dx),
        pr.trace(&dy, &dy),
    );
    let beta = Vector2::new(2.0 * pr.trace(&dx, &d0), 2.0 * pr.trace(&dy, &d0));
    let centroid = pr.na.centroid;
    let det = qm.determinant();
    if !(det > 1e-14 * qm.trace() * qm.trace()) {
        return Ok(centroid);
    }
    let Some(inv) = qm.try_inverse() else {
        return Ok(centroid);
    };
    let p = inv * beta * -0.5;
    if !(p.norm() <= pr.radius) {
        return Ok(centroid);
    }
    Ok(centroid + p / pr.na.scale)
}

/// First-order `trace(Σ_J(u0))/σ²` of the normalised DLT (Eq. 43), in normalised units, with
/// the exact (not linearised) Jacobian of `J`; `u0` in model coordinates.
pub fn jacobian_uncertainty(
    u: &[Vector2<f64>],
    q: &[Vector2<f64>],
    u0: &Vector2<f64>,
) -> Result<f64> {
    let pr = Propagation::new(u, q)?;
    let d = pr.d(&pr.na.apply(u0), false);
    Ok(pr.trace(&d, &d))
}
