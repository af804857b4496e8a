//! A contact sheet of sample pairs, one row of pairs per kind (like the paper's Fig. 1).
//!
//! Each pair is shown as its two patches side by side inside a frame whose colour gives
//! the label: green for a match, red for a non-match. Rows follow the kind order
//! `obj-obj+`, `obj-obj-`, `obj-bg-`.

use std::path::Path;

use image::{Rgb, RgbImage};
use rand::seq::IndexedRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::{PairKind, PairSet};
use crate::{io, Error, Result, PATCH_SIZE};

const BORDER: u32 = 3;
const GAP: u32 = 8;
const MATCH: Rgb<u8> = Rgb([40, 180, 60]);
const NO_MATCH: Rgb<u8> = Rgb([200, 50, 40]);
const PAPER: Rgb<u8> = Rgb([255, 255, 255]);

/// Renders `per_kind` randomly chosen pairs of each kind present in `set`.
pub fn render(set: &PairSet, per_kind: usize, seed: u64) -> Result<RgbImage> {
    if set.is_empty() || per_kind == 0 {
        return Err(Error::Config(
            "nothing to draw: no pairs or per_kind = 0".into(),
        ));
    }
    let kinds: Vec<PairKind> = set.kind_counts().into_iter().map(|(k, _)| k).collect();
    let p = PATCH_SIZE as u32;
    let cell_w = 2 * p + 2 * BORDER;
    let cell_h = p + 2 * BORDER;
    let width = per_kind as u32 * (cell_w + GAP) + GAP;
    let height = kinds.len() as u32 * (cell_h + GAP) + GAP;
    let mut sheet = RgbImage::from_pixel(width, height, PAPER);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for (row, kind) in kinds.iter().enumerate() {
        let members: Vec<usize> = (0..set.len())
            .filter(|&i| set.pairs[i].kind == *kind)
            .collect();
        let chosen: Vec<usize> = members
            .choose_multiple(&mut rng, per_kind)
            .copied()
            .collect();
        for (col, &i) in chosen.iter().enumerate() {
            let x0 = GAP + col as u32 * (cell_w + GAP);
            let y0 = GAP + row as u32 * (cell_h + GAP);
            let colour = if set.pairs[i].label { MATCH } else { NO_MATCH };
            for y in 0..cell_h {
                for x in 0..cell_w {
                    sheet.put_pixel(x0 + x, y0 + y, colour);
                }
            }
            let (a, b) = set.patches_of(i);
            for (k, patch) in [a, b].into_iter().enumerate() {
                let px0 = x0 + BORDER + k as u32 * p;
                for y in 0..p {
                    for x in 0..p {
                        let v = patch.get(x as usize, y as usize);
                        sheet.put_pixel(px0 + x, y0 + BORDER + y, Rgb([v, v, v]));
                    }
                }
            }
        }
    }
    Ok(sheet)
}

/// Renders and writes the sheet as PNG, atomically.
pub fn write_sheet(set: &PairSet, per_kind: usize, seed: u64, path: &Path) -> Result<()> {
    let sheet = render(set, per_kind, seed)?;
    let mut bytes = Vec::new();
    sheet
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .map_err(|source| Error::Image {
            path: path.to_path_buf(),
            source,
        })?;
    io::write_bytes_atomic(path, &bytes)
}
