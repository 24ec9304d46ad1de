//! RPP-SP (Schweighofer & Pinz, "Robust Pose Estimation from a Planar Target", PAMI 28(12),
//! 2006) on the orthogonal iteration of Lu, Hager & Mjolsness ("Fast and Globally Convergent
//! Pose Estimation from Video Images", PAMI 22(6), 2000), iterated to convergence.
//!
//! `rpp_sp_converged`, not the toolbox's `rpp_sp` (`rpp_sp_toolbox.rs`): this one starts from
//! both Necker solutions of IPPE's Algorithm 1 on the affine fit and descends each to the minimum
//! (≤ `max_iterations` OI steps, then Levenberg–Marquardt), so it lands within ~1 % of GEOMREF;
//! the toolbox the paper ran starts from one weak-perspective alignment and stops after 21 OI
//! steps (tolerance 1e-5), which leaves it visibly short of the minimum under noise.
//!
//! Contract: n ≥ 4 canonical points (z = 0) → up to 2 poses: the best local minimum of the
//! object-space error found, and the best other one (the second minimum of the paper). A local
//! method: on noise-free data it returns the truth whenever a start reaches its basin — in the
//! tests 1039 of 1040 random scenes; the miss is a spurious minimum of the object-space error
//! reached from every start, the weakness Collins & Bartoli §2.2 point out. Hence `exact: false`.
//!
//! Steps.
//! 1. Object-space error `E(R, t) = Σ ‖(I − Vᵢ)(R·pᵢ + t)‖²`, `Vᵢ = vᵢvᵢᵀ/vᵢᵀvᵢ` the projector
//!    on the line of sight `vᵢ = [qᵢ, 1]`; for fixed R the optimal t is linear in R.
//! 2. Starts: Lu et al.'s weak-perspective initialisation, done as the affine fit
//!    `q ≈ q̄ + J·(u − ū)` decomposed by IPPE's Algorithm 1 at `v = q̄`; for a plane it has two
//!    solutions (the Necker reversal) and both are used. Deterministic: `opts.seed` is unused.
//! 3. Descent from each start: orthogonal iteration (project the camera points onto their lines
//!    of sight, absolute orientation, optimal t), at most `opts.max_iterations` iterations. OI
//!    converges linearly and can crawl, so it is finished by Levenberg–Marquardt on the same E (at
//!    most `POLISH_ITERATIONS` trials, monotone), which reaches the minimum OI is heading for at a
//!    quadratic rate instead of needing thousands of OI steps.
//! 4. Second minimum (the paper's §3–4), from each minimum reached: rotate the camera so the mean
//!    line of sight is the optical axis, write the rotation as `Rz(γ)·Ry(β)·Rz(α)` and, with γ, α
//!    fixed, E(β) with the optimal t(β) is a quadratic form in (cos β, sin β, 1). With
//!    τ = tan(β/2), `dE/dβ = 0` is the quartic of the paper; the minimum farthest from the current
//!    β starts one more descent (step 3).
//! 5. Output: the minimum with the least E, then the least-E minimum distinct from it.

use super::alignment::kabsch;
use super::support::{check_problem, finite3, lift};
use super::{MethodInfo, MethodOptions, Poses, Problem};
use crate::error::{Error, Result};
use crate::plane::rotation_z_to;
use crate::poly::real_roots;
use crate::pose::{rvec_to_rotation, skew, Pose};
use arrayvec::ArrayVec;
use nalgebra::{Matrix2, Matrix3, Matrix6, Vector2, Vector3, Vector6};

/// Name, minimum points, maximum solutions, exactness and citation of this method.
pub const INFO: MethodInfo = MethodInfo {
    name: "rpp_sp_converged",
    min_points: 4,
    max_solutions: 2,
    // Local: misses the truth when every start falls into a spurious minimum (see above).
    exact: false,
    citation: "Schweighofer & Pinz, Robust Pose Estimation from a Planar Target, PAMI 2006 \
               (with Lu, Hager & Mjolsness, PAMI 2000)",
};

