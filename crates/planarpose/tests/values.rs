//! Values, not only poses (issue 14): the outputs a user reads — `ippe()`'s candidate order,
//! the RMS reprojection error, the in-front flag, a standalone homography — pinned against
//! numbers computed independently here, so a mutation that keeps every pose right but changes
//! a reported value fails. Seeded from each test's name.

mod common;

use common::*;
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use planarpose::homography::{self, HomographyMethod};
use planarpose::plane::rotation_z_to;
use planarpose::reprojection::{score, score_pair, Observations};
use planarpose::{ippe, Camera, ModelPoints, Pose};

/// The paper's sign convention for Eq. 24: R1 = R_v·[[R̃₂₂, c], [bᵀ, d]] with b₁ ≥ 0, and R2
/// is the same with −b and −c. `b` is read back from the output as the first two entries of
/// the third row of R_vᵀ·R1.
#[test]
fn ippe_r1_is_the_candidate_whose_b_has_a_non_negative_first_component() {
    let mut rng = rng("ippe_r1_is_the_candidate_whose_b_has_a_non_negative_first_component");
    let mut strictly_positive = 0;
    for case in 0..2000 {
        let v = Vector2::new(rng.range(-1.5, 1.5), rng.range(-1.5, 1.5));
        // A Jacobian of a tilted plane, J = γ·[I₂ | −v]·R₃₂, or a random 2×2.
        let j = if case % 2 == 0 {
            let r = random_rotation(&mut rng);
            let gamma = rng.range(0.1, 10.0);
            let r32 = r.fixed_view::<3, 2>(0, 0).into_owned();
            let m = nalgebra::Matrix2x3::new(1.0, 0.0, -v.x, 0.0, 1.0, -v.y);
            m * r32 * gamma
        } else {
            Matrix2::new(rng.normal(), rng.normal(), rng.normal(), rng.normal())
        };
        let out = ippe(&v, &j).unwrap();
        let s = (1.0 + v.norm_squared()).sqrt();
        let rv = rotation_z_to(&Vector3::new(v.x / s, v.y / s, 1.0 / s));
        let t1 = rv.transpose() * out.r1;
        let t2 = rv.transpose() * out.r2;
        let b1 = Vector2::new(t1[(2, 0)], t1[(2, 1)]);
        let b2 = Vector2::new(t2[(2, 0)], t2[(2, 1)]);
        assert!(b1.x >= 0.0, "case {case}: R1's b = {b1:?} (b₁ < 0)");
        assert!(
            (b1 + b2).norm() <= 1e-12,
            "case {case}: R2's b {b2:?} ≠ −{b1:?}"
        );
        // |b| is the tilt sine ρ, and the top-left blocks agree (both are R̃₂₂ = A/γ).
        assert!((b1.norm() - out.tilt_sine).abs() <= 1e-12, "case {case}");
        let d = (t1.fixed_view::<2, 2>(0, 0) - t2.fixed_view::<2, 2>(0, 0))
            .abs()
            .max();
        assert!(d <= 1e-12, "case {case}: R̃₂₂ differs by {d:e}");
        if b1.x > 1e-6 {
            strictly_positive += 1;
        }
    }
    // The sign test bites: most cases have b₁ > 0 strictly (R1 and R2 really differ).
    assert!(strictly_positive > 1900, "{strictly_positive}");
}

/// A fixed case worked by hand: v = 0, J = diag(1, 1/2) (a plane tilted 60° about the y axis,
/// γ = 1). Then R̃₂₂ = diag(1, 1/2), b = (0, √3/2) — b₁ = 0 and b₂ > 0, no flip — so
/// R1 = [[1, 0, 0], [0, 1/2, −√3/2], [0, √3/2, 1/2]].
#[test]
fn ippe_fixed_value_at_the_optical_axis() {
    let out = ippe(&Vector2::zeros(), &Matrix2::new(1.0, 0.0, 0.0, 0.5)).unwrap();
    let h = 3f64.sqrt() / 2.0;
    let r1 = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.5, -h, 0.0, h, 0.5);
    let r2 = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.5, h, 0.0, -h, 0.5);
    assert!((out.gamma - 1.0).abs() <= 1e-15, "γ = {}", out.gamma);
    assert!((out.tilt_sine - h).abs() <= 1e-15);
    assert!((out.r1 - r1).abs().max() <= 1e-15, "R1 = {}", out.r1);
    assert!((out.r2 - r2).abs().max() <= 1e-15, "R2 = {}", out.r2);
    // Scaled and off-axis inputs: γ scales with J, and b₁ > 0 picks R1.
    let out = ippe(&Vector2::zeros(), &Matrix2::new(0.25, 0.0, 0.0, -0.5)).unwrap();
    assert!((out.gamma - 0.5).abs() <= 1e-15, "γ = {}", out.gamma);
    // A = diag(1/4, −1/2): σ₂'s right singular vector is e₁, so b = (√3/2, 0) with the sign
    // convention, and R1 = [[1/2, 0, −√3/2], [0, −1, 0], [√3/2, 0, 1/2]]·(det fixes the rest).
    assert!((out.r1[(2, 0)] - h).abs() <= 1e-15, "R1 = {}", out.r1);
    assert!((out.r2[(2, 0)] + h).abs() <= 1e-15, "R2 = {}", out.r2);
    assert!((out.r1[(0, 0)] - 0.5).abs() <= 1e-15 && (out.r1[(1, 1)] + 1.0).abs() <= 1e-15);
}

