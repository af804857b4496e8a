//! From a labelled data set to the pair files of a split: objects, split sides, background
//! sampling in the fan, then Algorithm 1 on each side.

use image::GrayImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::generate::{algorithm1, NegativePool, PairCounts, PatchSource};
use super::split::{self, ObjectKey, Side, SplitKind};
use super::{PairSet, PatchInfo};
use crate::data::crops::CropSet;
use crate::data::Dataset;
use crate::fan::FanMask;
use crate::geometry::BBox;
use crate::patch::{cut_box, extract_patch, CropMode};
use crate::progress::Reporter;
use crate::{Error, Patch, Result};

/// A background box may overlap no ground-truth box by this much or more (IoU).
pub const DEFAULT_MAX_BACKGROUND_IOU: f32 = 0.1;
/// Draws per background patch before giving up: the fan and the boxes leave room in any
/// sane frame, so running out means the data cannot give background at all.
const MAX_BACKGROUND_ATTEMPTS: usize = 100_000;

/// Everything that decides which pairs are made, as given by the user.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairParams {
    pub split: SplitKind,
    pub counts: PairCounts,
    pub crop: CropMode,
    pub negatives_from: NegativePool,
    /// D's train classes.
    pub train_classes: Vec<String>,
    /// D's test (unseen) classes.
    pub test_classes: Vec<String>,
    /// Classes that are not objects (but still ground truth for background overlap).
    pub ignored_classes: Vec<String>,
    pub val_fraction: f64,
    /// D's train classes held out whole for validation instead of `val_fraction` of each
    /// (empty: the fraction). Left out of the metadata when empty, so that pair files made
    /// before it keep their fingerprint.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub val_classes: Vec<String>,
    pub s_test_fraction: f64,
    pub max_background_iou: f32,
    /// What the fan and overlap tests of a background patch look at. Left out of the
    /// metadata when it is the default, so that older pair files keep their fingerprint.
    #[serde(default, skip_serializing_if = "BackgroundCheck::is_box")]
    pub background_check: BackgroundCheck,
    pub seed: u64,
}

impl PairParams {
    /// Held-out validation classes: split D only, distinct, and leaving two classes on
    /// each side where object-object negatives are drawn within the side; not with
    /// partners drawn from any class, which would put them back into training.
    fn check_val_classes(&mut self) -> Result<()> {
        if self.val_classes.is_empty() {
            return Ok(());
        }
        if self.split != SplitKind::D {
            return Err(Error::Config(
                "validation classes apply to split D only (split S has no validation side)".into(),
            ));
        }
        split::check_held_out(&self.val_classes, &self.train_classes)?;
        if self.negatives_from == NegativePool::Any {
            return Err(Error::Config(
                "validation classes cannot go with object-object partners from any class: \
                 the held-out classes would be paired with training objects and so trained on"
                    .into(),
            ));
        }
        let held = self.val_classes.len();
        let left = self
            .train_classes
            .iter()
            .filter(|c| !self.val_classes.contains(c))
            .count();
        if self.counts.object_negatives > 0 && (held < 2 || left < 2) {
            return Err(Error::Config(format!(
                "{held} validation class(es) leave {left} train class(es): object-object negatives \
                 need two classes on each side, so hold out at least 2 of the {} train classes \
                 and keep at least 2",
                self.train_classes.len()
            )));
        }
        // The fraction is not used; recording it would say otherwise.
        self.val_fraction = 0.0;
        Ok(())
    }
}

/// Which region of a drawn background box must lie in the fan and clear of the boxes.
///
/// With square crops a box of w x h is cut as the max(w, h) square around it, so the
/// patch can show more than the box that was tested: fan edge, zero padding beyond the
/// frame, or part of an object (`pairs info --data` counts how often).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BackgroundCheck {
    /// The drawn w x h box, as PROTOCOL.md words it.
    #[default]
    Box,
    /// The region actually cut (the square, for square crops), so that the patch itself
    /// is inside the fan and overlaps no box by the IoU limit.
    Cut,
}

impl BackgroundCheck {
    fn is_box(&self) -> bool {
        *self == BackgroundCheck::Box
    }
}

