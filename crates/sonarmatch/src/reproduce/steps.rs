//! The steps of a reproduction and how each runs: every method step fits through
//! [`crate::fit`], loads through [`crate::load`] and evaluates through
//! [`sonarmatch_core::eval::evaluate`], the same functions as `train`, `baseline train`,
//! `evaluate` and `score`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use sonarmatch_core::baselines::keypoints;
use sonarmatch_core::data::Dataset;
use sonarmatch_core::eval::report::{PaperColumns, NETWORK_ENSEMBLE};
use sonarmatch_core::eval::{self, EvalOptions, Evaluation, RocCurve};
use sonarmatch_core::fit::{Fit, FitData, ParamGuard};
use sonarmatch_core::io;
use sonarmatch_core::pairs::make::{make_from_frames, PairParams};
use sonarmatch_core::pairs::split::SplitKind;
use sonarmatch_core::pairs::{format, PairSet};
use sonarmatch_core::progress::Reporter;
use sonarmatch_core::{Ensemble, Family, Method, Scorer, TestViews};
use sonarmatch_nets::augment::AugmentConfig;
use sonarmatch_nets::model::{Init, Input, PairFeatures, Stages};
use sonarmatch_nets::training::PAPER_HARD_NEGATIVE_WEIGHT;
use sonarmatch_nets::{DeviceKind, Loss, LrSchedule, NormStatistics, SwapBatching};

use super::{fingerprint, kept_scores, STEPS_DIR, WORK_DIR};
use crate::fit::{FitSpec, Preset};
use crate::{Error, Result};

/// Most ROC points kept per curve in a step's result: enough for any figure, and it keeps
/// the committed results small (a curve has one point per distinct score).
const MAX_ROC_POINTS: usize = 600;
/// Validation pairs used to tune keypoint thresholds: the tuning scores each pair once
/// per grid threshold (up to 25 of them), and 600 pairs pin the AUC to about 0.02, well
/// below the differences between thresholds that matter.
const KEYPOINT_TUNING_PAIRS: usize = 600;
/// The quick budget's: 200 pairs pin the AUC to about 0.035, and halve SIFT's share of the
/// demo, whose time is better spent training the networks.
const QUICK_KEYPOINT_TUNING_PAIRS: usize = 200;
/// The quick budget's training pairs of the descriptor network (the others get 2,500).
const QUICK_DESCRIPTOR_TRAIN_PAIRS: usize = 6000;
/// The quick budget's weight of an `obj-obj-` training pair: Algorithm 1 draws two
/// `obj-obj+` pairs for each, and 2 (their whole prior) swung the siamese classifiers to
/// calling no pair of two objects a match; 1.5 met the two halfway (BENCHMARKS.md).
const QUICK_HARD_NEGATIVE_WEIGHT: f64 = 1.5;

fn default_keypoint_tuning_pairs() -> usize {
    KEYPOINT_TUNING_PAIRS
}
/// The name of the step that makes the pairs.
pub const PAIRS_STEP: &str = "pairs";
/// What a seeds step's label adds to its network's name.
pub const SEEDS_SUFFIX: &str = ".seeds";
/// Fewest training seeds a preset's step trains (issue 13: a quality claim is a mean and
/// spread over at least three seeds).
pub const PRESET_SEEDS: usize = 3;
/// The key under which a network step's record (and each seed's entry of a seeds or preset
/// step's) holds the fingerprint of its run folder as its figures were measured.
const RUN_PRINT: &str = "run_print";
/// The name of the step that averages the presets' runs ([`Step::PresetEnsemble`]).
pub const PRESET_ENSEMBLE: &str = "best-ensemble";

/// One step of a reproduction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// Pairs of split D (train, val, test) and S (test).
    Pairs,
    /// Fitting one method and evaluating it on D (networks also on S).
    Method(Method),
    /// A network's other training seeds (issue 13: one training run is a draw): the
    /// plan's seed + 1, + 2, ... on the same pairs, each evaluated on D and S, and the
    /// ensemble of all the network's seeds (the mean of their match probabilities). Runs
    /// after the network's own step when the plan has more than one seed.
    Seeds(Method),
    /// A training preset (`train --model best`, `best-descriptor`) trained with
    /// [`Plan::preset_seeds`] (at least [`PRESET_SEEDS`]: the plan's seed, + 1, ...) on the
    /// same pairs, each seed evaluated on D and S, and the ensemble of them. `best`'s is the
    /// report's "sonarmatch best" (its mean and spread over its seeds; issue 13), and its
    /// seeds' ensemble "sonarmatch ensemble" where [`Step::PresetEnsemble`] did not run. The
    /// preset's recipe is its own (epochs, schedule, test views); the plan's budget gives
    /// it only the device and the caps on training, validation and test pairs.
    Preset(Preset),
    /// The presets' runs as one ensemble: every seed of every preset ([`Preset::ALL`]:
    /// `best` and its partner on another architecture), the mean of their match
    /// probabilities on D and S: the report's "sonarmatch ensemble" (issue 13's best
    /// ensemble). It trains nothing, and scores nothing where the presets' steps kept their
    /// test scores; its record names the runs it averaged.
    PresetEnsemble,
    /// The ensemble of the networks: the mean match probability of every network's own
    /// run, evaluated on D and S (issue 13's ensemble of architectures). It trains
    /// nothing, and scores nothing where the networks' steps kept their test scores
    /// (`work/scores/`, see `kept_scores`); its record names the runs it averaged.
    Ensemble,
}

impl Step {
    /// Every step, in the order a full run takes them (cheap before long): the pairs, the
    /// keypoint matchers, the learned baselines, the networks, the presets, the presets'
    /// ensemble, the networks' ensemble.
    pub fn all() -> Vec<Step> {
        let mut steps = vec![Step::Pairs];
        for family in [Family::Keypoint, Family::Learned, Family::Network] {
            steps.extend(Method::of_family(family).map(Step::Method));
        }
        steps.extend(Preset::ALL.map(Step::Preset));
        steps.push(Step::PresetEnsemble);
        steps.push(Step::Ensemble);
        steps
    }

    /// The name `--steps` selects it by: a network's seeds step goes with the network.
    pub fn name(&self) -> &'static str {
        match self {
            Step::Pairs => PAIRS_STEP,
            Step::Method(m) | Step::Seeds(m) => m.name(),
            Step::Preset(p) => p.name(),
            Step::PresetEnsemble => PRESET_ENSEMBLE,
            Step::Ensemble => NETWORK_ENSEMBLE,
        }
    }

    /// The step's own name: that of its record file (`steps/<label>.json`) and of the
    /// report's rows; `two-chan-class.seeds` for a seeds step.
    pub fn label(&self) -> String {
        match self {
            Step::Seeds(m) => format!("{}{SEEDS_SUFFIX}", m.name()),
            other => other.name().to_string(),
        }
    }

    /// The step called `name`.
    ///
    /// # Errors
    /// Naming every step.
    pub fn parse(name: &str) -> Result<Step> {
        Step::all()
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = Step::all().iter().map(Step::name).collect();
                Error::Reproduce(format!(
                    "unknown step {name:?}; steps are {}",
                    names.join(", ")
                ))
            })
    }
}

/// How much work each step may do: the full protocol, or a small budget (`--quick`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Budget {
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    pub patience: Option<usize>,
    /// Training pairs used (a stratified seeded sample), all when `None`.
    pub max_train_pairs: Option<usize>,
    /// Training pairs of the descriptor network (`siamese-descriptor`) where it gets
    /// another share than the rest: the quick budget spends its time there, on the network
    /// that is best in its demo. `max_train_pairs` when `None`; [`Budget::for_method`]
    /// resolves it, and method steps' records hold the resolved budget, without this field
    /// (the pairs step's holds the plan's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub descriptor_train_pairs: Option<usize>,
    /// How the networks score a test pair (`train --test-views`); left out of the record
    /// when plain, so that records made before this field existed stay current.
    #[serde(default, skip_serializing_if = "is_plain")]
    pub test_views: TestViews,
    /// The descriptor network's own test views where they differ from `test_views`;
    /// [`Budget::for_method`] resolves them, as `descriptor_train_pairs`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub descriptor_test_views: Option<TestViews>,
    /// Validation pairs used for early stopping and tuning, all when `None`.
    pub max_val_pairs: Option<usize>,
    /// Test pairs evaluated, all when `None`.
    pub max_test_pairs: Option<usize>,
    /// Most validation pairs a keypoint matcher's threshold search scores (it scores each
    /// once per grid point); also capped by `max_val_pairs`.
    #[serde(default = "default_keypoint_tuning_pairs")]
    pub keypoint_tuning_pairs: usize,
    pub device: DeviceKind,
    /// The networks' initial weights. Left out of the record when it is the default, so
    /// that records made before this field existed stay current.
    #[serde(default, skip_serializing_if = "is_default_init")]
    pub init: Init,
    /// Where the networks' swapped training pairs are batched. Left out of the record when
    /// apart (the default), so that records made before this field existed stay current.
    #[serde(default, skip_serializing_if = "is_apart")]
    pub swap_batching: SwapBatching,
    /// Training-time augmentation of the networks; left out of the record when none.
    #[serde(default = "AugmentConfig::none", skip_serializing_if = "is_no_augment")]
    pub augment: AugmentConfig,
    /// Decay of the networks' moving average of weights (`train --weight-average`); left
    /// out of the record when none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weight_average: Option<f64>,
    /// Fresh starts a network may take after a collapsed first epoch (`train
    /// --collapse-restarts`); left out of the record when none (the paper's).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub collapse_restarts: u32,
    /// Weight of each `obj-obj-` training pair in the networks' loss (`train
    /// --hard-negative-weight`); left out of the record when 1 (the paper's).
    #[serde(default = "unweighted", skip_serializing_if = "is_unweighted")]
    pub hard_negative_weight: f64,
    /// Dropout probability after the networks' hidden FC layers; left out of the record
    /// when the paper's 0.5.
    #[serde(default = "paper_dropout", skip_serializing_if = "is_paper_dropout")]
    pub dropout: f64,
    /// Batch normalisation after the networks' conv stages (`train --batch-norm`; preset
    /// `best`'s); left out of the record when off (the paper's).
    #[serde(default, skip_serializing_if = "is_false")]
    pub batch_norm: bool,
    /// The statistics a batch-normalised network keeps (`train --norm-statistics`); left
    /// out of the record when burn's running ones (the library's default).
    #[serde(default, skip_serializing_if = "is_running")]
    pub norm_statistics: NormStatistics,
}

fn is_false(b: &bool) -> bool {
    !*b
}

fn is_running(statistics: &NormStatistics) -> bool {
    *statistics == NormStatistics::Running
}

fn paper_dropout() -> f64 {
    sonarmatch_nets::model::DROPOUT
}

fn is_paper_dropout(p: &f64) -> bool {
    *p == sonarmatch_nets::model::DROPOUT
}

fn unweighted() -> f64 {
    PAPER_HARD_NEGATIVE_WEIGHT
}

fn is_unweighted(weight: &f64) -> bool {
    *weight == PAPER_HARD_NEGATIVE_WEIGHT
}

fn is_zero(n: &u32) -> bool {
    *n == 0
}

fn is_plain(views: &TestViews) -> bool {
    *views == TestViews::Plain
}

fn is_apart(batching: &SwapBatching) -> bool {
    *batching == SwapBatching::Apart
}

fn is_no_augment(augment: &AugmentConfig) -> bool {
    !augment.is_active()
}

fn is_default_init(init: &Init) -> bool {
    *init == Init::default()
}

impl Budget {
    /// PROTOCOL.md: 5 epochs, batch 128, Adam 1e-3, every pair.
    pub fn full() -> Budget {
        Budget {
            epochs: 5,
            batch_size: 128,
            learning_rate: 1e-3,
            patience: None,
            max_train_pairs: None,
            descriptor_train_pairs: None,
            test_views: TestViews::Plain,
            descriptor_test_views: None,
            max_val_pairs: None,
            max_test_pairs: None,
            keypoint_tuning_pairs: KEYPOINT_TUNING_PAIRS,
            device: DeviceKind::Cpu,
            init: Init::Default,
            swap_batching: SwapBatching::Apart,
            augment: AugmentConfig::none(),
            weight_average: None,
            collapse_restarts: 0,
            hard_negative_weight: PAPER_HARD_NEGATIVE_WEIGHT,
            dropout: sonarmatch_nets::model::DROPOUT,
            batch_norm: false,
            norm_statistics: NormStatistics::Running,
        }
    }

    /// A budget that runs every step on 2 cores in minutes, for the demo and smoke tests.
    /// Batches of 32 give the networks four times the updates of 128 on so few pairs;
    /// the siamese classifiers' swapped pairs batched together halve their branch work.
    /// The descriptor network sees 6,000 training pairs: with 2,500 it lost to SIFT on one
    /// demo seed of three, with 6,000 it beat SIFT on all three on an AMD EPYC Zen 5
    /// (BENCHMARKS.md, "The demo"; on a Zen 3's five seeds, on three). It scores each test
    /// pair mirrored as well: on three demo seeds' whole test files that raised its AUC on
    /// every seed (by 0.005-0.012), as on the real data's unseen classes (BENCHMARKS.md,
    /// "The demo"; docs/results/ablations.md). A network whose first epoch ends collapsed
    /// (one score for every validation pair, or a validation AUC within chance) starts again
    /// from new weights, up to twice: on one demo seed of five, two networks had collapsed at
    /// this budget and kept an AUC of 0.5 (BENCHMARKS.md, "The demo"). No dropout, and
    /// each `obj-obj-` training pair weighing 1.5 in the loss: with the paper's dropout
    /// and unweighted pairs, the siamese classifiers sat on the "two objects, so a match"
    /// plateau after their two epochs and, on one seed of five, called every object-object
    /// pair of the unseen classes a match (BENCHMARKS.md, "The recipe search").
    pub fn quick() -> Budget {
        Budget {
            epochs: 2,
            batch_size: 32,
            swap_batching: SwapBatching::SiameseTogether,
            max_train_pairs: Some(2500),
            descriptor_train_pairs: Some(QUICK_DESCRIPTOR_TRAIN_PAIRS),
            descriptor_test_views: Some(TestViews::Mirrored),
            max_val_pairs: Some(400),
            max_test_pairs: Some(1000),
            keypoint_tuning_pairs: QUICK_KEYPOINT_TUNING_PAIRS,
            collapse_restarts: 2,
            dropout: 0.0,
            hard_negative_weight: QUICK_HARD_NEGATIVE_WEIGHT,
            ..Budget::full()
        }
    }

