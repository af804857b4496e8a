//! The pair-set file (`.pairs`): a [safetensors](https://github.com/huggingface/safetensors)
//! file, readable from Python with `safetensors.numpy.load_file`.
//!
//! Tensors:
//! - `patches`: `U8 [P, 96, 96]`, every distinct patch once;
//! - `pairs`: `U32 [N, 2]`, the two patch indices of each pair;
//! - `labels`: `U8 [N]`, 1 for a match;
//! - `kinds`: `U8 [N]`, 0 `obj-obj+`, 1 `obj-obj-`, 2 `obj-bg-`, 3 unknown.
//!
//! Metadata key `sonarmatch` holds a JSON object: `format` (`"sonarmatch-pairs"`),
//! `version` ([`FORMAT_VERSION`]), `meta` (configuration, seed, split, side) and
//! `patch_info` (provenance of each patch: source frame, class, box).

use std::collections::HashMap;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};

use super::{Pair, PairKind, PairSet, PatchInfo};
use crate::{io, Error, Patch, Result, PATCH_PIXELS, PATCH_SIZE};

/// The value of `format` in the header.
pub const FORMAT_NAME: &str = "sonarmatch-pairs";
/// Bumped whenever the layout changes; readers refuse newer versions.
pub const FORMAT_VERSION: u32 = 1;
const METADATA_KEY: &str = "sonarmatch";

/// True for the entries of a folder of pair files that `pairs --out` replaces whole (see
/// [`crate::io::OutputSet`]): pair files, and temporary ones an older run left behind.
pub fn is_set_entry(name: &str, is_dir: bool) -> bool {
    !is_dir && (name.ends_with(".pairs") || name.contains(".pairs.tmp"))
}

fn view<'a>(
    dtype: Dtype,
    shape: Vec<usize>,
    name: &str,
    bytes: &'a [u8],
) -> Result<(String, TensorView<'a>)> {
    TensorView::new(dtype, shape, bytes)
        .map(|v| (name.to_string(), v))
        .map_err(|e| Error::Config(format!("pair set tensor {name}: {e}")))
}

#[derive(Serialize, Deserialize)]
struct Header {
    format: String,
    version: u32,
    meta: serde_json::Value,
    patch_info: Vec<PatchInfo>,
}

/// Serialises a pair set to bytes. The same set always gives the same bytes.
pub fn to_bytes(set: &PairSet) -> Result<Vec<u8>> {
    set.validate()?;
    let header = Header {
        format: FORMAT_NAME.to_string(),
        version: FORMAT_VERSION,
        meta: set.meta.clone(),
        patch_info: set.patch_info.clone(),
    };
    let header_json = serde_json::to_string(&header)
        .map_err(|e| Error::Config(format!("cannot serialise pair-set header: {e}")))?;

    let mut patch_bytes = Vec::with_capacity(set.patches.len() * PATCH_PIXELS);
    for p in &set.patches {
        patch_bytes.extend_from_slice(p.pixels());
    }
    let mut index_bytes = Vec::with_capacity(set.pairs.len() * 8);
    for p in &set.pairs {
        index_bytes.extend_from_slice(&p.a.to_le_bytes());
        index_bytes.extend_from_slice(&p.b.to_le_bytes());
    }
    let labels: Vec<u8> = set.pairs.iter().map(|p| p.label as u8).collect();
    let kinds: Vec<u8> = set.pairs.iter().map(|p| p.kind.code()).collect();

    let n = set.pairs.len();
    // The views borrow the buffers above; built in a fixed order so output is deterministic.
    let tensors = vec![
        view(
            Dtype::U8,
            vec![set.patches.len(), PATCH_SIZE, PATCH_SIZE],
            "patches",
            &patch_bytes,
        )?,
        view(Dtype::U32, vec![n, 2], "pairs", &index_bytes)?,
        view(Dtype::U8, vec![n], "labels", &labels)?,
        view(Dtype::U8, vec![n], "kinds", &kinds)?,
    ];
    let mut metadata = HashMap::new();
    metadata.insert(METADATA_KEY.to_string(), header_json);
    safetensors::serialize(tensors, Some(metadata))
        .map_err(|e| Error::Config(format!("cannot serialise pair set: {e}")))
}

/// Writes a pair set atomically.
pub fn write(set: &PairSet, path: &Path) -> Result<()> {
    let bytes = to_bytes(set)?;
    io::write_bytes_atomic(path, &bytes)
}

/// Reads a pair set, checking format name, version and every shape.
pub fn read(path: &Path) -> Result<PairSet> {
    let bytes = io::read_bytes(path)?;
    from_bytes(&bytes, path)
}

