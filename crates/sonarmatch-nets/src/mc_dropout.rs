//! Monte Carlo dropout (Gal and Ghahramani 2016): a network's match probability averaged
//! over several forward passes with its dropout left on, as a scorer.
//!
//! Why: dropout trains an implicit ensemble of thinned networks; averaging a few of them
//! at test time is a cheap ensemble of one run, which issue 13 lists as a candidate score
//! for unseen classes. It costs [`McDropout::samples`] forward passes a pair.
//!
//! burn applies dropout only on an autodiff device in training mode, so the network is
//! forked onto the autodiff version of its device with training on and gradients off
//! (`no_grad`: no parameter asks for a gradient, so no backward state is kept). The masks
//! come from burn's backend random stream, which is one per process: it is seeded with
//! [`McDropout::seed`] at the start of every [`Scorer::score_batch`] call and held (the
//! crate's backend lock, which training holds too) until the call's last pass, so the
//! same pairs in the same calls give the same scores, run after run, whatever other
//! threads do. The masks are the call's, not the pair's: a pair's score depends (within
//! the spread of its passes) on its place in the call and on the call's size (`evaluate
//! --batch-size`), and the views of `mirrored:` or `both-orders:`, each scored by a call of
//! its own, see the same masks. Every conv stage is computed again in each pass, although
//! dropout follows only the FC layers: the cost is the samples times a plain inference.
//! For the descriptor network, the decision distance behind its probability was chosen
//! without dropout: its AUC is comparable, its accuracy at one half less so.

use std::sync::Mutex;

use burn::module::Module;
use sonarmatch_core::{Patch, Scorer};

use crate::data::PairBatcher;
use crate::inference::{item_batches, Matcher};
use crate::model::MatchNet;
use crate::training::probabilities;
use crate::{Error, Result};

/// Forward passes averaged a pair by `mc-dropout:RUN` (10 to 50 are usual in the
/// literature; each one costs a plain inference).
pub const DEFAULT_SAMPLES: usize = 10;
/// The seed of `mc-dropout:RUN`'s masks.
pub const DEFAULT_SEED: u64 = 0;

/// A trained network scoring each pair by the mean of [`McDropout::samples`] match
/// probabilities, each with fresh dropout masks.
#[derive(Debug)]
pub struct McDropout {
    matcher: Matcher,
    samples: usize,
    seed: u64,
}

impl McDropout {
    /// `matcher` with its dropout on at test time, `samples` passes a pair, masks seeded
    /// by `seed`.
    ///
    /// # Errors
    /// [`Error::Config`] when `samples` is 0, [`Error::RunDir`] when the network was
    /// trained without dropout (every pass would give the plain score) or normalises its
    /// batches.
    pub fn new(mut matcher: Matcher, samples: usize, seed: u64) -> Result<McDropout> {
        if samples == 0 {
            return Err(Error::Config(
                "Monte Carlo dropout needs at least one sample, got 0".into(),
            ));
        }
        if matcher.dropout <= 0.0 {
            return Err(Error::run_dir(
                &matcher.dir,
                "was trained without dropout (config.json's model.dropout is 0): \
                 Monte Carlo dropout would give its plain scores; name the run alone",
            ));
        }
        if matcher.batch_norm {
            return Err(Error::run_dir(
                &matcher.dir,
                "normalises batches (config.json's model.batch_norm): in the training mode \
                 that turns dropout on, batch normalisation would use each batch's own \
                 statistics, so Monte Carlo dropout is not offered for it; name the run alone",
            ));
        }
        // A clone shares the loaded weights' data; only the copy on the autodiff device
        // is kept.
        let forked = matcher.lock_model()?.clone();
        let device = matcher.batcher.device().clone().autodiff();
        let forked: MatchNet = forked.fork(&device).train().no_grad();
        matcher.model = Mutex::new(forked);
        matcher.batcher = PairBatcher::new(device);
        Ok(McDropout {
            matcher,
            samples,
            seed,
        })
    }

    /// Forward passes a pair.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// The seed of the dropout masks, drawn again from it at every call.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The run directory the network was loaded from.
    pub fn dir(&self) -> &std::path::Path {
        self.matcher.dir()
    }

    /// Which network this is.
    pub fn architecture(&self) -> crate::Architecture {
        self.matcher.architecture()
    }

    /// The views its run directory asks to be scored (`sonarmatch::load` adds them).
    pub fn test_views(&self) -> sonarmatch_core::TestViews {
        self.matcher.test_views()
    }

    /// The mean match probability of each pair over the samples, [`SCORE_BATCH`](crate::inference::SCORE_BATCH) pairs a
    /// pass, every batch's samples in turn.
    pub fn probabilities(&self, pairs: &[(&Patch, &Patch)]) -> Result<Vec<f32>> {
        let m = &self.matcher;
        let model = m.lock_model()?;
        let _rng = crate::backend_rng();
        m.batcher.device().seed(self.seed);
        let mut out = Vec::with_capacity(pairs.len());
        for items in item_batches(pairs) {
            // Summed in f64: less rounding than ten f32 additions.
            let mut sums = vec![0.0f64; items.len()];
            for _ in 0..self.samples {
                let p = probabilities(&model, &m.batcher, &items, m.decision);
                if p.len() != items.len() {
                    return Err(Error::run_dir(
                        &m.dir,
                        format!(
                            "the network gave {} scores for {} pairs",
                            p.len(),
                            items.len()
                        ),
                    ));
                }
                for (s, v) in sums.iter_mut().zip(p) {
                    *s += f64::from(v);
                }
            }
            out.extend(sums.iter().map(|s| (s / self.samples as f64) as f32));
        }
        Ok(out)
    }
}

impl Scorer for McDropout {
    /// `mc-dropout(NETWORK)`.
    fn name(&self) -> String {
        format!("mc-dropout({})", self.matcher.name())
    }

    fn score(&self, a: &Patch, b: &Patch) -> sonarmatch_core::Result<f32> {
        sonarmatch_core::scorer::score_one_by_batch(self, a, b)
    }

    fn score_batch(&self, pairs: &[(&Patch, &Patch)]) -> sonarmatch_core::Result<Vec<f32>> {
        self.probabilities(pairs)
            .map_err(|e| sonarmatch_core::Error::Scorer {
                scorer: self.name(),
                message: e.to_string(),
            })
    }

    /// A probability, as the network's own: a match above one half.
    fn threshold(&self) -> f32 {
        self.matcher.threshold()
    }

    fn unit_scale(&self) -> bool {
        true
    }
}