    /// The budget `method`'s step runs under: this one, with the descriptor network's
    /// own share of training pairs in `max_train_pairs` and its own test views in
    /// `test_views` (and no share left for a method to take), so that every other method's record is the same as before that share existed.
    pub fn for_method(&self, method: Method) -> Budget {
        let mut b = self.clone();
        if method == Method::SiameseDescriptor {
            if let Some(n) = b.descriptor_train_pairs {
                b.max_train_pairs = Some(n);
            }
            if let Some(views) = b.descriptor_test_views {
                b.test_views = views;
            }
        }
        b.descriptor_train_pairs = None;
        b.descriptor_test_views = None;
        // How networks train is no business of the classic methods: at the paper's values
        // in their records, so that `--dropout` and the like leave their steps current.
        // (Epochs, batch, learning rate and patience stay, as records have always held them.)
        if method.family() != Family::Network {
            let paper = Budget::full();
            b.test_views = paper.test_views;
            b.init = paper.init;
            b.swap_batching = paper.swap_batching;
            b.augment = paper.augment;
            b.weight_average = paper.weight_average;
            b.collapse_restarts = paper.collapse_restarts;
            b.hard_negative_weight = paper.hard_negative_weight;
            b.dropout = paper.dropout;
            b.batch_norm = paper.batch_norm;
            b.norm_statistics = paper.norm_statistics;
        }
        b
    }
}

/// What a reproduction runs on, and how.
#[derive(Debug, Clone)]
pub struct Plan {
    pub data: PathBuf,
    pub out: PathBuf,
    pub seed: u64,
    pub budget: Budget,
    /// Pair parameters of split D (split S takes the same, with `split` set to S).
    pub pairs: PairParams,
    /// Whether the report sets the paper's figures beside ours as a comparison (the real
    /// data under the full protocol) or as real-data references only.
    pub paper_columns: PaperColumns,
    /// Training seeds of each network (at least 1): `seed`, `seed + 1`, ... on the same
    /// pairs. With more than one, each network's [`Step::Seeds`] trains the others.
    pub seeds: usize,
    /// Whether the presets' steps are among the plan's steps when none are named
    /// ([`Plan::default_steps`]), their ensemble's too: the command line says no under
    /// `--quick`, where their six trainings would double the demo, and on synthetic data,
    /// where the presets' recipes (measured on the real data) have no claim to be best.
    pub presets: bool,
}

/// Everything a step's result depends on. A finished step is kept only while these are
/// unchanged; otherwise it is redone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepInputs {
    /// The pairs step: a fingerprint of the data set's files. A method step: the
    /// fingerprint of the pair files it read.
    pub fingerprint: String,
    pub seed: u64,
    /// The budget (method steps) or the pair parameters (the pairs step), as JSON.
    pub settings: serde_json::Value,
}

/// What a finished step leaves in `steps/<name>.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StepRecord {
    pub step: String,
    /// What the result was made from; `None` in records of sonarmatch before 0.1 kept
    /// them, which are therefore redone rather than trusted.
    #[serde(default)]
    pub inputs: Option<StepInputs>,
    /// Wall time of the step, seconds.
    pub seconds: f64,
    /// The budget the step ran under.
    pub budget: Budget,
    /// Evaluation on test split D (with a thinned ROC curve).
    pub d: Option<Evaluation>,
    /// Evaluation on test split S (networks only, as in the paper).
    pub s: Option<Evaluation>,
    /// Step-specific facts: configuration, tuned thresholds, keypoints per patch, counts;
    /// for the pairs step, `"output"`: the fingerprint of the pair files it wrote.
    pub details: serde_json::Value,
}

impl Plan {
    /// The steps to run for `steps`, in order: the pairs first (every method step reads
    /// them), each step once, and each network followed by its seeds step when the plan
    /// has more than one seed. Nothing for no steps.
    pub fn expand(&self, steps: &[Step]) -> Vec<Step> {
        if steps.is_empty() {
            return Vec::new();
        }
        let mut out = vec![Step::Pairs];
        // The ensembles average what the networks' and presets' steps leave: after all of
        // them, in this order.
        let ensembles: Vec<Step> = [Step::PresetEnsemble, Step::Ensemble]
            .into_iter()
            .filter(|e| steps.contains(e))
            .collect();
        for step in steps {
            if out.contains(step) || ensembles.contains(step) {
                continue;
            }
            out.push(*step);
            if let Step::Method(m) = step {
                if self.seeds > 1 && m.family() == Family::Network {
                    out.push(Step::Seeds(*m));
                }
            }
        }
        out.extend(ensembles);
        out
    }

    /// The steps a run takes when none are named: every step, the presets' and their
    /// ensemble only when [`Plan::presets`] says so.
    pub fn default_steps(&self) -> Vec<Step> {
        Step::all()
            .into_iter()
            .filter(|s| self.presets || !matches!(s, Step::Preset(_) | Step::PresetEnsemble))
            .collect()
    }

    /// The training seeds of a preset's step: the plan's, at least [`PRESET_SEEDS`].
    pub fn preset_seeds(&self) -> Vec<u64> {
        self.seeds_from(self.seeds.max(PRESET_SEEDS))
    }

    /// `n` training seeds from the plan's: `seed`, `seed + 1`, ...
    fn seeds_from(&self, n: usize) -> Vec<u64> {
        (0..n as u64).map(|k| self.seed.wrapping_add(k)).collect()
    }

    /// The members of the presets' ensemble: each preset's run directories over its
    /// seeds, the presets in [`Preset::ALL`]'s order.
    pub fn preset_ensemble_dirs(&self) -> Vec<PathBuf> {
        Preset::ALL
            .into_iter()
            .flat_map(|p| {
                self.preset_seeds()
                    .into_iter()
                    .map(move |seed| self.preset_run_dir(p, seed))
            })
            .collect()
    }

    /// The run directory of `preset` trained with `seed`: `runs/<preset>.seed<seed>`.
    pub fn preset_run_dir(&self, preset: Preset, seed: u64) -> PathBuf {
        self.seed_dir(preset.name(), seed)
    }

    /// `runs/<name>.seed<seed>`: a run of another seed than a network step's own.
    fn seed_dir(&self, name: &str, seed: u64) -> PathBuf {
        self.work().join("runs").join(format!("{name}.seed{seed}"))
    }

    /// The fit of `preset` trained with `seed`: the preset's recipe on the plan's device.
    fn preset_spec(&self, preset: Preset, seed: u64) -> FitSpec {
        let mut spec = preset.spec(seed);
        if let FitSpec::Network(n) = &mut spec {
            n.config.device = self.budget.device;
        }
        spec
    }

    /// The budget a preset's step runs under: the preset's recipe, with the device and
    /// the caps on pairs of its network's step (the descriptor network's own share of
    /// training pairs included). What the record says the step trained with.
    fn preset_budget(&self, preset: Preset) -> Budget {
        let spec = self.preset_spec(preset, self.seed);
        let mut b = self.budget.for_method(spec.method());
        if let FitSpec::Network(n) = &spec {
            network_settings!(to_budget, b, n.config);
        }
        b
    }

    /// The training seeds of each network, the plan's own first.
    pub fn training_seeds(&self) -> Vec<u64> {
        self.seeds_from(self.seeds.max(1))
    }

    fn work(&self) -> PathBuf {
        self.out.join(WORK_DIR)
    }
    /// Where split `split`'s pair files are, relative to the report folder.
    fn pairs_rel(split: &str) -> PathBuf {
        Path::new(WORK_DIR).join("pairs").join(split)
    }
    fn pairs_dir(&self, split: &str) -> PathBuf {
        self.out.join(Self::pairs_rel(split))
    }
    /// The run directory of `method`'s step.
    pub fn run_dir(&self, method: Method) -> PathBuf {
        self.work().join("runs").join(method.name())
    }
    /// The run directory of `method` trained with `seed`: the method's own for the plan's
    /// seed, `runs/<method>.seed<seed>` for the others.
    pub fn seed_run_dir(&self, method: Method, seed: u64) -> PathBuf {
        if seed == self.seed {
            self.run_dir(method)
        } else {
            self.seed_dir(method.name(), seed)
        }
    }
    pub fn record_path(&self, step: &Step) -> PathBuf {
        self.out
            .join(STEPS_DIR)
            .join(format!("{}.json", step.label()))
    }
    fn options(&self) -> EvalOptions {
        EvalOptions {
            seed: self.seed,
            ..EvalOptions::default()
        }
    }
    fn pair_files(&self) -> Vec<PathBuf> {
        ["train", "val", "test"]
            .iter()
            .map(|side| self.pairs_dir("d").join(format!("{side}.pairs")))
            .chain(std::iter::once(self.pairs_dir("s").join("test.pairs")))
            .collect()
    }

    fn read_pairs(&self, split: &str, side: &str, max: Option<usize>) -> Result<PairSet> {
        let path = self.pairs_dir(split).join(format!("{side}.pairs"));
        let set = format::read(&path)?;
        Ok(match max {
            Some(m) => set.sample(m, self.seed)?,
            None => set,
        })
    }

    /// The settings a step of `method` is made under: its budget, as JSON.
    pub(crate) fn method_settings(&self, method: Method) -> Result<serde_json::Value> {
        to_json(&self.budget.for_method(method))
    }

    /// The inputs `step` would be made from now. For a method step, `None` while the pair
    /// files are missing; for a seeds step, also while its network's own weights are (they
    /// are part of its fingerprint, and the seeds list part of its settings).
    pub fn inputs(&self, step: &Step) -> Result<Option<StepInputs>> {
        Ok(Some(match step {
            Step::Pairs => StepInputs {
                fingerprint: fingerprint::of_tree(&self.data)?,
                seed: self.seed,
                settings: to_json(&self.pairs)?,
            },
            Step::Method(m) => {
                let Some(fingerprint) = fingerprint_present(&self.pair_files())? else {
                    return Ok(None);
                };
                StepInputs {
                    fingerprint,
                    seed: self.seed,
                    settings: self.method_settings(*m)?,
                }
            }
            Step::PresetEnsemble => {
                // Only presets whose step is finished and current: runs left by a killed
                // or stale step are not this plan's.
                if !self.all_current(Preset::ALL.map(Step::Preset))? {
                    return Ok(None);
                }
                // A retrained member (its weights, or its step's record) makes it stale.
                let dirs = self.preset_ensemble_dirs();
                let mut files = self.pair_files();
                files.extend(
                    dirs.iter()
                        .map(|d| d.join(sonarmatch_nets::run_dir::WEIGHTS_FILE)),
                );
                files.extend(Preset::ALL.map(|p| self.record_path(&Step::Preset(p))));
                let Some(fingerprint) = fingerprint_present(&files)? else {
                    return Ok(None);
                };
                let members: Vec<String> = dirs.iter().map(|d| relative_label(self, d)).collect();
                StepInputs {
                    fingerprint,
                    seed: self.seed,
                    settings: serde_json::json!({
                        "members": members,
                        "max_test_pairs": self.budget.max_test_pairs,
                    }),
                }
            }
            Step::Ensemble => {
                // Only networks whose own step is finished and current: a run left by a
                // killed or stale step is not this plan's.
                if !self.all_current(Method::of_family(Family::Network).map(Step::Method))? {
                    return Ok(None);
                }
                // A retrained member (weights, and its record: the descriptor network's
                // decision distance is written after its weights) makes the ensemble stale.
                let mut files = self.pair_files();
                for m in Method::of_family(Family::Network) {
                    files.push(self.run_dir(m).join(sonarmatch_nets::run_dir::WEIGHTS_FILE));
                    files.push(self.record_path(&Step::Method(m)));
                }
                let Some(fingerprint) = fingerprint_present(&files)? else {
                    return Ok(None);
                };
                let members = network_names();
                StepInputs {
                    fingerprint,
                    seed: self.seed,
                    settings: serde_json::json!({
                        "budget": to_json(&self.budget)?,
                        "members": members,
                    }),
                }
            }
            Step::Preset(p) => {
                let Some(fingerprint) = fingerprint_present(&self.pair_files())? else {
                    return Ok(None);
                };
                let b = self.preset_budget(*p);
                // The recipe as trained (the seed aside: the seeds list holds them), so
                // that a preset changed in the code is redone.
                let FitSpec::Network(spec) = self.preset_spec(*p, 0) else {
                    return Err(Error::Reproduce(format!(
                        "preset {}: not a network",
                        p.name()
                    )));
                };
                let recipe = recipe_json(&spec.config)?;
                StepInputs {
                    fingerprint,
                    seed: self.seed,
                    settings: serde_json::json!({
                        "preset": p.name(),
                        "recipe": recipe,
                        "max_train_pairs": b.max_train_pairs,
                        "max_val_pairs": b.max_val_pairs,
                        "max_test_pairs": b.max_test_pairs,
                        "seeds": self.preset_seeds(),
                    }),
                }
            }
            Step::Seeds(m) => {
                // The ensemble includes the network's own run: only beside its current
                // record (its run as measured), and a retrained one makes it stale.
                if !self.all_current([Step::Method(*m)])? {
                    return Ok(None);
                }
                let mut files = self.pair_files();
                files.push(
                    self.run_dir(*m)
                        .join(sonarmatch_nets::run_dir::WEIGHTS_FILE),
                );
                let Some(fingerprint) = fingerprint_present(&files)? else {
                    return Ok(None);
                };
                StepInputs {
                    fingerprint,
                    seed: self.seed,
                    settings: serde_json::json!({
                        "budget": to_json(&self.budget.for_method(*m))?,
                        "seeds": self.training_seeds(),
                    }),
                }
            }
        }))
    }
}

