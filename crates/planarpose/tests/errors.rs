//! Every bad input gives its documented error (src/error.rs), through every entry point.

mod common;

use common::*;
use nalgebra::{Matrix2, Matrix3, Vector2};
use planarpose::methods::{estimate, Method, MethodOptions};
use planarpose::reprojection::Observations;
use planarpose::{
    ippe, solve, solve_normalized, solve_square, solve_square_normalized, Camera, Error,
    HomographyMethod, ModelPoints, Result, Solution, SolveOptions,
};

const METHODS: [HomographyMethod; 2] = [HomographyMethod::HarkerOLeary, HomographyMethod::Dlt];

fn opts(h: HomographyMethod) -> SolveOptions {
    SolveOptions::default().with_homography(h)
}

/// Model points, normalised image points, pixel image points, and the camera.
type Scene = (Vec<[f64; 2]>, Vec<[f64; 2]>, Vec<[f64; 2]>, Camera);

/// A valid scene: 8 points on z = 0 seen at a generic pose, normalised and in pixels.
fn scene(name: &str) -> Scene {
    let mut rng = rng(name);
    let s = random_scene(&mut rng, &SceneSpec::new(8));
    let m: Vec<[f64; 2]> = s.object.iter().map(|p| [p[0], p[1]]).collect();
    let cam = camera(false);
    let px = project_pixels(&s.pose, &s.object, &cam);
    (m, s.image, px, cam)
}

/// Runs the three point-set entry points (normalised, pixels, method family) for both
/// homography methods and asserts they all give `want`.
fn all_entry_points(
    model: ModelPoints<'_>,
    image_norm: &[[f64; 2]],
    image_px: &[[f64; 2]],
    cam: &Camera,
    want: &dyn Fn(&Error) -> bool,
    ctx: &str,
) {
    for h in METHODS {
        let results: [(&str, Result<Solution>); 2] = [
            (
                "solve_normalized",
                solve_normalized(model, image_norm, &opts(h)),
            ),
            ("solve", solve(model, image_px, cam, &opts(h))),
        ];
        for (what, r) in results {
            match r {
                Err(e) if want(&e) => {}
                other => panic!("{ctx}: {what} with {h:?} gave {other:?}"),
            }
        }
        let mo = MethodOptions::default().with_homography(h);
        match estimate(
            Method::Ippe,
            model,
            Observations::Normalized(image_norm),
            &mo,
        ) {
            Err(e) if want(&e) => {}
            other => panic!("{ctx}: methods::estimate with {h:?} gave {other:?}"),
        }
    }
}

#[test]
fn fewer_than_four_points() {
    let (m, q, px, cam) = scene("fewer_than_four_points");
    for n in 0..4 {
        let want = move |e: &Error| *e == Error::TooFewPoints { needed: 4, got: n };
        all_entry_points(
            ModelPoints::Planar(&m[..n]),
            &q[..n],
            &px[..n],
            &cam,
            &want,
            &format!("n = {n}"),
        );
        let m3 = lift(&m[..n]);
        all_entry_points(
            ModelPoints::Spatial(&m3),
            &q[..n],
            &px[..n],
            &cam,
            &want,
            "3d",
        );
    }
}

#[test]
fn different_counts() {
    let (m, q, px, cam) = scene("different_counts");
    let want = |e: &Error| {
        *e == Error::CountMismatch {
            object: 8,
            image: 7,
        }
    };
    all_entry_points(
        ModelPoints::Planar(&m),
        &q[..7],
        &px[..7],
        &cam,
        &want,
        "8 vs 7",
    );
    let want = |e: &Error| {
        *e == Error::CountMismatch {
            object: 5,
            image: 8,
        }
    };
    all_entry_points(ModelPoints::Planar(&m[..5]), &q, &px, &cam, &want, "5 vs 8");
    // Homography estimators directly.
    let u: Vec<Vector2<f64>> = m.iter().map(|p| v2(*p)).collect();
    let qq: Vec<Vector2<f64>> = q.iter().map(|p| v2(*p)).collect();
    for h in METHODS {
        assert_eq!(
            planarpose::homography::estimate(h, &u, &qq[..6]),
            Err(Error::CountMismatch {
                object: 8,
                image: 6
            })
        );
    }
}

