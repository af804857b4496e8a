//! The paper's own figures (Valdenegro-Toro 2017, Tables 1 to 4; the same numbers as
//! PROTOCOL.md's "figures to beat"), to print beside ours.

use std::fmt;

use crate::method::Method;

/// The two test splits of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TestSplit {
    /// Unseen objects: test classes differ from the training classes.
    D,
    /// Same objects: every class, a held-out 15% of the frames.
    S,
}

impl TestSplit {
    /// Both splits, D first as in the paper.
    pub const ALL: [TestSplit; 2] = [TestSplit::D, TestSplit::S];

    /// The key used in `results.json` and on the command line: `d` or `s`.
    pub fn key(&self) -> &'static str {
        match self {
            TestSplit::D => "d",
            TestSplit::S => "s",
        }
    }

    /// The paper's wording of its "Test Objects" column.
    pub fn objects(&self) -> &'static str {
        match self {
            TestSplit::D => "Different",
            TestSplit::S => "Same",
        }
    }
}

impl fmt::Display for TestSplit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            TestSplit::D => "D",
            TestSplit::S => "S",
        })
    }
}

/// The paper's methods are the registry's ([`crate::method::REGISTRY`]): its names,
/// labels and table columns live there.
pub use crate::method::{Entry as PaperMethod, REGISTRY as METHODS};

/// The registry entry of the method named `scorer`, if the paper has it.
pub fn method(scorer: &str) -> Option<&'static PaperMethod> {
    Method::from_name(scorer).map(Method::entry)
}

/// One row of the paper's results. Accuracies in percent, as printed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperFigures {
    pub method: Method,
    pub split: TestSplit,
    pub auc: f64,
    /// The paper's "Mean Accuracy".
    pub mean_accuracy: f64,
    /// Accuracy on `obj-obj+`, `obj-obj-`, `obj-bg-` pairs.
    pub per_kind: [f64; 3],
}

const fn row(
    method: Method,
    split: TestSplit,
    auc: f64,
    mean_accuracy: f64,
    per_kind: [f64; 3],
) -> PaperFigures {
    PaperFigures {
        method,
        split,
        auc,
        mean_accuracy,
        per_kind,
    }
}

/// Every figure of the paper's Tables 1 to 4. Table 1 gives every method on D; Tables 2
/// and 3 the networks' AUC and mean accuracy on D and S; Table 4 the networks' accuracy
/// per kind on both (the Siamese rows on D come from it, as Table 1 leaves them out).
pub const PAPER: [PaperFigures; 16] = [
    row(Method::Sift, TestSplit::D, 0.610, 54.0, [74.5, 43.6, 44.0]),
    row(Method::Surf, TestSplit::D, 0.679, 48.1, [89.9, 18.6, 35.9]),
    row(Method::Orb, TestSplit::D, 0.682, 54.9, [72.3, 41.9, 60.5]),
    row(Method::Akaze, TestSplit::D, 0.634, 52.2, [95.1, 4.8, 56.8]),
    row(
        Method::RfScore,
        TestSplit::D,
        0.741,
        57.6,
        [22.5, 88.2, 97.2],
    ),
    row(
        Method::RfClass,
        TestSplit::D,
        0.795,
        69.9,
        [12.5, 97.7, 99.7],
    ),
    row(
        Method::SvrScore,
        TestSplit::D,
        0.663,
        70.5,
        [57.2, 66.6, 87.5],
    ),
    row(
        Method::SvmClass,
        TestSplit::D,
        0.652,
        67.1,
        [54.4, 69.1, 90.5],
    ),
    row(
        Method::TwoChanClass,
        TestSplit::D,
        0.910,
        86.2,
        [67.3, 95.2, 96.1],
    ),
    row(
        Method::TwoChanScore,
        TestSplit::D,
        0.894,
        82.9,
        [68.0, 96.1, 84.5],
    ),
    row(
        Method::SiameseClass,
        TestSplit::D,
        0.855,
        82.9,
        [62.9, 89.9, 96.0],
    ),
    row(
        Method::SiameseScore,
        TestSplit::D,
        0.826,
        77.0,
        [49.2, 84.7, 97.0],
    ),
    row(
        Method::TwoChanClass,
        TestSplit::S,
        0.944,
        86.7,
        [86.6, 75.7, 97.8],
    ),
    row(
        Method::TwoChanScore,
        TestSplit::S,
        0.934,
        85.4,
        [85.0, 77.5, 93.7],
    ),
    row(
        Method::SiameseClass,
        TestSplit::S,
        0.864,
        75.8,
        [92.2, 39.4, 95.8],
    ),
    row(
        Method::SiameseScore,
        TestSplit::S,
        0.895,
        80.6,
        [89.1, 55.3, 97.3],
    ),
];

