//! `sonarmatch._native`: the Python bindings (PyO3 and the `numpy` crate). The Python
//! package `sonarmatch` (python/sonarmatch/__init__.py) wraps these; the core crates stay
//! free of PyO3, as kornia-rs keeps its bindings in kornia-py.
//!
//! Arrays cross as NumPy arrays: patches `uint8` or `float32` `(N, 96, 96)`, scores
//! `float32 (N,)`. Structured results (evaluations, patch provenance, pair-file metadata)
//! cross as JSON text that the Python side parses, so their keys are exactly those of the
//! command line's `--json` output. Every error is a `sonarmatch.SonarmatchError` with the
//! message the command line would print. Scoring releases the GIL.

use std::path::PathBuf;

use numpy::ndarray::{Array2, Array3, ArrayView3, Axis};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use sonarmatch::core::data::frames::Dataset;
use sonarmatch::core::descriptors::{describe_in_chunks, Describer as CoreDescriber};
use sonarmatch::core::pairs::make::{make_from_frames, PairParams};
use sonarmatch::core::pairs::split::SplitKind;
use sonarmatch::core::pairs::{format, PairKind, PairSet as CorePairSet};
use sonarmatch::core::PATCH_SIZE;
use sonarmatch::eval::{self, EvalOptions};
use sonarmatch::progress::Silent;
use sonarmatch::{Patch, Scorer as CoreScorer};

pyo3::create_exception!(
    _native,
    SonarmatchError,
    PyValueError,
    "An error from sonarmatch: bad input, a file that cannot be read, a run directory that \
     is not one. The message names the file and the problem."
);

/// The error chain as one message, as the command line prints it.
fn err(e: impl std::error::Error) -> PyErr {
    let mut message = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let text = s.to_string();
        if !message.contains(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
        source = s.source();
    }
    SonarmatchError::new_err(message)
}

fn fail(message: String) -> PyErr {
    SonarmatchError::new_err(message)
}

/// Patches from a `(N, 96, 96)` array of `uint8`, or of `float32` grey values in 0..=255
/// (rounded to the nearest integer, as a patch stores them).
fn patches(array: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<Patch>> {
    let side = PATCH_SIZE;
    let check_shape = |shape: &[usize]| -> PyResult<()> {
        if shape.len() != 3 || shape[1] != side || shape[2] != side {
            return Err(fail(format!(
                "{what}: patches must be an array of shape (N, {side}, {side}), got {shape:?}"
            )));
        }
        Ok(())
    };
    let to_patches = |view: ArrayView3<'_, u8>| -> PyResult<Vec<Patch>> {
        view.axis_iter(Axis(0))
            .map(|p| Patch::from_pixels(p.iter().copied().collect()).map_err(err))
            .collect()
    };
    if let Ok(a) = array.extract::<PyReadonlyArray3<'_, u8>>() {
        check_shape(a.shape())?;
        return to_patches(a.as_array());
    }
    if let Ok(a) = array.extract::<PyReadonlyArray3<'_, f32>>() {
        check_shape(a.shape())?;
        let view = a.as_array();
        // Values that round into 0..=255 are accepted (interpolated images land a hair
        // outside); anything else, NaN included, is refused.
        if let Some(bad) = view.iter().find(|v| !(-0.5..255.5).contains(*v)) {
            return Err(fail(format!(
                "{what}: float32 patches hold grey values 0 to 255 (as uint8 ones do); found \
                 {bad:e}. Multiply 0-1 images by 255 first."
            )));
        }
        let bytes = view.mapv(|v| v.round().clamp(0.0, 255.0) as u8);
        return to_patches(bytes.view());
    }
    let dtype = array
        .getattr("dtype")
        .map(|d| d.to_string())
        .unwrap_or_else(|_| "not a NumPy array".into());
    let shape = array
        .getattr("shape")
        .map(|s| s.to_string())
        .unwrap_or_default();
    Err(fail(format!(
        "{what}: expected a NumPy array of uint8 or float32 with shape (N, {side}, {side}), got \
         {dtype} {shape}"
    )))
}

/// A loaded scorer: a trained network, a learned baseline or a keypoint matcher.
#[pyclass(module = "sonarmatch._native", frozen)]
struct Scorer {
    inner: Box<dyn CoreScorer>,
    spec: String,
}

