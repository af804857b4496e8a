//! A trained run directory as a scorer: `Matcher::load(dir)?.score(&a, &b)?`.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use burn::tensor::Device;
use sonarmatch_core::descriptors::{Describer, DescriptorModel};
use sonarmatch_core::{Patch, Scorer, TestViews};

use crate::data::{PairBatcher, PairItem};
use crate::device::DeviceKind;
use crate::model::{Architecture, Head, MatchNet, ModelConfig, DEFAULT_DECISION_DISTANCE};
use crate::run_dir::{self, CONFIG_FILE, WEIGHTS_FILE};
use crate::training::probabilities;
use crate::{Error, Result};

/// Pairs scored per forward pass by [`Matcher::score_batch`]: the training batch size.
pub const SCORE_BATCH: usize = 128;

/// A trained network, ready to score pairs: its match probability, in [0, 1].
#[derive(Debug)]
pub struct Matcher {
    architecture: Architecture,
    pub(crate) dir: PathBuf,
    pub(crate) batcher: PairBatcher,
    /// burn modules are `Send` but not `Sync`; the lock makes the matcher shareable across
    /// threads as [`Scorer`] requires (forward passes are parallel inside burn anyway).
    pub(crate) model: Mutex<MatchNet>,
    /// SHA-256 of the weights file, the id of this network's descriptors.
    weights_id: String,
    /// The descriptor network's decision distance ([`run_dir::Decision`]); half the margin
    /// for a run without `decision.json`; unused by the other networks.
    pub(crate) decision: f32,
    /// The dropout probability it was trained with (`config.json`'s `model.dropout`), which
    /// [`crate::mc_dropout::McDropout`] applies at test time.
    pub(crate) dropout: f64,
    /// Whether it normalises batches ([`ModelConfig::batch_norm`]): Monte Carlo dropout's
    /// training mode would normalise with each batch's statistics, so it refuses such a run.
    pub(crate) batch_norm: bool,
    /// The views its run directory asks to be scored ([`Matcher::test_views`]).
    test_views: TestViews,
}

impl Matcher {
    /// Loads `dir` (a `sonarmatch train` run directory) on the CPU.
    pub fn load(dir: impl AsRef<Path>) -> Result<Matcher> {
        Matcher::load_on(dir, DeviceKind::Cpu)
    }

