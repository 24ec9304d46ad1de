//! The pose-method family, one method per file, all behind one calling convention.
//!
//! A method sees the problem in the canonical frame: model points `u` centred on their centroid
//! on z = 0, and undistorted normalised image points `q`. It returns up to
//! [`MAX_SOLUTIONS`] poses of the canonical points. Everything else — validation, the
//! canonical transform, normalisation, scoring, sorting — is done once by [`estimate`], so
//! every method reports candidates the same way: best first, each with its RMS reprojection
//! error and in-front flag.

mod alignment;
pub mod epnp_gn;
mod epnp_kernel;
pub mod epnp_toolbox;
pub mod geomref;
pub mod hd_sturm;
pub mod hd_zhang;
pub mod ippe;
pub mod ippe_affine;
pub mod ippe_optimal_u0;
pub mod p3p;
pub mod p3p_random;
pub mod p3p_regular;
pub mod rpnp;
pub mod rpnp_virtual;
pub mod rpp_sp_converged;
pub mod rpp_sp_toolbox;
mod support;

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::homography::HomographyMethod;
use crate::plane::{canonicalize, ModelPoints, DEFAULT_PLANE_TOLERANCE};
use crate::pose::{sort_candidates, Candidate, Pose};
use crate::reprojection::{check_finite, score, Observations};
use arrayvec::ArrayVec;
use nalgebra::{Vector2, Vector3};

/// The largest number of candidates any method returns.
pub const MAX_SOLUTIONS: usize = 8;

/// A method's raw output: poses of the canonical points.
pub type Poses = ArrayVec<Pose, MAX_SOLUTIONS>;

/// The problem as every method sees it.
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a> {
    /// Canonical model points: centred on their centroid, on the plane z = 0.
    pub u: &'a [Vector2<f64>],
    /// Undistorted normalised image points, `u[i] ↔ q[i]`.
    pub q: &'a [Vector2<f64>],
}

/// Options shared by the methods; each method reads the ones it needs. Start from
/// `MethodOptions::default()` and set fields with the `with_*` methods (or assign them).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct MethodOptions {
    /// Homography estimator for the homography-based methods.
    pub homography: HomographyMethod,
    /// Seed of every method that samples.
    pub seed: u64,
    /// Iteration cap of the iterative methods.
    pub max_iterations: usize,
    /// Largest accepted distance of 3D model points from their fitted plane, relative to their
    /// RMS in-plane spread (default 1e-3); the points are projected onto that plane.
    pub plane_tolerance: f64,
    /// IPPE: where on the plane to take v and J (None: the centroid). Given to [`estimate`] in
    /// object coordinates; `estimate` converts it to the canonical frame (z = 0) before calling
    /// [`Method::run`], so a method always sees it in canonical coordinates.
    pub u0: Option<Vector3<f64>>,
}

impl Default for MethodOptions {
    fn default() -> Self {
        MethodOptions {
            homography: HomographyMethod::HarkerOLeary,
            seed: 0,
            max_iterations: 100,
            plane_tolerance: DEFAULT_PLANE_TOLERANCE,
            u0: None,
        }
    }
}

crate::option_setters!(MethodOptions {
    with_homography(homography: HomographyMethod);
    with_seed(seed: u64);
    with_max_iterations(max_iterations: usize);
    with_plane_tolerance(plane_tolerance: f64);
    with_u0(u0: Vector3<f64>) => Some;
});

/// Static facts about a method, for `methods()` listings and the README table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MethodInfo {
    /// The name `Method::from_name` and the Python `estimate` accept (e.g. `"rpnp"`).
    pub name: &'static str,
    /// Fewest correspondences the method accepts.
    pub min_points: usize,
    /// Most candidates it returns.
    pub max_solutions: usize,
    /// Recovers the pose to rounding error from noise-free data.
    pub exact: bool,
    /// The paper it implements.
    pub citation: &'static str,
}