/// Levenberg–Marquardt trials (accepted or rejected steps) after orthogonal iteration.
const POLISH_ITERATIONS: usize = 100;
/// Relative decrease of E below which orthogonal iteration stops early.
const OI_TOLERANCE: f64 = 1e-12;
/// Two minima are the same pose when their rotations differ by less than this (Frobenius) and
/// their translations by less than this relatively: descents into one basin agree far closer
/// (~1e-8), the two branches of the planar ambiguity are degrees apart.
pub(super) const DISTINCT_MINIMA: f64 = 1e-4;

/// The lines of sight and the factor of the optimal translation.
pub(super) struct Rays {
    /// Projectors `Vᵢ`.
    pub(super) v: Vec<Matrix3<f64>>,
    /// `(n·I − Σ Vᵢ)⁻¹`: `t(R) = G·Σ (Vᵢ − I)·R·pᵢ`.
    g: Matrix3<f64>,
}

impl Rays {
    pub(super) fn new(q: &[Vector2<f64>], rotate: &Matrix3<f64>) -> Option<Rays> {
        let v: Vec<Matrix3<f64>> = q
            .iter()
            .map(|q| {
                let d = rotate * Vector3::new(q.x, q.y, 1.0);
                d * d.transpose() / d.norm_squared()
            })
            .collect();
        let mut sum = Matrix3::identity() * v.len() as f64;
        for vi in &v {
            sum -= vi;
        }
        let g = sum.try_inverse()?;
        finite3(&g).then_some(Rays { v, g })
    }

    pub(super) fn t_opt(&self, r: &Matrix3<f64>, p: &[Vector3<f64>]) -> Vector3<f64> {
        let mut s = Vector3::zeros();
        for (vi, pi) in self.v.iter().zip(p) {
            let x = r * pi;
            s += vi * x - x;
        }
        self.g * s
    }

    pub(super) fn error(&self, r: &Matrix3<f64>, t: &Vector3<f64>, p: &[Vector3<f64>]) -> f64 {
        self.v
            .iter()
            .zip(p)
            .map(|(vi, pi)| {
                let x = r * pi + t;
                (x - vi * x).norm_squared()
            })
            .sum()
    }
}

/// Up to `INFO.max_solutions` poses of the canonical points `p.u` (centred, z = 0) seen at
/// the undistorted normalised image points `p.q`, unscored ([`crate::methods::estimate`]
/// scores, sorts and maps them back to the user's frame).
pub fn solve(p: &Problem<'_>, opts: &MethodOptions) -> Result<Poses> {
    check_problem(p, INFO.min_points)?;
    // Centred model points (the canonical points already are; a direct call may not be).
    let pbar = lift(&super::support::mean2(p.u));
    let pts: Vec<Vector3<f64>> = p.u.iter().map(|u| lift(u) - pbar).collect();
    let rays = Rays::new(p.q, &Matrix3::identity()).ok_or(Error::DegenerateHomography)?;

    // Lu et al.'s weak-perspective start: the affine fit q ≈ q̄ + J·(u − ū) decomposed as a
    // scaled orthographic view along the mean line of sight, which for a plane has two
    // solutions (the Necker reversal); both are descended and the better is the first pose.
    let (mut suu, mut squ) = (Matrix2::zeros(), Matrix2::zeros());
    let qbar = super::support::mean2(p.q);
    let ubar = super::support::mean2(p.u);
    for (q, u) in p.q.iter().zip(p.u) {
        let du = u - ubar;
        suu += du * du.transpose();
        squ += (q - qbar) * du.transpose();
    }
    let j = squ * suu.try_inverse().ok_or(Error::CollinearPoints)?;
    let starts = crate::ippe::ippe(&qbar, &j)?;
    let mut minima: Vec<(Matrix3<f64>, Vector3<f64>, f64)> = Vec::with_capacity(3);
    for r0 in [starts.r1, starts.r2] {
        if let Some((r, t)) = descend(&rays, &pts, r0, opts.max_iterations) {
            minima.push((r, t, rays.error(&r, &t, &pts)));
        }
    }
    if minima.is_empty() {
        return Err(Error::Numerical(
            "rpp_sp: orthogonal iteration produced no finite pose",
        ));
    }
    // The second minimum along the 1-DoF rotation through each minimum reached.
    for k in 0..minima.len() {
        if let Some(r2) = second_start(p.q, &pts, &minima[k].0) {
            if let Some((r, t)) = descend(&rays, &pts, r2, opts.max_iterations) {
                minima.push((r, t, rays.error(&r, &t, &pts)));
            }
        }
    }
    minima.sort_by(|a, b| a.2.total_cmp(&b.2));
    let (r1, t1, _) = minima[0];
    // The best pose and the best one distinct from it: the two Necker starts often descend
    // into one basin, and a near-copy of the first pose must not hide the second minimum.
    let distinct = |a: &(Matrix3<f64>, Vector3<f64>, f64)| {
        (a.0 - r1).norm() > DISTINCT_MINIMA || (a.1 - t1).norm() > DISTINCT_MINIMA * t1.norm()
    };
    let second = minima
        .iter()
        .filter(|m| distinct(m))
        .min_by(|a, b| a.2.total_cmp(&b.2))
        .copied();
    let mut out = Poses::new();
    out.push(Pose::new(r1, t1 - r1 * pbar));
    if let Some((r2, t2, _)) = second {
        out.push(Pose::new(r2, t2 - r2 * pbar));
    }
    Ok(out)
}

