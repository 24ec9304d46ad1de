//! Seeded synthetic scenes shared by the integration tests. Every case is seeded from the test's
//! name (and an index), so a failure names the seed that replays it.
#![allow(dead_code)]

use nalgebra::{Matrix3, Rotation3, Unit, Vector2, Vector3};
use planarpose::pose::{rotation_angle, rvec_to_rotation};
use planarpose::rng::SplitMix64;
use planarpose::{Camera, Candidate, Pose, Solution};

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

/// Rotation of `angle` radians about the unit vector `axis`.
pub fn axis_angle(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Unit::new_normalize(*axis), angle).matrix()
}

/// A pose whose plane (z = 0 of the object) faces the camera with tilt ≤ `max_tilt_deg` to the
/// viewing ray through its origin, which is at depth `depth` along a ray within ±`fov` of the axis.
pub fn facing_pose(rng: &mut SplitMix64, depth: f64, max_tilt_deg: f64, fov: f64) -> Pose {
    facing_pose_tilt(rng, depth, 0.0, max_tilt_deg, fov)
}

/// [`facing_pose`] with the tilt drawn uniformly in `[min_tilt_deg, max_tilt_deg]`.
pub fn facing_pose_tilt(
    rng: &mut SplitMix64,
    depth: f64,
    min_tilt_deg: f64,
    max_tilt_deg: f64,
    fov: f64,
) -> Pose {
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
    let tilt = Rotation3::from_axis_angle(
        &tilt_axis,
        rng.range(min_tilt_deg.to_radians(), max_tilt_deg.to_radians()),
    );
    // Object z axis points away from the camera along the ray, like OpenCV's boards.
    let r = align.matrix() * tilt.matrix() * spin.matrix();
    Pose::new(r, t)
}

/// The same pose with the object's z axis reversed (x kept, y and z negated): the plane's normal
/// now points toward the camera, and the points' winding in the image is reversed.
pub fn flipped(p: &Pose) -> Pose {
    Pose::new(
        p.r * Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0)),
        p.t,
    )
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

/// Projects object points (3D) through a pose and a camera into pixels.
pub fn project_pixels(pose: &Pose, pts: &[[f64; 3]], camera: &Camera) -> Vec<[f64; 2]> {
    pts.iter()
        .map(|p| {
            let x = camera.project(&pose.transform(&Vector3::new(p[0], p[1], p[2])));
            [x.x, x.y]
        })
        .collect()
}

/// Smallest depth of the points under the pose.
pub fn min_depth(pose: &Pose, pts: &[[f64; 3]]) -> f64 {
    pts.iter()
        .map(|p| pose.transform(&Vector3::new(p[0], p[1], p[2])).z)
        .fold(f64::INFINITY, f64::min)
}

/// Largest normalised image radius of the points under the pose.
pub fn max_radius(pose: &Pose, pts: &[[f64; 3]]) -> f64 {
    project_normalized(pose, pts)
        .iter()
        .map(|q| q[0].hypot(q[1]))
        .fold(0.0, f64::max)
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

/// A synthetic noise-free planar scene: 3D model points (on any plane), their true pose and
/// their normalised images.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The model points in the plane's own 2D coordinates (z = 0 frame of `plane_pose`).
    pub plane_pts: Vec<[f64; 2]>,
    /// The model points in object coordinates.
    pub object: Vec<[f64; 3]>,
    /// The true object-to-camera pose.
    pub pose: Pose,
    /// Normalised image points.
    pub image: Vec<[f64; 2]>,
}

/// How the model points of a scene are embedded in the object frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Embedding {
    /// On z = 0, centred near the object origin.
    Z0,
    /// On z = c for a random c, either winding.
    ZConst,
    /// On a random plane through a random point.
    Arbitrary,
    /// On z = 0 but offset from the object origin by up to `offset` × the target size.
    Uncentred(f64),
}

/// Parameters of [`random_scene`]. `depth` is relative to the target size `w`.
#[derive(Debug, Clone, Copy)]
pub struct SceneSpec {
    pub n: usize,
    pub w: f64,
    pub depth: (f64, f64),
    pub tilt_deg: (f64, f64),
    pub fov: f64,
    pub embedding: Embedding,
    /// Randomly reverse the plane's normal (toward the camera) in half the scenes.
    pub either_side: bool,
    /// Draw the tilt log-uniformly in `tilt_deg` (which must then start above 0) instead of
    /// uniformly, to reach the tiny tilts where the rotation is a square root of rounding.
    pub log_tilt: bool,
}

