//! The lens models pinned against OpenCV: fixed values computed by `cv2.projectPoints` (one
//! group per coefficient group of OpenCV's model: k1–k3, rational k4–k6, tangential p1/p2, thin
//! prism s1–s4, tilt τx/τy, all 14) and `cv2.fisheye.projectPoints` / `undistortPoints`, stored
//! in `tests/data/opencv_distortion.json` by `scripts/make_distortion_fixtures.py`. Unlike round
//! trips through the crate's own model, these fail when a coefficient's role is wrong (p1 and
//! p2 swapped, a prism term on the wrong axis, a tilt sign, fisheye skew read from the wrong
//! place).

use nalgebra::{Matrix3, Vector2, Vector3};
use planarpose::{Camera, Error};
use serde_json::Value;

/// OpenCV computes in double precision: pixels agree to this, relative to the focal length.
const PIXEL_TOL: f64 = 1e-12;
/// Undistorted normalised points agree to this, relative to `1 + |p|`.
const NORMALIZED_TOL: f64 = 1e-12;

struct Group {
    name: String,
    camera: Camera,
    points: Vec<Vector3<f64>>,
    pixels: Vec<Vector2<f64>>,
    /// `cv2.fisheye.undistortPoints` of the pixels, where stored.
    undistorted_opencv: Option<Vec<Vector2<f64>>>,
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().expect("array").iter().map(numbers).collect()
}

fn groups() -> Vec<Group> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/opencv_distortion.json"
    );
    let text = std::fs::read_to_string(path).expect("the OpenCV fixture file is in the repository");
    let data: Value = serde_json::from_str(&text).expect("valid JSON");
    data["groups"]
        .as_array()
        .expect("groups")
        .iter()
        .map(|g| {
            let k = rows(&g["K"]);
            let k = Matrix3::from_fn(|r, c| k[r][c]);
            let dist = numbers(&g["dist"]);
            let camera = match g["model"].as_str().unwrap() {
                "opencv" => Camera::new(k, &dist).unwrap(),
                "fisheye" => Camera::fisheye(k, [dist[0], dist[1], dist[2], dist[3]]).unwrap(),
                other => panic!("unknown model {other}"),
            };
            let v3 = |r: &Vec<f64>| Vector3::new(r[0], r[1], r[2]);
            let v2 = |r: &Vec<f64>| Vector2::new(r[0], r[1]);
            Group {
                name: g["name"].as_str().unwrap().to_string(),
                camera,
                points: rows(&g["points"]).iter().map(v3).collect(),
                pixels: rows(&g["pixels"]).iter().map(v2).collect(),
                undistorted_opencv: g
                    .get("undistorted_opencv")
                    .map(|u| rows(u).iter().map(v2).collect()),
            }
        })
        .collect()
}

/// The largest distance, in pixels, between `camera`'s projections of a group's points and
/// OpenCV's pixels.
fn largest_gap(camera: &Camera, g: &Group) -> f64 {
    g.points
        .iter()
        .zip(&g.pixels)
        .map(|(x, px)| (camera.project(x) - px).norm())
        .fold(0.0, f64::max)
}

#[test]
fn the_fixture_covers_every_coefficient_group_with_visible_distortion() {
    let g = groups();
    let names: Vec<&str> = g.iter().map(|g| g.name.as_str()).collect();
    for expected in [
        "radial_k1_k2_k3",
        "rational_k4_k5_k6",
        "tangential_p1_p2",
        "thin_prism_s1_s4",
        "tilt_tau_x_tau_y",
        "all_14",
        "fisheye",
        "fisheye_skew_alpha",
    ] {
        assert!(names.contains(&expected), "missing group {expected}");
    }
    // Each group's distortion moves some pixel by far more than the tolerance (so a wrong
    // coefficient role cannot hide in it).
    for g in &g {
        let k = &g.camera.k;
        let largest = largest_gap(&Camera::new(*k, &[]).unwrap(), g);
        assert!(
            largest > 0.5,
            "{}: distortion moves pixels by {largest} px only",
            g.name
        );
    }
}

