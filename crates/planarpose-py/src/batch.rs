//! `solve_batch` and `solve_square_batch`: M problems in one call, split over the cores for
//! large M, written straight into the structure-of-arrays buffers a `BatchSolution` exposes.

use crate::camera::{camera_arg, PyCamera};
use crate::convert::{
    bad, batch_points, copy_rows, f64_array, flag, homography_method, shape_str, side, with_f64,
    Opt,
};
use crate::covariance as cov;
use crate::types::{BatchBuffers, PyBatchSolution};
use nalgebra::Matrix6;
use numpy::PyUntypedArrayMethods;
use planarpose::reprojection::Observations;
use planarpose::{Camera, Error, ModelPoints, Result, Solution, SolveOptions};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};
use std::mem::MaybeUninit;
use std::ops::Range;

/// Batches at least this large are split over threads.
const PARALLEL_BATCH: usize = 256;

/// Items per task once split: large enough that rayon's hand-over is noise.
const TASK_ITEMS: usize = 256;

/// Output slots of a run of consecutive items, not yet initialised: [`Slots::write`] writes
/// every slot of its item (NaN, false or None where the item has no value), so the buffers are
/// never zero-filled first (that fill was a tenth of a square batch's profile).
struct Slots<'a> {
    r: &'a mut [MaybeUninit<f64>],
    t: &'a mut [MaybeUninit<f64>],
    rms: &'a mut [MaybeUninit<f64>],
    in_front: &'a mut [MaybeUninit<bool>],
    ok: &'a mut [MaybeUninit<bool>],
    ambiguity: &'a mut [MaybeUninit<f64>],
    plane_deviation: &'a mut [MaybeUninit<f64>],
    /// 72 values per item when covariances are requested, else empty.
    cov: &'a mut [MaybeUninit<f64>],
    errors: &'a mut [MaybeUninit<Option<Box<Error>>>],
}

/// One item's result: both candidates and, when requested, their covariances.
type Item = Result<(Solution, Option<[Matrix6<f64>; 2]>)>;

/// `dst[k] = src[k]` (`write_copy_of_slice` is newer than the crate's minimum Rust).
#[inline(always)]
fn put<T: Copy>(dst: &mut [MaybeUninit<T>], src: &[T]) {
    for (d, s) in dst.iter_mut().zip(src) {
        d.write(*s);
    }
}

/// The first `N` slots of `s` as an array.
#[inline(always)]
fn fixed<T, const N: usize>(s: &mut [MaybeUninit<T>]) -> &mut [MaybeUninit<T>; N] {
    s.first_chunk_mut::<N>()
        .expect("Slots::split_at keeps whole items")
}

/// `dst[k] = value` for every k.
#[inline(always)]
fn put_all<T: Copy>(dst: &mut [MaybeUninit<T>], value: T) {
    for d in dst {
        d.write(value);
    }
}

