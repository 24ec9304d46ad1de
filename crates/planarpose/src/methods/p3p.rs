//! P3P after Gao, Hou, Tang & Cheng, "Complete Solution Classification for the
//! Perspective-Three-Point Problem", PAMI 25(8), 2003 — the solver reference \[12\] of Collins &
//! Bartoli uses for §4.6 — plus the virtual-correspondence helpers of §4.6.
//!
//! Contract: `p3p(model, bearings)` → every pose (at most 4) putting three non-collinear model
//! points on three viewing rays, in front of the camera; empty for degenerate input. Never panics.
//!
//! Formulation (Gao et al. §3): with `s₁, s₂, s₃` the distances from the camera centre to A, B, C,
//! `x = s₁/s₃`, `y = s₂/s₃`, `p, q, r` twice the cosines of the angles BC, AC, AB at the centre and
//! `a = |BC|²/|AB|²`, `b = |AC|²/|AB|²`, the law of cosines gives two conics in (x, y):
//! `(1−a)y² + (a·r·x − p)y + 1 − a·x² = 0` and `−b·y² + b·r·x·y + (1−b)x² − q·x + 1 = 0`.
//! Their resultant in y is the quartic in x of the paper's triangular decomposition, and the
//! linear combination that eliminates y² gives y as a rational function of x. Numerically the
//! conics are rewritten exactly in `x − 1`, `y − 1` and `2 − p = |f_B − f_C|²` etc.: a distant
//! triangle has x, y ≈ 1 and, expanded about 0, a quartic ≈ c·(x − 1)⁴ whose roots are lost to
//! rounding (they are, with the textbook coefficients). Each positive root
//! then gives the distances, which are polished by Newton's method on the three law-of-cosines
//! equations (a near-double root of the quartic loses half the digits; the polish restores
//! them), and the pose follows from the two congruent triangles.

use super::support::finite3;
use crate::error::{Error, Result};
use crate::poly::real_roots;
use crate::pose::Pose;
use arrayvec::ArrayVec;
use nalgebra::{Matrix3, Vector2, Vector3};

