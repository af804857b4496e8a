//! Nearest-neighbour search over descriptors: an index kept on disk, searched exactly
//! (every gallery descriptor, for galleries up to about 10^5) or approximately through a
//! hierarchical navigable small-world graph (`hnsw_rs`, behind the `hnsw` feature).
//!
//! An index is a folder, written whole or not at all ([`io::OutputSet`]):
//! - `index.json`: format, version, kind, the [`DescriptorModel`] of its descriptors, their
//!   count and SHA-256, the graph's parameters;
//! - `gallery.safetensors`: the gallery's descriptor file, with each patch's provenance;
//! - `graph.hnsw.graph`, `graph.hnsw.data` (kind `hnsw`): the graph as `hnsw_rs` dumps it.
//!
//! Distances are Euclidean between unit descriptors (0 to 2).

#[cfg(feature = "hnsw")]
mod hnsw;
pub mod metrics;

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::descriptors::{DescriptorModel, DescriptorSet};
use crate::{io, Error, Result};

/// The value of `format` in `index.json`.
pub const FORMAT_NAME: &str = "sonarmatch-index";
/// Bumped whenever the layout changes; readers refuse newer versions.
pub const FORMAT_VERSION: u32 = 1;
const MANIFEST: &str = "index.json";
const GALLERY: &str = "gallery.safetensors";
/// The base name `hnsw_rs` dumps the graph under ([`GRAPH_FILES`] are its two files).
#[cfg(feature = "hnsw")]
const GRAPH_BASENAME: &str = "graph";

/// One search result: a gallery row and its distance to the query.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Neighbour {
    pub index: usize,
    pub distance: f32,
}

/// How an index searches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IndexKind {
    /// Every gallery descriptor, exactly.
    Exact,
    /// A navigable small-world graph (Malkov and Yashunin 2018): approximate, much faster
    /// on large galleries.
    Hnsw,
}

impl IndexKind {
    pub const ALL: [IndexKind; 2] = [IndexKind::Exact, IndexKind::Hnsw];

    pub fn name(self) -> &'static str {
        match self {
            IndexKind::Exact => "exact",
            IndexKind::Hnsw => "hnsw",
        }
    }
}

/// The graph's parameters, checked by [`HnswParams::check`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct HnswParams {
    /// Neighbours kept per node and layer (`M`; 2 to 256).
    pub max_connections: usize,
    /// Candidates explored while inserting.
    pub ef_construction: usize,
    /// Candidates explored while searching (at least the k asked for is used).
    pub ef_search: usize,
}

impl Default for HnswParams {
    /// `M` 16, ef 200 and 64: the common defaults of HNSW libraries.
    fn default() -> Self {
        HnswParams {
            max_connections: 16,
            ef_construction: 200,
            ef_search: 64,
        }
    }
}

impl HnswParams {
    /// # Errors
    /// [`Error::Config`] naming the parameter out of range.
    pub fn check(self) -> Result<HnswParams> {
        if !(2..=256).contains(&self.max_connections) {
            return Err(Error::Config(format!(
                "hnsw max connections {} is not in 2..=256",
                self.max_connections
            )));
        }
        if self.ef_construction == 0 || self.ef_search == 0 {
            return Err(Error::Config(
                "hnsw ef-construction and ef-search must be at least 1".into(),
            ));
        }
        Ok(self)
    }
}

/// `index.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub version: u32,
    pub kind: IndexKind,
    pub model: DescriptorModel,
    pub count: usize,
    /// SHA-256 of `gallery.safetensors`, checked when the index is opened.
    pub gallery_sha256: String,
    pub hnsw: Option<HnswParams>,
    /// SHA-256 of each graph file (kind `hnsw`), by file name, checked when opened: a
    /// graph copied from another index of the same size would answer with its neighbours.
    #[serde(default)]
    pub graph_sha256: std::collections::BTreeMap<String, String>,
}

/// Squared Euclidean distances from `query` to every `dim`-wide row of `rows`; none when
/// `dim` is 0 or `query` is not `dim` wide.
pub fn squared_distances(rows: &[f32], dim: usize, query: &[f32]) -> Vec<f32> {
    if dim == 0 || query.len() != dim {
        return Vec::new();
    }
    rows.chunks_exact(dim)
        .map(|r| crate::distance::squared_l2(r, query))
        .collect()
}

/// The `k` rows of `rows` nearest to `query`, nearest first (ties by row index); none when
/// `query` is not `dim` wide.
pub fn exact_nearest(rows: &[f32], dim: usize, query: &[f32], k: usize) -> Vec<Neighbour> {
    let d = squared_distances(rows, dim, query);
    let mut order: Vec<usize> = (0..d.len()).collect();
    let by = |a: &usize, b: &usize| d[*a].total_cmp(&d[*b]).then(a.cmp(b));
    let k = k.min(order.len());
    if k == 0 {
        return Vec::new();
    }
    if k < order.len() {
        order.select_nth_unstable_by(k - 1, by);
        order.truncate(k);
    }
    order.sort_by(by);
    order
        .into_iter()
        .map(|i| Neighbour {
            index: i,
            distance: d[i].sqrt(),
        })
        .collect()
}