/// sqrt(mean_i ‖pixel_i − obs_i‖²), with the projection written out here (pinhole with skew,
/// no distortion).
fn independent_rms_pinhole(
    pose: &Pose,
    model: &[[f64; 2]],
    obs: &[[f64; 2]],
    k: &Matrix3<f64>,
) -> f64 {
    let mut sum = 0.0;
    for (m, o) in model.iter().zip(obs) {
        let x = pose.r * Vector3::new(m[0], m[1], 0.0) + pose.t;
        let (px, py) = (x.x / x.z, x.y / x.z);
        let u = k[(0, 0)] * px + k[(0, 1)] * py + k[(0, 2)];
        let v = k[(1, 1)] * py + k[(1, 2)];
        sum += (u - o[0]).powi(2) + (v - o[1]).powi(2);
    }
    (sum / model.len() as f64).sqrt()
}

/// Noisy pixels of `n` points at a generic pose: the model, the observations, the pose.
fn noisy_case(
    rng: &mut planarpose::rng::SplitMix64,
    n: usize,
    camera: &Camera,
    sigma: f64,
) -> (Vec<[f64; 2]>, Vec<[f64; 2]>, Pose) {
    let pose = facing_pose(rng, 4.0, 60.0, 0.2);
    let model = uniform_square_points(rng, n, 1.0);
    let obs = project_pixels(&pose, &lift(&model), camera)
        .into_iter()
        .map(|p| [p[0] + sigma * rng.normal(), p[1] + sigma * rng.normal()])
        .collect();
    (model, obs, pose)
}

#[test]
fn rms_is_the_root_mean_square_pixel_distance_on_noisy_data() {
    let mut rng = rng("rms_is_the_root_mean_square_pixel_distance_on_noisy_data");
    // Skewed intrinsics, so every entry of K takes part.
    let k = Matrix3::new(805.0, 2.5, 318.0, 0.0, 790.0, 243.0, 0.0, 0.0, 1.0);
    let pinhole = Camera::new(k, &[]).unwrap();
    let distorted = Camera::new(k, &[-0.21, 0.05, 8e-4, -6e-4, 0.012]).unwrap();
    for case in 0..50 {
        let n = 4 + case % 9;
        let (model, obs, truth) = noisy_case(&mut rng, n, &pinhole, 1.5);
        // A perturbed pose, so the RMS is well above the noise and not a special value.
        let pose = Pose::new(
            truth.r * axis_angle(&random_unit(&mut rng), 0.01),
            truth.t + Vector3::new(0.01, -0.02, 0.015),
        );
        let expected = independent_rms_pinhole(&pose, &model, &obs, &k);
        assert!(expected > 1.0, "case {case}: {expected}");
        let obs_px = Observations::Pixels {
            camera: &pinhole,
            points: &obs,
        };
        let c = score(&pose, ModelPoints::Planar(&model), obs_px);
        assert!(
            (c.rms - expected).abs() <= 1e-12 * expected,
            "case {case}: rms {} px, expected {expected} px",
            c.rms
        );
        assert!(c.in_front);
        // Both candidates in one pass give the same numbers, in order.
        let other = Pose::new(truth.r, truth.t * 1.01);
        let [a, b] = score_pair(&[pose, other], ModelPoints::Planar(&model), obs_px);
        let expected_b = independent_rms_pinhole(&other, &model, &obs, &k);
        assert!((a.rms - expected).abs() <= 1e-12 * expected, "case {case}");
        assert!(
            (b.rms - expected_b).abs() <= 1e-12 * expected_b,
            "case {case}"
        );
        // The same model as 3D points on z = 0 (the general path).
        let spatial = lift(&model);
        let c3 = score(&pose, ModelPoints::Spatial(&spatial), obs_px);
        assert!((c3.rms - expected).abs() <= 1e-12 * expected, "case {case}");
        // Normalised observations: the error is in normalised units (pixels / f for fx = fy).
        let kn = Matrix3::identity();
        let obs_n: Vec<[f64; 2]> = obs
            .iter()
            .map(|p| {
                let q = pinhole.normalize(v2(*p), 0).unwrap();
                [q.x, q.y]
            })
            .collect();
        let cn = score(
            &pose,
            ModelPoints::Planar(&model),
            Observations::Normalized(&obs_n),
        );
        let expected_n = independent_rms_pinhole(&pose, &model, &obs_n, &kn);
        assert!(
            (cn.rms - expected_n).abs() <= 1e-12 * expected_n,
            "case {case}"
        );
        // Through a distorted camera: the per-point distance of the camera's own projection
        // (pinned to OpenCV by camera_opencv.rs), averaged here.
        let obs_d = project_pixels(&truth, &lift(&model), &distorted);
        let sum: f64 = model
            .iter()
            .zip(&obs_d)
            .map(|(m, o)| {
                let p = distorted.project(&(pose.r * Vector3::new(m[0], m[1], 0.0) + pose.t));
                (p - v2(*o)).norm_squared()
            })
            .sum();
        let expected_d = (sum / n as f64).sqrt();
        let cd = score(
            &pose,
            ModelPoints::Planar(&model),
            Observations::Pixels {
                camera: &distorted,
                points: &obs_d,
            },
        );
        assert!(expected_d > 1.0);
        assert!(
            (cd.rms - expected_d).abs() <= 1e-12 * expected_d,
            "case {case}"
        );
    }
}