#[pymethods]
impl Scorer {
    /// The scorer's name (`two-chan-class`, `sift`, ...).
    #[getter]
    fn name(&self) -> String {
        self.inner.name()
    }

    /// The score above which a pair is called a match.
    #[getter]
    fn threshold(&self) -> f32 {
        self.inner.threshold()
    }

    /// Scores of pairs `(a[i], b[i])`: two `(N, 96, 96)` arrays, `float32 (N,)` out.
    fn score_batch<'py>(
        &self,
        py: Python<'py>,
        a: &Bound<'py, PyAny>,
        b: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let a = patches(a, "a")?;
        let b = patches(b, "b")?;
        if a.len() != b.len() {
            return Err(fail(format!(
                "a has {} patches and b {}; score_batch pairs them one to one",
                a.len(),
                b.len()
            )));
        }
        let scores = py.detach(|| {
            let pairs: Vec<(&Patch, &Patch)> = a.iter().zip(&b).collect();
            self.inner.score_batch(&pairs)
        });
        Ok(scores.map_err(err)?.into_pyarray(py))
    }

    /// The score of one pair: two `(96, 96)` arrays.
    fn score(&self, py: Python<'_>, a: &Bound<'_, PyAny>, b: &Bound<'_, PyAny>) -> PyResult<f32> {
        let one = |x: &Bound<'_, PyAny>, what: &str| -> PyResult<Patch> {
            let wrong = || {
                fail(format!(
                    "{what}: a patch must be an array of shape ({PATCH_SIZE}, {PATCH_SIZE}); \
                     score_batch takes (N, {PATCH_SIZE}, {PATCH_SIZE})"
                ))
            };
            let shape: Vec<usize> = x
                .getattr("shape")
                .and_then(|s| s.extract())
                .map_err(|_| wrong())?;
            if shape != [PATCH_SIZE, PATCH_SIZE] {
                return Err(wrong());
            }
            let batch = x.call_method1("reshape", ((1, PATCH_SIZE, PATCH_SIZE),))?;
            patches(&batch, what)?
                .pop()
                .ok_or_else(|| fail(format!("{what}: no patch")))
        };
        let (a, b) = (one(a, "a")?, one(b, "b")?);
        py.detach(|| self.inner.score(&a, &b)).map_err(err)
    }

    fn __repr__(&self) -> String {
        format!(
            "sonarmatch.Scorer({:?}, name={:?})",
            self.spec,
            self.inner.name()
        )
    }
}

/// Loads a scorer: a run directory (`sonarmatch train` or `baseline train` wrote it), a
/// built-in keypoint matcher's name (`sift`, `orb:20`), `ensemble:RUN,RUN,...`, or any of
/// these after `mirrored:` (each pair's score averaged with that of the pair mirrored; a
/// run trained with `--model best` or `--test-views mirrored` does so by itself) or after
/// `both-orders:` (averaged with that of the pair swapped; a run trained with
/// `--test-views mirrored-both-orders` does both by itself); `mc-dropout:RUN` scores a
/// network by the mean of several passes with its dropout on.
#[pyfunction]
fn load(py: Python<'_>, spec: &str) -> PyResult<Scorer> {
    let owned = spec.to_string();
    let inner = py.detach(|| sonarmatch::scorer(&owned)).map_err(err)?;
    Ok(Scorer {
        inner,
        spec: spec.to_string(),
    })
}

/// A descriptor model: a siamese network's branch or a keypoint mean descriptor.
#[pyclass(module = "sonarmatch._native", frozen)]
struct Describer {
    inner: Box<dyn CoreDescriber>,
    spec: String,
}

#[pymethods]
impl Describer {
    /// The model's name (`siamese-descriptor`, `sift-mean`, ...).
    #[getter]
    fn name(&self) -> String {
        self.inner.model().name
    }

    /// Width of each descriptor.
    #[getter]
    fn dim(&self) -> usize {
        self.inner.model().dim
    }

    /// SHA-256 of what fixes the model (a network's weights file; for a mirrored model, one
    /// derived from the inner model's): descriptor files and indexes record it, and refuse
    /// descriptors of another.
    #[getter]
    fn model_id(&self) -> String {
        self.inner.model().id
    }