/// Orthogonal iteration from `r`, then the Gauss–Newton polish; `None` if nothing finite results.
fn descend(
    rays: &Rays,
    p: &[Vector3<f64>],
    mut r: Matrix3<f64>,
    max_iterations: usize,
) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    let mut t = rays.t_opt(&r, p);
    let mut e = rays.error(&r, &t, p);
    if !e.is_finite() {
        return None;
    }
    for _ in 0..max_iterations {
        // Camera points projected on their lines of sight, then absolute orientation.
        let mut mean = Vector3::zeros();
        let proj: Vec<Vector3<f64>> = rays
            .v
            .iter()
            .zip(p)
            .map(|(vi, pi)| vi * (r * pi + t))
            .collect();
        for x in &proj {
            mean += x;
        }
        mean /= proj.len() as f64;
        let mut m = Matrix3::zeros();
        for (x, pi) in proj.iter().zip(p) {
            m += (x - mean) * pi.transpose();
        }
        let Some(rn) = kabsch(&m) else { break };
        let tn = rays.t_opt(&rn, p);
        let en = rays.error(&rn, &tn, p);
        if !en.is_finite() {
            break;
        }
        let decrease = e - en;
        if en <= e {
            r = rn;
            t = tn;
            e = en;
        }
        if !(decrease > OI_TOLERANCE * e) {
            break;
        }
    }
    Some(polish(rays, p, r, t, e))
}