/// The reported RMS of a solution is the RMS of its own pose, recomputed independently, and
/// the best candidate is the one with the smaller recomputed RMS.
#[test]
fn solve_reports_the_rms_of_the_pose_it_returns() {
    let mut rng = rng("solve_reports_the_rms_of_the_pose_it_returns");
    let k = Matrix3::new(805.0, 0.0, 318.0, 0.0, 790.0, 243.0, 0.0, 0.0, 1.0);
    let camera = Camera::new(k, &[]).unwrap();
    for case in 0..50 {
        let n = 5 + case % 20;
        let (model, obs, _) = noisy_case(&mut rng, n, &camera, 1.0);
        let sol = planarpose::solve(
            ModelPoints::Planar(&model),
            &obs,
            &camera,
            &Default::default(),
        )
        .unwrap();
        let rms: Vec<f64> = sol
            .candidates
            .iter()
            .map(|c| independent_rms_pinhole(&c.pose, &model, &obs, &k))
            .collect();
        for (c, e) in sol.candidates.iter().zip(&rms) {
            assert!(
                (c.rms - e).abs() <= 1e-12 * e,
                "case {case}: {} vs {e}",
                c.rms
            );
        }
        assert!(rms[0] <= rms[1], "case {case}: {rms:?}");
        assert!(
            rms[0] > 0.05,
            "case {case}: rms {} px with 1 px noise",
            rms[0]
        );
    }
}

/// The rotation about x by 90°: object y goes to camera z, so a model point with y = −t_z lies
/// exactly on the camera plane.
fn edge_on_pose() -> Pose {
    Pose::new(
        Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0),
        Vector3::new(0.0, 0.0, 1.0),
    )
}

#[test]
fn a_point_exactly_on_the_camera_plane_is_not_in_front() {
    let pose = edge_on_pose();
    let pinhole = camera(false);
    let distorted = camera(true);
    // Point 2 has z = y + 1 = 0 exactly; the others are in front.
    let model = [[0.0, 0.0], [0.3, 0.5], [0.2, -1.0], [-0.4, 0.2]];
    let obs = [[0.1, 0.1], [0.2, 0.1], [0.2, 0.2], [0.1, 0.2]];
    let obs_px = [
        [300.0, 200.0],
        [330.0, 210.0],
        [320.0, 250.0],
        [310.0, 220.0],
    ];
    let x = pose.transform(&Vector3::new(0.2, -1.0, 0.0));
    assert_eq!(x.z, 0.0);
    let spatial = lift(&model);
    for (what, m) in [
        ("planar", ModelPoints::Planar(&model)),
        ("spatial", ModelPoints::Spatial(&spatial)),
    ] {
        for (path, o) in [
            ("normalised", Observations::Normalized(&obs)),
            (
                "pixels",
                Observations::Pixels {
                    camera: &pinhole,
                    points: &obs_px,
                },
            ),
            (
                "distorted pixels",
                Observations::Pixels {
                    camera: &distorted,
                    points: &obs_px,
                },
            ),
        ] {
            let c = score(&pose, m, o);
            assert!(
                !c.in_front,
                "{what}, {path}: on the camera plane reported in front"
            );
            assert_eq!(c.rms, f64::INFINITY, "{what}, {path}");
            let [a, b] = score_pair(&[pose, Pose::new(pose.r, pose.t * 2.0)], m, o);
            assert!(!a.in_front && a.rms == f64::INFINITY, "{what}, {path}");
            // t·2 moves the point to z = 1: every point in front, a finite RMS.
            assert!(b.in_front && b.rms.is_finite(), "{what}, {path}: {b:?}");
        }
    }
    // Just behind (z < 0): not in front, but a finite RMS (the mirror image's distance).
    let behind = Pose::new(pose.r, Vector3::new(0.0, 0.0, 0.999));
    let c = score(
        &behind,
        ModelPoints::Planar(&model),
        Observations::Normalized(&obs),
    );
    assert!(!c.in_front && c.rms.is_finite(), "{c:?}");
    // Just in front of the plane: in front.
    let ahead = Pose::new(pose.r, Vector3::new(0.0, 0.0, 1.001));
    let c = score(
        &ahead,
        ModelPoints::Planar(&model),
        Observations::Normalized(&obs),
    );
    assert!(c.in_front && c.rms.is_finite(), "{c:?}");
}