/// The fingerprint of `files`, or `None` while one of them is missing.
fn fingerprint_present(files: &[PathBuf]) -> Result<Option<String>> {
    if files.iter().any(|f| !f.is_file()) {
        return Ok(None);
    }
    let refs: Vec<&Path> = files.iter().map(PathBuf::as_path).collect();
    Ok(Some(fingerprint::of_files(&refs)?))
}

/// A preset's training config as its step records it: the model's input, tower, pair
/// features and loss left out while they are the whole patches, the paper's four stages,
/// the concatenation and the paper's loss, as records written before the settings existed have it (burn's `Config` derive
/// writes every field), so that they stay current.
fn recipe_json(config: &sonarmatch_nets::TrainingConfig) -> Result<serde_json::Value> {
    let mut recipe = to_json(config)?;
    if let Some(serde_json::Value::Object(model)) = recipe.get_mut("model") {
        if config.model.input == Input::Whole {
            model.remove("input");
        }
        if config.model.stages == Stages::Four5x5 {
            model.remove("stages");
        }
        if config.model.pair_features == PairFeatures::Concat {
            model.remove("pair_features");
        }
    }
    if config.loss == Loss::Paper {
        if let serde_json::Value::Object(fields) = &mut recipe {
            fields.remove("loss");
        }
    }
    Ok(recipe)
}

fn to_json<T: Serialize>(value: &T) -> Result<serde_json::Value> {
    serde_json::to_value(value)
        .map_err(|e| Error::Reproduce(format!("cannot record the step's inputs: {e}")))
}

impl Plan {
    /// `step`'s record, if there is one: refused, naming the file, when it is another
    /// step's.
    pub fn read_step_record(&self, step: &Step) -> Result<Option<StepRecord>> {
        let path = self.record_path(step);
        let record = read_record(&path)?;
        if let Some(r) = &record {
            if r.step != step.label() {
                return Err(Error::Reproduce(format!(
                    "{}: the record of step {:?}, not of {:?}; delete it to redo the step",
                    path.display(),
                    r.step,
                    step.label()
                )));
            }
        }
        Ok(record)
    }
}

/// Reads a finished step's record, if there is one.
pub fn read_record(path: &Path) -> Result<Option<StepRecord>> {
    if !path.is_file() {
        return Ok(None);
    }
    let bytes = io::read_bytes(path)?;
    let record = serde_json::from_slice(&bytes).map_err(|e| {
        Error::Reproduce(format!(
            "{}: not a step record ({e}); delete it to redo the step",
            path.display()
        ))
    })?;
    Ok(Some(record))
}

/// Thins a curve to at most `max` points, keeping both ends, so records stay small.
fn thin(roc: &RocCurve, max: usize) -> RocCurve {
    let n = roc.fpr.len();
    if n <= max || max < 2 {
        return roc.clone();
    }
    let pick: Vec<usize> = (0..max).map(|i| i * (n - 1) / (max - 1)).collect();
    RocCurve {
        fpr: pick.iter().map(|&i| roc.fpr[i]).collect(),
        tpr: pick.iter().map(|&i| roc.tpr[i]).collect(),
        thresholds: pick.iter().map(|&i| roc.thresholds[i]).collect(),
    }
}

/// Scores `set` with `scorer` and evaluates the scores, which come back too (for
/// [`kept_scores`]).
fn evaluate(
    scorer: &dyn Scorer,
    set: &PairSet,
    plan: &Plan,
    reporter: &dyn Reporter,
) -> Result<(Evaluation, eval::by_class::ByClass, Vec<f32>)> {
    let scores = eval::score_pairs(scorer, set, &plan.options(), reporter)?;
    let (e, by_class) = evaluate_scored(&scorer.name(), &scores, set, scorer.threshold(), plan)?;
    Ok((e, by_class, scores))
}

/// The step's evaluation of `scores` (of `set`, by the scorer named `name`): as
/// [`eval::evaluate_scored_by_class`], with the ROC curve thinned for the record.
fn evaluate_scored(
    name: &str,
    scores: &[f32],
    set: &PairSet,
    threshold: f32,
    plan: &Plan,
) -> Result<(Evaluation, eval::by_class::ByClass)> {
    let (mut e, by_class) =
        eval::evaluate_scored_by_class(name, scores, set, threshold, &plan.options())?;
    e.roc = thin(&e.roc, MAX_ROC_POINTS);
    Ok((e, by_class))
}

/// The ensemble of `members` (run directories `dirs`, named `labels` in errors)
/// evaluated on each of `sets` (split key, pairs). Each member's scores of a set are its
/// kept ones ([`kept_scores`]) where they are current, and scored now otherwise; the
/// ensemble's are their mean ([`Ensemble::mean_of`]), as the ensemble would score.
fn evaluate_ensemble(
    plan: &Plan,
    members: Vec<Box<dyn Scorer>>,
    dirs: &[PathBuf],
    labels: &[String],
    sets: &[(&str, &PairSet)],
    reporter: &dyn Reporter,
) -> Result<Vec<(Evaluation, eval::by_class::ByClass)>> {
    if dirs.len() != members.len() {
        return Err(Error::Reproduce(format!(
            "an ensemble of {} members given {} run directories",
            members.len(),
            dirs.len()
        )));
    }
    // The ensemble first: it refuses members on another scale before anything is scored.
    let ensemble = Ensemble::new(members, labels)?;
    let prints: Vec<String> = sets
        .iter()
        .map(|(_, set)| kept_scores::of_pairs(set))
        .collect();
    let mut per_set: Vec<Vec<Vec<f32>>> = vec![Vec::new(); sets.len()];
    for (member, dir) in ensemble.members().iter().zip(dirs) {
        let kept = kept_scores::read(&plan.work(), dir, reporter)?;
        for (k, (key, set)) in sets.iter().enumerate() {
            let scores = match kept.as_ref().and_then(|t| t.of(key, &prints[k], set.len())) {
                Some(scores) => scores.to_vec(),
                None => eval::score_pairs(member.as_ref(), set, &plan.options(), reporter)?,
            };
            per_set[k].push(scores);
        }
    }
    let name = ensemble.name();
    sets.iter()
        .zip(per_set)
        .map(|((_, set), scores)| {
            evaluate_scored(
                &name,
                &Ensemble::mean_of(&scores)?,
                set,
                ensemble.threshold(),
                plan,
            )
        })
        .collect()
}

/// Whether a step's record can be kept, and if not, why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RecordState {
    /// No record yet.
    Missing,
    /// Made from the current inputs.
    Current,
    /// Made from other inputs: what changed.
    Stale(String),
}

/// Compares a record's inputs with the plan's.
pub fn record_state(record: Option<&StepRecord>, now: Option<&StepInputs>) -> RecordState {
    let Some(record) = record else {
        return RecordState::Missing;
    };
    let Some(then) = &record.inputs else {
        return RecordState::Stale("its record names no inputs (an older sonarmatch)".into());
    };
    let Some(now) = now else {
        return RecordState::Stale(if record.step == NETWORK_ENSEMBLE {
            "the pair files or a network's finished step are missing".into()
        } else if record.step == PRESET_ENSEMBLE {
            "the pair files, or a preset's finished and current step, are missing".into()
        } else {
            "the files it was made from are missing".into()
        });
    };
    let mut changed = Vec::new();
    let seeds = record.step.ends_with(SEEDS_SUFFIX);
    if then.fingerprint != now.fingerprint {
        changed.push(if record.step == PAIRS_STEP {
            "the data set's files"
        } else if record.step == NETWORK_ENSEMBLE {
            "the pair files or a network's run"
        } else if record.step == PRESET_ENSEMBLE {
            "the pair files or a preset's run"
        } else if seeds {
            "the pair files or the network's own weights"
        } else {
            "the pair files"
        });
    }
    if then.seed != now.seed {
        changed.push("the seed");
    }
    if then.settings != now.settings {
        changed.push(if record.step == PAIRS_STEP {
            "the pair parameters"
        } else if seeds {
            "the budget or the seeds"
        } else if Preset::from_name(&record.step).is_some() {
            "the preset's recipe, the caps on pairs or the seeds"
        } else if record.step == PRESET_ENSEMBLE {
            "the members or the cap on test pairs"
        } else {
            "the budget"
        });
    }
    if changed.is_empty() {
        if super::seeds::well_formed(record) {
            RecordState::Current
        } else {
            RecordState::Stale(
                "its record does not hold every seed's or member's figures its inputs name \
                 (cut short or edited by hand?)"
                    .into(),
            )
        }
    } else {
        RecordState::Stale(format!("{} changed", changed.join(" and ")))
    }
}

/// The seeds of a stale seeds or preset record whose runs are still this plan's: those it
/// names, where it differs from `now` in nothing but the list of seeds (the same pair files
/// and own weights, the same budget or recipe). Empty otherwise.
fn kept_seeds(record: Option<&StepRecord>, now: Option<&StepInputs>) -> Vec<u64> {
    let (Some(then), Some(now)) = (record.and_then(|r| r.inputs.as_ref()), now) else {
        return Vec::new();
    };
    let without_seeds = |settings: &serde_json::Value| {
        let mut s = settings.clone();
        if let Some(map) = s.as_object_mut() {
            map.remove("seeds");
        }
        s
    };
    if then.fingerprint != now.fingerprint
        || then.seed != now.seed
        || without_seeds(&then.settings) != without_seeds(&now.settings)
    {
        return Vec::new();
    }
    super::seeds::input_seeds(then).unwrap_or_default()
}

/// Why `record`, a finished record of `step`, no longer describes the run folders it
/// measured, if it does not: a folder whose files changed since (retrained, edited, swapped
/// with another or removed). Only records that keep their runs' fingerprints are checked
/// (records written before they did name none).
///
/// # Errors
/// None in practice: a folder that cannot be read counts as changed.
pub fn runs_changed(plan: &Plan, step: &Step, record: &StepRecord) -> Result<Option<String>> {
    Ok(changed_runs(plan, step, record).first().map(|(_, dir)| {
        format!(
            "its run {} changed since its figures were measured (retrained, edited, swapped \
             or removed)",
            relative_label(plan, dir)
        )
    }))
}

/// The runs of `record` (with their seeds, for a seeds or preset step) whose folders no
/// longer hash as they did when it was written; see [`runs_changed`].
fn changed_runs(plan: &Plan, step: &Step, record: &StepRecord) -> Vec<(Option<u64>, PathBuf)> {
    let print = |v: &serde_json::Value| v.get(RUN_PRINT).and_then(|p| p.as_str().map(String::from));
    let seeds = |dir: &dyn Fn(u64) -> PathBuf| -> Vec<(Option<u64>, PathBuf, String)> {
        record
            .details
            .get("seeds")
            .and_then(serde_json::Value::as_array)
            .map(|runs| {
                runs.iter()
                    .filter_map(|r| {
                        let seed = r.get("seed")?.as_u64()?;
                        Some((Some(seed), dir(seed), print(r)?))
                    })
                    .collect()
            })
            .unwrap_or_default()
    };
    let runs = match step {
        Step::Method(m) if m.family() == Family::Network => print(&record.details)
            .map(|p| vec![(None, plan.run_dir(*m), p)])
            .unwrap_or_default(),
        Step::Seeds(m) => seeds(&|seed| plan.seed_run_dir(*m, seed)),
        Step::Preset(p) => seeds(&|seed| plan.preset_run_dir(*p, seed)),
        _ => Vec::new(),
    };
    runs.into_iter()
        .filter(|(_, dir, then)| {
            let now = dir
                .is_dir()
                .then(|| fingerprint::of_tree(dir).ok())
                .flatten();
            now.as_deref() != Some(then.as_str())
        })
        .map(|(seed, dir, _)| (seed, dir))
        .collect()
}

impl Plan {
    /// `step`'s record, the plan's inputs for it, and whether the one is current for the
    /// other: [`record_state`], and a current record whose run folders changed since
    /// ([`runs_changed`]) stale.
    pub fn step_state(
        &self,
        step: &Step,
    ) -> Result<(Option<StepRecord>, Option<StepInputs>, RecordState)> {
        let inputs = self.inputs(step)?;
        let record = self.read_step_record(step)?;
        let mut state = record_state(record.as_ref(), inputs.as_ref());
        if let (RecordState::Current, Some(r)) = (&state, &record) {
            if let Some(why) = runs_changed(self, step, r)? {
                state = RecordState::Stale(why);
            }
        }
        state = self.pairs_written(step, state);
        Ok((record, inputs, state))
    }

    /// `state` of `step`, or stale for a current pairs record whose pair files are gone.
    /// The pairs step is made from the data, so its record stays current when what it
    /// wrote is gone (a report folder copied without its work folder, as the committed one
    /// is), and every later step would stop on the missing files. Made again, the pairs are
    /// the same (seeded); the later steps' records, fingerprinted by the pair files'
    /// contents, are then current again where their own runs are there too.
    pub(crate) fn pairs_written(&self, step: &Step, state: RecordState) -> RecordState {
        if *step == Step::Pairs
            && state == RecordState::Current
            && self.pair_files().iter().any(|f| !f.is_file())
        {
            RecordState::Stale("its pair files are missing".into())
        } else {
            state
        }
    }

    /// Whether every one of `steps` has a finished, current record ([`Plan::step_state`]):
    /// what a step built on their runs (an ensemble, a network's other seeds) waits for.
    fn all_current(&self, steps: impl IntoIterator<Item = Step>) -> Result<bool> {
        for step in steps {
            if self.step_state(&step)?.2 != RecordState::Current {
                return Ok(false);
            }
        }
        Ok(true)
    }
}

/// The error of a step that cannot be made now: what is missing, and which steps make it.
fn missing_inputs(step: &Step) -> Error {
    Error::Reproduce(match step {
        Step::Seeds(m) => format!(
            "{}: the pair files or {m}'s own run are missing; run the pairs and {m} steps \
             first",
            step.label()
        ),
        Step::Ensemble => format!(
            "{}: the pair files, or a network's finished step of this budget, are missing; \
             run the pairs step and every network's ({}) first",
            step.label(),
            network_names().join(", ")
        ),
        Step::PresetEnsemble => format!(
            "{}: the pair files, or a preset's finished and current step, are missing; run \
             the pairs step and every preset's ({}) first",
            step.label(),
            Preset::ALL.map(Preset::name).join(", ")
        ),
        _ => format!(
            "{}: the pair files are missing; run the pairs step first",
            step.label()
        ),
    })
}

