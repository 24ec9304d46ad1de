//! Property tests: random inputs of every shape — n = 0..20, 2D and 3D model points, values from
//! 1e-300 to 1e300, NaN and ±inf — never panic and never hang, and any `Ok` has finite poses,
//! proper rotations, and an RMS that is finite, or +inf only with `in_front` false.
//!
//! proptest seeds are fixed (derived from each test's name with `SplitMix64::from_name`), so a
//! failure replays.

mod common;

use common::assert_candidate_sane;
use nalgebra::{Matrix2, Matrix3, Vector2};
use planarpose::methods::{estimate, Method, MethodOptions};
use planarpose::reprojection::Observations;
use planarpose::rng::SplitMix64;
use planarpose::{
    ippe, solve, solve_normalized, solve_square, solve_square_normalized, Camera, HomographyMethod,
    ModelPoints, Solution, SolveOptions,
};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

/// Any f64 a caller might pass: ordinary, tiny, huge, zero, NaN, ±inf.
fn any_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -2.0f64..2.0,
        2 => (-300i32..300, -1.0f64..1.0).prop_map(|(e, m)| m * 10f64.powi(e)),
        1 => Just(0.0),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
    ]
}

/// Mostly finite values at one random scale, so that many cases get past validation.
fn scaled_point<const D: usize>() -> impl Strategy<Value = [f64; D]> {
    prop::array::uniform::<_, D>(any_value())
}

fn points<const D: usize>(n: std::ops::Range<usize>) -> impl Strategy<Value = Vec<[f64; D]>> {
    prop_oneof![
        // Wild values.
        prop::collection::vec(scaled_point::<D>(), n.clone()),
        // Plausible values at a random scale, with the occasional non-finite entry.
        (
            prop::collection::vec(prop::array::uniform::<_, D>(-1.0f64..1.0), n),
            -300i32..300,
            0usize..40,
            any_value()
        )
            .prop_map(|(mut v, e, bad, x)| {
                let s = 10f64.powi(e);
                for p in &mut v {
                    for c in p.iter_mut() {
                        *c *= s;
                    }
                }
                if bad < v.len() && !x.is_finite() {
                    v[bad][0] = x;
                }
                v
            }),
    ]
}

fn runner(name: &str, cases: u32) -> TestRunner {
    let mut seed = [0u8; 32];
    let mut rng = SplitMix64::from_name(name);
    for chunk in seed.chunks_mut(8) {
        chunk.copy_from_slice(&rng.next_u64().to_le_bytes());
    }
    TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &seed),
    )
}

fn check_solution(sol: &Solution) {
    for c in &sol.candidates {
        assert_candidate_sane(c, "proptest");
        let r = &c.pose.r;
        let ortho = (r.transpose() * r - Matrix3::identity()).abs().max();
        assert!(ortho < 1e-9, "rotation not orthonormal: {ortho:e}");
        assert!(
            (r.determinant() - 1.0).abs() < 1e-9,
            "det {}",
            r.determinant()
        );
    }
    assert!(sol.candidates[0].rms <= sol.candidates[1].rms || sol.candidates[1].rms.is_nan());
}

fn camera_strategy() -> impl Strategy<Value = (Matrix3<f64>, Vec<f64>)> {
    let k = prop_oneof![
        3 => Just(Matrix3::new(800.0, 0.0, 320.0, 0.0, 780.0, 240.0, 0.0, 0.0, 1.0)),
        1 => prop::array::uniform9(any_value()).prop_map(|a| Matrix3::from_row_slice(&a)),
        1 => (any_value(), any_value(), any_value(), any_value(), any_value()).prop_map(
            |(fx, s, cx, fy, cy)| Matrix3::new(fx, s, cx, 0.0, fy, cy, 0.0, 0.0, 1.0)
        ),
    ];
    let d = prop_oneof![
        2 => Just(vec![]),
        2 => prop::collection::vec(-0.3f64..0.3, 5),
        1 => prop::collection::vec(any_value(), 0..16),
    ];
    (k, d)
}

#[test]
fn solve_normalized_never_panics() {
    let mut r = runner("solve_normalized_never_panics", 3000);
    let strat = (
        points::<2>(0..21),
        points::<3>(0..21),
        points::<2>(0..21),
        any::<bool>(),
        any::<bool>(),
    );
    r.run(&strat, |(m2, m3, img, use3d, dlt)| {
        let n = if use3d { m3.len() } else { m2.len() };
        // Half the cases with matching counts, so that they reach the numerics.
        let img: Vec<[f64; 2]> = if img.len() >= n && n % 2 == 0 {
            img[..n].to_vec()
        } else {
            img
        };
        let model = if use3d {
            ModelPoints::Spatial(&m3)
        } else {
            ModelPoints::Planar(&m2)
        };
        let opts = SolveOptions::default().with_homography(if dlt {
            HomographyMethod::Dlt
        } else {
            HomographyMethod::HarkerOLeary
        });
        if let Ok(sol) = solve_normalized(model, &img, &opts) {
            check_solution(&sol);
        }
        let mo = MethodOptions::default().with_homography(opts.homography);
        if let Ok(c) = estimate(Method::Ippe, model, Observations::Normalized(&img), &mo) {
            for cand in &c {
                assert_candidate_sane(cand, "estimate");
            }
        }
        Ok(())
    })
    .unwrap();
}