/// Every pose method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// IPPE with the homography of `MethodOptions::homography` (Collins & Bartoli 2014).
    Ippe,
    /// Zhang's homography decomposition (HDZh).
    HdZhang,
    /// Sturm's homography decomposition (HDSt).
    HdSturm,
    /// IPPE with the para-perspective camera (Appendix A); not exact for perspective images.
    IppeParaperspective,
    /// IPPE with the weak-perspective camera (Appendix A); not exact for perspective images.
    IppeWeakPerspective,
    /// IPPE at the `u0` minimising the first-order uncertainty of `J` (§3.2.2).
    IppeOptimalU0,
    /// EPnP, planar case, as the RPnP toolbox runs it: fixed control points, no Gauss–Newton.
    Epnp,
    /// EPnP, planar case (Lepetit, Moreno-Noguer & Fua 2009), PCA control points, Gauss–Newton.
    EpnpGn,
    /// RPnP (Li, Xu & Xie 2012).
    Rpnp,
    /// RPP-SP as the authors' toolbox runs it: ≤ 21 orthogonal-iteration steps, second minimum.
    RppSp,
    /// RPP-SP iterated to convergence (Schweighofer & Pinz 2006).
    RppSpConverged,
    /// P3P on three random virtual correspondences from the homography (§4.6).
    P3pRandom,
    /// P3P on three bounding-box corners as virtual correspondences (§4.6).
    P3pRegular,
    /// RPnP on image points predicted by the homography (§4.6).
    RpnpVirtual,
    /// GEOMREF: the best of several methods refined on the reprojection error (§4.5).
    Geomref,
}

impl Method {
    /// All methods, in the README table's order.
    pub const ALL: &'static [Method] = &[
        Method::Ippe,
        Method::HdZhang,
        Method::HdSturm,
        Method::IppeParaperspective,
        Method::IppeWeakPerspective,
        Method::IppeOptimalU0,
        Method::Epnp,
        Method::EpnpGn,
        Method::Rpnp,
        Method::RppSp,
        Method::RppSpConverged,
        Method::P3pRandom,
        Method::P3pRegular,
        Method::RpnpVirtual,
        Method::Geomref,
    ];

    /// The method's static facts.
    pub fn info(self) -> MethodInfo {
        match self {
            Method::Ippe => ippe::INFO,
            Method::HdZhang => hd_zhang::INFO,
            Method::HdSturm => hd_sturm::INFO,
            Method::IppeParaperspective => ippe_affine::paraperspective::INFO,
            Method::IppeWeakPerspective => ippe_affine::weak_perspective::INFO,
            Method::IppeOptimalU0 => ippe_optimal_u0::INFO,
            Method::Epnp => epnp_toolbox::INFO,
            Method::EpnpGn => epnp_gn::INFO,
            Method::Rpnp => rpnp::INFO,
            Method::RppSp => rpp_sp_toolbox::INFO,
            Method::RppSpConverged => rpp_sp_converged::INFO,
            Method::P3pRandom => p3p_random::INFO,
            Method::P3pRegular => p3p_regular::INFO,
            Method::RpnpVirtual => rpnp_virtual::INFO,
            Method::Geomref => geomref::INFO,
        }
    }

    /// The method called `name` (case-insensitive, as in [`MethodInfo::name`]);
    /// [`crate::Error::InvalidOption`] listing the names otherwise.
    pub fn from_name(name: &str) -> Result<Method> {
        let lower = name.to_ascii_lowercase();
        Method::ALL
            .iter()
            .copied()
            .find(|m| m.info().name == lower)
            .ok_or_else(|| {
                let names: Vec<&str> = Method::ALL.iter().map(|m| m.info().name).collect();
                Error::InvalidOption(format!(
                    "unknown method {name:?}; expected one of {names:?}"
                ))
            })
    }

    /// Runs the method on a canonical problem.
    pub fn run(self, problem: &Problem<'_>, opts: &MethodOptions) -> Result<Poses> {
        match self {
            Method::Ippe => ippe::solve(problem, opts),
            Method::HdZhang => hd_zhang::solve(problem, opts),
            Method::HdSturm => hd_sturm::solve(problem, opts),
            Method::IppeParaperspective => ippe_affine::paraperspective::solve(problem, opts),
            Method::IppeWeakPerspective => ippe_affine::weak_perspective::solve(problem, opts),
            Method::IppeOptimalU0 => ippe_optimal_u0::solve(problem, opts),
            Method::Epnp => epnp_toolbox::solve(problem, opts),
            Method::EpnpGn => epnp_gn::solve(problem, opts),
            Method::Rpnp => rpnp::solve(problem, opts),
            Method::RppSp => rpp_sp_toolbox::solve(problem, opts),
            Method::RppSpConverged => rpp_sp_converged::solve(problem, opts),
            Method::P3pRandom => p3p_random::solve(problem, opts),
            Method::P3pRegular => p3p_regular::solve(problem, opts),
            Method::RpnpVirtual => rpnp_virtual::solve(problem, opts),
            Method::Geomref => geomref::solve(problem, opts),
        }
    }
}

