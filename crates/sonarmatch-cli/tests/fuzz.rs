//! A seeded mutation fuzzer for every parser a user can feed: box XML, PNG frames, `.pairs`
//! files, run directories' `config.json` (network and learned baseline) and checkpoint
//! `state.json`.
//!
//! Nightly Rust (and so cargo-fuzz) is not available, so this is a plain test: it takes real
//! files written by sonarmatch's own code, applies seeded byte mutations (bit flips, byte
//! overwrites with boundary values, truncation, insertion, splicing of a chunk from elsewhere
//! in the file), and checks that the parser returns `Ok` or `Err` and neither panics
//! (`catch_unwind`) nor asks the allocator for more than [`MAX_ALLOCATION`] at once.
//!
//! `cargo test --test fuzz` runs a few hundred cases a target in seconds. For longer runs:
//! `bench/fuzz.sh TARGET SECONDS` (the ignored test `fuzz_for_a_while`). Every crash found is
//! kept as a regression case in `regressions` below; RELIABILITY.md records the runs.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use sonarmatch::core::baselines::learned::{self, features::FeatureParams, LearnedParams};
use sonarmatch::core::data::{annotation, image_io};
use sonarmatch::core::pairs::{format, Pair, PairKind, PairSet, PatchInfo};
use sonarmatch::core::synth::{self, SynthConfig};
use sonarmatch::core::Patch;
use sonarmatch::nets::model::{Architecture, ModelConfig};
use sonarmatch::nets::run_dir::{self, CheckpointState, EpochRecord};
use sonarmatch::nets::training::{DataConfig, TrainingConfig};

/// Largest single allocation a parser may ask for on inputs of a few hundred kilobytes: a
/// decoded frame is at most [`image_io::MAX_DECODED_BYTES`]; anything larger is an input
/// that claims sizes it does not hold.
const MAX_ALLOCATION: usize = 160 << 20;

/// Counts the largest allocation request since the last reset.
struct Tracking;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every method forwards to the system allocator unchanged (it only records sizes),
// so GlobalAlloc's contract holds as it does for `System`.
unsafe impl GlobalAlloc for Tracking {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Tracking = Tracking;

/// SplitMix64: a tiny seeded generator, so that a case is reproduced from its seed alone.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
}

/// Values that break parsers more often than random bytes: boundaries and digits.
const INTERESTING: &[u8] = &[
    0, 1, 0x7f, 0x80, 0xff, b'0', b'9', b'-', b'"', b'<', b'>', b'/', b'{', b'}', b'[', b']', b'.',
    b'e',
];

/// Applies one to four seeded mutations to `seed`.
fn mutate(seed: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut data = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        let len = data.len();
        match rng.below(6) {
            // Flip one bit.
            0 if len > 0 => {
                let i = rng.below(len);
                data[i] ^= 1 << rng.below(8);
            }
            // Overwrite a byte with an interesting value.
            1 if len > 0 => {
                let i = rng.below(len);
                data[i] = INTERESTING[rng.below(INTERESTING.len())];
            }
            // Truncate.
            2 => data.truncate(rng.below(len + 1)),
            // Insert random bytes.
            3 => {
                let at = rng.below(len + 1);
                let n = 1 + rng.below(16);
                let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                data.splice(at..at, bytes);
            }
            // Splice: copy a chunk of the file over another place (or insert it).
            4 | 5 if len > 1 => {
                let from = rng.below(len);
                let n = 1 + rng.below((len - from).min(64));
                let chunk = data[from..from + n].to_vec();
                let at = rng.below(len);
                if rng.below(2) == 0 {
                    let end = (at + n).min(len);
                    data.splice(at..end, chunk);
                } else {
                    data.splice(at..at, chunk);
                }
            }
            _ => data.push(rng.next() as u8),
        }
    }
    data
}

/// CRC-32 (IEEE, as PNG chunks use), bitwise: slow but tiny, and inputs are small.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// Rewrites every PNG chunk's CRC so that a mutation reaches the decoder instead of
/// stopping at the checksum (which nearly every byte change breaks).
fn fix_png_crcs(data: &mut [u8]) {
    let mut at = 8;
    while at + 12 <= data.len() {
        let len = u32::from_be_bytes([data[at], data[at + 1], data[at + 2], data[at + 3]]) as usize;
        let Some(end) = (at + 8).checked_add(len) else {
            return;
        };
        if end + 4 > data.len() {
            return;
        }
        let crc = crc32(&data[at + 4..end]);
        data[end..end + 4].copy_from_slice(&crc.to_be_bytes());
        at = end + 4;
    }
}