impl PairParams {
    /// PROTOCOL.md's defaults for the water-tank data.
    pub fn watertank(split: SplitKind, seed: u64) -> PairParams {
        let owned = |v: &[&str]| v.iter().map(|s| s.to_string()).collect();
        PairParams {
            split,
            counts: PairCounts::default(),
            crop: CropMode::Square,
            negatives_from: NegativePool::Side,
            train_classes: owned(split::WATERTANK_D_TRAIN),
            test_classes: owned(split::WATERTANK_D_TEST),
            ignored_classes: owned(split::DEFAULT_IGNORED),
            val_fraction: split::DEFAULT_VAL_FRACTION,
            val_classes: Vec::new(),
            s_test_fraction: split::DEFAULT_S_TEST_FRACTION,
            max_background_iou: DEFAULT_MAX_BACKGROUND_IOU,
            background_check: BackgroundCheck::Box,
            seed,
        }
    }

    /// Checks ranges once, so generation can trust them. A cut check with stretched
    /// crops (which cut the box itself) is put back to the box check, so that it changes
    /// no fingerprint; with validation classes the unused fraction is recorded as 0.
    pub fn check(mut self) -> Result<PairParams> {
        self.check_val_classes()?;
        if self.crop == CropMode::Stretch {
            self.background_check = BackgroundCheck::Box;
        }
        if self.counts.per_object() == 0 {
            return Err(Error::Config(
                "all pair counts are 0: no pair to make".into(),
            ));
        }
        if !(self.max_background_iou > 0.0 && self.max_background_iou <= 1.0) {
            return Err(Error::Config(format!(
                "maximum background IoU must be in (0, 1], got {}",
                self.max_background_iou
            )));
        }
        if self.split == SplitKind::D
            && (self.train_classes.is_empty() || self.test_classes.is_empty())
        {
            return Err(Error::Config(
                "split D needs at least one train class and one test class".into(),
            ));
        }
        Ok(self)
    }
}

/// The pair sets of a split, named by side (`train`, `val`, `test`).
pub type SideSets = Vec<(String, PairSet)>;

/// An object: a box of a frame.
#[derive(Debug, Clone)]
struct Object {
    frame: usize,
    box_index: usize,
    class: String,
    bbox: BBox,
}

/// A decoded frame with its fan.
struct LoadedFrame {
    image: GrayImage,
    fan: FanMask,
}

/// Random stream for each purpose, so that adding a side never changes another side.
fn stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}
const SPLIT_STREAM: u64 = 1;
const SIDE_STREAM_BASE: u64 = 16;

fn split_sides(keys: &[ObjectKey], frame_count: usize, params: &PairParams) -> Result<Vec<Side>> {
    let mut rng = stream(params.seed, SPLIT_STREAM);
    match params.split {
        SplitKind::D => split::split_d(
            keys,
            frame_count,
            &params.train_classes,
            &params.test_classes,
            if params.val_classes.is_empty() {
                split::Validation::Fraction(params.val_fraction)
            } else {
                split::Validation::Classes(&params.val_classes)
            },
            &mut rng,
        ),
        SplitKind::S => split::split_s(keys, frame_count, params.s_test_fraction, &mut rng),
    }
}

fn side_meta(params: &PairParams, side: &Side, dataset: &str) -> serde_json::Value {
    serde_json::json!({
        "source": "sonarmatch pairs",
        "dataset": dataset,
        "split": params.split,
        "side": side.name,
        "seed": params.seed,
        "params": params,
        "sonarmatch_version": env!("CARGO_PKG_VERSION"),
    })
}

/// Algorithm 1 on side number `index` of a split, with its own random stream, partners of
/// object-object negatives from the side or from `all` objects, and the side's metadata.
fn pairs_of_side<S: PatchSource<ChaCha8Rng>>(
    params: &PairParams,
    side: &Side,
    index: usize,
    all: &[usize],
    source: &mut S,
    dataset: &str,
    on_object: impl FnMut(),
) -> Result<PairSet> {
    let pool = match params.negatives_from {
        NegativePool::Side => &side.objects[..],
        NegativePool::Any => all,
    };
    let mut rng = stream(params.seed, SIDE_STREAM_BASE + index as u64);
    let mut set = algorithm1(
        side.name,
        &side.objects,
        pool,
        &params.counts,
        source,
        &mut rng,
        on_object,
    )?;
    set.meta = side_meta(params, side, dataset);
    Ok(set)
}

struct FrameSource<'a> {
    dataset: &'a Dataset,
    objects: &'a [Object],
    frames: &'a [Option<LoadedFrame>],
    crop: CropMode,
    background_frames: &'a [usize],
    /// Widths and heights of the side's object boxes, drawn from for background boxes.
    sizes: Vec<(f32, f32)>,
    max_iou: f32,
    check: BackgroundCheck,
    /// The side's name, for errors.
    side: &'static str,
}

impl FrameSource<'_> {
    fn loaded(&self, frame: usize) -> Result<&LoadedFrame> {
        self.frames[frame].as_ref().ok_or_else(|| {
            Error::Dataset(format!(
                "internal: frame {} was not loaded",
                self.dataset.frames[frame].name
            ))
        })
    }
}