/// The share of `exact`'s neighbours that `approx` found, over all queries (recall@k of
/// an approximate search against the exact one).
pub fn recall_against(exact: &[Vec<Neighbour>], approx: &[Vec<Neighbour>]) -> f64 {
    let (mut found, mut total) = (0usize, 0usize);
    for (e, a) in exact.iter().zip(approx) {
        total += e.len();
        found += e
            .iter()
            .filter(|n| a.iter().any(|m| m.index == n.index))
            .count();
    }
    if total == 0 {
        1.0
    } else {
        found as f64 / total as f64
    }
}

/// The graph files of an index of kind `hnsw`.
const GRAPH_FILES: [&str; 2] = ["graph.hnsw.graph", "graph.hnsw.data"];

/// True for the entries of an index folder (what [`build`] replaces): its files and the
/// temporary files of a killed writer (`NAME.tmpPID`), nothing else.
fn is_index_entry(name: &str, is_dir: bool) -> bool {
    let ours = |n: &str| n == MANIFEST || n == GALLERY || GRAPH_FILES.contains(&n);
    !is_dir && (ours(name) || io::stale_temp_base(name).is_some_and(ours))
}

/// Builds an index of `gallery` into the folder `out`, replacing an older index whole.
///
/// # Errors
/// When the gallery is empty or invalid, the parameters are out of range, `out` holds
/// anything but an index, or (kind `hnsw`) the build lacks the `hnsw` feature.
pub fn build(
    gallery: &DescriptorSet,
    kind: IndexKind,
    params: HnswParams,
    out: &Path,
) -> Result<Manifest> {
    gallery.validate()?;
    if gallery.is_empty() {
        return Err(Error::Dataset("an index of no descriptors".into()));
    }
    let params = params.check()?;
    // Refused before anything is written: `out` stays as it was.
    #[cfg(not(feature = "hnsw"))]
    if matches!(kind, IndexKind::Hnsw) {
        return Err(no_hnsw());
    }
    let set = io::OutputSet::begin(out, is_index_entry)?;
    let bytes = gallery.to_bytes()?;
    io::write_bytes_atomic(&set.path().join(GALLERY), &bytes)?;
    let mut graph_sha256 = std::collections::BTreeMap::new();
    let hnsw = match kind {
        IndexKind::Exact => None,
        IndexKind::Hnsw => {
            build_graph(gallery, params, set.path())?;
            for file in GRAPH_FILES {
                let bytes = io::read_bytes(&set.path().join(file))?;
                graph_sha256.insert(file.to_string(), DescriptorModel::id_of(&bytes));
            }
            Some(params)
        }
    };
    let manifest = Manifest {
        format: FORMAT_NAME.into(),
        version: FORMAT_VERSION,
        kind,
        model: gallery.model.clone(),
        count: gallery.len(),
        gallery_sha256: DescriptorModel::id_of(&bytes),
        hnsw,
        graph_sha256,
    };
    io::write_json_atomic(&set.path().join(MANIFEST), &manifest)?;
    set.commit()?;
    Ok(manifest)
}

#[cfg(feature = "hnsw")]
fn build_graph(gallery: &DescriptorSet, params: HnswParams, dir: &Path) -> Result<()> {
    hnsw::build(gallery, params, dir, GRAPH_BASENAME)
}

#[cfg(not(feature = "hnsw"))]
fn build_graph(_: &DescriptorSet, _: HnswParams, _: &Path) -> Result<()> {
    Err(no_hnsw())
}

#[cfg(not(feature = "hnsw"))]
fn no_hnsw() -> Error {
    Error::Config(
        "this build has no approximate index: build sonarmatch with `--features hnsw` \
         (for example `cargo install --path crates/sonarmatch-cli --features hnsw`), or use \
         --kind exact"
            .into(),
    )
}

/// An index opened from its folder.
#[derive(Debug)]
pub struct Index {
    pub manifest: Manifest,
    pub gallery: DescriptorSet,
    dir: PathBuf,
}