/// Values a JSON leaf is replaced with: boundaries, wrong types, paths out of the folder.
fn interesting_json(rng: &mut Rng) -> serde_json::Value {
    use serde_json::json;
    let choices = [
        json!(0),
        json!(1),
        json!(-1),
        json!(2),
        json!(3),
        json!(7),
        json!(48),
        json!(96),
        json!(u32::MAX),
        json!(u64::MAX),
        json!(i64::MIN),
        json!(1e308),
        json!(-1e308),
        json!(0.5),
        json!(""),
        json!("../../V/precious.bpk"),
        json!("/etc/passwd"),
        json!(null),
        json!(true),
        json!([]),
        json!({}),
    ];
    choices[rng.below(choices.len())].clone()
}

/// Mutates the JSON document `seed` in its structure: replaces a random leaf with an
/// interesting value, or removes a random object key, or duplicates an array element.
fn mutate_json(seed: &[u8], rng: &mut Rng) -> Option<Vec<u8>> {
    fn leaves(v: &serde_json::Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    path.push(k.clone());
                    out.push(path.clone());
                    leaves(x, path, out);
                    path.pop();
                }
            }
            serde_json::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    path.push(i.to_string());
                    out.push(path.clone());
                    leaves(x, path, out);
                    path.pop();
                }
            }
            _ => {}
        }
    }
    let mut doc: serde_json::Value = serde_json::from_slice(seed).ok()?;
    for _ in 0..1 + rng.below(3) {
        let mut all = Vec::new();
        leaves(&doc, &mut Vec::new(), &mut all);
        if all.is_empty() {
            break;
        }
        let path = &all[rng.below(all.len())];
        let pointer: String = path.iter().map(|p| format!("/{p}")).collect();
        let parent_pointer: String = path[..path.len() - 1]
            .iter()
            .map(|p| format!("/{p}"))
            .collect();
        match rng.below(4) {
            0 => {
                if let Some(serde_json::Value::Object(m)) = doc.pointer_mut(&parent_pointer) {
                    m.remove(&path[path.len() - 1]);
                }
            }
            1 => {
                if let Some(serde_json::Value::Array(a)) = doc.pointer_mut(&parent_pointer) {
                    if let Some(x) = a.first().cloned() {
                        a.push(x);
                    }
                }
            }
            _ => {
                let value = interesting_json(rng);
                if let Some(slot) = doc.pointer_mut(&pointer) {
                    *slot = value;
                }
            }
        }
    }
    serde_json::to_vec_pretty(&doc).ok()
}

/// How a target's inputs are mutated beyond plain bytes.
#[derive(Clone, Copy, PartialEq)]
enum Structure {
    Bytes,
    /// PNG: half the cases get their chunk CRCs repaired after the byte mutations.
    Png,
    /// JSON: half the cases are mutated as a document (see [`mutate_json`]).
    Json,
}

/// What a target does with one input: `Err` for a refused input.
type Parse = Box<dyn Fn(&[u8]) -> Result<(), String> + Sync + Send>;

/// One parser under test: its name, its seed files and what it does with bytes.
struct Target {
    name: &'static str,
    structure: Structure,
    seeds: Vec<Vec<u8>>,
    run: Parse,
}

/// The input of one case, from the case's own generator.
fn case_input(target: &Target, rng: &mut Rng) -> Vec<u8> {
    let base = &target.seeds[rng.below(target.seeds.len())];
    match target.structure {
        Structure::Json if rng.below(2) == 0 => {
            mutate_json(base, rng).unwrap_or_else(|| mutate(base, rng))
        }
        Structure::Png if rng.below(2) == 0 => {
            let mut data = mutate(base, rng);
            fix_png_crcs(&mut data);
            data
        }
        _ => mutate(base, rng),
    }
}

/// What running one target found.
#[derive(Debug, Default)]
struct Outcome {
    cases: usize,
    ok: usize,
    errors: usize,
    crashes: Vec<String>,
}

/// Cases run one at a time: the allocation high-water mark is process-wide.
static SERIAL: Mutex<()> = Mutex::new(());

fn run_case(target: &Target, input: &[u8]) -> Result<bool, String> {
    LARGEST.store(0, Ordering::Relaxed);
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| (target.run)(input)));
    let largest = LARGEST.load(Ordering::Relaxed);
    match result {
        Err(panic) => {
            let message = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(format!("panicked: {message}"))
        }
        Ok(_) if largest > MAX_ALLOCATION => Err(format!(
            "asked for {largest} bytes at once on a {}-byte input",
            input.len()
        )),
        Ok(r) => Ok(r.is_ok()),
    }
}

