//! Robust planar pose under outliers: LO-MSAC with the 4-point homography + IPPE minimal
//! solver (Chum, Matas & Kittler, "Locally Optimized RANSAC", DAGM 2003; Torr & Zisserman's
//! MSAC score, CVIU 2000), PROSAC ordering when a per-correspondence quality is given (Chum &
//! Matas, "Matching with PROSAC", CVPR 2005).
//!
//! Contract: `solve_ransac(model, image, camera, opts)` → the two IPPE candidates of the largest
//! consensus (best first, RMS in pixels over the inliers), the inlier mask, the inlier ratio and
//! the number of draws; [`Error::NoConsensus`] when no model has `min_inliers` inliers.
//! Deterministic for a seed; no global state; no allocation per hypothesis.
//!
//! Pipeline. The model is taken to its canonical plane frame once and the image points are
//! undistorted once. Each hypothesis draws 4 correspondences, rejects them unless they are in
//! general position in both sets (no three collinear relative to the sample's extent, and the
//! same triangle orientations up to one global sign, which every homography of points in front
//! of a camera preserves), fits the exact 4-point homography, and gives both IPPE poses at the
//! sample's centroid (Theorem 1). A sample whose own four points do not reproject within τ
//! under either pose holds an outlier (four points over-determine a pose) and is dropped
//! unscored. Each pose is scored by the truncated quadratic (MSAC) cost of its pixel residuals
//! through the full camera model, the points visited in a seeded random order under Wald's
//! sequential probability ratio test (Matas & Chum, ICCV 2005), which rejects a bad hypothesis
//! after a few dozen points, and with an early exit once both partial sums exceed the best
//! score. Every new best is locally optimised: IPPE + Harker–O'Leary on its
//! inliers (both branches), re-scored, the inliers re-selected, until the score stops falling.
//! The loop stops after `log(1 − confidence)/log(1 − w⁴·(1 − 1/A))` draws (w the best inlier
//! ratio, 1/A the sequential test's bound on rejecting a good hypothesis), counting every draw
//! but those degenerate in the model.
//! The final model is IPPE + HO on the final inliers; with `refine`, both branches are then
//! refined by iteratively reweighted Levenberg–Marquardt on the pixel reprojection error with
//! Tukey's biweight (Beaton & Tukey 1974) rather than on the hard inlier set: a hard cut at a
//! threshold of about 2σ drops the 14 % of true inliers with the largest noise and keeps points
//! that agree with the current model, which made the pose 30 % less accurate than the
//! maximum-likelihood pose on clean data. The biweight's scale is 10 σ̂, σ̂ estimated from the
//! inliers' median residual (corrected for their truncation at τ), kept within [τ, 5τ].

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::homography::{self, four_point, HomographyMethod};
use crate::ippe;
use crate::lm::{minimize, LeastSquares};
use crate::plane::{canonicalize, CanonicalFrame, ModelPoints, DEFAULT_PLANE_TOLERANCE};
use crate::pose::{rvec_to_rotation, Candidate, Pose, Solution};
use crate::refine::projection_residual;
use crate::reprojection::{check_finite, score_pair, Observations};
use crate::rng::SplitMix64;
use nalgebra::{SMatrix, SVector, Vector2, Vector3};

/// Points in a minimal sample.
pub const SAMPLE_SIZE: usize = 4;

/// A triangle of a sample is degenerate when twice its area is below this fraction of its
/// longest edge squared (its height is below 0.1 % of that edge): three points nearly on a line.
pub const MIN_TRIANGLE_SHAPE: f64 = 1e-3;

/// A minimal sample is scored only if its own points reproject within this multiple of the
/// threshold under one of its two poses.
const SAMPLE_SELF_FIT: f64 = 1.0;

/// Rounds of inlier re-selection in one local optimisation.
const LO_ROUNDS: usize = 4;

/// Levenberg–Marquardt steps per reweighting round of the final refinement.
const REFINE_ITERATIONS: usize = 2;

/// Reweighting rounds of the final refinement.
const REWEIGHT_ROUNDS: usize = 6;

/// Tukey's biweight scale on the residual norm, in units of the per-coordinate σ. 4.685σ is
/// the 95 %-efficiency scale of a 1-D residual; on 2-D residual norms 6σ still measured 10–30 %
/// less accurate than the maximum-likelihood pose of the true inliers at n = 1000, 10σ within
/// noise of it (`tests/robust.rs`), while an outlier uniform over a 640 × 480 image lands
/// within 10 px of its prediction with probability 1e-3.
const TUKEY_SCALE: f64 = 10.0;

/// Median of the norm of a 2D standard Gaussian (Rayleigh median, √(2 ln 2)).
const RAYLEIGH_MEDIAN: f64 = 1.177_410_022_515_474_7;

