//! IPPE variants and homography decompositions: TAUB / MLGN / STGN homographies, HDZh, HDSt,
//! affine-camera IPPE, IPPE at the optimal u0, and GEOMREF refinement. Every case is seeded from
//! its test's name.

mod common;

use common::*;
use nalgebra::{Matrix3, Vector2, Vector3};
use planarpose::homography::{self, ml_gauss_newton, symmetric_transfer, HomographyMethod};
use planarpose::methods::{estimate, ippe_optimal_u0, Method, MethodOptions};
use planarpose::pose::{rvec_to_rotation, Candidate};
use planarpose::refine::{self, RefineCost, RefineOptions};
use planarpose::reprojection::Observations;
use planarpose::rng::SplitMix64;
use planarpose::{solve_normalized, Camera, Error, ModelPoints, Pose, SolveOptions};

/// A noise-free scene: model points on z = 0 (width `w`), their normalised images, the pose.
struct Scene {
    model: Vec<[f64; 2]>,
    image: Vec<[f64; 2]>,
    pose: Pose,
}

fn triangle_area(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs()
}

/// Uniform points (or four corners of the square then uniform points, §4.5.2) seen by a
/// camera at depth 1.5–6 widths, tilt ≤ 70°. Four uniform points are redrawn while a triple
/// of them is nearly collinear (area < 1% of the square's), where the homography itself is
/// ill-conditioned.
fn scene(rng: &mut SplitMix64, n: usize, corners: bool) -> Scene {
    let w = rng.range(0.5, 2.0);
    loop {
        let mut model = uniform_square_points(rng, n, w);
        if corners {
            let h = w / 2.0;
            for (i, c) in [[h, h], [h, -h], [-h, -h], [-h, h]].iter().enumerate() {
                model[i] = *c;
            }
        } else if n == 4 {
            let m = &model;
            let min_area = [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)]
                .iter()
                .map(|&(a, b, c)| triangle_area(m[a], m[b], m[c]))
                .fold(f64::INFINITY, f64::min);
            if min_area < 0.01 * w * w {
                continue;
            }
        }
        let depth = rng.range(1.5, 6.0) * w;
        let pose = facing_pose(rng, depth, 70.0, 0.3);
        let pts = lift(&model);
        if pts
            .iter()
            .any(|p| pose.transform(&Vector3::new(p[0], p[1], p[2])).z <= 0.0)
        {
            continue;
        }
        let image = project_normalized(&pose, &pts);
        return Scene { model, image, pose };
    }
}

fn add_noise(rng: &mut SplitMix64, pts: &[[f64; 2]], sigma: f64) -> Vec<[f64; 2]> {
    pts.iter()
        .map(|p| [p[0] + sigma * rng.normal(), p[1] + sigma * rng.normal()])
        .collect()
}

fn v2s(p: &[[f64; 2]]) -> Vec<Vector2<f64>> {
    p.iter().map(|x| v2(*x)).collect()
}

fn run(method: Method, h: HomographyMethod, s: &Scene) -> planarpose::Result<Vec<Candidate>> {
    let opts = MethodOptions::default().with_homography(h);
    estimate(
        method,
        ModelPoints::Planar(&s.model),
        Observations::Normalized(&s.image),
        &opts,
    )
}

/// Every exact method, with each homography estimator where it takes one.
fn exact_configurations(n: usize) -> Vec<(Method, HomographyMethod)> {
    let mut hs = vec![
        HomographyMethod::HarkerOLeary,
        HomographyMethod::Dlt,
        HomographyMethod::Taubin,
        HomographyMethod::MlGaussNewton,
        HomographyMethod::SymmetricTransfer,
    ];
    if n == 4 {
        hs.push(HomographyMethod::FourPoint);
    }
    let mut out = Vec::new();
    for &h in &hs {
        out.push((Method::Ippe, h));
        out.push((Method::HdZhang, h));
        out.push((Method::HdSturm, h));
    }
    out.push((Method::IppeOptimalU0, HomographyMethod::HarkerOLeary));
    out.push((Method::Geomref, HomographyMethod::HarkerOLeary));
    out
}