/// Runs `step` unless a record made from the same inputs exists; returns its record and
/// whether it was kept. A record made from other inputs is redone (a network's stale run
/// directory is removed first, so that it is not resumed).
pub fn run_step(plan: &Plan, step: &Step, reporter: &dyn Reporter) -> Result<(StepRecord, bool)> {
    let path = plan.record_path(step);
    let (record, inputs, state) = plan.step_state(step)?;
    // A step that cannot be made now (its pair files or the runs it builds on are missing)
    // fails before anything is removed: its record (stale, then, where there is one) stays
    // for the run that has them (the committed report's ensembles, in a folder without its
    // weights).
    let Some(inputs) = inputs else {
        return Err(missing_inputs(step));
    };
    match state {
        RecordState::Current => {
            if let Some(record) = record {
                return Ok((record, true));
            }
        }
        RecordState::Stale(why) => {
            reporter.warn(&format!("{}: {why}; redoing it", step.label()));
            // The old record goes before its runs change: a redo killed midway must not
            // leave it to be kept, later, beside runs it no longer describes.
            std::fs::remove_file(&path).map_err(|e| sonarmatch_core::Error::io(&path, e))?;
            // A seed's run stays where only the list of seeds changed (`--seeds 3` then 5):
            // the same pairs and recipe trained it, and the redo resumes it (a finished run
            // is only re-finished) instead of training it again; one whose folder changed
            // since it was measured is retrained.
            let moved: Vec<Option<u64>> = record
                .as_ref()
                .map(|r| {
                    changed_runs(plan, step, r)
                        .into_iter()
                        .map(|(s, _)| s)
                        .collect()
                })
                .unwrap_or_default();
            let kept: Vec<u64> = kept_seeds(record.as_ref(), Some(&inputs))
                .into_iter()
                .filter(|s| !moved.contains(&Some(*s)))
                .collect();
            match step {
                Step::Method(m) => remove_dir(&plan.run_dir(*m))?,
                Step::Seeds(m) => {
                    for seed in plan.training_seeds().into_iter().skip(1) {
                        if !kept.contains(&seed) {
                            remove_dir(&plan.seed_run_dir(*m, seed))?;
                        }
                    }
                }
                Step::Preset(p) => {
                    for seed in plan.preset_seeds() {
                        if !kept.contains(&seed) {
                            remove_dir(&plan.preset_run_dir(*p, seed))?;
                        }
                    }
                }
                Step::Pairs | Step::PresetEnsemble | Step::Ensemble => {}
            }
        }
        RecordState::Missing => {}
    }
    let started = Instant::now();
    let (d, s, details) = match step {
        Step::Pairs => (None, None, make_pairs(plan, reporter)?),
        Step::Method(method) => method_step(plan, *method, reporter)?,
        Step::Seeds(method) => seeds_step(plan, *method, reporter)?,
        Step::Preset(preset) => preset_step(plan, *preset, reporter)?,
        Step::PresetEnsemble => {
            ensemble_of(plan, plan.preset_ensemble_dirs(), PRESET_ENSEMBLE, reporter)?
        }
        Step::Ensemble => ensemble_step(plan, reporter)?,
    };
    let record = StepRecord {
        step: step.label(),
        inputs: Some(inputs),
        seconds: started.elapsed().as_secs_f64(),
        budget: match step {
            Step::Method(m) | Step::Seeds(m) => plan.budget.for_method(*m),
            Step::Preset(p) => plan.preset_budget(*p),
            Step::Pairs | Step::PresetEnsemble | Step::Ensemble => plan.budget.clone(),
        },
        d,
        s,
        details,
    };
    io::write_json_atomic(&path, &record)?;
    Ok((record, false))
}

/// Removes a run directory a stale step left (one of the plan's own).
fn remove_dir(dir: &Path) -> Result<()> {
    if dir.is_dir() {
        std::fs::remove_dir_all(dir).map_err(|e| sonarmatch_core::Error::io(dir, e))?;
    }
    Ok(())
}

type StepOutput = (Option<Evaluation>, Option<Evaluation>, serde_json::Value);

fn make_pairs(plan: &Plan, reporter: &dyn Reporter) -> Result<serde_json::Value> {
    let (dataset, report) = Dataset::load(&plan.data, reporter)?;
    for w in &report.warnings {
        reporter.warn(w);
    }
    let mut counts = serde_json::Map::new();
    for split in [SplitKind::D, SplitKind::S] {
        let params = PairParams {
            split,
            seed: plan.seed,
            ..plan.pairs.clone()
        }
        .check()?;
        let (sets, warnings) = make_from_frames(&dataset, &params, reporter)?;
        for w in &warnings {
            reporter.warn(w);
        }
        let key = if split == SplitKind::D { "d" } else { "s" };
        for (side, set) in &sets {
            format::write(set, &plan.pairs_dir(key).join(format!("{side}.pairs")))?;
            counts.insert(format!("{key}/{side}"), set.len().into());
        }
    }
    let files = plan.pair_files();
    let refs: Vec<&Path> = files.iter().map(PathBuf::as_path).collect();
    Ok(serde_json::json!({
        "frames": dataset.frames.len(),
        "pairs": counts,
        "params": plan.pairs,
        "output": fingerprint::of_files(&refs)?,
    }))
}

/// The value at `pointer` in a run's saved config as a `T`: `absent` where the config has
/// none (a run written before the setting existed), `None` where it holds something that
/// is not a `T`.
fn saved_or<T: serde::de::DeserializeOwned>(
    saved: &serde_json::Value,
    pointer: &str,
    absent: T,
) -> Option<T> {
    saved
        .pointer(pointer)
        .map_or(Some(absent), |v| serde_json::from_value(v.clone()).ok())
}

/// Removes `dir` when it holds a network run made under other epochs, patience, swap
/// batching, test views, collapse restarts, hard-negative weight, dropout, initialisation,
/// width, batch normalisation and its statistics, input, tower, augmentation, weight
/// average, learning-rate schedule, loss or swapped pairs than `spec`'s,
/// or fed other data than `fingerprint` (the
/// [`sonarmatch_nets::training::data_fingerprint`] of the pairs it would be fed now,
/// another training-pair cap's sample for one): a run left by a killed step of another
/// budget, which resuming would count as this budget's or refuse. A resume checks the
/// rest of the settings itself, and refuses.
fn remove_other_budget_run(dir: &Path, spec: &FitSpec, fingerprint: Option<&str>) -> Result<()> {
    let FitSpec::Network(n) = spec else {
        return Ok(());
    };
    let path = dir.join(sonarmatch_nets::run_dir::CONFIG_FILE);
    if !path.is_file() {
        return Ok(());
    }
    let saved: serde_json::Value = serde_json::from_slice(&io::read_bytes(&path)?)
        .map_err(|e| Error::Reproduce(format!("{}: not a run's config ({e})", path.display())))?;
    // An unknown batching is another budget's too.
    let architecture = n.config.model.architecture;
    let saved_together = SwapBatching::of_saved_config(&saved)
        .ok()
        .map(|b| b.together_for(architecture));
    let same = saved.get("epochs").and_then(serde_json::Value::as_u64)
        == Some(n.config.epochs as u64)
        && saved.get("patience").and_then(serde_json::Value::as_u64)
            == n.config.patience.map(|p| p as u64)
        && saved_together == Some(n.config.data.swap_batching.together_for(architecture))
        // Runs written before the setting existed scored plain; an unknown value is another
        // budget's too.
        && saved_or(&saved, "/test_views", TestViews::Plain) == Some(n.config.test_views)
        // Runs written before restarts existed allowed none.
        && saved_or(&saved, "/collapse_restarts", 0u32) == Some(n.config.collapse_restarts)
        // Runs written before the weight existed weighed every pair 1.
        && saved_or(&saved, "/hard_negative_weight", PAPER_HARD_NEGATIVE_WEIGHT)
            == Some(n.config.hard_negative_weight)
        // (Every run's model records its dropout; a record without one is read as the
        // paper's, as a run's config is.)
        && saved_or(&saved, "/model/dropout", sonarmatch_nets::model::DROPOUT)
            == Some(n.config.model.dropout)
        // Runs written before these settings existed started from burn's weights, saw
        // their patches as they are and kept their last weights; an unknown value is
        // another budget's too.
        && saved_or(&saved, "/model/init", Init::Default) == Some(n.config.model.init)
        // Nor had they a width or batch normalisation: width 1, none.
        && saved_or(&saved, "/model/width", 1usize) == Some(n.config.model.width)
        && saved_or(&saved, "/model/batch_norm", false) == Some(n.config.model.batch_norm)
        // Nor another input than the whole patches.
        && saved_or(&saved, "/model/input", Input::Whole) == Some(n.config.model.input)
        // Nor another tower than the paper's four stages.
        && saved_or(&saved, "/model/stages", Stages::Four5x5) == Some(n.config.model.stages)
        // Nor another combination of the branch outputs than the paper's concatenation.
        && saved_or(&saved, "/model/pair_features", PairFeatures::Concat)
            == Some(n.config.model.pair_features)
        && saved_or(&saved, "/data/augment", AugmentConfig::none())
            == Some(n.config.data.augment.clone())
        && saved_or(&saved, "/weight_average", None) == Some(n.config.weight_average)
        // Runs written before the schedule existed trained at a constant rate.
        && saved_or(&saved, "/lr_schedule", LrSchedule::Constant) == Some(n.config.lr_schedule)
        // And kept burn's running normalisation statistics, with the paper's loss, on
        // every pair and its swapped copy.
        && saved_or(&saved, "/norm_statistics", NormStatistics::Running)
            == Some(n.config.norm_statistics)
        && saved_or(&saved, "/loss", Loss::Paper) == Some(n.config.loss)
        && saved_or(&saved, "/data/swap_pairs", true) == Some(n.config.data.swap_pairs);
    // Runs written before the fingerprint existed have none to compare.
    let saved_print = saved
        .pointer("/data/fingerprint")
        .and_then(serde_json::Value::as_str);
    let same_data = match (saved_print, fingerprint) {
        (Some(then), Some(now)) => then == now,
        _ => true,
    };
    if !same || !same_data {
        remove_dir(dir)?;
    }
    Ok(())
}

/// Fits `method` under the plan's budget, trained with `seed`, into `dir`: a run of this
/// budget left there by a killed step is resumed, one of another budget redone.
fn fit(
    plan: &Plan,
    method: Method,
    seed: u64,
    dir: &Path,
    data: &FitData<'_>,
    reporter: &dyn Reporter,
) -> Result<sonarmatch_core::fit::FitReport> {
    fit_into(fit_spec(plan, method, seed), dir, data, reporter)
}

/// Fits `spec` into `dir`: a run of the same settings left there by a killed step is
/// resumed, one of other settings removed and redone.
fn fit_into(
    mut spec: FitSpec,
    dir: &Path,
    data: &FitData<'_>,
    reporter: &dyn Reporter,
) -> Result<sonarmatch_core::fit::FitReport> {
    // Only a run left behind has a fingerprint to compare (hashing every pair costs a pass).
    let fingerprint = match (&spec, data.val) {
        (FitSpec::Network(n), Some(val))
            if dir.join(sonarmatch_nets::run_dir::CONFIG_FILE).is_file() =>
        {
            Some(sonarmatch_nets::training::data_fingerprint(
                data.train,
                val,
                n.config.data.swap_pairs,
            ))
        }
        _ => None,
    };
    remove_other_budget_run(dir, &spec, fingerprint.as_deref())?;
    // A run killed mid-training left a checkpoint of these settings: continue it.
    if let FitSpec::Network(n) = &mut spec {
        n.options.resume = dir.join(sonarmatch_nets::run_dir::CONFIG_FILE).is_file();
    }
    spec.check()?.fit(data, dir, reporter)
}

/// Each network-training setting of a [`Budget`] and its place in a network's training
/// config, listed once for both directions: `to_config` ([`fit_spec`]: a network step trains
/// with the budget's settings) and `to_budget` ([`Plan::preset_budget`]: a preset's record
/// says what it trained with). A setting added to the budget is added here, and so to both.
/// (The device is the budget's in both and set apart.)
macro_rules! network_settings {
    ($dir:ident, $b:expr, $c:expr) => {
        network_settings!(@$dir, $b.epochs, $c.epochs);
        network_settings!(@$dir, $b.batch_size, $c.batch_size);
        network_settings!(@$dir, $b.learning_rate, $c.learning_rate);
        network_settings!(@$dir, $b.patience, $c.patience);
        network_settings!(@$dir, $b.test_views, $c.test_views);
        network_settings!(@$dir, $b.init, $c.model.init);
        network_settings!(@$dir, $b.swap_batching, $c.data.swap_batching);
        network_settings!(@$dir, $b.augment, $c.data.augment);
        network_settings!(@$dir, $b.weight_average, $c.weight_average);
        network_settings!(@$dir, $b.collapse_restarts, $c.collapse_restarts);
        network_settings!(@$dir, $b.hard_negative_weight, $c.hard_negative_weight);
        network_settings!(@$dir, $b.dropout, $c.model.dropout);
        network_settings!(@$dir, $b.batch_norm, $c.model.batch_norm);
        network_settings!(@$dir, $b.norm_statistics, $c.norm_statistics);
    };
    (@to_config, $b:expr, $c:expr) => {
        #[allow(clippy::clone_on_copy)]
        {
            $c = $b.clone();
        }
    };
    (@to_budget, $b:expr, $c:expr) => {
        #[allow(clippy::clone_on_copy)]
        {
            $b = $c.clone();
        }
    };
}
use network_settings;

/// The fit of `method` under the plan's budget, trained with `seed`.
fn fit_spec(plan: &Plan, method: Method, seed: u64) -> FitSpec {
    let mut spec = FitSpec::defaults(method, seed);
    if let FitSpec::Network(n) = &mut spec {
        let b = &plan.budget.for_method(method);
        n.config.device = b.device;
        network_settings!(to_config, b, n.config);
    }
    spec
}