/// Options of [`solve_ransac`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct RansacOptions<'a> {
    /// Inlier threshold on the reprojection error, in pixels through the full camera model
    /// (intrinsics and distortion). Default 2.0.
    pub threshold: f64,
    /// Probability that at least one all-inlier sample was drawn when the loop stops. Default 0.9999.
    pub confidence: f64,
    /// Cap on the number of minimal samples drawn (those degenerate in the model excepted).
    /// Default 10000.
    pub max_iterations: usize,
    /// Seed of the sampler: the same seed and input give the same result.
    pub seed: u64,
    /// Per-correspondence quality, higher is better (e.g. `1 − ratio` of a ratio test, or a
    /// match score; pass `−distance` for descriptor distances). When given, samples are drawn
    /// from the best-ranked correspondences first (PROSAC). The stopping rule stays RANSAC's
    /// (on the global inlier ratio): PROSAC finds the consensus sooner, which pays off when
    /// `max_iterations` is the binding limit.
    pub quality: Option<&'a [f64]>,
    /// Refine both branches of the final model on the inliers' pixel reprojection error. Default true.
    pub refine: bool,
    /// Fewest inliers a consensus needs (≥ 4). Default 5: any 4 correspondences that a pose
    /// nearly fits would otherwise count as a consensus of purely random data.
    pub min_inliers: usize,
    /// Largest off-plane distance of 3D model points, relative to their RMS spread.
    pub plane_tolerance: f64,
}

impl Default for RansacOptions<'_> {
    fn default() -> Self {
        RansacOptions {
            threshold: 2.0,
            confidence: 0.9999,
            max_iterations: 10_000,
            seed: 0,
            quality: None,
            refine: true,
            min_inliers: 5,
            plane_tolerance: DEFAULT_PLANE_TOLERANCE,
        }
    }
}

impl<'a> RansacOptions<'a> {
    /// The defaults with PROSAC ordering by `quality` (higher is better).
    pub fn with_quality(quality: &'a [f64]) -> Self {
        RansacOptions {
            quality: Some(quality),
            ..Default::default()
        }
    }

    fn validate(&self, n: usize) -> Result<()> {
        if !(self.threshold > 0.0) || !self.threshold.is_finite() {
            return Err(Error::InvalidOption(format!(
                "threshold must be finite and > 0 pixels, got {}",
                self.threshold
            )));
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(Error::InvalidOption(format!(
                "confidence must be in (0, 1), got {}",
                self.confidence
            )));
        }
        if self.max_iterations == 0 {
            return Err(Error::InvalidOption(
                "max_iterations must be at least 1".into(),
            ));
        }
        if self.min_inliers < SAMPLE_SIZE {
            return Err(Error::InvalidOption(format!(
                "min_inliers must be at least {SAMPLE_SIZE}, got {}",
                self.min_inliers
            )));
        }
        if self.min_inliers > n {
            // Named up front: no draw could reach it, and "no consensus" would blame outliers.
            return Err(Error::InvalidOption(format!(
                "min_inliers = {} exceeds the {n} correspondences given (solve without \
                 outlier rejection, or lower min_inliers)",
                self.min_inliers
            )));
        }
        if let Some(q) = self.quality {
            if q.len() != n {
                return Err(Error::InvalidOption(format!(
                    "quality has {} entries for {n} correspondences",
                    q.len()
                )));
            }
            if let Some(index) = q.iter().position(|x| !x.is_finite()) {
                return Err(Error::NonFinite {
                    what: "quality",
                    index,
                });
            }
        }
        Ok(())
    }
}

/// The result of [`solve_ransac`].
#[derive(Debug, Clone, PartialEq)]
pub struct RobustSolution {
    /// Both IPPE candidates of the final model, best first. Their `rms` is over the inliers
    /// (pixels); `in_front` is over every model point.
    pub solution: Solution,
    /// `inliers[i]`: correspondence `i` reprojects within the threshold under the best candidate.
    pub inliers: Vec<bool>,
    /// Number of `true` entries of `inliers`.
    pub num_inliers: usize,
    /// `num_inliers / N`.
    pub inlier_ratio: f64,
    /// Minimal samples drawn, those degenerate in the model (three collinear model points)
    /// excepted: the count of the stopping rule.
    pub iterations: usize,
}

impl RobustSolution {
    /// The inlier correspondences, as `(model, image)` arrays for a follow-up computation on the
    /// consensus (e.g. [`crate::covariance`]). Model points as 3D (z = 0 for planar input).
    pub fn inlier_points(
        &self,
        model: ModelPoints<'_>,
        image: &[[f64; 2]],
    ) -> (Vec<[f64; 3]>, Vec<[f64; 2]>) {
        let mut obj = Vec::with_capacity(self.num_inliers);
        let mut img = Vec::with_capacity(self.num_inliers);
        for (i, &keep) in self.inliers.iter().enumerate() {
            if keep {
                let p = model.point(i);
                obj.push([p.x, p.y, p.z]);
                img.push(image[i]);
            }
        }
        (obj, img)
    }

    /// The covariance of each candidate over the inliers
    /// ([`crate::covariance::solution_covariances`] with `opts`; with σ estimated, 2N − 6 counts
    /// the inliers only). Computed only when called.
    pub fn covariances(
        &self,
        model: ModelPoints<'_>,
        image: &[[f64; 2]],
        camera: &Camera,
        opts: &crate::covariance::CovarianceOptions,
    ) -> Result<[crate::covariance::PoseCovariance; 2]> {
        let (obj, img) = self.inlier_points(model, image);
        let obs = Observations::Pixels {
            camera,
            points: &img,
        };
        crate::covariance::solution_covariances(
            &self.solution.candidates,
            ModelPoints::Spatial(&obj),
            obs,
            opts,
        )
    }
}