/// Image of `u` under `h`.
fn apply(h: &Matrix3<f64>, u: &Vector2<f64>) -> Vector2<f64> {
    let x = h * Vector3::new(u.x, u.y, 1.0);
    Vector2::new(x.x / x.z, x.y / x.z)
}

/// The standalone estimators on model points in millimetres far from their origin (a board
/// corner at (5 m, −3 m)): each one's homography predicts the same image points as its own
/// answer for the same correspondences in centred, unit-scale model coordinates. The
/// normalisation of the model points makes the algebraic estimators exactly invariant to that
/// change of units (the geometric ones converge to the same minimum); an estimator that skips
/// it is biased by ~10⁻³ of the image spread at this noise, far above the 1e-10 allowed (the
/// estimators agree to ~3e-14).
#[test]
fn homography_estimators_are_unaffected_by_uncentred_large_unit_model_points() {
    let mut rng = rng("homography_estimators_are_unaffected_by_uncentred_large_unit_model_points");
    let methods = [
        HomographyMethod::Dlt,
        HomographyMethod::HarkerOLeary,
        HomographyMethod::Taubin,
        HomographyMethod::MlGaussNewton,
        HomographyMethod::SymmetricTransfer,
    ];
    let offset = Vector2::new(5000.0, -3000.0);
    let scale = 300.0;
    let mut worst = vec![0.0f64; methods.len()];
    for case in 0..40 {
        let n = 6 + case % 15;
        let pose = facing_pose(&mut rng, 3.0, 65.0, 0.3);
        let unit: Vec<Vector2<f64>> = uniform_square_points(&mut rng, n, 1.0)
            .iter()
            .map(|p| v2(*p))
            .collect();
        let big: Vec<Vector2<f64>> = unit.iter().map(|p| offset + p * scale).collect();
        // Normalised image points with noise of ~0.5 px at f = 800.
        let q: Vec<Vector2<f64>> = unit
            .iter()
            .map(|p| {
                let x = pose.transform(&Vector3::new(p.x, p.y, 0.0));
                Vector2::new(x.x / x.z, x.y / x.z)
                    + Vector2::new(rng.normal(), rng.normal()) * (0.5 / 800.0)
            })
            .collect();
        let image_spread = spread(&q.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>());
        for (k, &m) in methods.iter().enumerate() {
            let h_unit = homography::estimate(m, &unit, &q).unwrap();
            let h_big = homography::estimate(m, &big, &q).unwrap();
            assert_eq!(h_big[(2, 2)], 1.0, "{m:?}");
            let mut gap = 0.0f64;
            for (u, b) in unit.iter().zip(&big) {
                gap = gap.max((apply(&h_unit, u) - apply(&h_big, b)).norm());
            }
            let rel = gap / image_spread;
            worst[k] = worst[k].max(rel);
            assert!(
                rel <= 1e-10,
                "{m:?} case {case}: predictions differ by {rel:e} of the spread"
            );
            // And the fit is a fit: within a few noise levels of the data.
            let rms = (q
                .iter()
                .zip(&big)
                .map(|(qi, b)| (apply(&h_big, b) - qi).norm_squared())
                .sum::<f64>()
                / n as f64)
                .sqrt();
            assert!(rms <= 4.0 * 0.5 / 800.0, "{m:?} case {case}: rms {rms:e}");
        }
    }
    eprintln!("worst relative gaps {methods:?}: {worst:?}");
}

/// Fisheye undistortion over the whole one-to-one range of folding lenses, densely up to the
/// fold (θ within 3e-7 of θ_max) and from every side of the series start: each point comes
/// back to what the forward model reproduces to rounding, inside the fold (closer than ~1e-7 the
/// distorted radius no longer tells θ from θ_max). Near the fold the
/// slope vanishes and Newton's step leaves its bracket, so this is where the bisection
/// safeguard has to be right.
#[test]
fn fisheye_undistortion_is_exact_up_to_the_fold() {
    let mut rng = rng("fisheye_undistortion_is_exact_up_to_the_fold");
    for k in [
        [-0.2, 0.01, 0.0, 0.0],
        [-0.3, 0.05, -0.01, 0.0],
        [-0.12, -0.02, 0.004, -0.001],
        [0.1, -0.2, 0.0, 0.0],
    ] {
        let d = planarpose::Distortion::fisheye(k).unwrap();
        let r_max = d.max_undistorted_radius();
        assert!(r_max.is_finite(), "{k:?} does not fold");
        let theta_max = r_max.atan();
        for i in 0..3000 {
            // θ log-uniformly close to the fold, or uniform over the range.
            let theta = if i % 2 == 0 {
                theta_max * (1.0 - 10f64.powf(rng.range(-6.5, -0.5)))
            } else {
                theta_max * rng.range(0.0, 1.0)
            };
            let a = rng.range(0.0, std::f64::consts::TAU);
            let p = Vector2::new(a.cos(), a.sin()) * theta.tan();
            let pd = d.distort(p);
            let back = d
                .undistort(pd, i)
                .unwrap_or_else(|e| panic!("{k:?} θ = {theta} (θ_max {theta_max}): {e}"));
            let again = d.distort(back);
            assert!(
                (again - pd).norm() <= 1e-13 * (1.0 + pd.norm()),
                "{k:?} θ = {theta}: {back:?} distorts to {again:?}, not {pd:?}"
            );
            assert!(
                back.norm() < r_max,
                "{k:?} θ = {theta}: {back:?} beyond the fold"
            );
        }
    }
}

