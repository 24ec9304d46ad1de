//! planarpose: exact, fast planar pose estimation.
//!
//! The core is IPPE — "Infinitesimal Plane-based Pose Estimation", T. Collins and A. Bartoli,
//! IJCV 109(3), 2014 — with both pose candidates and their reprojection errors. Around it: the
//! homography estimators and the pose methods the paper compares, under one calling convention.
//!
//! Conventions: a pose maps object to camera coordinates, `X_c = R·X_o + t`, camera x right,
//! y down, z forward (OpenCV's). RMS reprojection error is
//! `sqrt(mean_i ‖projected_i − observed_i‖²)`, in pixels for pixel input. All tolerances are
//! relative to the data's spread.
//!
//! Data flows one way: pixels ([`camera`]) → normalised points → canonical plane frame
//! ([`plane`]) → homography ([`homography`]) → (v, J) → candidates ([`ippe`](mod@ippe)) → the user's
//! frame, scored and sorted ([`reprojection`], [`solve`](mod@solve)).

// `!(x > tol)` is deliberate throughout: unlike `x <= tol` it is also true for NaN, so a NaN
// measure of conditioning is rejected rather than accepted.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
#![warn(missing_docs)]

pub mod camera;
pub mod covariance;
pub mod error;
pub mod homography;
pub mod ippe;
mod lanes;
pub(crate) mod lm;
pub mod methods;
pub mod plane;
pub(crate) mod poly;
pub mod pose;
pub mod refine;
pub mod reprojection;
// The seeded generator of the sampling methods, public only for the crate's own tests, examples
// and benches (they seed from a test's name); not part of the API.
#[doc(hidden)]
pub mod rng;
pub mod robust;
pub mod smoothing;
pub mod solve;
pub(crate) mod square;
pub mod square_batch;
pub mod validate;

/// `with_<field>(value) -> Self` setters for the `#[non_exhaustive]` option structs, which
/// callers outside the crate cannot build with a struct expression:
/// `SolveOptions::default().with_refine(true)`. `=> Some` wraps the value (an `Option` field).
macro_rules! option_setters {
    ($ty:ident { $($setter:ident($field:ident: $t:ty) $(=> $wrap:ident)?;)* }) => {
        impl $ty {
            $(
                #[doc = concat!("These options with [`", stringify!($ty), "::", stringify!($field), "`] set.")]
                #[must_use]
                pub fn $setter(mut self, $field: $t) -> Self {
                    self.$field = $($wrap)?($field);
                    self
                }
            )*
        }
    };
}
pub(crate) use option_setters;

/// Iteration cap of every bounded SVD / eigen / Schur decomposition in the crate (each
/// converges in a few dozen sweeps; the cap makes sure no input can make one loop forever).
pub(crate) const DECOMPOSITION_ITERATIONS: usize = 1000;

/// The linear algebra crate of every public type (`Matrix3`, `Vector3`, ...), re-exported so
/// that callers use the same version.
pub use nalgebra;

pub use camera::{Camera, Distortion, LensModel};
pub use error::{Error, Result};
pub use homography::HomographyMethod;
pub use ippe::{ippe, IppeRotations};
pub use plane::ModelPoints;
pub use pose::{Candidate, Pose, Solution};
pub use robust::{solve_ransac, RansacOptions, RobustSolution};
pub use solve::{
    solve, solve_normalized, solve_square, solve_square_normalized, square_object_points,
    SolveOptions,
};
pub use square_batch::solve_square_batch;

// The crate README's example runs as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeExample;
