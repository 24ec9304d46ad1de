//! Harker & O'Leary, "Computation of Homographies", BMVC 2005: homography by total least squares
//! with equilibration, reduced to a 3×3 symmetric eigenproblem.
//!
//! Contract: n ≥ 4 correspondences `u[i] → q[i]` (not all coincident, not collinear) → `H`,
//! `H[2,2] = 1`. O(n) time, no heap allocation.
//!
//! With both point sets isotropically normalised, the DLT equations of point i are
//! `h1·a + h2·b + h3 − x'(h7·a + h8·b + h9) = 0` (and the same for y'). Because the normalised
//! model points are centred, the translations h3, h6 and then the affine part (h1, h2),
//! (h4, h5) can be eliminated in closed form by least squares, leaving a 2n×3 system `D` in
//! (h7, h8, h9) alone. Its smallest right singular vector is the eigenvector of the smallest
//! eigenvalue of `DᵀD`, which is accumulated here in O(1) memory:
//! `DᵀD = MᵀM − (A·M)ᵀ(A·Aᵀ)⁻¹(A·M)` for `M` the centred equation columns and `A` the 2×n
//! matrix of normalised model points.

use super::normalization::{Normalization, Whitening};
use super::{
    check_inputs, four_point_shortcut, refine_null_vector3, smallest_eigenvector3, with_unit_h33,
};
use crate::error::{Error, Result};
use nalgebra::{Matrix2, Matrix2x3, Matrix3, Vector2, Vector3};

/// Relative residual `‖D·h‖² / trace(DᵀD)` below which the data count as noise-free and the
/// polishing pass runs. It must sit above the rounding floor of the quantity it tests:
/// `hᵀ(DᵀD)h` from the accumulated normal matrix carries ~n·ε·trace of rounding, so for
/// noise-free data of nearly degenerate or thin sets (whose smallest eigenvalue is that floor)
/// the former 1e-20 skipped the pass and left ε·κ(D)² ≈ 1e-7 in the pose. Pixel noise of
/// 1e-4 px already gives ~1e-12, so noisy data still skip it.
pub(crate) const NOISE_FREE_RESIDUAL: f64 = 1e-14;