/// True when the four points are in general position: no three within [`MIN_TRIANGLE_SHAPE`] of
/// a line (relative to the triangle's longest edge). Returns the signs of the four triangle
/// orientations (`+1`/`−1`) when they are, `None` otherwise.
#[inline]
fn triangle_signs(p: &[Vector2<f64>; 4]) -> Option<[f64; 4]> {
    const TRIPLES: [(usize, usize, usize); 4] = [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)];
    let mut signs = [0.0; 4];
    for (s, &(i, j, k)) in signs.iter_mut().zip(&TRIPLES) {
        let (a, b) = (p[j] - p[i], p[k] - p[i]);
        let c = p[k] - p[j];
        let cross = a.x * b.y - a.y * b.x;
        let longest = a.norm_squared().max(b.norm_squared()).max(c.norm_squared());
        if !(cross.abs() > MIN_TRIANGLE_SHAPE * longest) {
            return None;
        }
        *s = cross.signum();
    }
    Some(signs)
}

/// The test applied to every minimal sample before it is solved: model points `u` and
/// normalised image points `q` each in general position (no three nearly collinear, relative to
/// the triangle's extent), and every triangle's orientation kept or every one reversed (a
/// homography of points in front of the camera cannot flip some and not others).
pub fn sample_in_general_position(u: &[Vector2<f64>; 4], q: &[Vector2<f64>; 4]) -> bool {
    triangle_signs(u).is_some_and(|su| image_agrees(&su, q))
}

/// The image half of [`sample_in_general_position`], given the model's triangle signs.
#[inline]
fn image_agrees(su: &[f64; 4], q: &[Vector2<f64>; 4]) -> bool {
    match triangle_signs(q) {
        Some(sq) => {
            let s = su[0] * sq[0];
            (1..4).all(|i| su[i] * sq[i] == s)
        }
        None => false,
    }
}

/// The minimal solver: the exact homography through four correspondences (canonical model
/// points `u`, normalised image points `q`), then both IPPE poses at the sample's centroid.
/// `None` for samples not in general position.
pub fn minimal_poses(u: &[Vector2<f64>; 4], q: &[Vector2<f64>; 4]) -> Option<[Pose; 2]> {
    if !sample_in_general_position(u, q) {
        return None;
    }
    solve_minimal(u, q)
}

#[inline]
fn solve_minimal(u: &[Vector2<f64>; 4], q: &[Vector2<f64>; 4]) -> Option<[Pose; 2]> {
    let h = four_point::homography(u, q).ok()?;
    let centroid = (u[0] + u[1] + u[2] + u[3]) * 0.25;
    ippe::solve_canonical(u, q, &h, &centroid).ok()
}

/// The truncated-quadratic scorer over all correspondences, in the canonical frame. The
/// correspondences are stored in a seeded random order so that the sequential test sees an
/// unbiased prefix whatever the input order.
struct Scorer<'a> {
    u: &'a [Vector2<f64>],
    /// Pixel observations; NaN where the point could not be undistorted (never an inlier: every
    /// comparison with NaN is false and `f64::min` ignores it).
    px: &'a [Vector2<f64>],
    camera: &'a Camera,
    undistorted: bool,
    tau2: f64,
}

/// What the sequential test of a hypothesis pair decided.
enum Verdict {
    /// Both poses rejected after `tested` points, with these inlier counts among them.
    Rejected { tested: usize, inliers: [usize; 2] },
    /// MSAC scores of both poses; a score is exact only while below the bound it was given.
    Scored([f64; 2]),
}

/// Wald's sequential probability ratio test on the inlier indicators (Matas & Chum,
/// "Randomized RANSAC with Sequential Probability Ratio Test", ICCV 2005): a hypothesis is
/// rejected once the likelihood ratio of "bad model" (a point is an inlier with probability δ)
/// over "good model" (probability ε) exceeds `A`; a good model is rejected with probability at
/// most 1/A, which the stopping rule accounts for.
#[derive(Clone, Copy)]
struct Sprt {
    /// ln(δ/ε) and ln((1 − δ)/(1 − ε)): the ratio's step per inlier and per outlier.
    step_inlier: f64,
    step_outlier: f64,
    /// Running estimate of δ from the rejected hypotheses.
    delta_sum: f64,
    delta_count: f64,
    active: bool,
}

/// ln A of the sequential test.
const SPRT_LOG_A: f64 = 6.907_755_278_982_137; // ln 1000

impl Sprt {
    fn new() -> Self {
        Sprt {
            step_inlier: 0.0,
            step_outlier: 0.0,
            // A prior worth 10 hypotheses at δ = 1 %.
            delta_sum: 0.1,
            delta_count: 10.0,
            active: false,
        }
    }

    /// Re-derives the steps for the best inlier ratio `epsilon`; the test is off while ε is not
    /// clearly above δ.
    fn update(&mut self, epsilon: f64) {
        let delta = (self.delta_sum / self.delta_count).clamp(1e-4, 0.5);
        self.active = epsilon < 1.0 && epsilon > 2.0 * delta;
        if self.active {
            self.step_inlier = (delta / epsilon).ln();
            self.step_outlier = ((1.0 - delta) / (1.0 - epsilon)).ln();
        }
    }