/// GEOMREF honours `MethodOptions::max_iterations`: one Levenberg–Marquardt iteration stops
/// short of the converged pose on noisy data, while 100 and 1000 agree (converged).
#[test]
fn geomref_honours_its_iteration_cap() {
    use planarpose::methods::{estimate, Method, MethodOptions};
    let mut rng = rng("geomref_honours_its_iteration_cap");
    let mut stopped_short = 0;
    for case in 0..20 {
        let camera = camera(false);
        let (model, obs, _) = noisy_case(&mut rng, 12, &camera, 2.0);
        let run = |max_iterations| {
            let opts = MethodOptions::default().with_max_iterations(max_iterations);
            let obs = Observations::Pixels {
                camera: &camera,
                points: &obs,
            };
            estimate(Method::Geomref, ModelPoints::Planar(&model), obs, &opts).unwrap()[0]
        };
        let (one, hundred, thousand) = (run(1), run(100), run(1000));
        let gap = |a: &planarpose::Candidate, b: &planarpose::Candidate| {
            a.pose.rotation_distance(&b.pose) + (a.pose.t - b.pose.t).norm() / b.pose.t.norm()
        };
        assert!(
            gap(&hundred, &thousand) <= 1e-9,
            "case {case}: not converged in 100"
        );
        // (No RMS order: GEOMREF minimises the normalised error, the RMS is in pixels, fx ≠ fy.)
        if gap(&one, &hundred) > 1e-7 {
            stopped_short += 1;
        }
    }
    assert!(
        stopped_short >= 10,
        "one iteration converged in {} of 20 cases",
        20 - stopped_short
    );
}

/// `Observations::len` and `is_empty` count the points of either variant (public API the
/// crate's own pipeline does not call).
#[test]
fn observations_count_their_points() {
    let cam = camera(false);
    let three = [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]];
    let none: [[f64; 2]; 0] = [];
    for (points, n) in [(&three[..], 3), (&none[..], 0)] {
        for obs in [
            Observations::Pixels {
                camera: &cam,
                points,
            },
            Observations::Normalized(points),
        ] {
            assert_eq!(obs.len(), n);
            assert_eq!(obs.is_empty(), n == 0);
        }
    }
}

/// P3P on a triangle seen with very unequal distances (C at 1, A and B ~100 times farther, rays
/// wide apart): the distance ratios x, y ≈ 100 put the whole scale of the start in the
/// `r·x·y` term of `s₃² = c²/((x − y)² + r·x·y)`, so a wrong start there is not something the
/// Newton polish of the distances can recover in its eight steps. Every pose of a random rigid
/// motion of the scene is recovered exactly.
#[test]
fn p3p_is_exact_on_a_triangle_with_very_unequal_distances() {
    use planarpose::methods::p3p::p3p;
    let mut rng = rng("p3p_is_exact_on_a_triangle_with_very_unequal_distances");
    for _ in 0..200 {
        let far = rng.range(50.0, 200.0);
        // Camera-frame points: C near the centre, A and B far, the rays spread.
        let c_cam = Vector3::new(rng.range(-0.3, 0.3), rng.range(-0.3, 0.3), 1.0);
        let a_cam = Vector3::new(rng.range(0.5, 0.8), rng.range(-0.2, 0.2), 1.0) * far;
        let b_cam = Vector3::new(rng.range(-0.2, 0.2), rng.range(0.5, 0.8), 1.0)
            * (far * rng.range(0.8, 1.25));
        let r = random_rotation(&mut rng);
        let t = Vector3::new(rng.normal(), rng.normal(), rng.normal());
        // Model points X with R·X + t = camera point.
        let to_model = |xc: &Vector3<f64>| r.transpose() * (xc - t);
        let model = [to_model(&a_cam), to_model(&b_cam), to_model(&c_cam)];
        let poses = p3p(model, [a_cam, b_cam, c_cam]);
        let best = poses
            .iter()
            .map(|p| ((p.r - r).norm(), (p.t - t).norm() / far))
            .fold((f64::INFINITY, f64::INFINITY), |a, b| {
                if b.0 < a.0 {
                    b
                } else {
                    a
                }
            });
        assert!(
            best.0 < 1e-9 && best.1 < 1e-9,
            "far = {far}: best of {} poses off by {best:?}",
            poses.len()
        );
    }
}