/// The result of [`estimate_detailed`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct Estimate {
    /// Best (lowest RMS) first.
    pub candidates: Vec<Candidate>,
    /// As [`crate::Solution::plane_deviation`]: the largest distance of a 3D model point from
    /// the fitted plane relative to the RMS in-plane spread (0 for 2D input).
    pub plane_deviation: f64,
}

/// Runs `method` on model points in any plane and image observations: canonicalises, normalises,
/// solves, maps back to the user's frame, scores and sorts. Candidates come best first, RMS in
/// the observations' units (pixels or normalised).
///
/// ```
/// use planarpose::methods::{estimate, Method, MethodOptions};
/// use planarpose::nalgebra::{Rotation3, Vector3};
/// use planarpose::reprojection::Observations;
/// use planarpose::{ModelPoints, Pose};
///
/// let model = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.2], [0.2, 0.7]];
/// let truth = Pose::new(
///     *Rotation3::from_euler_angles(0.2, 0.4, -0.3).matrix(),
///     Vector3::new(0.1, -0.2, 4.0),
/// );
/// // Normalised image coordinates (x/z, y/z).
/// let image: Vec<[f64; 2]> = model
///     .iter()
///     .map(|m| {
///         let x = truth.transform(&Vector3::new(m[0], m[1], 0.0));
///         [x.x / x.z, x.y / x.z]
///     })
///     .collect();
/// let options = MethodOptions::default().with_seed(7);
/// let candidates = estimate(
///     Method::from_name("rpnp")?,
///     ModelPoints::Planar(&model),
///     Observations::Normalized(&image),
///     &options,
/// )?;
/// assert!(candidates[0].pose.rotation_distance(&truth) < 1e-9);
/// # Ok::<(), planarpose::Error>(())
/// ```
pub fn estimate(
    method: Method,
    model: ModelPoints<'_>,
    obs: Observations<'_>,
    opts: &MethodOptions,
) -> Result<Vec<Candidate>> {
    estimate_detailed(method, model, obs, opts).map(|e| e.candidates)
}

/// [`estimate`] with the measured plane deviation of the model points.
pub fn estimate_detailed(
    method: Method,
    model: ModelPoints<'_>,
    obs: Observations<'_>,
    opts: &MethodOptions,
) -> Result<Estimate> {
    let info = method.info();
    crate::validate::check_counts(model.len(), obs.len(), info.min_points)?;
    let mut q = Vec::new();
    obs.normalized_points(&mut q)?;
    let mut u = Vec::new();
    let frame = canonicalize(model, opts.plane_tolerance, &mut u)?;
    // Methods that need four points need them in general position; the affine IPPE variants
    // (three points) need only a non-collinear triple, which canonicalize has checked.
    let polish = info.min_points >= 4 && crate::validate::check_model_conditioning(&u, &q)?;
    let mut canonical_opts = *opts;
    canonical_opts.u0 = opts.u0.map(|p| {
        let c = frame.to_canonical(&p);
        Vector3::new(c.x, c.y, 0.0)
    });
    let poses = method.run(&Problem { u: &u, q: &q }, &canonical_opts)?;
    let mut out = Vec::with_capacity(poses.len());
    for p in &poses {
        // Four thin points: a closed form may miss 1e-9 on noise-free data (see
        // validate::check_model_conditioning); the polish only acts on such data.
        let p = if polish {
            crate::refine::polish_noise_free(p, &u, &q, 0.0)
        } else {
            *p
        };
        let c = score(&frame.pose_to_user(&p), model, obs);
        check_finite(&c)?;
        out.push(c);
    }
    if out.is_empty() {
        return Err(Error::Numerical("the method returned no solution"));
    }
    sort_candidates(&mut out);
    Ok(Estimate {
        candidates: out,
        plane_deviation: frame.plane_deviation,
    })
}

/// [`estimate`] with pixels and a camera.
pub fn estimate_pixels(
    method: Method,
    model: ModelPoints<'_>,
    image: &[[f64; 2]],
    camera: &Camera,
    opts: &MethodOptions,
) -> Result<Vec<Candidate>> {
    estimate(
        method,
        model,
        Observations::Pixels {
            camera,
            points: image,
        },
        opts,
    )
}