fn method_step(plan: &Plan, method: Method, reporter: &dyn Reporter) -> Result<StepOutput> {
    let b = &plan.budget.for_method(method);
    let val_cap = match method.family() {
        // The threshold search scores every validation pair once per grid point.
        Family::Keypoint => Some(
            b.max_val_pairs
                .unwrap_or(b.keypoint_tuning_pairs)
                .min(b.keypoint_tuning_pairs),
        ),
        _ => b.max_val_pairs,
    };
    let val = plan.read_pairs("d", "val", val_cap)?;
    // Keypoint matchers learn nothing from training pairs (their fit reads only the
    // validation pairs), so the training file is not read for them.
    let train = match method.family() {
        Family::Keypoint => None,
        _ => Some(plan.read_pairs("d", "train", b.max_train_pairs)?),
    };
    let train_path = Plan::pairs_rel("d").join("train.pairs");
    let val_path = Plan::pairs_rel("d").join("val.pairs");
    let data = FitData {
        train: train.as_ref().unwrap_or(&val),
        val: Some(&val),
        train_path: Some(&train_path),
        val_path: Some(&val_path),
    };
    let dir = plan.run_dir(method);
    let report = fit(plan, method, plan.seed, &dir, &data, reporter)?;
    // The run as it is loaded, for the scores kept below.
    let print = match method.family() {
        Family::Network => run_print(&dir, reporter),
        _ => None,
    };
    let scorer = crate::load::load_on(&dir, b.device)?;
    let d_test = plan.read_pairs("d", "test", b.max_test_pairs)?;
    let mut details = report.details;
    // The run folder as its figures were measured ([`runs_changed`] checks it later).
    if let (Some(print), Some(map)) = (&print, details.as_object_mut()) {
        map.insert(RUN_PRINT.into(), print.clone().into());
    }
    if method.family() == Family::Keypoint {
        let matcher = keypoints::fit::load(&dir)?;
        let patches: Vec<&sonarmatch_core::Patch> = d_test.patches.iter().collect();
        let per_patch = keypoints::keypoints_per_patch(&matcher, &patches)?;
        if let Some(map) = details.as_object_mut() {
            map.insert("keypoints_per_test_patch".into(), per_patch.into());
        }
    }
    let (d, d_by_class, d_scores) = evaluate(scorer.as_ref(), &d_test, plan, reporter)?;
    if let Some(map) = details.as_object_mut() {
        // Which test classes and which ordered pairings of them the method fails on.
        map.insert("by_class_d".into(), to_json(&d_by_class)?);
    }
    // The paper evaluates only the networks on split S.
    let s_test = if method.family() == Family::Network {
        Some(plan.read_pairs("s", "test", b.max_test_pairs)?)
    } else {
        None
    };
    let s = match &s_test {
        Some(set) => {
            let (s, _, s_scores) = evaluate(scorer.as_ref(), set, plan, reporter)?;
            // The networks' ensemble averages these scores rather than scoring again.
            keep_scores(
                plan,
                &dir,
                print.as_deref(),
                &[("d", &d_test, &d_scores), ("s", set, &s_scores)],
                reporter,
            );
            Some(s)
        }
        None => None,
    };
    // Retrieval is beyond the paper: a failure there (a test set too small to give any
    // query a positive) is recorded and reported, and keeps the step's paper figures.
    let retrieval = match retrieval(method, &dir, b.device, &d_test, s_test.as_ref(), reporter) {
        Ok(r) => r,
        Err(e) => {
            reporter.warn(&format!("{method}: retrieval not measured: {e}"));
            Some(serde_json::json!({ "error": e.to_string() }))
        }
    };
    if let (Some(retrieval), Some(map)) = (retrieval, details.as_object_mut()) {
        map.insert("retrieval".into(), retrieval);
    }
    Ok((Some(d), s, details))
}

/// The pairs a seeds or preset step trains, validates and tests on, under the caps of `b`.
struct SeedSets {
    train: PairSet,
    val: PairSet,
    d_test: PairSet,
    s_test: PairSet,
}

/// The runs of a seeds or preset step: each one's scorer, run directory and label (the
/// ensemble's members), and the record's entry of each one it trained.
#[derive(Default)]
struct SeedRuns {
    members: Vec<Box<dyn Scorer>>,
    dirs: Vec<PathBuf>,
    labels: Vec<String>,
    trained: Vec<serde_json::Value>,
}

/// One run a seeds or preset step trains: its seed, its fit and its run directory.
type SeedFit = (u64, FitSpec, PathBuf);

impl SeedSets {
    fn read(plan: &Plan, b: &Budget) -> Result<SeedSets> {
        Ok(SeedSets {
            train: plan.read_pairs("d", "train", b.max_train_pairs)?,
            val: plan.read_pairs("d", "val", b.max_val_pairs)?,
            d_test: plan.read_pairs("d", "test", b.max_test_pairs)?,
            s_test: plan.read_pairs("s", "test", b.max_test_pairs)?,
        })
    }

    /// Fits one run on these pairs, evaluates it on D and S (its test scores kept for the
    /// ensembles) and adds it to `runs`.
    fn fit_seed(
        &self,
        plan: &Plan,
        (seed, spec, dir): SeedFit,
        device: DeviceKind,
        runs: &mut SeedRuns,
        reporter: &dyn Reporter,
    ) -> Result<()> {
        let train_path = Plan::pairs_rel("d").join("train.pairs");
        let val_path = Plan::pairs_rel("d").join("val.pairs");
        let data = FitData {
            train: &self.train,
            val: Some(&self.val),
            train_path: Some(&train_path),
            val_path: Some(&val_path),
        };
        let report = fit_into(spec, &dir, &data, reporter)?;
        let print = run_print(&dir, reporter);
        let scorer = crate::load::load_on(&dir, device)?;
        let (d, _, d_scores) = evaluate(scorer.as_ref(), &self.d_test, plan, reporter)?;
        let (s, _, s_scores) = evaluate(scorer.as_ref(), &self.s_test, plan, reporter)?;
        keep_scores(
            plan,
            &dir,
            print.as_deref(),
            &[
                ("d", &self.d_test, &d_scores),
                ("s", &self.s_test, &s_scores),
            ],
            reporter,
        );
        runs.trained.push(serde_json::json!({
            "seed": seed,
            RUN_PRINT: print,
            "val_auc": report.val_auc,
            "d_auc": d.auc,
            "d_auc_ci": d.auc_ci,
            "s_auc": s.auc,
            "seconds": report.seconds,
        }));
        runs.members.push(scorer);
        runs.labels.push(relative_label(plan, &dir));
        runs.dirs.push(dir);
        Ok(())
    }

    /// Each of `fits` through [`SeedSets::fit_seed`], after the runs already in `runs`,
    /// then the ensemble of them all on D and S.
    fn fit_all(
        &self,
        plan: &Plan,
        fits: impl IntoIterator<Item = SeedFit>,
        device: DeviceKind,
        mut runs: SeedRuns,
        reporter: &dyn Reporter,
    ) -> Result<(Evaluation, Evaluation, SeedRuns)> {
        for fit in fits {
            self.fit_seed(plan, fit, device, &mut runs, reporter)?;
        }
        let members = std::mem::take(&mut runs.members);
        let [(d, _), (s, _)] = evaluate_ensemble_on_d_and_s(
            plan,
            members,
            &runs.dirs,
            &runs.labels,
            &self.d_test,
            &self.s_test,
            reporter,
        )?;
        Ok((d, s, runs))
    }
}

/// A network's other training seeds and the ensemble of all of them; see [`Step::Seeds`].
fn seeds_step(plan: &Plan, method: Method, reporter: &dyn Reporter) -> Result<StepOutput> {
    let b = &plan.budget.for_method(method);
    let sets = SeedSets::read(plan, b)?;
    let own = plan.run_dir(method);
    let runs = SeedRuns {
        members: vec![crate::load::load_on(&own, b.device)?],
        labels: vec![relative_label(plan, &own)],
        dirs: vec![own],
        trained: Vec::new(),
    };
    let fits = plan.training_seeds().into_iter().skip(1).map(|seed| {
        let dir = plan.seed_run_dir(method, seed);
        (seed, fit_spec(plan, method, seed), dir)
    });
    let (d, s, runs) = sets.fit_all(plan, fits, b.device, runs, reporter)?;
    Ok((
        Some(d),
        Some(s),
        serde_json::json!({ "seeds": runs.trained, "members": runs.labels }),
    ))
}

/// A preset over its seeds and the ensemble of them; see [`Step::Preset`]. The record's
/// D and S figures are the ensemble's, its details each seed's.
fn preset_step(plan: &Plan, preset: Preset, reporter: &dyn Reporter) -> Result<StepOutput> {
    let b = &plan.preset_budget(preset);
    let sets = SeedSets::read(plan, b)?;
    let fits = plan.preset_seeds().into_iter().map(|seed| {
        let dir = plan.preset_run_dir(preset, seed);
        (seed, plan.preset_spec(preset, seed), dir)
    });
    let (d, s, runs) = sets.fit_all(plan, fits, b.device, SeedRuns::default(), reporter)?;
    Ok((
        Some(d),
        Some(s),
        serde_json::json!({
            "preset": preset.name(),
            "network": preset.spec(plan.seed).method().name(),
            "seeds": runs.trained,
            "members": runs.labels,
        }),
    ))
}

/// [`evaluate_ensemble`] on the test pairs of D and S, in that order.
fn evaluate_ensemble_on_d_and_s(
    plan: &Plan,
    members: Vec<Box<dyn Scorer>>,
    dirs: &[PathBuf],
    labels: &[String],
    d_test: &PairSet,
    s_test: &PairSet,
    reporter: &dyn Reporter,
) -> Result<[(Evaluation, eval::by_class::ByClass); 2]> {
    let sets = [("d", d_test), ("s", s_test)];
    let both = evaluate_ensemble(plan, members, dirs, labels, &sets, reporter)?;
    <[_; 2]>::try_from(both).map_err(|got| {
        Error::Reproduce(format!(
            "an ensemble evaluated on {} pair sets of 2",
            got.len()
        ))
    })
}

/// [`fingerprint::of_tree`] of the run directory `dir` of a network about to be loaded to
/// score its test pairs, for [`keep_scores`]; `None` (and a warning) where it cannot be
/// taken, which only means its scores are not kept.
fn run_print(dir: &Path, reporter: &dyn Reporter) -> Option<String> {
    match fingerprint::of_tree(dir) {
        Ok(print) => Some(print),
        Err(e) => {
            reporter.warn(&format!("test scores not kept for the ensembles: {e}"));
            None
        }
    }
}

/// Keeps a network's test scores for the ensembles ([`kept_scores::keep`]). A failure is
/// a warning: the step's own figures stand, and an ensemble then scores the pairs again.
fn keep_scores(
    plan: &Plan,
    dir: &Path,
    print: Option<&str>,
    splits: &[(&str, &PairSet, &[f32])],
    reporter: &dyn Reporter,
) {
    let Some(print) = print else { return };
    if let Err(e) = kept_scores::keep(&plan.work(), dir, print, splits) {
        reporter.warn(&format!(
            "{}: test scores not kept for the ensembles ({e}); an ensemble will score the \
             test pairs again",
            kept_scores::path(&plan.work(), dir).display()
        ));
    }
}

/// The networks' ensemble; see [`Step::Ensemble`]. Each member's scores of the test pairs
/// are those its own step kept, or scored now as its run says (the descriptor network
/// mirrored under the quick budget), on the same capped samples as its own step.
fn ensemble_step(plan: &Plan, reporter: &dyn Reporter) -> Result<StepOutput> {
    let dirs = Method::of_family(Family::Network)
        .map(|m| plan.run_dir(m))
        .collect();
    ensemble_of(plan, dirs, NETWORK_ENSEMBLE, reporter)
}

/// The runs in `dirs` as one ensemble on the test pairs of D and S, the figures named
/// `name`: [`Step::Ensemble`]'s and [`Step::PresetEnsemble`]'s work.
fn ensemble_of(
    plan: &Plan,
    dirs: Vec<PathBuf>,
    name: &str,
    reporter: &dyn Reporter,
) -> Result<StepOutput> {
    let mut members = Vec::new();
    let mut labels = Vec::new();
    for dir in &dirs {
        members.push(crate::load::load_on(dir, plan.budget.device)?);
        labels.push(relative_label(plan, dir));
    }
    let d_test = plan.read_pairs("d", "test", plan.budget.max_test_pairs)?;
    let s_test = plan.read_pairs("s", "test", plan.budget.max_test_pairs)?;
    let [(mut d, d_by_class), (mut s, _)] =
        evaluate_ensemble_on_d_and_s(plan, members, &dirs, &labels, &d_test, &s_test, reporter)?;
    // The members are in the record; tables and the terminal name the row as the step.
    d.scorer = name.to_string();
    s.scorer = name.to_string();
    Ok((
        Some(d),
        Some(s),
        serde_json::json!({ "members": labels, "by_class_d": to_json(&d_by_class)? }),
    ))
}

/// The networks' names, in the registry's order: the ensemble's members.
fn network_names() -> Vec<&'static str> {
    Method::of_family(Family::Network)
        .map(Method::name)
        .collect()
}

/// `dir` relative to the report folder, as records name run directories.
fn relative_label(plan: &Plan, dir: &Path) -> String {
    dir.strip_prefix(&plan.out)
        .unwrap_or(dir)
        .display()
        .to_string()
}