impl Index {
    /// Opens the index in `dir`, checking its manifest and that the gallery file is the
    /// one it was built from.
    pub fn open(dir: &Path) -> Result<Index> {
        let manifest_path = dir.join(MANIFEST);
        if !dir.is_dir() {
            return Err(Error::format(dir, "not an index folder (no such folder)"));
        }
        let bytes = io::read_bytes(&manifest_path)?;
        let manifest: Manifest = serde_json::from_slice(&bytes)
            .map_err(|e| Error::format(&manifest_path, format!("not an index manifest: {e}")))?;
        if manifest.format != FORMAT_NAME {
            return Err(Error::format(
                &manifest_path,
                format!("holds {:?}, not a sonarmatch index", manifest.format),
            ));
        }
        if manifest.version > FORMAT_VERSION {
            return Err(Error::format(
                &manifest_path,
                format!(
                    "index version {} is newer than this build reads ({FORMAT_VERSION})",
                    manifest.version
                ),
            ));
        }
        let gallery_path = dir.join(GALLERY);
        let gallery_bytes = io::read_bytes(&gallery_path)?;
        if DescriptorModel::id_of(&gallery_bytes) != manifest.gallery_sha256 {
            return Err(Error::format(
                &gallery_path,
                "differs from the gallery the index was built from (edited or replaced); \
                 rebuild the index",
            ));
        }
        let gallery = DescriptorSet::from_bytes(&gallery_bytes, &gallery_path)?;
        if gallery.model != manifest.model || gallery.len() != manifest.count {
            return Err(Error::format(
                &manifest_path,
                "disagrees with its gallery file on the model or the count",
            ));
        }
        if manifest.kind == IndexKind::Hnsw {
            if manifest.hnsw.is_none() {
                return Err(Error::format(
                    &manifest_path,
                    "kind hnsw without its parameters",
                ));
            }
            for file in GRAPH_FILES {
                let path = dir.join(file);
                let bytes = io::read_bytes(&path)?;
                if manifest.graph_sha256.get(file) != Some(&DescriptorModel::id_of(&bytes)) {
                    return Err(Error::format(
                        &path,
                        "differs from the graph the index was built with (edited, replaced or \
                         copied from another index); rebuild the index",
                    ));
                }
            }
        }
        Ok(Index {
            manifest,
            gallery,
            dir: dir.to_path_buf(),
        })
    }

    /// The `k` nearest gallery descriptors of each of `queries` (rows of `dim` values, from
    /// the index's model: checked by the caller with [`DescriptorModel::check_same`]).
    ///
    /// # Errors
    /// When the rows are not `dim` wide, or the graph files are missing or damaged.
    pub fn search(&self, queries: &[f32], k: usize) -> Result<Vec<Vec<Neighbour>>> {
        self.search_with(queries, k, None)
    }

    /// [`Index::search`] one query at a time on one thread, with each query's seconds
    /// (latency, for benchmarks; the graph is loaded once, before the first).
    pub fn search_timed(
        &self,
        queries: &[f32],
        k: usize,
    ) -> Result<(Vec<Vec<Neighbour>>, Vec<f64>)> {
        let mut seconds = Vec::new();
        let found = self.search_with(queries, k, Some(&mut seconds))?;
        Ok((found, seconds))
    }

    fn search_with(
        &self,
        queries: &[f32],
        k: usize,
        one_by_one: Option<&mut Vec<f64>>,
    ) -> Result<Vec<Vec<Neighbour>>> {
        let dim = self.manifest.model.dim;
        if !queries.len().is_multiple_of(dim) {
            return Err(Error::Config(format!(
                "{} query values are not whole {dim}-wide descriptors",
                queries.len()
            )));
        }
        match (self.manifest.kind, self.manifest.hnsw, one_by_one) {
            (IndexKind::Hnsw, Some(params), timed) => self.search_graph(queries, k, params, timed),
            (_, _, Some(seconds)) => Ok(queries
                .chunks_exact(dim)
                .map(|q| {
                    let started = std::time::Instant::now();
                    let hits = exact_nearest(&self.gallery.vectors, dim, q, k);
                    seconds.push(started.elapsed().as_secs_f64());
                    hits
                })
                .collect()),
            (_, _, None) => Ok(queries
                .par_chunks_exact(dim)
                .map(|q| exact_nearest(&self.gallery.vectors, dim, q, k))
                .collect()),
        }
    }

    #[cfg(feature = "hnsw")]
    fn search_graph(
        &self,
        queries: &[f32],
        k: usize,
        params: HnswParams,
        one_by_one: Option<&mut Vec<f64>>,
    ) -> Result<Vec<Vec<Neighbour>>> {
        hnsw::search(
            &self.dir,
            GRAPH_BASENAME,
            &self.manifest,
            queries,
            k,
            params.ef_search,
            one_by_one,
        )
    }

