//! A network step's scores of its test pairs, kept for the ensembles' steps: an ensemble's
//! score of a pair is the mean of its members' ([`sonarmatch_core::Ensemble::mean_of`]), so
//! with every member's scores kept, an ensemble step scores no pair again (on the real
//! data the networks' ensemble re-scored 2 x 5 test sets: 84 s of a reproduction).
//!
//! Kept scores are used only while their inputs are unchanged: the run directory's files
//! (hashed before the run was loaded to score) and the scored pairs must hash as they did.
//! Anything else (no file, another run or pair sample, a file this version cannot read)
//! means scoring again, never a figure from other inputs. Like the steps' records, which
//! are kept the same way, they are the scores of the build and CPU that made them: a report
//! resumed elsewhere averages them as they were (another kernel path, AVX-512 or AVX2 or
//! portable, may round the last bits of a score differently).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use sonarmatch_core::io;
use sonarmatch_core::pairs::PairSet;
use sonarmatch_core::progress::Reporter;

use super::fingerprint;
use crate::Result;

/// What `work/scores/<run>.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TestScores {
    /// [`fingerprint::of_tree`] of the run directory when the scores were made.
    pub run: String,
    /// By split key (`d`, `s`): the scored pairs and their scores, in pair order.
    pub splits: BTreeMap<String, SplitScores>,
}

/// One split's kept scores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SplitScores {
    /// [`of_pairs`] of the pair set scored (the sample, where the budget caps it).
    pub pairs: String,
    pub scores: Vec<f32>,
}

/// Where the scores of run directory `run` are kept: `<work>/scores/<run's name>.json`,
/// outside the run, so that keeping them does not change the run's fingerprint.
pub fn path(work: &Path, run: &Path) -> PathBuf {
    let name = run
        .file_name()
        .map_or_else(|| "run".into(), |n| n.to_string_lossy().into_owned());
    work.join("scores").join(format!("{name}.json"))
}

/// A SHA-256 of what a scorer sees of `set`: every patch's pixels and every pair's two
/// patch indices, in order (labels and kinds too, so a relabelled set is another set).
pub fn of_pairs(set: &PairSet) -> String {
    let mut hash = Sha256::new();
    hash.update((set.patches.len() as u64).to_le_bytes());
    for patch in &set.patches {
        hash.update(patch.pixels());
    }
    hash.update((set.pairs.len() as u64).to_le_bytes());
    for p in &set.pairs {
        hash.update(p.a.to_le_bytes());
        hash.update(p.b.to_le_bytes());
        hash.update([u8::from(p.label), p.kind as u8]);
    }
    hash.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// Keeps `splits` (split key, pairs scored, their scores) as the scores of run directory
/// `run`, whose [`fingerprint::of_tree`] was `run_print` when it was loaded to score them;
/// replaces any kept before (written whole or not at all).
pub fn keep(
    work: &Path,
    run: &Path,
    run_print: &str,
    splits: &[(&str, &PairSet, &[f32])],
) -> Result<()> {
    let kept = TestScores {
        run: run_print.to_string(),
        splits: splits
            .iter()
            .map(|(key, set, scores)| {
                (
                    (*key).to_string(),
                    SplitScores {
                        pairs: of_pairs(set),
                        scores: scores.to_vec(),
                    },
                )
            })
            .collect(),
    };
    let path = path(work, run);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| sonarmatch_core::Error::io(dir, e))?;
    }
    io::write_json_atomic(&path, &kept)?;
    Ok(())
}

/// The scores kept for run directory `run`, if any were kept from the run as it is now;
/// `None` for none, for scores of another state of the run, and for a file this version
/// cannot read, which `reporter` is told of (scoring again gives the right figures either
/// way).
pub fn read(work: &Path, run: &Path, reporter: &dyn Reporter) -> Result<Option<TestScores>> {
    let path = path(work, run);
    if !path.is_file() {
        return Ok(None);
    }
    let kept = match serde_json::from_slice::<TestScores>(&io::read_bytes(&path)?) {
        Ok(kept) => kept,
        Err(e) => {
            reporter.warn(&format!(
                "{}: not kept test scores ({e}); scoring the test pairs again",
                path.display()
            ));
            return Ok(None);
        }
    };
    if !run.is_dir() || kept.run != fingerprint::of_tree(run)? {
        return Ok(None);
    }
    Ok(Some(kept))
}