impl Slots<'_> {
    fn len(&self) -> usize {
        self.ok.len()
    }

    fn split_at(self, k: usize) -> (Self, Self) {
        let (r0, r1) = self.r.split_at_mut(18 * k);
        let (t0, t1) = self.t.split_at_mut(6 * k);
        let (e0, e1) = self.rms.split_at_mut(2 * k);
        let (f0, f1) = self.in_front.split_at_mut(2 * k);
        let (o0, o1) = self.ok.split_at_mut(k);
        let (a0, a1) = self.ambiguity.split_at_mut(k);
        let (d0, d1) = self.plane_deviation.split_at_mut(k);
        let (c0, c1) = self
            .cov
            .split_at_mut(if self.cov.is_empty() { 0 } else { 72 * k });
        let (x0, x1) = self.errors.split_at_mut(k);
        (
            Slots {
                r: r0,
                t: t0,
                rms: e0,
                in_front: f0,
                ok: o0,
                ambiguity: a0,
                plane_deviation: d0,
                cov: c0,
                errors: x0,
            },
            Slots {
                r: r1,
                t: t1,
                rms: e1,
                in_front: f1,
                ok: o1,
                ambiguity: a1,
                plane_deviation: d1,
                cov: c1,
                errors: x1,
            },
        )
    }

    /// Writes item `j`'s every slot.
    fn write(&mut self, j: usize, result: Item) {
        if !self.cov.is_empty() {
            let out = &mut self.cov[72 * j..72 * j + 72];
            match &result {
                Ok((_, Some(cov))) => {
                    for (k, m) in cov.iter().enumerate() {
                        // Row-major: the transpose's column-major storage.
                        put(&mut out[36 * k..36 * k + 36], m.transpose().as_slice());
                    }
                }
                _ => put_all(out, f64::NAN),
            }
        }
        self.write_solution(j, result.map(|(s, _)| s));
    }

    /// Writes item `j`'s every slot but its covariance.
    #[inline(always)]
    fn write_solution(&mut self, j: usize, result: Result<Solution>) {
        match result {
            Ok(s) => {
                // Fixed-size views: one bounds check per buffer, not one per value.
                let r = fixed::<f64, 18>(&mut self.r[18 * j..]);
                let t = fixed::<f64, 6>(&mut self.t[6 * j..]);
                let rms = fixed::<f64, 2>(&mut self.rms[2 * j..]);
                let in_front = fixed::<bool, 2>(&mut self.in_front[2 * j..]);
                for (k, c) in s.candidates.iter().enumerate() {
                    for a in 0..3 {
                        for b in 0..3 {
                            r[9 * k + 3 * a + b].write(c.pose.r[(a, b)]);
                        }
                        t[3 * k + a].write(c.pose.t[a]);
                    }
                    rms[k].write(c.rms);
                    in_front[k].write(c.in_front);
                }
                self.ok[j].write(true);
                self.ambiguity[j].write(s.ambiguity());
                self.plane_deviation[j].write(s.plane_deviation);
                self.errors[j].write(None);
            }
            Err(e) => {
                put_all(&mut self.r[18 * j..18 * j + 18], f64::NAN);
                put_all(&mut self.t[6 * j..6 * j + 6], f64::NAN);
                put_all(&mut self.rms[2 * j..2 * j + 2], f64::NAN);
                put_all(&mut self.in_front[2 * j..2 * j + 2], false);
                self.ok[j].write(false);
                self.ambiguity[j].write(f64::NAN);
                self.plane_deviation[j].write(f64::NAN);
                // Boxed: a pointer-sized slot per item (None is null) instead of a whole Error.
                self.errors[j].write(Some(Box::new(e)));
            }
        }
    }
}