impl SceneSpec {
    pub fn new(n: usize) -> Self {
        SceneSpec {
            n,
            w: 1.0,
            depth: (1.5, 6.0),
            tilt_deg: (0.0, 70.0),
            fov: 0.35,
            embedding: Embedding::Z0,
            either_side: false,
            log_tilt: false,
        }
    }
}

/// A random noise-free scene following `spec`: every point well in front of the camera and at
/// least 3 points not collinear (the generator retries until both hold).
pub fn random_scene(rng: &mut SplitMix64, spec: &SceneSpec) -> Scene {
    loop {
        // Centred, so that the tilt is measured against the line of sight through the centroid,
        // where IPPE takes v and J (the ray of `facing_pose` passes through the object origin).
        let mut plane_pts = uniform_square_points(rng, spec.n, spec.w);
        let n = spec.n as f64;
        let c = plane_pts
            .iter()
            .fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
        for p in &mut plane_pts {
            p[0] -= c[0];
            p[1] -= c[1];
        }
        let depth = rng.range(spec.depth.0, spec.depth.1) * spec.w;
        let (t0, t1) = spec.tilt_deg;
        let mut canon = if spec.log_tilt {
            let t = (rng.range(t0.ln(), t1.ln())).exp();
            facing_pose_tilt(rng, depth, t, t, spec.fov)
        } else {
            facing_pose_tilt(rng, depth, t0, t1, spec.fov)
        };
        if spec.either_side && rng.uniform() < 0.5 {
            canon = flipped(&canon);
        }
        // Frame of the plane in object coordinates: X_o = rf·[u, 0] + of.
        let (rf, of) = match spec.embedding {
            Embedding::Z0 => (Matrix3::identity(), Vector3::zeros()),
            Embedding::ZConst => {
                let c = rng.range(-3.0, 3.0) * spec.w;
                // Either winding of the plane's points: a half-turn about x reverses it.
                let rf = if rng.uniform() < 0.5 {
                    Matrix3::identity()
                } else {
                    Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
                };
                (rf, Vector3::new(0.0, 0.0, c))
            }
            Embedding::Arbitrary => (
                random_rotation(rng),
                Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 2.0 * spec.w,
            ),
            Embedding::Uncentred(k) => (
                Matrix3::identity(),
                Vector3::new(rng.range(-k, k), rng.range(-k, k), 0.0) * spec.w,
            ),
        };
        let object: Vec<[f64; 3]> = plane_pts
            .iter()
            .map(|u| {
                let x = rf * Vector3::new(u[0], u[1], 0.0) + of;
                [x.x, x.y, x.z]
            })
            .collect();
        // Pose of the object: R = Rc·rfᵀ, t = tc − R·of.
        let r = canon.r * rf.transpose();
        let pose = Pose::new(r, canon.t - r * of);
        let plane3 = lift(&plane_pts);
        if min_depth(&canon, &plane3) < 0.05 * depth || !well_spread(&plane_pts) {
            continue;
        }
        let image = project_normalized(&pose, &object);
        return Scene {
            plane_pts,
            object,
            pose,
            image,
        };
    }
}

/// The points span a plane: the smaller principal spread is not tiny against the larger.
pub fn well_spread(p: &[[f64; 2]]) -> bool {
    let n = p.len() as f64;
    let (mx, my) = (
        p.iter().map(|a| a[0]).sum::<f64>() / n,
        p.iter().map(|a| a[1]).sum::<f64>() / n,
    );
    let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
    for q in p {
        let (dx, dy) = (q[0] - mx, q[1] - my);
        a += dx * dx;
        b += dx * dy;
        c += dy * dy;
    }
    let det = a * c - b * b;
    let tr = a + c;
    // λ_min/λ_max > 1e-3 ⇔ det/tr² > ~1e-3.
    det > 1e-3 * tr * tr
}

/// A typical camera, optionally with OpenCV 5-coefficient distortion.
pub fn camera(distorted: bool) -> Camera {
    let k = Matrix3::new(800.0, 0.0, 320.0, 0.0, 780.0, 240.0, 0.0, 0.0, 1.0);
    let d: &[f64] = if distorted {
        &[-0.21, 0.05, 8e-4, -6e-4, 0.012]
    } else {
        &[]
    };
    Camera::new(k, d).unwrap()
}

