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
use crate::lanes::lane_sum;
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
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (detected just above, cached by std).
        return unsafe { homography_avx2(u, q) };
    }
    homography_portable(u, q)
}

/// [`homography`] compiled for AVX2: the lane loops of the two passes become 256-bit
/// instructions. Rust never contracts to FMA and the lanes are combined in one fixed order, so
/// the bits are the portable build's.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn homography_avx2(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Result<Matrix3<f64>> {
    homography_portable(u, q)
}

/// Points per step of the two passes: one 256-bit register of `f64`. Point `i` adds into lane
/// `i % HO_LANES` of every sum, and the lanes are combined as `(l₀ + l₁) + (l₂ + l₃)`.
const HO_LANES: usize = 4;

/// The sums of pass 1, lane by lane: `sm[c][e]` = Σm, `am[r][c][e]` = Σaᵣ·m for the
/// equation column `c` of equation `e` (x' or y'), `sa[r]` = Σaᵣ, `aat` = Σaₓ², Σaₓa_y, Σa_y².
/// `am` holds columns 0 and 1 only: column 2's terms aᵣ·(−b·1) are those of `sm[r]`, −b·aᵣ,
/// the same products in the same order, so its sums are `sm[r]`'s bit for bit.
struct FirstPass {
    sm: [[[f64; HO_LANES]; 2]; 3],
    am: [[[[f64; HO_LANES]; 2]; 2]; 2],
    sa: [[f64; HO_LANES]; 2],
    aat: [[f64; HO_LANES]; 3],
}

/// The points of one step of the passes, normalised, lane by lane; padding lanes (not `real`)
/// are zero, so that they add nothing to pass 1's products.
#[inline(always)]
fn normalised_lanes(
    u: &[Vector2<f64>; HO_LANES],
    q: &[Vector2<f64>; HO_LANES],
    real: [bool; HO_LANES],
    na: &Whitening,
    nb: &Normalization,
) -> ([[f64; HO_LANES]; 2], [[f64; HO_LANES]; 2]) {
    let (mut a, mut b) = ([[0.0; HO_LANES]; 2], [[0.0; HO_LANES]; 2]);
    for l in 0..HO_LANES {
        let (al, bl) = (na.apply(&u[l]), nb.apply(&q[l]));
        if real[l] {
            (a[0][l], a[1][l], b[0][l], b[1][l]) = (al.x, al.y, bl.x, bl.y);
        }
    }
    (a, b)
}

/// One step of pass 1 (the per-equation products and sums of [`homography`]'s first pass).
// Indexed loops over the lanes, the form the vectoriser keeps in registers.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn first_pass_step(a: &[[f64; HO_LANES]; 2], b: &[[f64; HO_LANES]; 2], acc: &mut FirstPass) {
    for l in 0..HO_LANES {
        let av = [a[0][l], a[1][l], 1.0];
        for c in 0..3 {
            for e in 0..2 {
                let m = -b[e][l] * av[c];
                acc.sm[c][e][l] += m;
                if c < 2 {
                    acc.am[0][c][e][l] += a[0][l] * m;
                    acc.am[1][c][e][l] += a[1][l] * m;
                }
            }
        }
        acc.sa[0][l] += a[0][l];
        acc.sa[1][l] += a[1][l];
        acc.aat[0][l] += a[0][l] * a[0][l];
        acc.aat[1][l] += a[0][l] * a[1][l];
        acc.aat[2][l] += a[1][l] * a[1][l];
    }
}

/// One step of pass 2: the rows `d` of D (as [`homography`]'s pass 3 forms them) and the upper
/// triangle of Σd·dᵀ; padding lanes (not `real`) add nothing.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn second_pass_step(
    a: &[[f64; HO_LANES]; 2],
    b: &[[f64; HO_LANES]; 2],
    real: [bool; HO_LANES],
    mc: &[[f64; 2]; 3],
    bl: &[[[f64; 2]; 3]; 2],
    upper: &mut [[f64; HO_LANES]; 6],
) {
    for l in 0..HO_LANES {
        let (ax, ay) = (a[0][l], a[1][l]);
        let av = [ax, ay, 1.0];
        let mut d = [[0.0f64; 2]; 3];
        for c in 0..3 {
            for e in 0..2 {
                let v = (-b[e][l] * av[c] - mc[c][e]) - (bl[0][c][e] * ax + bl[1][c][e] * ay);
                d[c][e] = if real[l] { v } else { 0.0 };
            }
        }
        let mut k = 0;
        for i in 0..3 {
            for j in i..3 {
                upper[k][l] += d[i][0] * d[j][0] + d[i][1] * d[j][1];
                k += 1;
            }
        }
    }
}

/// The points in whole steps of [`HO_LANES`] (the same length for `u` and `q`).
type Steps<'a> = (
    &'a [[Vector2<f64>; HO_LANES]],
    &'a [[Vector2<f64>; HO_LANES]],
);