    /// One unit-length descriptor a patch: `(N, 96, 96)` in, `float32 (N, dim)` out.
    fn embed<'py>(
        &self,
        py: Python<'py>,
        patches_in: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let p = patches(patches_in, "patches")?;
        let dim = self.inner.model().dim;
        // In chunks, as `sonarmatch embed` does, so that memory stays that of one chunk.
        let rows = py
            .detach(|| {
                let refs: Vec<&Patch> = p.iter().collect();
                describe_in_chunks(self.inner.as_ref(), &refs, &Silent)
            })
            .map_err(err)?;
        let array = Array2::from_shape_vec((p.len(), dim), rows).map_err(err)?;
        Ok(array.into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        let m = self.inner.model();
        format!(
            "sonarmatch.Describer({:?}, name={:?}, dim={})",
            self.spec, m.name, m.dim
        )
    }
}

/// Loads a descriptor model: a siamese network's run directory, a tuned keypoint run, or
/// a keypoint mean descriptor's name (`sift-mean`, `orb-mean:20`); any of these after
/// `mirrored:` describes each patch with its mirror image (a run trained with `--model
/// best-descriptor` or `--test-views mirrored` or `mirrored-both-orders` does so by itself).
#[pyfunction]
fn load_describer(py: Python<'_>, spec: &str) -> PyResult<Describer> {
    let owned = spec.to_string();
    let inner = py.detach(|| sonarmatch::describer(&owned)).map_err(err)?;
    Ok(Describer {
        inner,
        spec: spec.to_string(),
    })
}

/// A set of labelled pairs, as read from a `.pairs` file or made from frames.
#[pyclass(module = "sonarmatch._native", frozen)]
struct PairSet {
    inner: CorePairSet,
}

fn stack(patches: &[&Patch]) -> Array3<u8> {
    let side = PATCH_SIZE;
    let mut out = Array3::<u8>::zeros((patches.len(), side, side));
    for (mut dst, p) in out.axis_iter_mut(Axis(0)).zip(patches) {
        for (d, &s) in dst.iter_mut().zip(p.pixels()) {
            *d = s;
        }
    }
    out
}

#[pymethods]
impl PairSet {
    /// Number of pairs.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// Every distinct patch, `uint8 (P, 96, 96)`; `pairs` indexes it.
    #[getter]
    fn patches<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<u8>> {
        let all: Vec<&Patch> = self.inner.patches.iter().collect();
        stack(&all).into_pyarray(py)
    }

    /// Patch indices of each pair, `uint32 (M, 2)`.
    #[getter]
    fn pairs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<u32>> {
        let mut out = Array2::<u32>::zeros((self.inner.len(), 2));
        for (mut row, p) in out.axis_iter_mut(Axis(0)).zip(&self.inner.pairs) {
            row[0] = p.a;
            row[1] = p.b;
        }
        out.into_pyarray(py)
    }

    /// The first patch of each pair, `uint8 (M, 96, 96)`.
    #[getter]
    fn a<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<u8>> {
        self.side(true).into_pyarray(py)
    }

    /// The second patch of each pair, `uint8 (M, 96, 96)`.
    #[getter]
    fn b<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<u8>> {
        self.side(false).into_pyarray(py)
    }

    /// True for a match, `bool (M,)`.
    #[getter]
    fn labels<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let v: Vec<bool> = self.inner.pairs.iter().map(|p| p.label).collect();
        v.into_pyarray(py)
    }

    /// Each pair's kind: `obj-obj+`, `obj-obj-` or `obj-bg-`.
    #[getter]
    fn kinds(&self) -> Vec<&'static str> {
        self.inner.pairs.iter().map(|p| p.kind.as_str()).collect()
    }

    /// Provenance of each patch: a list of dicts with "source" (frame file), "class"
    /// (None for background), "bbox" ([x, y, w, h] in the frame) and "box_index".
    #[getter]
    fn patch_info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_loads(py, &self.patch_info_json()?)
    }

    /// How the set was made (configuration, seed, split, side), a dict.
    #[getter]
    fn meta<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_loads(py, &serde_json::to_string(&self.inner.meta).map_err(err)?)
    }

    /// Writes the set as a `.pairs` file (atomically).
    fn write(&self, path: PathBuf) -> PyResult<()> {
        format::write(&self.inner, &path).map_err(err)
    }

    fn __repr__(&self) -> String {
        format!(
            "sonarmatch.PairSet({} pairs of {} patches)",
            self.inner.len(),
            self.inner.patches.len()
        )
    }
}

