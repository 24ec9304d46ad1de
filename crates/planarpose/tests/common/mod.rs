//! Seeded synthetic scenes shared by the integration tests. Every case is seeded from the test's
//! name (and an index), so a failure names the seed that replays it.
#![allow(dead_code)]

use nalgebra::{Matrix3, Rotation3, Unit, Vector2, Vector3};
use planarpose::pose::rvec_to_rotation;
use planarpose::rng::SplitMix64;
use planarpose::Pose;

pub fn rng(name: &str) -> SplitMix64 {
    SplitMix64::from_name(name)
}

pub fn random_unit(rng: &mut SplitMix64) -> Vector3<f64> {
    loop {
        let v = Vector3::new(rng.normal(), rng.normal(), rng.normal());
        if v.norm() > 1e-6 {
            return v.normalize();
        }
    }
}

pub fn random_rotation(rng: &mut SplitMix64) -> Matrix3<f64> {
    let axis = random_unit(rng);
    rvec_to_rotation(&(axis * rng.range(0.0, std::f64::consts::PI)))
}

/// A pose whose plane (z = 0 of the object) faces the camera with tilt ≤ `max_tilt_deg` to the
/// viewing ray through its origin, which is at depth `depth` along a ray within ±`fov` of the axis.
pub fn facing_pose(rng: &mut SplitMix64, depth: f64, max_tilt_deg: f64, fov: f64) -> Pose {
    let ray = Vector3::new(rng.range(-fov, fov), rng.range(-fov, fov), 1.0);
    let t = ray * depth;
    // Start fronto-parallel to the ray, spin in-plane, tilt about a random in-plane axis.
    let align = Rotation3::rotation_between(&Vector3::z(), &ray.normalize())
        .unwrap_or_else(Rotation3::identity);
    let spin = Rotation3::from_axis_angle(
        &Vector3::z_axis(),
        rng.range(0.0, 2.0 * std::f64::consts::PI),
    );
    let a = rng.range(0.0, 2.0 * std::f64::consts::PI);
    let tilt_axis = Unit::new_normalize(Vector3::new(a.cos(), a.sin(), 0.0));
    let tilt = Rotation3::from_axis_angle(&tilt_axis, rng.range(0.0, max_tilt_deg.to_radians()));
    // Object z axis points away from the camera along the ray, like OpenCV's boards.
    let r = align.matrix() * tilt.matrix() * spin.matrix();
    Pose::new(r, t)
}

/// `n` points uniform on a `w × w` square on z = 0, centred at the origin.
pub fn uniform_square_points(rng: &mut SplitMix64, n: usize, w: f64) -> Vec<[f64; 2]> {
    (0..n)
        .map(|_| [rng.range(-w / 2.0, w / 2.0), rng.range(-w / 2.0, w / 2.0)])
        .collect()
}

/// Projects object points (3D) through a pose into normalised coordinates.
pub fn project_normalized(pose: &Pose, pts: &[[f64; 3]]) -> Vec<[f64; 2]> {
    pts.iter()
        .map(|p| {
            let x = pose.transform(&Vector3::new(p[0], p[1], p[2]));
            [x.x / x.z, x.y / x.z]
        })
        .collect()
}

pub fn lift(pts: &[[f64; 2]]) -> Vec<[f64; 3]> {
    pts.iter().map(|p| [p[0], p[1], 0.0]).collect()
}

/// Relative pose error: (rotation angle in radians, ‖Δt‖/‖t‖).
pub fn pose_error(est: &Pose, truth: &Pose) -> (f64, f64) {
    (
        est.rotation_distance(truth),
        (est.t - truth.t).norm() / truth.t.norm(),
    )
}

pub fn v2(p: [f64; 2]) -> Vector2<f64> {
    Vector2::new(p[0], p[1])
}