impl TestScores {
    /// The kept scores of split `key`, if they are of the pairs whose [`of_pairs`] is
    /// `pairs` (and one a pair).
    pub fn of(&self, key: &str, pairs: &str, len: usize) -> Option<&[f32]> {
        self.splits
            .get(key)
            .filter(|s| s.pairs == pairs && s.scores.len() == len)
            .map(|s| s.scores.as_slice())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sonarmatch_core::pairs::{Pair, PairKind, PatchInfo};
    use sonarmatch_core::progress::{Level, Recorder, Silent};
    use sonarmatch_core::{Patch, PATCH_PIXELS};

    fn set(first_pixel: u8) -> PairSet {
        let mut pixels = vec![0u8; PATCH_PIXELS];
        pixels[0] = first_pixel;
        let patches = vec![
            Patch::from_pixels(pixels).unwrap(),
            Patch::from_pixels(vec![9; PATCH_PIXELS]).unwrap(),
        ];
        let info = PatchInfo {
            source: "f.png".into(),
            class: Some("valve".into()),
            bbox: None,
            box_index: None,
        };
        PairSet {
            patches,
            patch_info: vec![info.clone(), info],
            pairs: vec![Pair {
                a: 0,
                b: 1,
                label: true,
                kind: PairKind::ObjObjPos,
            }],
            meta: serde_json::Value::Null,
        }
    }

    #[test]
    fn kept_scores_serve_only_the_same_run_and_the_same_pairs() {
        let dir = tempfile::tempdir().unwrap();
        let work = dir.path().join("work");
        let run = work.join("runs").join("two-chan-class");
        std::fs::create_dir_all(&run).unwrap();
        std::fs::write(run.join("model.bpk"), b"weights").unwrap();
        let d = set(1);
        let print = fingerprint::of_tree(&run).unwrap();
        keep(&work, &run, &print, &[("d", &d, &[0.25])]).unwrap();
        assert_eq!(path(&work, &run), work.join("scores/two-chan-class.json"));

        let kept = read(&work, &run, &Silent).unwrap().unwrap();
        assert_eq!(kept.of("d", &of_pairs(&d), 1), Some(&[0.25f32][..]));
        // Another split, another sample of pairs, another length: not these scores.
        assert_eq!(kept.of("s", &of_pairs(&d), 1), None);
        assert_eq!(kept.of("d", &of_pairs(&set(2)), 1), None);
        assert_eq!(kept.of("d", &of_pairs(&d), 2), None);

        // Retrained (a file of the run changed): nothing kept.
        std::fs::write(run.join("model.bpk"), b"other weights").unwrap();
        assert_eq!(read(&work, &run, &Silent).unwrap(), None);
        // A file this version cannot read is as none, and said so, naming it.
        std::fs::write(path(&work, &run), b"{not json").unwrap();
        let told = Recorder::default();
        assert_eq!(read(&work, &run, &told).unwrap(), None);
        let warned = told.messages();
        assert_eq!(warned.len(), 1);
        assert_eq!(warned[0].0, Level::Warning);
        assert!(
            warned[0].1.contains("scores/two-chan-class.json"),
            "{warned:?}"
        );
        // No run directory: nothing to serve.
        assert_eq!(read(&work, &work.join("runs/none"), &Silent).unwrap(), None);
    }

    #[test]
    fn the_pairs_fingerprint_sees_pixels_and_pairs() {
        let print = of_pairs(&set(1));
        assert_eq!(print, of_pairs(&set(1)));
        assert_eq!(print.len(), 64);
        assert_ne!(print, of_pairs(&set(2)));
        let mut swapped = set(1);
        swapped.pairs[0].a = 1;
        swapped.pairs[0].b = 0;
        assert_ne!(print, of_pairs(&swapped));
        let mut relabelled = set(1);
        relabelled.pairs[0].label = false;
        relabelled.pairs[0].kind = PairKind::ObjObjNeg;
        assert_ne!(print, of_pairs(&relabelled));
    }
}