/// Levenberg–Marquardt on E over (rotation increment ω, t), `R ← exp([ω]ₓ)·R`: Gauss–Newton
/// steps, damped when a full step would raise E (far from the minimum OI may have stopped).
fn polish(
    rays: &Rays,
    p: &[Vector3<f64>],
    mut r: Matrix3<f64>,
    mut t: Vector3<f64>,
    mut e: f64,
) -> (Matrix3<f64>, Vector3<f64>) {
    let mut lambda = 1e-6;
    let mut fresh = true;
    let mut h = Matrix6::zeros();
    let mut g = Vector6::zeros();
    for _ in 0..POLISH_ITERATIONS {
        if !(e > 0.0) {
            break;
        }
        if fresh {
            h = Matrix6::zeros();
            g = Vector6::zeros();
            for (vi, pi) in rays.v.iter().zip(p) {
                let rp = r * pi;
                let w = Matrix3::identity() - vi;
                // Residual w·(Rp + t); its Jacobian is w·[−[Rp]ₓ | I] and wᵀw = w.
                let mut j = nalgebra::Matrix3x6::zeros();
                j.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(&rp)));
                j.fixed_view_mut::<3, 3>(0, 3)
                    .copy_from(&Matrix3::identity());
                let wj = w * j;
                h += j.transpose() * wj;
                g += wj.transpose() * (rp + t);
            }
            fresh = false;
        }
        let mut damped = h;
        for i in 0..6 {
            damped[(i, i)] += lambda * h[(i, i)].max(f64::MIN_POSITIVE);
        }
        let Some(step) = damped.lu().solve(&g) else {
            lambda *= 10.0;
            continue;
        };
        if !step.iter().all(|x| x.is_finite()) {
            break;
        }
        let omega = -Vector3::new(step[0], step[1], step[2]);
        let rn = rvec_to_rotation(&omega) * r;
        let tn = t - Vector3::new(step[3], step[4], step[5]);
        let en = rays.error(&rn, &tn, p);
        if en < e {
            let converged = omega.norm() < 1e-15 && (tn - t).norm() <= 1e-15 * tn.norm();
            let stalled = e - en <= 1e-15 * e;
            r = rn;
            t = tn;
            e = en;
            lambda = (lambda * 0.1).max(1e-12);
            fresh = true;
            if converged || stalled {
                break;
            }
        } else {
            if lambda > 1e12 {
                break;
            }
            lambda *= 10.0;
        }
    }
    (r, t)
}

/// `Rz(θ)`.
fn rot_z(th: f64) -> Matrix3<f64> {
    let (s, c) = th.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// `Ry(θ)` in the convention `Ry·e_z = (sin θ, 0, cos θ)`.
fn rot_y(th: f64) -> Matrix3<f64> {
    let (s, c) = th.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// ZYZ Euler angles: `r = Rz(γ)·Ry(β)·Rz(α)`, β ∈ [0, π]; returns (γ, β, α).
fn zyz(r: &Matrix3<f64>) -> (f64, f64, f64) {
    let sb = (r[(0, 2)] * r[(0, 2)] + r[(1, 2)] * r[(1, 2)]).sqrt();
    let beta = sb.atan2(r[(2, 2)]);
    if sb > 1e-12 {
        (
            r[(1, 2)].atan2(r[(0, 2)]),
            beta,
            r[(2, 1)].atan2(-r[(2, 0)]),
        )
    } else if r[(2, 2)] > 0.0 {
        (r[(1, 0)].atan2(r[(0, 0)]), beta, 0.0)
    } else {
        ((-r[(1, 0)]).atan2(-r[(0, 0)]), beta, 0.0)
    }
}

/// The start of the second solution (a rotation in the original camera frame), if E along the
/// 1-DoF family through the first solution has another local minimum: the one farthest in β.
fn second_start(q: &[Vector2<f64>], p: &[Vector3<f64>], r1: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    beta_minima(q, p, r1)?
        .into_iter()
        .filter(|&(d, _)| d > 1e-6)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, r)| r)
}