#[test]
fn non_finite_object_and_image_points() {
    let (m, q, px, cam) = scene("non_finite_object_and_image_points");
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for index in [0, 3, 7] {
            for coord in 0..2 {
                let mut mb = m.clone();
                mb[index][coord] = bad;
                let want = move |e: &Error| {
                    *e == Error::NonFinite {
                        what: "object_points",
                        index,
                    }
                };
                all_entry_points(ModelPoints::Planar(&mb), &q, &px, &cam, &want, "object");
                let mut m3 = lift(&m);
                m3[index][2] = bad;
                all_entry_points(ModelPoints::Spatial(&m3), &q, &px, &cam, &want, "object z");

                let mut qb = q.clone();
                qb[index][coord] = bad;
                let mut pb = px.clone();
                pb[index][coord] = bad;
                let want = move |e: &Error| {
                    *e == Error::NonFinite {
                        what: "image_points",
                        index,
                    }
                };
                all_entry_points(ModelPoints::Planar(&m), &qb, &pb, &cam, &want, "image");
            }
        }
    }
}

#[test]
fn non_finite_camera_and_distortion() {
    let k = camera(false).k;
    for bad in [f64::NAN, f64::INFINITY] {
        for (r, c) in [(0, 0), (0, 2), (1, 1), (1, 2), (2, 2), (0, 1)] {
            let mut kb = k;
            kb[(r, c)] = bad;
            assert_eq!(
                Camera::new(kb, &[]),
                Err(Error::NonFinite {
                    what: "camera_matrix",
                    index: r
                }),
                "K[{r},{c}] = {bad}"
            );
        }
        for len in [4usize, 5, 8, 12, 14] {
            for index in 0..len {
                let mut d = vec![0.0; len];
                d[index] = bad;
                assert_eq!(
                    Camera::new(k, &d),
                    Err(Error::NonFinite {
                        what: "dist_coeffs",
                        index
                    }),
                    "len {len} index {index}"
                );
            }
        }
    }
    // The message names what the index counts.
    let mut kb = k;
    kb[(1, 2)] = f64::NAN;
    assert_eq!(
        Camera::new(kb, &[]).unwrap_err().to_string(),
        "camera_matrix contains a non-finite value (NaN or inf) at row 1"
    );
    assert_eq!(
        Camera::new(k, &[0.0, 0.0, f64::INFINITY, 0.0])
            .unwrap_err()
            .to_string(),
        "dist_coeffs contains a non-finite value (NaN or inf) at entry 2"
    );
    let image = Error::NonFinite {
        what: "image_points",
        index: 3,
    };
    assert_eq!(
        image.to_string(),
        "image_points contains a non-finite value (NaN or inf) at point 3"
    );
}

#[test]
fn wrong_distortion_length() {
    let k = camera(false).k;
    for len in [1usize, 2, 3, 6, 7, 9, 10, 11, 13, 15, 20] {
        assert_eq!(
            Camera::new(k, &vec![0.01; len]),
            Err(Error::InvalidDistortion { len })
        );
    }
    for len in [0usize, 4, 5, 8, 12, 14] {
        assert!(Camera::new(k, &vec![0.0; len]).is_ok(), "len {len}");
    }
}

#[test]
fn singular_or_malformed_camera_matrix() {
    let good = camera(false).k;
    let cases: Vec<Matrix3<f64>> = vec![
        Matrix3::new(0.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0), // fx = 0
        Matrix3::new(800.0, 0.0, 320.0, 0.0, 0.0, 240.0, 0.0, 0.0, 1.0), // fy = 0
        Matrix3::zeros(),
        Matrix3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 0.0), // K22 = 0
        Matrix3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 2.0), // K22 = 2
        Matrix3::new(800.0, 0.0, 320.0, 1.0, 800.0, 240.0, 0.0, 0.0, 1.0), // not triangular
        Matrix3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.1, 0.0, 1.0),
        Matrix3::new(1e-300, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0), // numerically singular
        Matrix3::new(800.0, 1e20, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0),
    ];
    for k in cases {
        assert!(
            matches!(Camera::new(k, &[]), Err(Error::InvalidCameraMatrix(_))),
            "K = {k} gave {:?}",
            Camera::new(k, &[])
        );
    }
    // Each refusal says which rule the matrix breaks.
    let reason = |k: Matrix3<f64>| match Camera::new(k, &[]) {
        Err(Error::InvalidCameraMatrix(why)) => why,
        other => panic!("K = {k} gave {other:?}"),
    };
    for k in [
        Matrix3::new(0.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0),
        Matrix3::new(800.0, 0.0, 320.0, 0.0, 0.0, 240.0, 0.0, 0.0, 1.0),
    ] {
        assert_eq!(reason(k), "fx and fy must be non-zero (singular matrix)");
    }
    for (i, j) in [(1, 0), (2, 0), (2, 1)] {
        let mut k = good;
        k[(i, j)] = 0.5;
        assert_eq!(
            reason(k),
            "its bottom-left entries must be zero (upper triangular)",
            "K[{i},{j}]"
        );
    }
    assert_eq!(
        reason(Matrix3::new(
            1e-300, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0
        )),
        "it is numerically singular"
    );
    assert!(Camera::new(good, &[]).is_ok());
    // Negative focal lengths (flipped axes) are invertible and accepted.
    assert!(Camera::new(
        Matrix3::new(-800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0),
        &[]
    )
    .is_ok());
}