/// Runs `target` for `cases` cases, or until `budget` has passed, from `seed`.
fn fuzz(target: &Target, seed: u64, cases: usize, budget: Duration) -> Outcome {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut rng = Rng(seed);
    let mut outcome = Outcome::default();
    let started = Instant::now();
    // Quiet the default hook: a caught panic is a finding, reported below, not noise.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    while outcome.cases < cases && started.elapsed() < budget {
        let case_seed = rng.next();
        let input = case_input(target, &mut Rng(case_seed));
        outcome.cases += 1;
        match run_case(target, &input) {
            Ok(true) => outcome.ok += 1,
            Ok(false) => outcome.errors += 1,
            Err(why) => outcome
                .crashes
                .push(format!("{}: case seed {case_seed:#x}: {why}", target.name)),
        }
    }
    std::panic::set_hook(hook);
    outcome
}

/// A fresh folder, removed when the test ends (pass or fail).
fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("sm-fuzz-{name}-"))
        .tempdir()
        .unwrap()
}

/// A small pair set with two classes of patches.
fn small_pairs() -> PairSet {
    let patches: Vec<Patch> = (0..8u8)
        .map(|i| Patch::from_pixels(vec![i * 30; sonarmatch::core::PATCH_PIXELS]).unwrap())
        .collect();
    let patch_info = (0..8)
        .map(|i| PatchInfo {
            source: format!("f{i}.png"),
            class: Some(format!("c{}", i % 2)),
            bbox: None,
            box_index: Some(0),
        })
        .collect();
    let pairs = (0..40u32)
        .map(|i| {
            // Even i: a patch of the same class (same parity); odd i: of the other.
            let a = (i / 2) % 8;
            let label = i % 2 == 0;
            let b = if label { (a + 2) % 8 } else { (a + 1) % 8 };
            Pair {
                a,
                b,
                label,
                kind: if label {
                    PairKind::ObjObjPos
                } else {
                    PairKind::ObjObjNeg
                },
            }
        })
        .collect();
    PairSet {
        patches,
        patch_info,
        pairs,
        meta: serde_json::json!({"split": "d", "side": "train", "seed": 1}),
    }
}

/// The targets, with seed files written by sonarmatch itself; built once per process.
fn targets() -> &'static [Target] {
    static TARGETS: OnceLock<Vec<Target>> = OnceLock::new();
    TARGETS.get_or_init(build_targets)
}