/// All poses mapping `model[i]` onto the ray through `bearings[i]` (any non-zero direction
/// vectors; they are normalised here), at most 4.
pub fn p3p(model: [Vector3<f64>; 3], bearings: [Vector3<f64>; 3]) -> ArrayVec<Pose, 4> {
    let mut out = ArrayVec::new();
    if model
        .iter()
        .chain(bearings.iter())
        .any(|v| !v.iter().all(|x| x.is_finite()))
    {
        return out;
    }
    let mut f = [Vector3::zeros(); 3];
    for i in 0..3 {
        let n = bearings[i].norm();
        if !(n > 0.0) || !n.is_finite() {
            return out;
        }
        f[i] = bearings[i] / n;
    }
    let [pa, pb, pc] = model;
    let a2 = (pb - pc).norm_squared();
    let b2 = (pa - pc).norm_squared();
    let c2 = (pa - pb).norm_squared();
    let longest = a2.max(b2).max(c2);
    // Collinear or coincident model points: no unique triangle.
    let area2 = (pb - pa).cross(&(pc - pa)).norm_squared();
    if !(longest > 0.0) || !longest.is_finite() || !(area2 > 1e-20 * longest * longest) {
        return out;
    }
    // Coplanar rays through the centre (or parallel ones) cannot see a triangle.
    if !(f[0].cross(&f[1]).dot(&f[2]).abs() > 1e-14) {
        return out;
    }
    // ε = 2 − 2cos θ = |fᵢ − fⱼ|², exact where the cosine would cancel (distant triangles).
    let ep = (f[1] - f[2]).norm_squared();
    let eq = (f[0] - f[2]).norm_squared();
    let er = (f[0] - f[1]).norm_squared();
    let r = 2.0 - er;
    let a = a2 / c2;
    let b = b2 / c2;

    // The two conics rewritten exactly in X = x − 1, Y = y − 1 (a distant triangle has x, y ≈ 1
    // and, expanded about 0, a quartic ≈ c·(x − 1)⁴ whose roots drown in rounding):
    //   E1 = (1−a)Y² + (a·r·X + ε_p − a·ε_r)·Y + (ε_p − a·ε_r) − a·ε_r·X − a·X²,
    //   E2 = −b·Y² + (b·r·X − b·ε_r)·Y + (ε_q − b·ε_r)(1 + X) + (1−b)·X²,
    // then X = σ·Z with σ² = max ε, the scale of X, so that the roots are of order one.
    let sigma = ep.max(eq).max(er).sqrt();
    let e1c = ep - a * er;
    let e2c = eq - b * er;
    let (ca1, cb1, cc1) = (
        1.0 - a,
        [e1c, a * r * sigma],
        [e1c, -a * er * sigma, -a * sigma * sigma],
    );
    let (ca2, cb2, cc2) = (
        -b,
        [-b * er, b * r * sigma],
        [e2c, e2c * sigma, (1.0 - b) * sigma * sigma],
    );
    // num = A1·C2 − A2·C1 (deg 2), den = A2·B1 − A1·B2 (deg 1): Y = num/den.
    let num = [
        ca1 * cc2[0] - ca2 * cc1[0],
        ca1 * cc2[1] - ca2 * cc1[1],
        ca1 * cc2[2] - ca2 * cc1[2],
    ];
    let den = [ca2 * cb1[0] - ca1 * cb2[0], ca2 * cb1[1] - ca1 * cb2[1]];
    // v = B1·C2 − B2·C1 (deg 3).
    let mut v = [0.0; 4];
    for i in 0..2 {
        for j in 0..3 {
            v[i + j] += cb1[i] * cc2[j] - cb2[i] * cc1[j];
        }
    }
    // Resultant in Y = num² − (A1B2 − A2B1)·v = num² + den·v: the quartic in Z.
    let mut quartic = [0.0; 5];
    for i in 0..3 {
        for j in 0..3 {
            quartic[i + j] += num[i] * num[j];
        }
    }
    for i in 0..2 {
        for j in 0..4 {
            quartic[i + j] += den[i] * v[j];
        }
    }

    let eval2 = |c: &[f64; 3], z: f64| c[0] + z * (c[1] + z * c[2]);
    let eval1 = |c: &[f64; 2], z: f64| c[0] + z * c[1];
    for z in real_roots(&quartic, 1e-6) {
        let x = 1.0 + sigma * z;
        if !(x > 0.0) {
            continue;
        }
        let mut ys: ArrayVec<f64, 2> = ArrayVec::new();
        let d = eval1(&den, z);
        // Singular against the size of den's terms, not of their values at z: at a double root
        // of a symmetric view (x = 1 for an equilateral triangle seen from its axis) every term
        // of den(z) vanishes with den, and num/den is then 0/0 — rounding, not the root's y.
        let d_scale = (1.0 + z.abs())
            * ((ca2 * cb1[0]).abs()
                + (ca2 * cb1[1]).abs()
                + (ca1 * cb2[0]).abs()
                + (ca1 * cb2[1]).abs());
        if d.abs() > 1e-9 * d_scale {
            ys.push(eval2(&num, z) / d);
        } else {
            // The linear elimination is singular here: take the roots of the first conic (or
            // of the second when the first degenerates) that lie on the other conic. Both can
            // (symmetric views: an equilateral triangle seen from its axis makes the first
            // conic vanish at x = 1 and both roots of the second lie on it), so every root
            // within rounding of the best is kept, not the best alone.
            let e1 = [eval2(&cc1, z), eval1(&cb1, z), ca1];
            let e2 = [eval2(&cc2, z), eval1(&cb2, z), ca2];
            // Each conic's size: its coefficients' magnitudes (as polynomials in z) — the
            // check conic's values at z can all be rounding-sized at a symmetric view.
            let size = |cc: &[f64; 3], cb: &[f64; 2], ca: f64| {
                let az = z.abs();
                [
                    cc[0].abs() + az * (cc[1].abs() + az * cc[2].abs()),
                    cb[0].abs() + az * cb[1].abs(),
                    ca.abs(),
                ]
            };
            let (solve_on, check_on, check_size) = if ca1.abs() > 1e-12 {
                (e1, e2, size(&cc2, &cb2, ca2))
            } else {
                (e2, e1, size(&cc1, &cb1, ca1))
            };
            let on_check = |y: f64| {
                let res = (check_on[0] + y * (check_on[1] + y * check_on[2])).abs();
                let scale = (1.0 + z.abs())
                    * (1.0 + y.abs())
                    * (1.0 + y.abs())
                    * (check_size[0] + check_size[1] + check_size[2]).max(sigma * sigma);
                (res, scale)
            };
            let roots = real_roots(&solve_on, 1e-6);
            let best = roots
                .iter()
                .map(|&y| on_check(y).0)
                .fold(f64::INFINITY, f64::min);
            for &y in &roots {
                let (res, scale) = on_check(y);
                if res <= best.max(1e-9 * scale) && ys.try_push(y).is_err() {
                    break;
                }
            }
        }
        for big_y in ys {
            let y = 1.0 + big_y;
            if !(y > 0.0) {
                continue;
            }
            // x² + y² − r·x·y without cancellation.
            let vv = (x - y) * (x - y) + er * x * y;
            if !(vv > 0.0) {
                continue;
            }
            let s3 = (c2 / vv).sqrt();
            let s = polish_distances([x * s3, y * s3, s3], [ep, eq, er], [a2, b2, c2]);
            if !(s[0] > 0.0 && s[1] > 0.0 && s[2] > 0.0) {
                continue;
            }
            let cam = [f[0] * s[0], f[1] * s[1], f[2] * s[2]];
            let Some(pose) = pose_from_triangles(&model, &cam) else {
                continue;
            };
            let duplicate = out.iter().any(|o: &Pose| {
                (o.r - pose.r).norm() < 1e-10 && (o.t - pose.t).norm() <= 1e-10 * pose.t.norm()
            });
            if !duplicate && out.try_push(pose).is_err() {
                return out;
            }
        }
    }
    out
}