#[test]
fn collinear_and_coincident_model_points() {
    let (_, q, px, cam) = scene("collinear_and_coincident_model_points");
    let n = q.len();
    for scale in [1e-3, 1.0, 1e3] {
        let line: Vec<[f64; 2]> = (0..n)
            .map(|i| [scale * (0.3 + i as f64), scale * (2.0 * i as f64 - 1.0)])
            .collect();
        let want = |e: &Error| *e == Error::CollinearPoints;
        all_entry_points(ModelPoints::Planar(&line), &q, &px, &cam, &want, "line");
        // A line in 3D, off the z = 0 plane.
        let line3: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                let s = i as f64 * scale;
                [1.0 + s, 2.0 - 2.0 * s, 0.5 + 3.0 * s]
            })
            .collect();
        all_entry_points(
            ModelPoints::Spatial(&line3),
            &q,
            &px,
            &cam,
            &want,
            "3d line",
        );
        // Collinear to within rounding.
        let nearly: Vec<[f64; 2]> = line
            .iter()
            .enumerate()
            .map(|(i, p)| [p[0], p[1] * (1.0 + 1e-15 * (i % 2) as f64)])
            .collect();
        all_entry_points(
            ModelPoints::Planar(&nearly),
            &q,
            &px,
            &cam,
            &want,
            "nearly line",
        );

        let same = vec![[scale * 1.5, -scale * 2.0]; n];
        let want = |e: &Error| *e == Error::CoincidentPoints;
        all_entry_points(
            ModelPoints::Planar(&same),
            &q,
            &px,
            &cam,
            &want,
            "coincident",
        );
        let same3 = vec![[scale, 2.0 * scale, 3.0 * scale]; n];
        all_entry_points(
            ModelPoints::Spatial(&same3),
            &q,
            &px,
            &cam,
            &want,
            "coincident 3d",
        );
        // Coincident to within rounding of a large offset.
        let near: Vec<[f64; 2]> = (0..n)
            .map(|i| [1e6 * scale * (1.0 + 1e-15 * i as f64), 1e6 * scale])
            .collect();
        all_entry_points(
            ModelPoints::Planar(&near),
            &q,
            &px,
            &cam,
            &want,
            "near coincident",
        );
    }
}

