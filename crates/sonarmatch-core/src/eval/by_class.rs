//! Figures by object class: which pairings a scorer gets wrong.
//!
//! One AUC over a test split hides where it fails: a scorer may tell Valve from Shampoo-bottle
//! and fail on Standing-bottle, or accept `(Valve, Shampoo-bottle)` and refuse the same pair
//! in the other order. So every pair is counted under its *ordered* pairing `(class of a,
//! class of b)` (background patches are the class `background`), with the share called a
//! match at the scorer's threshold; and each object class gets an AUC of its matches
//! against the negatives it takes part in.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::roc;
use crate::pairs::PairSet;
use crate::{Error, Result};

/// The class name of a background patch in these figures.
pub const BACKGROUND: &str = "background";

/// The pairs of one ordered pairing of classes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pairing {
    /// Class of the first patch of each pair.
    pub a: String,
    /// Class of the second.
    pub b: String,
    /// Pairs of this pairing.
    pub pairs: usize,
    /// Of which matches (the pairing of a class with itself).
    pub matches: usize,
    /// Share called a match (score above the threshold).
    pub accepted: f64,
    /// Share decided right.
    pub accuracy: f64,
}

/// One object class's matches against the negatives it takes part in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassFigures {
    pub class: String,
    /// Matching pairs of two objects of this class.
    pub matches: usize,
    /// Non-matching pairs with an object of this class on either side.
    pub negatives: usize,
    /// AUC of those matches against those negatives; `None` when either is absent.
    pub auc: Option<f64>,
    /// Share of its matches called a match.
    pub matches_accepted: f64,
    /// Share of its negatives called a match.
    pub negatives_accepted: f64,
}

/// Figures of one scorer's scores on one pair set, by class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ByClass {
    /// The threshold the acceptances are taken at.
    pub threshold: f32,
    /// Object classes, sorted by name.
    pub classes: Vec<ClassFigures>,
    /// Ordered pairings present in the set, sorted by `(a, b)`.
    pub pairings: Vec<Pairing>,
}

/// The by-class figures of `scores` (one a pair of `set`, in order) at `threshold`.
///
/// # Errors
/// When there is not one score a pair, or a score is NaN.
pub fn by_class(set: &PairSet, scores: &[f32], threshold: f32) -> Result<ByClass> {
    if scores.len() != set.len() {
        return Err(Error::Config(format!(
            "{} scores for {} pairs",
            scores.len(),
            set.len()
        )));
    }
    let class_of = |i: u32| {
        set.patch_info
            .get(i as usize)
            .and_then(|p| p.class.as_deref())
            .unwrap_or(BACKGROUND)
    };
    // (pairs, matches, accepted, right) per ordered pairing.
    let mut pairings: BTreeMap<(&str, &str), [usize; 4]> = BTreeMap::new();
    // (scores, labels) per object class.
    let mut classes: BTreeMap<&str, (Vec<f32>, Vec<bool>)> = BTreeMap::new();
    for (pair, &score) in set.pairs.iter().zip(scores) {
        let (a, b) = (class_of(pair.a), class_of(pair.b));
        let accepted = score > threshold;
        let cell = pairings.entry((a, b)).or_default();
        cell[0] += 1;
        cell[1] += usize::from(pair.label);
        cell[2] += usize::from(accepted);
        cell[3] += usize::from(accepted == pair.label);
        let sides: &[&str] = if a == b { &[a] } else { &[a, b] };
        for &c in sides.iter().filter(|&&c| c != BACKGROUND) {
            let (s, l) = classes.entry(c).or_default();
            s.push(score);
            l.push(pair.label);
        }
    }
    let share = |n: usize, of: usize| if of == 0 { 0.0 } else { n as f64 / of as f64 };
    let mut out = Vec::with_capacity(classes.len());
    for (class, (s, l)) in classes {
        let matches = l.iter().filter(|&&x| x).count();
        let negatives = l.len() - matches;
        let accepted = |want: bool| {
            s.iter()
                .zip(&l)
                .filter(|&(&v, &x)| x == want && v > threshold)
                .count()
        };
        let auc = if matches > 0 && negatives > 0 {
            Some(roc::auc(&s, &l)?)
        } else {
            None
        };
        out.push(ClassFigures {
            class: class.to_string(),
            matches,
            negatives,
            auc,
            matches_accepted: share(accepted(true), matches),
            negatives_accepted: share(accepted(false), negatives),
        });
    }
    Ok(ByClass {
        threshold,
        classes: out,
        pairings: pairings
            .into_iter()
            .map(|((a, b), [pairs, matches, accepted, right])| Pairing {
                a: a.to_string(),
                b: b.to_string(),
                pairs,
                matches,
                accepted: share(accepted, pairs),
                accuracy: share(right, pairs),
            })
            .collect(),
    })
}