fn check_exact(layout_corners: bool, name: &str) {
    let mut rng = SplitMix64::from_name(name);
    let mut worst = (0.0f64, 0.0f64);
    for k in 0..1000 {
        let n = [4, 6, 10, 50][k % 4];
        let s = scene(&mut rng, n, layout_corners);
        for (m, h) in exact_configurations(n) {
            assert!(m.info().exact);
            let c = run(m, h, &s).unwrap_or_else(|e| panic!("{name} #{k} {m:?}/{h:?}: {e}"));
            let (er, et) = pose_error(&c[0].pose, &s.pose);
            worst = (worst.0.max(er), worst.1.max(et));
            assert!(
                er < 1e-8 && et < 1e-8,
                "{name} #{k} n={n} {m:?}/{h:?}: rotation {er:.3e} rad, translation {et:.3e}"
            );
        }
    }
    println!(
        "{name}: worst rotation {:.2e} rad, translation {:.2e}",
        worst.0, worst.1
    );
}

#[test]
fn exact_methods_recover_noise_free_poses_uniform_points() {
    check_exact(
        false,
        "exact_methods_recover_noise_free_poses_uniform_points",
    );
}

#[test]
fn exact_methods_recover_noise_free_poses_four_corners() {
    check_exact(true, "exact_methods_recover_noise_free_poses_four_corners");
}

#[test]
fn homography_names_round_trip() {
    for h in [
        HomographyMethod::Taubin,
        HomographyMethod::MlGaussNewton,
        HomographyMethod::SymmetricTransfer,
    ] {
        assert_eq!(HomographyMethod::from_name(h.name()), Ok(h));
    }
    for name in [
        "ippe",
        "hd_zhang",
        "hd_sturm",
        "ippe_paraperspective",
        "ippe_weak_perspective",
        "ippe_optimal_u0",
        "geomref",
    ] {
        assert_eq!(Method::from_name(name).unwrap().info().name, name);
    }
}

/// Central-difference Jacobian of `f` at parameter vector `x` (k parameters, 2 residuals).
fn central_difference<const K: usize>(
    x: &[f64; K],
    mut f: impl FnMut(&[f64; K]) -> Vector2<f64>,
) -> nalgebra::SMatrix<f64, 2, K> {
    let mut j = nalgebra::SMatrix::<f64, 2, K>::zeros();
    for i in 0..K {
        let h = 1e-6 * (1.0 + x[i].abs());
        let (mut xp, mut xm) = (*x, *x);
        xp[i] += h;
        xm[i] -= h;
        let d = (f(&xp) - f(&xm)) / (2.0 * h);
        j.set_column(i, &d);
    }
    j
}

fn assert_jacobian_close<const K: usize>(
    an: &nalgebra::SMatrix<f64, 2, K>,
    fd: &nalgebra::SMatrix<f64, 2, K>,
    what: &str,
) {
    let err = (an - fd).norm() / an.norm().max(1e-300);
    assert!(
        err < 1e-6,
        "{what}: relative Jacobian error {err:.3e}\n{an}\n{fd}"
    );
}

fn h_from(x: &[f64; 8]) -> Matrix3<f64> {
    Matrix3::new(x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], 1.0)
}

#[test]
fn homography_cost_jacobians_match_central_differences() {
    let mut rng = SplitMix64::from_name("homography_cost_jacobians_match_central_differences");
    for _ in 0..200 {
        let x: [f64; 8] = std::array::from_fn(|i| {
            let base = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0][i];
            base + rng.range(-0.3, 0.3)
        });
        let u = Vector2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
        let q = Vector2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
        let h = h_from(&x);
        let (_, an) = ml_gauss_newton::transfer_residual(&h, &u, &q).unwrap();
        let fd = central_difference(&x, |y| {
            ml_gauss_newton::transfer_residual(&h_from(y), &u, &q)
                .unwrap()
                .0
        });
        assert_jacobian_close(&an, &fd, "MLGN transfer residual");
        let (_, an) =
            symmetric_transfer::backward_residual(&h.try_inverse().unwrap(), &u, &q).unwrap();
        let fd = central_difference(&x, |y| {
            let hi = h_from(y).try_inverse().unwrap();
            symmetric_transfer::backward_residual(&hi, &u, &q)
                .unwrap()
                .0
        });
        assert_jacobian_close(&an, &fd, "STGN backward residual");
    }
}

fn perturbed(pose: &Pose, d: &[f64; 6]) -> Pose {
    Pose::new(
        pose.r * rvec_to_rotation(&Vector3::new(d[0], d[1], d[2])),
        pose.t + Vector3::new(d[3], d[4], d[5]),
    )
}

