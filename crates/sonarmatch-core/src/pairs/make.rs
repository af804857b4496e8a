//! From a labelled data set to the pair files of a split: objects, split sides, background
//! sampling in the fan, then Algorithm 1 on each side.

use image::GrayImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::audit::cut_leaves_fan;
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
/// Places drawn for one object's size and edge before another object is drawn, so that an
/// object whose edge no place matches cannot use up every attempt.
const EDGE_MATCH_DRAWS: usize = 1_000;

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
    /// Where a background box is placed in its frame. Left out of the metadata when it is
    /// the default, so that older pair files keep their fingerprint.
    #[serde(default, skip_serializing_if = "BackgroundPlace::is_anywhere")]
    pub background_place: BackgroundPlace,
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

/// Where a background box may lie in its frame.
///
/// Objects in the water-tank frames often lie near the fan's edge, so their square cuts
/// show the edge (or the zero padding beyond the frame) three times as often as uniformly
/// placed backgrounds do (ablations.md, section 5): a cue for "object" that the test
/// side's backgrounds do not share. Matching the edge removes it from training.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BackgroundPlace {
    /// Uniformly at random in the frame, with the size of a random object of the side
    /// (PROTOCOL.md).
    #[default]
    Anywhere,
    /// As `Anywhere`, but the patch cut shows the fan's edge exactly when the cut of the
    /// object whose size it took does (placed again until it does; after 1,000 places
    /// another object is drawn), so that backgrounds show the edge as often as the side's
    /// objects. Square crops with the box check only: stretched crops and the cut check
    /// keep every background's cut inside the fan.
    EdgeMatched,
}