/// Off-plane points beyond the tolerance give NotPlanar with the same relative deviation at
/// mm, m and km scale; within it they solve.
#[test]
fn model_points_off_a_plane() {
    let name = "model_points_off_a_plane";
    let mut rng = rng(name);
    let spec = SceneSpec {
        embedding: Embedding::Arbitrary,
        ..SceneSpec::new(9)
    };
    let s = random_scene(&mut rng, &spec);
    let normal = s.pose.r.transpose().column(2).into_owned(); // any fixed direction will do
    let cam = camera(false);
    let px = project_pixels(&s.pose, &s.object, &cam);
    let mut deviations = Vec::new();
    for unit in [1e3, 1.0, 1e-3] {
        let mut bumped: Vec<[f64; 3]> = s
            .object
            .iter()
            .map(|p| [p[0] * unit, p[1] * unit, p[2] * unit])
            .collect();
        // Move one point off the plane by 2e-2 of the target size (the default tolerance is
        // 1e-3 of the in-plane spread since issue 8, which accepts measured boards).
        let d = normal * 2e-2 * unit;
        bumped[4] = [bumped[4][0] + d.x, bumped[4][1] + d.y, bumped[4][2] + d.z];
        let mut got = None;
        let want =
            |e: &Error| matches!(e, Error::NotPlanar { tolerance, .. } if *tolerance == 1e-3);
        all_entry_points(
            ModelPoints::Spatial(&bumped),
            &s.image,
            &px,
            &cam,
            &want,
            "off plane",
        );
        if let Err(Error::NotPlanar { deviation, .. }) = solve_normalized(
            ModelPoints::Spatial(&bumped),
            &s.image,
            &SolveOptions::default(),
        ) {
            got = Some(deviation);
        }
        deviations.push(got.unwrap());
        // Within a looser tolerance the same points solve.
        let loose = SolveOptions::default().with_plane_tolerance(1e-1);
        assert!(solve_normalized(ModelPoints::Spatial(&bumped), &s.image, &loose).is_ok());
        // And 1e-9 of the size off the plane is within the default tolerance.
        let mut tiny: Vec<[f64; 3]> = s
            .object
            .iter()
            .map(|p| [p[0] * unit, p[1] * unit, p[2] * unit])
            .collect();
        let d = normal * 1e-9 * unit;
        tiny[4] = [tiny[4][0] + d.x, tiny[4][1] + d.y, tiny[4][2] + d.z];
        assert!(
            solve_normalized(
                ModelPoints::Spatial(&tiny),
                &s.image,
                &SolveOptions::default()
            )
            .is_ok(),
            "unit {unit}"
        );
    }
    // The deviation is relative: the same at every unit.
    for d in &deviations {
        assert!((d / deviations[1] - 1.0).abs() < 1e-6, "{deviations:?}");
    }
    assert!(
        deviations[1] > 2e-3 && deviations[1] < 2e-1,
        "{deviations:?}"
    );
}

#[test]
fn degenerate_homography_coincident_image_points() {
    let (m, q, _, cam) = scene("degenerate_homography_coincident_image_points");
    let n = m.len();
    let same_q = vec![q[0]; n];
    let same_px = vec![[321.5, 240.25]; n];
    let want = |e: &Error| *e == Error::DegenerateHomography;
    all_entry_points(
        ModelPoints::Planar(&m),
        &same_q,
        &same_px,
        &cam,
        &want,
        "coincident image",
    );
    // Coincident to rounding.
    let near_q: Vec<[f64; 2]> = (0..n)
        .map(|i| [0.1 * (1.0 + 1e-16 * i as f64), -0.2])
        .collect();
    let near_px: Vec<[f64; 2]> = (0..n)
        .map(|i| [300.0 * (1.0 + 1e-16 * i as f64), 200.0])
        .collect();
    all_entry_points(
        ModelPoints::Planar(&m),
        &near_q,
        &near_px,
        &cam,
        &want,
        "near coincident",
    );
    // Four points: the closed form rejects them too.
    let want4 = |e: &Error| *e == Error::DegenerateHomography;
    all_entry_points(
        ModelPoints::Planar(&m[..4]),
        &same_q[..4],
        &same_px[..4],
        &cam,
        &want4,
        "n=4",
    );
    // A square whose corners all coincide.
    let c = [[0.1, 0.2]; 4];
    assert_eq!(
        solve_square_normalized(&c, 1.0),
        Err(Error::DegenerateHomography)
    );
    let cp = [[300.0, 200.0]; 4];
    assert_eq!(
        solve_square(&cp, 1.0, &cam),
        Err(Error::DegenerateHomography)
    );
    // ippe with J = 0 (Theorem 5: rank-1 homography).
    assert_eq!(
        ippe(&Vector2::new(0.1, 0.2), &Matrix2::zeros()),
        Err(Error::DegenerateHomography)
    );
}

/// Collinear image points (the plane seen edge-on, a rank-2 homography) are a valid, if
/// ill-posed, input: they give either an error or finite candidates, never a panic or NaN.
#[test]
fn collinear_image_points_never_give_nan() {
    let (m, _, _, cam) = scene("collinear_image_points_never_give_nan");
    let q: Vec<[f64; 2]> = (0..m.len())
        .map(|i| [0.05 * i as f64, 0.1 + 0.02 * i as f64])
        .collect();
    let px: Vec<[f64; 2]> = q
        .iter()
        .map(|p| [320.0 + 800.0 * p[0], 240.0 + 780.0 * p[1]])
        .collect();
    for h in METHODS {
        for sol in [
            solve_normalized(ModelPoints::Planar(&m), &q, &opts(h)),
            solve(ModelPoints::Planar(&m), &px, &cam, &opts(h)),
        ]
        .into_iter()
        .flatten()
        {
            for c in &sol.candidates {
                assert_candidate_sane(c, "collinear image");
            }
        }
    }
}