fn test_camera(distorted: bool) -> Camera {
    let k = Matrix3::new(800.0, 0.5, 320.0, 0.0, 790.0, 240.0, 0.0, 0.0, 1.0);
    let d: &[f64] = if distorted {
        &[-0.25, 0.08, 1e-3, -5e-4, 0.01]
    } else {
        &[]
    };
    Camera::new(k, d).unwrap()
}

#[test]
fn pose_cost_jacobians_match_central_differences() {
    let mut rng = SplitMix64::from_name("pose_cost_jacobians_match_central_differences");
    let cameras = [test_camera(false), test_camera(true)];
    for _ in 0..200 {
        let s = scene(&mut rng, 6, false);
        let pose = s.pose;
        let zero = [0.0; 6];
        for (i, m) in s.model.iter().enumerate() {
            let x = Vector3::new(m[0], m[1], 0.0);
            let q = v2(s.image[i]) + Vector2::new(1e-3, -2e-3);
            let (_, an) = refine::projection_residual(&pose, &x, &q, None).unwrap();
            let fd = central_difference(&zero, |d| {
                refine::projection_residual(&perturbed(&pose, d), &x, &q, None)
                    .unwrap()
                    .0
            });
            assert_jacobian_close(&an, &fd, "normalised projection residual");
            for cam in &cameras {
                let px = cam.denormalize(q);
                let (_, an) = refine::projection_residual(&pose, &x, &px, Some(cam)).unwrap();
                let fd = central_difference(&zero, |d| {
                    refine::projection_residual(&perturbed(&pose, d), &x, &px, Some(cam))
                        .unwrap()
                        .0
                });
                assert_jacobian_close(&an, &fd, "pixel projection residual");
            }
            let u = Vector2::new(m[0], m[1]);
            let (_, an) = refine::backprojection_residual(&pose, &u, &q).unwrap();
            let fd = central_difference(&zero, |d| {
                refine::backprojection_residual(&perturbed(&pose, d), &u, &q)
                    .unwrap()
                    .0
            });
            assert_jacobian_close(&an, &fd, "back-projection residual");
        }
    }
}

#[test]
fn mlgn_and_stgn_lower_their_costs_below_ho_on_noisy_data() {
    let mut rng = SplitMix64::from_name("mlgn_and_stgn_lower_their_costs_below_ho_on_noisy_data");
    let trials = 400;
    let (mut ml_better, mut st_better) = (0, 0);
    let mut mean_ratio = 0.0;
    for k in 0..trials {
        let n = 5 + k % 20;
        let s = scene(&mut rng, n, k % 2 == 0);
        let sigma = 2.0 / 800.0;
        let u = v2s(&s.model);
        let u: Vec<Vector2<f64>> = {
            let c = u.iter().sum::<Vector2<f64>>() / n as f64;
            u.iter().map(|p| p - c).collect()
        };
        let q = v2s(&add_noise(&mut rng, &s.image, sigma));
        let ho = homography::estimate(HomographyMethod::HarkerOLeary, &u, &q).unwrap();
        let ml = homography::estimate(HomographyMethod::MlGaussNewton, &u, &q).unwrap();
        let st = homography::estimate(HomographyMethod::SymmetricTransfer, &u, &q).unwrap();
        let (e_ho, e_ml) = (
            ml_gauss_newton::transfer_error(&ho, &u, &q),
            ml_gauss_newton::transfer_error(&ml, &u, &q),
        );
        assert!(
            e_ml <= e_ho * (1.0 + 1e-12),
            "#{k}: MLGN {e_ml:e} > HO {e_ho:e}"
        );
        if e_ml < e_ho * (1.0 - 1e-9) {
            ml_better += 1;
        }
        mean_ratio += e_ml / e_ho / trials as f64;
        let (s_ho, s_st) = (
            symmetric_transfer::symmetric_transfer_error(&ho, &u, &q),
            symmetric_transfer::symmetric_transfer_error(&st, &u, &q),
        );
        assert!(
            s_st <= s_ho * (1.0 + 1e-12),
            "#{k}: STGN {s_st:e} > HO {s_ho:e}"
        );
        if s_st < s_ho * (1.0 - 1e-9) {
            st_better += 1;
        }
    }
    println!("MLGN below HO in {ml_better}/{trials} (mean cost ratio {mean_ratio:.4}); STGN in {st_better}/{trials}");
    assert!(
        ml_better * 100 >= 95 * trials,
        "MLGN better in only {ml_better}/{trials}"
    );
    assert!(
        st_better * 100 >= 95 * trials,
        "STGN better in only {st_better}/{trials}"
    );
}