/// Runs `leaf(slots, first)` on runs of consecutive items covering `first..first + slots.len()`,
/// halving across threads down to `TASK_ITEMS` when `parallel`. A leaf returns how many of its
/// items it wrote, from its first on; true when every leaf wrote all of its items.
fn fill<L>(mut slots: Slots<'_>, first: usize, leaf: &L, parallel: bool) -> bool
where
    L: Fn(&mut Slots<'_>, usize) -> usize + Sync,
{
    if parallel && slots.len() > TASK_ITEMS {
        let mid = slots.len() / 2;
        let (a, b) = slots.split_at(mid);
        let (a, b) = rayon::join(
            || fill(a, first, leaf, true),
            || fill(b, first + mid, leaf, true),
        );
        return a && b;
    }
    leaf(&mut slots, first) == slots.len()
}

/// Input values copied per block of a batch (4 MiB of float64): a block's inputs are copied with
/// the GIL held into buffers reused from block to block, then solved without it. One copy of a
/// whole large batch would be fresh memory the size of its input (200 MB for 10⁴ sets of 500
/// points), faulted in page by page at about the cost of the solves themselves.
const BLOCK_VALUES: usize = 1 << 19;

/// Items per block when each has `per_item` input values: about [`BLOCK_VALUES`] values, and
/// at least two tasks' worth so that a block still splits over the threads.
fn block_items(per_item: usize) -> usize {
    (BLOCK_VALUES / per_item.max(1)).max(2 * TASK_ITEMS)
}

/// Runs `leaf(slots, first)` over every item of a block without the GIL, on every core when the
/// batch of `m` items is large; true when the leaves wrote every item.
fn solve_block<L>(py: Python<'_>, m: usize, first: usize, slots: Slots<'_>, leaf: &L) -> bool
where
    L: Fn(&mut Slots<'_>, usize) -> usize + Sync,
{
    py.detach(|| fill(slots, first, leaf, m >= PARALLEL_BATCH))
}

/// `leaf` writing `solve(i)` into each slot of its run (`i` the item's index in the batch).
fn each_item<'s, F>(solve: &'s F) -> impl Fn(&mut Slots<'_>, usize) -> usize + Sync + 's
where
    F: Fn(usize) -> Item + Sync,
{
    move |slots: &mut Slots<'_>, first| {
        for j in 0..slots.len() {
            slots.write(j, solve(first + j));
        }
        slots.len()
    }
}

/// An empty buffer with room for `len` values.
fn uninit<T>(len: usize) -> Vec<T> {
    Vec::with_capacity(len)
}

/// A batch of `m` items in blocks of `block`: `block_fn(py, items, slots)` copies the inputs of
/// `items` (with the GIL held) and fills `slots` with their results (see [`solve_block`]),
/// returning whether it wrote all of them. A failed item does not stop the batch.
/// `with_covariance`: the items return covariances, kept in the batch.
fn run_blocked<B>(
    py: Python<'_>,
    m: usize,
    with_covariance: bool,
    block: usize,
    mut block_fn: B,
) -> PyResult<PyBatchSolution>
where
    B: FnMut(Python<'_>, Range<usize>, Slots<'_>) -> PyResult<bool>,
{
    let n_cov = if with_covariance { 72 * m } else { 0 };
    let (mut r, mut t, mut rms) = (uninit(18 * m), uninit(6 * m), uninit(2 * m));
    let (mut in_front, mut ok) = (uninit(2 * m), uninit(m));
    let (mut ambiguity, mut plane_deviation, mut cov) = (uninit(m), uninit(m), uninit(n_cov));
    let mut errors: Vec<Option<Box<Error>>> = uninit(m);
    let slots = Slots {
        r: &mut r.spare_capacity_mut()[..18 * m],
        t: &mut t.spare_capacity_mut()[..6 * m],
        rms: &mut rms.spare_capacity_mut()[..2 * m],
        in_front: &mut in_front.spare_capacity_mut()[..2 * m],
        ok: &mut ok.spare_capacity_mut()[..m],
        ambiguity: &mut ambiguity.spare_capacity_mut()[..m],
        plane_deviation: &mut plane_deviation.spare_capacity_mut()[..m],
        cov: &mut cov.spare_capacity_mut()[..n_cov],
        errors: &mut errors.spare_capacity_mut()[..m],
    };
    let (mut rest, mut start) = (slots, 0);
    while start < m {
        let len = block.min(m - start);
        let (head, tail) = rest.split_at(len);
        if !block_fn(py, start..start + len, head)? {
            // Unreachable by the leaves' contracts; the buffers are dropped unread.
            return Err(bad("internal: a batch item was not written"));
        }
        (rest, start) = (tail, start + len);
    }
    // SAFETY: every leaf wrote every slot of each of its items (`Slots::write*` write them all),
    // and the leaves cover items 0..m, so the first len values of each buffer are initialised.
    unsafe {
        r.set_len(18 * m);
        t.set_len(6 * m);
        rms.set_len(2 * m);
        in_front.set_len(2 * m);
        ok.set_len(m);
        ambiguity.set_len(m);
        plane_deviation.set_len(m);
        cov.set_len(n_cov);
        errors.set_len(m);
    }
    let b = BatchBuffers {
        r,
        t,
        rms,
        in_front,
        ok,
        ambiguity,
        plane_deviation,
        covariance: with_covariance.then_some(cov),
        failures: errors
            .iter()
            .enumerate()
            .filter_map(|(i, e)| e.as_ref().map(|e| (i, e.to_string())))
            .collect(),
    };
    PyBatchSolution::new(py, m, b)
}

/// The cameras of a batch: one for every item, or one per item (a multi-camera rig), each
/// validated on its own so that a bad camera fails only its items. A rig's consecutive items
/// with the same camera (the same `Camera` object, or bit-identical K and coefficients) share
/// one: a rig has few cameras, and the markers of one camera's frame usually come together, so
/// each is built once and its run of items goes through the shared-camera kernel.
struct BatchCameras {
    /// Every distinct camera of consecutive runs, or the error that refused it.
    cameras: Vec<Result<Camera>>,
    /// `cameras[of_item[i]]` is item i's; empty when `cameras[0]` serves every item.
    of_item: Vec<usize>,
}

impl BatchCameras {
    fn shared(camera: Camera) -> Self {
        BatchCameras {
            cameras: vec![Ok(camera)],
            of_item: Vec::new(),
        }
    }

    /// The index of item `i`'s camera.
    #[inline]
    fn index(&self, i: usize) -> usize {
        self.of_item.get(i).copied().unwrap_or(0)
    }

    /// Item `i`'s camera, or the error that refused it.
    #[inline]
    fn get(&self, i: usize) -> Result<&Camera> {
        self.cameras[self.index(i)].as_ref().map_err(|e| e.clone())
    }

    /// The end of the run of items from `i` (below `end`) that share item `i`'s camera.
    fn run_end(&self, i: usize, end: usize) -> usize {
        if self.of_item.is_empty() {
            return end;
        }
        let k = self.of_item[i];
        i + 1
            + self.of_item[i + 1..end]
                .iter()
                .take_while(|&&j| j == k)
                .count()
    }
}

/// Builds one camera per run of consecutive items given the same camera (`same(i - 1, i)`):
/// `make(i)` builds item i's camera, called for the first item of each run only.
fn camera_runs(
    m: usize,
    same: impl Fn(usize, usize) -> bool,
    mut make: impl FnMut(usize) -> Result<Camera>,
) -> BatchCameras {
    let mut cameras = Vec::new();
    let mut of_item = Vec::with_capacity(m);
    for i in 0..m {
        if i == 0 || !same(i - 1, i) {
            cameras.push(make(i));
        }
        of_item.push(cameras.len() - 1);
    }
    BatchCameras { cameras, of_item }
}

/// `camera_matrix` and `dist_coeffs` of a batch of `m` items: a (3, 3) K or a Camera shared by
/// every item (as `camera_arg`), a sequence of M Cameras, or K of shape (M, 3, 3) with
/// coefficients None, (k,) shared or (M, k) per item.
fn batch_cameras(
    camera_matrix: &Bound<'_, PyAny>,
    dist_coeffs: Option<&Bound<'_, PyAny>>,
    m: usize,
) -> PyResult<BatchCameras> {
    let dist = dist_coeffs.filter(|d| !d.is_none());
    let is_sequence =
        camera_matrix.is_instance_of::<PyList>() || camera_matrix.is_instance_of::<PyTuple>();
    if is_sequence
        && camera_matrix.len()? > 0
        && camera_matrix.get_item(0)?.downcast::<PyCamera>().is_ok()
    {
        if dist.is_some() {
            return Err(bad("dist_coeffs must be None when camera_matrix is a sequence of planarpose.Camera (each Camera holds its distortion)"));
        }
        if camera_matrix.len()? != m {
            return Err(bad(format!(
                "camera_matrix holds {} cameras for {m} items",
                camera_matrix.len()?
            )));
        }
        let mut cams = Vec::with_capacity(m);
        for (i, c) in camera_matrix.try_iter()?.enumerate() {
            let c = c?;
            let c = c.downcast::<PyCamera>().map_err(|_| {
                bad(format!(
                    "camera_matrix[{i}] must be a planarpose.Camera like camera_matrix[0]"
                ))
            })?;
            cams.push(c.clone().unbind());
        }
        // The same Camera object (frozen, so the same camera) for consecutive items: one run.
        return Ok(camera_runs(
            m,
            |a, b| cams[a].is(&cams[b]),
            |i| Ok(cams[i].get().camera),
        ));
    }
    if camera_matrix.downcast::<PyCamera>().is_ok() || camera_matrix.is_none() {
        return camera_arg(camera_matrix, dist_coeffs).map(BatchCameras::shared);
    }
    let ks = with_f64(camera_matrix, "camera_matrix", |shape, v| match shape {
        [3, 3] => Ok(None),
        [mm, 3, 3] if *mm == m => Ok(Some(v.to_vec())),
        _ => Err(bad(format!(
            "camera_matrix must have shape (3, 3) or ({m}, 3, 3) (one camera per item), got {}",
            shape_str(shape)
        ))),
    })?;
    let Some(ks) = ks else {
        return camera_arg(camera_matrix, dist_coeffs).map(BatchCameras::shared);
    };
    // Coefficients: none, one vector for every camera, or one row per camera.
    let (coeffs, stride) = match dist {
        None => (Vec::new(), 0),
        Some(d) => with_f64(d, "dist_coeffs", |shape, v| {
            match shape {
            // (1, k) is read as one shared vector below: the same thing for one item.
            [mm, k] if *mm == m && m != 1 => Ok((v.to_vec(), *k)),
            _ if shape.iter().filter(|&&s| s != 1).count() <= 1 => Ok((v.to_vec(), 0)),
            _ => Err(bad(format!(
                "dist_coeffs must have shape (k,) (shared) or ({m}, k) (one row per camera), got {}",
                shape_str(shape)
            ))),
        }
        })?,
    };
    let k_of = |i: usize| &ks[9 * i..9 * i + 9];
    let d_of = |i: usize| {
        if stride == 0 {
            &coeffs[..]
        } else {
            &coeffs[i * stride..(i + 1) * stride]
        }
    };
    // Bit patterns, not values: -0.0 and NaN must not share another input's camera.
    let same_bits = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
    Ok(camera_runs(
        m,
        |a, b| same_bits(k_of(a), k_of(b)) && same_bits(d_of(a), d_of(b)),
        |i| Camera::new(nalgebra::Matrix3::from_row_slice(k_of(i)), d_of(i)),
    ))
}

/// IPPE over M problems at once, on every core for large M.
///
/// ``object_points``: (M, N, 3|2) per-problem points, or (N, 3|2) shared by every problem;
/// ``image_points``: (M, N, 2) pixels (or a list of M (N, 2) / (N, 1, 2) arrays);
/// ``camera_matrix``: (3, 3) K or a :class:`Camera` shared by every problem, or one camera per
/// problem (a rig): K of shape (M, 3, 3) or a sequence of M Cameras; ``dist_coeffs``: OpenCV
/// coefficients (k,) shared, (M, k) one row per camera, or None. A bad camera fails its items
/// only. ``refine``, ``covariance``, ``sigma_px``, ``plane_tolerance``: as in :func:`solve`
/// (covariances in ``covariance``, (M, 2, 6, 6)). A bad item does not stop the batch: its
/// outputs are NaN, ``ok[i]`` is False and ``reasons[i]`` says why.
#[pyfunction]
#[pyo3(signature = (object_points, image_points, camera_matrix, dist_coeffs=None, *, homography=Opt::Absent, refine=Opt::Absent, covariance=Opt::Absent, sigma_px=Opt::Absent, plane_tolerance=Opt::Absent))]
#[pyo3(
    text_signature = "(object_points, image_points, camera_matrix, dist_coeffs=None, *, homography='ho', refine=False, covariance=False, sigma_px=None, plane_tolerance=0.001)"
)]
#[allow(clippy::too_many_arguments)]
pub fn solve_batch(
    py: Python<'_>,
    object_points: &Bound<'_, PyAny>,
    image_points: &Bound<'_, PyAny>,
    camera_matrix: &Bound<'_, PyAny>,
    dist_coeffs: Option<&Bound<'_, PyAny>>,
    homography: Opt<'_>,
    refine: Opt<'_>,
    covariance: Opt<'_>,
    sigma_px: Opt<'_>,
    plane_tolerance: Opt<'_>,
) -> PyResult<PyBatchSolution> {
    let image = batch_points(image_points, "image_points", None, &[2])?;
    let (m, n) = (image.m, image.n);
    // Shared (N, k) object points, or (M, N, k) per problem.
    let objects = f64_array(object_points, "object_points")?;
    let shape = objects.shape().to_vec();
    let layout = match crate::convert::squeeze_to_rank(&shape, 3) {
        Some(s3) if s3[0] == m && s3[1] == n && matches!(s3[2], 2 | 3) => Some((s3[2], false)),
        _ => match crate::convert::squeeze_to_rank(&shape, 2) {
            Some(s2) if s2[0] == n && matches!(s2[1], 2 | 3) => Some((s2[1], true)),
            _ => None,
        },
    };
    let Some((dim, shared)) = layout else {
        return Err(bad(format!(
            "object_points must have shape (M, N, 3|2) or (N, 3|2) matching image_points ({m}, {n}, 2), got {}",
            shape_str(&shape)
        )));
    };
    let mut shared_obj = Vec::new();
    if shared {
        copy_rows(&objects, n * dim, 0..1, &mut shared_obj)?;
    }
    let cams = batch_cameras(camera_matrix, dist_coeffs, m)?;
    let mut opts = SolveOptions::default();
    opts.homography = homography.or(opts.homography, homography_method)?;
    opts.refine = refine.or(false, |o| flag(o, "refine"))?;
    opts.plane_tolerance =
        crate::solve::plane_tolerance_arg(&plane_tolerance, opts.plane_tolerance)?;
    let cov_opts = cov::request(&covariance, &sigma_px)?;
    if let Some(c) = &cov_opts {
        if n >= 4 {
            cov::check_dof(c, n)?;
        }
    }
    let stride = if shared { 0 } else { n * dim };
    let (mut img_block, mut obj_block) = (Vec::new(), Vec::new());
    run_blocked(
        py,
        m,
        cov_opts.is_some(),
        block_items(n * 2 + stride),
        |py, items, slots| {
            img_block.clear();
            image.copy_items(items.clone(), &mut img_block)?;
            obj_block.clear();
            if !shared {
                copy_rows(&objects, stride, items.clone(), &mut obj_block)?;
            }
            let obj = if shared { &shared_obj } else { &obj_block };
            let img = img_block.as_chunks::<2>().0;
            let base = items.start;
            // Item i of the batch is item i − base of the block.
            let solve = |i: usize| -> Item {
                let k = i - base;
                let o = &obj[k * stride..k * stride + n * dim];
                let model = if dim == 2 {
                    ModelPoints::Planar(o.as_chunks::<2>().0)
                } else {
                    ModelPoints::Spatial(o.as_chunks::<3>().0)
                };
                let points = &img[k * n..(k + 1) * n];
                let cam = cams.get(i)?;
                let s = planarpose::solve(model, points, cam, &opts)?;
                let c = match &cov_opts {
                    Some(c) => {
                        let obs = Observations::Pixels {
                            camera: cam,
                            points,
                        };
                        Some(cov::pair(&s, model, obs, c)?)
                    }
                    None => None,
                };
                Ok((s, c))
            };
            let leaf = each_item(&solve);
            Ok(solve_block(py, m, base, slots, &leaf))
        },
    )
}

