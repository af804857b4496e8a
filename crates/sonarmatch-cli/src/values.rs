//! Command-line values parsed through the library's enums: `--model`, `--method`,
//! `--device`, `--init`, `--swap-batching`, `--test-views` and `reproduce --steps` list their possible values in `--help`, and a typo gets the
//! list (and a suggestion) from clap. The names come from the registry and the enums,
//! never from strings here.

use std::ffi::OsStr;

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use sonarmatch::core::TestViews;
use sonarmatch::nets::model::{Init, Input, PairFeatures, Stages};
use sonarmatch::nets::{DeviceKind, Loss, LrSchedule, NormStatistics, SwapBatching};
use sonarmatch::reproduce::Step;
use sonarmatch::{Family, Method, Preset};

/// A value that is one of a fixed list of named choices.
#[derive(Clone)]
pub struct Choice<T: Clone + Send + Sync + 'static> {
    options: Vec<(&'static str, T)>,
}

impl<T: Clone + Send + Sync + 'static> Choice<T> {
    /// Every value of `all`, in its order, under the name `name` gives it.
    fn named(all: impl IntoIterator<Item = T>, name: impl Fn(&T) -> &'static str) -> Choice<T> {
        Choice {
            options: all.into_iter().map(|v| (name(&v), v)).collect(),
        }
    }
}

impl<T: Clone + Send + Sync + 'static> TypedValueParser for Choice<T> {
    type Value = T;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<T, clap::Error> {
        let names: Vec<&'static str> = self.options.iter().map(|(n, _)| *n).collect();
        // clap's own parser gives the standard message with the list and a suggestion.
        let name = PossibleValuesParser::new(names).parse_ref(cmd, arg, value)?;
        self.options
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| v.clone())
            .ok_or_else(|| clap::Error::new(clap::error::ErrorKind::InvalidValue).with_cmd(cmd))
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(
            self.options.iter().map(|(n, _)| PossibleValue::new(*n)),
        ))
    }
}

/// The methods of `families`, in registry order.
pub fn methods(families: &[Family]) -> Choice<Method> {
    Choice {
        options: Method::ALL
            .into_iter()
            .filter(|m| families.contains(&m.family()))
            .map(|m| (m.name(), m))
            .collect(),
    }
}

/// The network methods (`train --model`).
pub fn networks() -> Choice<Method> {
    methods(&[Family::Network])
}

/// What `train --model` names: a network with the paper's settings, or a preset recipe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelChoice {
    Network(Method),
    Preset(Preset),
}

/// What `train --model` takes: the networks, then the presets.
pub fn train_models() -> Choice<ModelChoice> {
    let mut options: Vec<(&'static str, ModelChoice)> = networks()
        .options
        .into_iter()
        .map(|(n, m)| (n, ModelChoice::Network(m)))
        .collect();
    options.extend(Preset::ALL.map(|p| (p.name(), ModelChoice::Preset(p))));
    Choice { options }
}

/// The views a trained network scores (`train --test-views`).
pub fn test_views() -> Choice<TestViews> {
    Choice::named(TestViews::ALL, |v| v.name())
}

/// The steps of `reproduce --steps`, in the order a full run takes them.
pub fn steps() -> Choice<Step> {
    Choice::named(Step::all(), |v| v.name())
}

/// The backends (`--device`).
pub fn devices() -> Choice<DeviceKind> {
    Choice::named(DeviceKind::ALL, |v| v.name())
}

/// The weight initialisations (`--init`).
pub fn inits() -> Choice<Init> {
    Choice::named(Init::ALL, |v| v.name())
}

/// What a two-channel network's conv layers see (`train --input`).
pub fn inputs() -> Choice<Input> {
    Choice::named(Input::ALL, |v| v.name())
}

/// The learning-rate schedules (`train --lr-schedule`).
pub fn lr_schedules() -> Choice<LrSchedule> {
    Choice::named(LrSchedule::ALL, |v| v.name())
}

/// The batch-normalisation statistics a network keeps (`train --norm-statistics`).
pub fn norm_statistics() -> Choice<NormStatistics> {
    Choice::named(NormStatistics::ALL, |v| v.name())
}

/// Help text naming every built-in matcher, from the registry.
pub fn scorer_help() -> String {
    let keypoints = Method::names(Some(Family::Keypoint)).join(", ");
    format!(
        "What to use: a run directory written by `sonarmatch train` or `sonarmatch baseline \
         train`, or a built-in keypoint matcher ({keypoints}; `NAME:THRESHOLD` such as \
         `akaze:0.0001` sets its detector threshold; with the `opencv` build feature also \
         opencv-sift, opencv-orb, opencv-akaze), or `ensemble:RUN,RUN,...`: the mean score \
         of several networks' or learned baselines' run directories. `mirrored:` before any \
         of these averages each pair's score with that of the pair mirrored left to right \
         (test-time augmentation: on the real data's unseen classes it helped the descriptor \
         network, on its training classes it cost a little); a run trained with `--model \
         best` or `--test-views mirrored` does so by itself, and `mirrored:` before it is \
         refused (as an ensemble's member it is averaged over its mirror again: the same \
         scores at twice the work). `both-orders:` before a spec averages each pair's score \
         with that of the pair swapped, (b, a), for the scorers whose score depends on the \
         order (the two-channel networks, the siamese classifiers, the keypoint matchers' \
         one-way ratio test); the two prefixes combine, and a run trained with \
         `--test-views mirrored-both-orders` does both by itself (either prefix before it \
         is refused; as an ensemble's member, the same holds as for `mirrored:`). \
         `mc-dropout:RUN` scores a network trained with dropout by the mean of {samples} \
         passes with its dropout on (Monte Carlo dropout; {samples} times the inference; the \
         masks are seeded and restart at every batch of --batch-size pairs, so the same \
         command gives the same scores; on the real data's unseen classes it moved the four \
         paper networks' AUC by -0.004 to +0.001, docs/results/ablations.md); the view \
         prefixes go before it, an ensemble's members cannot take it",
        samples = sonarmatch::load::MC_DROPOUT_SAMPLES,
    )
}

/// Where swapped training pairs are batched (`--swap-batching`).
pub fn swap_batchings() -> Choice<SwapBatching> {
    Choice::named(SwapBatching::ALL, |v| v.name())
}

/// What training minimises (`--loss`).
pub fn losses() -> Choice<Loss> {
    Choice::named(Loss::ALL, |v| v.name())
}

/// A two-channel network's conv tower (`train --stages`).
pub fn stages() -> Choice<Stages> {
    Choice::named(Stages::ALL, |v| v.name())
}

/// What a siamese classifier's FC layers read of its branch outputs (`train --pair-features`).
pub fn pair_features() -> Choice<PairFeatures> {
    Choice::named(PairFeatures::ALL, |v| v.name())
}
