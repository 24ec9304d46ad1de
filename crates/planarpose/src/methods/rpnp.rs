//! RPnP (Li, Xu & Xie, "A Robust O(n) Solution to the Perspective-n-Point Problem", PAMI 34(7),
//! 2012).
//!
//! Contract: n ≥ 4 canonical points (z = 0) → up to 4 poses, one per local minimum of the
//! least-squares P3P polynomial (the paper returns the one with the least reprojection error;
//! [`super::estimate`] sorts them so). O(n); deterministic; exact on noise-free data.
//!
//! Steps.
//! 1. Rotation axis: the pair of points whose lines of sight make the largest angle (the longest
//!    edge in the image). The paper draws n random pairs; here the search is exhaustive for
//!    n ≤ 256 and a deterministic three-sweep farthest-point search beyond, so `opts.seed` is
//!    unused.
//! 2. Every other point j forms a P3P subset {P₁, P₂, Pⱼ} sharing the edge P₁P₂. With the shared
//!    unknown `x = d₂/d₁` (ratio of the distances of P₁, P₂ from the camera centre) and
//!    `y = dⱼ/d₁`, the three law-of-cosines equations, after eliminating d₁ with the edge's own
//!    equation (`d₁² = L²/g(x)`, `g = 1 + x² − 2cos θ₁₂·x`), reduce to y = N(x)/D(x) and the
//!    quartic `fⱼ(x) = N² − 2cos θ₁ⱼ·N·D + (1 − k₁·g)·D²` (N, D, k as in the code).
//!    (This parameterisation is ours; the paper's differs but plays the same role.)
//! 3. The subsets are combined by least squares, `F = Σ fⱼ²` (degree 8); the real positive roots
//!    of `F′` (degree 7) that are minima of F are the candidates. The polynomials are expanded
//!    in `z = (x − 1)/sin θ₁₂` from cancellation-free factors: for a distant plane x ≈ 1 and, in
//!    monomials of x, F′ cancels below rounding and the true root is lost.
//! 4. Each root fixes the axis direction in the camera frame; the rotation about it and the
//!    translation `(cos α, sin α, t)` solve a linear least-squares system in all points; then, as
//!    in the authors' code, the points are put on their lines of sight at the depths this pose
//!    gives and the pose is re-estimated by 3D alignment (Umeyama).
//! 5. Noise-free data only: the root of step 3 keeps the rounding of the polynomial's
//!    coefficients (~1e-10 on thin targets), which the rotation about the long axis amplifies by
//!    the aspect ratio; when the pose fits the data to 1e-6 of their spread it is polished by
//!    Gauss–Newton ([`crate::refine::polish_noise_free`]). Noisy data never pass that gate.

use super::alignment::similarity_alignment;
use super::support::{check_problem, lift};
use super::{MethodInfo, MethodOptions, Poses, Problem};
use crate::error::{Error, Result};
use crate::plane::rotation_z_to;
use crate::poly::{poly_derivative, poly_eval, poly_mul, real_roots};
use crate::pose::Pose;
use nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector3};

/// Name, minimum points, maximum solutions, exactness and citation of this method.
pub const INFO: MethodInfo = MethodInfo {
    name: "rpnp",
    min_points: 4,
    max_solutions: 4,
    exact: true,
    citation: "Li, Xu & Xie, A Robust O(n) Solution to the Perspective-n-Point Problem, PAMI 2012",
};

/// Up to this many points the axis pair is found by exhaustive search.
const EXHAUSTIVE_AXIS_SEARCH: usize = 256;

