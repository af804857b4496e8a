//! Descriptor files: one descriptor a patch, written by `sonarmatch embed` and read by
//! `index` and `retrieve`. A [safetensors](https://github.com/huggingface/safetensors) file,
//! readable from Python with `safetensors.numpy.load_file`.
//!
//! Tensor `descriptors`: `F32 [N, D]`, one unit-length row a patch. Metadata key
//! `sonarmatch` holds a JSON object: `format` (`"sonarmatch-descriptors"`), `version`
//! ([`FORMAT_VERSION`]), `model` (the [`DescriptorModel`] that made them: its name, an id of
//! its weights and the width), `source` (what was embedded: a pair file or an image folder)
//! and `patch_info` (each patch's provenance, as in a pair file).
//!
//! The model id is what keeps sets apart: descriptors of two models (or of one model
//! retrained) live in different spaces, and an index refuses queries from another.

use std::collections::HashMap;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::pairs::PatchInfo;
use crate::{io, Error, Result};

/// The value of `format` in the header.
pub const FORMAT_NAME: &str = "sonarmatch-descriptors";
/// Bumped whenever the layout changes; readers refuse newer versions.
pub const FORMAT_VERSION: u32 = 1;
const METADATA_KEY: &str = "sonarmatch";
const TENSOR: &str = "descriptors";

/// The model a descriptor set comes from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DescriptorModel {
    /// The scorer's name, e.g. `siamese-descriptor` or `sift-mean`.
    pub name: String,
    /// A SHA-256 (hex) of what fixes the mapping from patch to descriptor: a network's
    /// weights file, a keypoint descriptor's parameters.
    pub id: String,
    /// Width of each descriptor.
    pub dim: usize,
}

impl DescriptorModel {
    /// The id of a model whose mapping is fixed by `bytes` (weights, parameters).
    pub fn id_of(bytes: &[u8]) -> String {
        Sha256::digest(bytes)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    /// Checks that `other` is the same model, naming both when not.
    ///
    /// # Errors
    /// [`Error::Config`] saying which of name, id and width differ.
    pub fn check_same(&self, other: &DescriptorModel, what: &str) -> Result<()> {
        if self.dim != other.dim {
            return Err(Error::Config(format!(
                "{what} has {}-wide descriptors of {}, the index {}-wide ones of {}",
                other.dim, other.name, self.dim, self.name
            )));
        }
        if self.name != other.name || self.id != other.id {
            return Err(Error::Config(format!(
                "{what} comes from another model ({} {}) than the index ({} {}); descriptors \
                 of two models live in different spaces",
                other.name,
                short(&other.id),
                self.name,
                short(&self.id)
            )));
        }
        Ok(())
    }
}

fn short(id: &str) -> &str {
    id.get(..12).unwrap_or(id)
}

/// Descriptors of a set of patches.
#[derive(Debug, Clone, PartialEq)]
pub struct DescriptorSet {
    pub model: DescriptorModel,
    /// `len() * model.dim` values, row-major.
    pub vectors: Vec<f32>,
    pub patch_info: Vec<PatchInfo>,
    /// What was embedded (free-form JSON: the pair file and its SHA-256, or the image
    /// folder).
    pub source: serde_json::Value,
}

#[derive(Serialize, Deserialize)]
struct Header {
    format: String,
    version: u32,
    model: DescriptorModel,
    source: serde_json::Value,
    patch_info: Vec<PatchInfo>,
}

impl DescriptorSet {
    /// Number of descriptors.
    pub fn len(&self) -> usize {
        self.patch_info.len()
    }

    pub fn is_empty(&self) -> bool {
        self.patch_info.is_empty()
    }

    /// Descriptor `i`.
    pub fn row(&self, i: usize) -> &[f32] {
        let d = self.model.dim;
        &self.vectors[i * d..(i + 1) * d]
    }

    /// Checks the width, the number of values and that every value is finite.
    ///
    /// # Errors
    /// [`Error::Dataset`] naming the first bad row.
    pub fn validate(&self) -> Result<()> {
        let d = self.model.dim;
        if d == 0 {
            return Err(Error::Dataset("descriptors of width 0".into()));
        }
        if self.vectors.len() != self.len() * d {
            return Err(Error::Dataset(format!(
                "{} descriptor values for {} patches of width {d}",
                self.vectors.len(),
                self.len()
            )));
        }
        if let Some(i) = self.vectors.iter().position(|v| !v.is_finite()) {
            return Err(Error::Dataset(format!(
                "descriptor {} holds a value that is not finite ({})",
                i / d,
                self.vectors[i]
            )));
        }
        Ok(())
    }