impl PatchSource<ChaCha8Rng> for FrameSource<'_> {
    fn class(&self, i: usize) -> &str {
        &self.objects[i].class
    }

    fn object_patch(&mut self, i: usize) -> Result<(Patch, PatchInfo)> {
        let o = &self.objects[i];
        let patch = extract_patch(&self.loaded(o.frame)?.image, &o.bbox, self.crop);
        Ok((
            patch,
            PatchInfo {
                source: self.dataset.frames[o.frame].name.clone(),
                class: Some(o.class.clone()),
                bbox: Some(o.bbox),
                box_index: Some(o.box_index as u32),
            },
        ))
    }

    fn background_patch(&mut self, rng: &mut ChaCha8Rng) -> Result<(Patch, PatchInfo)> {
        if self.background_frames.is_empty() || self.sizes.is_empty() {
            return Err(Error::Dataset(format!(
                "no frame can give the {} side a background patch: every frame holds an \
                 object of another side's classes (test or validation classes keep their \
                 frames' background to themselves); choose classes that leave it frames of \
                 its own",
                self.side
            )));
        }
        for _ in 0..MAX_BACKGROUND_ATTEMPTS {
            let f = self.background_frames[rng.random_range(0..self.background_frames.len())];
            let (w, h) = self.sizes[rng.random_range(0..self.sizes.len())];
            let frame = &self.dataset.frames[f];
            let (fw, fh) = (frame.width as f32, frame.height as f32);
            // What is tested must fit the frame: the box, or with the cut check the square
            // around it.
            let (tw, th) = match (self.check, self.crop) {
                (BackgroundCheck::Cut, CropMode::Square) => (w.max(h), w.max(h)),
                _ => (w, h),
            };
            if tw > fw || th > fh {
                continue;
            }
            let x = rng.random_range(0.0..=(fw - w)).floor();
            let y = rng.random_range(0.0..=(fh - h)).floor();
            let bbox = BBox::new(x, y, w, h);
            let tested = match self.check {
                BackgroundCheck::Box => bbox,
                BackgroundCheck::Cut => cut_box(&bbox, self.crop),
            };
            let loaded = self.loaded(f)?;
            if !tested
                .corners()
                .iter()
                .all(|&(cx, cy)| loaded.fan.contains(cx, cy))
            {
                continue;
            }
            if frame
                .objects
                .iter()
                .any(|a| a.bbox.iou(&tested) >= self.max_iou)
            {
                continue;
            }
            let patch = extract_patch(&loaded.image, &bbox, self.crop);
            return Ok((
                patch,
                PatchInfo {
                    source: frame.name.clone(),
                    class: None,
                    bbox: Some(bbox),
                    box_index: None,
                },
            ));
        }
        let tested = match self.check {
            BackgroundCheck::Box => "box",
            BackgroundCheck::Cut => "cut region (the square around the box, with square crops)",
        };
        Err(Error::Dataset(format!(
            "found no background {tested} for the {} side inside the fan with IoU < {} after \
             {MAX_BACKGROUND_ATTEMPTS} tries; are the frames' fans empty, or the object boxes \
             (and so the background sizes) too large for the frames?",
            self.side, self.max_iou
        )))
    }
}

