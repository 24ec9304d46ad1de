//! The paper's theorems as properties of `ippe(v, J)` and of the pipeline (Collins & Bartoli,
//! IJCV 2014, §3.3–3.5), over random inputs seeded from the test names.
//!
//! * Theorem 3: for any v and J ≠ 0, γ exists, is unique and positive; γ = σ₁(A).
//! * Theorem 4 (Eq. 27): with n = [v; 1]/‖[v; 1]‖ and R_v any rotation taking e_z to n,
//!   R̃₂·[u; 0] = diag(1, 1, −1)·R̃₁·[u; 0], i.e. for every x on the plane z = 0
//!   R₂·x = R_v·diag(1, 1, −1)·R_vᵀ·R₁·x = (I − 2nnᵀ)·R₁·x: the two candidates are reflections
//!   of each other about the plane through the camera centre whose normal is the line of sight.
//! * Problem (16): both candidates satisfy γ·[I₂ | −v]·R₃₂ = J and R₃₂ᵀR₃₂ = I₂.
//! * γ is the inverse depth of u₀ (Eq. 15–16).
//! * Eq. (31) and Lemma 4: [vᵀ 1]·(r₁ × r₂) = det([I₂ | −v]·R₃₂) = det(J)/γ², so
//!   sign(det J) = sign([vᵀ 1]·r₃) for both candidates.
//! * Every rotation is proper: det +1 and orthonormal to 1e-12.

mod common;

use common::*;
use nalgebra::{Matrix2, Matrix3, Matrix3x2, Vector2, Vector3};
use planarpose::ippe::{jacobian, transfer};
use planarpose::methods::{estimate, Method, MethodOptions};
use planarpose::reprojection::Observations;
use planarpose::rng::SplitMix64;
use planarpose::{ippe, solve_normalized, ModelPoints, SolveOptions};

const CASES: usize = 20_000;

fn check_proper(r: &Matrix3<f64>, ctx: &str) {
    let ortho = (r.transpose() * r - Matrix3::identity()).abs().max();
    assert!(ortho < 1e-12, "{ctx}: RᵀR − I = {ortho:e}");
    assert!(
        (r.determinant() - 1.0).abs() < 1e-12,
        "{ctx}: det {}",
        r.determinant()
    );
}

/// A random J: full rank, rank 1, or tiny/huge in scale.
fn random_j(rng: &mut SplitMix64) -> Matrix2<f64> {
    let scale = 10f64.powf(rng.range(-6.0, 6.0));
    let m = Matrix2::new(rng.normal(), rng.normal(), rng.normal(), rng.normal()) * scale;
    match rng.below(4) {
        // Rank 1: the plane seen edge-on.
        0 => {
            let a = Vector2::new(rng.normal(), rng.normal());
            let b = Vector2::new(rng.normal(), rng.normal());
            a * b.transpose() * scale
        }
        // A scaled rotation or reflection (the tangential, unique-solution case when v = 0).
        1 => {
            let th = rng.range(0.0, 6.3);
            let (s, c) = th.sin_cos();
            let sign = if rng.uniform() < 0.5 { 1.0 } else { -1.0 };
            Matrix2::new(c, -s * sign, s, c * sign) * scale
        }
        _ => m,
    }
}

fn random_v(rng: &mut SplitMix64) -> Vector2<f64> {
    match rng.below(5) {
        0 => Vector2::zeros(),
        1 => Vector2::new(rng.normal(), rng.normal()) * 30.0,
        _ => Vector2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)),
    }
}

fn r32(r: &Matrix3<f64>) -> Matrix3x2<f64> {
    r.fixed_view::<3, 2>(0, 0).into_owned()
}

#[test]
fn ippe_always_returns_two_proper_rotations_solving_problem_16() {
    let name = "ippe_always_returns_two_proper_rotations_solving_problem_16";
    let mut rng = rng(name);
    let mut worst = 0.0f64;
    for i in 0..CASES {
        let v = random_v(&mut rng);
        let j = random_j(&mut rng);
        let ctx = format!("{name} {i} v={v:?} J={j:?}");
        let out = ippe(&v, &j).unwrap_or_else(|e| panic!("{ctx}: {e}"));
        assert!(
            out.gamma > 0.0 && out.gamma.is_finite(),
            "{ctx}: γ = {}",
            out.gamma
        );
        // Theorem 3: γ = σ₁(A) is unique; A = B⁻¹J with B = [I | −v]·R_v.
        let proj = Matrix3x2::new(1.0, 0.0, 0.0, 1.0, -v.x, -v.y).transpose();
        for r in [&out.r1, &out.r2] {
            check_proper(r, &ctx);
            let lhs = proj * r32(r) * out.gamma;
            let err = (lhs - j).abs().max() / j.abs().max();
            // The constraint's conditioning grows with ‖[v; 1]‖.
            let tol = 1e-13 * (1.0 + v.norm_squared());
            assert!(err < tol, "{ctx}: γ[I|−v]R₃₂ − J = {err:e} (relative)");
            worst = worst.max(err / (1.0 + v.norm_squared()));
        }
    }
    eprintln!("{name}: worst ‖γ[I|−v]R₃₂ − J‖/‖J‖/(1+‖v‖²) = {worst:.2e}");
}