/// Parses a pair set; `path` only names the file in errors.
pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<PairSet> {
    let bad = |m: String| Error::format(path, m);
    let (_, st_meta) = SafeTensors::read_metadata(bytes).map_err(|e| {
        bad(format!(
            "not a sonarmatch pair set (safetensors header unreadable: {e}); \
             the file may be truncated or of another kind"
        ))
    })?;
    let header_json = st_meta
        .metadata()
        .as_ref()
        .and_then(|m| m.get(METADATA_KEY))
        .ok_or_else(|| {
            bad(format!(
                "a safetensors file, but not a pair set (no {METADATA_KEY:?} metadata)"
            ))
        })?;
    if let Some(other) = io::header_format(header_json).filter(|f| f != FORMAT_NAME) {
        return Err(bad(format!(
            "format is {other:?}, expected {FORMAT_NAME:?}: not a pair file"
        )));
    }
    let header: Header = serde_json::from_str(header_json)
        .map_err(|e| bad(format!("pair-set header is malformed: {e}")))?;
    if header.format != FORMAT_NAME {
        return Err(bad(format!(
            "format is {:?}, expected {FORMAT_NAME:?}",
            header.format
        )));
    }
    if header.version > FORMAT_VERSION {
        return Err(bad(format!(
            "pair-set format version {} is newer than this sonarmatch reads ({FORMAT_VERSION}); \
             upgrade sonarmatch",
            header.version
        )));
    }
    let st = SafeTensors::deserialize(bytes)
        .map_err(|e| bad(format!("pair-set tensors unreadable (truncated?): {e}")))?;
    let tensor = |name: &str, dtype: Dtype| {
        let t = st
            .tensor(name)
            .map_err(|e| bad(format!("tensor {name:?} missing: {e}")))?;
        if t.dtype() != dtype {
            return Err(bad(format!(
                "tensor {name:?} has dtype {:?}, expected {dtype:?}",
                t.dtype()
            )));
        }
        Ok(t)
    };

    let patches_t = tensor("patches", Dtype::U8)?;
    let shape = patches_t.shape();
    if shape.len() != 3 || shape[1] != PATCH_SIZE || shape[2] != PATCH_SIZE {
        return Err(bad(format!(
            "patches have shape {shape:?}, expected [P, {PATCH_SIZE}, {PATCH_SIZE}]"
        )));
    }
    let patches: Vec<Patch> = patches_t
        .data()
        .chunks_exact(PATCH_PIXELS)
        .map(|c| Patch::from_pixels(c.to_vec()))
        .collect::<Result<_>>()?;
    if patches.len() != header.patch_info.len() {
        return Err(bad(format!(
            "{} patches but {} provenance entries",
            patches.len(),
            header.patch_info.len()
        )));
    }

    let pairs_t = tensor("pairs", Dtype::U32)?;
    let n = match pairs_t.shape() {
        [n, 2] => *n,
        s => return Err(bad(format!("pairs have shape {s:?}, expected [N, 2]"))),
    };
    let labels_t = tensor("labels", Dtype::U8)?;
    let kinds_t = tensor("kinds", Dtype::U8)?;
    for (name, t) in [("labels", &labels_t), ("kinds", &kinds_t)] {
        if t.shape() != [n] {
            return Err(bad(format!(
                "{name} have shape {:?}, expected [{n}]",
                t.shape()
            )));
        }
    }
    let index = |chunk: &[u8]| u32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
    let mut pairs = Vec::with_capacity(n);
    for (i, ((ab, &label), &kind)) in pairs_t
        .data()
        .chunks_exact(8)
        .zip(labels_t.data())
        .zip(kinds_t.data())
        .enumerate()
    {
        let kind = PairKind::from_code(kind)
            .ok_or_else(|| bad(format!("pair {i} has unknown kind code {kind}")))?;
        if label > 1 {
            return Err(bad(format!("pair {i} has label {label}, expected 0 or 1")));
        }
        pairs.push(Pair {
            a: index(&ab[..4]),
            b: index(&ab[4..]),
            label: label == 1,
            kind,
        });
    }
    let set = PairSet {
        patches,
        patch_info: header.patch_info,
        pairs,
        meta: header.meta,
    };
    set.validate().map_err(|e| bad(e.to_string()))?;
    Ok(set)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small_set() -> PairSet {
        let patches = vec![
            Patch::from_pixels(vec![1; PATCH_PIXELS]).unwrap(),
            Patch::from_pixels(vec![2; PATCH_PIXELS]).unwrap(),
        ];
        let info = PatchInfo::of_class;
        PairSet {
            patches,
            patch_info: vec![info(Some("Can")), info(None)],
            pairs: vec![
                Pair {
                    a: 0,
                    b: 0,
                    label: true,
                    kind: PairKind::ObjObjPos,
                },
                Pair {
                    a: 0,
                    b: 1,
                    label: false,
                    kind: PairKind::ObjBgNeg,
                },
            ],
            meta: serde_json::json!({"seed": 7}),
        }
    }

    #[test]
    fn round_trip_is_exact_and_deterministic() {
        let set = small_set();
        let bytes = to_bytes(&set).unwrap();
        assert_eq!(bytes, to_bytes(&set).unwrap());
        let back = from_bytes(&bytes, Path::new("x.pairs")).unwrap();
        assert_eq!(back, set);
    }

    #[test]
    fn truncated_file_is_a_clear_error() {
        let bytes = to_bytes(&small_set()).unwrap();
        for cut in [0, 5, 100, bytes.len() - 10] {
            let err = from_bytes(&bytes[..cut], Path::new("cut.pairs")).unwrap_err();
            assert!(err.to_string().contains("cut.pairs"), "{err}");
        }
    }

    #[test]
    fn newer_version_is_refused() {
        let set = small_set();
        let bytes = to_bytes(&set).unwrap();
        let text = String::from_utf8_lossy(&bytes).replace(
            &format!("\\\"version\\\":{FORMAT_VERSION}"),
            "\\\"version\\\":9",
        );
        let err = from_bytes(text.as_bytes(), Path::new("new.pairs")).unwrap_err();
        assert!(err.to_string().contains("newer"), "{err}");
    }

    #[test]
    fn dangling_index_is_refused() {
        let mut set = small_set();
        set.pairs[1].b = 5;
        assert!(to_bytes(&set).is_err());
    }
}