    /// The file's bytes. The same set always gives the same bytes.
    ///
    /// # Errors
    /// When [`DescriptorSet::validate`] fails.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        self.validate()?;
        let header = Header {
            format: FORMAT_NAME.into(),
            version: FORMAT_VERSION,
            model: self.model.clone(),
            source: self.source.clone(),
            patch_info: self.patch_info.clone(),
        };
        let header_json = serde_json::to_string(&header)
            .map_err(|e| Error::Config(format!("cannot serialise descriptor header: {e}")))?;
        let bytes: Vec<u8> = self.vectors.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = TensorView::new(Dtype::F32, vec![self.len(), self.model.dim], &bytes)
            .map_err(|e| Error::Config(format!("descriptor tensor: {e}")))?;
        let mut metadata = HashMap::new();
        metadata.insert(METADATA_KEY.to_string(), header_json);
        safetensors::serialize(vec![(TENSOR, view)], Some(metadata))
            .map_err(|e| Error::Config(format!("cannot serialise descriptors: {e}")))
    }

    /// Writes the set atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        io::write_bytes_atomic(path, &self.to_bytes()?)
    }

    /// Reads a descriptor file, checking format, version, shape and values.
    pub fn read(path: &Path) -> Result<DescriptorSet> {
        DescriptorSet::from_bytes(&io::read_bytes(path)?, path)
    }

    /// Parses a descriptor file; `path` only names it in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<DescriptorSet> {
        let bad = |m: String| Error::format(path, m);
        let (_, st_meta) = SafeTensors::read_metadata(bytes).map_err(|e| {
            bad(format!(
                "not a sonarmatch descriptor file (safetensors header unreadable: {e})"
            ))
        })?;
        let header_json = st_meta
            .metadata()
            .as_ref()
            .and_then(|m| m.get(METADATA_KEY))
            .ok_or_else(|| bad("no sonarmatch header: not a descriptor file".into()))?;
        if let Some(other) = io::header_format(header_json).filter(|f| f != FORMAT_NAME) {
            return Err(bad(format!(
                "holds {other:?}, not descriptors (a pair file? descriptors come from \
                 `sonarmatch embed`)"
            )));
        }
        let header: Header = serde_json::from_str(header_json)
            .map_err(|e| bad(format!("malformed sonarmatch header: {e}")))?;
        if header.format != FORMAT_NAME {
            return Err(bad(format!(
                "holds {:?}, not descriptors (a pair file? descriptors come from \
                 `sonarmatch embed`)",
                header.format
            )));
        }
        if header.version > FORMAT_VERSION {
            return Err(bad(format!(
                "format version {} is newer than this build reads ({FORMAT_VERSION})",
                header.version
            )));
        }
        let tensors =
            SafeTensors::deserialize(bytes).map_err(|e| bad(format!("unreadable tensors: {e}")))?;
        let t = tensors
            .tensor(TENSOR)
            .map_err(|_| bad(format!("no {TENSOR:?} tensor")))?;
        let (n, d) = (header.patch_info.len(), header.model.dim);
        if t.dtype() != Dtype::F32 || t.shape() != [n, d] {
            return Err(bad(format!(
                "{TENSOR:?} is {:?} {:?}, expected F32 [{n}, {d}] for {n} patches of width {d}",
                t.dtype(),
                t.shape()
            )));
        }
        let vectors: Vec<f32> = t
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let set = DescriptorSet {
            model: header.model,
            vectors,
            patch_info: header.patch_info,
            source: header.source,
        };
        set.validate().map_err(|e| bad(e.to_string()))?;
        Ok(set)
    }

    /// The descriptors as CSV, one row a patch in the file's order, values only (the
    /// HPatches submission layout; the patches' provenance stays in the safetensors file).
    pub fn to_csv(&self) -> String {
        let mut out = String::with_capacity(self.vectors.len() * 12);
        for i in 0..self.len() {
            let row: Vec<String> = self.row(i).iter().map(|v| format!("{v}")).collect();
            out.push_str(&row.join(","));
            out.push('\n');
        }
        out
    }
}

/// Turns patches into descriptors: a network's branch, a keypoint method's mean
/// descriptor. Rows are unit length (a zero row where there is nothing to describe).
pub trait Describer: Send + Sync {
    /// The model the descriptors come from: its name, id and width.
    fn model(&self) -> DescriptorModel;