#[test]
fn theorem_4_candidates_are_reflections_about_the_line_of_sight() {
    let name = "theorem_4_candidates_are_reflections_about_the_line_of_sight";
    let mut rng = rng(name);
    let mut worst = 0.0f64;
    for i in 0..CASES {
        let v = random_v(&mut rng);
        let j = random_j(&mut rng);
        let ctx = format!("{name} {i}");
        let out = ippe(&v, &j).unwrap();
        let n = Vector3::new(v.x, v.y, 1.0).normalize();
        let reflect = Matrix3::identity() - n * n.transpose() * 2.0;
        // R₂·x = (I − 2nnᵀ)·R₁·x for x = e₁, e₂ (the plane z = 0).
        let diff = (r32(&out.r2) - reflect * r32(&out.r1)).abs().max();
        assert!(
            diff < 1e-12 * (1.0 + v.norm()),
            "{ctx}: Theorem 4 off by {diff:e}"
        );
        // The same through R_v·diag(1, 1, −1)·R_vᵀ with the R_v of Eq. (23).
        let rv = planarpose::plane::rotation_z_to(&n);
        let reflect2 = rv * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0)) * rv.transpose();
        let diff2 = (r32(&out.r2) - reflect2 * r32(&out.r1)).abs().max();
        assert!(
            diff2 < 1e-12 * (1.0 + v.norm()),
            "{ctx}: via R_v off by {diff2:e}"
        );
        worst = worst.max(diff.max(diff2));
        // The unique-solution case: J a scaled rotation at v = 0 (plane tangential to a sphere
        // about the camera centre) gives R₁ = R₂.
        if v == Vector2::zeros()
            && (j[(0, 0)] - j[(1, 1)]).abs() + (j[(0, 1)] + j[(1, 0)]).abs() == 0.0
        {
            let d = (out.r1 - out.r2).abs().max();
            assert!(
                d < 1e-12,
                "{ctx}: tangential case gives two different rotations ({d:e})"
            );
        }
    }
    eprintln!("{name}: worst deviation {worst:.2e}");
}

#[test]
fn eq_31_sign_of_det_j_is_the_front_facing_sign_of_both_candidates() {
    let name = "eq_31_sign_of_det_j_is_the_front_facing_sign_of_both_candidates";
    let mut rng = rng(name);
    let mut checked_signs = [0usize; 2];
    for i in 0..CASES {
        let v = random_v(&mut rng);
        let j = random_j(&mut rng);
        let out = ippe(&v, &j).unwrap();
        let det_j = j.determinant();
        let los = Vector3::new(v.x, v.y, 1.0);
        for r in [&out.r1, &out.r2] {
            let r3 = r.column(0).cross(&r.column(1));
            let lhs = los.dot(&r3);
            let rhs = det_j / (out.gamma * out.gamma);
            // Relative to the largest term of the product (‖[v; 1]‖ times unit vectors).
            let scale = los.norm() * (1.0 + los.norm());
            assert!(
                (lhs - rhs).abs() < 1e-12 * scale,
                "{name} {i}: [vᵀ 1]·r₃ = {lhs:e} but det(J)/γ² = {rhs:e}"
            );
            if rhs.abs() > 1e-9 * scale {
                assert_eq!(lhs > 0.0, det_j > 0.0, "{name} {i}: sign differs");
                checked_signs[(det_j > 0.0) as usize] += 1;
            }
        }
    }
    // Both signs occur (J with either orientation), so the property was tested both ways.
    assert!(
        checked_signs[0] > 1000 && checked_signs[1] > 1000,
        "{checked_signs:?}"
    );
}