/// The points of the passes: whole steps of [`HO_LANES`], and the rest as one step padded with
/// copies of the last point (the lanes not `real`), if any.
#[allow(clippy::type_complexity)]
#[inline(always)]
fn steps<'a>(
    u: &'a [Vector2<f64>],
    q: &'a [Vector2<f64>],
) -> (
    Steps<'a>,
    Option<(
        [Vector2<f64>; HO_LANES],
        [Vector2<f64>; HO_LANES],
        [bool; HO_LANES],
    )>,
) {
    let n = u.len().min(q.len());
    let (us, ur) = u[..n].as_chunks::<HO_LANES>();
    let (qs, qr) = q[..n].as_chunks::<HO_LANES>();
    let rest = match (ur.last(), qr.last()) {
        (Some(&ul), Some(&ql)) => {
            let (mut uc, mut qc) = ([ul; HO_LANES], [ql; HO_LANES]);
            uc[..ur.len()].copy_from_slice(ur);
            qc[..qr.len()].copy_from_slice(qr);
            Some((uc, qc, std::array::from_fn(|l| l < ur.len())))
        }
        _ => None,
    };
    ((us, qs), rest)
}

/// The body of [`homography`] for n ≥ 5.
#[inline(always)]
fn homography_portable(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Result<Matrix3<f64>> {
    let na = Whitening::of(u)?;
    let nb = Normalization::of(q)?;
    let n = u.len() as f64;

    // Pass 1: means of the equation columns, AᵀA and Aᵀ·M (A: the normalised model points, M:
    // the uncentred equation columns −x'a, −x'b, −x' and −y'a, −y'b, −y'), in [`FirstPass`]'s
    // lanes; the x' and y' equations run as identical inner lanes, with the products and sums
    // of the per-equation form.
    let mut acc = FirstPass {
        sm: [[[0.0; HO_LANES]; 2]; 3],
        am: [[[[0.0; HO_LANES]; 2]; 2]; 2],
        sa: [[0.0; HO_LANES]; 2],
        aat: [[0.0; HO_LANES]; 3],
    };
    // Loops written out (twice) rather than a closure: a closure called from two places is
    // compiled out of line, and out of line it would lose the caller's AVX2.
    let ((us, qs), rest) = steps(u, q);
    for (uc, qc) in us.iter().zip(qs) {
        let (a, b) = normalised_lanes(uc, qc, [true; HO_LANES], &na, &nb);
        first_pass_step(&a, &b, &mut acc);
    }
    if let Some((uc, qc, real)) = &rest {
        let (a, b) = normalised_lanes(uc, qc, *real, &na, &nb);
        first_pass_step(&a, &b, &mut acc);
    }
    let sm: [[f64; 2]; 3] = acc.sm.map(|c| c.map(|e| lane_sum(&e)));
    let am: [[[f64; 2]; 2]; 2] = acc.am.map(|r| r.map(|c| c.map(|e| lane_sum(&e))));
    let sa = Vector2::new(lane_sum(&acc.sa[0]), lane_sum(&acc.sa[1]));
    let (axx, axy, ayy) = (
        lane_sum(&acc.aat[0]),
        lane_sum(&acc.aat[1]),
        lane_sum(&acc.aat[2]),
    );
    let aat = Matrix2::new(axx, axy, axy, ayy);
    let equations = |l: usize| {
        (
            Vector3::new(sm[0][l], sm[1][l], sm[2][l]),
            Matrix2x3::new(
                am[0][0][l],
                am[0][1][l],
                sm[0][l],
                am[1][0][l],
                am[1][1][l],
                sm[1][l],
            ),
        )
    };
    let ((sx, mut amx), (sy, mut amy)) = (equations(0), equations(1));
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
    // The rows as two equations, [column][equation], with the arithmetic of `rows`, in
    // [`HO_LANES`] lanes of points.
    let (mc, bl) = (
        [[mcx.x, mcy.x], [mcx.y, mcy.y], [mcx.z, mcy.z]],
        [0, 1].map(|r| [0, 1, 2].map(|c| [bx[(r, c)], by[(r, c)]])),
    );
    let mut upper_lanes = [[0.0f64; HO_LANES]; 6];
    for (uc, qc) in us.iter().zip(qs) {
        let (a, b) = normalised_lanes(uc, qc, [true; HO_LANES], &na, &nb);
        second_pass_step(&a, &b, [true; HO_LANES], &mc, &bl, &mut upper_lanes);
    }
    if let Some((uc, qc, real)) = &rest {
        let (a, b) = normalised_lanes(uc, qc, *real, &na, &nb);
        second_pass_step(&a, &b, *real, &mc, &bl, &mut upper_lanes);
    }
    let upper = upper_lanes.map(|x| lane_sum(&x));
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// Seeded correspondences through a fixed homography, with noise of `sigma` in `q`.
    fn scene(rng: &mut SplitMix64, n: usize, sigma: f64) -> (Vec<Vector2<f64>>, Vec<Vector2<f64>>) {
        let h = Matrix3::new(0.9, 0.1, 0.05, -0.08, 1.1, -0.02, 0.3, -0.2, 1.0);
        let u: Vec<Vector2<f64>> = (0..n)
            .map(|_| Vector2::new(rng.range(-0.1, 0.1), rng.range(-0.1, 0.1)))
            .collect();
        let q = u
            .iter()
            .map(|p| {
                let x = h * Vector3::new(p.x, p.y, 1.0);
                Vector2::new(x.x / x.z, x.y / x.z)
                    + sigma * Vector2::new(rng.normal(), rng.normal())
            })
            .collect();
        (u, q)
    }

    #[test]
    fn the_lanes_and_their_padding_fit_noise_free_data_exactly() {
        let mut rng = SplitMix64::from_name("ho_lanes_noise_free");
        for n in [5usize, 6, 7, 8, 9, 13, 100, 203] {
            let (u, q) = scene(&mut rng, n, 0.0);
            let h = homography(&u, &q).unwrap();
            for (p, t) in u.iter().zip(&q) {
                let x = h * Vector3::new(p.x, p.y, 1.0);
                let e = (Vector2::new(x.x / x.z, x.y / x.z) - t).norm();
                assert!(e < 1e-14, "n {n}: {e}");
            }
        }
    }

    #[test]
    fn the_avx2_homography_is_the_portable_one_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            let mut rng = SplitMix64::from_name("ho_avx2_bit_for_bit");
            for n in [5usize, 6, 7, 8, 9, 13, 100, 203] {
                for sigma in [0.0, 1e-3] {
                    let (u, q) = scene(&mut rng, n, sigma);
                    let portable = homography_portable(&u, &q).unwrap();
                    // SAFETY: AVX2 was detected above.
                    let avx2 = unsafe { homography_avx2(&u, &q) }.unwrap();
                    assert_eq!(portable, avx2, "n {n}, sigma {sigma}");
                }
            }
        }
    }

    #[test]
    fn the_lanes_agree_with_the_sequential_sums_to_rounding() {
        // The noisy estimate depends on the data only through the sums: one point per step
        // (every other lane padding) must give the same homography to rounding.
        let mut rng = SplitMix64::from_name("ho_lanes_sequential");
        for n in [5usize, 11, 100] {
            let (u, q) = scene(&mut rng, n, 1e-3);
            let h = homography(&u, &q).unwrap();
            let na = Whitening::of(&u).unwrap();
            let nb = Normalization::of(&q).unwrap();
            // Pass 1 with every point alone in its step, against the lane sums.
            let mut acc = FirstPass {
                sm: [[[0.0; HO_LANES]; 2]; 3],
                am: [[[[0.0; HO_LANES]; 2]; 2]; 2],
                sa: [[0.0; HO_LANES]; 2],
                aat: [[0.0; HO_LANES]; 3],
            };
            let mut one = [false; HO_LANES];
            one[0] = true;
            for (p, t) in u.iter().zip(&q) {
                let (a, b) = normalised_lanes(&[*p; HO_LANES], &[*t; HO_LANES], one, &na, &nb);
                first_pass_step(&a, &b, &mut acc);
            }
            for l in 1..HO_LANES {
                assert!(
                    acc.sm.iter().flatten().all(|e| e[l] == 0.0),
                    "padding adds nothing"
                );
            }
            let sequential = acc.aat.map(|x| x[0]);
            let mut lanes = [[0.0; HO_LANES]; 3];
            let ((us, qs), rest) = steps(&u, &q);
            let mut add = |uc: &[Vector2<f64>; HO_LANES], qc, real| {
                let (a, _) = normalised_lanes(uc, qc, real, &na, &nb);
                for l in 0..HO_LANES {
                    lanes[0][l] += a[0][l] * a[0][l];
                    lanes[1][l] += a[0][l] * a[1][l];
                    lanes[2][l] += a[1][l] * a[1][l];
                }
            };
            for (uc, qc) in us.iter().zip(qs) {
                add(uc, qc, [true; HO_LANES]);
            }
            if let Some((uc, qc, real)) = &rest {
                add(uc, qc, *real);
            }
            for (s, l) in sequential.iter().zip(&lanes) {
                assert!((s - lane_sum(l)).abs() <= 1e-14 * s.abs().max(1.0));
            }
            // And the estimate maps the model close to the noisy image (σ = 1e-3).
            let rms = (u
                .iter()
                .zip(&q)
                .map(|(p, t)| {
                    let x = h * Vector3::new(p.x, p.y, 1.0);
                    (Vector2::new(x.x / x.z, x.y / x.z) - t).norm_squared()
                })
                .sum::<f64>()
                / n as f64)
                .sqrt();
            assert!(rms < 2e-3 && rms > 1e-4, "n {n}: {rms}");
        }
    }
}