    /// One descriptor a patch, `model().dim` values each, in the order of `patches`.
    fn describe(&self, patches: &[&crate::Patch]) -> Result<Vec<f32>>;
}

impl<D: Describer + ?Sized> Describer for Box<D> {
    fn model(&self) -> DescriptorModel {
        (**self).model()
    }
    fn describe(&self, patches: &[&crate::Patch]) -> Result<Vec<f32>> {
        (**self).describe(patches)
    }
}

/// A describer made indifferent to a left-right mirror: each patch's descriptor and its
/// mirror image's, summed and scaled back to unit length. On the real data's unseen classes
/// it raised the one-epoch descriptor network's retrieval mAP on six seeds of six, and
/// lowered it on the training classes (docs/results/ablations.md): a choice, not a default.
pub struct MirroredDescriber<D> {
    inner: D,
}

impl<D: Describer> MirroredDescriber<D> {
    pub fn new(inner: D) -> MirroredDescriber<D> {
        MirroredDescriber { inner }
    }
}

impl<D: Describer> Describer for MirroredDescriber<D> {
    /// `mirrored(NAME)`, an id of its own (derived from the inner model's), so that an
    /// index of mirrored descriptors refuses plain ones and the other way round.
    fn model(&self) -> DescriptorModel {
        let inner = self.inner.model();
        DescriptorModel {
            name: format!("mirrored({})", inner.name),
            id: DescriptorModel::id_of(format!("mirrored:{}", inner.id).as_bytes()),
            dim: inner.dim,
        }
    }

    fn describe(&self, patches: &[&crate::Patch]) -> Result<Vec<f32>> {
        let dim = self.inner.model().dim;
        let plain = self.inner.describe(patches)?;
        let mirrored: Vec<crate::Patch> = patches.iter().map(|p| p.mirrored()).collect();
        let refs: Vec<&crate::Patch> = mirrored.iter().collect();
        let flipped = self.inner.describe(&refs)?;
        let want = patches.len() * dim;
        if plain.len() != want || flipped.len() != want {
            return Err(Error::Config(format!(
                "{}: {} and {} values for {} patches of width {dim}",
                self.inner.model().name,
                plain.len(),
                flipped.len(),
                patches.len()
            )));
        }
        let mut out: Vec<f32> = plain.iter().zip(&flipped).map(|(a, b)| a + b).collect();
        for row in out.chunks_exact_mut(dim.max(1)) {
            let norm = row.iter().map(|v| v * v).sum::<f32>().sqrt();
            // A zero row (nothing described in either view, or two exactly opposite views)
            // stays zero.
            if norm > 0.0 {
                row.iter_mut().for_each(|v| *v /= norm);
            }
        }
        Ok(out)
    }
}

/// Patches described per progress step by [`embed`].
const EMBED_CHUNK: usize = 512;

/// `describer`'s descriptors of `patches`, [`EMBED_CHUNK`] at a time, reporting progress: a
/// describer may copy what it is given (the mirrored one copies every patch), so memory
/// stays that of one chunk.
///
/// # Errors
/// When the describer fails.
pub fn describe_in_chunks(
    describer: &dyn Describer,
    patches: &[&crate::Patch],
    reporter: &dyn crate::progress::Reporter,
) -> Result<Vec<f32>> {
    let model = describer.model();
    let bar = reporter.progress(
        &format!("describing {} patches with {}", patches.len(), model.name),
        patches.len() as u64,
    );
    let mut vectors = Vec::with_capacity(patches.len() * model.dim);
    for chunk in patches.chunks(EMBED_CHUNK) {
        vectors.extend(describer.describe(chunk)?);
        bar.inc(chunk.len() as u64);
    }
    Ok(vectors)
}

/// Describes `patches` (with their provenance `patch_info`) into a set, reporting progress;
/// `source` records what they were read from.
///
/// # Errors
/// When the lengths differ, the describer fails, or gives rows of another width.
pub fn embed(
    describer: &dyn Describer,
    patches: &[&crate::Patch],
    patch_info: Vec<PatchInfo>,
    source: serde_json::Value,
    reporter: &dyn crate::progress::Reporter,
) -> Result<DescriptorSet> {
    if patches.len() != patch_info.len() {
        return Err(Error::Dataset(format!(
            "{} patches with {} provenance records",
            patches.len(),
            patch_info.len()
        )));
    }
    let model = describer.model();
    if model.dim == 0 {
        return Err(Error::Config(format!(
            "{} gives no descriptors",
            model.name
        )));
    }
    let vectors = describe_in_chunks(describer, patches, reporter)?;
    let set = DescriptorSet {
        model,
        vectors,
        patch_info,
        source,
    };
    set.validate()?;
    Ok(set)
}