impl BackgroundPlace {
    fn is_anywhere(&self) -> bool {
        *self == BackgroundPlace::Anywhere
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
            background_place: BackgroundPlace::Anywhere,
            seed,
        }
    }

    /// Checks ranges once, so generation can trust them. A cut check with stretched
    /// crops (which cut the box itself) is put back to the box check, so that it changes
    /// no fingerprint; with validation classes the unused fraction is recorded as 0.
    pub fn check(mut self) -> Result<PairParams> {
        self.check_val_classes()?;
        if self.background_place == BackgroundPlace::EdgeMatched
            && (self.crop == CropMode::Stretch || self.background_check == BackgroundCheck::Cut)
        {
            return Err(Error::Config(
                "edge-matched backgrounds need square crops and the box check: stretched \
                 crops and the cut check keep every background's cut inside the fan, so an \
                 object's cut that leaves it could not be matched"
                    .into(),
            ));
        }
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
    /// The side's object boxes, drawn from for the size of background boxes.
    boxes: Vec<BBox>,
    /// For each of `boxes`, whether the object's cut leaves its frame's fan (read with
    /// [`BackgroundPlace::EdgeMatched`] only).
    edges: Vec<bool>,
    max_iou: f32,
    check: BackgroundCheck,
    place: BackgroundPlace,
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
        if self.background_frames.is_empty() || self.boxes.is_empty() {
            return Err(Error::Dataset(format!(
                "no frame can give the {} side a background patch: every frame holds an \
                 object of another side's classes (test or validation classes keep their \
                 frames' background to themselves); choose classes that leave it frames of \
                 its own",
                self.side
            )));
        }
        // Edge matching keeps its object for a run of draws: drawing the object again with
        // every place would favour the objects whose edge is easy to match (those whose cut
        // stays in the fan), and so miss the objects' share again.
        let mut kept = None;
        for attempt in 0..MAX_BACKGROUND_ATTEMPTS {
            let f = self.background_frames[rng.random_range(0..self.background_frames.len())];
            let drawn = match kept {
                Some(j) if attempt % EDGE_MATCH_DRAWS != 0 => j,
                _ => rng.random_range(0..self.boxes.len()),
            };
            if self.place == BackgroundPlace::EdgeMatched {
                kept = Some(drawn);
            }
            let (w, h) = (self.boxes[drawn].w, self.boxes[drawn].h);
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
            if self.place == BackgroundPlace::EdgeMatched
                && cut_leaves_fan(&loaded.fan, &bbox, self.crop) != self.edges[drawn]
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
            boxes: side.objects.iter().map(|&o| objects[o].bbox).collect(),
            edges: side
                .objects
                .iter()
                .map(|&o| {
                    let frame = frames[objects[o].frame].as_ref();
                    frame.is_some_and(|f| cut_leaves_fan(&f.fan, &objects[o].bbox, params.crop))
                })
                .collect(),
            max_iou: params.max_background_iou,
            check: params.background_check,
            place: params.background_place,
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
    // Nor a fan: they are cut already.
    if params.background_place != BackgroundPlace::Anywhere {
        return Err(Error::Config(
            "edge-matched background placement needs box-labelled frames (a crop set's \
             background crops are cut already)"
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

    /// Eight textured 100x100 frames, dark (outside the fan) from x = 80 on, frame `i`
    /// holding one 4x20 object of class A, B, C or D; the objects of `at_edge` lie at
    /// x = 72, where their 20x20 square cut reaches past the fan, the others at x = 40,
    /// where it does not.
    fn eight_frames(root: &std::path::Path, at_edge: &[&str]) -> Dataset {
        use crate::data::{Annotation, Frame};
        let frames = (0..8u32)
            .map(|i| {
                let image = image::GrayImage::from_fn(100, 100, |x, y| {
                    image::Luma([if x < 80 {
                        (60 + (x * 3 + y * 7 + i) % 120) as u8
                    } else {
                        0
                    }])
                });
                let name = format!("f{i}.png");
                image.save(root.join(&name)).unwrap();
                let class = ["A", "B", "C", "D"][i as usize % 4];
                let x = if at_edge.contains(&class) { 72.0 } else { 40.0 };
                Frame {
                    name: name.clone(),
                    image_path: root.join(&name),
                    annotation_path: root.join(format!("f{i}.xml")),
                    width: 100,
                    height: 100,
                    objects: vec![Annotation {
                        class: class.into(),
                        bbox: BBox::new(x, 10.0 + 8.0 * i as f32, 4.0, 20.0),
                    }],
                }
            })
            .collect();
        Dataset {
            root: root.to_path_buf(),
            frames,
        }
    }

    /// The train side's background audit, with the objects of `at_edge` at the fan's
    /// edge, `per_object` background pairs an object, placed as `place`.
    fn train_audit(
        place: BackgroundPlace,
        at_edge: &[&str],
        per_object: usize,
    ) -> super::super::audit::BackgroundAudit {
        let tmp = tempfile::tempdir().unwrap();
        let data = eight_frames(tmp.path(), at_edge);
        let mut p = PairParams::watertank(SplitKind::D, 3);
        p.train_classes = vec!["A".into(), "B".into()];
        p.test_classes = vec!["C".into(), "D".into()];
        p.ignored_classes = Vec::new();
        p.val_fraction = 0.0;
        p.counts.background_negatives = per_object;
        p.background_place = place;
        let (sets, _) =
            make_from_frames(&data, &p.check().unwrap(), &crate::progress::Silent).unwrap();
        let train = &sets.iter().find(|(n, _)| n == "train").unwrap().1;
        super::super::audit::audit_backgrounds(train, &data, CropMode::Square, 0.1).unwrap()
    }

    #[test]
    fn edge_matched_backgrounds_show_the_edge_as_the_objects_do() {
        // 4 train objects x 5 object-background pairs each.
        for (at_edge, leaving) in [(&["A", "B"][..], 20), (&[][..], 0)] {
            let a = train_audit(BackgroundPlace::EdgeMatched, at_edge, 5);
            assert_eq!((a.patches, a.objects), (20, 4));
            assert_eq!(a.objects_cut_leaves_fan, 4 * leaving / 20);
            assert_eq!(a.cut_leaves_fan, leaving, "{a:?}");
        }
        // Half the objects at the edge: about half of 200 backgrounds show it (binomial,
        // sd 7). Were the object drawn again with every place, the few places where a cut
        // leaves the fan (16 of 77, below) would let only about 1 in 5 do so.
        let a = train_audit(BackgroundPlace::EdgeMatched, &["A"], 50);
        assert_eq!((a.patches, a.objects_cut_leaves_fan), (200, 2));
        assert!((70..=130).contains(&a.cut_leaves_fan), "{a:?}");
        // Anywhere, a 4x20 box inside the fan has its square leave the fan or the frame
        // for x in 69..=76 or x < 8, 16 of the 77 places: about one in five, so neither
        // all twenty nor none.
        for at_edge in [&["A", "B"][..], &[][..]] {
            let a = train_audit(BackgroundPlace::Anywhere, at_edge, 5);
            assert_eq!(a.patches, 20);
            assert!((1..20).contains(&a.cut_leaves_fan), "{a:?}");
        }
    }

    #[test]
    fn edge_matching_needs_square_crops_and_the_box_check() {
        let mut p = PairParams::watertank(SplitKind::D, 1);
        p.background_place = BackgroundPlace::EdgeMatched;
        assert!(p.clone().check().is_ok());
        let mut stretch = p.clone();
        stretch.crop = CropMode::Stretch;
        let mut cut = p;
        cut.background_check = BackgroundCheck::Cut;
        for p in [stretch, cut] {
            assert!(p
                .check()
                .unwrap_err()
                .to_string()
                .contains("need square crops"));
        }
    }

    #[test]
    fn crop_sets_refuse_edge_matched_backgrounds() {
        let mut p = PairParams::watertank(SplitKind::D, 1);
        p.background_place = BackgroundPlace::EdgeMatched;
        let crop = crate::data::crops::Crop {
            patch: Patch::zeros(),
            info: PatchInfo {
                source: "a.png".into(),
                class: Some("A".into()),
                bbox: None,
                box_index: None,
            },
        };
        let crops = CropSet {
            objects: vec![crop],
            backgrounds: vec![],
        };
        let err = make_from_crops(&crops, &p.check().unwrap()).unwrap_err();
        assert!(err.to_string().contains("edge-matched"), "{err}");
    }
}