/// Worst errors seen over many cases, for one configuration.
#[derive(Debug, Clone, Copy, Default)]
pub struct Worst {
    pub rot: f64,
    pub trans: f64,
    pub cases: usize,
}

impl Worst {
    pub fn add(&mut self, e: (f64, f64)) {
        self.rot = self.rot.max(e.0);
        self.trans = self.trans.max(e.1);
        self.cases += 1;
    }

    pub fn report(&self, name: &str) {
        eprintln!(
            "{name}: {} cases, worst rotation error {:.2e} rad, worst ‖Δt‖/‖t‖ {:.2e}",
            self.cases, self.rot, self.trans
        );
    }
}

/// Every rotation of a solution is proper (det +1) and orthonormal to 1e-12; nothing is NaN.
pub fn assert_proper(sol: &Solution, ctx: &str) {
    for c in &sol.candidates {
        assert_candidate_sane(c, ctx);
        let r = &c.pose.r;
        let ortho = (r.transpose() * r - Matrix3::identity()).abs().max();
        assert!(ortho < 1e-12, "{ctx}: RᵀR − I = {ortho:e}");
        let det = r.determinant();
        assert!((det - 1.0).abs() < 1e-12, "{ctx}: det R = {det}");
    }
}

/// Finite pose; RMS finite, or +inf only for a candidate with a point behind the camera.
pub fn assert_candidate_sane(c: &Candidate, ctx: &str) {
    assert!(
        c.pose
            .r
            .iter()
            .chain(c.pose.t.iter())
            .all(|x| x.is_finite()),
        "{ctx}: non-finite pose {:?}",
        c.pose
    );
    assert!(!c.rms.is_nan(), "{ctx}: NaN rms");
    assert!(c.rms >= 0.0, "{ctx}: negative rms");
    if c.rms.is_infinite() {
        assert!(!c.in_front, "{ctx}: rms inf with every point in front");
    }
}

/// Checks the exactness criterion on one solution and returns the error of the true candidate.
///
/// * the true pose is one of the two candidates to `rot_tol` (rad) and `trans_tol` (relative);
/// * that candidate reprojects to rounding (`rms ≤ rms_floor`);
/// * whenever the other candidate fits detectably worse (`rms > rms_floor`), it is sorted second;
/// * rotations proper, nothing NaN.
pub fn check_exact(
    sol: &Solution,
    truth: &Pose,
    rot_tol: f64,
    trans_tol: f64,
    rms_floor: f64,
    ctx: &str,
) -> (f64, f64) {
    assert_proper(sol, ctx);
    let e: Vec<(f64, f64)> = sol
        .candidates
        .iter()
        .map(|c| pose_error(&c.pose, truth))
        .collect();
    // The true candidate: the one closer to the truth (in rotation, then translation).
    let k = if e[0].0 + e[0].1 <= e[1].0 + e[1].1 {
        0
    } else {
        1
    };
    let (er, et) = e[k];
    assert!(
        er <= rot_tol && et <= trans_tol,
        "{ctx}: true pose not among the candidates: errors {e:?} (tol {rot_tol:e}, {trans_tol:e}), \
         rms {} {}",
        sol.candidates[0].rms,
        sol.candidates[1].rms
    );
    let true_rms = sol.candidates[k].rms;
    assert!(
        true_rms <= rms_floor,
        "{ctx}: the true candidate's rms {true_rms:e} exceeds the rounding floor {rms_floor:e}"
    );
    let other = sol.candidates[1 - k].rms;
    if other > rms_floor && k != 0 {
        panic!(
            "{ctx}: the other candidate fits worse (rms {other:e} > {true_rms:e}) but sorts first"
        );
    }
    (er, et)
}

/// RMS distance of 2D points from their centroid.
pub fn spread(p: &[[f64; 2]]) -> f64 {
    let n = p.len() as f64;
    let mx = p.iter().map(|a| a[0]).sum::<f64>() / n;
    let my = p.iter().map(|a| a[1]).sum::<f64>() / n;
    (p.iter()
        .map(|a| (a[0] - mx).powi(2) + (a[1] - my).powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
}

/// Angle between the rotation of a pose and a reference, for the fronto-parallel checks.
pub fn angle_between(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    rotation_angle(&(a.transpose() * b))
}