/// GEOMREF refines both IPPE candidates and returns the second only when it ends in another
/// basin: where both refine to the same pose (a well-spread board, where the flipped
/// candidate is far worse), one candidate, never a duplicate pair.
#[test]
fn geomref_never_returns_the_same_pose_twice() {
    use planarpose::methods::{estimate, Method, MethodOptions};
    let mut rng = rng("geomref_never_returns_the_same_pose_twice");
    let camera = camera(false);
    let mut single = 0;
    for case in 0..60 {
        let (model, obs, _) = noisy_case(&mut rng, 30, &camera, 0.5);
        let obs = Observations::Pixels {
            camera: &camera,
            points: &obs,
        };
        let out = estimate(
            Method::Geomref,
            ModelPoints::Planar(&model),
            obs,
            &MethodOptions::default(),
        )
        .unwrap();
        if let [a, b] = &out[..] {
            let gap =
                a.pose.rotation_distance(&b.pose) + (a.pose.t - b.pose.t).norm() / a.pose.t.norm();
            assert!(gap > 1e-9, "case {case}: the same pose twice ({gap:e})");
        } else {
            single += 1;
        }
    }
    assert!(
        single >= 5,
        "only {single} of 60 cases refined both candidates to one pose"
    );
}

/// The four-point homography refuses a quad whose area is below 1e-14 of its squared extent,
/// in any unit: a 1 × ε rectangle at scales 10⁻³..10⁶ is refused at ε = 1e-16 and solved at
/// ε = 1e-12 (mapping the unit square's corners onto it).
#[test]
fn the_four_point_degeneracy_test_is_relative_to_the_quad_extent() {
    use planarpose::homography::four_point::unit_square_to_quad;
    for scale in [1e-3, 1.0, 1e3, 1e6] {
        // At the origin and 1000 widths away: the extent is the quad's own, not its position's.
        for offset in [0.0, 1000.0] {
            let quad = |eps: f64| {
                [(0.0, 0.0), (1.0, 0.0), (1.0, eps), (0.0, eps)]
                    .map(|(x, y)| Vector2::new((x + offset) * scale, (y - offset) * scale))
            };
            assert!(
                unit_square_to_quad(&quad(1e-16)).is_err(),
                "scale {scale}, offset {offset}: a 1 × 1e-16 rectangle was accepted"
            );
            let q = quad(1e-12);
            let h = unit_square_to_quad(&q).unwrap_or_else(|e| {
                panic!("scale {scale}, offset {offset}: a 1 × 1e-12 rectangle refused ({e})")
            });
            let corners = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)];
            for (corner, target) in corners.iter().zip(&q) {
                let mapped = apply(&h, &Vector2::new(corner.0, corner.1));
                assert!(
                    (mapped - target).norm() <= 1e-12 * scale * (1.0 + offset),
                    "scale {scale}, offset {offset}: {mapped} vs {target}"
                );
            }
        }
    }
}

/// Algorithm 2 refuses an expansion point that the homography sends to (or within rounding of)
/// the horizon: w = H₃·[u0, 1] against the magnitude of the terms of H·[u0, 1], whatever the
/// model unit (here u0 = (1000, 0.5), where the horizon test must weigh H₁₁·u0ₓ = 1000).
#[test]
fn algorithm_2_refuses_an_expansion_point_at_the_horizon() {
    use planarpose::ippe::solve_canonical_with_moments;
    let u0 = Vector2::new(1000.0, 0.5);
    let u = [
        Vector2::new(-1.0, -1.0),
        Vector2::new(1.0, -1.0),
        Vector2::new(1.0, 1.0),
        Vector2::new(-1.0, 1.0),
    ];
    let q = u.map(|x| x * 0.1);
    let run = |w_at_u0: f64| {
        // H = [[1, 0, 0], [0, 1, 0], [h, 0, 1]] with h·1000 + 1 = w.
        let h = Matrix3::new(
            1.0,
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
            (w_at_u0 - 1.0) / 1000.0,
            0.0,
            1.0,
        );
        solve_canonical_with_moments(&u, &q, &h, &u0, &Vector2::zeros(), 0.02)
    };
    for w in [0.0, 1e-13, 1e-10, -1e-10] {
        assert_eq!(
            run(w).err(),
            Some(planarpose::Error::DegenerateHomography),
            "w = {w:e}"
        );
    }
    assert_ne!(
        run(1e-3).err(),
        Some(planarpose::Error::DegenerateHomography)
    );
}

/// A triangle symmetric about the y axis on the plane z = 0: the apex at (0, `apex`) and the
/// other two corners of the unit equilateral triangle (equilateral for `apex` = 1).
fn axis_triangle(apex: f64) -> [Vector3<f64>; 3] {
    let a = std::f64::consts::TAU / 3.0;
    [
        Vector3::new(0.0, apex, 0.0),
        Vector3::new(a.sin(), a.cos(), 0.0),
        Vector3::new(-a.sin(), a.cos(), 0.0),
    ]
}

