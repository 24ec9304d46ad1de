//! EPnP (Lepetit, Moreno-Noguer & Fua, "EPnP: An Accurate O(n) Solution to the PnP Problem",
//! IJCV 81, 2009) in its planar form as the RPnP toolbox runs it (Li, Xu & Xie, PAMI 2012:
//! `EPnP_planar.m` → `efficient_pnp_planar.m`) — the EPnP of Collins & Bartoli's §4–5.
//!
//! Contract: n ≥ 4 canonical points (z = 0) → 1 pose, the better of the N = 1 and N = 2
//! β-estimates by mean reprojection distance, without Gauss–Newton. O(n). Exact in exact
//! arithmetic, but the kernel comes from `MᵀM`, which squares its conditioning, and nothing
//! polishes it: noise-free data give the pose to ~1e-7, not to rounding (`exact: false`); under
//! noise its accuracy depends on the model's unit (see below).
//!
//! `epnp`, not this project's `epnp_gn` (`epnp_gn.rs`), which places the control points on the
//! model's principal axes, normalises the image points and refines β by Gauss–Newton, and is
//! 3–7× more accurate. The toolbox's choices, kept here because the paper measured them:
//! - Control points fixed at (1,0,0), (0,1,0), (0,0,0) *in the model's units*, so every model
//!   point is `x·c₁ + y·c₂ + (1 − x − y)·c₃`; for a target hundreds of units wide the
//!   barycentric weights are in the hundreds and `MᵀM` is badly conditioned.
//! - `M` (2n × 9) built on the normalised image points as given (the toolbox calls it with
//!   K = I), its kernel from the eigenvectors of `MᵀM` for the two smallest eigenvalues
//!   (`epnp_kernel.rs`, shared with `epnp_gn`).
//! - N = 1: the smallest eigenvector; N = 2: the three inter-control-point distances linear in
//!   (β₁₁, β₁₂, β₂₂), β₁ = √|β₁₁|, β₂ = √|β₂₂|·sign(β₁₂)·sign(β₁₁). Each is scaled by the
//!   least-squares fit of the camera points' distances to their centroid against the model's,
//!   its sign flipped if any point has z < 0, and aligned to the model by absolute orientation.
//!   The toolbox computes N = 3 only when the better mean reprojection distance exceeds 20 (in
//!   the units of its input: normalised coordinates, so never on real data); it is omitted.
//! - `EPnP_planar.m` then keeps R, re-estimates t by linear least squares on the projection
//!   equations, adds the mirrored pose (−r₁, −r₂, r₃; −t) and drops whichever puts a point
//!   behind the camera.
//!
//! Differences from the toolbox, none of which changes the result on sensible data: the model
//! is centred on its centroid (the canonical frame; the paper's simulated targets are centred on
//! the square), and absolute orientation returns the proper rotation directly (the toolbox
//! negates an improper one, which for planar points is the mirrored pose that `EPnP_planar.m`
//! restores — but it scores N = 1 against N = 2 before that restoration).
//! `opts.seed` and `opts.max_iterations` are not used.

use super::alignment::kabsch;
use super::epnp_kernel::{kernel, Ctrl};
use super::support::{check_problem, lift};
use super::{MethodInfo, MethodOptions, Poses, Problem};
use crate::error::{Error, Result};
use crate::pose::Pose;
use nalgebra::{Matrix3, Vector2, Vector3};

/// Name, minimum points, maximum solutions, exactness and citation of this method.
pub const INFO: MethodInfo = MethodInfo {
    name: "epnp",
    min_points: 4,
    max_solutions: 1,
    // ~1e-7 on noise-free data: MᵀM squares the conditioning and nothing polishes (see above).
    exact: false,
    citation: "Lepetit, Moreno-Noguer & Fua, EPnP: An Accurate O(n) Solution to the PnP Problem, \
               IJCV 2009 (planar case as in the RPnP toolbox, Li, Xu & Xie, PAMI 2012)",
};

/// The control points in the model frame.
const CONTROL: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]];
/// Control-point pairs of the three distance constraints, the toolbox's order.
const PAIRS: [(usize, usize); 3] = [(0, 1), (0, 2), (1, 2)];

/// Up to `INFO.max_solutions` poses of the canonical points `p.u` (centred, z = 0) seen at
/// the undistorted normalised image points `p.q`, unscored ([`crate::methods::estimate`]
/// scores, sorts and maps them back to the user's frame).
pub fn solve(p: &Problem<'_>, _opts: &MethodOptions) -> Result<Poses> {
    check_problem(p, INFO.min_points)?;
    let alphas: Vec<[f64; 3]> = p.u.iter().map(|u| [u.x, u.y, 1.0 - u.x - u.y]).collect();

    // The toolbox's Km(:, end) (smallest) and Km(:, end − 1).
    let k = kernel(&alphas, p.q.iter().copied())?;
    let (smallest, second) = (k[0], k[1]);

    let world: Vec<Vector3<f64>> = p.u.iter().map(lift).collect();
    let mut best: Option<(f64, Matrix3<f64>)> = None;
    for ctrl in [Some(smallest), two_vector_estimate(&second, &smallest)]
        .into_iter()
        .flatten()
    {
        let Some((r, t)) = scaled_pose(&ctrl, &alphas, &world) else {
            continue;
        };
        let err = mean_reprojection_distance(&world, p.q, &r, &t);
        if best.as_ref().is_none_or(|(e, _)| err < *e) {
            best = Some((err, r));
        }
    }
    let (_, r) = best.ok_or(Error::Numerical(
        "epnp: no β estimate gave a finite pose (image points degenerate?)",
    ))?;
    let pose = in_front_pose(&r, &world, p.q).ok_or(Error::Numerical(
        "epnp: the translation least squares is singular",
    ))?;
    let mut out = Poses::new();
    out.push(pose);
    Ok(out)
}