/// The Harker–O'Leary homography from `u` to `q` (`H[2,2] = 1`).
pub fn homography(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Result<Matrix3<f64>> {
    check_inputs(u, q)?;
    if let Some(h) = four_point_shortcut(u, q) {
        return Ok(h);
    }
    let na = Whitening::of(u)?;
    let nb = Normalization::of(q)?;
    let n = u.len() as f64;

    // Pass 1: means of the equation columns, AᵀA and Aᵀ·M (A: the normalised model points, M:
    // the uncentred equation columns −x'a, −x'b, −x' and −y'a, −y'b, −y').
    // Accumulators indexed [entry][lane], lane 0 for the x' equations and 1 for y' (the two
    // run as identical lanes): Σm and Σa·mᵀ per lane, with the products and sums of the
    // per-equation form.
    let mut sm = [[0.0f64; 2]; 3];
    let mut am = [[[0.0f64; 2]; 3]; 2];
    let mut sa = Vector2::zeros();
    let mut aat = Matrix2::zeros();
    for (ui, qi) in u.iter().zip(q) {
        let a = na.apply(ui);
        let b = nb.apply(qi);
        let (bl, av) = ([b.x, b.y], [a.x, a.y, 1.0]);
        for c in 0..3 {
            for l in 0..2 {
                let m = -bl[l] * av[c];
                sm[c][l] += m;
                am[0][c][l] += a.x * m;
                am[1][c][l] += a.y * m;
            }
        }
        sa += a;
        aat += a * a.transpose();
    }
    let lane = |l: usize| {
        (
            Vector3::new(sm[0][l], sm[1][l], sm[2][l]),
            Matrix2x3::new(
                am[0][0][l],
                am[0][1][l],
                am[0][2][l],
                am[1][0][l],
                am[1][1][l],
                am[1][2][l],
            ),
        )
    };
    let ((sx, mut amx), (sy, mut amy)) = (lane(0), lane(1));
    let mcx = sx / n;
    let mcy = sy / n;
    // Aᵀ·(M − 1·m̄ᵀ): exact centring even where Σa is a rounding residue rather than 0.
    amx -= sa * mcx.transpose();
    amy -= sa * mcy.transpose();
    let aat_inv = aat.try_inverse().ok_or(Error::CollinearPoints)?;
    let bx = aat_inv * amx;
    let by = aat_inv * amy;

    // Pass 2: DᵀD accumulated from the explicit rows of D = (I − A(AᵀA)⁻¹Aᵀ)·(M − 1·m̄ᵀ).
    // Forming it as MᵀM − (AM)ᵀ(AAᵀ)⁻¹(AM) would cancel catastrophically whenever the affine
    // part explains most of M (distant views, thin point sets): D is then far smaller than M.
    let rows = |ui: &Vector2<f64>, qi: &Vector2<f64>| {
        let a = na.apply(ui);
        let b = nb.apply(qi);
        let dx = Vector3::new(-b.x * a.x, -b.x * a.y, -b.x) - mcx - bx.transpose() * a;
        let dy = Vector3::new(-b.y * a.x, -b.y * a.y, -b.y) - mcy - by.transpose() * a;
        (a, dx, dy)
    };
    // The upper triangle only (each entry as `dx·dxᵀ + dy·dyᵀ` would compute it, so the
    // matrix is bit for bit the full product's), mirrored after the pass.
    // The rows as two lanes, [column][lane], with the arithmetic of `rows`.
    let (mc, bl) = (
        [[mcx.x, mcy.x], [mcx.y, mcy.y], [mcx.z, mcy.z]],
        [0, 1].map(|r| [0, 1, 2].map(|c| [bx[(r, c)], by[(r, c)]])),
    );
    let mut upper = [0.0f64; 6];
    for (ui, qi) in u.iter().zip(q) {
        let a = na.apply(ui);
        let b = nb.apply(qi);
        let (bq, av) = ([b.x, b.y], [a.x, a.y, 1.0]);
        let d: [[f64; 2]; 3] = std::array::from_fn(|c| {
            std::array::from_fn(|l| {
                (-bq[l] * av[c] - mc[c][l]) - (bl[0][c][l] * a.x + bl[1][c][l] * a.y)
            })
        });
        let mut k = 0;
        for i in 0..3 {
            for j in i..3 {
                upper[k] += d[i][0] * d[j][0] + d[i][1] * d[j][1];
                k += 1;
            }
        }
    }
    let dtd = Matrix3::new(
        upper[0], upper[1], upper[2], upper[1], upper[3], upper[4], upper[2], upper[4], upper[5],
    );
    let h789 = smallest_eigenvector3(&dtd);
    let abar = sa / n;
    let assemble = |h789: &Vector3<f64>, cx: Vector2<f64>, cy: Vector2<f64>, rx: f64, ry: f64| {
        let h12 = -(bx * h789) - cx;
        let h45 = -(by * h789) - cy;
        let h3 = -mcx.dot(h789) - (rx - abar.dot(&cx));
        let h6 = -mcy.dot(h789) - (ry - abar.dot(&cy));
        let hn = Matrix3::new(h12.x, h12.y, h3, h45.x, h45.y, h6, h789.x, h789.y, h789.z);
        with_unit_h33(nb.inverse_matrix() * hn * na.matrix())
    };
    // Pass 3 only sharpens the estimate from ε·κ(D)² to ε·κ(D): it matters when the data fit a
    // homography to rounding. With any noise in the data the residual ‖D·h789‖² is orders of
    // magnitude above that correction, which is then statistically void: skip the pass.
    let residual = (dtd * h789).dot(&h789);
    if residual > NOISE_FREE_RESIDUAL * dtd.trace() {
        return assemble(&h789, Vector2::zeros(), Vector2::zeros(), 0.0, 0.0);
    }

    // Pass 3: the residual of the rows, for one Newton step at ε·κ(D) instead of ε·κ(D)². The
    // same pass collects Σaᵢdᵢᵀ and Σdᵢ, which vanish in exact arithmetic: they correct the
    // affine part (AᵀA)⁻¹AᵀM, a normal-equations solve that squares the conditioning of thin
    // point sets, since the x-residual of point i is exactly dxᵢ·h789.
    let mut grad = Vector3::zeros();
    let (mut ex, mut ey) = (Matrix2x3::zeros(), Matrix2x3::zeros());
    let (mut sdx, mut sdy) = (Vector3::zeros(), Vector3::zeros());
    for (ui, qi) in u.iter().zip(q) {
        let (a, dx, dy) = rows(ui, qi);
        grad += dx * dx.dot(&h789) + dy * dy.dot(&h789);
        ex += a * dx.transpose();
        ey += a * dy.transpose();
        sdx += dx;
        sdy += dy;
    }
    let h789 = refine_null_vector3(&dtd, &h789, &grad);

    // Affine part by least squares given h789, corrected by the residuals r = d·h789.
    let (rx, ry) = (sdx.dot(&h789) / n, sdy.dot(&h789) / n);
    let cx = aat_inv * (ex * h789 - sa * rx);
    let cy = aat_inv * (ey * h789 - sa * ry);
    assemble(&h789, cx, cy, rx, ry)
}