    fn record_rejection(&mut self, tested: usize, inliers: [usize; 2]) {
        for k in inliers {
            self.delta_sum += k as f64 / tested as f64;
            self.delta_count += 1.0;
        }
    }
}

impl Scorer<'_> {
    /// Squared pixel error of correspondence `i` under `pose`; `inf` behind the camera, NaN
    /// for a point that could not be undistorted.
    #[inline]
    fn squared_error(&self, pose: &Pose, i: usize) -> f64 {
        self.squared_error_of(pose, &self.u[i], &self.px[i])
    }

    /// Squared pixel error of model point `u` observed at `px` under `pose`.
    #[inline]
    fn squared_error_of(&self, pose: &Pose, u: &Vector2<f64>, px: &Vector2<f64>) -> f64 {
        let (r, t) = (&pose.r, &pose.t);
        let x = Vector3::new(
            r[(0, 0)] * u.x + r[(0, 1)] * u.y + t.x,
            r[(1, 0)] * u.x + r[(1, 1)] * u.y + t.y,
            r[(2, 0)] * u.x + r[(2, 1)] * u.y + t.z,
        );
        if !(x.z > 0.0) {
            return f64::INFINITY;
        }
        let p = if self.undistorted {
            let k = &self.camera.k;
            let iz = 1.0 / x.z;
            let (nx, ny) = (x.x * iz, x.y * iz);
            Vector2::new(
                k[(0, 0)] * nx + k[(0, 1)] * ny + k[(0, 2)],
                k[(1, 1)] * ny + k[(1, 2)],
            )
        } else {
            self.camera.project(&x)
        };
        (p - px).norm_squared()
    }

    /// MSAC scores `Σ min(eᵢ², τ²)` of both poses under the sequential test: the scan stops
    /// when the test rejects both, or once both partial sums reach `bound`.
    fn test_pair(&self, poses: &[Pose; 2], bound: f64, sprt: &Sprt) -> Verdict {
        if self.undistorted {
            let k = &self.camera.k;
            let (k00, k01, k02, k11, k12) = (k[(0, 0)], k[(0, 1)], k[(0, 2)], k[(1, 1)], k[(1, 2)]);
            self.scan(poses, bound, sprt, |x, y, z| {
                let iz = 1.0 / z;
                let (nx, ny) = (x * iz, y * iz);
                (k00 * nx + k01 * ny + k02, k11 * ny + k12)
            })
        } else {
            self.scan(poses, bound, sprt, |x, y, z| {
                let p = self.camera.project(&Vector3::new(x, y, z));
                (p.x, p.y)
            })
        }
    }

    /// The loop of [`Scorer::test_pair`] with the projection inlined (the hot loop of the
    /// estimator: the pose entries are hoisted into scalars).
    #[inline(always)]
    fn scan(
        &self,
        poses: &[Pose; 2],
        bound: f64,
        sprt: &Sprt,
        project: impl Fn(f64, f64, f64) -> (f64, f64),
    ) -> Verdict {
        let coeffs = poses.map(|p| {
            let (r, t) = (&p.r, &p.t);
            [
                r[(0, 0)],
                r[(0, 1)],
                r[(1, 0)],
                r[(1, 1)],
                r[(2, 0)],
                r[(2, 1)],
                t.x,
                t.y,
                t.z,
            ]
        });
        let tau2 = self.tau2;
        let mut s = [0.0f64; 2];
        let mut llr = [0.0f64; 2];
        let mut inliers = [0usize; 2];
        for (i, (u, px)) in self.u.iter().zip(self.px).enumerate() {
            for k in 0..2 {
                let c = &coeffs[k];
                let z = c[4] * u.x + c[5] * u.y + c[8];
                let e2 = if z > 0.0 {
                    let (x, y) = project(
                        c[0] * u.x + c[1] * u.y + c[6],
                        c[2] * u.x + c[3] * u.y + c[7],
                        z,
                    );
                    let (dx, dy) = (x - px.x, y - px.y);
                    dx * dx + dy * dy
                } else {
                    f64::INFINITY
                };
                let inlier = e2 < tau2;
                s[k] += if inlier { e2 } else { tau2 };
                inliers[k] += inlier as usize;
                llr[k] += if inlier {
                    sprt.step_inlier
                } else {
                    sprt.step_outlier
                };
            }
            if sprt.active && llr[0] > SPRT_LOG_A && llr[1] > SPRT_LOG_A {
                return Verdict::Rejected {
                    tested: i + 1,
                    inliers,
                };
            }
            if s[0] >= bound && s[1] >= bound {
                break;
            }
        }
        Verdict::Scored(s)
    }

    /// [`Scorer::test_pair`] without the sequential test.
    fn score_pair(&self, poses: &[Pose; 2], bound: f64) -> [f64; 2] {
        match self.test_pair(poses, bound, &Sprt::new()) {
            Verdict::Scored(s) => s,
            Verdict::Rejected { .. } => [f64::INFINITY; 2],
        }
    }

    fn score(&self, pose: &Pose) -> f64 {
        (0..self.u.len())
            .map(|i| self.squared_error(pose, i).min(self.tau2))
            .sum()
    }

    fn count_inliers(&self, pose: &Pose) -> usize {
        (0..self.u.len())
            .filter(|&i| self.squared_error(pose, i) < self.tau2)
            .count()
    }
}