/// Newton's method on the three law-of-cosines equations in the distances `s`, keeping the
/// iterate with the smallest residual. With `ε = 2 − 2cos θ` each equation is written
/// `(sᵢ − sⱼ)² + ε·sᵢ·sⱼ = d²`, which does not cancel for nearly parallel rays.
fn polish_distances(mut s: [f64; 3], eps: [f64; 3], d2: [f64; 3]) -> [f64; 3] {
    // Pairs (BC, AC, AB) ↔ distances (s₂s₃, s₁s₃, s₁s₂).
    const PAIRS: [(usize, usize); 3] = [(1, 2), (0, 2), (0, 1)];
    let residual = |s: &[f64; 3]| {
        Vector3::from_fn(|k, _| {
            let (i, j) = PAIRS[k];
            (s[i] - s[j]) * (s[i] - s[j]) + eps[k] * s[i] * s[j] - d2[k]
        })
    };
    let mut f = residual(&s);
    let mut fn2 = f.norm_squared();
    for _ in 0..8 {
        if !(fn2 > 0.0) {
            break;
        }
        let mut jac = Matrix3::zeros();
        for (k, &(i, j)) in PAIRS.iter().enumerate() {
            jac[(k, i)] = 2.0 * (s[i] - s[j]) + eps[k] * s[j];
            jac[(k, j)] = 2.0 * (s[j] - s[i]) + eps[k] * s[i];
        }
        let Some(step) = jac.lu().solve(&f) else {
            break;
        };
        let next = [s[0] - step.x, s[1] - step.y, s[2] - step.z];
        let fnext = residual(&next);
        let n2 = fnext.norm_squared();
        if !(n2 < fn2) {
            break;
        }
        s = next;
        f = fnext;
        fn2 = n2;
    }
    s
}

