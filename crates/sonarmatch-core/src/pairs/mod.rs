//! Patch pairs: the paper's Algorithm 1 ([`generate`]), the splits D and S ([`split`]),
//! and the pair-set file ([`format`]).

pub mod audit;
pub mod format;
pub mod generate;
pub mod make;
#[cfg(feature = "plot")]
pub mod sheet;
pub mod split;

use serde::{Deserialize, Serialize};

use crate::geometry::BBox;
use crate::{Error, Patch, Result};

/// What kind of pair this is (the paper's Table 1 columns).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum PairKind {
    /// Two objects of the same class: a match.
    #[serde(rename = "obj-obj+")]
    ObjObjPos,
    /// Two objects of different classes: not a match.
    #[serde(rename = "obj-obj-")]
    ObjObjNeg,
    /// An object and background: not a match.
    #[serde(rename = "obj-bg-")]
    ObjBgNeg,
    /// Imported pairs whose kind was not given.
    #[serde(rename = "unknown")]
    Unknown,
}

impl PairKind {
    pub const ALL: [PairKind; 4] = [
        PairKind::ObjObjPos,
        PairKind::ObjObjNeg,
        PairKind::ObjBgNeg,
        PairKind::Unknown,
    ];

    pub fn as_str(&self) -> &'static str {
        match self {
            PairKind::ObjObjPos => "obj-obj+",
            PairKind::ObjObjNeg => "obj-obj-",
            PairKind::ObjBgNeg => "obj-bg-",
            PairKind::Unknown => "unknown",
        }
    }

    /// The code stored in pair-set files.
    pub fn code(&self) -> u8 {
        match self {
            PairKind::ObjObjPos => 0,
            PairKind::ObjObjNeg => 1,
            PairKind::ObjBgNeg => 2,
            PairKind::Unknown => 3,
        }
    }

    pub fn from_code(code: u8) -> Option<PairKind> {
        PairKind::ALL.get(code as usize).copied()
    }

    /// The label a pair of this kind must have: a match for `obj-obj+`, not a match for
    /// the negative kinds; `None` for `unknown`, which says nothing.
    pub fn label(&self) -> Option<bool> {
        match self {
            PairKind::ObjObjPos => Some(true),
            PairKind::ObjObjNeg | PairKind::ObjBgNeg => Some(false),
            PairKind::Unknown => None,
        }
    }

    /// The first of `pairs` (label, kind) whose label contradicts its kind, as a message
    /// naming its index and both.
    pub fn contradiction(pairs: impl IntoIterator<Item = (bool, PairKind)>) -> Option<String> {
        pairs
            .into_iter()
            .enumerate()
            .find(|(_, (label, kind))| kind.label().is_some_and(|l| l != *label))
            .map(|(i, (label, kind))| {
                format!(
                    "pair {i} is of kind {kind} but labelled {}",
                    if label { "a match" } else { "not a match" }
                )
            })
    }
}

impl std::fmt::Display for PairKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for PairKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        PairKind::ALL
            .iter()
            .find(|k| k.as_str() == s)
            .copied()
            .ok_or_else(|| {
                Error::Config(format!(
                    "unknown pair kind {s:?} (expected obj-obj+, obj-obj-, obj-bg- or unknown)"
                ))
            })
    }
}

/// Where a patch came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PatchInfo {
    /// Frame (or image) file name, relative to the data set.
    pub source: String,
    /// Object class; `None` for a background patch.
    pub class: Option<String>,
    /// The box in the frame, when cut from a frame.
    pub bbox: Option<BBox>,
    /// Index of the box among its frame's annotations (objects only).
    pub box_index: Option<u32>,
}

#[cfg(test)]
impl PatchInfo {
    /// A patch of `class` (`None`: background) cut from frame `f.png`: the provenance the
    /// unit tests' small sets need.
    pub(crate) fn of_class(class: Option<&str>) -> PatchInfo {
        PatchInfo {
            source: "f.png".into(),
            class: class.map(String::from),
            bbox: None,
            box_index: None,
        }
    }
}

/// One pair: two patch indices into [`PairSet::patches`], its label and kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pair {
    pub a: u32,
    pub b: u32,
    /// True for a match.
    pub label: bool,
    pub kind: PairKind,
}