/// γ is the inverse depth of u₀ and one candidate is the true rotation, from the exact (v, J) of
/// a true pose; through the pipeline, the true candidate puts the centroid at depth 1/γ.
#[test]
fn gamma_is_the_inverse_depth_of_the_centroid() {
    let name = "gamma_is_the_inverse_depth_of_the_centroid";
    let mut rng = rng(name);
    let mut worst = (0.0f64, 0.0f64);
    for i in 0..CASES {
        let spec = SceneSpec {
            either_side: true,
            ..SceneSpec::new(10)
        };
        let scene = random_scene(&mut rng, &spec);
        // Canonical frame = object frame for Z0 scenes, the centroid being ~0; take u₀ anywhere.
        let u0 = Vector2::new(rng.range(-0.3, 0.3), rng.range(-0.3, 0.3));
        let (r, t) = (scene.pose.r, scene.pose.t);
        let h = Matrix3::new(
            r[(0, 0)],
            r[(0, 1)],
            t.x,
            r[(1, 0)],
            r[(1, 1)],
            t.y,
            r[(2, 0)],
            r[(2, 1)],
            t.z,
        );
        let x0 = scene.pose.transform(&Vector3::new(u0.x, u0.y, 0.0));
        let out = ippe(&transfer(&h, &u0), &jacobian(&h, &u0)).unwrap();
        let eg = (out.gamma * x0.z - 1.0).abs();
        assert!(eg < 1e-12, "{name} {i}: γ·depth(u₀) − 1 = {eg:e}");
        let er = angle_between(&out.r1, &r).min(angle_between(&out.r2, &r));
        assert!(
            er < 1e-9,
            "{name} {i}: neither rotation is the true one ({er:e})"
        );
        worst = (worst.0.max(eg), worst.1.max(er));

        // Through the pipeline: the centroid of the model points is at depth 1/γ under the
        // true candidate.
        let m: Vec<[f64; 2]> = scene.object.iter().map(|p| [p[0], p[1]]).collect();
        let sol = solve_normalized(
            ModelPoints::Planar(&m),
            &scene.image,
            &SolveOptions::default(),
        )
        .unwrap();
        let n = m.len() as f64;
        let c = m.iter().fold(Vector3::zeros(), |a, p| {
            a + Vector3::new(p[0], p[1], 0.0) / n
        });
        let best = &sol.best().pose;
        let xc = best.transform(&c);
        let hc = Matrix3::new(
            r[(0, 0)],
            r[(0, 1)],
            scene.pose.transform(&c).x,
            r[(1, 0)],
            r[(1, 1)],
            scene.pose.transform(&c).y,
            r[(2, 0)],
            r[(2, 1)],
            scene.pose.transform(&c).z,
        );
        let g = ippe(
            &transfer(&hc, &Vector2::zeros()),
            &jacobian(&hc, &Vector2::zeros()),
        )
        .unwrap()
        .gamma;
        assert!(
            (g * xc.z - 1.0).abs() < 1e-9,
            "{name} {i}: pipeline centroid depth"
        );
    }
    eprintln!(
        "{name}: worst |γ·depth − 1| {:.2e}, worst rotation {:.2e}",
        worst.0, worst.1
    );
}

/// Every solve returns exactly two candidates, sorted by RMS, both proper; the method-family
/// entry point reports the same two.
#[test]
fn always_two_candidates_sorted_and_proper() {
    let name = "always_two_candidates_sorted_and_proper";
    let mut rng = rng(name);
    for i in 0..2_000 {
        let spec = SceneSpec {
            embedding: Embedding::Arbitrary,
            either_side: true,
            ..SceneSpec::new(4 + rng.below(30))
        };
        let scene = random_scene(&mut rng, &spec);
        // Some noise, so the two candidates generally differ in RMS.
        let noisy: Vec<[f64; 2]> = scene
            .image
            .iter()
            .map(|p| [p[0] + 1e-3 * rng.normal(), p[1] + 1e-3 * rng.normal()])
            .collect();
        let sol = solve_normalized(
            ModelPoints::Spatial(&scene.object),
            &noisy,
            &SolveOptions::default(),
        )
        .unwrap();
        let ctx = format!("{name} {i}");
        assert_proper(&sol, &ctx);
        assert!(
            sol.candidates[0].rms <= sol.candidates[1].rms,
            "{ctx}: not sorted"
        );
        assert!(sol.ambiguity() >= 1.0, "{ctx}");
        let fam = estimate(
            Method::Ippe,
            ModelPoints::Spatial(&scene.object),
            Observations::Normalized(&noisy),
            &MethodOptions::default(),
        )
        .unwrap();
        assert_eq!(fam.len(), 2, "{ctx}");
        for (a, b) in fam.iter().zip(&sol.candidates) {
            assert!(
                (a.pose.r - b.pose.r).abs().max() < 1e-12,
                "{ctx}: method family differs"
            );
            assert!((a.rms - b.rms).abs() <= 1e-12 * b.rms.max(1e-300), "{ctx}");
        }
    }
}