/// Retrieval on the test patches (not in the paper: its future work) for the methods with
/// a descriptor of one patch: the siamese networks, and SIFT as the mean of its
/// descriptors. `None` for the others.
fn retrieval(
    method: Method,
    dir: &Path,
    device: DeviceKind,
    d_test: &PairSet,
    s_test: Option<&PairSet>,
    reporter: &dyn Reporter,
) -> Result<Option<serde_json::Value>> {
    use sonarmatch_core::descriptors::{self, Describer};
    use sonarmatch_core::retrieval::metrics;
    let describer: Box<dyn Describer> = match method.family() {
        Family::Network => {
            match crate::load::network_describer(sonarmatch_nets::Matcher::load_on(dir, device)?) {
                Some(describer) => describer,
                None => return Ok(None),
            }
        }
        Family::Keypoint if method == Method::Sift => {
            Box::new(keypoints::MeanDescriptor::new(keypoints::fit::load(dir)?)?)
        }
        _ => return Ok(None),
    };
    let mut out = serde_json::Map::new();
    out.insert("model".into(), describer.model().name.into());
    for (split, set) in [("d", Some(d_test)), ("s", s_test)] {
        let Some(set) = set else { continue };
        let patches: Vec<&sonarmatch_core::Patch> = set.patches.iter().collect();
        let described = descriptors::embed(
            describer.as_ref(),
            &patches,
            set.patch_info.clone(),
            serde_json::Value::Null,
            reporter,
        )?;
        out.insert(split.into(), to_json(&metrics::evaluate(&described)?)?);
    }
    Ok(Some(out.into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_descriptor_network_takes_its_own_share_and_the_others_keep_their_record() {
        let quick = Budget::quick();
        let descriptor = quick.for_method(Method::SiameseDescriptor);
        assert_eq!(descriptor.max_train_pairs, Some(6000));
        assert_eq!(descriptor.descriptor_train_pairs, None);
        assert_eq!(descriptor.test_views, TestViews::Mirrored);
        assert_eq!(descriptor.descriptor_test_views, None);
        let other = quick.for_method(Method::TwoChanClass);
        assert_eq!(other.max_train_pairs, Some(2500));
        assert_eq!(other.test_views, TestViews::Plain);
        // What a step of another method records is what it recorded before the share
        // existed: the field is left out.
        let json = serde_json::to_value(&other).unwrap();
        assert!(json.get("descriptor_train_pairs").is_none(), "{json}");
        assert!(json.get("test_views").is_none(), "{json}");
        assert!(json.get("descriptor_test_views").is_none(), "{json}");
        assert!(serde_json::to_value(&quick)
            .unwrap()
            .get("descriptor_train_pairs")
            .is_some());
        // Without a share, every method runs under the budget as it is.
        let full = Budget::full();
        assert_eq!(full.for_method(Method::SiameseDescriptor), full);
        assert_eq!(full.for_method(Method::Sift), full);
        // The networks' own settings do not reach a classic method's record.
        let mut tuned = Budget::quick();
        tuned.dropout = 0.25;
        tuned.hard_negative_weight = 3.0;
        tuned.weight_average = Some(0.99);
        for m in [Method::Sift, Method::RfClass] {
            let b = tuned.for_method(m);
            assert_eq!(b, Budget::quick().for_method(m));
            assert_eq!(b.dropout, sonarmatch_nets::model::DROPOUT);
            assert_eq!(b.init, Init::Default);
            assert_eq!(b.collapse_restarts, 0);
            assert_eq!(b.epochs, 2, "records keep the epochs as before");
        }
        assert_eq!(tuned.for_method(Method::TwoChanClass).dropout, 0.25);
    }

    fn network(epochs: usize, patience: Option<usize>) -> FitSpec {
        let mut spec = FitSpec::defaults(Method::TwoChanClass, 1);
        if let FitSpec::Network(n) = &mut spec {
            n.config.epochs = epochs;
            n.config.patience = patience;
        }
        spec
    }

    #[test]
    fn a_run_of_other_dropout_or_hard_negative_weight_is_removed() {
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        let write = |config: serde_json::Value| {
            std::fs::create_dir_all(&run).unwrap();
            std::fs::write(run.join("config.json"), config.to_string()).unwrap();
        };
        let spec = |dropout: f64, weight: f64| {
            let mut spec = network(5, None);
            if let FitSpec::Network(n) = &mut spec {
                n.config.model.dropout = dropout;
                n.config.hard_negative_weight = weight;
            }
            spec
        };
        // A run written before the weight existed weighed every pair 1, at dropout 0.5.
        write(serde_json::json!({"epochs": 5, "model": {"dropout": 0.5}}));
        remove_other_budget_run(&run, &spec(0.5, 1.0), None).unwrap();
        assert!(run.is_dir(), "the same recipe is kept, to be resumed");
        remove_other_budget_run(&run, &spec(0.5, 1.5), None).unwrap();
        assert!(!run.exists(), "another weight: redone");
        write(
            serde_json::json!({"epochs": 5, "model": {"dropout": 0.0}, "hard_negative_weight": 1.5}),
        );
        remove_other_budget_run(&run, &spec(0.0, 1.5), None).unwrap();
        assert!(run.is_dir(), "the same recipe is kept");
        remove_other_budget_run(&run, &spec(0.5, 1.5), None).unwrap();
        assert!(!run.exists(), "another dropout: redone");
    }

    #[test]
    fn a_run_of_other_init_augmentation_or_weight_average_is_removed() {
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        let write = |config: serde_json::Value| {
            std::fs::create_dir_all(&run).unwrap();
            std::fs::write(run.join("config.json"), config.to_string()).unwrap();
        };
        let spec = |init: Init, shift: usize, average: Option<f64>| {
            let mut spec = network(5, None);
            if let FitSpec::Network(n) = &mut spec {
                n.config.model.init = init;
                n.config.data.augment.shift = shift;
                n.config.weight_average = average;
            }
            spec
        };
        // A run written before the three settings existed: burn's weights, no
        // augmentation, its last weights kept.
        let old = serde_json::json!({"epochs": 5, "model": {"dropout": 0.5}});
        for (other, what) in [
            (spec(Init::Glorot, 0, None), "another init"),
            (spec(Init::Default, 4, None), "another augmentation"),
            (spec(Init::Default, 0, Some(0.998)), "a weight average"),
        ] {
            write(old.clone());
            remove_other_budget_run(&run, &spec(Init::Default, 0, None), None).unwrap();
            assert!(run.is_dir(), "the same recipe is kept, to be resumed");
            remove_other_budget_run(&run, &other, None).unwrap();
            assert!(!run.exists(), "{what}: redone");
        }
        // One that records them is kept by the same recipe only.
        write(serde_json::json!({
            "epochs": 5,
            "model": {"dropout": 0.5, "init": "glorot"},
            "data": {"augment": {"flip": false, "shift": 4, "gain": 0.0}},
            "weight_average": 0.998,
        }));
        remove_other_budget_run(&run, &spec(Init::Glorot, 4, Some(0.998)), None).unwrap();
        assert!(run.is_dir(), "the same recipe is kept");
        remove_other_budget_run(&run, &spec(Init::Glorot, 4, Some(0.99)), None).unwrap();
        assert!(!run.exists(), "another decay: redone");
        // A central-surround run is another network's; one that records the whole input
        // is the plan's.
        for (input, kept) in [("whole", true), ("central-surround", false)] {
            write(serde_json::json!({"epochs": 5, "model": {"dropout": 0.5, "input": input}}));
            remove_other_budget_run(&run, &spec(Init::Default, 0, None), None).unwrap();
            assert_eq!(run.is_dir(), kept, "input {input}");
        }
        // So are a run of the five-stage tower, one trained with the hinge loss and one
        // trained without swapped pairs; each recording the paper's is the plan's.
        for (config, kept) in [
            (serde_json::json!({"model": {"stages": "four-5x5"}}), true),
            (serde_json::json!({"model": {"stages": "five-3x3"}}), false),
            (serde_json::json!({"loss": "paper"}), true),
            (serde_json::json!({"loss": "hinge"}), false),
            (serde_json::json!({"data": {"swap_pairs": true}}), true),
            (serde_json::json!({"data": {"swap_pairs": false}}), false),
        ] {
            let mut saved = serde_json::json!({"epochs": 5, "model": {"dropout": 0.5}});
            for (key, value) in config.as_object().unwrap() {
                match (saved.get_mut(key), value) {
                    (Some(serde_json::Value::Object(m)), serde_json::Value::Object(v)) => {
                        m.extend(v.clone())
                    }
                    _ => saved[key] = value.clone(),
                }
            }
            write(saved);
            remove_other_budget_run(&run, &spec(Init::Default, 0, None), None).unwrap();
            assert_eq!(run.is_dir(), kept, "{config}");
        }
        // A cosine run (one trained by hand into the folder) is another schedule's; a run
        // without the key trained at a constant rate, the plan's.
        write(serde_json::json!({"epochs": 5, "model": {"dropout": 0.5}, "lr_schedule": "cosine"}));
        remove_other_budget_run(&run, &spec(Init::Default, 0, None), None).unwrap();
        assert!(!run.exists(), "another schedule: redone");
        // Likewise recomputed normalisation statistics; burn's running ones, written or
        // not, are the plan's.
        for (statistics, kept) in [("running", true), ("recomputed", false)] {
            write(serde_json::json!({"epochs": 5, "model": {"dropout": 0.5},
                "norm_statistics": statistics}));
            remove_other_budget_run(&run, &spec(Init::Default, 0, None), None).unwrap();
            assert_eq!(run.is_dir(), kept, "{statistics}");
        }
    }

    #[test]
    fn a_run_of_other_epochs_or_patience_is_removed_and_one_of_these_kept() {
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        let write = |epochs: u64, patience: Option<u64>| {
            std::fs::create_dir_all(&run).unwrap();
            let config = serde_json::json!({"epochs": epochs, "patience": patience});
            std::fs::write(run.join("config.json"), config.to_string()).unwrap();
        };
        write(5, None);
        remove_other_budget_run(&run, &network(5, None), None).unwrap();
        assert!(run.is_dir(), "the same budget is kept, to be resumed");
        remove_other_budget_run(&run, &network(2, None), None).unwrap();
        assert!(!run.exists(), "other epochs: redone");
        write(5, Some(2));
        remove_other_budget_run(&run, &network(5, None), None).unwrap();
        assert!(!run.exists(), "other patience: redone");
        // No run yet, or not a network: nothing to do.
        remove_other_budget_run(&run, &network(5, None), None).unwrap();
        remove_other_budget_run(tmp.path(), &FitSpec::defaults(Method::Sift, 1), None).unwrap();
        assert!(tmp.path().is_dir());
        // A config that is not JSON is an error naming it, not a silent removal.
        std::fs::create_dir_all(&run).unwrap();
        std::fs::write(run.join("config.json"), "not json").unwrap();
        let e = remove_other_budget_run(&run, &network(5, None), None).unwrap_err();
        assert!(e.to_string().contains("config.json"), "{e}");
    }

    #[test]
    fn a_run_scored_with_other_test_views_is_redone() {
        // A descriptor run left by a killed step that scored plain, before the quick budget
        // mirrored it: resuming it would be refused for its test views, so it is redone.
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        let write = |views: Option<&str>| {
            std::fs::create_dir_all(&run).unwrap();
            let mut config = serde_json::json!({"epochs": 5, "patience": null, "data": {}});
            if let Some(v) = views {
                config["test_views"] = v.into();
            }
            std::fs::write(run.join("config.json"), config.to_string()).unwrap();
        };
        let mut mirrored = network(5, None);
        if let FitSpec::Network(n) = &mut mirrored {
            n.config.test_views = TestViews::Mirrored;
        }
        write(Some("mirrored"));
        remove_other_budget_run(&run, &mirrored, None).unwrap();
        assert!(run.is_dir(), "the same views: kept, to be resumed");
        write(None);
        remove_other_budget_run(&run, &network(5, None), None).unwrap();
        assert!(run.is_dir(), "no views recorded: plain, as the spec");
        remove_other_budget_run(&run, &mirrored, None).unwrap();
        assert!(!run.exists(), "plain run, mirrored spec: redone");
        write(Some("sideways"));
        remove_other_budget_run(&run, &network(5, None), None).unwrap();
        assert!(!run.exists(), "unknown views: redone");
    }

    #[test]
    fn a_run_fed_other_pairs_is_redone_and_one_fed_these_kept() {
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        let write = |fingerprint: Option<&str>| {
            std::fs::create_dir_all(&run).unwrap();
            let mut config = serde_json::json!({"epochs": 5, "patience": null, "data": {}});
            if let Some(f) = fingerprint {
                config["data"]["fingerprint"] = f.into();
            }
            std::fs::write(run.join("config.json"), config.to_string()).unwrap();
        };
        write(Some("aaaa"));
        remove_other_budget_run(&run, &network(5, None), Some("aaaa")).unwrap();
        assert!(run.is_dir(), "the same pairs: kept, to be resumed");
        // A killed run of another training-pair cap: its sample is other pairs.
        remove_other_budget_run(&run, &network(5, None), Some("bbbb")).unwrap();
        assert!(!run.exists(), "other pairs: redone");
        // A run from before fingerprints, or no fingerprint to compare: kept.
        write(None);
        remove_other_budget_run(&run, &network(5, None), Some("bbbb")).unwrap();
        assert!(run.is_dir());
        write(Some("aaaa"));
        remove_other_budget_run(&run, &network(5, None), None).unwrap();
        assert!(run.is_dir());
    }

    #[test]
    fn a_run_whose_swaps_were_batched_otherwise_for_its_network_is_redone() {
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run");
        let write = |batching: Option<&str>| {
            std::fs::create_dir_all(&run).unwrap();
            let mut config = serde_json::json!({"epochs": 5, "patience": null, "data": {}});
            if let Some(b) = batching {
                config["data"]["swap_batching"] = b.into();
            }
            std::fs::write(run.join("config.json"), config.to_string()).unwrap();
        };
        let spec = |method: Method, batching: SwapBatching| {
            let mut spec = FitSpec::defaults(method, 1);
            if let FitSpec::Network(n) = &mut spec {
                n.config.epochs = 5;
                n.config.data.swap_batching = batching;
            }
            spec
        };
        // Written before the setting existed: apart, which siamese-together is for
        // two-chan-class, so kept; for siamese-class it is not, so redone.
        write(None);
        remove_other_budget_run(
            &run,
            &spec(Method::TwoChanClass, SwapBatching::SiameseTogether),
            None,
        )
        .unwrap();
        assert!(run.is_dir());
        remove_other_budget_run(
            &run,
            &spec(Method::SiameseClass, SwapBatching::SiameseTogether),
            None,
        )
        .unwrap();
        assert!(!run.exists());
        write(Some("together"));
        remove_other_budget_run(
            &run,
            &spec(Method::SiameseClass, SwapBatching::SiameseTogether),
            None,
        )
        .unwrap();
        assert!(run.is_dir());
        write(Some("sideways"));
        remove_other_budget_run(&run, &spec(Method::SiameseClass, SwapBatching::Apart), None)
            .unwrap();
        assert!(!run.exists(), "an unknown batching is another budget's");
    }

    #[test]
    fn budgets_record_swap_batching_only_when_not_apart() {
        let full = serde_json::to_value(Budget::full()).unwrap();
        assert!(full.get("swap_batching").is_none(), "{full}");
        let quick = serde_json::to_value(Budget::quick()).unwrap();
        assert_eq!(quick["swap_batching"], "siamese-together");
        // A record written before the field existed reads as apart.
        let mut old = full;
        old.as_object_mut().unwrap().remove("swap_batching");
        let read: Budget = serde_json::from_value(old).unwrap();
        assert_eq!(read, Budget::full());
    }

    #[test]
    fn expand_puts_the_pairs_first_and_seeds_after_their_network() {
        let plan = |seeds| Plan {
            data: PathBuf::from("data"),
            out: PathBuf::from("out"),
            seed: 7,
            budget: Budget::quick(),
            pairs: PairParams::watertank(SplitKind::D, 7),
            paper_columns: PaperColumns::Reference,
            seeds,
            presets: false,
        };
        let asked = [
            Step::Method(Method::Sift),
            Step::Method(Method::TwoChanClass),
        ];
        assert_eq!(
            plan(1).expand(&asked),
            [Step::Pairs, asked[0], asked[1]].to_vec()
        );
        assert_eq!(
            plan(3).expand(&asked),
            [
                Step::Pairs,
                asked[0],
                asked[1],
                Step::Seeds(Method::TwoChanClass)
            ]
            .to_vec()
        );
        assert!(plan(3).expand(&[]).is_empty());
        assert_eq!(plan(3).training_seeds(), [7, 8, 9]);
        assert_eq!(
            plan(3).seed_run_dir(Method::TwoChanClass, 8),
            Path::new("out/work/runs/two-chan-class.seed8")
        );
        assert_eq!(
            plan(3).seed_run_dir(Method::TwoChanClass, 7),
            plan(3).run_dir(Method::TwoChanClass)
        );
        assert_eq!(
            Step::Seeds(Method::TwoChanClass).label(),
            "two-chan-class.seeds"
        );
        assert_eq!(Step::Seeds(Method::TwoChanClass).name(), "two-chan-class");
        // The networks' ensemble comes last, after every network's seeds and the presets,
        // and is selected by its own name.
        let all = plan(3).expand(&Step::all());
        assert_eq!(all.last(), Some(&Step::Ensemble));
        // The presets' ensemble after the presets.
        assert_eq!(
            all[all.len() - 4..],
            [
                Step::Preset(Preset::Best),
                Step::Preset(Preset::BestDescriptor),
                Step::PresetEnsemble,
                Step::Ensemble
            ]
        );
        assert_eq!(all[all.len() - 5], Step::Seeds(Method::SiameseDescriptor));
        assert_eq!(Step::parse("best-ensemble").unwrap(), Step::PresetEnsemble);
        assert_eq!(
            plan(1).expand(&[
                Step::Ensemble,
                Step::PresetEnsemble,
                Step::Preset(Preset::Best)
            ]),
            [
                Step::Pairs,
                Step::Preset(Preset::Best),
                Step::PresetEnsemble,
                Step::Ensemble
            ]
            .to_vec()
        );
        // Its members: each preset over its seeds, in Preset::ALL's order.
        assert_eq!(
            plan(1).preset_ensemble_dirs(),
            [
                "out/work/runs/best.seed7",
                "out/work/runs/best.seed8",
                "out/work/runs/best.seed9",
                "out/work/runs/best-descriptor.seed7",
                "out/work/runs/best-descriptor.seed8",
                "out/work/runs/best-descriptor.seed9"
            ]
            .map(PathBuf::from)
        );
        // The preset trains at least three seeds, the plan's first, each in its own folder.
        assert_eq!(plan(1).preset_seeds(), [7, 8, 9]);
        assert_eq!(plan(4).preset_seeds(), [7, 8, 9, 10]);
        assert_eq!(
            plan(1).preset_run_dir(Preset::Best, 7),
            Path::new("out/work/runs/best.seed7")
        );
        assert_eq!(Step::parse("best").unwrap(), Step::Preset(Preset::Best));
        // Only a plan that says so runs the presets by default.
        for step in [
            Step::Preset(Preset::Best),
            Step::Preset(Preset::BestDescriptor),
            Step::PresetEnsemble,
        ] {
            assert!(!plan(1).default_steps().contains(&step), "{step:?}");
        }
        let with = Plan {
            presets: true,
            ..plan(1)
        };
        assert_eq!(with.default_steps(), Step::all());
        // Asked for before a network, it still comes after it.
        assert_eq!(
            plan(1).expand(&[Step::Ensemble, asked[1]]),
            [Step::Pairs, asked[1], Step::Ensemble].to_vec()
        );
        assert_eq!(Step::parse("network-ensemble").unwrap(), Step::Ensemble);
        assert_eq!(Step::Ensemble.label(), "network-ensemble");
    }

    /// A quick-budget plan of seed 7 over `root/data`, reporting into `root/out`.
    fn quick_plan(root: &std::path::Path) -> Plan {
        Plan {
            data: root.join("data"),
            out: root.join("out"),
            seed: 7,
            budget: Budget::quick(),
            pairs: PairParams::watertank(SplitKind::D, 7),
            paper_columns: PaperColumns::Reference,
            seeds: 1,
            presets: false,
        }
    }

    /// An evaluation of no pairs at AUC 0.9, for records of finished steps.
    fn some_evaluation() -> Evaluation {
        serde_json::from_value(serde_json::json!({
            "scorer": "x", "pairs": 0, "positives": 0, "threshold": 0.5, "auc": 0.9,
            "auc_ci": [0.9, 0.9], "bootstrap_resamples": 0, "bootstrap_seed": 0,
            "fpr95": 0.5, "accuracy": 0.5, "mean_accuracy": null, "per_kind": {},
            "per_kind_pairs": {}
        }))
        .unwrap()
    }

    /// The record of `p`'s step finished under `plan`: every seed's figures and the
    /// ensemble's, as `preset_step` writes them.
    fn preset_record(plan: &Plan, p: Preset) -> StepRecord {
        let step = Step::Preset(p);
        let seeds: Vec<serde_json::Value> = plan
            .preset_seeds()
            .iter()
            .map(|s| serde_json::json!({"seed": s, "d_auc": 0.9, "s_auc": 0.9}))
            .collect();
        StepRecord {
            step: step.label(),
            inputs: plan.inputs(&step).unwrap(),
            seconds: 1.0,
            budget: plan.preset_budget(p),
            d: Some(some_evaluation()),
            s: Some(some_evaluation()),
            details: serde_json::json!({"preset": p.name(), "network": "x", "seeds": seeds}),
        }
    }

    /// Stands a file in for each of `plan`'s pair files: enough for the steps' inputs to
    /// exist (their fingerprints), not to be read as pairs.
    fn write_placeholder_pairs(plan: &Plan) {
        for f in plan.pair_files() {
            std::fs::create_dir_all(f.parent().unwrap()).unwrap();
            std::fs::write(&f, "pairs").unwrap();
        }
    }

    #[test]
    fn a_record_whose_run_folders_changed_is_stale() {
        let dir = tempfile::tempdir().unwrap();
        let plan = quick_plan(dir.path());
        write_placeholder_pairs(&plan);
        let mut record = preset_record(&plan, Preset::Best);
        for (entry, seed) in record.details["seeds"]
            .as_array_mut()
            .unwrap()
            .iter_mut()
            .zip(plan.preset_seeds())
        {
            let run = plan.preset_run_dir(Preset::Best, seed);
            std::fs::create_dir_all(&run).unwrap();
            std::fs::write(run.join("model.bpk"), format!("weights {seed}")).unwrap();
            entry[RUN_PRINT] = fingerprint::of_tree(&run).unwrap().into();
        }
        let step = Step::Preset(Preset::Best);
        io::write_json_atomic(&plan.record_path(&step), &record).unwrap();
        assert_eq!(plan.step_state(&step).unwrap().2, RecordState::Current);
        let stale = |seed: u64| {
            RecordState::Stale(format!(
                "its run work/runs/best.seed{seed} changed since its figures were measured \
                 (retrained, edited, swapped or removed)"
            ))
        };
        // Another seed's weights copied in: stale, naming the run.
        let run8 = plan.preset_run_dir(Preset::Best, 8);
        std::fs::write(run8.join("model.bpk"), "weights 9").unwrap();
        assert_eq!(plan.step_state(&step).unwrap().2, stale(8));
        std::fs::write(run8.join("model.bpk"), "weights 8").unwrap();
        assert_eq!(plan.step_state(&step).unwrap().2, RecordState::Current);
        // A file added (or a config edited), or the folder removed: stale too.
        std::fs::write(run8.join("config.json"), "{}").unwrap();
        assert_eq!(plan.step_state(&step).unwrap().2, stale(8));
        std::fs::remove_dir_all(plan.preset_run_dir(Preset::Best, 7)).unwrap();
        assert_eq!(plan.step_state(&step).unwrap().2, stale(7));
        // A record that names no prints (made before they were kept) is not checked.
        for entry in record.details["seeds"].as_array_mut().unwrap() {
            entry.as_object_mut().unwrap().remove(RUN_PRINT);
        }
        io::write_json_atomic(&plan.record_path(&step), &record).unwrap();
        assert_eq!(plan.step_state(&step).unwrap().2, RecordState::Current);
    }

    #[test]
    fn only_a_change_of_seeds_keeps_the_seeds_runs() {
        let inputs = |fingerprint: &str, seeds: &[u64], epochs: usize| StepInputs {
            fingerprint: fingerprint.into(),
            seed: 42,
            settings: serde_json::json!({"budget": {"epochs": epochs}, "seeds": seeds}),
        };
        let record = |i: StepInputs| StepRecord {
            step: "best".into(),
            inputs: Some(i),
            seconds: 1.0,
            budget: Budget::quick(),
            d: None,
            s: None,
            details: serde_json::json!({}),
        };
        let then = record(inputs("a", &[42, 43, 44], 1));
        // --seeds 3 then 4: the three runs are kept.
        assert_eq!(
            kept_seeds(Some(&then), Some(&inputs("a", &[42, 43, 44, 45], 1))),
            [42, 43, 44]
        );
        // The same inputs (a record redone because it was edited): every run kept.
        assert_eq!(
            kept_seeds(Some(&then), Some(&inputs("a", &[42, 43, 44], 1))),
            [42, 43, 44]
        );
        // Other pairs or another recipe: none.
        assert!(kept_seeds(Some(&then), Some(&inputs("b", &[42, 43, 44, 45], 1))).is_empty());
        assert!(kept_seeds(Some(&then), Some(&inputs("a", &[42, 43, 44, 45], 2))).is_empty());
        assert!(kept_seeds(None, Some(&inputs("a", &[42], 1))).is_empty());
        assert!(kept_seeds(Some(&then), None).is_empty());
    }

    /// The committed report's preset records hold the recipes the code trains today: a
    /// field added to a training config (written by default) would make both stale and
    /// retrain them (about 21 minutes on 2 cores) though nothing in them changed.
    #[test]
    fn the_committed_reports_preset_recipes_are_todays() {
        let dir = tempfile::tempdir().unwrap();
        let plan = quick_plan(dir.path());
        write_placeholder_pairs(&plan);
        for p in [Preset::Best, Preset::BestDescriptor] {
            let path = format!(
                "{}/../../docs/results/watertank/steps/{}.json",
                env!("CARGO_MANIFEST_DIR"),
                p.name()
            );
            let text = std::fs::read_to_string(&path).unwrap();
            let committed: serde_json::Value = serde_json::from_str(&text).unwrap();
            let now = plan.inputs(&Step::Preset(p)).unwrap().unwrap();
            assert_eq!(
                now.settings["recipe"], committed["inputs"]["settings"]["recipe"],
                "{path}"
            );
        }
    }

    #[test]
    fn a_presets_record_goes_stale_with_its_seeds_and_caps_not_with_the_budgets_training() {
        let dir = tempfile::tempdir().unwrap();
        let plan = quick_plan(dir.path());
        let step = Step::Preset(Preset::BestDescriptor);
        assert!(plan.inputs(&step).unwrap().is_none(), "no pair files yet");
        write_placeholder_pairs(&plan);
        let then = plan.inputs(&step).unwrap().unwrap();
        assert_eq!(then.settings["seeds"], serde_json::json!([7, 8, 9]));
        assert_eq!(then.settings["recipe"]["epochs"], 1);
        assert_eq!(then.settings["recipe"]["seed"], 0);
        // The whole patches, the only input the presets take, are left out of the record
        // (records written before the setting lack it, and stay current).
        assert_eq!(
            then.settings["recipe"]["model"]["architecture"],
            "siamese-descriptor"
        );
        assert!(then.settings["recipe"]["model"].get("input").is_none());
        // Nor the paper's tower and loss, for the same reason.
        assert!(then.settings["recipe"]["model"].get("stages").is_none());
        assert!(then.settings["recipe"].get("loss").is_none());
        // The quick budget's share of the descriptor network's training pairs.
        assert_eq!(then.settings["max_train_pairs"], 6000);
        let record = preset_record(&plan, Preset::BestDescriptor);
        assert_eq!(record.inputs.as_ref(), Some(&then));
        assert_eq!(
            record_state(Some(&record), Some(&then)),
            RecordState::Current
        );
        // A record whose seeds are not all there (cut short, or edited by hand) is redone.
        let mut cut = record.clone();
        cut.details["seeds"].as_array_mut().unwrap().pop();
        assert_eq!(
            record_state(Some(&cut), Some(&then)),
            RecordState::Stale(
                "its record does not hold every seed's or member's figures its inputs name \
                 (cut short or edited by hand?)"
                    .into()
            )
        );
        // The budget's training settings are not the preset's: the record stays current.
        let mut other = quick_plan(dir.path());
        other.budget.epochs = 9;
        other.budget.learning_rate = 0.5;
        other.budget.dropout = 0.25;
        let now = other.inputs(&step).unwrap();
        assert_eq!(
            record_state(Some(&record), now.as_ref()),
            RecordState::Current
        );
        assert_eq!(record.budget.epochs, 1);
        // The preset's own dropout (none for the descriptor recipe), not the budget's.
        assert_eq!(record.budget.dropout, 0.0);
        // More seeds, or another cap on pairs, make it stale, and say what changed.
        let stale = RecordState::Stale(
            "the preset's recipe, the caps on pairs or the seeds changed".into(),
        );
        let more = Plan {
            seeds: 4,
            ..quick_plan(dir.path())
        };
        assert_eq!(
            record_state(Some(&record), more.inputs(&step).unwrap().as_ref()),
            stale
        );
        let mut capped = quick_plan(dir.path());
        capped.budget.descriptor_train_pairs = Some(100);
        assert_eq!(
            record_state(Some(&record), capped.inputs(&step).unwrap().as_ref()),
            stale
        );
    }

    #[test]
    fn a_step_that_cannot_be_made_now_fails_and_keeps_its_record() {
        use sonarmatch_core::progress::Silent;
        let dir = tempfile::tempdir().unwrap();
        let plan = quick_plan(dir.path());
        // The networks' ensemble of a report folder without its work folder: no pair
        // files, no runs. Its record (whatever inputs it names) is not this run's to remove.
        let record = StepRecord {
            step: Step::Ensemble.label(),
            inputs: Some(StepInputs {
                fingerprint: "then".into(),
                seed: plan.seed,
                settings: serde_json::json!({}),
            }),
            seconds: 1.0,
            budget: plan.budget.clone(),
            d: None,
            s: None,
            details: serde_json::Value::Null,
        };
        let path = plan.record_path(&Step::Ensemble);
        io::write_json_atomic(&path, &record).unwrap();
        let e = run_step(&plan, &Step::Ensemble, &Silent)
            .unwrap_err()
            .to_string();
        assert!(e.contains("run the pairs step and every network's"), "{e}");
        assert!(path.is_file(), "the record was removed");
    }

    #[test]
    fn a_stale_record_is_gone_before_its_redo_and_another_steps_record_is_refused() {
        use sonarmatch_core::progress::Silent;
        let dir = tempfile::tempdir().unwrap();
        let plan = quick_plan(dir.path());
        // A data folder with nothing in it: its fingerprint exists, its pairs cannot.
        std::fs::create_dir_all(&plan.data).unwrap();
        let mut inputs = plan.inputs(&Step::Pairs).unwrap().unwrap();
        inputs.seed += 1;
        let record = StepRecord {
            step: Step::Pairs.label(),
            inputs: Some(inputs),
            seconds: 1.0,
            budget: plan.budget.clone(),
            d: None,
            s: None,
            details: serde_json::Value::Null,
        };
        let path = plan.record_path(&Step::Pairs);
        io::write_json_atomic(&path, &record).unwrap();
        // The redo fails (no frames); the stale record must not outlive its start, or a
        // later run with its old seed would keep it beside whatever the redo changed.
        assert!(run_step(&plan, &Step::Pairs, &Silent).is_err());
        assert!(!path.exists());
        // A record made from these very inputs is current only while its pair files are
        // there: a report folder without its work folder makes its pairs again.
        let mut record = record;
        record.inputs = plan.inputs(&Step::Pairs).unwrap();
        io::write_json_atomic(&path, &record).unwrap();
        assert_eq!(
            plan.step_state(&Step::Pairs).unwrap().2,
            RecordState::Stale("its pair files are missing".into())
        );
        write_placeholder_pairs(&plan);
        assert_eq!(
            plan.step_state(&Step::Pairs).unwrap().2,
            RecordState::Current
        );
        // A record under another step's name is refused, naming the file.
        let sift = Step::Method(Method::Sift);
        io::write_json_atomic(&plan.record_path(&sift), &record).unwrap();
        let e = plan.read_step_record(&sift).unwrap_err().to_string();
        assert!(
            e.contains("sift.json") && e.contains("the record of step \"pairs\""),
            "{e}"
        );
    }

    /// Scores every pair `0`, on the 0-1 scale: what a member scores when its kept
    /// scores are not used.
    struct Zero;

    impl Scorer for Zero {
        fn name(&self) -> String {
            "zero".into()
        }
        fn score(
            &self,
            _: &sonarmatch_core::Patch,
            _: &sonarmatch_core::Patch,
        ) -> sonarmatch_core::Result<f32> {
            Ok(0.0)
        }
        fn unit_scale(&self) -> bool {
            true
        }
    }

    #[test]
    fn an_ensemble_averages_kept_scores_while_they_are_current_and_scores_again_after() {
        use sonarmatch_core::pairs::{Pair, PairKind, PatchInfo};
        use sonarmatch_core::progress::Silent;
        let dir = tempfile::tempdir().unwrap();
        let plan = quick_plan(dir.path());
        let patch = |v: u8| {
            sonarmatch_core::Patch::from_pixels(vec![v; sonarmatch_core::PATCH_PIXELS]).unwrap()
        };
        let info = PatchInfo {
            source: "f.png".into(),
            class: Some("valve".into()),
            bbox: None,
            box_index: None,
        };
        let pair = |a, b, label, kind| Pair { a, b, label, kind };
        // Two matches, then two non-matches.
        let set = PairSet {
            patches: vec![patch(1), patch(2), patch(3)],
            patch_info: vec![info.clone(), info.clone(), info],
            pairs: vec![
                pair(0, 1, true, PairKind::ObjObjPos),
                pair(1, 2, true, PairKind::ObjObjPos),
                pair(0, 2, false, PairKind::ObjObjNeg),
                pair(2, 0, false, PairKind::ObjBgNeg),
            ],
            meta: serde_json::Value::Null,
        };
        let dirs = [
            plan.run_dir(Method::TwoChanClass),
            plan.run_dir(Method::TwoChanScore),
        ];
        // Kept: member 1 0.9, 0.8, 0.1, 0.2 and member 2 0.7, 0.6, 0.3, 0.4, whose means
        // 0.8, 0.7, 0.2, 0.3 decide every pair right at 0.5.
        let kept: [&[f32]; 2] = [&[0.9, 0.8, 0.1, 0.2], &[0.7, 0.6, 0.3, 0.4]];
        for (d, scores) in dirs.iter().zip(kept) {
            std::fs::create_dir_all(d).unwrap();
            std::fs::write(d.join("model.bpk"), "weights").unwrap();
            let print = fingerprint::of_tree(d).unwrap();
            kept_scores::keep(&plan.work(), d, &print, &[("d", &set, scores)]).unwrap();
        }
        let labels = ["a".to_string(), "b".to_string()];
        let members = || -> Vec<Box<dyn Scorer>> { vec![Box::new(Zero), Box::new(Zero)] };
        let run = || {
            evaluate_ensemble(&plan, members(), &dirs, &labels, &[("d", &set)], &Silent)
                .unwrap()
                .remove(0)
                .0
        };
        let e = run();
        assert_eq!(e.scorer, "ensemble(zero+zero)");
        assert_eq!((e.auc, e.accuracy), (1.0, 1.0));
        // Member 1 retrained: its kept scores are another run's, so it scores (0 each):
        // the means 0.35, 0.3, 0.15, 0.2 call every pair a non-match, half of them right.
        std::fs::write(dirs[0].join("model.bpk"), "other weights").unwrap();
        let e = run();
        assert_eq!(e.accuracy, 0.5);
        assert_eq!(e.auc, 1.0);
        // Another split key has no kept scores: both members score, every mean is 0.
        let s = evaluate_ensemble(&plan, members(), &dirs, &labels, &[("s", &set)], &Silent)
            .unwrap()
            .remove(0)
            .0;
        assert_eq!((s.auc, s.accuracy), (0.5, 0.5));
        // A run directory missing for a member is refused before anything is scored.
        assert!(evaluate_ensemble(
            &plan,
            members(),
            &dirs[..1],
            &labels,
            &[("d", &set)],
            &Silent
        )
        .is_err());
    }

    #[test]
    fn the_ensemble_waits_for_every_network_and_goes_stale_with_any() {
        let dir = tempfile::tempdir().unwrap();
        let plan = quick_plan(dir.path());
        for file in plan.pair_files() {
            std::fs::create_dir_all(file.parent().unwrap()).unwrap();
            std::fs::write(&file, "pairs").unwrap();
        }
        let weights = |m: Method| plan.run_dir(m).join(sonarmatch_nets::run_dir::WEIGHTS_FILE);
        // A network's finished step: its weights and a record of the plan's inputs.
        let finish = |m: Method| {
            std::fs::create_dir_all(plan.run_dir(m)).unwrap();
            std::fs::write(weights(m), "weights").unwrap();
            let step = Step::Method(m);
            let record = StepRecord {
                step: step.label(),
                inputs: plan.inputs(&step).unwrap(),
                seconds: 1.0,
                budget: plan.budget.for_method(m),
                d: None,
                s: None,
                details: serde_json::json!({}),
            };
            io::write_json_atomic(&plan.record_path(&step), &record).unwrap();
        };
        let networks: Vec<Method> = Method::of_family(Family::Network).collect();
        for m in &networks[..networks.len() - 1] {
            finish(*m);
        }
        // One network short: nothing to ensemble yet.
        assert!(plan.inputs(&Step::Ensemble).unwrap().is_none());
        let last = networks[networks.len() - 1];
        // Its weights without a record (a step killed after publishing an epoch): not yet.
        std::fs::create_dir_all(plan.run_dir(last)).unwrap();
        std::fs::write(weights(last), "weights").unwrap();
        assert!(plan.inputs(&Step::Ensemble).unwrap().is_none());
        finish(last);
        let then = plan.inputs(&Step::Ensemble).unwrap().unwrap();
        assert_eq!(
            then.settings["members"].as_array().unwrap().len(),
            networks.len()
        );
        // A retrained member changes the inputs.
        std::fs::write(weights(networks[0]), "other weights").unwrap();
        let now = plan.inputs(&Step::Ensemble).unwrap().unwrap();
        assert_ne!(then.fingerprint, now.fingerprint);
        let record = StepRecord {
            step: Step::Ensemble.label(),
            inputs: Some(then),
            seconds: 1.0,
            budget: plan.budget.clone(),
            d: None,
            s: None,
            details: serde_json::json!({}),
        };
        assert_eq!(
            record_state(Some(&record), Some(&now)),
            RecordState::Stale("the pair files or a network's run changed".into())
        );
        // A member whose record is of another budget: the ensemble waits for its redo.
        let mut other = plan.clone();
        other.budget.epochs += 1;
        assert!(other.inputs(&Step::Ensemble).unwrap().is_none());
    }

    #[test]
    fn the_presets_ensemble_waits_for_every_presets_current_step_and_goes_stale_with_a_member() {
        let dir = tempfile::tempdir().unwrap();
        let plan = quick_plan(dir.path());
        write_placeholder_pairs(&plan);
        let weights = |d: &Path| d.join(sonarmatch_nets::run_dir::WEIGHTS_FILE);
        // A preset's finished step: its seeds' weights and a record of the plan's inputs.
        let finish = |p: Preset| {
            for seed in plan.preset_seeds() {
                let d = plan.preset_run_dir(p, seed);
                std::fs::create_dir_all(&d).unwrap();
                std::fs::write(weights(&d), "weights").unwrap();
            }
            let record = preset_record(&plan, p);
            io::write_json_atomic(&plan.record_path(&Step::Preset(p)), &record).unwrap();
        };
        finish(Preset::Best);
        // The partner's runs without its step's record (a step killed midway): not yet.
        for seed in plan.preset_seeds() {
            let d = plan.preset_run_dir(Preset::BestDescriptor, seed);
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(weights(&d), "weights").unwrap();
        }
        assert!(plan.inputs(&Step::PresetEnsemble).unwrap().is_none());
        finish(Preset::BestDescriptor);
        let then = plan.inputs(&Step::PresetEnsemble).unwrap().unwrap();
        assert_eq!(
            then.settings["members"],
            serde_json::json!([
                "work/runs/best.seed7",
                "work/runs/best.seed8",
                "work/runs/best.seed9",
                "work/runs/best-descriptor.seed7",
                "work/runs/best-descriptor.seed8",
                "work/runs/best-descriptor.seed9"
            ])
        );
        let record = StepRecord {
            step: Step::PresetEnsemble.label(),
            details: serde_json::json!({"members": then.settings["members"].clone()}),
            inputs: Some(then),
            seconds: 1.0,
            budget: plan.budget.clone(),
            d: Some(some_evaluation()),
            s: Some(some_evaluation()),
        };
        // A retrained member makes it stale, and says which kind of input changed.
        std::fs::write(
            weights(&plan.preset_run_dir(Preset::BestDescriptor, 8)),
            "other weights",
        )
        .unwrap();
        let now = plan.inputs(&Step::PresetEnsemble).unwrap();
        assert_eq!(
            record_state(Some(&record), now.as_ref()),
            RecordState::Stale("the pair files or a preset's run changed".into())
        );
        // Without a member's weights there are no inputs, and the record says why it is stale.
        std::fs::remove_file(weights(&plan.preset_run_dir(Preset::Best, 9))).unwrap();
        let now = plan.inputs(&Step::PresetEnsemble).unwrap();
        assert!(now.is_none());
        assert_eq!(
            record_state(Some(&record), now.as_ref()),
            RecordState::Stale(
                "the pair files, or a preset's finished and current step, are missing".into()
            )
        );
        // More seeds are other members: the presets' steps are then stale, so is it.
        let more = Plan {
            seeds: 4,
            ..plan.clone()
        };
        assert!(more.inputs(&Step::PresetEnsemble).unwrap().is_none());
    }
}