/// P3P on symmetric views — an equilateral or isosceles triangle seen head-on from its axis,
/// where the resultant's elimination is 0/0 at a double root — finds the true pose (it was
/// lost there: y came from rounding) and returns each pose once.
#[test]
fn p3p_returns_each_pose_once() {
    use planarpose::methods::p3p::p3p;
    let mut returned = 0;
    for (apex, depth) in [(1.0, 5.0), (1.0, 2.0), (1.3, 4.0), (0.8, 3.0), (1.0, 50.0)] {
        let model = axis_triangle(apex);
        let cam = model.map(|x| x + Vector3::new(0.0, 0.0, depth));
        let poses = p3p(model, cam);
        assert!(
            poses
                .iter()
                .any(|p| (p.r - Matrix3::identity()).norm() < 1e-9),
            "apex {apex}, depth {depth}: the true pose is missing"
        );
        for (i, p) in poses.iter().enumerate() {
            for q in &poses[..i] {
                let gap = (p.r - q.r).norm() + (p.t - q.t).norm() / p.t.norm();
                assert!(
                    gap > 1e-9,
                    "apex {apex}, depth {depth}: a pose twice ({gap:e})"
                );
            }
        }
        returned += poses.len();
    }
    assert!(returned >= 10, "{returned} poses in all");
}

/// The homography decompositions (HDZh, HDSt) put the plane in front whatever the sign of H: a
/// homography is defined up to scale, and −H (H₃₃ < 0) gives the same pose as H, with t_z > 0.
#[test]
fn homography_decompositions_do_not_depend_on_the_sign_of_h() {
    use planarpose::methods::{hd_sturm, hd_zhang};
    let mut rng = rng("homography_decompositions_do_not_depend_on_the_sign_of_h");
    for _ in 0..100 {
        let depth = rng.range(1.0, 10.0);
        let pose = facing_pose(&mut rng, depth, 60.0, 0.3);
        let r = pose.r;
        let h =
            Matrix3::from_columns(&[r.column(0).into_owned(), r.column(1).into_owned(), pose.t])
                * rng.range(0.1, 10.0);
        for (name, decompose) in [
            (
                "hd_zhang",
                hd_zhang::decompose as fn(&Matrix3<f64>) -> planarpose::Result<Pose>,
            ),
            ("hd_sturm", hd_sturm::decompose),
        ] {
            for sign in [1.0, -1.0] {
                let got = decompose(&(h * sign)).unwrap();
                assert!(
                    got.rotation_distance(&pose) < 1e-12
                        && (got.t - pose.t).norm() < 1e-12 * pose.t.norm(),
                    "{name}, sign {sign}: {got:?} against {pose:?}"
                );
            }
        }
    }
}

/// Spatial model points on the coordinate planes with an RMS spread of exactly 1, ½ or 2 (the
/// canonical frame's SVD works on the points divided by their spread): every pose exact.
#[test]
fn spatial_models_with_a_round_spread_are_exact() {
    use planarpose::{solve, SolveOptions};
    let mut rng = rng("spatial_models_with_a_round_spread_are_exact");
    let cam = camera(false);
    for spread in [1.0, 0.5, 2.0] {
        for axis in 0..3 {
            // A cross of four points at ±spread on the plane normal to `axis`.
            let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
            let mut model = [[0.0; 3]; 4];
            for (k, (a, b)) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)]
                .iter()
                .enumerate()
            {
                model[k][i] = a * spread;
                model[k][j] = b * spread;
            }
            let mut pose = facing_pose(&mut rng, 8.0 * spread, 40.0, 0.2);
            // facing_pose faces the z = 0 plane: turn the object so that this plane faces instead.
            let perm = Matrix3::from_fn(|r, c| if c == [i, j, axis][r] { 1.0 } else { 0.0 });
            let perm = if perm.determinant() < 0.0 {
                -perm
            } else {
                perm
            };
            pose = Pose::new(pose.r * perm, pose.t);
            let image = project_pixels(&pose, &model, &cam);
            let best = solve(
                ModelPoints::Spatial(&model),
                &image,
                &cam,
                &SolveOptions::default(),
            )
            .unwrap_or_else(|e| panic!("spread {spread}, axis {axis}: {e}"));
            let (rot, trans) = pose_error(&best.candidates[0].pose, &pose);
            assert!(
                rot < 1e-9 && trans < 1e-9,
                "spread {spread}, axis {axis}: off by {rot:e} rad, {trans:e}"
            );
        }
    }
}

