//! The approximate index: `hnsw_rs`'s navigable small-world graph with Euclidean distance,
//! dumped into and reloaded from the index folder.
//!
//! The graph's level draws come from `hnsw_rs`'s own fixed seed, but descriptors are
//! inserted in parallel, so two builds of one gallery may link a few nodes differently;
//! results can differ in the last neighbours, which is what recall@k against the exact
//! search measures.

use std::path::Path;

use hnsw_rs::prelude::{AnnT, DistL2, Hnsw, HnswIo};

use super::{HnswParams, Manifest, Neighbour};
use crate::descriptors::DescriptorSet;
use crate::{Error, Result};

/// `hnsw_rs`'s layer cap (its `NB_LAYER_MAX`).
const MAX_LAYERS: usize = 16;

pub(super) fn build(
    gallery: &DescriptorSet,
    params: HnswParams,
    dir: &Path,
    basename: &str,
) -> Result<()> {
    let hnsw: Hnsw<'_, f32, DistL2> = Hnsw::new(
        params.max_connections,
        gallery.len(),
        MAX_LAYERS,
        params.ef_construction,
        DistL2 {},
    );
    let rows: Vec<(&[f32], usize)> = (0..gallery.len()).map(|i| (gallery.row(i), i)).collect();
    hnsw.parallel_insert_slice(&rows);
    let written = hnsw
        .file_dump(dir, basename)
        .map_err(|e| Error::Config(format!("{}: cannot write the graph: {e}", dir.display())))?;
    if written != basename {
        return Err(Error::Config(format!(
            "{}: the graph was written as {written:?}, not {basename:?}",
            dir.display()
        )));
    }
    Ok(())
}

pub(super) fn search(
    dir: &Path,
    basename: &str,
    manifest: &Manifest,
    queries: &[f32],
    k: usize,
    ef_search: usize,
    one_by_one: Option<&mut Vec<f64>>,
) -> Result<Vec<Vec<Neighbour>>> {
    for ext in ["graph", "data"] {
        let file = dir.join(format!("{basename}.hnsw.{ext}"));
        if !file.is_file() {
            return Err(Error::format(
                &file,
                "missing: the index's graph is incomplete",
            ));
        }
    }
    let mut io = HnswIo::new(dir, basename);
    let mut hnsw: Hnsw<'_, f32, DistL2> = io.load_hnsw().map_err(|e| {
        Error::format(
            dir.join(format!("{basename}.hnsw.graph")),
            format!("unreadable graph: {e}"),
        )
    })?;
    if hnsw.get_nb_point() != manifest.count {
        return Err(Error::format(
            dir.join(format!("{basename}.hnsw.data")),
            format!(
                "holds {} points, the index {}",
                hnsw.get_nb_point(),
                manifest.count
            ),
        ));
    }
    hnsw.set_searching_mode(true);
    let dim = manifest.model.dim;
    let ef = ef_search.max(k);
    let rows: Vec<Vec<f32>> = queries.chunks_exact(dim).map(<[f32]>::to_vec).collect();
    let found = match one_by_one {
        Some(seconds) => rows
            .iter()
            .map(|q| {
                let started = std::time::Instant::now();
                let hits = hnsw.search(q, k, ef);
                seconds.push(started.elapsed().as_secs_f64());
                hits
            })
            .collect(),
        None => hnsw.parallel_search(&rows, k, ef),
    };
    found
        .into_iter()
        .map(|hits| {
            hits.into_iter()
                .map(|n| {
                    if n.d_id >= manifest.count {
                        return Err(Error::format(
                            dir.join(format!("{basename}.hnsw.graph")),
                            format!("names point {} of an index of {}", n.d_id, manifest.count),
                        ));
                    }
                    Ok(Neighbour {
                        index: n.d_id,
                        distance: n.distance,
                    })
                })
                .collect()
        })
        .collect()
}