/// Up to `INFO.max_solutions` poses of the canonical points `p.u` (centred, z = 0) seen at
/// the undistorted normalised image points `p.q`, unscored ([`crate::methods::estimate`]
/// scores, sorts and maps them back to the user's frame).
pub fn solve(p: &Problem<'_>, _opts: &MethodOptions) -> Result<Poses> {
    check_problem(p, INFO.min_points)?;
    let n = p.u.len();
    let bearings: Vec<Vector3<f64>> = p.q.iter().map(super::support::bearing).collect();
    let pts: Vec<Vector3<f64>> = p.u.iter().map(lift).collect();
    let c = super::support::mean2(p.u);
    let spread = (p.u.iter().map(|x| (x - c).norm_squared()).sum::<f64>() / n as f64).sqrt();
    let (i1, i2) = axis_pair(&bearings, &pts, 1e-9 * spread).ok_or(Error::Numerical(
        "rpnp: no pair of distinct model points to use as the axis",
    ))?;
    let (b1, b2) = (bearings[i1], bearings[i2]);
    let (p1, p2) = (pts[i1], pts[i2]);
    let l2 = (p2 - p1).norm_squared();
    let c12 = b1.dot(&b2);

    // The polynomials are built in z = (x − 1)/σ, σ = sin θ₁₂: for a distant plane x ≈ 1 and
    // every fⱼ is a polynomial in the small quantities x − 1, 1 − cos θ, which expanded about
    // x = 0 cancel to below rounding (the root is then lost, not just inaccurate).
    let s12 = b1.cross(&b2).norm_squared();
    let sigma = s12.sqrt();
    if !(sigma > 0.0) {
        return Err(Error::DegenerateHomography);
    }
    let one_minus_c12 = s12 / (1.0 + c12);
    let mut f_sum = [0.0; 9];
    for j in (0..n).filter(|&j| j != i1 && j != i2) {
        let sj = Subset {
            c1j: b1.dot(&bearings[j]),
            c2j: b2.dot(&bearings[j]),
            c21j: (b2 - b1).dot(&bearings[j]),
            k1: (pts[j] - p1).norm_squared() / l2,
            k2: (pts[j] - p2).norm_squared() / l2,
        };
        let f = sj.quartic(one_minus_c12, s12, sigma);
        let mut ff = [0.0; 9];
        poly_mul(&f, &f, &mut ff);
        for k in 0..9 {
            f_sum[k] += ff[k];
        }
    }
    let mut df = [0.0; 8];
    poly_derivative(&f_sum, &mut df);
    let mut ddf = [0.0; 7];
    poly_derivative(&df, &mut ddf);
    let mut candidates: Vec<(f64, f64)> = real_roots(&df, 1e-3)
        .into_iter()
        .map(|z| (1.0 + sigma * z, poly_eval(&ddf, z)))
        .filter(|c| c.0 > 0.0)
        .collect();
    // Minima of F (all critical points if rounding hid every minimum).
    if candidates.iter().any(|c| c.1 > 0.0) {
        candidates.retain(|c| c.1 > 0.0);
    }

    let axis_o = (p2 - p1) / l2.sqrt();
    let r_o = rotation_z_to(&axis_o);
    let mid = (p1 + p2) * 0.5;
    let scale = l2.sqrt();
    // Axis-frame model points in units of the edge length (balances the linear system).
    let xs: Vec<Vector3<f64>> = pts
        .iter()
        .map(|x| r_o.transpose() * (x - mid) / scale)
        .collect();

    let mut out = Poses::new();
    for (x, _) in candidates {
        let Some(axis_c) = (b2 * x - b1).try_normalize(0.0) else {
            continue;
        };
        let r_c = rotation_z_to(&axis_c);
        let Some(z) = rotation_about_axis(p.q, &xs, &r_c) else {
            continue;
        };
        let (cs, sn) = (z[0], z[1]);
        let t_hat = Vector3::new(z[2], z[3], z[4]);
        // Camera points of this solution, moved onto their lines of sight at the same distance.
        let cam: Vec<Vector3<f64>> = xs
            .iter()
            .zip(&bearings)
            .map(|(xi, bi)| {
                let y =
                    r_c * Vector3::new(cs * xi.x - sn * xi.y, sn * xi.x + cs * xi.y, xi.z) + t_hat;
                bi * (y.norm() * scale)
            })
            .collect();
        let Some((r, t)) = similarity_alignment(&pts, &cam) else {
            continue;
        };
        // The root x carries the rounding of the polynomial's coefficients (~1e-10 relative on
        // thin targets), which the rotation about the long axis amplifies by the aspect ratio:
        // on noise-free data a few Gauss–Newton steps take the pose to rounding.
        let pose = crate::refine::polish_noise_free(&Pose::new(r, t), p.u, p.q, 0.0);
        let (r, t) = (pose.r, pose.t);
        let dup = out
            .iter()
            .any(|o: &Pose| (o.r - r).norm() < 1e-10 && (o.t - t).norm() <= 1e-10 * t.norm());
        if !dup && out.try_push(pose).is_err() {
            break;
        }
    }
    if out.is_empty() {
        return Err(Error::Numerical(
            "rpnp: the least-squares P3P polynomial has no usable real root",
        ));
    }
    Ok(out)
}

/// The pair whose bearings make the largest angle, among pairs of model points farther apart
/// than `min_dist`.
fn axis_pair(b: &[Vector3<f64>], pts: &[Vector3<f64>], min_dist: f64) -> Option<(usize, usize)> {
    let n = b.len();
    let ok = |i: usize, j: usize| (pts[i] - pts[j]).norm() > min_dist;
    let mut best: Option<(f64, usize, usize)> = None;
    let mut consider = |i: usize, j: usize| {
        if i != j && ok(i, j) {
            let d = b[i].dot(&b[j]);
            if best.is_none_or(|(bd, _, _)| d < bd) {
                best = Some((d, i, j));
            }
        }
    };
    if n <= EXHAUSTIVE_AXIS_SEARCH {
        for i in 0..n {
            for j in i + 1..n {
                consider(i, j);
            }
        }
    } else {
        // Farthest from the mean direction, then alternately farthest from the last pick.
        let mut m = Vector3::zeros();
        for x in b {
            m += x;
        }
        let farthest = |from: &Vector3<f64>| {
            (0..n)
                .min_by(|&i, &j| b[i].dot(from).total_cmp(&b[j].dot(from)))
                .unwrap_or(0)
        };
        let mut i = farthest(&m);
        for _ in 0..3 {
            let j = farthest(&b[i]);
            consider(i, j);
            i = j;
        }
        // Also every pair with point 0, so that some valid pair exists whenever one does
        // through point 0 (O(n); only ever improves the pick).
        for j in 1..n {
            consider(0, j);
        }
    }
    best.map(|(_, i, j)| (i, j))
}