/// Every local minimum of E along the 1-DoF family through `r1` (Schweighofer & Pinz's
/// `getRotationY_wrtT`), each as (its angular distance in β from `r1`, the rotation in the
/// original camera frame); the minimum `r1` sits in (distance ≈ 0) is included. `None` when the
/// family cannot be set up (degenerate rays).
pub(super) fn beta_minima(
    q: &[Vector2<f64>],
    p: &[Vector3<f64>],
    r1: &Matrix3<f64>,
) -> Option<ArrayVec<(f64, Matrix3<f64>), 5>> {
    // Camera rotated so the mean line of sight is the optical axis.
    let mut mean = Vector3::zeros();
    for x in q {
        mean += Vector3::new(x.x, x.y, 1.0).normalize();
    }
    let axis = mean.try_normalize(0.0)?;
    let rim = rotation_z_to(&axis).transpose();
    let rays = Rays::new(q, &rim)?;
    let rr = rim * r1;
    let (gamma, beta1, alpha) = zyz(&rr);
    let rz_g = rot_z(gamma);
    let rz_a = rot_z(alpha);
    let (g1, g2) = (rz_g.column(0).into_owned(), rz_g.column(1).into_owned());
    // R(β)·pᵢ = cos β·aᵢ + sin β·bᵢ + kᵢ.
    let n = p.len();
    let mut a = Vec::with_capacity(n);
    let mut b = Vec::with_capacity(n);
    let mut k = Vec::with_capacity(n);
    for pi in p {
        let pt = rz_a * pi;
        a.push(g1 * pt.x);
        b.push(-Vector3::z() * pt.x);
        k.push(g2 * pt.y);
    }
    // t(β) = cos β·A + sin β·B + K.
    let lin = |xs: &[Vector3<f64>]| -> Vector3<f64> {
        let mut s = Vector3::zeros();
        for (vi, x) in rays.v.iter().zip(xs) {
            s += vi * x - x;
        }
        rays.g * s
    };
    let (ta, tb, tk) = (lin(&a), lin(&b), lin(&k));
    // E(β) = [c, s, 1]·Q·[c, s, 1]ᵀ.
    let mut qf = Matrix3::zeros();
    for i in 0..n {
        let w = Matrix3::identity() - rays.v[i];
        let cols = [w * (a[i] + ta), w * (b[i] + tb), w * (k[i] + tk)];
        for r in 0..3 {
            for c in 0..3 {
                qf[(r, c)] += cols[r].dot(&cols[c]);
            }
        }
    }
    if !finite3(&qf) {
        return None;
    }
    // dE/dβ·(1 + τ²)²/2 with c = (1 − τ²)/(1 + τ²), s = 2τ/(1 + τ²).
    let (q00, q01, q02, q11, q12) = (qf[(0, 0)], qf[(0, 1)], qf[(0, 2)], qf[(1, 1)], qf[(1, 2)]);
    let quartic = [
        q01 + q12,
        2.0 * (q11 - q00) - 2.0 * q02,
        -6.0 * q01,
        -2.0 * (q11 - q00) - 2.0 * q02,
        q01 - q12,
    ];
    let mut betas: Vec<f64> = real_roots(&quartic, 1e-8)
        .iter()
        .map(|tau| 2.0 * tau.atan())
        .collect();
    // τ = ∞ (β = π) is a critical point when the leading coefficient vanishes.
    if quartic[4].abs() <= 1e-12 * quartic.iter().fold(0.0f64, |m, c| m.max(c.abs())) {
        betas.push(std::f64::consts::PI);
    }
    let second_derivative = |bt: f64| {
        let (s, c) = bt.sin_cos();
        let x = Vector3::new(c, s, 1.0);
        let dx = Vector3::new(-s, c, 0.0);
        let ddx = Vector3::new(-c, -s, 0.0);
        2.0 * (ddx.dot(&(qf * x)) + dx.dot(&(qf * dx)))
    };
    let angular = |x: f64, y: f64| {
        let d = (x - y).rem_euclid(2.0 * std::f64::consts::PI);
        d.min(2.0 * std::f64::consts::PI - d)
    };
    let mut out = ArrayVec::new();
    for bt in betas {
        if second_derivative(bt) > 0.0 && out.len() < out.capacity() {
            let r = rim.transpose() * rz_g * rot_y(bt) * rz_a;
            if finite3(&r) {
                out.push((angular(bt, beta1), r));
            }
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zyz_round_trips() {
        for (g, b, a) in [
            (0.3, 1.1, -2.0),
            (-2.5, 0.2, 0.7),
            (1.0, 3.0, 2.9),
            (0.4, 0.0, 0.0),
            (0.4, std::f64::consts::PI, 0.0),
        ] {
            let r = rot_z(g) * rot_y(b) * rot_z(a);
            let (g2, b2, a2) = zyz(&r);
            let r2 = rot_z(g2) * rot_y(b2) * rot_z(a2);
            assert!((r - r2).norm() < 1e-12, "{g} {b} {a}");
        }
    }
}