fn build_targets() -> Vec<Target> {
    let tmp = scratch("seeds");
    let root = tmp.path();
    // Box XML and PNG frames: two synthetic frames as `synth` writes them.
    let data = root.join("synth");
    let config = SynthConfig {
        frames: 2,
        ..SynthConfig::default()
    };
    synth::generate(&config, &data, &sonarmatch::progress::Silent).unwrap();
    let read_dir = |dir: PathBuf| -> Vec<Vec<u8>> {
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        files.sort();
        files.iter().map(|p| std::fs::read(p).unwrap()).collect()
    };
    let xml_seeds = read_dir(data.join(synth::ANNOTATIONS_DIR));
    let png_seeds = read_dir(data.join(synth::IMAGES_DIR));

    // A pair file as `pairs` writes it.
    let set = small_pairs();
    let pairs_seed = format::to_bytes(&set).unwrap();

    // A network run directory: config.json as `train` writes it, and weights of the
    // architecture it names (untrained: loading does not care).
    let net_dir = root.join("net");
    std::fs::create_dir_all(&net_dir).unwrap();
    let model = ModelConfig::new(Architecture::TwoChanScore);
    let data_config = DataConfig::new("t.pairs".into(), "v.pairs".into(), 40, 40);
    let training = TrainingConfig::paper(model.clone(), data_config);
    let net_config = serde_json::to_vec_pretty(&training).unwrap();
    let device = sonarmatch::nets::DeviceKind::Cpu.device().unwrap();
    run_dir::save_weights(&model.init(&device), &net_dir.join(run_dir::WEIGHTS_FILE)).unwrap();

    // A learned baseline as `baseline train` writes it (a small forest).
    let learned_dir = root.join("learned");
    let params = LearnedParams {
        features: FeatureParams { side: 4 },
        forest: learned::forest::ForestParams {
            n_trees: 3,
            ..Default::default()
        },
        ..LearnedParams::default()
    };
    let forest = learned::train(learned::LearnedMethod::RfClass, &params, &set, None, 1).unwrap();
    forest.save(&learned_dir).unwrap();
    let learned_config = std::fs::read(learned_dir.join(learned::CONFIG_FILE)).unwrap();

    // A checkpoint state as training commits it, after epoch 2 of 2.
    let record = |epoch| EpochRecord {
        epoch,
        train_loss: 0.69,
        train_accuracy: 0.5,
        val_loss: 0.68,
        val_accuracy: 0.55,
        val_auc: 0.61,
        train_items: 80,
        train_pairs_per_s: 400.0,
        seconds: 0.2,
        watch_auc: None,
        last_learning_rate: None,
    };
    let state = CheckpointState {
        epoch: 2,
        model_file: run_dir::checkpoint_file("model", 2),
        optimizer_file: run_dir::checkpoint_file("optimizer", 2),
        best_epoch: 1,
        best_val_auc: 0.61,
        best_file: run_dir::checkpoint_file("best", 1),
        history: vec![record(1), record(2)],
        average_file: String::new(),
        average_updates: 0,
        restarts: 0,
    };
    let state_seed = serde_json::to_vec_pretty(&state).unwrap();

    // Each case writes its mutated config into a copy of the run directory.
    let net_case = root.join("net-case");
    let learned_case = root.join("learned-case");
    for (dir, from) in [(&net_case, &net_dir), (&learned_case, &learned_dir)] {
        std::fs::create_dir_all(dir).unwrap();
        for entry in std::fs::read_dir(from).unwrap() {
            let path = entry.unwrap().path();
            std::fs::copy(&path, dir.join(path.file_name().unwrap())).unwrap();
        }
    }

    vec![
        Target {
            name: "xml",
            structure: Structure::Bytes,
            seeds: xml_seeds,
            run: Box::new(|bytes| {
                // `annotation::read` refuses non-UTF-8 text as an I/O error; parse the rest.
                let Ok(text) = std::str::from_utf8(bytes) else {
                    return Err("not UTF-8".into());
                };
                annotation::parse(text, Path::new("f.xml"))
                    .map(drop)
                    .map_err(|e| e.to_string())
            }),
        },
        Target {
            name: "png",
            structure: Structure::Png,
            seeds: png_seeds,
            run: Box::new(|bytes| {
                image_io::decode_gray(bytes, Path::new("f.png"))
                    .map(drop)
                    .map_err(|e| e.to_string())
            }),
        },
        Target {
            name: "pairs",
            structure: Structure::Bytes,
            seeds: vec![pairs_seed],
            run: Box::new(|bytes| {
                format::from_bytes(bytes, Path::new("f.pairs"))
                    .and_then(|set| set.validate().map(|_| set))
                    .map(drop)
                    .map_err(|e| e.to_string())
            }),
        },
        Target {
            name: "net-config",
            structure: Structure::Json,
            seeds: vec![net_config],
            run: Box::new(move |bytes| {
                std::fs::write(net_case.join(run_dir::CONFIG_FILE), bytes)
                    .map_err(|e| e.to_string())?;
                sonarmatch::nets::Matcher::load(&net_case)
                    .map(drop)
                    .map_err(|e| e.to_string())
            }),
        },
        Target {
            name: "learned-config",
            structure: Structure::Json,
            seeds: vec![learned_config],
            run: Box::new(move |bytes| {
                std::fs::write(learned_case.join(learned::CONFIG_FILE), bytes)
                    .map_err(|e| e.to_string())?;
                let model = learned::load(&learned_case).map_err(|e| e.to_string())?;
                // A loaded model must also score without panicking.
                let a = Patch::zeros();
                use sonarmatch::core::Scorer;
                model.score(&a, &a).map(drop).map_err(|e| e.to_string())
            }),
        },
        Target {
            name: "state",
            structure: Structure::Json,
            seeds: vec![state_seed],
            run: Box::new(|bytes| {
                run_dir::parse_state(bytes, Path::new("state.json"))
                    .map(drop)
                    .map_err(|e| e.to_string())
            }),
        },
    ]
}

fn target(name: &str) -> &'static Target {
    targets()
        .iter()
        .find(|t| t.name == name)
        .unwrap_or_else(|| panic!("no fuzz target {name:?}"))
}

/// Cases a target runs in `cargo test`: enough to catch the shallow crashes in seconds.
const SHORT_CASES: usize = 300;