/// Reused buffers of the inlier subset (canonical model points, normalised and pixel images).
#[derive(Default)]
struct InlierSet {
    u: Vec<Vector2<f64>>,
    q: Vec<Vector2<f64>>,
    /// Residual norms of the inliers (pixels), for the noise estimate.
    residuals: Vec<f64>,
}

impl InlierSet {
    fn collect(&mut self, scorer: &Scorer<'_>, q: &[Vector2<f64>], pose: &Pose) -> usize {
        self.u.clear();
        self.q.clear();
        self.residuals.clear();
        for (i, qi) in q.iter().enumerate() {
            let e2 = scorer.squared_error(pose, i);
            if e2 < scorer.tau2 {
                self.u.push(scorer.u[i]);
                self.q.push(*qi);
                self.residuals.push(e2.sqrt());
            }
        }
        self.u.len()
    }

    /// Both IPPE + Harker–O'Leary poses of the inlier subset, at its centroid.
    fn ippe_ho(&self) -> Option<[Pose; 2]> {
        let h = homography::estimate(HomographyMethod::HarkerOLeary, &self.u, &self.q).ok()?;
        let n = self.u.len() as f64;
        let centroid = self.u.iter().fold(Vector2::zeros(), |a, b| a + b) / n;
        ippe::solve_canonical(&self.u, &self.q, &h, &centroid).ok()
    }

    /// Per-coordinate noise σ̂ of the inliers from their median residual norm, in pixels.
    fn sigma(&mut self, tau: f64) -> f64 {
        let mid = self.residuals.len() / 2;
        let (_, m, _) = self.residuals.select_nth_unstable_by(mid, f64::total_cmp);
        let m = *m;
        // The inliers are the residuals below τ: the median of a Rayleigh law truncated at τ
        // satisfies F(m) = F(τ)/2, F(r) = 1 − exp(−r²/2σ²). A fixed point in σ from the
        // untruncated estimate (it converges in a few steps for m < τ/2·√2).
        let mut sigma = m / RAYLEIGH_MEDIAN;
        for _ in 0..8 {
            let f_tau = -(-(tau * tau) / (2.0 * sigma * sigma)).exp_m1();
            let next = m / (-2.0 * (-0.5 * f_tau).ln_1p()).sqrt();
            if !next.is_finite() {
                break;
            }
            sigma = next;
        }
        sigma
    }
}

/// The weighted reprojection cost of the final refinement, in the canonical frame:
/// `Σ wᵢ ‖proj(R·uᵢ + t) − pxᵢ‖²` over the points of non-zero weight.
struct WeightedReprojection<'a> {
    u: &'a [Vector2<f64>],
    px: &'a [Vector2<f64>],
    weights: &'a [f64],
    camera: &'a Camera,
}

impl WeightedReprojection<'_> {
    fn for_each(
        &self,
        pose: &Pose,
        mut f: impl FnMut(f64, &Vector2<f64>, &SMatrix<f64, 2, 6>),
    ) -> Option<()> {
        for i in 0..self.u.len() {
            let w = self.weights[i];
            if w > 0.0 {
                let x = Vector3::new(self.u[i].x, self.u[i].y, 0.0);
                let (r, j) = projection_residual(pose, &x, &self.px[i], Some(self.camera))?;
                f(w, &r, &j);
            }
        }
        Some(())
    }
}

impl LeastSquares<6> for WeightedReprojection<'_> {
    type Params = Pose;

    fn cost(&self, pose: &Pose) -> Option<f64> {
        let mut c = 0.0;
        self.for_each(pose, |w, r, _| c += w * r.norm_squared())?;
        c.is_finite().then_some(c)
    }

    fn normal_equations(&self, pose: &Pose) -> Option<(f64, SMatrix<f64, 6, 6>, SVector<f64, 6>)> {
        let mut c = 0.0;
        let mut jtj = SMatrix::<f64, 6, 6>::zeros();
        let mut jtr = SVector::<f64, 6>::zeros();
        self.for_each(pose, |w, r, j| {
            c += w * r.norm_squared();
            jtj += j.transpose() * j * w;
            jtr += j.transpose() * r * w;
        })?;
        c.is_finite().then_some((c, jtj, jtr))
    }

    fn retract(&self, pose: &Pose, d: &SVector<f64, 6>) -> Pose {
        // The parametrisation of crate::refine: R·exp([δω]ₓ), t + δt.
        let dw = Vector3::new(d[0], d[1], d[2]);
        Pose::new(
            pose.r * rvec_to_rotation(&dw),
            pose.t + Vector3::new(d[3], d[4], d[5]),
        )
    }
}

/// Iteratively reweighted refinement of `pose` with Tukey's biweight of scale `c` pixels over
/// every usable correspondence; `pose` itself where the cost is undefined.
fn refine_tukey(pose: &Pose, scorer: &Scorer<'_>, c: f64, weights: &mut Vec<f64>) -> Pose {
    let c2 = c * c;
    let mut current = *pose;
    for _ in 0..REWEIGHT_ROUNDS {
        weights.clear();
        let mut support = 0usize;
        for i in 0..scorer.u.len() {
            let e2 = scorer.squared_error(&current, i);
            let w = if e2 < c2 {
                let a = 1.0 - e2 / c2;
                a * a
            } else {
                0.0
            };
            support += (w > 0.0) as usize;
            weights.push(w);
        }
        if support < SAMPLE_SIZE {
            break;
        }
        let cost = WeightedReprojection {
            u: scorer.u,
            px: scorer.px,
            weights,
            camera: scorer.camera,
        };
        let Some(o) = minimize(&cost, current, REFINE_ITERATIONS) else {
            break;
        };
        let moved = o.params.rotation_distance(&current)
            + (o.params.t - current.t).norm() / current.t.norm().max(f64::MIN_POSITIVE);
        current = o.params;
        if o.iterations == 0 || moved < 1e-9 {
            break;
        }
    }
    current
}

