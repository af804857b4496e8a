//! A contact sheet of sample pairs, one row of pairs per kind (like the paper's Fig. 1).
//!
//! Each pair is shown as its two patches side by side inside a frame whose colour gives
//! the label: green for a match, red for a non-match. Under each patch is its class (or
//! "background"), and each row starts with its kind, so that a person can check the pairs
//! by eye. Rows follow the kind order `obj-obj+`, `obj-obj-`, `obj-bg-`.

use std::path::Path;

use image::{Rgb, RgbImage};
use rand::seq::IndexedRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::{PairKind, PairSet};
use crate::eval::plot::{self, Text};
use crate::{io, Error, Result, PATCH_SIZE};

const BORDER: u32 = 3;
const GAP: u32 = 8;
/// Height of the class captions under a pair, and their text size.
const CAPTION_H: u32 = 18;
const CAPTION_SIZE: u32 = 13;
/// Width of the kind column on the left, and its text size.
const KIND_W: u32 = 92;
const KIND_SIZE: u32 = 15;
/// Height of the legend line at the top.
const LEGEND_H: u32 = 24;
const MATCH: Rgb<u8> = Rgb([40, 180, 60]);
const NO_MATCH: Rgb<u8> = Rgb([200, 50, 40]);
const PAPER: Rgb<u8> = Rgb([255, 255, 255]);
const INK: [u8; 3] = [20, 20, 20];
/// What a patch without an object class is called.
const BACKGROUND: &str = "background";

/// Where the pixels of the sheet go.
struct Layout {
    cell_w: u32,
    cell_h: u32,
}

impl Layout {
    fn new() -> Layout {
        let p = PATCH_SIZE as u32;
        Layout {
            cell_w: 2 * p + 2 * BORDER,
            cell_h: p + 2 * BORDER + CAPTION_H,
        }
    }
    /// Top-left corner of the cell in `row`, `col`.
    fn cell(&self, row: usize, col: usize) -> (u32, u32) {
        (
            KIND_W + GAP + col as u32 * (self.cell_w + GAP),
            LEGEND_H + GAP + row as u32 * (self.cell_h + GAP),
        )
    }
}

/// Renders `per_kind` randomly chosen pairs of each kind present in `set`, with the class
/// of each patch under it and the kind of each row beside it. `path` is named in errors.
pub fn render(set: &PairSet, per_kind: usize, seed: u64, path: &Path) -> Result<RgbImage> {
    if set.is_empty() || per_kind == 0 {
        return Err(Error::Config(
            "nothing to draw: no pairs or per_kind = 0".into(),
        ));
    }
    let kinds: Vec<PairKind> = set.kind_counts().into_iter().map(|(k, _)| k).collect();
    let p = PATCH_SIZE as u32;
    let layout = Layout::new();
    let width = KIND_W + per_kind as u32 * (layout.cell_w + GAP) + GAP;
    let height = LEGEND_H + kinds.len() as u32 * (layout.cell_h + GAP) + GAP;
    let mut sheet = RgbImage::from_pixel(width, height, PAPER);
    let mut texts = vec![Text {
        text: "frame: green = match, red = non-match; under each patch: its class".into(),
        x: GAP as i32,
        y: 5,
        size: KIND_SIZE,
        colour: INK,
    }];
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for (row, kind) in kinds.iter().enumerate() {
        let (_, row_y) = layout.cell(row, 0);
        texts.push(Text {
            text: kind.as_str().into(),
            x: GAP as i32,
            y: (row_y + p / 2 - KIND_SIZE / 2) as i32,
            size: KIND_SIZE,
            colour: INK,
        });
        let members: Vec<usize> = (0..set.len())
            .filter(|&i| set.pairs[i].kind == *kind)
            .collect();
        let chosen: Vec<usize> = members
            .choose_multiple(&mut rng, per_kind)
            .copied()
            .collect();
        for (col, &i) in chosen.iter().enumerate() {
            let (x0, y0) = layout.cell(row, col);
            let pair = set.pairs[i];
            let colour = if pair.label { MATCH } else { NO_MATCH };
            for y in 0..p + 2 * BORDER {
                for x in 0..layout.cell_w {
                    sheet.put_pixel(x0 + x, y0 + y, colour);
                }
            }
            let (a, b) = set.patches_of(i);
            for (k, (patch, index)) in [(a, pair.a), (b, pair.b)].into_iter().enumerate() {
                let px0 = x0 + BORDER + k as u32 * p;
                for y in 0..p {
                    for x in 0..p {
                        let v = patch.get(x as usize, y as usize);
                        sheet.put_pixel(px0 + x, y0 + BORDER + y, Rgb([v, v, v]));
                    }
                }
                let class = set
                    .patch_info
                    .get(index as usize)
                    .and_then(|info| info.class.as_deref())
                    .unwrap_or(BACKGROUND);
                let w = plot::text_width(class, CAPTION_SIZE, path)?;
                texts.push(Text {
                    text: class.into(),
                    // Centred under its patch, and left-aligned when wider than it.
                    x: (px0 + p.saturating_sub(w) / 2) as i32,
                    y: (y0 + p + 2 * BORDER + 2) as i32,
                    size: CAPTION_SIZE,
                    colour: INK,
                });
            }
        }
    }
    plot::draw_text(&mut sheet, &texts, path)?;
    Ok(sheet)
}