/// Reprojection sum of squares in normalised units.
fn normalised_cost(pose: &Pose, model: &[[f64; 2]], image: &[[f64; 2]]) -> f64 {
    model
        .iter()
        .zip(image)
        .map(|(m, q)| {
            let x = pose.transform(&Vector3::new(m[0], m[1], 0.0));
            (Vector2::new(x.x / x.z, x.y / x.z) - v2(*q)).norm_squared()
        })
        .sum()
}

#[test]
fn refinement_never_increases_its_cost() {
    let mut rng = SplitMix64::from_name("refinement_never_increases_its_cost");
    let cam = test_camera(true);
    let mut improved = 0;
    let trials = 300;
    for k in 0..trials {
        let n = 4 + k % 12;
        let s = scene(&mut rng, n, k % 3 == 0);
        let noisy = add_noise(&mut rng, &s.image, 1.5 / 800.0);
        let noisy_model = add_noise(&mut rng, &s.model, 0.01);
        let model = ModelPoints::Planar(&noisy_model);
        let obs = Observations::Normalized(&noisy);
        let px: Vec<[f64; 2]> = noisy
            .iter()
            .map(|p| {
                let d = cam.denormalize(v2(*p));
                [d.x, d.y]
            })
            .collect();
        let obs_px = Observations::Pixels {
            camera: &cam,
            points: &px,
        };
        let d: [f64; 6] = std::array::from_fn(|i| {
            rng.range(-0.05, 0.05) * if i < 3 { 1.0 } else { s.pose.t.norm() }
        });
        let starts = [s.pose, perturbed(&s.pose, &d)];
        for start in starts {
            for cost in [RefineCost::Reprojection, RefineCost::SymmetricTransfer] {
                let opts = RefineOptions::default().with_cost(cost);
                for o in [obs, obs_px] {
                    let (p, rep) = refine::refine_pose(&start, model, o, &opts).unwrap();
                    assert!(
                        rep.final_cost <= rep.initial_cost && rep.final_cost.is_finite(),
                        "#{k} {cost:?}: {} -> {}",
                        rep.initial_cost,
                        rep.final_cost
                    );
                    assert!(p.r.iter().chain(p.t.iter()).all(|x| x.is_finite()));
                    if rep.final_cost < rep.initial_cost {
                        improved += 1;
                    }
                }
            }
            // The reported cost is the reprojection sum of squares.
            let (p, rep) =
                refine::refine_pose(&start, model, obs, &RefineOptions::default()).unwrap();
            let before = normalised_cost(&start, &noisy_model, &noisy);
            let after = normalised_cost(&p, &noisy_model, &noisy);
            assert!((rep.initial_cost - before).abs() <= 1e-9 * before);
            assert!(after <= before * (1.0 + 1e-12));
        }
    }
    assert!(
        improved > trials * 6,
        "refinement improved only {improved} runs"
    );
}

#[test]
fn refinement_converges_to_the_exact_pose_without_noise() {
    let mut rng = SplitMix64::from_name("refinement_converges_to_the_exact_pose_without_noise");
    let cam = test_camera(true);
    for k in 0..300 {
        let s = scene(&mut rng, 4 + k % 8, k % 2 == 0);
        let d: [f64; 6] = std::array::from_fn(|i| {
            rng.range(-0.05, 0.05) * if i < 3 { 1.0 } else { s.pose.t.norm() }
        });
        let start = perturbed(&s.pose, &d);
        let px: Vec<[f64; 2]> = s
            .image
            .iter()
            .map(|p| {
                let d = cam.denormalize(v2(*p));
                [d.x, d.y]
            })
            .collect();
        for obs in [
            Observations::Normalized(&s.image),
            Observations::Pixels {
                camera: &cam,
                points: &px,
            },
        ] {
            for cost in [RefineCost::Reprojection, RefineCost::SymmetricTransfer] {
                let opts = RefineOptions::default().with_cost(cost);
                let (p, rep) =
                    refine::refine_pose(&start, ModelPoints::Planar(&s.model), obs, &opts).unwrap();
                let (er, et) = pose_error(&p, &s.pose);
                assert!(
                    er < 1e-8 && et < 1e-8,
                    "#{k} {cost:?}: rotation {er:e}, translation {et:e}, {rep:?}"
                );
            }
        }
    }
}