    /// Loads `dir` onto the given backend.
    ///
    /// Fails with an error naming the file when `config.json` is missing, foreign or of a
    /// newer format, when it names no known network or gives a siamese network the
    /// central-surround input or the five-stage tower (or gives both to a two-channel
    /// one), or when `model.bpk` is missing,
    /// truncated or holds another architecture's weights.
    pub fn load_on(dir: impl AsRef<Path>, device: DeviceKind) -> Result<Matcher> {
        let dir = dir.as_ref();
        let config = run_dir::read_config_json(dir)?;
        let architecture = run_dir::architecture_of(&config, dir)?;
        let mut config = config;
        if let Some(model) = config.get_mut("model") {
            *model = ModelConfig::with_saved_defaults(model);
        }
        let model_config: ModelConfig = run_dir::saved_field(&config, "model", dir)?
            .unwrap_or_else(|| ModelConfig::new(architecture));
        // burn's dropout panics on a probability outside [0, 1) when the model is built:
        // an edited config must fail here, by name, instead (found by tests/fuzz.rs).
        if !(0.0..1.0).contains(&model_config.dropout) {
            return Err(Error::run_dir(
                dir.join(CONFIG_FILE),
                format!("model.dropout {} is not in [0, 1)", model_config.dropout),
            ));
        }
        // An edited width would build a network of any size before the weights are read.
        if crate::model::check_width(model_config.width).is_err() {
            return Err(Error::run_dir(
                dir.join(CONFIG_FILE),
                format!(
                    "model.width {} is not 1 to {}",
                    model_config.width,
                    crate::model::MAX_WIDTH
                ),
            ));
        }
        // A siamese network saved as reading the central-surround streams would be built
        // without them and score as if it did.
        if crate::model::check_input(model_config.architecture, model_config.input).is_err() {
            return Err(Error::run_dir(
                dir.join(CONFIG_FILE),
                format!(
                    "model.input {:?} on {}: only the two-channel networks read it",
                    model_config.input.name(),
                    model_config.architecture
                ),
            ));
        }
        // Nor may one saved as five conv stages load as the paper's four.
        if crate::model::check_stages(
            model_config.architecture,
            model_config.input,
            model_config.stages,
        )
        .is_err()
        {
            return Err(Error::run_dir(
                dir.join(CONFIG_FILE),
                format!(
                    "model.stages {:?} on {} reading {:?}: only the two-channel networks on \
                     the whole patches have it",
                    model_config.stages.name(),
                    model_config.architecture,
                    model_config.input.name()
                ),
            ));
        }
        // Nor may a network without a pair of branch outputs be saved as combining them.
        if crate::model::check_pair_features(model_config.architecture, model_config.pair_features)
            .is_err()
        {
            return Err(Error::run_dir(
                dir.join(CONFIG_FILE),
                format!(
                    "model.pair_features {:?} on {}: only the siamese classifiers have it",
                    model_config.pair_features.name(),
                    model_config.architecture
                ),
            ));
        }
        let test_views = run_dir::test_views_of(&config, dir)?;
        // Which statistics the kept weights normalise with is already in them (model.bpk
        // holds the recomputed or running ones); the record must still be one of the
        // choices, or it says something about the run that is not so.
        let statistics: Option<crate::NormStatistics> =
            run_dir::saved_field(&config, "norm_statistics", dir)?;
        if statistics == Some(crate::NormStatistics::Recomputed) && !model_config.batch_norm {
            return Err(Error::run_dir(
                dir.join(CONFIG_FILE),
                "norm_statistics \"recomputed\" on a network without batch normalisation",
            ));
        }
        let device: Device = device.device()?;
        let weights = dir.join(WEIGHTS_FILE);
        // One read: the id names exactly the weights that were loaded.
        let bytes = sonarmatch_core::io::read_bytes(&weights)?;
        let weights_id = DescriptorModel::id_of(&bytes);
        let model = run_dir::load_weights_from(model_config.init(&device), bytes, &weights)?;
        let decision = match architecture.head() {
            Head::Distance => run_dir::read_decision(dir)?
                .map_or(DEFAULT_DECISION_DISTANCE, |d| d.decision_distance),
            Head::Class | Head::Score => DEFAULT_DECISION_DISTANCE,
        };
        Ok(Matcher {
            decision,
            dropout: model_config.dropout,
            batch_norm: model_config.batch_norm,
            architecture,
            dir: dir.to_path_buf(),
            batcher: PairBatcher::new(device),
            model: Mutex::new(model),
            weights_id,
            test_views,
        })
    }

    /// The views of each pair its run directory asks to be scored (`config.json`'s
    /// `"test_views"`; plain for runs saved before the setting). This matcher itself always
    /// scores pairs as they are: `sonarmatch::load` adds the mirrored view (and both orders)
    /// where asked, and [`Matcher::to_onnx`] exports them.
    pub fn test_views(&self) -> TestViews {
        self.test_views
    }

    /// Which network this is.
    pub fn architecture(&self) -> Architecture {
        self.architecture
    }

    /// The run directory it was loaded from.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Match probabilities of `pairs`, [`SCORE_BATCH`] at a time.
    pub fn probabilities(&self, pairs: &[(&Patch, &Patch)]) -> Result<Vec<f32>> {
        let model = self.lock_model()?;
        let mut out = Vec::with_capacity(pairs.len());
        for items in item_batches(pairs) {
            out.extend(probabilities(&model, &self.batcher, &items, self.decision));
        }
        Ok(out)
    }