    #[cfg(not(feature = "hnsw"))]
    fn search_graph(
        &self,
        _: &[f32],
        _: usize,
        _: HnswParams,
        _: Option<&mut Vec<f64>>,
    ) -> Result<Vec<Vec<Neighbour>>> {
        let _ = &self.dir;
        Err(no_hnsw())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pairs::PatchInfo;

    pub(crate) fn random_set(n: usize, dim: usize, seed: u64) -> DescriptorSet {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut vectors = Vec::with_capacity(n * dim);
        for _ in 0..n {
            let mut v: Vec<f32> = (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect();
            crate::descriptors::normalise(&mut v);
            vectors.extend(v);
        }
        DescriptorSet {
            model: DescriptorModel {
                name: "random".into(),
                id: DescriptorModel::id_of(&seed.to_le_bytes()),
                dim,
            },
            vectors,
            patch_info: (0..n)
                .map(|i| PatchInfo {
                    source: format!("p{i}"),
                    class: None,
                    bbox: None,
                    box_index: None,
                })
                .collect(),
            source: serde_json::Value::Null,
        }
    }

    #[test]
    fn exact_nearest_by_hand() {
        // Rows at 0, 3, 1, 3 on a line; query 2.9: distances 2.9, 0.1, 1.9, 0.1.
        let rows = [0.0, 3.0, 1.0, 3.0];
        let n = exact_nearest(&rows, 1, &[2.9], 3);
        let idx: Vec<usize> = n.iter().map(|n| n.index).collect();
        assert_eq!(idx, vec![1, 3, 2], "ties go by row index");
        assert!((n[2].distance - 1.9).abs() < 1e-6);
        assert_eq!(exact_nearest(&rows, 1, &[0.0], 10).len(), 4);
        assert!(exact_nearest(&rows, 1, &[0.0], 0).is_empty());
    }

    #[test]
    fn recall_counts_found_neighbours() {
        let n = |i| Neighbour {
            index: i,
            distance: 0.0,
        };
        let exact = vec![vec![n(1), n(2)], vec![n(3), n(4)]];
        let approx = vec![vec![n(2), n(9)], vec![n(4), n(3)]];
        assert_eq!(recall_against(&exact, &approx), 0.75);
    }

    fn temp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("sm-index-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn exact_index_round_trips_and_refuses_an_edited_gallery() {
        let dir = temp("exact");
        let set = random_set(50, 8, 1);
        build(&set, IndexKind::Exact, HnswParams::default(), &dir).unwrap();
        let index = Index::open(&dir).unwrap();
        assert_eq!(index.gallery, set);
        let hits = index.search(set.row(7), 3).unwrap();
        assert_eq!(hits[0][0].index, 7);
        assert!(hits[0][0].distance < 1e-3);
        assert!(index.search(&[0.0; 3], 1).is_err());
        // A gallery edited after the build is refused by name.
        let mut bytes = std::fs::read(dir.join(GALLERY)).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        std::fs::write(dir.join(GALLERY), bytes).unwrap();
        let e = Index::open(&dir).unwrap_err().to_string();
        assert!(e.contains("gallery.safetensors"), "{e}");
        // A folder holding other files is not replaced.
        let other = temp("other");
        std::fs::create_dir_all(&other).unwrap();
        std::fs::write(other.join("notes.txt"), "keep").unwrap();
        assert!(build(&set, IndexKind::Exact, HnswParams::default(), &other).is_err());
        assert!(other.join("notes.txt").exists());
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_dir_all(&other);
    }

    #[test]
    fn parameters_are_checked() {
        let bad = HnswParams {
            max_connections: 300,
            ..HnswParams::default()
        };
        assert!(bad.check().is_err());
        assert!(HnswParams::default().check().is_ok());
    }

    #[cfg(feature = "hnsw")]
    #[test]
    fn hnsw_index_finds_most_exact_neighbours() {
        let dir = temp("hnsw");
        let set = random_set(2000, 16, 2);
        build(&set, IndexKind::Hnsw, HnswParams::default(), &dir).unwrap();
        let index = Index::open(&dir).unwrap();
        let queries = random_set(50, 16, 3);
        let approx = index.search(&queries.vectors, 10).unwrap();
        let exact: Vec<Vec<Neighbour>> = queries
            .vectors
            .chunks_exact(16)
            .map(|q| exact_nearest(&set.vectors, 16, q, 10))
            .collect();
        let recall = recall_against(&exact, &approx);
        assert!(recall > 0.9, "recall@10 {recall}");
        // A graph file changed after the build is refused by name.
        let graph = dir.join(GRAPH_FILES[1]);
        let mut bytes = std::fs::read(&graph).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        std::fs::write(&graph, bytes).unwrap();
        let e = Index::open(&dir).unwrap_err().to_string();
        assert!(e.contains("graph.hnsw.data"), "{e}");
        // Distances are Euclidean, as the exact search's.
        let (a, e) = (&approx[0][0], &exact[0][0]);
        if a.index == e.index {
            assert!((a.distance - e.distance).abs() < 1e-4, "{a:?} {e:?}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
