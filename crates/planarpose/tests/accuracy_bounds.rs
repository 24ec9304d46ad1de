//! Accuracy under noise for every pose method (issue 14), bounded by the reproduction's own
//! statistics (docs/reproduction/results.csv) with a margin. Exactness tests cannot see a
//! method that is exact on clean data but degrades under noise (RPnP's axis pair chosen by the
//! smallest angle instead of the largest, a homography's normalisation skipped): these can.
//!
//! The scenes follow the reproduction's generator (python/planarpose/experiments/simulation.py,
//! §4.1 of the paper): 640×480 camera, f = 800, the model centre at depth U(f/2, 2f) along the
//! ray of a uniform pixel, an in-plane turn U(0, 2π) then a tilt U(0, ψ_max) (the normal at most
//! 80° from the line of sight), n points uniform on a w × w square, every point in front and
//! inside the image, Gaussian pixel noise σ_I. The reproduction's mode 1 also drops the samples
//! that its test D (Eq. 38) calls ambiguous; instead of that test the error here is the one of
//! the candidate nearer the truth (accuracy when the right candidate is chosen).
//!
//! The statistic is the median rotation error in degrees over 1000 cases, and two bounds hold
//! it, both from the reproduction's medians over 5000 samples:
//! * relative to IPPE on the same cases: `ours(m)/ours(IPPE) ≤ 1.12 × repro(m)/repro(IPPE)`
//!   (measured 0.97–1.07: the scenes match, so a method 12 % worse than its published standing
//!   fails);
//! * absolute: `ours(m) ≤ margin × repro(m)`, with the margin of the experiment (test D keeps
//!   the easier samples, so ours run 1.05–1.13 × E6's and 1.34–1.46 × E2's medians: margins
//!   1.3 and 1.6).

// `!(x <= bound)` also fails on NaN, as the core's checks do.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod common;

use common::rng;
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use planarpose::homography::HomographyMethod;
use planarpose::methods::{estimate_pixels, Method, MethodOptions};
use planarpose::rng::SplitMix64;
use planarpose::{Camera, ModelPoints, Pose};

const WIDTH: f64 = 640.0;
const HEIGHT: f64 = 480.0;
const F: f64 = 800.0;
const CASES: usize = 1000;
/// Largest ratio of a method's median to IPPE's, relative to the same ratio in the reproduction.
const RELATIVE_MARGIN: f64 = 1.12;

/// ψ_max of simulation.py: the first tilt about `axis` at which the normal is 80° from `ray`.
fn psi_max(ray: &Vector3<f64>, axis: &Vector3<f64>) -> f64 {
    let a = ray.z;
    let b = axis.y * ray.x - axis.x * ray.y;
    let c = a.hypot(b);
    b.atan2(a) + (80f64.to_radians().cos() / c).clamp(-1.0, 1.0).acos()
}

struct Case {
    truth: Pose,
    model: Vec<[f64; 2]>,
    pixels: Vec<[f64; 2]>,
}