/// The best model so far: its pose (canonical frame) and MSAC score.
#[derive(Clone, Copy)]
struct Best {
    pose: Pose,
    score: f64,
}

/// Local optimisation: IPPE + HO on the inliers (both branches), keep what lowers the score,
/// re-select the inliers, repeat while the score falls.
fn local_optimize(best: &mut Best, scorer: &Scorer<'_>, q: &[Vector2<f64>], set: &mut InlierSet) {
    for _ in 0..LO_ROUNDS {
        if set.collect(scorer, q, &best.pose) < SAMPLE_SIZE + 1 {
            return;
        }
        let Some(poses) = set.ippe_ho() else { return };
        let s = scorer.score_pair(&poses, best.score);
        let k = if s[1] < s[0] { 1 } else { 0 };
        if !(s[k] < best.score) {
            return;
        }
        *best = Best {
            pose: poses[k],
            score: s[k],
        };
    }
}

/// Hypotheses needed so that an all-inlier sample has been drawn with probability `confidence`.
fn required_iterations(inlier_ratio: f64, confidence: f64, cap: usize) -> usize {
    // A good sample is found and survives the sequential test (rejected with probability ≤ 1/A).
    let p_good = inlier_ratio.powi(SAMPLE_SIZE as i32) * (1.0 - (-SPRT_LOG_A).exp());
    if inlier_ratio >= 1.0 {
        return 1;
    }
    if !(p_good > 0.0) {
        return cap;
    }
    let k = (1.0 - confidence).ln() / (-p_good).ln_1p();
    if k.is_finite() && k < cap as f64 {
        (k.ceil() as usize).max(1)
    } else {
        cap
    }
}

/// Draws minimal samples: uniformly, or by PROSAC's growth schedule over a quality ranking.
struct Sampler {
    rng: SplitMix64,
    /// Correspondence indices in sampling order (quality descending for PROSAC).
    order: Vec<usize>,
    prosac: Option<Prosac>,
}

/// PROSAC's state (Chum & Matas 2005, §2): samples come from the top `n` correspondences, `n`
/// growing so that after `T_N` samples the draws are those of RANSAC.
struct Prosac {
    n: usize,
    /// T_n, the expected number of samples drawn from the top n among T_N uniform ones.
    t_n: f64,
    /// T'_n, the iteration at which the top set grows to n + 1.
    t_n_prime: usize,
}

impl Sampler {
    fn new(order: Vec<usize>, seed: u64, prosac: bool, t_total: usize) -> Self {
        let n_all = order.len();
        let prosac = (prosac && n_all > SAMPLE_SIZE).then(|| {
            // T_m = T_N · C(m, m)/C(N, m).
            let mut t_m = t_total as f64;
            for i in 0..SAMPLE_SIZE {
                t_m *= (SAMPLE_SIZE - i) as f64 / (n_all - i) as f64;
            }
            Prosac {
                n: SAMPLE_SIZE,
                t_n: t_m,
                t_n_prime: 1,
            }
        });
        Sampler {
            rng: SplitMix64::new(seed),
            order,
            prosac,
        }
    }

    /// `k` distinct positions in `0..n` into `out[..k]` (positions already in `out[k..]` are
    /// avoided too).
    fn distinct(&mut self, n: usize, out: &mut [usize; 4], k: usize) {
        let mut filled = 0;
        while filled < k {
            let c = self.rng.below(n);
            if !out[..filled].contains(&c) && !out[k..].contains(&c) {
                out[filled] = c;
                filled += 1;
            }
        }
    }

    /// Indices of the `t`-th sample (t counts from 1).
    fn sample(&mut self, t: usize) -> [usize; 4] {
        let n_all = self.order.len();
        let mut pos = [usize::MAX; 4];
        let draw_from_top = match &mut self.prosac {
            Some(p) => {
                if t > p.t_n_prime && p.n < n_all {
                    p.n += 1;
                    let t_next = p.t_n * p.n as f64 / (p.n - SAMPLE_SIZE) as f64;
                    p.t_n_prime += (t_next - p.t_n).ceil().max(0.0) as usize;
                    p.t_n = t_next;
                }
                if p.t_n_prime < t {
                    Some((p.n, false))
                } else {
                    Some((p.n, true))
                }
            }
            None => None,
        };
        match draw_from_top {
            // The newest point of the top set with three from the rest of it.
            Some((n, true)) => {
                pos[3] = n - 1;
                self.distinct(n - 1, &mut pos, 3);
            }
            Some((n, false)) => self.distinct(n, &mut pos, 4),
            None => self.distinct(n_all, &mut pos, 4),
        }
        pos.map(|p| self.order[p])
    }
}