/// A set of labelled patch pairs. Patches are stored once and shared by the pairs that use
/// them (an object takes part in about 20 pairs), which keeps files and memory small.
#[derive(Debug, Clone, PartialEq)]
pub struct PairSet {
    pub patches: Vec<Patch>,
    pub patch_info: Vec<PatchInfo>,
    pub pairs: Vec<Pair>,
    /// How the set was made: configuration, seed, split and side (free-form JSON).
    pub meta: serde_json::Value,
}

impl PairSet {
    /// Checks that every pair points at a patch and every patch has its provenance.
    pub fn validate(&self) -> Result<()> {
        if self.patches.len() != self.patch_info.len() {
            return Err(Error::Dataset(format!(
                "pair set has {} patches but {} provenance entries",
                self.patches.len(),
                self.patch_info.len()
            )));
        }
        let n = self.patches.len() as u32;
        if let Some((i, p)) = self
            .pairs
            .iter()
            .enumerate()
            .find(|(_, p)| p.a >= n || p.b >= n)
        {
            return Err(Error::Dataset(format!(
                "pair {i} refers to patch {} but the set has {n} patches",
                p.a.max(p.b)
            )));
        }
        if let Some(why) = PairKind::contradiction(self.pairs.iter().map(|p| (p.label, p.kind))) {
            return Err(Error::Dataset(why));
        }
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The two patches of pair `i`.
    pub fn patches_of(&self, i: usize) -> (&Patch, &Patch) {
        let p = &self.pairs[i];
        (&self.patches[p.a as usize], &self.patches[p.b as usize])
    }

    pub fn positives(&self) -> usize {
        self.pairs.iter().filter(|p| p.label).count()
    }

    /// Pairs per kind, in [`PairKind::ALL`] order, kinds with no pair left out.
    pub fn kind_counts(&self) -> Vec<(PairKind, usize)> {
        PairKind::ALL
            .iter()
            .map(|&k| (k, self.pairs.iter().filter(|p| p.kind == k).count()))
            .filter(|&(_, n)| n > 0)
            .collect()
    }

    /// The pairs at `indices` (in that order), keeping only the patches they use.
    pub fn subset(&self, indices: &[usize]) -> Result<PairSet> {
        let mut remap: Vec<Option<u32>> = vec![None; self.patches.len()];
        let mut patches = Vec::new();
        let mut patch_info = Vec::new();
        let mut pairs = Vec::with_capacity(indices.len());
        for &i in indices {
            let pair = self.pairs.get(i).ok_or_else(|| {
                Error::Config(format!(
                    "pair {i} asked for, but the set has {}",
                    self.len()
                ))
            })?;
            let mut keep = |p: u32| -> u32 {
                *remap[p as usize].get_or_insert_with(|| {
                    patches.push(self.patches[p as usize].clone());
                    patch_info.push(self.patch_info[p as usize].clone());
                    (patches.len() - 1) as u32
                })
            };
            let (a, b) = (keep(pair.a), keep(pair.b));
            pairs.push(Pair { a, b, ..*pair });
        }
        Ok(PairSet {
            patches,
            patch_info,
            pairs,
            meta: self.meta.clone(),
        })
    }

    /// A seeded random sample of `max` pairs, stratified so that every kind keeps its
    /// share (the whole set, in order, when it is no larger; one pair of every kind even
    /// when `max` is smaller than the number of kinds).
    pub fn sample(&self, max: usize, seed: u64) -> Result<PairSet> {
        use rand::seq::SliceRandom;
        use rand::SeedableRng;
        if self.len() <= max {
            return Ok(self.clone());
        }
        let counts = self.kind_counts();
        let takes = stratified_takes(&counts, max);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut chosen = Vec::with_capacity(max);
        for ((kind, _), take) in counts.into_iter().zip(takes) {
            let mut members: Vec<usize> = (0..self.len())
                .filter(|&i| self.pairs[i].kind == kind)
                .collect();
            members.shuffle(&mut rng);
            chosen.extend(members.into_iter().take(take));
        }
        chosen.sort_unstable();
        self.subset(&chosen)
    }

    /// Distinct objects per class (background patches not counted), sorted by class.
    pub fn class_counts(&self) -> Vec<(String, usize)> {
        let mut counts = std::collections::BTreeMap::<String, usize>::new();
        for info in &self.patch_info {
            if let Some(c) = &info.class {
                *counts.entry(c.clone()).or_default() += 1;
            }
        }
        counts.into_iter().collect()
    }
}

/// How many pairs of each kind (of `counts`, which total more than `max`) a stratified
/// sample of `max` takes: each kind's share of `max` rounded down, but at least one, and
/// the pairs still left to the kinds with the largest remainders (the first on a tie), so
/// that the takes add up to `max` (rounding each share alone gave 151 for 150 in Algorithm
/// 1's shares); more than `max` only when `max` is below the number of kinds.
fn stratified_takes(counts: &[(PairKind, usize)], max: usize) -> Vec<usize> {
    let total: usize = counts.iter().map(|&(_, n)| n).sum();
    // Shares as exact fractions n * max / total: whole parts and remainders in integers.
    let whole: Vec<usize> = counts.iter().map(|&(_, n)| n * max / total).collect();
    let mut takes: Vec<usize> = whole.iter().map(|&w| w.max(1)).collect();
    let mut order: Vec<usize> = (0..counts.len()).collect();
    order.sort_by_key(|&k| std::cmp::Reverse(counts[k].1 * max % total));
    let left = max.saturating_sub(takes.iter().sum());
    // A kind raised from nothing to one has had its fraction.
    for k in order.into_iter().filter(|&k| whole[k] > 0).take(left) {
        takes[k] += 1;
    }
    takes
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PATCH_PIXELS;

    #[test]
    fn stratified_takes_add_up_to_the_cap() {
        use PairKind::*;
        // Algorithm 1's shares, a half and two quarters: 150 is 75, 37.5, 37.5; the half
        // pair left goes to the first of the tied kinds.
        let counts = [(ObjObjPos, 1000), (ObjObjNeg, 500), (ObjBgNeg, 500)];
        assert_eq!(stratified_takes(&counts, 150), [75, 38, 37]);
        // A multiple of four divides exactly, as before.
        assert_eq!(stratified_takes(&counts, 2500), [1250, 625, 625]);
        // 9 of 7 + 2 + 1: shares 6.3, 1.8, 0.9 give 6 + 1 + 1 (raised from 0), and the
        // pair left to the largest remainder of the other two, 0.8.
        let odd = [(ObjObjPos, 7), (ObjObjNeg, 2), (ObjBgNeg, 1)];
        assert_eq!(stratified_takes(&odd, 9), [6, 2, 1]);
        // 5: shares 3.5, 1, 0.5 give 3 + 1 + 1, already 5.
        assert_eq!(stratified_takes(&odd, 5), [3, 1, 1]);
        // Fewer than the kinds: one of each all the same.
        assert_eq!(stratified_takes(&odd, 1), [1, 1, 1]);
    }

    fn set() -> PairSet {
        let patches: Vec<Patch> = (0..4u8)
            .map(|v| Patch::from_pixels(vec![v; PATCH_PIXELS]).unwrap())
            .collect();
        let info = PatchInfo {
            source: "f".into(),
            class: Some("A".into()),
            bbox: None,
            box_index: None,
        };
        let pair = |a, b, label, kind| Pair { a, b, label, kind };
        PairSet {
            patches,
            patch_info: vec![info; 4],
            pairs: vec![
                pair(0, 1, true, PairKind::ObjObjPos),
                pair(0, 2, false, PairKind::ObjObjNeg),
                pair(3, 1, true, PairKind::ObjObjPos),
                pair(3, 2, false, PairKind::ObjBgNeg),
            ],
            meta: serde_json::Value::Null,
        }
    }

    #[test]
    fn subset_keeps_only_used_patches() {
        let s = set().subset(&[2, 1]).unwrap();
        // Pair 2 uses patches 3 and 1, pair 1 uses 0 and 2: four patches, renumbered in use order.
        assert_eq!(s.len(), 2);
        assert_eq!(s.patches.len(), 4);
        assert_eq!(s.patches_of(0).0.get(0, 0), 3);
        assert_eq!(s.patches_of(1).1.get(0, 0), 2);
        let one = set().subset(&[0]).unwrap();
        assert_eq!(one.patches.len(), 2);
        assert!(set().subset(&[9]).is_err());
    }

    #[test]
    fn sample_is_stratified_and_seeded() {
        // 2 positives, 1 obj-obj-, 1 obj-bg- sampled down to 2: 2 * 2 / 4 = 1 positive,
        // and one (at least one) of each negative kind.
        let s = set().sample(2, 7).unwrap();
        assert_eq!(s.kind_counts().len(), 3);
        assert_eq!(s, set().sample(2, 7).unwrap());
        assert_eq!(set().sample(10, 7).unwrap(), set());
    }
}