fn short(name: &str, seed: u64) {
    let outcome = fuzz(target(name), seed, SHORT_CASES, Duration::from_secs(60));
    eprintln!(
        "fuzz {name}: {} cases, {} ok, {} errors, {} crashes",
        outcome.cases,
        outcome.ok,
        outcome.errors,
        outcome.crashes.len()
    );
    assert!(outcome.crashes.is_empty(), "{:#?}", outcome.crashes);
    // The mutations must reach past the first check, or the target tests nothing.
    assert!(outcome.errors > 0, "{name}: no mutated input was refused");
}

#[test]
fn fuzz_xml() {
    short("xml", 1);
}

#[test]
fn fuzz_png() {
    short("png", 2);
}

#[test]
fn fuzz_pairs() {
    short("pairs", 3);
}

#[test]
fn fuzz_net_config() {
    short("net-config", 4);
}

#[test]
fn fuzz_learned_config() {
    short("learned-config", 5);
}

#[test]
fn fuzz_state() {
    short("state", 6);
}

/// `bench/fuzz.sh TARGET SECONDS`: runs one target (or `all`) for a while from a seed of
/// the clock, and prints what it found.
#[test]
#[ignore = "long: run through bench/fuzz.sh"]
fn fuzz_for_a_while() {
    let name = std::env::var("FUZZ_TARGET").unwrap_or_else(|_| "all".into());
    let seconds: u64 = std::env::var("FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60);
    let seed: u64 = std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos() as u64)
        });
    let chosen: Vec<&Target> = targets()
        .iter()
        .filter(|t| name == "all" || t.name == name)
        .collect();
    assert!(!chosen.is_empty(), "no fuzz target {name:?}");
    let each = Duration::from_secs(seconds) / chosen.len() as u32;
    let mut crashes = Vec::new();
    for t in chosen {
        let outcome = fuzz(t, seed, usize::MAX, each);
        println!(
            "fuzz {}: seed {seed}, {} cases in {:.0} s, {} ok, {} errors, {} crashes",
            t.name,
            outcome.cases,
            each.as_secs_f64(),
            outcome.ok,
            outcome.errors,
            outcome.crashes.len()
        );
        crashes.extend(outcome.crashes);
    }
    assert!(crashes.is_empty(), "{crashes:#?}");
}

/// Inputs the fuzzer once crashed on, kept so that the fixes stay fixed.
mod regressions {
    use super::*;

    /// Runs one input; panics on a crash, else says whether the parser accepted it.
    fn must_not_crash(name: &str, input: &[u8]) -> bool {
        let t = target(name);
        let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        match run_case(t, input) {
            Ok(accepted) => accepted,
            Err(why) => panic!("{name}: {why}"),
        }
    }

    #[test]
    fn state_with_best_epoch_beyond_epoch() {
        // Training computes `epoch - best_epoch` for patience: this would underflow on
        // resume, so reading the state must refuse it.
        let accepted = must_not_crash(
            "state",
            br#"{"epoch":1,"model_file":"model-001.bpk","optimizer_file":"optimizer-001.bpk",
                "best_epoch":5,"best_val_auc":0.5,"history":[]}"#,
        );
        assert!(!accepted);
    }

    #[test]
    fn net_config_with_dropout_out_of_range() {
        // Found by fuzz_net_config (case seed 0xfa95808dbbd04df): burn's dropout panicked
        // while Matcher::load built the model from a config with dropout -9.2e18.
        for dropout in [serde_json::json!(i64::MIN), serde_json::json!(1.0)] {
            let mut config: serde_json::Value =
                serde_json::from_slice(&target("net-config").seeds[0]).unwrap();
            config["model"]["dropout"] = dropout;
            assert!(!must_not_crash(
                "net-config",
                &serde_json::to_vec(&config).unwrap()
            ));
        }
    }

    #[test]
    fn png_claiming_a_huge_frame() {
        // A 1x1 grey PNG whose header claims 20000 x 20000 pixels (400 MB decoded: under
        // the `image` crate's own 512 MiB default limit, so it used to be allocated).
        let mut png = Vec::new();
        image::codecs::png::PngEncoder::new(&mut png)
            .write_image(&[0], 1, 1, image::ExtendedColorType::L8)
            .unwrap();
        // IHDR's width and height sit at bytes 16..24 (after the 8-byte signature and
        // the chunk's length and type).
        png[16..20].copy_from_slice(&20_000u32.to_be_bytes());
        png[20..24].copy_from_slice(&20_000u32.to_be_bytes());
        fix_png_crcs(&mut png);
        assert!(!must_not_crash("png", &png));
    }

    use image::ImageEncoder;
}
