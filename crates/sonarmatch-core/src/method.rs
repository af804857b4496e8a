//! The registry of methods: the one place where each method's name, the paper's label for
//! it, its family and its place in the paper's tables are written.
//!
//! Everything else (the command line's `--model`, `--method` and `--scorer` values, step
//! names of `reproduce`, keys of `results.json`, rows of the report, the family enums
//! [`crate::baselines::keypoints::KeypointMethod`], [`crate::baselines::learned::LearnedMethod`]
//! and `sonarmatch_nets::Architecture`) takes its names from here. Adding a method is one
//! entry in [`REGISTRY`] plus its implementation behind the family's `Fit`.

use std::fmt;

use crate::{Error, Result};

/// A matching method sonarmatch can fit and score with.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    Sift,
    Surf,
    Orb,
    Akaze,
    RfScore,
    RfClass,
    SvrScore,
    SvmClass,
    TwoChanClass,
    TwoChanScore,
    SiameseClass,
    SiameseScore,
    SiameseDescriptor,
}

/// How a method learns: what fitting it means and what a run directory of it holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Family {
    /// Keypoint matching with Lowe's ratio test; fitting tunes the detector threshold on
    /// validation pairs.
    Keypoint,
    /// Random forests and kernel machines on downsampled pixels.
    Learned,
    /// The paper's CNNs (sonarmatch-nets).
    Network,
}

impl Family {
    /// The `scorer_kind` a run directory of this family records in its `config.json`.
    pub const fn scorer_kind(self) -> &'static str {
        match self {
            Family::Keypoint => "keypoint",
            Family::Learned => "learned-baseline",
            Family::Network => "network",
        }
    }

    /// The family whose run directories record `kind`, if any.
    pub fn from_scorer_kind(kind: &str) -> Option<Family> {
        [Family::Keypoint, Family::Learned, Family::Network]
            .into_iter()
            .find(|f| f.scorer_kind() == kind)
    }
}

/// One method's entry in the registry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Entry {
    pub method: Method,
    /// Its name on the command line, in file names and in `results.json`.
    pub name: &'static str,
    /// How the paper's tables name it.
    pub label: &'static str,
    pub family: Family,
    /// For the networks, the paper's "Network Type" and "Output" columns.
    pub network_columns: Option<(&'static str, &'static str)>,
    /// Whether the paper evaluates it (and so has figures for it).
    pub in_paper: bool,
}

const fn entry(method: Method, name: &'static str, label: &'static str, family: Family) -> Entry {
    Entry {
        method,
        name,
        label,
        family,
        network_columns: None,
        in_paper: true,
    }
}

const fn net(
    method: Method,
    name: &'static str,
    label: &'static str,
    columns: (&'static str, &'static str),
) -> Entry {
    Entry {
        method,
        name,
        label,
        family: Family::Network,
        network_columns: Some(columns),
        in_paper: true,
    }
}

/// Every method, in the order of the paper's Table 1 (networks last), which is also the
/// order `reproduce` reports them in.
pub const REGISTRY: [Entry; 13] = [
    entry(Method::Sift, "sift", "SIFT", Family::Keypoint),
    entry(Method::Surf, "surf", "SURF", Family::Keypoint),
    entry(Method::Orb, "orb", "ORB", Family::Keypoint),
    entry(Method::Akaze, "akaze", "AKAZE", Family::Keypoint),
    entry(Method::RfScore, "rf-score", "RF-Score", Family::Learned),
    entry(Method::RfClass, "rf-class", "RF-Class", Family::Learned),
    entry(Method::SvrScore, "svr-score", "SVR-Score", Family::Learned),
    entry(Method::SvmClass, "svm-class", "SVM-Class", Family::Learned),
    net(
        Method::TwoChanClass,
        "two-chan-class",
        "2-Chan CNN Class",
        ("2-Chan CNN", "2 Class"),
    ),
    net(
        Method::TwoChanScore,
        "two-chan-score",
        "2-Chan CNN Score",
        ("2-Chan CNN", "Score"),
    ),
    net(
        Method::SiameseClass,
        "siamese-class",
        "Siamese CNN Class",
        ("Siamese CNN", "2 Class"),
    ),
    net(
        Method::SiameseScore,
        "siamese-score",
        "Siamese CNN Score",
        ("Siamese CNN", "Score"),
    ),
    // Not in the paper (its future work): the siamese branch trained as a descriptor.
    Entry {
        in_paper: false,
        ..net(
            Method::SiameseDescriptor,
            "siamese-descriptor",
            "Siamese CNN Descriptor",
            ("Siamese CNN", "Descriptor"),
        )
    },
];

