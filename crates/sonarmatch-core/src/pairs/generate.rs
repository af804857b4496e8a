//! The paper's Algorithm 1: for every object, matching pairs with other objects of its
//! class and non-matching pairs with objects of other classes and with background.

use std::collections::{BTreeMap, HashMap};

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::{Pair, PairKind, PairSet, PatchInfo};
use crate::{Error, Patch, Result};

/// How many pairs of each kind every object takes part in (the paper: 10 / 5 / 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PairCounts {
    pub positives: usize,
    pub object_negatives: usize,
    pub background_negatives: usize,
}

impl Default for PairCounts {
    fn default() -> Self {
        PairCounts {
            positives: 10,
            object_negatives: 5,
            background_negatives: 5,
        }
    }
}

impl PairCounts {
    pub fn per_object(&self) -> usize {
        self.positives + self.object_negatives + self.background_negatives
    }
}

/// Where the object-object negatives of an object find their partner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NegativePool {
    /// Only objects of the same side of the split (PROTOCOL.md's default).
    #[default]
    Side,
    /// Any object of the data set (Algorithm 1 read literally).
    Any,
}

/// Supplies the patches Algorithm 1 pairs up, so the same algorithm serves frame data
/// sets and crop folders alike.
pub trait PatchSource<R: Rng> {
    /// Class of object `i`.
    fn class(&self, i: usize) -> &str;
    /// Patch and provenance of object `i`.
    fn object_patch(&mut self, i: usize) -> Result<(Patch, PatchInfo)>;
    /// A fresh background patch drawn for the side being built.
    fn background_patch(&mut self, rng: &mut R) -> Result<(Patch, PatchInfo)>;
}