/// Renders and writes the sheet as PNG, atomically.
pub fn write_sheet(set: &PairSet, per_kind: usize, seed: u64, path: &Path) -> Result<()> {
    let sheet = render(set, per_kind, seed, path)?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pairs::{Pair, PatchInfo};
    use crate::Patch;

    fn info(class: Option<&str>) -> PatchInfo {
        PatchInfo::of_class(class)
    }

    fn set() -> PairSet {
        let p = PATCH_SIZE * PATCH_SIZE;
        PairSet {
            patches: vec![
                Patch::from_pixels(vec![10; p]).unwrap(),
                Patch::from_pixels(vec![200; p]).unwrap(),
                Patch::from_pixels(vec![90; p]).unwrap(),
            ],
            patch_info: vec![info(Some("Valve")), info(Some("Can")), info(None)],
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
                    kind: PairKind::ObjObjNeg,
                },
                Pair {
                    a: 1,
                    b: 2,
                    label: false,
                    kind: PairKind::ObjBgNeg,
                },
            ],
            meta: serde_json::Value::Null,
        }
    }

    #[test]
    fn rows_are_kinds_frames_are_labels_and_captions_are_inked() {
        let path = Path::new("sheet.png");
        let sheet = render(&set(), 1, 0, path).unwrap();
        let layout = Layout::new();
        let p = PATCH_SIZE as u32;
        // Three kinds, one pair each: three rows of one cell, beside the kind column.
        assert_eq!(sheet.width(), KIND_W + layout.cell_w + 2 * GAP);
        assert_eq!(sheet.height(), LEGEND_H + 3 * (layout.cell_h + GAP) + GAP);
        // Row 0 is obj-obj+ (a match: green frame), row 1 obj-obj- (red).
        let (x0, y0) = layout.cell(0, 0);
        assert_eq!(*sheet.get_pixel(x0, y0), MATCH);
        assert_eq!(
            *sheet.get_pixel(x0 + BORDER + 5, y0 + BORDER + 5),
            Rgb([10, 10, 10])
        );
        let (x1, y1) = layout.cell(1, 0);
        assert_eq!(*sheet.get_pixel(x1, y1), NO_MATCH);
        assert_eq!(
            *sheet.get_pixel(x1 + BORDER + p + 5, y1 + BORDER + 5),
            Rgb([200; 3])
        );
        // Text was set in each caption strip and in the kind column.
        let dark = |x0: u32, y0: u32, w: u32, h: u32| {
            (y0..y0 + h).any(|y| (x0..x0 + w).any(|x| sheet.get_pixel(x, y)[0] < 128))
        };
        for row in 0..3 {
            let (x, y) = layout.cell(row, 0);
            let caption_y = y + p + 2 * BORDER;
            assert!(dark(x, caption_y, p, CAPTION_H), "caption of row {row} a");
            assert!(
                dark(x + p, caption_y, p, CAPTION_H),
                "caption of row {row} b"
            );
            assert!(dark(0, y, KIND_W, p), "kind of row {row}");
        }
    }

    #[test]
    fn an_empty_request_is_refused() {
        assert!(render(&set(), 0, 0, Path::new("s.png")).is_err());
    }
}
