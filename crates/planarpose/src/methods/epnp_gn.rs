//! EPnP (Lepetit, Moreno-Noguer & Fua, "EPnP: An Accurate O(n) Solution to the PnP Problem",
//! IJCV 81, 2009) in its planar form (§3.4 of the paper: three control points), with the
//! paper's Gauss–Newton refinement.
//!
//! `epnp_gn`, not the toolbox's `epnp` (`epnp_toolbox.rs`): control points from the model's
//! principal axes, normalised image points and Gauss–Newton on β make this one 3–7× more
//! accurate than the toolbox's `efficient_pnp_planar.m` the paper ran, which fixes the control
//! points at (1,0,0), (0,1,0), (0,0,0) in the model's units and stops at the linear β.
//!
//! Contract: n ≥ 4 canonical points (z = 0) → 1 pose, the best of the N = 1, 2, 3 β-estimates
//! after Gauss–Newton refinement, by reprojection error. O(n); exact on noise-free data.
//!
//! Steps. Control points: the centroid and the centroid plus each principal direction of the
//! model scaled by its RMS spread; every model point is a barycentric combination `Σⱼ αᵢⱼ·cⱼ`.
//! The projection equations are linear in the nine camera coordinates of the control points:
//! `M·x = 0`, M of size 2n × 9, whose (near-)null space `x = Σₖ βₖ·vₖ` is found from the
//! eigenvectors of the 9 × 9 `MᵀM` for its smallest eigenvalues. The image points are
//! isotropically normalised first (an invertible change of the camera coordinates that keeps
//! `MᵀM` well conditioned; the null vectors are mapped back before any metric step). The β are
//! fixed by the three inter-control-point distances: N = 1 in closed form, N = 2 by the exact
//! linearisation in (β₁₁, β₁₂, β₂₂), N = 3 — underdetermined with only three distance
//! constraints in the planar case — by the authors' approximate linearisation in
//! (β₁₁, β₁₂, β₁₃); each is then refined by Gauss–Newton on the three distance residuals over
//! (β₁, β₂, β₃) as in §3.5. R, t follow from the camera-frame points by absolute orientation.
//! `opts.seed` and `opts.max_iterations` are not used.

use super::alignment::{kabsch, polish_rotation};
use super::epnp_kernel::{polished_kernel, Ctrl};
use super::support::{check_problem, lift};
use super::{MethodInfo, MethodOptions, Poses, Problem};
use crate::error::{Error, Result};
use crate::homography::normalization::centred_moments;
use crate::pose::Pose;
use nalgebra::{Matrix3, Vector2, Vector3};

/// Name, minimum points, maximum solutions, exactness and citation of this method.
pub const INFO: MethodInfo = MethodInfo {
    name: "epnp_gn",
    min_points: 4,
    max_solutions: 1,
    exact: true,
    citation: "Lepetit, Moreno-Noguer & Fua, EPnP: An Accurate O(n) Solution to the PnP Problem, IJCV 2009",
};

/// Control-point pairs of the three distance constraints.
const PAIRS: [(usize, usize); 3] = [(0, 1), (0, 2), (1, 2)];
/// Gauss–Newton iterations on β (the paper uses a handful; each is a 3 × 3 solve).
const GN_ITERATIONS: usize = 10;