/// :func:`solve_square` over M markers, on every core for large M.
///
/// ``corners``: (M, 4, 2) pixels, or the tuple of M (1, 4, 2) arrays that
/// ``ArucoDetector.detectMarkers`` returns (an empty tuple is M = 0). ``camera_matrix`` and
/// ``dist_coeffs``: as in :func:`solve_batch` (shared, or one camera per marker; consecutive
/// markers of the same camera, as a rig's frames give them, are solved together as fast as a
/// shared camera's). ``refine``,
/// ``covariance``, ``sigma_px`` (required with ``covariance``): as in :func:`solve_square`
/// (covariances in ``covariance``, (M, 2, 6, 6)).
#[pyfunction]
#[pyo3(signature = (corners, side_length, camera_matrix, dist_coeffs=None, *, refine=Opt::Absent, covariance=Opt::Absent, sigma_px=Opt::Absent))]
#[pyo3(
    text_signature = "(corners, side_length, camera_matrix, dist_coeffs=None, *, refine=False, covariance=False, sigma_px=None)"
)]
#[allow(clippy::too_many_arguments)]
pub fn solve_square_batch(
    py: Python<'_>,
    corners: &Bound<'_, PyAny>,
    side_length: &Bound<'_, PyAny>,
    camera_matrix: &Bound<'_, PyAny>,
    dist_coeffs: Option<&Bound<'_, PyAny>>,
    refine: Opt<'_>,
    covariance: Opt<'_>,
    sigma_px: Opt<'_>,
) -> PyResult<PyBatchSolution> {
    let quads = batch_points(corners, "corners", Some(4), &[2])?;
    let side = side(side_length)?;
    let cams = batch_cameras(camera_matrix, dist_coeffs, quads.m)?;
    let refine = refine.or(false, |o| flag(o, "refine"))?;
    let cov_opts = cov::request(&covariance, &sigma_px)?;
    if let Some(c) = &cov_opts {
        cov::check_dof(c, 4)?;
    }
    let m = quads.m;
    let object = planarpose::square_object_points(side);
    let mut block_values = Vec::new();
    run_blocked(
        py,
        m,
        cov_opts.is_some(),
        block_items(8),
        |py, items, slots| {
            block_values.clear();
            quads.copy_items(items.clone(), &mut block_values)?;
            let q = block_values.as_chunks::<2>().0.as_chunks::<4>().0;
            let base = items.start;
            if let (false, None) = (refine, &cov_opts) {
                // The four-lane kernel over each run of markers that share a camera, each result
                // written once, in order (the kernel's contract, checked: a marker out of order
                // would leave the run incomplete).
                let leaf = |slots: &mut Slots<'_>, first: usize| {
                    let end = first + slots.len();
                    let mut next = 0;
                    let mut i = first;
                    while i < end {
                        let run = i..cams.run_end(i, end);
                        match &cams.cameras[cams.index(i)] {
                            Ok(cam) => planarpose::square_batch::solve_square_batch_with(
                                &q[run.start - base..run.end - base],
                                side,
                                cam,
                                |j, r| {
                                    if i - first + j == next {
                                        slots.write_solution(next, r);
                                        next += 1;
                                    }
                                },
                            ),
                            Err(e) => {
                                for _ in run.clone() {
                                    slots.write_solution(next, Err(e.clone()));
                                    next += 1;
                                }
                            }
                        }
                        if next != run.end - first {
                            break;
                        }
                        i = run.end;
                    }
                    next
                };
                return Ok(solve_block(py, m, base, slots, &leaf));
            }
            let solve = |i: usize| -> Item {
                let c = &q[i - base];
                let cam = cams.get(i)?;
                let s = if refine {
                    planarpose::solve::solve_square_refined(c, side, cam)
                } else {
                    planarpose::solve_square(c, side, cam)
                }?;
                let cv = match &cov_opts {
                    Some(o) => {
                        let obs = Observations::Pixels {
                            camera: cam,
                            points: c,
                        };
                        Some(cov::pair(&s, ModelPoints::Spatial(&object), obs, o)?)
                    }
                    None => None,
                };
                Ok((s, cv))
            };
            let leaf = each_item(&solve);
            Ok(solve_block(py, m, base, slots, &leaf))
        },
    )
}