#[test]
fn solve_with_refine_lowers_the_best_rms_and_geomref_beats_ippe() {
    let mut rng =
        SplitMix64::from_name("solve_with_refine_lowers_the_best_rms_and_geomref_beats_ippe");
    for k in 0..300 {
        let s = scene(&mut rng, 4 + k % 20, k % 2 == 1);
        let noisy = add_noise(&mut rng, &s.image, 1.0 / 800.0);
        let model = ModelPoints::Planar(&s.model);
        let plain = solve_normalized(model, &noisy, &SolveOptions::default()).unwrap();
        let refined =
            solve_normalized(model, &noisy, &SolveOptions::default().with_refine(true)).unwrap();
        assert!(refined.candidates[0].rms <= refined.candidates[1].rms);
        assert!(refined.best().rms <= plain.best().rms, "#{k}");
        let g = estimate(
            Method::Geomref,
            model,
            Observations::Normalized(&noisy),
            &MethodOptions::default(),
        )
        .unwrap();
        assert!(g[0].rms <= plain.best().rms * (1.0 + 1e-12), "#{k}");
    }
}

/// Para-perspective image of the model: linearised projection at the centroid's position.
fn paraperspective_image(pose: &Pose, model: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let t = pose.t;
    let v = Vector2::new(t.x / t.z, t.y / t.z);
    model
        .iter()
        .map(|m| {
            let d = pose.r * Vector3::new(m[0], m[1], 0.0);
            let q = v + (Vector2::new(d.x, d.y) - v * d.z) / t.z;
            [q.x, q.y]
        })
        .collect()
}

/// Weak-perspective (scaled orthographic) image at the centroid's depth.
fn weak_perspective_image(pose: &Pose, model: &[[f64; 2]]) -> Vec<[f64; 2]> {
    model
        .iter()
        .map(|m| {
            let x = pose.transform(&Vector3::new(m[0], m[1], 0.0));
            [x.x / pose.t.z, x.y / pose.t.z]
        })
        .collect()
}

fn centred(model: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let n = model.len() as f64;
    let c = model
        .iter()
        .fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    model.iter().map(|p| [p[0] - c[0], p[1] - c[1]]).collect()
}

fn closest(c: &[Candidate], truth: &Pose) -> (f64, f64) {
    c.iter()
        .map(|c| pose_error(&c.pose, truth))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap()
}

#[test]
fn affine_ippe_is_exact_for_its_own_camera_model() {
    let mut rng = SplitMix64::from_name("affine_ippe_is_exact_for_its_own_camera_model");
    for k in 0..500 {
        let mut s = scene(&mut rng, 3 + k % 10, false);
        s.model = centred(&s.model);
        for (method, image) in [
            (
                Method::IppeParaperspective,
                paraperspective_image(&s.pose, &s.model),
            ),
            (
                Method::IppeWeakPerspective,
                weak_perspective_image(&s.pose, &s.model),
            ),
        ] {
            assert!(!method.info().exact);
            let c = estimate(
                method,
                ModelPoints::Planar(&s.model),
                Observations::Normalized(&image),
                &MethodOptions::default(),
            )
            .unwrap();
            let (er, et) = closest(&c, &s.pose);
            assert!(er < 1e-9 && et < 1e-9, "#{k} {method:?}: {er:e} {et:e}");
        }
    }
}

#[test]
fn affine_ippe_converges_to_the_perspective_pose_as_the_target_shrinks() {
    let mut rng = SplitMix64::from_name(
        "affine_ippe_converges_to_the_perspective_pose_as_the_target_shrinks",
    );
    let scales = [1.0, 0.1, 0.01, 0.001];
    // Para-perspective anywhere in the field of view; weak-perspective on the optical axis.
    for (method, fov) in [
        (Method::IppeParaperspective, 0.3),
        (Method::IppeWeakPerspective, 0.0),
    ] {
        let mut mean = [0.0; 4];
        for _ in 0..100 {
            let model = centred(&uniform_square_points(&mut rng, 8, 1.0));
            let pose = facing_pose(&mut rng, 3.0, 60.0, fov);
            for (i, &s) in scales.iter().enumerate() {
                let m: Vec<[f64; 2]> = model.iter().map(|p| [p[0] * s, p[1] * s]).collect();
                let image = project_normalized(&pose, &lift(&m));
                let c = estimate(
                    method,
                    ModelPoints::Planar(&m),
                    Observations::Normalized(&image),
                    &MethodOptions::default(),
                )
                .unwrap();
                mean[i] += closest(&c, &pose).0 / 100.0;
            }
        }
        println!("{method:?}: mean rotation error by scale {scales:?}: {mean:?}");
        for i in 1..4 {
            assert!(mean[i] < 0.2 * mean[i - 1], "{method:?}: {mean:?}");
        }
        assert!(mean[3] < 1e-3, "{method:?}: {mean:?}");
    }
}