/// The symmetric-transfer refinement weighs its model-plane residuals by (image spread / model
/// spread)², so it does not depend on the model's unit: on noisy data the same board in metres
/// and in millimetres refines to the same rotation and the same translation (in its unit).
#[test]
fn symmetric_transfer_refinement_does_not_depend_on_the_model_unit() {
    use planarpose::refine::{refine_canonical, refine_pose, RefineCost, RefineOptions};
    let mut rng = rng("symmetric_transfer_refinement_does_not_depend_on_the_model_unit");
    let camera = camera(false);
    let opts = RefineOptions::default().with_cost(RefineCost::SymmetricTransfer);
    for _ in 0..10 {
        let (model, obs, truth) = noisy_case(&mut rng, 12, &camera, 1.0);
        let mm: Vec<[f64; 2]> = model.iter().map(|p| [p[0] * 1e3, p[1] * 1e3]).collect();
        let obs_px = Observations::Pixels {
            camera: &camera,
            points: &obs,
        };
        let (m, _) = refine_pose(&truth, ModelPoints::Planar(&model), obs_px, &opts).unwrap();
        let start_mm = Pose::new(truth.r, truth.t * 1e3);
        let (k, _) = refine_pose(&start_mm, ModelPoints::Planar(&mm), obs_px, &opts).unwrap();
        assert!(m.rotation_distance(&k) < 1e-9, "{m:?} vs {k:?}");
        assert!(
            (m.t * 1e3 - k.t).norm() < 1e-9 * k.t.norm(),
            "{m:?} vs {k:?}"
        );
        // The refinement moved (noise): the test is not of the start.
        assert!(m.rotation_distance(&truth) > 1e-6);
        // The same through the canonical entry, on normalised points.
        let mut q = Vec::new();
        camera.normalize_all(&obs, &mut q).unwrap();
        let u: Vec<Vector2<f64>> = model.iter().map(|p| Vector2::new(p[0], p[1])).collect();
        let u_mm: Vec<Vector2<f64>> = u.iter().map(|p| p * 1e3).collect();
        let (a, _) = refine_canonical(&truth, &u, &q, &opts).unwrap();
        let (b, _) = refine_canonical(&start_mm, &u_mm, &q, &opts).unwrap();
        assert!(a.rotation_distance(&b) < 1e-9 && (a.t * 1e3 - b.t).norm() < 1e-9 * b.t.norm());
    }
}

/// Points that coincide to 1e-13 of their distance from the origin are coincident, not a tiny
/// board: planar and spatial models, at offsets 1e3..1e6 in any unit.
#[test]
fn points_coincident_far_from_the_origin_are_refused_as_coincident() {
    use planarpose::{solve, SolveOptions};
    let cam = camera(false);
    let image = [
        [300.0, 200.0],
        [340.0, 200.0],
        [340.0, 240.0],
        [300.0, 240.0],
    ];
    for offset in [1e3, 1e6] {
        let d = 1e-13 * offset;
        let planar =
            [[0.0, 0.0], [d, 0.0], [d, d], [0.0, d]].map(|p| [p[0] + offset, p[1] - offset]);
        let spatial = planar.map(|p| [p[0], p[1], 0.0]);
        for model in [ModelPoints::Planar(&planar), ModelPoints::Spatial(&spatial)] {
            assert_eq!(
                solve(model, &image, &cam, &SolveOptions::default()).err(),
                Some(planarpose::Error::CoincidentPoints),
                "offset {offset}"
            );
        }
    }
}

/// Every homography estimator refuses model (or image) points that coincide to 1e-15 of their
/// offset from the origin (their normalisation would divide by rounding), and accepts the
/// same model board 10⁴ times larger.
#[test]
fn homographies_refuse_model_points_coincident_far_from_the_origin() {
    let mut rng = rng("homographies_refuse_model_points_coincident_far_from_the_origin");
    let q: Vec<Vector2<f64>> = (0..8)
        .map(|_| Vector2::new(rng.range(-0.3, 0.3), rng.range(-0.3, 0.3)))
        .collect();
    let pattern: Vec<Vector2<f64>> = (0..8)
        .map(|_| Vector2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)))
        .collect();
    for offset in [1e3, 1e6] {
        let board = |size: f64| -> Vec<Vector2<f64>> {
            pattern
                .iter()
                .map(|p| Vector2::new(offset, -offset) + p * (size * offset))
                .collect()
        };
        for method in [
            HomographyMethod::Dlt,
            HomographyMethod::HarkerOLeary,
            HomographyMethod::Taubin,
        ] {
            assert_eq!(
                homography::estimate(method, &board(1e-15), &q).err(),
                Some(planarpose::Error::DegenerateHomography),
                "{method:?}, offset {offset}"
            );
            assert!(
                homography::estimate(method, &board(1e-11), &q).is_ok(),
                "{method:?}, offset {offset}"
            );
            // The same for the image points (isotropic normalisation).
            let unit: Vec<Vector2<f64>> = pattern.iter().map(|p| p * 0.5).collect();
            assert_eq!(
                homography::estimate(method, &unit, &board(1e-15)).err(),
                Some(planarpose::Error::DegenerateHomography),
                "{method:?}, image offset {offset}"
            );
        }
    }
}

/// P3P next to a symmetric view (the equilateral triangle on the axis, moved by 1e-9..1e-5):
/// the quartic has a near-double root there, whose value carries only half the digits; the
/// Newton polish of the three distances restores them, so the true pose is found to 1e-10.
#[test]
fn p3p_is_exact_next_to_a_symmetric_view() {
    use planarpose::methods::p3p::p3p;
    let model = axis_triangle(1.0);
    for offset in [1e-9, 1e-7, 1e-5] {
        for depth in [2.0, 5.0, 20.0] {
            let t = Vector3::new(offset, -0.5 * offset, depth);
            let cam = model.map(|x| x + t);
            let best = p3p(model, cam)
                .iter()
                .map(|p| (p.r - Matrix3::identity()).norm() + (p.t - t).norm() / depth)
                .fold(f64::INFINITY, f64::min);
            assert!(
                best < 1e-10,
                "offset {offset}, depth {depth}: best pose off by {best:e}"
            );
        }
    }
}