/// Least squares for `(cos α, sin α, t̂)` with `Y = R_c·Rz(α)·x̂ + t̂` on the line of sight of
/// each image point: two linear equations per point. Normal equations with one step of
/// iterative refinement (which makes the noise-free solution exact to rounding).
fn rotation_about_axis(
    q: &[Vector2<f64>],
    xs: &[Vector3<f64>],
    r_c: &Matrix3<f64>,
) -> Option<SVector<f64, 5>> {
    let (r1, r2, r3) = (r_c.column(0), r_c.column(1), r_c.column(2));
    let rows = |qi: &Vector2<f64>, xi: &Vector3<f64>| {
        let a = r1 * xi.x + r2 * xi.y;
        let b = r2 * xi.x - r1 * xi.y;
        let k = r3 * xi.z;
        [Vector3::new(1.0, 0.0, -qi.x), Vector3::new(0.0, 1.0, -qi.y)].map(|w| {
            (
                SVector::<f64, 5>::new(w.dot(&a), w.dot(&b), w.x, w.y, w.z),
                -w.dot(&k),
            )
        })
    };
    let mut ata = SMatrix::<f64, 5, 5>::zeros();
    let mut atb = SVector::<f64, 5>::zeros();
    for (qi, xi) in q.iter().zip(xs) {
        for (row, rhs) in rows(qi, xi) {
            ata += row * row.transpose();
            atb += row * rhs;
        }
    }
    if ata.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let lu = ata.lu();
    let mut z = lu.solve(&atb)?;
    let mut res = SVector::<f64, 5>::zeros();
    for (qi, xi) in q.iter().zip(xs) {
        for (row, rhs) in rows(qi, xi) {
            res += row * (rhs - row.dot(&z));
        }
    }
    if let Some(dz) = lu.solve(&res) {
        z += dz;
    }
    (z.iter().all(|x| x.is_finite()) && (z[0] != 0.0 || z[1] != 0.0)).then_some(z)
}

/// One P3P subset {P₁, P₂, Pⱼ}: cosines of the angles at the centre and squared distance ratios.
struct Subset {
    /// cos θ₁ⱼ, cos θ₂ⱼ and (b₂ − b₁)·bⱼ = cos θ₂ⱼ − cos θ₁ⱼ without cancellation.
    c1j: f64,
    c2j: f64,
    c21j: f64,
    /// |PⱼP₁|²/L², |PⱼP₂|²/L².
    k1: f64,
    k2: f64,
}

impl Subset {
    /// `fⱼ = N² − 2c₁ⱼ·N·D + (1 − k₁g)·D²` as a polynomial in `z = (x − 1)/σ`, where in x
    /// `g = 1 + x² − 2c₁₂x`, `N = (k₁ − k₂)·g + x² − 1`, `D = 2(c₂ⱼx − c₁ⱼ)`. Each factor is
    /// expanded without cancellation: `g = ((1 − c₁₂) + σz)² + sin²θ₁₂`,
    /// `x² − 1 = 2σz + σ²z²`, `D = 2(c₂₁ⱼ + c₂ⱼσz)`.
    fn quartic(&self, one_minus_c12: f64, s12: f64, sigma: f64) -> [f64; 5] {
        let g = [
            one_minus_c12 * one_minus_c12 + s12,
            2.0 * sigma * one_minus_c12,
            sigma * sigma,
        ];
        let dk = self.k1 - self.k2;
        let num = [
            dk * g[0],
            dk * g[1] + 2.0 * sigma,
            dk * g[2] + sigma * sigma,
        ];
        let den = [2.0 * self.c21j, 2.0 * self.c2j * sigma];
        let h = [1.0 - self.k1 * g[0], -self.k1 * g[1], -self.k1 * g[2]];
        let mut n2 = [0.0; 5];
        poly_mul(&num, &num, &mut n2);
        let mut nd = [0.0; 4];
        poly_mul(&num, &den, &mut nd);
        let mut d2 = [0.0; 3];
        poly_mul(&den, &den, &mut d2);
        let mut hd2 = [0.0; 5];
        poly_mul(&h, &d2, &mut hd2);
        let mut f = [0.0; 5];
        for k in 0..5 {
            f[k] = n2[k] + hd2[k] - if k < 4 { 2.0 * self.c1j * nd[k] } else { 0.0 };
        }
        f
    }
}