/// Matching counts and a plausible scene, perturbed: reaches the solver far more often.
#[test]
fn near_valid_scenes_never_panic() {
    let mut r = runner("near_valid_scenes_never_panic", 3000);
    let strat = (
        4usize..21,
        any::<u64>(),
        -300i32..300,
        -300i32..300,
        any::<bool>(),
        any_value(),
    );
    r.run(&strat, |(n, seed, em, ei, pixels, bad)| {
        let mut rng = SplitMix64::new(seed);
        let (sm, si) = (
            10f64.powi(em / 2),
            10f64.powi(if seed % 2 == 0 { ei } else { ei / 10 }),
        );
        let model: Vec<[f64; 2]> = (0..n)
            .map(|_| [rng.range(-1.0, 1.0) * sm, rng.range(-1.0, 1.0) * sm])
            .collect();
        let mut img: Vec<[f64; 2]> = (0..n)
            .map(|_| [rng.range(-1.0, 1.0) * si, rng.range(-1.0, 1.0) * si])
            .collect();
        if rng.uniform() < 0.2 {
            let k = rng.below(n);
            img[k][rng.below(2)] = bad;
        }
        if rng.uniform() < 0.2 {
            // Duplicate points, which makes subsets collinear or coincident.
            let (a, b) = (rng.below(n), rng.below(n));
            img[a] = img[b];
        }
        let opts = SolveOptions::default();
        let res = if pixels {
            let cam = Camera::new(
                Matrix3::new(800.0, 0.0, 320.0, 0.0, 780.0, 240.0, 0.0, 0.0, 1.0),
                &[-0.2, 0.05, 0.001, -0.001, 0.01],
            )
            .unwrap();
            solve(ModelPoints::Planar(&model), &img, &cam, &opts)
        } else {
            solve_normalized(ModelPoints::Planar(&model), &img, &opts)
        };
        if let Ok(sol) = res {
            check_solution(&sol);
        }
        Ok(())
    })
    .unwrap();
}

#[test]
fn solve_with_any_camera_never_panics() {
    let mut r = runner("solve_with_any_camera_never_panics", 2000);
    let strat = (points::<3>(0..21), points::<2>(0..21), camera_strategy());
    r.run(&strat, |(m3, px, (k, d))| {
        let n = m3.len().min(px.len());
        if let Ok(cam) = Camera::new(k, &d) {
            if let Ok(sol) = solve(
                ModelPoints::Spatial(&m3[..n]),
                &px[..n],
                &cam,
                &SolveOptions::default(),
            ) {
                check_solution(&sol);
            }
            let c4 = [px.first().copied().unwrap_or([1.0, 2.0]); 4];
            if let Ok(sol) = solve_square(&c4, 1.0, &cam) {
                check_solution(&sol);
            }
        }
        Ok(())
    })
    .unwrap();
}

#[test]
fn squares_never_panic() {
    let mut r = runner("squares_never_panic", 5000);
    let strat = (
        prop::array::uniform4(scaled_point::<2>()),
        any_value(),
        prop::array::uniform4(prop::array::uniform2(-1.0f64..1.0)),
        -300i32..300,
    );
    r.run(&strat, |(wild, side, plain, e)| {
        for c in [wild, plain.map(|p| p.map(|x| x * 10f64.powi(e / 2)))] {
            for s in [side, 1.0, side.abs()] {
                if let Ok(sol) = solve_square_normalized(&c, s) {
                    check_solution(&sol);
                }
            }
        }
        Ok(())
    })
    .unwrap();
}

#[test]
fn ippe_never_panics() {
    let mut r = runner("ippe_never_panics", 20000);
    let strat = (
        prop::array::uniform2(any_value()),
        prop::array::uniform4(any_value()),
    );
    r.run(&strat, |(v, j)| {
        let v = Vector2::new(v[0], v[1]);
        let j = Matrix2::new(j[0], j[1], j[2], j[3]);
        if let Ok(out) = ippe(&v, &j) {
            assert!(out.gamma > 0.0 && out.gamma.is_finite());
            for rot in [&out.r1, &out.r2] {
                assert!(rot.iter().all(|x| x.is_finite()), "v {v:?} J {j:?}");
                let ortho = (rot.transpose() * rot - Matrix3::identity()).abs().max();
                assert!(ortho < 1e-9, "v {v:?} J {j:?}: {ortho:e}");
            }
        }
        Ok(())
    })
    .unwrap();
}

#[test]
fn homography_estimators_never_panic() {
    let mut r = runner("homography_estimators_never_panic", 3000);
    let strat = (points::<2>(0..21), points::<2>(0..21));
    r.run(&strat, |(u, q)| {
        let u: Vec<Vector2<f64>> = u.iter().map(|p| Vector2::new(p[0], p[1])).collect();
        let q: Vec<Vector2<f64>> = q.iter().map(|p| Vector2::new(p[0], p[1])).collect();
        let n = u.len().min(q.len());
        for h in [
            HomographyMethod::HarkerOLeary,
            HomographyMethod::Dlt,
            HomographyMethod::FourPoint,
        ] {
            for (a, b) in [(&u[..], &q[..]), (&u[..n], &q[..n])] {
                if let Ok(hm) = planarpose::homography::estimate(h, a, b) {
                    assert!(hm.iter().all(|x| x.is_finite()));
                    assert_eq!(hm[(2, 2)], 1.0);
                }
            }
        }
        Ok(())
    })
    .unwrap();
}