/// The rigid motion taking triangle `m` onto the congruent triangle `c`: matching orthonormal
/// frames built on each (edge AB, then the triangle normal), centroids matched.
fn pose_from_triangles(m: &[Vector3<f64>; 3], c: &[Vector3<f64>; 3]) -> Option<Pose> {
    let frame = |t: &[Vector3<f64>; 3]| -> Option<Matrix3<f64>> {
        let e1 = (t[1] - t[0]).try_normalize(0.0)?;
        let e3 = (t[1] - t[0]).cross(&(t[2] - t[0])).try_normalize(0.0)?;
        let e2 = e3.cross(&e1);
        Some(Matrix3::from_columns(&[e1, e2, e3]))
    };
    let r = frame(c)? * frame(m)?.transpose();
    let cm = (m[0] + m[1] + m[2]) / 3.0;
    let cc = (c[0] + c[1] + c[2]) / 3.0;
    let t = cc - r * cm;
    (finite3(&r) && t.iter().all(|x| x.is_finite())).then_some(Pose::new(r, t))
}

// ---------------------------------------------------------------------------------------------
// Virtual correspondences (Collins & Bartoli §4.6): model points placed by the caller, image
// points predicted by a homography.

/// `π(H·[u, 1])`, or `None` when `u` maps to or beyond the horizon line (w ≤ 0 relative to H's
/// scale: the model centroid, `0`, maps to w = 1 for `H[2,2] = 1`) or the result is non-finite.
pub(crate) fn virtual_image_point(h: &Matrix3<f64>, u: &Vector2<f64>) -> Option<Vector2<f64>> {
    let w = h[(2, 0)] * u.x + h[(2, 1)] * u.y + h[(2, 2)];
    let scale = h.abs().max() * (1.0 + u.abs().max());
    if !(w > 1e-12 * scale) {
        return None;
    }
    let v = crate::ippe::transfer(h, u);
    (v.x.is_finite() && v.y.is_finite()).then_some(v)
}

/// The axis-aligned bounding box `(min, max)` of the canonical model points.
pub(crate) fn bounding_box(u: &[Vector2<f64>]) -> (Vector2<f64>, Vector2<f64>) {
    let mut lo = Vector2::repeat(f64::INFINITY);
    let mut hi = Vector2::repeat(f64::NEG_INFINITY);
    for x in u {
        lo = lo.inf(x);
        hi = hi.sup(x);
    }
    (lo, hi)
}

/// A virtual point the homography sends beyond its horizon (w ≤ 0) has no image: with few or
/// noisy points the fitted homography's horizon can cross the model's bounding box, and a
/// virtual-correspondence strategy then has no valid problem (§4.6's weakness, not bad input).
pub(crate) const BEYOND_HORIZON: Error = Error::Numerical(
    "a virtual correspondence lies beyond the horizon of the fitted homography (w <= 0), so this \
     virtual-point strategy has no valid problem here; IPPE, which needs only the centroid, does",
);