/// Up to `INFO.max_solutions` poses of the canonical points `p.u` (centred, z = 0) seen at
/// the undistorted normalised image points `p.q`, unscored ([`crate::methods::estimate`]
/// scores, sorts and maps them back to the user's frame).
pub fn solve(p: &Problem<'_>, _opts: &MethodOptions) -> Result<Poses> {
    check_problem(p, INFO.min_points)?;
    let n = p.u.len();

    // Control points in the model plane: centroid and the principal axes scaled by the spread.
    let c0 = super::support::mean2(p.u);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for x in p.u {
        let d = x - c0;
        sxx += d.x * d.x;
        sxy += d.x * d.y;
        syy += d.y * d.y;
    }
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let e1 = Vector2::new(theta.cos(), theta.sin());
    let e2 = Vector2::new(-e1.y, e1.x);
    let l1 = (e1.x * e1.x * sxx + 2.0 * e1.x * e1.y * sxy + e1.y * e1.y * syy) / n as f64;
    let l2 = (e2.x * e2.x * sxx + 2.0 * e2.x * e2.y * sxy + e2.y * e2.y * syy) / n as f64;
    let (s1, s2) = (l1.sqrt(), l2.sqrt());
    if !(s1 > 0.0 && s2 > 0.0) {
        return Err(Error::CollinearPoints);
    }
    let world: Ctrl = [lift(&c0), lift(&(c0 + e1 * s1)), lift(&(c0 + e2 * s2))];
    let alphas: Vec<[f64; 3]> =
        p.u.iter()
            .map(|x| {
                let d = x - c0;
                let (a1, a2) = (d.dot(&e1) / s1, d.dot(&e2) / s2);
                [1.0 - a1 - a2, a1, a2]
            })
            .collect();

    // MᵀM on normalised image points q' = k·(q − q̄).
    let (qm, qs2) = centred_moments(p.q);
    let k = (2.0 * n as f64 / qs2).sqrt();
    if !k.is_finite() || !(k > 0.0) {
        return Err(Error::DegenerateHomography);
    }
    let kernel = polished_kernel(&alphas, p.q.iter().map(|q| (q - qm) * k))?;
    // Null vectors back in camera coordinates: x = x'/k + q̄ₓ·z, y = y'/k + q̄ᵧ·z, z = z'.
    let v: [Ctrl; 3] = std::array::from_fn(|m| {
        kernel[m].map(|c| Vector3::new(c.x / k + qm.x * c.z, c.y / k + qm.y * c.z, c.z))
    });

    let d2: [f64; 3] = PAIRS.map(|(a, b)| (world[a] - world[b]).norm_squared());
    // Differences of null vectors across each pair: s[pair][m] = v_m[a] − v_m[b].
    let s: [[Vector3<f64>; 3]; 3] = PAIRS.map(|(a, b)| std::array::from_fn(|m| v[m][a] - v[m][b]));

    let mut best: Option<(f64, Pose)> = None;
    for betas in [betas_n1(&s, &d2), betas_n2(&s, &d2), betas_n3(&s, &d2)]
        .into_iter()
        .flatten()
    {
        let betas = gauss_newton(betas, &s, &d2);
        let Some(pose) = pose_from_betas(&betas, &v, &world, &alphas) else {
            continue;
        };
        // A pose with a point behind the camera is never chosen over one in front.
        let err = crate::reprojection::canonical_fit(&pose, p.u, p.q).in_front_sse();
        if best.as_ref().is_none_or(|(e, _)| err < *e) {
            best = Some((err, pose));
        }
    }
    let (_, pose) = best.ok_or(Error::Numerical(
        "epnp: no β estimate gave a finite pose (image points degenerate?)",
    ))?;
    let mut out = Poses::new();
    out.push(pose);
    Ok(out)
}

/// N = 1: `x = β·v₁`, β the least-squares fit of the control-point distances.
fn betas_n1(s: &[[Vector3<f64>; 3]; 3], d2: &[f64; 3]) -> Option<[f64; 3]> {
    let (mut num, mut den) = (0.0, 0.0);
    for (sp, dd) in s.iter().zip(d2) {
        let l = sp[0].norm();
        num += l * dd.sqrt();
        den += l * l;
    }
    let b = num / den;
    b.is_finite().then_some([b, 0.0, 0.0])
}

/// N = 2: the three constraints are linear in (β₁₁, β₁₂, β₂₂) and determine them.
fn betas_n2(s: &[[Vector3<f64>; 3]; 3], d2: &[f64; 3]) -> Option<[f64; 3]> {
    let l = Matrix3::from_fn(|i, j| match j {
        0 => s[i][0].norm_squared(),
        1 => 2.0 * s[i][0].dot(&s[i][1]),
        _ => s[i][1].norm_squared(),
    });
    let b = l.lu().solve(&Vector3::from(*d2))?;
    let b1 = b[0].max(0.0).sqrt();
    let b2 = b[2].max(0.0).sqrt() * if b[1] < 0.0 { -1.0 } else { 1.0 };
    (b1.is_finite() && b2.is_finite()).then_some([b1, b2, 0.0])
}

/// N = 3: six products β_ab but three constraints; the authors' linearisation keeps
/// (β₁₁, β₁₂, β₁₃), i.e. neglects the products of the two smaller coefficients.
fn betas_n3(s: &[[Vector3<f64>; 3]; 3], d2: &[f64; 3]) -> Option<[f64; 3]> {
    let l = Matrix3::from_fn(|i, j| match j {
        0 => s[i][0].norm_squared(),
        1 => 2.0 * s[i][0].dot(&s[i][1]),
        _ => 2.0 * s[i][0].dot(&s[i][2]),
    });
    let b = l.lu().solve(&Vector3::from(*d2))?;
    let b1 = b[0].abs().sqrt();
    if !(b1 > 0.0) {
        return None;
    }
    let out = [b1, b[1] / b1, b[2] / b1];
    out.iter().all(|x| x.is_finite()).then_some(out)
}