/// Makes the pair sets of a split from a frame data set: `[("train", ..), ("val", ..),
/// ("test", ..)]` for D, `[("test", ..)]` for S. Also returns warnings (classes left out).
pub fn make_from_frames(
    dataset: &Dataset,
    params: &PairParams,
    reporter: &dyn Reporter,
) -> Result<(SideSets, Vec<String>)> {
    let objects: Vec<Object> = dataset
        .frames
        .iter()
        .enumerate()
        .flat_map(|(f, frame)| {
            frame.objects.iter().enumerate().map(move |(b, a)| Object {
                frame: f,
                box_index: b,
                class: a.class.clone(),
                bbox: a.bbox,
            })
        })
        .filter(|o| !params.ignored_classes.contains(&o.class))
        .collect();
    if objects.is_empty() {
        return Err(Error::Dataset(format!(
            "{}: no object boxes (ignoring classes {:?})",
            dataset.root.display(),
            params.ignored_classes
        )));
    }
    let keys: Vec<ObjectKey> = objects
        .iter()
        .map(|o| ObjectKey {
            class: o.class.clone(),
            frame: o.frame,
        })
        .collect();
    let mut sides = split_sides(&keys, dataset.frames.len(), params)?;
    let mut warnings = Vec::new();
    if params.split == SplitKind::S {
        // S draws frames at random, so a rare class may land on the test side once; unlike
        // a class list the user chose for D, that is no mistake to stop for.
        for side in &mut sides {
            warnings.extend(drop_single_object_classes(side, &keys));
        }
    }
    if params.split == SplitKind::D {
        let used: usize = sides.iter().map(|s| s.objects.len()).sum();
        if used < objects.len() {
            let mut left: Vec<&str> = objects
                .iter()
                .map(|o| o.class.as_str())
                .filter(|c| {
                    !params.train_classes.iter().any(|t| t == c)
                        && !params.test_classes.iter().any(|t| t == c)
                })
                .collect();
            left.sort_unstable();
            left.dedup();
            warnings.push(format!(
                "{} objects of classes in neither split list left out: {}",
                objects.len() - used,
                left.join(", ")
            ));
        }
    }

    // Decode only the frames some side needs.
    let mut needed = vec![false; dataset.frames.len()];
    for side in &sides {
        for &o in &side.objects {
            needed[objects[o].frame] = true;
        }
        for &f in &side.background_frames {
            needed[f] = true;
        }
    }
    let frames = load_frames(dataset, &needed, reporter)?;

    let dataset_name = dataset
        .root
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let all_objects: Vec<usize> = (0..objects.len()).collect();
    let total: usize = sides.iter().map(|s| s.objects.len()).sum();
    let bar = reporter.progress("pairs", total as u64);
    let mut out = Vec::with_capacity(sides.len());
    for (i, side) in sides.iter().enumerate() {
        let mut source = FrameSource {
            dataset,
            objects: &objects,
            frames: &frames,
            crop: params.crop,
            background_frames: &side.background_frames,
            sizes: side
                .objects
                .iter()
                .map(|&o| (objects[o].bbox.w, objects[o].bbox.h))
                .collect(),
            max_iou: params.max_background_iou,
            check: params.background_check,
            side: side.name,
        };
        let set = pairs_of_side(
            params,
            side,
            i,
            &all_objects,
            &mut source,
            &dataset_name,
            || bar.inc(1),
        )?;
        out.push((side.name.to_string(), set));
    }
    drop(bar);
    Ok((out, warnings))
}

/// Removes from `side` the objects whose class has no other object there (no matching
/// pair is possible), returning a warning for each class removed.
fn drop_single_object_classes(side: &mut Side, keys: &[ObjectKey]) -> Vec<String> {
    let mut count = std::collections::BTreeMap::<&str, usize>::new();
    for &o in &side.objects {
        *count.entry(keys[o].class.as_str()).or_default() += 1;
    }
    let lonely: Vec<&str> = count
        .iter()
        .filter(|(_, &n)| n < 2)
        .map(|(&c, _)| c)
        .collect();
    side.objects
        .retain(|&o| !lonely.contains(&keys[o].class.as_str()));
    lonely
        .iter()
        .map(|c| {
            format!(
                "class {c:?} has a single object on the {} side: left out (no matching pair possible)",
                side.name
            )
        })
        .collect()
}

fn load_frames(
    dataset: &Dataset,
    needed: &[bool],
    reporter: &dyn Reporter,
) -> Result<Vec<Option<LoadedFrame>>> {
    use rayon::prelude::*;
    let bar = reporter.progress("frames", needed.iter().filter(|&&n| n).count() as u64);
    let frames = dataset
        .frames
        .par_iter()
        .zip(needed.par_iter())
        .map(|(frame, &need)| {
            if !need {
                return Ok(None);
            }
            let image = frame.load_image()?;
            let fan = FanMask::from_frame(&image);
            bar.inc(1);
            Ok(Some(LoadedFrame { image, fan }))
        })
        .collect::<Result<Vec<_>>>();
    drop(bar);
    frames
}

struct CropSource<'a> {
    crops: &'a CropSet,
    backgrounds: &'a [usize],
}

impl PatchSource<ChaCha8Rng> for CropSource<'_> {
    fn class(&self, i: usize) -> &str {
        self.crops.objects[i].info.class.as_deref().unwrap_or("")
    }
    fn object_patch(&mut self, i: usize) -> Result<(Patch, PatchInfo)> {
        let c = &self.crops.objects[i];
        Ok((c.patch.clone(), c.info.clone()))
    }
    fn background_patch(&mut self, rng: &mut ChaCha8Rng) -> Result<(Patch, PatchInfo)> {
        if self.backgrounds.is_empty() {
            return Err(Error::Dataset(
                "the crop set has no background/ folder crops for this side; add some or \
                 set the background pair count to 0"
                    .into(),
            ));
        }
        let c =
            &self.crops.backgrounds[self.backgrounds[rng.random_range(0..self.backgrounds.len())]];
        Ok((c.patch.clone(), c.info.clone()))
    }
}

