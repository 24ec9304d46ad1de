//! RPP-SP (Schweighofer & Pinz, "Robust Pose Estimation from a Planar Target", PAMI 28(12),
//! 2006) on the orthogonal iteration of Lu, Hager & Mjolsness (PAMI 22(6), 2000), as the
//! authors' Matlab code runs it from the RPnP toolbox (`SP.m` → `rpp.m` → `objpose.m`) — the
//! RPP-SP of Collins & Bartoli's §4–5.
//!
//! Contract: n ≥ 4 canonical points (z = 0) → up to 2 poses, the two lowest object-space errors
//! among the refined minima. Iterative with a hard cap, so not exact on noise-free data: 21
//! absolute-orientation steps leave the pose short of the minimum whenever orthogonal iteration
//! crawls (its rate is linear). `exact: false`.
//!
//! `rpp_sp`, not this project's `rpp_sp_converged` (`rpp_sp_converged.rs`), which starts from
//! both Necker solutions of IPPE's affine decomposition and iterates to convergence (then
//! Levenberg–Marquardt), landing within ~1 % of GEOMREF. The toolbox's pipeline:
//! 1. `objpose` without an initial rotation: the weak-perspective start is one absolute
//!    orientation of the model onto the image points placed at unit depth; then orthogonal
//!    iteration (camera points projected on their lines of sight, absolute orientation, optimal
//!    t) while the relative decrease of the object-space error E exceeds 1e-5 and E exceeds
//!    1e-8 (model units²), stopping after the iteration counter passes 20: at most 21
//!    absolute-orientation steps in all. Each step keeps the pose with t_z > 0 of R and its
//!    planar mirror (−r₁, −r₂, r₃), as `abskernel` does.
//! 2. `get2ndPose_Exact`: with the mean line of sight as optical axis, every local minimum of E
//!    along the 1-DoF rotation through the first pose (the roots of Schweighofer & Pinz's
//!    quartic with E″ > 0) — normally two, the first pose's own and the second.
//! 3. `objpose` from each minimum's rotation (t from the rotation, at most 21 steps again), and
//!    the results sorted by E.
//!
//! Deterministic: `opts.seed` and `opts.max_iterations` are unused (the cap is the toolbox's).

use super::alignment::kabsch;
use super::rpp_sp_converged::{beta_minima, Rays, DISTINCT_MINIMA};
use super::support::{check_problem, lift, mean2};
use super::{MethodInfo, MethodOptions, Poses, Problem};
use crate::error::{Error, Result};
use crate::pose::Pose;
use nalgebra::{Matrix3, Vector3};

/// Name, minimum points, maximum solutions, exactness and citation of this method.
pub const INFO: MethodInfo = MethodInfo {
    name: "rpp_sp",
    min_points: 4,
    max_solutions: 2,
    // Stops after 21 orthogonal-iteration steps, short of the minimum (see above).
    exact: false,
    citation: "Schweighofer & Pinz, Robust Pose Estimation from a Planar Target, PAMI 2006 \
               (with Lu, Hager & Mjolsness, PAMI 2000), as run by the RPnP toolbox (Li, Xu & Xie, \
               PAMI 2012)",
};

/// `objpose`'s TOL: relative decrease of E below which iteration stops.
const TOLERANCE: f64 = 1e-5;
/// `objpose`'s EPSILON: E below which iteration stops (model units²).
const EPSILON: f64 = 1e-8;
/// `objpose` breaks once its iteration counter exceeds 20: 21 absolute-orientation steps.
pub const MAX_STEPS: usize = 21;

/// A pose of the centred model and its object-space error.
#[derive(Clone, Copy)]
struct Estimate {
    r: Matrix3<f64>,
    t: Vector3<f64>,
    e: f64,
}

/// Up to `INFO.max_solutions` poses of the canonical points `p.u` (centred, z = 0) seen at
/// the undistorted normalised image points `p.q`, unscored ([`crate::methods::estimate`]
/// scores, sorts and maps them back to the user's frame).
pub fn solve(p: &Problem<'_>, _opts: &MethodOptions) -> Result<Poses> {
    solve_with(p, (MAX_STEPS, TOLERANCE, EPSILON))
}

/// The pipeline with the stopping rule `(max_steps, tolerance, epsilon)` of every `objpose` call
/// in place of the toolbox's (21, 1e-5, 1e-8).
fn solve_with(p: &Problem<'_>, stop: (usize, f64, f64)) -> Result<Poses> {
    check_problem(p, INFO.min_points)?;
    let pbar = lift(&mean2(p.u));
    let pts: Vec<Vector3<f64>> = p.u.iter().map(|u| lift(u) - pbar).collect();
    let rays = Rays::new(p.q, &Matrix3::identity()).ok_or(Error::DegenerateHomography)?;
    let no_pose = Error::Numerical("rpp_sp: orthogonal iteration produced no finite pose");

    // Weak-perspective start: the image points at unit depth are already on their lines of
    // sight, so this is one absolute-orientation step towards them.
    let unit_depth: Vec<Vector3<f64>> = p.q.iter().map(|q| Vector3::new(q.x, q.y, 1.0)).collect();
    let start = step(&rays, &pts, &unit_depth).ok_or(no_pose)?;
    let first = iterate(&rays, &pts, start, 1, stop);

    let mut minima: Vec<Estimate> = Vec::with_capacity(5);
    if let Some(starts) = beta_minima(p.q, &pts, &first.r) {
        for (_, r) in starts {
            let t = rays.t_opt(&r, &pts);
            let e = rays.error(&r, &t, &pts);
            if e.is_finite() {
                minima.push(iterate(&rays, &pts, Estimate { r, t, e }, 0, stop));
            }
        }
    }
    if minima.is_empty() {
        // No minimum along the family (the toolbox would stop here); report the first pose.
        minima.push(first);
    }
    minima.sort_by(|a, b| a.e.total_cmp(&b.e));
    let best = minima[0];
    let distinct = |m: &&Estimate| {
        (m.r - best.r).norm() > DISTINCT_MINIMA
            || (m.t - best.t).norm() > DISTINCT_MINIMA * best.t.norm()
    };
    let mut out = Poses::new();
    for m in std::iter::once(&best).chain(minima.iter().skip(1).find(distinct)) {
        out.push(Pose::new(m.r, m.t - m.r * pbar));
    }
    Ok(out)
}