/// Runs Algorithm 1 over `side_objects`. Object-object negatives are drawn from
/// `negative_pool` (the side itself, or every object). Each object's patch is stored once.
pub fn algorithm1<R: Rng, S: PatchSource<R>>(
    side_name: &str,
    side_objects: &[usize],
    negative_pool: &[usize],
    counts: &PairCounts,
    source: &mut S,
    rng: &mut R,
    mut on_object: impl FnMut(),
) -> Result<PairSet> {
    let mut by_class: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for &o in side_objects {
        by_class
            .entry(source.class(o).to_string())
            .or_default()
            .push(o);
    }
    if counts.positives > 0 {
        if let Some((class, _)) = by_class.iter().find(|(_, m)| m.len() < 2) {
            return Err(Error::Dataset(format!(
                "class {class:?} has a single object on the {side_name} side: no matching \
                 pair is possible (drop the class from the split lists or add objects)"
            )));
        }
    }
    let mut pairs = Vec::with_capacity(side_objects.len() * counts.per_object());
    let mut patches = Vec::new();
    let mut patch_info = Vec::new();
    let mut patch_of: HashMap<usize, u32> = HashMap::new();
    let mut object_index = |o: usize,
                            source: &mut S,
                            patches: &mut Vec<Patch>,
                            info: &mut Vec<PatchInfo>|
     -> Result<u32> {
        if let Some(&i) = patch_of.get(&o) {
            return Ok(i);
        }
        let (patch, pinfo) = source.object_patch(o)?;
        let i = patches.len() as u32;
        patches.push(patch);
        info.push(pinfo);
        patch_of.insert(o, i);
        Ok(i)
    };

    for &o in side_objects {
        let class = source.class(o).to_string();
        let a = object_index(o, source, &mut patches, &mut patch_info)?;
        let same = &by_class[&class];
        for _ in 0..counts.positives {
            // Rejection keeps the draw uniform over the *other* members of the class.
            let partner = loop {
                let p = same[rng.random_range(0..same.len())];
                if p != o {
                    break p;
                }
            };
            let b = object_index(partner, source, &mut patches, &mut patch_info)?;
            pairs.push(Pair {
                a,
                b,
                label: true,
                kind: PairKind::ObjObjPos,
            });
        }
        if counts.object_negatives > 0 {
            let others: Vec<usize> = negative_pool
                .iter()
                .copied()
                .filter(|&p| source.class(p) != class)
                .collect();
            if others.is_empty() {
                return Err(Error::Dataset(format!(
                    "the {side_name} side holds only class {class:?}: no object of another \
                     class to make a non-matching pair with"
                )));
            }
            for _ in 0..counts.object_negatives {
                let partner = others[rng.random_range(0..others.len())];
                let b = object_index(partner, source, &mut patches, &mut patch_info)?;
                pairs.push(Pair {
                    a,
                    b,
                    label: false,
                    kind: PairKind::ObjObjNeg,
                });
            }
        }
        for _ in 0..counts.background_negatives {
            let (patch, info) = source.background_patch(rng)?;
            let b = patches.len() as u32;
            patches.push(patch);
            patch_info.push(info);
            pairs.push(Pair {
                a,
                b,
                label: false,
                kind: PairKind::ObjBgNeg,
            });
        }
        on_object();
    }
    Ok(PairSet {
        patches,
        patch_info,
        pairs,
        meta: serde_json::Value::Null,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PATCH_PIXELS;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Objects are patches filled with their own index; backgrounds are filled with 255.
    #[derive(Debug)]
    struct Fake {
        classes: Vec<&'static str>,
        backgrounds: usize,
    }

    impl PatchSource<ChaCha8Rng> for Fake {
        fn class(&self, i: usize) -> &str {
            self.classes[i]
        }
        fn object_patch(&mut self, i: usize) -> Result<(Patch, PatchInfo)> {
            let info = PatchInfo {
                source: format!("obj{i}"),
                class: Some(self.classes[i].to_string()),
                bbox: None,
                box_index: None,
            };
            Ok((Patch::from_pixels(vec![i as u8; PATCH_PIXELS])?, info))
        }
        fn background_patch(&mut self, _rng: &mut ChaCha8Rng) -> Result<(Patch, PatchInfo)> {
            self.backgrounds += 1;
            let info = PatchInfo {
                source: "bg".into(),
                class: None,
                bbox: None,
                box_index: None,
            };
            Ok((Patch::from_pixels(vec![255; PATCH_PIXELS])?, info))
        }
    }

    fn run(classes: Vec<&'static str>, seed: u64) -> Result<(PairSet, Fake)> {
        let mut fake = Fake {
            classes,
            backgrounds: 0,
        };
        let all: Vec<usize> = (0..fake.classes.len()).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let set = algorithm1(
            "train",
            &all,
            &all,
            &PairCounts::default(),
            &mut fake,
            &mut rng,
            || {},
        )?;
        Ok((set, fake))
    }

    #[test]
    fn counts_balance_and_kinds() {
        let (set, fake) = run(vec!["A", "A", "A", "B", "B", "C", "C"], 5).unwrap();
        // 7 objects x 20 pairs; half positive; 7 x 5 background patches drawn.
        assert_eq!(set.len(), 140);
        assert_eq!(set.positives(), 70);
        assert_eq!(fake.backgrounds, 35);
        assert_eq!(
            set.kind_counts(),
            vec![
                (PairKind::ObjObjPos, 70),
                (PairKind::ObjObjNeg, 35),
                (PairKind::ObjBgNeg, 35)
            ]
        );
        // Seven object patches stored once each, plus 35 backgrounds.
        assert_eq!(set.patches.len(), 42);
        for (i, p) in set.pairs.iter().enumerate() {
            let (a, b) = set.patches_of(i);
            let (ca, cb) = (
                &set.patch_info[p.a as usize].class,
                &set.patch_info[p.b as usize].class,
            );
            match p.kind {
                PairKind::ObjObjPos => assert!(
                    ca == cb && a != b,
                    "positive pairs two different objects of a class"
                ),
                PairKind::ObjObjNeg => assert!(ca != cb && cb.is_some()),
                PairKind::ObjBgNeg => assert!(cb.is_none() && b.get(0, 0) == 255),
                PairKind::Unknown => unreachable!(),
            }
            assert_eq!(p.label, p.kind == PairKind::ObjObjPos);
        }
    }

    #[test]
    fn same_seed_same_pairs_other_seed_other_pairs() {
        let classes = vec!["A", "A", "A", "B", "B", "B", "C", "C"];
        let (one, _) = run(classes.clone(), 9).unwrap();
        let (two, _) = run(classes.clone(), 9).unwrap();
        let (three, _) = run(classes, 10).unwrap();
        assert_eq!(one, two);
        assert_ne!(one.pairs, three.pairs);
    }

    #[test]
    fn single_object_class_and_single_class_side_are_errors() {
        let e = run(vec!["A", "A", "B"], 1).unwrap_err().to_string();
        assert!(e.contains("\"B\"") && e.contains("single object"), "{e}");
        let e = run(vec!["A", "A"], 1).unwrap_err().to_string();
        assert!(e.contains("only class"), "{e}");
    }
}
