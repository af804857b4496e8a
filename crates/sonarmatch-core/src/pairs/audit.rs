//! What a pair file's background patches actually show (issue 13, section 5): each was
//! drawn as a w x h box tested against the fan and the boxes, but with square crops the
//! patch is the max(w, h) square around it. This re-tests the region really cut.

use std::collections::BTreeMap;

use serde::Serialize;

use super::PairSet;
use crate::data::Dataset;
use crate::fan::FanMask;
use crate::geometry::BBox;
use crate::patch::{cut_box, extract_patch, CropMode};
use crate::{Error, Result};

/// Counts over a pair file's background patches (each patch once, however many pairs use it).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct BackgroundAudit {
    /// The crop mode the file was made with, which decides what was cut.
    pub crop: CropMode,
    pub patches: usize,
    /// The cut region has a corner outside the fan (or the frame): the patch shows the
    /// fan's edge or zero padding.
    pub cut_leaves_fan: usize,
    /// The cut region overlaps a ground-truth box with IoU at or above the limit.
    pub cut_overlaps_box: usize,
    /// The cut region covers half or more of some ground-truth box: an object is in the
    /// patch, though the IoU (diluted by the larger square) may stay under the limit.
    pub cut_holds_half_a_box: usize,
    /// Patches failing any of the three.
    pub any: usize,
    /// Object patches with a box, for comparison: an object near the fan's edge shows it
    /// too, so the edge is a shortcut only where the two rates differ.
    pub objects: usize,
    /// Object patches whose cut region leaves the fan.
    pub objects_cut_leaves_fan: usize,
}

/// Whether the region `crop` cuts for `bbox` has a corner outside `fan` (or the frame):
/// the patch then shows the fan's edge or zero padding.
pub(crate) fn cut_leaves_fan(fan: &FanMask, bbox: &BBox, crop: CropMode) -> bool {
    !cut_box(bbox, crop)
        .corners()
        .iter()
        .all(|&(x, y)| fan.contains(x, y))
}