#[test]
fn invalid_side_length() {
    let cam = camera(false);
    let corners = [[0.1, 0.1], [0.2, 0.1], [0.2, 0.0], [0.1, 0.0]];
    let px = [
        [400.0, 320.0],
        [480.0, 320.0],
        [480.0, 240.0],
        [400.0, 240.0],
    ];
    for side in [
        0.0,
        -0.0,
        -1.0,
        -1e-300,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ] {
        for r in [
            solve_square_normalized(&corners, side),
            solve_square(&px, side, &cam),
        ] {
            match r {
                Err(Error::InvalidSideLength(s)) => {
                    assert!(s.to_bits() == side.to_bits(), "reported {s} for {side}")
                }
                other => panic!("side {side}: {other:?}"),
            }
        }
    }
    // Any positive finite side in a sane range of units works (unit-free tolerances).
    for side in [1e-100, 1e-20, 1e-6, 1e6, 1e20, 1e100] {
        let sol = solve_square_normalized(&corners, side).unwrap_or_else(|e| panic!("{side}: {e}"));
        let ref_sol = solve_square_normalized(&corners, 1.0).unwrap();
        for (a, b) in sol.candidates.iter().zip(&ref_sol.candidates) {
            assert!((a.pose.r - b.pose.r).abs().max() < 1e-12, "side {side}");
            assert!(
                (a.pose.t / side - b.pose.t).norm() < 1e-12 * b.pose.t.norm(),
                "side {side}"
            );
        }
    }
}

#[test]
fn non_finite_square_corners() {
    let cam = camera(false);
    let corners = [[0.1, 0.1], [0.2, 0.1], [0.2, 0.0], [0.1, 0.0]];
    for index in 0..4 {
        for coord in 0..2 {
            let mut c = corners;
            c[index][coord] = f64::NAN;
            let want = Err(Error::NonFinite {
                what: "corners",
                index,
            });
            assert_eq!(solve_square_normalized(&c, 1.0), want);
            assert_eq!(solve_square(&c, 1.0, &cam), want);
        }
    }
}

#[test]
fn invalid_options() {
    assert!(matches!(
        HomographyMethod::from_name("svd"),
        Err(Error::InvalidOption(_))
    ));
    assert!(matches!(
        Method::from_name("nope"),
        Err(Error::InvalidOption(_))
    ));
    // The four-point homography needs exactly four points.
    let (m, q, px, cam) = scene("invalid_options");
    let o = opts(HomographyMethod::FourPoint);
    assert!(matches!(
        solve_normalized(ModelPoints::Planar(&m), &q, &o),
        Err(Error::InvalidOption(_))
    ));
    assert!(matches!(
        solve(ModelPoints::Planar(&m), &px, &cam, &o),
        Err(Error::InvalidOption(_))
    ));
    assert!(solve_normalized(ModelPoints::Planar(&m[..4]), &q[..4], &o).is_ok());
}

#[test]
fn undistortion_outside_the_invertible_region() {
    // Strong barrel distortion folds over beyond r ≈ 1: far pixels cannot be undistorted.
    let k = camera(false).k;
    // Rational model r_d = r/(1 + r²) ≤ 1/2: distorted radii above 1/2 have no preimage.
    let cam = Camera::new(k, &[0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]).unwrap();
    let (m, _, _, _) = scene("undistortion_outside_the_invertible_region");
    let mut px: Vec<[f64; 2]> = (0..m.len())
        .map(|i| [320.0 + 10.0 * i as f64, 240.0 + 7.0 * i as f64])
        .collect();
    px[5] = [320.0 + 800.0 * 3.0, 240.0 + 780.0 * 3.0];
    match solve(ModelPoints::Planar(&m), &px, &cam, &SolveOptions::default()) {
        Err(Error::UndistortionFailed { index: 5 }) => {}
        other => panic!("{other:?}"),
    }
}
