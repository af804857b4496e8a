//! One fit for every method: a [`FitSpec`] (the method's family and its parameters) is
//! checked once into a [`CheckedFit`], which fits into a run directory; [`crate::load`]
//! gives the scorer back. `train`, `baseline train` and every `reproduce` step go through
//! here.

use std::path::Path;

use sonarmatch_core::baselines::keypoints::fit::{KeypointFit, KeypointSpec};
use sonarmatch_core::baselines::keypoints::KeypointMethod;
use sonarmatch_core::baselines::learned::{LearnedFit, LearnedMethod, LearnedParams, LearnedSpec};
use sonarmatch_core::fit::{Fit, FitData, FitReport, ParamGuard};
use sonarmatch_core::progress::Reporter;
use sonarmatch_core::{Family, Method};
use sonarmatch_nets::model::DROPOUT;
use sonarmatch_nets::{Architecture, ModelConfig, NetworkFit, NetworkSpec};

use crate::{Error, Result};

/// What to fit, unchecked: one variant a family, each holding that family's parameters.
// A spec is made once a run and moved a few times: the network's larger variant costs
// nothing worth a box.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum FitSpec {
    Keypoint(KeypointSpec),
    Learned(LearnedSpec),
    Network(NetworkSpec),
}

impl FitSpec {
    /// The registry's defaults for `method`: the paper's training for a network
    /// (PROTOCOL.md: Adam 1e-3, batch 128, 5 epochs), the report's parameters for a learned
    /// baseline, a validation-AUC threshold search for a keypoint matcher.
    pub fn defaults(method: Method, seed: u64) -> FitSpec {
        match method.family() {
            Family::Keypoint => FitSpec::Keypoint(KeypointSpec {
                method: keypoint(method),
            }),
            Family::Learned => FitSpec::Learned(LearnedSpec {
                method: learned(method),
                params: LearnedParams::default(),
                seed,
            }),
            Family::Network => {
                let mut spec = NetworkSpec::paper(ModelConfig::new(network(method)));
                spec.config.seed = seed;
                FitSpec::Network(spec)
            }
        }
    }

    /// The method this spec fits.
    pub fn method(&self) -> Method {
        match self {
            FitSpec::Keypoint(s) => s.method.method(),
            FitSpec::Learned(s) => s.method.method(),
            FitSpec::Network(s) => s.config.model.architecture.method(),
        }
    }
}

// The registry lists each family's methods, and each family enum converts every one of
// them (checked by `every_method_has_defaults`), so the fallbacks below are never taken;
// they keep these conversions free of a panic path.
fn keypoint(method: Method) -> KeypointMethod {
    KeypointMethod::from_method(method).unwrap_or(KeypointMethod::Sift)
}
fn learned(method: Method) -> LearnedMethod {
    LearnedMethod::from_method(method).unwrap_or(LearnedMethod::RfClass)
}
fn network(method: Method) -> Architecture {
    Architecture::from_method(method).unwrap_or(Architecture::TwoChanClass)
}

/// A named training recipe: a network and the settings measured best for it
/// (docs/results/ablations.md), as one `train --model` value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// The best single-model recipe measured on the real data's unseen classes (split D):
    /// `two-chan-class` with batch normalisation after each conv stage, its statistics
    /// recomputed for the kept weights after the epoch, one epoch, the learning rate
    /// decayed along a half cosine, a moving average of the weights with decay 0.998,
    /// scored with each pair mirrored as well. Over seeds 7-12 on an AMD EPYC Zen 5: D AUC
    /// 0.950 ± 0.008 and S 0.938 ± 0.003, against 0.922 ± 0.028 with burn's running
    /// statistics and 0.904 ± 0.019 without normalisation (the same schedule), and 0.907 ±
    /// 0.011 for [`Preset::BestDescriptor`] as it was then (with dropout) on the same CPU;
    /// with the normalisation's own
    /// kernel (other sums) 0.949 ± 0.006 over the same seeds and 0.944 ± 0.010 over nine.
    Best,
    /// The best recipe measured for the descriptor network, whose runs also give each
    /// patch a descriptor (`embed`, `index`, `retrieve`): `siamese-descriptor` with
    /// [`Preset::Best`]'s schedule, no normalisation and no dropout. On an AMD EPYC Zen 5,
    /// seeds 7-9: D AUC 0.944 ± 0.007 and S 0.979 without dropout, against 0.904 and 0.942
    /// with the paper's 0.5 (docs/results/ablations.md, 2026-12-25); seeds 42-44 in the
    /// committed report 0.935 ± 0.018, S 0.975, their ensemble with `best`'s three 0.952.
    BestDescriptor,
}