/// Robust pose of a plane from correspondences with outliers (LO-MSAC + IPPE, see the module
/// documentation).
///
/// `model`: (N, 2) points on z = 0 or (N, 3) coplanar points, any units; `image`: (N, 2)
/// pixels; N ≥ 4. Errors: bad input as [`crate::solve::solve`] does (counts, non-finite
/// values, collinear or non-planar model), [`Error::InvalidOption`] for out-of-range options,
/// [`Error::NoConsensus`] when no model has `opts.min_inliers` inliers. Image points that cannot
/// be undistorted are treated as outliers.
pub fn solve_ransac(
    model: ModelPoints<'_>,
    image: &[[f64; 2]],
    camera: &Camera,
    opts: &RansacOptions<'_>,
) -> Result<RobustSolution> {
    crate::solve::check_counts(model.len(), image.len(), SAMPLE_SIZE)?;
    opts.validate(image.len())?;
    let n = image.len();

    let mut u = Vec::new();
    let frame = canonicalize(model, opts.plane_tolerance, &mut u)?;
    let mut q = Vec::with_capacity(n);
    let mut px = Vec::with_capacity(n);
    let mut usable = Vec::with_capacity(n);
    for (i, p) in image.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(Error::NonFinite {
                what: "image_points",
                index: i,
            });
        }
        let pv = Vector2::new(p[0], p[1]);
        match camera.normalize(pv, i) {
            Ok(qi) => {
                q.push(qi);
                px.push(pv);
                usable.push(true);
            }
            Err(_) => {
                q.push(Vector2::zeros());
                px.push(Vector2::new(f64::NAN, f64::NAN));
                usable.push(false);
            }
        }
    }
    let mut order: Vec<usize> = (0..n).filter(|&i| usable[i]).collect();
    if order.len() < SAMPLE_SIZE {
        return Err(Error::NoConsensus {
            inliers: 0,
            needed: opts.min_inliers,
        });
    }
    if let Some(quality) = opts.quality {
        // Stable: equal qualities keep their input order, so the run is reproducible.
        order.sort_by(|&a, &b| quality[b].total_cmp(&quality[a]));
    }

    // The scorer's copy of the data in a seeded random order (Fisher–Yates).
    let mut rng = SplitMix64::new(opts.seed ^ 0x5eed_5c0e_0000_0000);
    let mut perm: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        perm.swap(i, rng.below(i + 1));
    }
    let u_s: Vec<Vector2<f64>> = perm.iter().map(|&i| u[i]).collect();
    let q_s: Vec<Vector2<f64>> = perm.iter().map(|&i| q[i]).collect();
    let px_s: Vec<Vector2<f64>> = perm.iter().map(|&i| px[i]).collect();
    let scorer = Scorer {
        u: &u_s,
        px: &px_s,
        camera,
        undistorted: camera.distortion.is_zero(),
        tau2: opts.threshold * opts.threshold,
    };
    let mut sampler = Sampler::new(
        order,
        opts.seed,
        opts.quality.is_some(),
        opts.max_iterations,
    );
    let mut sprt = Sprt::new();
    let mut set = InlierSet::default();
    let mut best = Best {
        pose: Pose::identity(),
        score: f64::INFINITY,
    };
    let mut best_inliers = 0usize;
    let mut needed = opts.max_iterations;
    let mut iterations = 0usize;
    // Model-degenerate samples do not count; bound them so degenerate data terminates.
    let max_draws = opts.max_iterations.saturating_mul(10);
    let (mut u4, mut q4) = ([Vector2::zeros(); 4], [Vector2::zeros(); 4]);
    for draw in 1..=max_draws {
        if iterations >= needed {
            break;
        }
        let idx = sampler.sample(draw);
        for k in 0..SAMPLE_SIZE {
            u4[k] = u[idx[k]];
            q4[k] = q[idx[k]];
        }
        // Samples degenerate in the model (three points of a grid row) are not draws of the
        // stopping rule, which counts samples that could give a model; every other one counts,
        // whether or not its image points pass, so that the rule's (1 − w⁴)^k is per draw.
        let Some(model_signs) = triangle_signs(&u4) else {
            continue;
        };
        iterations += 1;
        if !image_agrees(&model_signs, &q4) {
            continue;
        }
        let Some(poses) = solve_minimal(&u4, &q4) else {
            continue;
        };
        // A sample's own points over-determine the pose (8 coordinates, 6 parameters): when
        // they do not fit the pose they generated within SAMPLE_SELF_FIT · τ, the sample holds
        // an outlier and is not scored.
        let self_fit = |pose: &Pose| {
            (0..SAMPLE_SIZE).all(|k| {
                scorer.squared_error_of(pose, &u[idx[k]], &px[idx[k]])
                    < SAMPLE_SELF_FIT * SAMPLE_SELF_FIT * scorer.tau2
            })
        };
        if !self_fit(&poses[0]) && !self_fit(&poses[1]) {
            continue;
        }
        let s = match scorer.test_pair(&poses, best.score, &sprt) {
            Verdict::Scored(s) => s,
            Verdict::Rejected { tested, inliers } => {
                sprt.record_rejection(tested, inliers);
                continue;
            }
        };
        let k = if s[1] < s[0] { 1 } else { 0 };
        if s[k] < best.score {
            best = Best {
                pose: poses[k],
                score: s[k],
            };
            local_optimize(&mut best, &scorer, &q_s, &mut set);
            let count = scorer.count_inliers(&best.pose);
            if count > best_inliers {
                best_inliers = count;
                let epsilon = count as f64 / n as f64;
                needed = required_iterations(epsilon, opts.confidence, opts.max_iterations);
                sprt.update(epsilon);
            }
        }
    }
    if best_inliers < opts.min_inliers || !best.score.is_finite() {
        return Err(Error::NoConsensus {
            inliers: best_inliers,
            needed: opts.min_inliers,
        });
    }

    let (poses, shuffled_inliers) = final_model(&best, &scorer, &q_s, &mut set, opts);
    let mut inliers = vec![false; n];
    for (s_i, &i) in perm.iter().enumerate() {
        inliers[i] = shuffled_inliers[s_i];
    }
    let num_inliers = inliers.iter().filter(|&&b| b).count();
    if num_inliers < opts.min_inliers {
        return Err(Error::NoConsensus {
            inliers: num_inliers,
            needed: opts.min_inliers,
        });
    }
    let solution = score_on_inliers(&frame, &poses, model, image, camera, &inliers)?;
    Ok(RobustSolution {
        solution,
        inliers,
        num_inliers,
        inlier_ratio: num_inliers as f64 / n as f64,
        iterations,
    })
}