impl Method {
    /// Every method, in registry order.
    pub const ALL: [Method; 13] = {
        let mut all = [Method::Sift; 13];
        let mut i = 0;
        while i < REGISTRY.len() {
            all[i] = REGISTRY[i].method;
            i += 1;
        }
        all
    };

    /// This method's registry entry.
    pub fn entry(self) -> &'static Entry {
        // The registry lists every variant exactly once (checked by a test), so the
        // fallback is never taken; it keeps this function free of a panic path.
        REGISTRY
            .iter()
            .find(|e| e.method == self)
            .unwrap_or(&REGISTRY[0])
    }

    /// The name on the command line and in reports, e.g. `two-chan-class`.
    pub fn name(self) -> &'static str {
        self.entry().name
    }

    /// The paper's label, e.g. `2-Chan CNN Class`.
    pub fn label(self) -> &'static str {
        self.entry().label
    }

    pub fn family(self) -> Family {
        self.entry().family
    }

    /// The methods of one family, in registry order.
    pub fn of_family(family: Family) -> impl Iterator<Item = Method> {
        Method::ALL
            .into_iter()
            .filter(move |m| m.family() == family)
    }

    /// The names of the methods of `family` (all when `None`), for help texts and errors.
    pub fn names(family: Option<Family>) -> Vec<&'static str> {
        Method::ALL
            .into_iter()
            .filter(|m| family.is_none_or(|f| m.family() == f))
            .map(Method::name)
            .collect()
    }

    /// The method called `name` (exact, lower case), if any.
    pub fn from_name(name: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The method called `name`, which must be of `family` when one is given.
    ///
    /// # Errors
    /// [`Error::Config`] listing the valid names.
    pub fn parse_in(name: &str, family: Option<Family>) -> Result<Method> {
        Method::from_name(name)
            .filter(|m| family.is_none_or(|f| m.family() == f))
            .ok_or_else(|| {
                let what = match family {
                    None => "method",
                    Some(Family::Keypoint) => "keypoint matcher",
                    Some(Family::Learned) => "learned baseline",
                    Some(Family::Network) => "network",
                };
                Error::Config(format!(
                    "unknown {what} {name:?}; expected one of {}",
                    Method::names(family).join(", ")
                ))
            })
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Method {
    type Err = Error;
    fn from_str(s: &str) -> Result<Method> {
        Method::parse_in(s, None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_variant_is_in_the_registry_once_with_a_unique_name() {
        for (i, e) in REGISTRY.iter().enumerate() {
            assert_eq!(Method::ALL[i], e.method);
            assert_eq!(e.method.entry(), e);
            assert_eq!(REGISTRY.iter().filter(|o| o.method == e.method).count(), 1);
            assert_eq!(REGISTRY.iter().filter(|o| o.name == e.name).count(), 1);
            assert_eq!(Method::from_name(e.name), Some(e.method));
            assert_eq!(e.network_columns.is_some(), e.family == Family::Network);
        }
    }

    #[test]
    fn names_round_trip_through_serde_and_from_str() {
        for m in Method::ALL {
            let json = serde_json::to_string(&m).unwrap();
            assert_eq!(json, format!("\"{}\"", m.name()));
            assert_eq!(m.name().parse::<Method>().unwrap(), m);
        }
    }

    #[test]
    fn families_hold_the_papers_four_methods_each_and_one_more_network() {
        for f in [Family::Keypoint, Family::Learned, Family::Network] {
            let in_paper = Method::of_family(f).filter(|m| m.entry().in_paper).count();
            assert_eq!(in_paper, 4);
            assert_eq!(Family::from_scorer_kind(f.scorer_kind()), Some(f));
        }
        assert_eq!(Method::of_family(Family::Network).count(), 5);
        assert!(!Method::SiameseDescriptor.entry().in_paper);
    }

    #[test]
    fn a_wrong_name_lists_the_valid_ones() {
        let err = Method::parse_in("sfit", Some(Family::Keypoint)).unwrap_err();
        assert_eq!(
            err.to_string(),
            "invalid parameter: unknown keypoint matcher \"sfit\"; expected one of sift, surf, \
             orb, akaze"
        );
        assert!(Method::parse_in("sift", Some(Family::Network)).is_err());
    }
}