/// `Σ_k ‖∂vec(J(u0))/∂q_k‖²` by central differences through the normalised DLT itself.
fn numerical_jacobian_uncertainty(
    u: &[Vector2<f64>],
    q: &[Vector2<f64>],
    u0: &Vector2<f64>,
) -> f64 {
    let jac = |q: &[Vector2<f64>]| {
        planarpose::ippe::jacobian(&homography::dlt::homography(u, q).unwrap(), u0)
    };
    let mut sum = 0.0;
    let mut qp = q.to_vec();
    for i in 0..q.len() {
        for c in 0..2 {
            let h = 1e-6;
            qp[i][c] = q[i][c] + h;
            let jp = jac(&qp);
            qp[i][c] = q[i][c] - h;
            let jm = jac(&qp);
            qp[i][c] = q[i][c];
            sum += ((jp - jm) / (2.0 * h)).norm_squared();
        }
    }
    sum
}

#[test]
fn optimal_u0_lowers_the_first_order_uncertainty_of_j() {
    let mut rng = SplitMix64::from_name("optimal_u0_lowers_the_first_order_uncertainty_of_j");
    let trials = 300;
    let mut lower = 0;
    let mut mean_ratio = 0.0;
    let mut worst_prop = 0.0f64;
    for k in 0..trials {
        let s = scene(&mut rng, 6 + k % 20, k % 2 == 0);
        let u = v2s(&centred(&s.model));
        let q = v2s(&project_normalized(&s.pose, &lift(&centred(&s.model))));
        let u0 = ippe_optimal_u0::optimal_u0(&u, &q).unwrap();
        let at_opt = ippe_optimal_u0::jacobian_uncertainty(&u, &q, &u0).unwrap();
        let at_centroid = ippe_optimal_u0::jacobian_uncertainty(&u, &q, &Vector2::zeros()).unwrap();
        assert!(at_opt.is_finite() && at_centroid.is_finite());
        if at_opt <= at_centroid * (1.0 + 1e-9) {
            lower += 1;
        }
        mean_ratio += at_opt / at_centroid / trials as f64;
        // The first-order propagation agrees with differentiating the DLT numerically
        // (up to the normalisation's constant factor s_u², which does not move the minimiser).
        if k % 10 == 0 {
            let su2 = 2.0 / (u.iter().map(|p| p.norm_squared()).sum::<f64>() / u.len() as f64);
            for p in [Vector2::zeros(), u0] {
                let an = ippe_optimal_u0::jacobian_uncertainty(&u, &q, &p).unwrap() * su2;
                let num = numerical_jacobian_uncertainty(&u, &q, &p);
                worst_prop = worst_prop.max((an - num).abs() / num);
            }
        }
    }
    println!(
        "optimal u0: uncertainty ≤ the centroid's in {lower}/{trials}, mean ratio {mean_ratio:.4}; \
         propagation vs numerical DLT: {worst_prop:.2e}"
    );
    assert_eq!(lower, trials);
    // Strictly lower on these scenes (measured 0.958): the centroid alone would pass the above.
    assert!(mean_ratio < 0.98, "mean ratio {mean_ratio}");
    assert!(worst_prop < 1e-4, "{worst_prop}");
}

fn assert_same_error(got: &planarpose::Result<Vec<Candidate>>, core: &Error, what: &str) {
    match (got, core) {
        (Err(Error::TooFewPoints { got: a, .. }), Error::TooFewPoints { got: b, .. }) => {
            assert_eq!(a, b, "{what}")
        }
        (Err(e), c) => assert_eq!(e, c, "{what}"),
        (Ok(_), c) => panic!("{what}: succeeded where the core fails with {c:?}"),
    }
}