/// Both branches of the final model (canonical frame, the better on the MSAC score first) and
/// the inlier mask of the better one.
fn final_model(
    best: &Best,
    scorer: &Scorer<'_>,
    q: &[Vector2<f64>],
    set: &mut InlierSet,
    opts: &RansacOptions<'_>,
) -> ([Pose; 2], Vec<bool>) {
    let mut pair = [best.pose, best.pose];
    if set.collect(scorer, q, &best.pose) >= SAMPLE_SIZE {
        if let Some(p) = set.ippe_ho() {
            pair = p;
        }
        if opts.refine {
            let c = (TUKEY_SCALE * set.sigma(opts.threshold))
                .clamp(opts.threshold, 5.0 * opts.threshold);
            let mut weights = Vec::with_capacity(scorer.u.len());
            pair = pair.map(|p| refine_tukey(&p, scorer, c, &mut weights));
        }
    }
    let mut s = [scorer.score(&pair[0]), scorer.score(&pair[1])];
    // The inlier fit is kept unless it lost the consensus (it cannot on sane data: a guard
    // against a refinement pulled away by a degenerate inlier set).
    if !(s[0].min(s[1]) <= best.score.max(f64::MIN_POSITIVE) * 1.5) {
        pair = [best.pose, pair[if s[1] < s[0] { 1 } else { 0 }]];
        s = [best.score, f64::INFINITY];
    }
    if s[1] < s[0] {
        pair.swap(0, 1);
    }
    let inliers = (0..scorer.u.len())
        .map(|i| scorer.squared_error(&pair[0], i) < scorer.tau2)
        .collect();
    (pair, inliers)
}

/// The candidates in the user's frame: RMS over the inliers, in-front over every model point,
/// sorted best first.
fn score_on_inliers(
    frame: &CanonicalFrame,
    poses: &[Pose; 2],
    model: ModelPoints<'_>,
    image: &[[f64; 2]],
    camera: &Camera,
    inliers: &[bool],
) -> Result<Solution> {
    let user = poses.map(|p| frame.pose_to_user(&p));
    let mut obj = Vec::with_capacity(inliers.len());
    let mut img = Vec::with_capacity(inliers.len());
    for (i, &keep) in inliers.iter().enumerate() {
        if keep {
            let p = model.point(i);
            obj.push([p.x, p.y, p.z]);
            img.push(image[i]);
        }
    }
    let mut c: [Candidate; 2] = score_pair(
        &user,
        ModelPoints::Spatial(&obj),
        Observations::Pixels {
            camera,
            points: &img,
        },
    );
    for cand in &mut c {
        check_finite(cand)?;
        cand.in_front = (0..model.len()).all(|i| cand.pose.transform(&model.point(i)).z > 0.0);
    }
    if c[1].rms < c[0].rms {
        c.swap(0, 1);
    }
    Ok(Solution {
        candidates: c,
        plane_deviation: frame.plane_deviation,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn required_iterations_follows_the_formula() {
        // w = 0.5, s = 4: log(1e-4)/log(1 - 1/16) = 142.7.
        assert_eq!(required_iterations(0.5, 0.9999, 10_000), 143);
        assert_eq!(required_iterations(1.0, 0.9999, 10_000), 1);
        assert_eq!(required_iterations(0.0, 0.9999, 10_000), 10_000);
        assert_eq!(required_iterations(0.05, 0.9999, 10_000), 10_000);
    }

    #[test]
    fn prosac_starts_with_the_best_ranked_points() {
        let order: Vec<usize> = (0..100).rev().collect();
        let mut s = Sampler::new(order, 7, true, 10_000);
        // The first sample is the top four of the ranking.
        let mut first = s.sample(1);
        first.sort_unstable();
        assert_eq!(first, [96, 97, 98, 99]);
        // Early samples stay within the top ranks.
        for t in 2..20 {
            assert!(s.sample(t).iter().all(|&i| i >= 80), "t = {t}");
        }
    }
}