fn sample(rng: &mut SplitMix64, camera: &Camera, n: usize, w: f64, sigma: f64) -> Case {
    loop {
        let (px, py) = (rng.range(0.0, WIDTH), rng.range(0.0, HEIGHT));
        let ray = Vector3::new((px - WIDTH / 2.0) / F, (py - HEIGHT / 2.0) / F, 1.0);
        let t = ray * rng.range(F / 2.0, 2.0 * F);
        let theta = rng.range(0.0, 2.0 * std::f64::consts::PI);
        let (qx, qy) = (rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
        let axis = Vector3::new(qx, qy, 0.0).normalize();
        let psi = rng.uniform() * psi_max(&ray.normalize(), &axis);
        let r: Matrix3<f64> = *(Rotation3::from_axis_angle(&Unit::new_unchecked(axis), psi)
            * Rotation3::from_axis_angle(&Vector3::z_axis(), theta))
        .matrix();
        let truth = Pose::new(r, t);
        let model: Vec<[f64; 2]> = (0..n)
            .map(|_| [rng.range(-w / 2.0, w / 2.0), rng.range(-w / 2.0, w / 2.0)])
            .collect();
        let mut ok = true;
        let pixels: Vec<[f64; 2]> = model
            .iter()
            .map(|m| {
                let x = truth.transform(&Vector3::new(m[0], m[1], 0.0));
                let p = camera.project(&x);
                ok &= x.z > 0.0 && (0.0..WIDTH).contains(&p.x) && (0.0..HEIGHT).contains(&p.y);
                [p.x + sigma * rng.normal(), p.y + sigma * rng.normal()]
            })
            .collect();
        if ok {
            return Case {
                truth,
                model,
                pixels,
            };
        }
    }
}

/// Median over the cases of the rotation error (degrees) of the candidate nearer the truth.
fn median_rotation_error_deg(
    name: &str,
    method: Method,
    homography: HomographyMethod,
    n: usize,
    w: f64,
    sigma: f64,
) -> f64 {
    let camera = Camera::new(
        Matrix3::new(F, 0.0, WIDTH / 2.0, 0.0, F, HEIGHT / 2.0, 0.0, 0.0, 1.0),
        &[],
    )
    .unwrap();
    // The scenes depend on the experiment only, so every method sees the same cases.
    let mut rng = rng(name);
    let mut errors = Vec::with_capacity(CASES);
    for i in 0..CASES {
        let case = sample(&mut rng, &camera, n, w, sigma);
        let opts = MethodOptions::default()
            .with_homography(homography)
            .with_seed(i as u64);
        let candidates = estimate_pixels(
            method,
            ModelPoints::Planar(&case.model),
            &case.pixels,
            &camera,
            &opts,
        )
        .unwrap_or_else(|e| panic!("{method:?} case {i}: {e}"));
        let err = candidates
            .iter()
            .map(|c| c.pose.rotation_distance(&case.truth).to_degrees())
            .fold(f64::INFINITY, f64::min);
        errors.push(err);
    }
    errors.sort_by(f64::total_cmp);
    errors[CASES / 2]
}

/// (method, homography, the reproduction's median rotation error in degrees); the first row is
/// the reference the others are compared with.
type Row = (Method, HomographyMethod, f64);

fn check(experiment: &str, n: usize, w: f64, sigma: f64, margin: f64, rows: &[Row]) {
    let ours: Vec<f64> = rows
        .iter()
        .map(|&(m, h, _)| median_rotation_error_deg(experiment, m, h, n, w, sigma))
        .collect();
    let (ref_ours, ref_repro) = (ours[0], rows[0].2);
    let mut failures = Vec::new();
    for (&(method, homography, repro), &ours) in rows.iter().zip(&ours) {
        let relative = (ours / ref_ours) / (repro / ref_repro);
        eprintln!(
            "{experiment} {method:?}+{homography:?}: median {ours:.4}° (reproduction {repro:.4}°, \
             ratio {:.3}; relative to the reference {relative:.3})",
            ours / repro
        );
        if !(ours <= margin * repro) {
            failures.push(format!(
                "{method:?}+{homography:?}: {ours:.4}° > {margin} × {repro:.4}°"
            ));
        }
        if !(relative <= RELATIVE_MARGIN) {
            failures.push(format!(
                "{method:?}+{homography:?}: {ours:.4}° is {relative:.3} × its standing against \
                 {:?} in the reproduction (limit {RELATIVE_MARGIN})",
                rows[0].0
            ));
        }
    }
    assert!(failures.is_empty(), "{experiment}: {failures:#?}");
}

/// E6 at n = 10: σ_I = 0.5 px, w = 300 (docs/reproduction/results.csv, rotation_deg medians).
#[test]
fn every_method_is_as_accurate_as_the_reproduction_e6() {
    use HomographyMethod::*;
    use Method::*;
    check(
        "every_method_is_as_accurate_as_the_reproduction_e6",
        10,
        300.0,
        0.5,
        1.3,
        &[
            (Ippe, HarkerOLeary, 0.4273),
            (RppSpConverged, HarkerOLeary, 0.3826),
            (EpnpGn, HarkerOLeary, 0.4572),
            // The toolbox baselines as the paper ran them (columns RPP-SP and EPnP).
            (RppSp, HarkerOLeary, 0.4247),
            (Epnp, HarkerOLeary, 1.827),
            (Rpnp, HarkerOLeary, 0.5413),
            (HdZhang, Dlt, 1.921),
            (Geomref, HarkerOLeary, 0.3799),
            (P3pRandom, HarkerOLeary, 0.5843),
            (P3pRegular, HarkerOLeary, 0.6882),
            (RpnpVirtual, HarkerOLeary, 0.4859),
            // Not in the reproduction: §3.2.2 finds IPPE at the optimal u0 as accurate as at
            // the centroid, so IPPE's median is its reference (measured 1.015 × IPPE here).
            (IppeOptimalU0, HarkerOLeary, 0.4273),
        ],
    );
}

/// The affine IPPE variants (Appendix A) are not exact under perspective and have no row in
/// the reproduction: their bound is their own median measured on E6's scenes when this test
/// was written (4.76 and 23.2 × IPPE's), relative to IPPE's on the same cases, with 10 %.
#[test]
fn affine_ippe_variants_keep_their_accuracy_on_e6() {
    let name = "every_method_is_as_accurate_as_the_reproduction_e6";
    let ippe = median_rotation_error_deg(
        name,
        Method::Ippe,
        HomographyMethod::HarkerOLeary,
        10,
        300.0,
        0.5,
    );
    for (method, measured) in [
        (Method::IppeParaperspective, 4.76),
        (Method::IppeWeakPerspective, 23.2),
    ] {
        let ours =
            median_rotation_error_deg(name, method, HomographyMethod::HarkerOLeary, 10, 300.0, 0.5);
        let ratio = ours / ippe;
        eprintln!("{method:?}: median {ours:.4}°, {ratio:.3} × IPPE's");
        assert!(
            ratio <= 1.1 * measured,
            "{method:?}: {ratio:.3} × IPPE's median (was {measured})"
        );
    }
}

/// E2 at n = 10: σ_I = 2 px, w = 300 — every homography estimator under IPPE, and Sturm's
/// decomposition.
#[test]
fn every_homography_is_as_accurate_as_the_reproduction_e2() {
    use HomographyMethod::*;
    use Method::*;
    check(
        "every_homography_is_as_accurate_as_the_reproduction_e2",
        10,
        300.0,
        2.0,
        1.6,
        &[
            (Ippe, HarkerOLeary, 1.376),
            (Ippe, Dlt, 1.377),
            (Ippe, Taubin, 1.376),
            (Ippe, MlGaussNewton, 1.366),
            (Ippe, SymmetricTransfer, 1.41),
            (HdSturm, HarkerOLeary, 5.726),
            (HdZhang, MlGaussNewton, 5.665),
        ],
    );
}