impl Preset {
    /// Every preset, in `--help` order; together their runs make the best ensemble
    /// (`reproduce`'s step `best-ensemble`).
    pub const ALL: [Preset; 2] = [Preset::Best, Preset::BestDescriptor];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Best => "best",
            Preset::BestDescriptor => "best-descriptor",
        }
    }

    /// The preset called `name` (its [`Preset::name`]), if any.
    pub fn from_name(name: &str) -> Option<Preset> {
        Preset::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The recipe's fit, seeded with `seed`; unchecked, like [`FitSpec::defaults`], so that
    /// settings can be changed before [`ParamGuard::check`].
    pub fn spec(self, seed: u64) -> FitSpec {
        // Without dropout the descriptor network did better on the unseen classes on three
        // seeds of three, and on the seen ones too; `best` lost with less of it.
        let (architecture, batch_norm, dropout) = match self {
            Preset::Best => (Architecture::TwoChanClass, true, DROPOUT),
            Preset::BestDescriptor => (Architecture::SiameseDescriptor, false, 0.0),
        };
        // One schedule for both: the one measured best for the descriptor network, then
        // for two-chan-class with batch normalisation.
        let mut spec = NetworkSpec::paper(
            ModelConfig::new(architecture)
                .with_batch_norm(batch_norm)
                .with_dropout(dropout),
        );
        spec.config.seed = seed;
        spec.config.epochs = 1;
        spec.config.weight_average = Some(0.998);
        spec.config.lr_schedule = sonarmatch_nets::LrSchedule::Cosine;
        spec.config.test_views = sonarmatch_core::TestViews::Mirrored;
        if batch_norm {
            spec.config.norm_statistics = sonarmatch_nets::NormStatistics::Recomputed;
        }
        FitSpec::Network(spec)
    }
}

/// A [`FitSpec`] whose parameters are in range.
// As `FitSpec`: one a run.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum CheckedFit {
    Keypoint(KeypointFit),
    Learned(LearnedFit),
    Network(NetworkFit),
}

impl ParamGuard for FitSpec {
    type Checked = CheckedFit;
    type Error = Error;
    fn check(self) -> Result<CheckedFit> {
        Ok(match self {
            FitSpec::Keypoint(s) => CheckedFit::Keypoint(s.check()?),
            FitSpec::Learned(s) => CheckedFit::Learned(s.check()?),
            FitSpec::Network(s) => CheckedFit::Network(s.check()?),
        })
    }
}

impl Fit for CheckedFit {
    type Error = Error;
    fn fit(
        &self,
        data: &FitData<'_>,
        run_dir: &Path,
        reporter: &dyn Reporter,
    ) -> Result<FitReport> {
        // One writer a run directory: two fits into the same one (two `baseline train`s
        // with the same --out) would interleave their model and config files, leaving a
        // config that names one run beside the other's model. A second is refused here, for
        // every family, while the first holds `PARENT/.NAME.lock`.
        let _lock = sonarmatch_core::io::OutputLock::acquire(run_dir)?;
        Ok(match self {
            CheckedFit::Keypoint(f) => f.fit(data, run_dir, reporter)?,
            CheckedFit::Learned(f) => f.fit(data, run_dir, reporter)?,
            CheckedFit::Network(f) => f.fit(data, run_dir, reporter)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_method_has_defaults_of_its_own_method() {
        for m in Method::ALL {
            let spec = FitSpec::defaults(m, 7);
            assert_eq!(spec.method(), m);
            assert!(spec.check().is_ok(), "{m}");
        }
    }

    #[test]
    fn the_presets_are_the_measured_recipes() {
        let FitSpec::Network(spec) = Preset::Best.spec(3) else {
            panic!("the best preset is a network")
        };
        let c = &spec.config;
        assert_eq!(c.model.architecture, Architecture::TwoChanClass);
        assert!(c.model.batch_norm);
        assert_eq!(
            c.norm_statistics,
            sonarmatch_nets::NormStatistics::Recomputed
        );
        assert_eq!((c.epochs, c.seed, c.batch_size), (1, 3, 128));
        assert_eq!(c.weight_average, Some(0.998));
        assert_eq!(c.learning_rate, 1e-3);
        assert_eq!(c.lr_schedule, sonarmatch_nets::LrSchedule::Cosine);
        assert_eq!(c.test_views, sonarmatch_core::TestViews::Mirrored);
        assert!(FitSpec::Network(spec.clone()).check().is_ok());
        // The descriptor recipe: the same schedule on siamese-descriptor, unnormalised.
        let FitSpec::Network(desc) = Preset::BestDescriptor.spec(3) else {
            panic!("a network")
        };
        assert_eq!(
            desc.config.model.architecture,
            Architecture::SiameseDescriptor
        );
        assert!(!desc.config.model.batch_norm);
        assert_eq!((c.model.dropout, desc.config.model.dropout), (0.5, 0.0));
        let mut same = desc.config.clone();
        same.model = c.model.clone();
        same.norm_statistics = c.norm_statistics;
        assert_eq!(format!("{same:?}"), format!("{c:?}"));
        assert_eq!(
            Preset::from_name("best-descriptor"),
            Some(Preset::BestDescriptor)
        );
        assert_eq!(Preset::from_name("best-two-chan"), None);
        assert!(FitSpec::Network(desc).check().is_ok());
    }

    #[test]
    fn out_of_range_parameters_are_refused_once_at_check() {
        let FitSpec::Network(mut spec) = FitSpec::defaults(Method::SiameseScore, 1) else {
            unreachable!()
        };
        spec.config.epochs = 0;
        let err = FitSpec::Network(spec).check().err().unwrap().to_string();
        assert!(err.contains("epochs must be at least 1"), "{err}");
        let FitSpec::Learned(mut spec) = FitSpec::defaults(Method::RfClass, 1) else {
            unreachable!()
        };
        spec.params.forest.n_trees = 0;
        assert!(FitSpec::Learned(spec).check().is_err());
    }
}