/// P3P on three virtual correspondences `u'ᵢ ↔ π(H·[u'ᵢ, 1])`: poses of the canonical points
/// of `data`, the homography having been fitted to them.
///
/// The virtual points may lie far outside the data's convex hull (the bounding box of a thin
/// target turned in its plane), where the homography's rounding is extrapolated: on noise-free
/// data each pose is then polished on the data themselves ([`crate::refine::polish_noise_free`];
/// on noisy data it is returned as P3P gives it).
pub(crate) fn p3p_virtual(
    h: &Matrix3<f64>,
    virt: &[Vector2<f64>; 3],
    data: &super::Problem<'_>,
) -> Result<ArrayVec<Pose, 4>> {
    let mut model = [Vector3::zeros(); 3];
    let mut rays = [Vector3::zeros(); 3];
    for i in 0..3 {
        let q = virtual_image_point(h, &virt[i]).ok_or(BEYOND_HORIZON)?;
        model[i] = Vector3::new(virt[i].x, virt[i].y, 0.0);
        rays[i] = Vector3::new(q.x, q.y, 1.0);
    }
    let mut poses = p3p(model, rays);
    if poses.is_empty() {
        return Err(Error::Numerical(
            "P3P on the virtual correspondences has no real solution in front of the camera",
        ));
    }
    for pose in poses.iter_mut() {
        *pose = crate::refine::polish_noise_free(pose, data.u, data.q, 0.0);
    }
    Ok(poses)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::rvec_to_rotation;

    #[test]
    fn recovers_a_known_pose_among_its_candidates() {
        let r = rvec_to_rotation(&Vector3::new(0.2, -0.4, 0.1));
        let t = Vector3::new(0.1, -0.2, 5.0);
        let model = [
            Vector3::new(-1.0, -0.5, 0.0),
            Vector3::new(1.2, -0.3, 0.0),
            Vector3::new(0.1, 0.9, 0.0),
        ];
        let rays = model.map(|x| r * x + t);
        let sols = p3p(model, rays);
        assert!(!sols.is_empty() && sols.len() <= 4);
        assert!(sols
            .iter()
            .any(|s| (s.r - r).norm() < 1e-10 && (s.t - t).norm() < 1e-9));
    }

    /// The horizon test is relative to H's scale and to |u| (w is a sum of H's entries times
    /// u's coordinates and 1): at the centroid a w of 1e-14 of H's largest entry is at the
    /// horizon, at |u| = 10⁴ a w of 1e-9 of it is, and just inside both the point has an image.
    #[test]
    fn virtual_points_at_the_horizon_have_no_image() {
        let at = |h22: f64, u: Vector2<f64>, h20: f64| {
            let h = Matrix3::new(2.0, 0.0, 0.1, 0.0, 2.0, -0.1, h20, 0.0, h22);
            virtual_image_point(&h, &u)
        };
        let centre = Vector2::zeros();
        assert_eq!(at(1e-14, centre, 0.0), None);
        assert!(at(1e-11, centre, 0.0).is_some());
        // |u| = 10⁴: w = h20·u.x + h22.
        let far = Vector2::new(1e4, 0.0);
        assert_eq!(at(1.0, far, -(1.0 - 1e-9) * 1e-4), None);
        assert!(at(1.0, far, -(1.0 - 1e-6) * 1e-4).is_some());
        assert_eq!(at(1.0, far, -2e-4), None);
        let v = at(1.0, Vector2::new(3.0, -2.0), 0.0).unwrap();
        assert!((v - Vector2::new(6.1, -4.1)).norm() < 1e-15, "{v}");
    }

    #[test]
    fn degenerate_triangles_give_no_solution() {
        let line = [Vector3::zeros(), Vector3::x(), Vector3::x() * 2.0];
        let rays = [
            Vector3::z(),
            Vector3::new(0.1, 0.0, 1.0),
            Vector3::new(0.0, 0.1, 1.0),
        ];
        assert!(p3p(line, rays).is_empty());
        let tri = [Vector3::zeros(), Vector3::x(), Vector3::y()];
        assert!(p3p(tri, [Vector3::z(); 3]).is_empty());
        assert!(p3p(tri, [Vector3::zeros(), Vector3::z(), Vector3::x()]).is_empty());
        assert!(p3p(
            tri,
            [Vector3::new(f64::NAN, 0.0, 1.0), Vector3::z(), Vector3::x()]
        )
        .is_empty());
    }
}