/// The figures as two tables (classes, then pairings), for the terminal. "match acc." is
/// the share of a class's matches accepted, "false acc." the share of its negatives accepted
/// (false acceptances).
pub fn text(figures: &ByClass) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "  {:<18} {:>7} {:>9} {:>6} {:>10} {:>10}",
        "class", "matches", "negatives", "AUC", "match acc.", "false acc."
    );
    for c in &figures.classes {
        let auc = c.auc.map_or_else(|| "-".into(), |a| format!("{a:.3}"));
        let _ = writeln!(
            out,
            "  {:<18} {:>7} {:>9} {:>6} {:>9.1}% {:>9.1}%",
            c.class,
            c.matches,
            c.negatives,
            auc,
            100.0 * c.matches_accepted,
            100.0 * c.negatives_accepted
        );
    }
    let _ = writeln!(
        out,
        "  {:<37} {:>7} {:>8} {:>9}",
        "pairing (a | b)", "pairs", "accepted", "accuracy"
    );
    for p in &figures.pairings {
        let _ = writeln!(
            out,
            "  {:<37} {:>7} {:>7.1}% {:>8.1}%",
            format!("{} | {}", p.a, p.b),
            p.pairs,
            100.0 * p.accepted,
            100.0 * p.accuracy
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pairs::{Pair, PairKind, PatchInfo};
    use crate::{Patch, PATCH_PIXELS};

    fn set() -> PairSet {
        let info = PatchInfo::of_class;
        let pair = |a, b, label, kind| Pair { a, b, label, kind };
        PairSet {
            patches: (0..5)
                .map(|_| Patch::from_pixels(vec![0; PATCH_PIXELS]).unwrap())
                .collect(),
            // Patches: 0, 1 class A; 2, 3 class B; 4 background.
            patch_info: vec![
                info(Some("A")),
                info(Some("A")),
                info(Some("B")),
                info(Some("B")),
                info(None),
            ],
            pairs: vec![
                pair(0, 1, true, PairKind::ObjObjPos),
                pair(2, 3, true, PairKind::ObjObjPos),
                pair(0, 2, false, PairKind::ObjObjNeg),
                pair(2, 0, false, PairKind::ObjObjNeg),
                pair(1, 4, false, PairKind::ObjBgNeg),
            ],
            meta: serde_json::Value::Null,
        }
    }

    #[test]
    fn pairings_are_ordered_and_classes_get_their_own_auc() {
        // Scores: A|A 0.9, B|B 0.4, A|B 0.6, B|A 0.2, A|background 0.7; threshold 0.5.
        let f = by_class(&set(), &[0.9, 0.4, 0.6, 0.2, 0.7], 0.5).unwrap();
        let names: Vec<(&str, &str)> = f
            .pairings
            .iter()
            .map(|p| (p.a.as_str(), p.b.as_str()))
            .collect();
        assert_eq!(
            names,
            [
                ("A", "A"),
                ("A", "B"),
                ("A", BACKGROUND),
                ("B", "A"),
                ("B", "B")
            ]
        );
        // A|B (0.6) is accepted, wrongly; B|A (0.2) refused, rightly: the order matters.
        assert_eq!((f.pairings[1].accepted, f.pairings[1].accuracy), (1.0, 0.0));
        assert_eq!((f.pairings[3].accepted, f.pairings[3].accuracy), (0.0, 1.0));
        // B|B 0.4 is refused: a missed match.
        assert_eq!((f.pairings[4].matches, f.pairings[4].accepted), (1, 0.0));
        // Class A: match 0.9 against negatives 0.6, 0.2, 0.7: it beats all three, AUC 1;
        // 2 of its 3 negatives (0.6, 0.7) are accepted.
        let a = &f.classes[0];
        assert_eq!((a.class.as_str(), a.matches, a.negatives), ("A", 1, 3));
        assert_eq!(a.auc, Some(1.0));
        assert_eq!(a.matches_accepted, 1.0);
        assert!((a.negatives_accepted - 2.0 / 3.0).abs() < 1e-12);
        // Class B: match 0.4 against 0.6 and 0.2: beats one of two, AUC 0.5.
        let b = &f.classes[1];
        assert_eq!((b.matches, b.negatives, b.auc), (1, 2, Some(0.5)));
        assert_eq!(b.matches_accepted, 0.0);
        let text = text(&f);
        assert!(text.contains("A | B"), "{text}");
        assert!(text.contains("background"), "{text}");
    }

    #[test]
    fn a_class_without_negatives_has_no_auc_and_lengths_must_agree() {
        let mut s = set();
        s.pairs.truncate(1);
        let f = by_class(&s, &[0.9], 0.5).unwrap();
        assert_eq!(f.classes.len(), 1);
        assert_eq!(f.classes[0].auc, None);
        let e = by_class(&set(), &[0.9], 0.5).unwrap_err().to_string();
        assert!(e.contains("1 scores for 5 pairs"), "{e}");
    }
}