/// N = 2: `x = β₁·v₂ + β₂·v₁` (v₁ the smallest eigenvector), the β from the three distance
/// constraints solved linearly in (β₁₁, β₁₂, β₂₂).
fn two_vector_estimate(km1: &Ctrl, km2: &Ctrl) -> Option<Ctrl> {
    let mut d = Matrix3::zeros();
    let mut dsq = Vector3::zeros();
    for (i, &(a, b)) in PAIRS.iter().enumerate() {
        let (s1, s2) = (km1[a] - km1[b], km2[a] - km2[b]);
        d[(i, 0)] = s1.norm_squared();
        d[(i, 1)] = 2.0 * s1.dot(&s2);
        d[(i, 2)] = s2.norm_squared();
        dsq[i] = (Vector3::from(CONTROL[a]) - Vector3::from(CONTROL[b])).norm_squared();
    }
    let b = d.lu().solve(&dsq)?;
    let beta1 = b[0].abs().sqrt();
    let beta2 = b[2].abs().sqrt() * b[1].signum() * b[0].signum();
    let x: Ctrl = std::array::from_fn(|j| km1[j] * beta1 + km2[j] * beta2);
    x.iter()
        .all(|c| c.iter().all(|v| v.is_finite()))
        .then_some(x)
}

/// The toolbox's `compute_norm_sign_scaling_factor` then `getrotT`: camera points from the
/// control points, scaled so their distances to their centroid fit the model's in least
/// squares, negated if any lies behind the camera, then aligned to the model.
fn scaled_pose(
    ctrl: &Ctrl,
    alphas: &[[f64; 3]],
    world: &[Vector3<f64>],
) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    let cam: Vec<Vector3<f64>> = alphas
        .iter()
        .map(|a| ctrl[0] * a[0] + ctrl[1] * a[1] + ctrl[2] * a[2])
        .collect();
    let centroid = |pts: &[Vector3<f64>]| pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
    let (cc, cw) = (centroid(&cam), centroid(world));
    let (mut dcdw, mut dcdc) = (0.0, 0.0);
    for (c, w) in cam.iter().zip(world) {
        let (dc, dw) = ((c - cc).norm(), (w - cw).norm());
        dcdw += dc * dw;
        dcdc += dc * dc;
    }
    let mut scale = dcdw / dcdc;
    if !scale.is_finite() || scale == 0.0 {
        return None;
    }
    if cam.iter().any(|c| c.z * scale < 0.0) {
        scale = -scale;
    }
    let cam: Vec<Vector3<f64>> = cam.iter().map(|c| c * scale).collect();
    let cc = cc * scale;
    let mut m = Matrix3::zeros();
    for (c, w) in cam.iter().zip(world) {
        m += (c - cc) * (w - cw).transpose();
    }
    let r = kabsch(&m)?;
    let t = cc - r * cw;
    t.iter().all(|x| x.is_finite()).then_some((r, t))
}

/// The toolbox's selection score: the mean (not RMS) distance between observed and reprojected
/// normalised points; infinite when a point is at or behind the camera plane.
fn mean_reprojection_distance(
    world: &[Vector3<f64>],
    q: &[Vector2<f64>],
    r: &Matrix3<f64>,
    t: &Vector3<f64>,
) -> f64 {
    let mut sum = 0.0;
    for (w, qi) in world.iter().zip(q) {
        let x = r * w + t;
        if !(x.z > 0.0) {
            return f64::INFINITY;
        }
        sum += (Vector2::new(x.x / x.z, x.y / x.z) - qi).norm();
    }
    let mean = sum / world.len() as f64;
    if mean.is_nan() {
        f64::INFINITY
    } else {
        mean
    }
}

/// `EPnP_planar.m`: t re-estimated from R by linear least squares on `tₓ − qₓ·t_z = (qₓ·r₃ − r₁)·X`
/// (and y), then of (R, t) and its mirror ((−r₁, −r₂, r₃), −t) the one with every point in front;
/// if neither is, the one with the larger total depth.
fn in_front_pose(r: &Matrix3<f64>, world: &[Vector3<f64>], q: &[Vector2<f64>]) -> Option<Pose> {
    let (mut ata, mut atb) = (Matrix3::zeros(), Vector3::zeros());
    let (r1, r2, r3) = (r.row(0), r.row(1), r.row(2));
    for (w, qi) in world.iter().zip(q) {
        for (row, rhs) in [
            (
                Vector3::new(1.0, 0.0, -qi.x),
                (qi.x * r3 - r1).dot(&w.transpose()),
            ),
            (
                Vector3::new(0.0, 1.0, -qi.y),
                (qi.y * r3 - r2).dot(&w.transpose()),
            ),
        ] {
            ata += row * row.transpose();
            atb += row * rhs;
        }
    }
    let t = ata.lu().solve(&atb)?;
    if !t.iter().all(|x| x.is_finite()) {
        return None;
    }
    let mut mirror = *r;
    for k in 0..3 {
        mirror[(k, 0)] = -r[(k, 0)];
        mirror[(k, 1)] = -r[(k, 1)];
    }
    let depth = |rr: &Matrix3<f64>, tt: &Vector3<f64>| -> (bool, f64) {
        let z: Vec<f64> = world.iter().map(|w| (rr * w + tt).z).collect();
        (z.iter().all(|&z| z > 0.0), z.iter().sum())
    };
    let (front, sum) = depth(r, &t);
    let (mirror_front, _) = depth(&mirror, &-t);
    Some(if front || (!mirror_front && sum >= 0.0) {
        Pose::new(*r, t)
    } else {
        Pose::new(mirror, -t)
    })
}