#[test]
fn projection_matches_opencv_project_points_for_every_coefficient_group() {
    for g in groups() {
        let f = g.camera.k[(0, 0)];
        for (i, (x, px)) in g.points.iter().zip(&g.pixels).enumerate() {
            let ours = g.camera.project(x);
            let err = (ours - px).norm();
            assert!(
                err <= PIXEL_TOL * f,
                "{} point {i}: ours {ours:?} OpenCV {px:?} (|Δ| = {err:.3e} px)",
                g.name
            );
            // The pixel Jacobian's value is the same map: it must agree too.
            let (with_j, _) = g.camera.project_with_jacobian(x);
            assert!((with_j - ours).norm() <= 1e-15 * f, "{} point {i}", g.name);
        }
    }
}

#[test]
fn undistortion_recovers_the_points_opencv_projected() {
    for g in groups() {
        let mut all = Vec::new();
        let px: Vec<[f64; 2]> = g.pixels.iter().map(|p| [p.x, p.y]).collect();
        g.camera.normalize_all(&px, &mut all).unwrap();
        for (i, (x, p)) in g.points.iter().zip(&g.pixels).enumerate() {
            let truth = Vector2::new(x.x / x.z, x.y / x.z);
            let one = g.camera.normalize(*p, i).unwrap();
            for (path, ours) in [("normalize", one), ("normalize_all", all[i])] {
                let err = (ours - truth).norm();
                assert!(
                    err <= NORMALIZED_TOL * (1.0 + truth.norm()),
                    "{} point {i} ({path}): ours {ours:?} truth {truth:?} (|Δ| = {err:.3e})",
                    g.name
                );
            }
        }
    }
}

#[test]
fn fisheye_undistortion_agrees_with_cv2_fisheye_undistort_points() {
    let g = groups();
    let fisheye = g.iter().find(|g| g.name == "fisheye").unwrap();
    let reference = fisheye.undistorted_opencv.as_ref().unwrap();
    for (i, (p, cv)) in fisheye.pixels.iter().zip(reference).enumerate() {
        let ours = fisheye.camera.normalize(*p, i).unwrap();
        let err = (ours - cv).norm();
        // OpenCV iterates to its own criteria (1e-16 here): it agrees with the exact inverse
        // to ~1e-14 over 80° of field.
        assert!(
            err <= NORMALIZED_TOL * (1.0 + cv.norm()),
            "point {i}: ours {ours:?} cv2.fisheye.undistortPoints {cv:?} (|Δ| = {err:.3e})"
        );
    }
}

#[test]
fn fisheye_skew_is_k01_equal_to_alpha_times_fx() {
    // cv2.fisheye takes the skew as alpha; ours is K[0,1] = alpha·fx. Reading alpha as K[0,1]
    // itself (or ignoring it) moves pixels by ~alpha·fx·y_d ≈ 1 px here.
    let g = groups();
    let skewed = g.iter().find(|g| g.name == "fisheye_skew_alpha").unwrap();
    assert!(skewed.camera.k[(0, 1)] != 0.0);
    let mut unskewed_k = skewed.camera.k;
    unskewed_k[(0, 1)] = 0.0;
    let coeffs = match skewed.camera.distortion.model() {
        planarpose::LensModel::Fisheye(k) => k,
        other => panic!("{other:?}"),
    };
    let unskewed = Camera::fisheye(unskewed_k, coeffs).unwrap();
    let moved = largest_gap(&unskewed, skewed);
    assert!(moved > 0.3, "the skew moves pixels by {moved} px only");
}

#[test]
fn failures_name_the_point() {
    // The first pixel of the fisheye group pushed far beyond θ_d(90°): no preimage in front.
    let g = groups();
    let fisheye = g.iter().find(|g| g.name == "fisheye").unwrap();
    let mut px: Vec<[f64; 2]> = fisheye.pixels.iter().map(|p| [p.x, p.y]).collect();
    px[7] = [px[7][0] + 1e4, px[7][1]];
    let mut out = Vec::new();
    assert_eq!(
        fisheye.camera.normalize_all(&px, &mut out),
        Err(Error::UndistortionFailed { index: 7 })
    );
}
