//! What every CLI integration test shares: the binary with progress bars off, and a small
//! synthetic data set with its pairs, made once per test in a temporary folder.

use std::path::{Path, PathBuf};

use assert_cmd::Command;

/// The `sonarmatch` binary of this build, quiet about progress.
pub fn sonarmatch() -> Command {
    let mut cmd = Command::cargo_bin("sonarmatch").expect("the sonarmatch binary is built");
    cmd.env("SONARMATCH_NO_PROGRESS", "1");
    cmd
}

/// `sonarmatch synth --frames FRAMES --seed SEED --out OUT`, which must succeed.
pub fn synth(out: &Path, frames: usize, seed: u64) {
    sonarmatch()
        .args(["synth", "--frames", &frames.to_string()])
        .args(["--seed", &seed.to_string(), "--out"])
        .arg(out)
        .assert()
        .success();
}

/// `pairs --data DATA --split d` with few pairs per object (2 positives, 1 object and 1
/// background negative) and `--seed SEED --out OUT`: split-D pairs of a small data set in
/// a second or two.
pub fn small_pairs_args(data: &Path, out: &Path, seed: u64) -> Vec<std::ffi::OsString> {
    let mut args: Vec<std::ffi::OsString> = vec!["pairs".into(), "--data".into(), data.into()];
    let seed = seed.to_string();
    for a in [
        "--split",
        "d",
        "--positives",
        "2",
        "--object-negatives",
        "1",
        "--background-negatives",
        "1",
        "--seed",
        &seed,
        "--out",
    ] {
        args.push(a.into());
    }
    args.push(out.into());
    args
}

/// A small synthetic data set and its split-D pairs in a temporary folder.
pub struct Fixture {
    pub tmp: tempfile::TempDir,
    pub pairs: PathBuf,
}

impl Fixture {
    /// `frames` synthetic frames (seed 5) and split D pairs of them (seed 1).
    pub fn new(frames: usize) -> Fixture {
        Fixture::made(frames, |data, pairs| {
            let mut args: Vec<std::ffi::OsString> = ["pairs", "--split", "d", "--seed", "1"]
                .iter()
                .map(Into::into)
                .collect();
            args.extend(["--data".into(), data.into(), "--out".into(), pairs.into()]);
            args
        })
    }

    /// `frames` synthetic frames (seed 5) and a fifth of the pairs of [`Fixture::new`] (4
    /// an object: [`small_pairs_args`], seed 1): for tests of what a run records, refuses
    /// or computes the same two ways, not of what it learns; each of their trainings and
    /// scorings takes a fifth of the time.
    pub fn small(frames: usize) -> Fixture {
        Fixture::made(frames, |data, pairs| small_pairs_args(data, pairs, 1))
    }

    /// The synthetic frames in `data/` and the pairs that `pairs_args(data, pairs)` (a
    /// `pairs` command line) makes of them in `pairs/`.
    fn made(
        frames: usize,
        pairs_args: impl Fn(&Path, &Path) -> Vec<std::ffi::OsString>,
    ) -> Fixture {
        let tmp = tempfile::tempdir().expect("a temporary folder");
        let data = tmp.path().join("data");
        let pairs = tmp.path().join("pairs");
        synth(&data, frames, 5);
        sonarmatch()
            .args(pairs_args(&data, &pairs))
            .assert()
            .success();
        Fixture { tmp, pairs }
    }

    /// A path inside the temporary folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.tmp.path().join(name)
    }

    /// The pair file of one side of split D.
    pub fn side(&self, side: &str) -> PathBuf {
        self.pairs.join(format!("{side}.pairs"))
    }

    /// `sonarmatch train ARGS` on this fixture's training and validation pairs, into
    /// `out`; more options may be added before it runs.
    pub fn train(&self, args: &[&str], out: &Path) -> Command {
        let mut cmd = sonarmatch();
        cmd.arg("train")
            .args(args)
            .arg("--train")
            .arg(self.side("train"))
            .arg("--val")
            .arg(self.side("val"))
            .arg("--out")
            .arg(out);
        cmd
    }

    /// `sonarmatch train ARGS EXTRA` into a new folder `name`, which must be refused with
    /// each of `messages` on stderr, leaving no run folder behind.
    pub fn refuses_training(&self, args: &[&str], extra: &[&str], name: &str, messages: &[&str]) {
        let out = self.path(name);
        let mut assert = self.train(args, &out).args(extra).assert().failure();
        for m in messages {
            assert = assert.stderr(predicates::str::contains(*m));
        }
        assert!(!out.exists(), "{} left behind", out.display());
    }

    /// `sonarmatch evaluate --scorer SCORER` on this fixture's test pairs; more options
    /// may be added before it runs.
    pub fn evaluate(&self, scorer: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut cmd = sonarmatch();
        cmd.args(["evaluate", "--scorer"])
            .arg(scorer)
            .arg("--pairs")
            .arg(self.side("test"));
        cmd
    }
}

/// The first epoch's `column` in `run`'s log.csv, parsed.
pub fn first_epoch<T: std::str::FromStr>(run: &Path, column: &str) -> T
where
    T::Err: std::fmt::Debug,
{
    let path = run.join("log.csv");
    let log = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = log.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let row: Vec<&str> = lines.next().expect("an epoch").split(',').collect();
    let col = header
        .iter()
        .position(|h| *h == column)
        .unwrap_or_else(|| panic!("{}: no column {column}", path.display()));
    row[col].parse().expect("a number")
}

/// Reads a JSON file.
pub fn json(path: &Path) -> serde_json::Value {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}