#[test]
fn degenerate_inputs_give_the_cores_typed_errors() {
    let good_model = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.3]];
    let good_image = [
        [0.0, 0.0],
        [0.1, 0.0],
        [0.11, 0.1],
        [0.0, 0.09],
        [0.05, 0.03],
    ];
    let nan_image = {
        let mut g = good_image;
        g[2][1] = f64::NAN;
        g
    };
    let inf_model = {
        let mut g = good_model;
        g[3][0] = f64::INFINITY;
        g
    };
    let collinear = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0], [4.0, 4.0]];
    let coincident = [[1.0, 2.0]; 5];
    let coincident_image = [[0.1, 0.2]; 5];
    type Case<'a> = (&'a str, &'a [[f64; 2]], &'a [[f64; 2]]);
    let cases: Vec<Case> = vec![
        ("collinear model", &collinear, &good_image),
        ("coincident model", &coincident, &good_image),
        ("coincident image", &good_model, &coincident_image),
        ("non-finite image", &good_model, &nan_image),
        ("non-finite model", &inf_model, &good_image),
        ("too few points", &good_model[..2], &good_image[..2]),
        ("count mismatch", &good_model, &good_image[..4]),
    ];
    for (what, model, image) in cases {
        let core = solve_normalized(ModelPoints::Planar(model), image, &SolveOptions::default())
            .expect_err(what);
        for &m in Method::ALL {
            let got = estimate(
                m,
                ModelPoints::Planar(model),
                Observations::Normalized(image),
                &MethodOptions::default(),
            );
            assert_same_error(&got, &core, &format!("{what}, {m:?}"));
        }
        for h in [
            HomographyMethod::Taubin,
            HomographyMethod::MlGaussNewton,
            HomographyMethod::SymmetricTransfer,
        ] {
            let core_h = solve_normalized(
                ModelPoints::Planar(model),
                image,
                &SolveOptions::default().with_homography(h),
            );
            assert_eq!(core_h.err().as_ref(), Some(&core), "{what}, {h:?}");
        }
    }
    // Collinear image points of a valid model: whatever a method returns is finite.
    let line_image = [[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.3, 0.3], [0.15, 0.15]];
    for &m in Method::ALL {
        if let Ok(c) = estimate(
            m,
            ModelPoints::Planar(&good_model),
            Observations::Normalized(&line_image),
            &MethodOptions::default(),
        ) {
            for cand in &c {
                assert!(cand
                    .pose
                    .r
                    .iter()
                    .chain(cand.pose.t.iter())
                    .all(|x| x.is_finite()));
                assert!(!cand.rms.is_nan());
            }
        }
    }
}

#[test]
fn noisy_accuracy_follows_the_papers_ranking() {
    let mut rng = SplitMix64::from_name("noisy_accuracy_follows_the_papers_ranking");
    let configs = [
        (Method::Ippe, HomographyMethod::HarkerOLeary),
        (Method::Ippe, HomographyMethod::MlGaussNewton),
        (Method::IppeOptimalU0, HomographyMethod::HarkerOLeary),
        (Method::HdZhang, HomographyMethod::Dlt),
        (Method::HdSturm, HomographyMethod::Dlt),
        (Method::IppeParaperspective, HomographyMethod::HarkerOLeary),
        (Method::Geomref, HomographyMethod::HarkerOLeary),
    ];
    let trials = 500;
    let mut mean = [0.0f64; 7];
    for k in 0..trials {
        let mut s = scene(&mut rng, 8 + k % 8, false);
        s.image = add_noise(&mut rng, &s.image, 1.0 / 800.0);
        for (i, &(m, h)) in configs.iter().enumerate() {
            let c = run(m, h, &s).unwrap();
            // Mode 1: the lowest-RMS candidate is judged.
            mean[i] += pose_error(&c[0].pose, &s.pose).0.to_degrees() / trials as f64;
        }
    }
    for (i, (m, h)) in configs.iter().enumerate() {
        println!(
            "{:>24}+{:<5} mean rotation error {:.4}°",
            m.info().name,
            h.name(),
            mean[i]
        );
    }
    let [ippe, _, _, hdzh, hdst, _, geomref] = mean;
    assert!(ippe < hdzh && ippe < hdst, "{mean:?}");
    assert!(geomref <= ippe, "{mean:?}");
}