/// Makes the pair sets of a split from a crop set. Each crop counts as its own frame for
/// split S; background crops are shared out between the sides by the same seeded draw.
pub fn make_from_crops(crops: &CropSet, params: &PairParams) -> Result<SideSets> {
    if crops.objects.is_empty() {
        return Err(Error::Dataset("the crop set holds no object crop".into()));
    }
    // A crop set's background crops have no frames to keep apart: held-out classes would
    // share training's, unlike the test side, which gets a share of its own.
    if !params.val_classes.is_empty() {
        return Err(Error::Config(
            "validation classes need box-labelled frames (a crop set's background crops \
             cannot be kept apart from training's)"
                .into(),
        ));
    }
    let keys: Vec<ObjectKey> = crops
        .objects
        .iter()
        .enumerate()
        .map(|(i, c)| ObjectKey {
            class: c.info.class.clone().unwrap_or_default(),
            frame: i,
        })
        .collect();
    let sides = split_sides(&keys, crops.objects.len(), params)?;
    // Background crops: test sides get a share equal to their share of objects.
    let mut rng = stream(params.seed, SPLIT_STREAM + 1);
    let n_objects: usize = sides.iter().map(|s| s.objects.len()).sum::<usize>().max(1);
    let test_share = sides
        .iter()
        .filter(|s| s.name == "test")
        .map(|s| s.objects.len())
        .sum::<usize>() as f64
        / n_objects as f64;
    let mut test_bg = Vec::new();
    let mut train_bg = Vec::new();
    for i in 0..crops.backgrounds.len() {
        if rng.random_bool(test_share.clamp(0.0, 1.0)) {
            test_bg.push(i);
        } else {
            train_bg.push(i);
        }
    }
    let all: Vec<usize> = (0..crops.objects.len()).collect();
    let mut out = Vec::new();
    for (i, side) in sides.iter().enumerate() {
        let backgrounds = if side.name == "test" && params.split == SplitKind::D {
            &test_bg
        } else if params.split == SplitKind::S {
            // S uses only its test side; every background crop may serve it.
            &all_backgrounds(crops)
        } else {
            &train_bg
        };
        let mut source = CropSource { crops, backgrounds };
        let set = pairs_of_side(params, side, i, &all, &mut source, "crops", || {})?;
        out.push((side.name.to_string(), set));
    }
    Ok(out)
}

fn all_backgrounds(crops: &CropSet) -> Vec<usize> {
    (0..crops.backgrounds.len()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn held(classes: &[&str]) -> PairParams {
        let mut p = PairParams::watertank(SplitKind::D, 1);
        p.val_classes = classes.iter().map(|c| c.to_string()).collect();
        p
    }

    #[test]
    fn validation_classes_are_checked_once() {
        let p = held(&["Hook", "Propeller"]).check().unwrap();
        // The fraction is not used with held-out classes, and the record says so.
        assert_eq!(p.val_fraction, 0.0);
        let err = |p: PairParams| p.check().unwrap_err().to_string();
        assert!(err(held(&["Hook", "Hook"])).contains("\"Hook\" is given twice"));
        assert!(err(held(&["Hook", "Valve"])).contains("\"Valve\" is not a train class"));
        // One class cannot make object-object negatives on its own side...
        assert!(err(held(&["Hook"])).contains("1 validation class(es) leave 6"));
        // ...but can without them.
        let mut p = held(&["Hook"]);
        p.counts.object_negatives = 0;
        assert!(p.check().is_ok());
        let mut p = held(&["Hook", "Propeller"]);
        p.negatives_from = NegativePool::Any;
        assert!(err(p).contains("trained on"));
        let mut p = held(&["Hook", "Propeller"]);
        p.split = SplitKind::S;
        assert!(err(p).contains("split D only"));
    }

    #[test]
    fn a_cut_check_on_stretched_crops_is_the_box_check() {
        let mut p = PairParams::watertank(SplitKind::D, 1);
        p.crop = CropMode::Stretch;
        p.background_check = BackgroundCheck::Cut;
        assert_eq!(p.check().unwrap().background_check, BackgroundCheck::Box);
        let mut p = PairParams::watertank(SplitKind::D, 1);
        p.background_check = BackgroundCheck::Cut;
        assert_eq!(p.check().unwrap().background_check, BackgroundCheck::Cut);
    }
}