/// `objpose`'s loop from `est`, which took `done` absolute-orientation steps to reach: one more
/// step, then more while E falls by more than `tolerance` relatively and exceeds `epsilon`, at
/// most `max_steps` steps counting `done`.
fn iterate(
    rays: &Rays,
    p: &[Vector3<f64>],
    est: Estimate,
    done: usize,
    (max_steps, tolerance, epsilon): (usize, f64, f64),
) -> Estimate {
    let mut old = est;
    let transformed =
        |e: &Estimate| -> Vec<Vector3<f64>> { p.iter().map(|x| e.r * x + e.t).collect() };
    let Some(mut new) = step(rays, p, &transformed(&old)) else {
        return old;
    };
    let mut steps = done + 1;
    while steps < max_steps && ((old.e - new.e) / old.e).abs() > tolerance && new.e > epsilon {
        old = new;
        match step(rays, p, &transformed(&old)) {
            Some(next) => new = next,
            None => break,
        }
        steps += 1;
    }
    new
}

/// `abskernel`: project the camera points `x` on their lines of sight, align the model to them
/// (proper rotation), optimal t; of R and its planar mirror the one with t_z > 0.
fn step(rays: &Rays, p: &[Vector3<f64>], x: &[Vector3<f64>]) -> Option<Estimate> {
    let proj: Vec<Vector3<f64>> = rays.v.iter().zip(x).map(|(vi, xi)| vi * xi).collect();
    let mean = proj.iter().sum::<Vector3<f64>>() / proj.len() as f64;
    let mut m = Matrix3::zeros();
    for (xi, pi) in proj.iter().zip(p) {
        m += (xi - mean) * pi.transpose();
    }
    let mut r = kabsch(&m)?;
    let mut t = rays.t_opt(&r, p);
    if t.z < 0.0 {
        // The planar model (z = 0) cannot tell R from (−r₁, −r₂, r₃) but through the sign of
        // the depth; t is linear in R·p, so it flips with it.
        for k in 0..3 {
            r[(k, 0)] = -r[(k, 0)];
            r[(k, 1)] = -r[(k, 1)];
        }
        t = -t;
    }
    let e = rays.error(&r, &t, p);
    e.is_finite().then_some(Estimate { r, t, e })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use nalgebra::Vector2;

    /// Without the cap and the two tolerances (1e-5 relative, 1e-8 absolute in model units²),
    /// the toolbox's pipeline converges, like `rpp_sp_converged`: on exact data it returns the
    /// truth — after hundreds to thousands of steps (orthogonal iteration converges linearly). With the cap it does not (see `tests/toolbox_baselines.rs`), so
    /// the cap, not the rest of the pipeline, is what stops it short.
    #[test]
    fn without_the_cap_the_toolbox_pipeline_reaches_the_truth() {
        let mut rng =
            SplitMix64::from_name("without_the_cap_the_toolbox_pipeline_reaches_the_truth");
        let (mut capped_short, mut worst, scenes) = (0, 0.0f64, 30);
        for _ in 0..scenes {
            // 10 points on a 300-wide square, 400–1600 away, tilted up to ~1 rad.
            let u: Vec<Vector2<f64>> = (0..10)
                .map(|_| Vector2::new(rng.range(-150.0, 150.0), rng.range(-150.0, 150.0)))
                .collect();
            let c = super::super::support::mean2(&u);
            let u: Vec<Vector2<f64>> = u.iter().map(|x| x - c).collect();
            let axis = Vector3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), 0.0).normalize();
            let r = crate::pose::rvec_to_rotation(&(axis * rng.range(0.0, 1.0)));
            let t = Vector3::new(
                rng.range(-100.0, 100.0),
                rng.range(-100.0, 100.0),
                rng.range(400.0, 1600.0),
            );
            let q: Vec<Vector2<f64>> = u
                .iter()
                .map(|x| {
                    let y = r * lift(x) + t;
                    Vector2::new(y.x / y.z, y.y / y.z)
                })
                .collect();
            let p = Problem { u: &u, q: &q };
            let err = |poses: &Poses| (poses[0].r - r).norm();
            let uncapped = solve_with(&p, (5000, 1e-12, 0.0)).unwrap();
            worst = worst.max(err(&uncapped));
            capped_short += (err(&solve(&p, &MethodOptions::default()).unwrap()) > 1e-6) as usize;
        }
        assert!(worst < 1e-7, "uncapped: {worst:.3e}");
        assert!(
            capped_short > scenes / 2,
            "capped short in only {capped_short} of {scenes}"
        );
    }
}