/// Scales `v` to unit length; a zero vector stays zero (a patch with no keypoints).
pub fn normalise(v: &mut [f32]) {
    let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    if norm > 0.0 {
        v.iter_mut().for_each(|x| *x /= norm);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Describes a patch by its row 0's two ends, `[first, last]` (not unit length, so
    /// that the scaling is seen).
    struct Ends;

    impl Describer for Ends {
        fn model(&self) -> DescriptorModel {
            DescriptorModel {
                name: "ends".into(),
                id: "e".into(),
                dim: 2,
            }
        }
        fn describe(&self, patches: &[&crate::Patch]) -> Result<Vec<f32>> {
            Ok(patches
                .iter()
                .flat_map(|p| [f32::from(p.get(0, 0)), f32::from(p.get(95, 0))])
                .collect())
        }
    }

    #[test]
    fn a_mirrored_describer_sums_both_views_to_unit_length() {
        let mut pixels = vec![0u8; crate::PATCH_PIXELS];
        pixels[0] = 3;
        pixels[95] = 1;
        let p = crate::Patch::from_pixels(pixels).unwrap();
        let zero = crate::Patch::zeros();
        let m = MirroredDescriber::new(Ends);
        // [3, 1] + [1, 3] = [4, 4], to unit length [0.7071, 0.7071]; a zero patch stays 0.
        let d = m.describe(&[&p, &zero]).unwrap();
        let h = std::f32::consts::FRAC_1_SQRT_2;
        for (got, want) in d.iter().zip([h, h, 0.0, 0.0]) {
            assert!((got - want).abs() < 1e-6, "{d:?}");
        }
        let model = m.model();
        assert_eq!(model.name, "mirrored(ends)");
        assert_eq!(model.dim, 2);
        assert_ne!(model.id, "e");
        assert_eq!(model.id, DescriptorModel::id_of(b"mirrored:e"));
    }

    pub(crate) fn set(n: usize, dim: usize) -> DescriptorSet {
        DescriptorSet {
            model: DescriptorModel {
                name: "test".into(),
                id: DescriptorModel::id_of(b"weights"),
                dim,
            },
            vectors: (0..n * dim).map(|i| i as f32 * 0.5).collect(),
            patch_info: (0..n)
                .map(|i| PatchInfo {
                    source: format!("f{i}.png"),
                    class: (i % 2 == 0).then(|| "Valve".to_string()),
                    bbox: None,
                    box_index: None,
                })
                .collect(),
            source: serde_json::json!({"pairs": "test.pairs"}),
        }
    }

    #[test]
    fn round_trips_and_checks_shape_and_values() {
        let s = set(3, 4);
        let bytes = s.to_bytes().unwrap();
        let back = DescriptorSet::from_bytes(&bytes, Path::new("x")).unwrap();
        assert_eq!(back, s);
        assert_eq!(back.row(1), &[2.0, 2.5, 3.0, 3.5]);
        let mut nan = s.clone();
        nan.vectors[5] = f32::NAN;
        let e = nan.to_bytes().unwrap_err().to_string();
        assert!(e.contains("descriptor 1"), "{e}");
        let mut short = s.clone();
        short.vectors.pop();
        assert!(short.to_bytes().is_err());
        let e = DescriptorSet::from_bytes(&bytes[..bytes.len() - 4], Path::new("cut.desc"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("cut.desc"), "{e}");
    }

    #[test]
    fn csv_is_one_row_a_patch() {
        assert_eq!(set(2, 2).to_csv(), "0,0.5\n1,1.5\n");
    }

    #[test]
    fn models_must_agree_on_name_id_and_width() {
        let a = set(1, 4).model;
        assert!(a.check_same(&a.clone(), "q").is_ok());
        let mut b = a.clone();
        b.id = DescriptorModel::id_of(b"other");
        assert!(a
            .check_same(&b, "q")
            .unwrap_err()
            .to_string()
            .contains("another model"));
        b.dim = 8;
        assert!(a
            .check_same(&b, "q")
            .unwrap_err()
            .to_string()
            .contains("8-wide"));
    }

    #[test]
    fn normalise_gives_unit_length_and_keeps_zero() {
        let mut v = [3.0, 4.0];
        normalise(&mut v);
        assert_eq!(v, [0.6, 0.8]);
        let mut z = [0.0; 3];
        normalise(&mut z);
        assert_eq!(z, [0.0; 3]);
    }
}