    /// The network, locked for a forward pass.
    pub(crate) fn lock_model(&self) -> Result<MutexGuard<'_, MatchNet>> {
        self.model
            .lock()
            .map_err(|_| Error::run_dir(&self.dir, "the network's lock was poisoned by a panic"))
    }

    /// Match probability of one pair.
    pub fn probability(&self, a: &Patch, b: &Patch) -> Result<f32> {
        let p = self.probabilities(&[(a, b)])?;
        p.first()
            .copied()
            .ok_or_else(|| Error::run_dir(&self.dir, "the network returned no score for one pair"))
    }

    /// Width of this network's descriptors, or `None` for a two-channel network (it sees
    /// both patches at once and has no descriptor of one).
    pub fn descriptor_dim(&self) -> Option<usize> {
        self.architecture.descriptor_dim()
    }

    /// One unit-length descriptor a patch ([`MatchNet::embed`]), `descriptor_dim` values
    /// each, concatenated in the order of `patches`, [`SCORE_BATCH`] patches a pass.
    ///
    /// # Errors
    /// [`Error::RunDir`] for a two-channel network.
    pub fn descriptors(&self, patches: &[&Patch]) -> Result<Vec<f32>> {
        let dim = self.descriptor_dim().ok_or_else(|| {
            Error::run_dir(
                &self.dir,
                format!(
                    "{} sees both patches at once and has no per-patch descriptor; \
                 descriptors come from siamese-class, siamese-score or siamese-descriptor",
                    self.architecture
                ),
            )
        })?;
        let model = self.lock_model()?;
        let mut out = Vec::with_capacity(patches.len() * dim);
        for chunk in patches.chunks(SCORE_BATCH) {
            let x = self.batcher.patches(chunk);
            if let Some(d) = model.embed(x) {
                out.extend(d.into_data().iter::<f32>());
            }
        }
        if out.len() != patches.len() * dim {
            return Err(Error::run_dir(
                &self.dir,
                format!(
                    "the network gave {} descriptor values for {} patches of width {dim}",
                    out.len(),
                    patches.len()
                ),
            ));
        }
        Ok(out)
    }

    /// The network as an ONNX model (see [`crate::onnx`] for its inputs and output), scoring
    /// the views its run records ([`Matcher::test_views`]), as `sonarmatch::load` does.
    pub fn to_onnx(&self) -> Result<Vec<u8>> {
        let model = self.lock_model()?;
        crate::onnx::export(&model, self.architecture, self.decision, self.test_views)
    }

    fn to_core(&self, e: Error) -> sonarmatch_core::Error {
        sonarmatch_core::Error::Scorer {
            scorer: self.architecture.name().to_string(),
            message: e.to_string(),
        }
    }
}

/// `pairs` as items (unlabelled), [`SCORE_BATCH`] a batch: what one forward pass takes.
pub(crate) fn item_batches<'a>(
    pairs: &'a [(&'a Patch, &'a Patch)],
) -> impl Iterator<Item = Vec<PairItem<'a>>> + 'a {
    pairs.chunks(SCORE_BATCH).map(|chunk| {
        chunk
            .iter()
            .map(|&(a, b)| PairItem { a, b, label: false })
            .collect()
    })
}

impl Scorer for Matcher {
    fn name(&self) -> String {
        self.architecture.name().to_string()
    }

    fn score(&self, a: &Patch, b: &Patch) -> sonarmatch_core::Result<f32> {
        self.probability(a, b).map_err(|e| self.to_core(e))
    }

    fn score_batch(&self, pairs: &[(&Patch, &Patch)]) -> sonarmatch_core::Result<Vec<f32>> {
        self.probabilities(pairs).map_err(|e| self.to_core(e))
    }

    /// A probability: a match when above one half (the paper's argmax decision).
    fn threshold(&self) -> f32 {
        0.5
    }

    fn unit_scale(&self) -> bool {
        true
    }
}

impl Describer for Matcher {
    /// Named after the architecture, with the weights' SHA-256 as id; width 0 for a
    /// two-channel network, whose [`Describer::describe`] fails.
    fn model(&self) -> DescriptorModel {
        DescriptorModel {
            name: self.architecture.name().to_string(),
            id: self.weights_id.clone(),
            dim: self.descriptor_dim().unwrap_or(0),
        }
    }

    fn describe(&self, patches: &[&Patch]) -> sonarmatch_core::Result<Vec<f32>> {
        self.descriptors(patches).map_err(|e| self.to_core(e))
    }
}