/// The paper's figures for `scorer` on `split`, if it gives any.
pub fn figures(scorer: &str, split: TestSplit) -> Option<&'static PaperFigures> {
    let method = Method::from_name(scorer)?;
    PAPER
        .iter()
        .find(|r| r.method == method && r.split == split)
}

/// Later results on the same data (Mallick, Ploeger and Valdenegro-Toro 2021,
/// arXiv 2108.01066), test AUC on D: what sonarmatch aims past.
pub const LATER_WORK: [(&str, f64); 3] = [
    ("DenseNet two-channel", 0.955),
    ("VGG siamese, contrastive loss", 0.949),
    ("Ensemble of DenseNet two-channel and siamese", 0.978),
];

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's "Mean Accuracy" is the plain mean of its three per-kind accuracies in
    /// every row but three, which is how `Evaluation::mean_accuracy` is defined. This
    /// checks the transcription: a mistyped figure breaks the mean of its row.
    #[test]
    fn mean_accuracy_is_the_mean_of_the_kinds_except_three_paper_rows() {
        // ORB: (72.3 + 41.9 + 60.5) / 3 = 58.2, printed 54.9. RF-Score: 69.3, printed
        // 57.6 = (2 * 22.5 + 88.2 + 97.2) / 4, the pair-weighted accuracy. SVM-Class: 71.3,
        // printed 67.1 = (2 * 54.4 + 69.1 + 90.5) / 4, pair-weighted too.
        // Each printed figure is rounded to 0.05, so a mean of rounded figures is within
        // 0.05 of the true mean, and its printed value within 0.05 more.
        const ROUNDING: f64 = 0.1 + 1e-9;
        let off = [Method::Orb, Method::RfScore, Method::SvmClass];
        for r in &PAPER {
            let mean = r.per_kind.iter().sum::<f64>() / 3.0;
            let matches = (mean - r.mean_accuracy).abs() < ROUNDING;
            assert_eq!(
                matches,
                !off.contains(&r.method),
                "{} {}",
                r.method,
                r.split
            );
        }
        let weighted =
            |r: &PaperFigures| (2.0 * r.per_kind[0] + r.per_kind[1] + r.per_kind[2]) / 4.0;
        for m in [Method::RfScore, Method::SvmClass] {
            let r = figures(m.name(), TestSplit::D).unwrap();
            assert!((weighted(r) - r.mean_accuracy).abs() < ROUNDING, "{m}");
        }
    }

    #[test]
    fn every_method_has_figures_on_d_and_networks_on_s() {
        for m in &METHODS {
            assert_eq!(
                figures(m.name, TestSplit::D).is_some(),
                m.in_paper,
                "{}",
                m.name
            );
            assert_eq!(
                figures(m.name, TestSplit::S).is_some(),
                m.network_columns.is_some() && m.in_paper,
                "{}",
                m.name
            );
        }
        assert_eq!(
            method(Method::TwoChanClass.name()).unwrap().label,
            "2-Chan CNN Class"
        );
        assert!(method("densenet").is_none());
    }
}