/// Gauss–Newton on `rᵢ(β) = ‖Σₘ βₘ·sᵢₘ‖² − dᵢ²` over all three β (EPnP §3.5); a step is taken
/// only when it lowers the residual.
fn gauss_newton(mut beta: [f64; 3], s: &[[Vector3<f64>; 3]; 3], d2: &[f64; 3]) -> [f64; 3] {
    let residual = |b: &[f64; 3]| -> (Vector3<f64>, Matrix3<f64>) {
        let mut r = Vector3::zeros();
        let mut j = Matrix3::zeros();
        for i in 0..3 {
            let w = s[i][0] * b[0] + s[i][1] * b[1] + s[i][2] * b[2];
            r[i] = w.norm_squared() - d2[i];
            for m in 0..3 {
                j[(i, m)] = 2.0 * w.dot(&s[i][m]);
            }
        }
        (r, j)
    };
    let (mut r, mut j) = residual(&beta);
    let mut e = r.norm_squared();
    for _ in 0..GN_ITERATIONS {
        if !(e > 0.0) {
            break;
        }
        // Normal equations of the (square) system, solved by LU; singular → stop.
        let Some(step) = (j.transpose() * j).lu().solve(&(j.transpose() * r)) else {
            break;
        };
        let next = [beta[0] - step.x, beta[1] - step.y, beta[2] - step.z];
        let (rn, jn) = residual(&next);
        let en = rn.norm_squared();
        if !(en < e) {
            break;
        }
        beta = next;
        r = rn;
        j = jn;
        e = en;
    }
    beta
}

/// Camera control points from β (sign fixed so the points are in front), camera points from the
/// barycentric coordinates, then absolute orientation against the model points.
fn pose_from_betas(
    beta: &[f64; 3],
    v: &[Ctrl; 3],
    world: &Ctrl,
    alphas: &[[f64; 3]],
) -> Option<Pose> {
    let mut cc: Ctrl =
        std::array::from_fn(|j| v[0][j] * beta[0] + v[1][j] * beta[1] + v[2][j] * beta[2]);
    let cam = |cc: &Ctrl, a: &[f64; 3]| cc[0] * a[0] + cc[1] * a[1] + cc[2] * a[2];
    let depth: f64 = alphas.iter().map(|a| cam(&cc, a).z).sum();
    if depth < 0.0 {
        cc = cc.map(|c| -c);
    }
    let pw = |a: &[f64; 3]| world[0] * a[0] + world[1] * a[1] + world[2] * a[2];
    let n = alphas.len() as f64;
    let (mut mc, mut mw) = (Vector3::zeros(), Vector3::zeros());
    for a in alphas {
        mc += cam(&cc, a);
        mw += pw(a);
    }
    mc /= n;
    mw /= n;
    let mut m = Matrix3::zeros();
    for a in alphas {
        m += (cam(&cc, a) - mc) * (pw(a) - mw).transpose();
    }
    let r = kabsch(&m)?;
    let r = polish_rotation(
        &r,
        1.0,
        alphas.iter().map(pw),
        alphas.iter().map(|a| cam(&cc, a)),
    );
    let t = mc - r * mw;
    t.iter().all(|x| x.is_finite()).then_some(Pose::new(r, t))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// §3.5's refinement reaches the β that satisfy the three distance constraints from a
    /// start 5 % off (what the linearised N = 2, 3 estimates give under noise) — in all but the
    /// rare ill-conditioned random configurations, where Gauss–Newton's first step overshoots
    /// and the start is kept — and never returns a worse β than its start. The step's sign and
    /// its acceptance test are what make EPnP-GN more accurate than the linear β.
    #[test]
    fn gauss_newton_recovers_the_betas_from_a_perturbed_start() {
        let mut rng = SplitMix64::from_name("epnp_gn_gauss_newton_recovers_the_betas");
        let mut recovered = 0;
        for _ in 0..200 {
            let v: [[Vector3<f64>; 3]; 3] = std::array::from_fn(|_| {
                std::array::from_fn(|_| Vector3::new(rng.normal(), rng.normal(), rng.normal()))
            });
            let truth = [
                rng.range(0.5, 2.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            ];
            let s: [[Vector3<f64>; 3]; 3] =
                PAIRS.map(|(a, b)| std::array::from_fn(|m| v[m][a] - v[m][b]));
            let d2 =
                s.map(|sp| (sp[0] * truth[0] + sp[1] * truth[1] + sp[2] * truth[2]).norm_squared());
            let start = truth.map(|b| b + 0.05 * rng.normal());
            let beta = gauss_newton(start, &s, &d2);
            let residual = |b: &[f64; 3]| {
                (0..3)
                    .map(|i| {
                        ((s[i][0] * b[0] + s[i][1] * b[1] + s[i][2] * b[2]).norm_squared() - d2[i])
                            / d2[i]
                    })
                    .map(|x| x * x)
                    .sum::<f64>()
                    .sqrt()
            };
            assert!(residual(&beta) <= residual(&start), "{start:?} → {beta:?}");
            if residual(&beta) < 1e-10 {
                recovered += 1;
            }
        }
        assert!(recovered >= 190, "recovered {recovered} of 200");
    }
}