impl PairSet {
    /// The first (`first`) or second patch of every pair, stacked.
    fn side(&self, first: bool) -> Array3<u8> {
        let side: Vec<&Patch> = (0..self.inner.len())
            .map(|i| {
                let (a, b) = self.inner.patches_of(i);
                if first {
                    a
                } else {
                    b
                }
            })
            .collect();
        stack(&side)
    }

    fn patch_info_json(&self) -> PyResult<String> {
        let info: Vec<serde_json::Value> = self
            .inner
            .patch_info
            .iter()
            .map(|i| {
                serde_json::json!({
                    "source": i.source,
                    "class": i.class,
                    "bbox": i.bbox.map(|b| [b.x, b.y, b.w, b.h]),
                    "box_index": i.box_index,
                })
            })
            .collect();
        serde_json::to_string(&info).map_err(err)
    }
}

/// `json.loads(text)`: structured results reach Python as plain dicts and lists.
fn json_loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// Reads a `.pairs` file.
#[pyfunction]
fn read_pairs(py: Python<'_>, path: PathBuf) -> PyResult<PairSet> {
    let inner = py.detach(|| format::read(&path)).map_err(err)?;
    Ok(PairSet { inner })
}

/// Algorithm 1 on a labelled data set (Images/ + BoxAnnotations/): the pair sets of split
/// `d` (train, val, test) or `s` (test), with the water-tank protocol's parameters, and the
/// warnings the command line would print (frames or classes left out, and why).
#[pyfunction]
#[pyo3(signature = (data_dir, split = "d", seed = 42))]
fn make_pairs(
    py: Python<'_>,
    data_dir: PathBuf,
    split: &str,
    seed: u64,
) -> PyResult<(Vec<(String, PairSet)>, Vec<String>)> {
    let split = match split {
        "d" | "D" => SplitKind::D,
        "s" | "S" => SplitKind::S,
        other => {
            return Err(fail(format!(
                "unknown split {other:?}: \"d\" (unseen classes) or \"s\" (seen classes)"
            )))
        }
    };
    let (sets, warnings) = py
        .detach(|| -> sonarmatch::core::Result<_> {
            let (dataset, report) = Dataset::load(&data_dir, &Silent)?;
            let params = PairParams::watertank(split, seed).check()?;
            let (sets, mut warnings) = make_from_frames(&dataset, &params, &Silent)?;
            warnings.splice(0..0, report.warnings);
            Ok((sets, warnings))
        })
        .map_err(err)?;
    let sets = sets
        .into_iter()
        .map(|(side, inner)| (side.to_string(), PairSet { inner }))
        .collect();
    Ok((sets, warnings))
}

/// The command line's evaluation of `scores` (float32), as JSON text: AUC with its
/// bootstrap interval, FPR95, accuracy at `threshold` overall and per pair kind, the ROC.
#[pyfunction]
#[pyo3(signature = (scores, labels, kinds, threshold = 0.5, name = "scores"))]
fn _evaluate_json(
    py: Python<'_>,
    scores: Vec<f32>,
    labels: Vec<bool>,
    kinds: Vec<String>,
    threshold: f32,
    name: &str,
) -> PyResult<String> {
    if scores.len() != labels.len() {
        return Err(fail(format!(
            "{} scores but {} labels",
            scores.len(),
            labels.len()
        )));
    }
    let kinds: Vec<PairKind> = kinds
        .iter()
        .map(|k| k.parse::<PairKind>())
        .collect::<sonarmatch::core::Result<_>>()
        .map_err(err)?;
    let e = py
        .detach(|| {
            eval::evaluate_scores(
                name,
                &scores,
                &labels,
                &kinds,
                threshold,
                &EvalOptions::default(),
            )
        })
        .map_err(err)?;
    serde_json::to_string(&e).map_err(err)
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SonarmatchError", m.py().get_type::<SonarmatchError>())?;
    m.add("PATCH_SIZE", PATCH_SIZE)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<Scorer>()?;
    m.add_class::<PairSet>()?;
    m.add_class::<Describer>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(load_describer, m)?)?;
    m.add_function(wrap_pyfunction!(read_pairs, m)?)?;
    m.add_function(wrap_pyfunction!(make_pairs, m)?)?;
    m.add_function(wrap_pyfunction!(_evaluate_json, m)?)?;
    Ok(())
}