/// Re-tests every background patch of `set` as it was cut, against the frames of `dataset`
/// it names, with the IoU limit `max_iou`. Every patch with a box is cut again from its
/// frame first and must equal the stored one, so that a data set other than the file's
/// (same frame names, other pixels) is an error, not other figures; the overlap tests use
/// `dataset`'s boxes, which this cannot check. Errors name the patch and frame.
pub fn audit_backgrounds(
    set: &PairSet,
    dataset: &Dataset,
    crop: CropMode,
    max_iou: f32,
) -> Result<BackgroundAudit> {
    let frame_index: BTreeMap<&str, usize> = dataset
        .frames
        .iter()
        .enumerate()
        .map(|(i, f)| (f.name.as_str(), i))
        .collect();
    // Patch indices by frame, each with its box.
    let mut by_frame: BTreeMap<usize, Vec<(usize, BBox)>> = BTreeMap::new();
    for (i, info) in set.patch_info.iter().enumerate() {
        let Some(bbox) = info.bbox else {
            if info.class.is_none() {
                return Err(Error::Dataset(format!(
                    "background patch {i} ({}) has no box: it was not cut from a frame",
                    info.source
                )));
            }
            // Objects of crop sets and imported pair files carry no box: nothing to compare.
            continue;
        };
        let &frame = frame_index.get(info.source.as_str()).ok_or_else(|| {
            Error::Dataset(format!(
                "patch {i} names frame {:?}, which {} does not hold",
                info.source,
                dataset.root.display()
            ))
        })?;
        by_frame.entry(frame).or_default().push((i, bbox));
    }
    let mut audit = BackgroundAudit {
        crop,
        ..BackgroundAudit::default()
    };
    for (index, patches) in by_frame {
        let frame = &dataset.frames[index];
        let image = frame.load_image()?;
        let fan = FanMask::from_frame(&image);
        for (i, bbox) in patches {
            if set.patches.get(i) != Some(&extract_patch(&image, &bbox, crop)) {
                return Err(Error::Dataset(format!(
                    "patch {i} is not what frame {:?} of {} cuts at its box: the pair file \
                     was made from other data (or with other crop settings)",
                    frame.name,
                    dataset.root.display()
                )));
            }
            let cut = cut_box(&bbox, crop);
            let leaves_fan = cut_leaves_fan(&fan, &bbox, crop);
            if set.patch_info[i].class.is_some() {
                audit.objects += 1;
                audit.objects_cut_leaves_fan += usize::from(leaves_fan);
                continue;
            }
            let overlaps = frame.objects.iter().any(|o| o.bbox.iou(&cut) >= max_iou);
            let holds = frame
                .objects
                .iter()
                .any(|o| o.bbox.area() > 0.0 && o.bbox.intersection(&cut) >= 0.5 * o.bbox.area());
            audit.patches += 1;
            audit.cut_leaves_fan += usize::from(leaves_fan);
            audit.cut_overlaps_box += usize::from(overlaps);
            audit.cut_holds_half_a_box += usize::from(holds);
            audit.any += usize::from(leaves_fan || overlaps || holds);
        }
    }
    Ok(audit)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{Annotation, Frame};
    use crate::pairs::PatchInfo;

    /// A 100x100 frame, textured (inside the fan) everywhere but a dark 20-pixel band on
    /// the right, with one 10x10 object at (40, 5); `shift` changes the texture.
    fn dataset_with(root: &std::path::Path, shift: u32) -> Dataset {
        let image = image::GrayImage::from_fn(100, 100, |x, y| {
            image::Luma([if x < 80 {
                (100 + (x + 2 * y + shift) % 50) as u8
            } else {
                0
            }])
        });
        image.save(root.join("f.png")).unwrap();
        let frame = Frame {
            name: "f.png".into(),
            image_path: root.join("f.png"),
            annotation_path: root.join("f.xml"),
            width: 100,
            height: 100,
            objects: vec![Annotation {
                class: "A".into(),
                bbox: BBox::new(40.0, 5.0, 10.0, 10.0),
            }],
        };
        Dataset {
            root: root.to_path_buf(),
            frames: vec![frame],
        }
    }

    /// A fresh folder, removed when the test ends.
    fn temp_dir(tag: &str) -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix(&format!("sm-audit-{tag}-"))
            .tempdir()
            .unwrap()
    }

    /// A pair set of these patches, each cut from the test frame as `crop` cuts it.
    fn set_of(root: &std::path::Path, infos: Vec<PatchInfo>, crop: CropMode) -> PairSet {
        let image = image::open(root.join("f.png")).unwrap().to_luma8();
        PairSet {
            patches: infos
                .iter()
                .map(|i| extract_patch(&image, &i.bbox.unwrap(), crop))
                .collect(),
            patch_info: infos,
            pairs: Vec::new(),
            meta: serde_json::Value::Null,
        }
    }

    fn dataset(root: &std::path::Path) -> Dataset {
        dataset_with(root, 0)
    }

    fn background(bbox: BBox) -> PatchInfo {
        PatchInfo {
            source: "f.png".into(),
            class: None,
            bbox: Some(bbox),
            box_index: None,
        }
    }

    #[test]
    fn counts_what_the_square_shows() {
        let tmp = temp_dir("square");
        let tmp = tmp.path();
        let data = dataset(tmp);
        // 1: a 10x10 box far from everything: clean in both modes.
        // 2: a 40x4 box at (20, 60): its 40x40 square spans y 42..82, still clean.
        // 3: a 40x4 box at (36, 30): the square spans y 12..52 and x 36..76 and covers the
        //    object's lower 3 rows (30 of its 100 pixels, IoU 30/1670): clean.
        // 4: a 4x40 box at (70, 50): the square spans x 52..92, past the dark band at 80.
        // 5: a 30x8 box at (30, 16): the square spans y 5..35 and x 30..60, holding the
        //    whole object (IoU 100/900 = 0.11, over the limit, and over half of it).
        let infos: Vec<PatchInfo> = [
            BBox::new(10.0, 70.0, 10.0, 10.0),
            BBox::new(20.0, 60.0, 40.0, 4.0),
            BBox::new(36.0, 30.0, 40.0, 4.0),
            BBox::new(70.0, 50.0, 4.0, 40.0),
            BBox::new(30.0, 16.0, 30.0, 8.0),
        ]
        .into_iter()
        .map(background)
        .chain([PatchInfo {
            source: "f.png".into(),
            class: Some("A".into()),
            bbox: Some(BBox::new(40.0, 5.0, 10.0, 10.0)),
            box_index: Some(0),
        }])
        .collect();
        let set = set_of(tmp, infos.clone(), CropMode::Square);
        let audit = audit_backgrounds(&set, &data, CropMode::Square, 0.1).unwrap();
        assert_eq!(audit.patches, 5);
        assert_eq!(audit.cut_leaves_fan, 1);
        assert_eq!(audit.cut_overlaps_box, 1);
        assert_eq!(audit.cut_holds_half_a_box, 1);
        assert_eq!(audit.any, 2);
        // The object's own 10x10 square lies in the fan.
        assert_eq!((audit.objects, audit.objects_cut_leaves_fan), (1, 0));
        // Stretched crops cut the box itself: all five are clean.
        let stretched = set_of(tmp, infos, CropMode::Stretch);
        let audit = audit_backgrounds(&stretched, &data, CropMode::Stretch, 0.1).unwrap();
        assert_eq!(audit.any, 0);
        // Audited with the wrong crop mode, the patches are not what the frame cuts.
        let e = audit_backgrounds(&stretched, &data, CropMode::Square, 0.1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("is not what frame \"f.png\""), "{e}");
    }

    #[test]
    fn refuses_a_data_set_with_the_same_names_and_other_pixels() {
        let tmp = temp_dir("other");
        let tmp = tmp.path();
        let data = dataset(tmp);
        let set = set_of(
            tmp,
            vec![background(BBox::new(10.0, 70.0, 10.0, 10.0))],
            CropMode::Square,
        );
        let other_dir = temp_dir("other-pixels");
        let other = dataset_with(other_dir.path(), 7);
        let e = audit_backgrounds(&set, &other, CropMode::Square, 0.1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("patch 0 is not what frame"), "{e}");
        assert!(audit_backgrounds(&set, &data, CropMode::Square, 0.1).is_ok());
    }

    #[test]
    fn names_a_frame_the_data_lacks() {
        let tmp = temp_dir("missing");
        let tmp = tmp.path();
        let data = dataset(tmp);
        let mut set = set_of(
            tmp,
            vec![background(BBox::new(1.0, 1.0, 5.0, 5.0))],
            CropMode::Square,
        );
        set.patch_info[0].source = "missing.png".into();
        let e = audit_backgrounds(&set, &data, CropMode::Square, 0.1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("\"missing.png\""), "{e}");
    }
}
