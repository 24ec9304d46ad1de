//! The one error type of planarpose. Every fallible function returns it; none panics on bad input.

use std::fmt;

/// Why a pose could not be computed. Each variant names the offending input.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// Fewer correspondences than the method needs.
    TooFewPoints {
        /// Correspondences the method needs.
        needed: usize,
        /// Correspondences given.
        got: usize,
    },
    /// Object and image point arrays differ in length.
    CountMismatch {
        /// Number of object (model) points.
        object: usize,
        /// Number of image points.
        image: usize,
    },
    /// A NaN or infinity in an input array (`what` names the array, `index` the point).
    NonFinite {
        /// The input array (`"object_points"`, `"image_points"`, `"u0"`, ...).
        what: &'static str,
        /// Index of the first non-finite value: its point in a point list, its row in `K`, its
        /// entry in any other input.
        index: usize,
    },
    /// All model points coincide (or are within rounding of each other).
    CoincidentPoints,
    /// The model points lie on a line: a plane's pose is not defined by them.
    CollinearPoints,
    /// 3D model points are not coplanar: `deviation` is the largest distance to the best-fitting
    /// plane divided by the points' RMS distance from their centroid; `tolerance` is the limit.
    NotPlanar {
        /// Largest distance to the fitted plane over the RMS in-plane spread (unit-free).
        deviation: f64,
        /// The accepted limit of `deviation` (`plane_tolerance`).
        tolerance: f64,
    },
    /// Fewer than four model points in general position (all but at most one collinear, or
    /// ≤ 3 distinct points): no homography is defined. `measure` is
    /// [`crate::validate::general_position`], `tolerance` its limit.
    NotInGeneralPosition {
        /// The general-position measure, in (0, 1] (unit-free).
        measure: f64,
        /// The smallest accepted measure.
        tolerance: f64,
    },
    /// The configuration determines the pose only to worse than `limit` (relative) in rounding
    /// alone: `what` names the configuration, `measure` is the predicted relative error.
    IllConditioned {
        /// The configuration (e.g. "the four-point homography").
        what: &'static str,
        /// Predicted relative error from rounding alone.
        measure: f64,
        /// The largest accepted `measure`.
        limit: f64,
    },
    /// The estimated homography has rank < 2, or its Jacobian at the model centroid is zero:
    /// the image points are (nearly) collinear or coincident, or the centroid maps to infinity.
    DegenerateHomography,
    /// A square marker's side length must be finite and > 0.
    InvalidSideLength(f64),
    /// The camera matrix is not an invertible upper-triangular intrinsic matrix
    /// (it needs fx, fy != 0, a zero bottom-left block and K\[2,2\] = 1).
    InvalidCameraMatrix(&'static str),
    /// OpenCV distortion vectors have 4, 5, 8, 12 or 14 coefficients.
    InvalidDistortion {
        /// Number of coefficients given.
        len: usize,
    },
    /// Image point `index` has no undistorted preimage on the lens model's one-to-one range (it
    /// lies beyond the model's fold-over radius, or, for the fisheye model, 90° or more off axis).
    UndistortionFailed {
        /// Index of the image point.
        index: usize,
    },
    /// A method option is out of range or not understood.
    InvalidOption(String),
    /// A result overflowed double precision (`what` names it): the coordinates are beyond the
    /// representable scale of the computation (squares of ~1e154 overflow).
    Overflow(&'static str),
    /// A candidate puts a model point exactly on the camera plane (z = 0), where its projection,
    /// and so its reprojection error, is undefined.
    PointOnCameraPlane,
    /// A numerical step failed that valid input cannot make fail (reported instead of a NaN).
    Numerical(&'static str),
    /// Robust estimation found no model with at least `needed` inliers (the best had `inliers`).
    NoConsensus {
        /// Inliers of the best model found.
        inliers: usize,
        /// The fewest inliers accepted (`min_inliers`).
        needed: usize,
    },
    /// The noise level cannot be estimated from the residuals: 2N − 6 = `dof` degrees of freedom
    /// are too few (a square marker has 2); give `sigma_px`.
    SigmaRequired {
        /// Residual degrees of freedom, 2N − 6.
        dof: usize,
    },
    /// A covariance could not be computed or represented (the reason says which).
    Covariance(&'static str),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::TooFewPoints { needed, got } => {
                write!(f, "need at least {needed} point correspondences, got {got}")
            }
            Error::CountMismatch { object, image } => write!(
                f,
                "object_points has {object} points but image_points has {image}: they must correspond one to one"
            ),
            Error::NonFinite { what, index } => {
                // The index counts points in point lists, rows in K, entries elsewhere.
                let unit = match *what {
                    "image_points" | "object_points" => "point",
                    "camera_matrix" => "row",
                    _ => "entry",
                };
                write!(f, "{what} contains a non-finite value (NaN or inf) at {unit} {index}")
            }
            Error::CoincidentPoints => write!(f, "object_points are all coincident"),
            Error::CollinearPoints => write!(
                f,
                "object_points are collinear: at least 3 of them must not lie on one line"
            ),
            Error::NotPlanar { deviation, tolerance } => write!(
                f,
                "object_points are not coplanar: the largest distance to their best-fitting plane is {deviation:.3e} \
                 of their spread (tolerance {tolerance:.1e})"
            ),
            Error::NotInGeneralPosition { measure, tolerance } => write!(
                f,
                "object_points have fewer than 4 points in general position (all but at most one \
                 are collinear, or fewer than 4 are distinct): general-position measure \
                 {measure:.2e} < {tolerance:.1e}"
            ),
            Error::IllConditioned { what, measure, limit } => write!(
                f,
                "the configuration is ill-conditioned: {what}; rounding alone would leave a relative \
                 pose error of about {measure:.1e} (limit {limit:.0e})"
            ),
            Error::DegenerateHomography => write!(
                f,
                "degenerate homography: image_points are collinear or coincident (rank < 2), \
                 or the model centroid maps to infinity"
            ),
            Error::InvalidSideLength(s) => {
                write!(f, "side_length must be finite and > 0 (and not subnormal), got {s}")
            }
            Error::InvalidCameraMatrix(why) => write!(f, "camera_matrix is invalid: {why}"),
            Error::InvalidDistortion { len } => write!(
                f,
                "dist_coeffs must have 4, 5, 8, 12 or 14 coefficients (OpenCV's model), got {len}"
            ),
            Error::UndistortionFailed { index } => write!(
                f,
                "image_points[{index}] cannot be undistorted: it lies outside the range where the lens model is one to one (beyond its fold-over radius)"
            ),
            Error::InvalidOption(why) => write!(f, "invalid option: {why}"),
            Error::Overflow(what) => write!(
                f,
                "{what} overflows double precision: the coordinates are beyond the representable \
                 scale (rescale the data)"
            ),
            Error::PointOnCameraPlane => write!(
                f,
                "a pose candidate puts a model point on the camera plane (z = 0), where its \
                 reprojection error is undefined"
            ),
            Error::Numerical(why) => write!(f, "numerical failure: {why}"),
            Error::NoConsensus { inliers, needed } => write!(
                f,
                "no consensus: the best model has {inliers} inliers, at least {needed} are needed \
                 (too many outliers, or the threshold is too small)"
            ),
            Error::SigmaRequired { dof } => write!(
                f,
                "sigma_px is required: the residuals have {dof} degrees of freedom (2N - 6), too few \
                 to estimate the image noise"
            ),
            Error::Covariance(why) => write!(f, "covariance unavailable: {why}"),
        }
    }
}

impl std::error::Error for Error {}

/// Shorthand used across the crate.
pub type Result<T> = std::result::Result<T, Error>;
