//! `sonarmatch pairs`: make pair files from labelled frames (Algorithm 1), import CSV
//! pairs, summarise a pair file, draw a contact sheet.

use std::path::{Path, PathBuf};

use clap::{Subcommand, ValueEnum};
use sonarmatch::core::data::{crops, csv_pairs, Dataset};

use crate::reporter::Terminal;
use sonarmatch::core::pairs::audit::{audit_backgrounds, BackgroundAudit};
use sonarmatch::core::pairs::generate::{NegativePool, PairCounts};
use sonarmatch::core::pairs::make::{self, BackgroundCheck, BackgroundPlace, PairParams};
use sonarmatch::core::pairs::split::SplitKind;
use sonarmatch::core::pairs::{format, sheet, PairSet};
use sonarmatch::core::patch::CropMode;

/// Make patch pairs from box-labelled frames, or work with pair files.
///
/// With --data: cuts 96x96 patches from every labelled object and pairs each with 10 other
/// objects of its class (match), 5 objects of other classes and 5 background patches (no
/// match), the paper's Algorithm 1. Split d writes OUT/train.pairs, OUT/val.pairs and
/// OUT/test.pairs (test = classes never seen in training); split s writes OUT/test.pairs
/// (a held-out 15% of the frames).
///
/// Examples:
///   sonarmatch pairs --data watertank --split d --out d/
///   sonarmatch pairs info d/test.pairs --json
///   sonarmatch pairs sheet d/test.pairs --out sheet.png
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    command: Option<PairsCommand>,
    #[command(flatten)]
    make: MakeArgs,
}

#[derive(Debug, Subcommand)]
enum PairsCommand {
    /// Turn a CSV of image pairs (a,b,label[,kind], paths relative to the CSV) into a pair file.
    ImportCsv {
        /// The CSV file.
        csv: PathBuf,
        /// The pair file to write.
        #[arg(long)]
        out: PathBuf,
        /// The first line is a header, whatever it holds (by default it is one only when
        /// it is exactly `a,b,label` or `a,b,label,kind`).
        #[arg(long, conflicts_with = "no_header")]
        header: bool,
        /// Every line is a pair, the first too.
        #[arg(long)]
        no_header: bool,
    },
    /// Summarise a pair file: pairs, positives, kinds, classes, how it was made.
    ///
    /// With --data, also re-test every background patch as it was actually cut (with
    /// square crops, the max(w, h) square around the drawn box) against its frame's fan
    /// and boxes, and count those that show the fan's edge or an object.
    Info {
        /// The pair file.
        file: PathBuf,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
        /// The data set the file was made from, to audit its background patches.
        #[arg(long)]
        data: Option<PathBuf>,
    },
    /// Draw a contact sheet of sample pairs of each kind (like the paper's Fig. 1): a row
    /// per kind, a frame coloured by label, each patch captioned with its class.
    Sheet {
        /// The pair file.
        file: PathBuf,
        /// The PNG to write.
        #[arg(long)]
        out: PathBuf,
        /// Pairs shown per kind.
        #[arg(long, default_value_t = 6)]
        per_kind: usize,
        /// Seed for picking the pairs shown.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum SplitArg {
    /// Unseen objects: train classes vs. test classes.
    D,
    /// Same objects: 15% of the frames held out.
    S,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum CropArg {
    /// A square of side max(w,h) centred on the box; the object keeps its aspect.
    Square,
    /// The box itself, stretched to 96x96.
    Stretch,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum PoolArg {
    /// Partners from the same side of the split only.
    Side,
    /// Partners from any class of the data set (Algorithm 1 read literally).
    Any,
}

#[derive(Debug, clap::Args)]
struct MakeArgs {
    /// Data set folder: Images/ + BoxAnnotations/ (water-tank or Pascal VOC XML), or a
    /// crop set (one folder per class of PNG crops, optional background/ folder).
    #[arg(long, required = true)]
    data: Option<PathBuf>,
    /// Which split to make.
    #[arg(long, value_enum, default_value = "d")]
    split: SplitArg,
    /// Folder for the pair files (created if missing).
    #[arg(long, required = true)]
    out: Option<PathBuf>,
    /// Seed for every random choice (split, partners, background boxes).
    #[arg(long, default_value_t = 42)]
    seed: u64,
    /// Matching pairs per object.
    #[arg(long, default_value_t = 10)]
    positives: usize,
    /// Object-object non-matching pairs per object.
    #[arg(long, default_value_t = 5)]
    object_negatives: usize,
    /// Object-background non-matching pairs per object.
    #[arg(long, default_value_t = 5)]
    background_negatives: usize,
    /// How a box becomes a patch.
    #[arg(long, value_enum, default_value = "square")]
    crop: CropArg,
    /// Where object-object negatives find their partner.
    #[arg(long, value_enum, default_value = "side")]
    negatives_from: PoolArg,
    /// Split D's train classes, comma-separated (default: the water-tank protocol's).
    #[arg(long, value_delimiter = ',')]
    train_classes: Option<Vec<String>>,
    /// Split D's test (unseen) classes, comma-separated (default: Valve, Shampoo-bottle,
    /// Standing-bottle).
    #[arg(long, value_delimiter = ',')]
    test_classes: Option<Vec<String>>,
    /// Classes that are not objects but still count as ground truth for background overlap.
    #[arg(long, value_delimiter = ',', default_value = "Wall")]
    ignore_classes: Vec<String>,
    /// Share of D's train objects held out for validation (early stopping).
    #[arg(long, default_value_t = 0.1, conflicts_with = "val_classes")]
    val_fraction: f64,
    /// Instead of a share of every train class, hold these train classes out whole for
    /// validation (comma-separated): then validation, like the test side, is classes the
    /// network never trained on, e.g. --val-classes Hook,Propeller. Split d only; hold out
    /// at least 2 and keep at least 2 (object-object negatives need two classes a side);
    /// not with --negatives-from any, which would pair them with training objects.
    #[arg(long, value_delimiter = ',')]
    val_classes: Option<Vec<String>>,
    /// Share of frames in S's test side.
    #[arg(long, default_value_t = 0.15)]
    s_test_fraction: f64,
    /// What must lie inside the fan and overlap no box by IoU 0.1 for a background patch:
    /// the drawn box (PROTOCOL.md) or the region actually cut, the square around it (with
    /// square crops; stretched crops cut the box itself, so there the two are one).
    /// `pairs info FILE --data DIR` counts how often they differ.
    #[arg(long, value_enum, default_value = "box")]
    background_check: CheckArg,
    /// Where a background box may lie in its frame: anywhere (uniformly, PROTOCOL.md) or
    /// edge-matched (drawn again until its patch shows the fan's edge exactly when the
    /// patch of the object whose size it took does), so that backgrounds show the edge as
    /// often as the objects do (`pairs info FILE --data DIR` counts both). Frame data
    /// sets only.
    #[arg(long, value_enum, default_value = "anywhere")]
    background_place: PlaceArg,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum PlaceArg {
    /// Uniformly at random in the frame.
    Anywhere,
    /// Showing the fan's edge as often as the objects.
    EdgeMatched,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum CheckArg {
    /// The drawn w x h box.
    Box,
    /// The region cut for the patch.
    Cut,
}

/// Turns the command line into the core's validated parameters.
fn params(args: &MakeArgs) -> anyhow::Result<PairParams> {
    let split = match args.split {
        SplitArg::D => SplitKind::D,
        SplitArg::S => SplitKind::S,
    };
    let mut p = PairParams::watertank(split, args.seed);
    p.counts = PairCounts {
        positives: args.positives,
        object_negatives: args.object_negatives,
        background_negatives: args.background_negatives,
    };
    p.crop = match args.crop {
        CropArg::Square => CropMode::Square,
        CropArg::Stretch => CropMode::Stretch,
    };
    p.negatives_from = match args.negatives_from {
        PoolArg::Side => NegativePool::Side,
        PoolArg::Any => NegativePool::Any,
    };
    if let Some(c) = &args.train_classes {
        p.train_classes = c.clone();
    }
    if let Some(c) = &args.test_classes {
        p.test_classes = c.clone();
    }
    p.ignored_classes = args.ignore_classes.clone();
    p.val_fraction = args.val_fraction;
    p.val_classes = args.val_classes.clone().unwrap_or_default();
    p.s_test_fraction = args.s_test_fraction;
    p.background_check = match args.background_check {
        CheckArg::Box => BackgroundCheck::Box,
        CheckArg::Cut => BackgroundCheck::Cut,
    };
    p.background_place = match args.background_place {
        PlaceArg::Anywhere => BackgroundPlace::Anywhere,
        PlaceArg::EdgeMatched => BackgroundPlace::EdgeMatched,
    };
    Ok(p.check()?)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Some(PairsCommand::ImportCsv {
            csv,
            out,
            header,
            no_header,
        }) => {
            let header = match (header, no_header) {
                (true, _) => csv_pairs::Header::Yes,
                (_, true) => csv_pairs::Header::No,
                _ => csv_pairs::Header::Auto,
            };
            let set = csv_pairs::import(&csv, header)?;
            sonarmatch::core::io::refuse_output_over_input(&out, &[&csv])?;
            format::write(&set, &out)?;
            println!(
                "{}: {} pairs, {} patches",
                out.display(),
                set.len(),
                set.patches.len()
            );
            Ok(())
        }
        Some(PairsCommand::Info { file, json, data }) => info(&file, json, data.as_deref()),
        Some(PairsCommand::Sheet {
            file,
            out,
            per_kind,
            seed,
        }) => {
            sonarmatch::core::io::refuse_output_over_input(&out, &[&file])?;
            let set = format::read(&file)?;
            sheet::write_sheet(&set, per_kind, seed, &out)?;
            println!("wrote {}", out.display());
            Ok(())
        }
        None => make_pairs(&args.make),
    }
}

fn make_pairs(args: &MakeArgs) -> anyhow::Result<()> {
    let (Some(data), Some(out)) = (&args.data, &args.out) else {
        anyhow::bail!("--data and --out are required");
    };
    let params = params(args)?;
    let staged = sonarmatch::core::io::OutputSet::begin(out, format::is_set_entry)?;
    let started = std::time::Instant::now();
    let sets = if crops::is_crop_set(data) {
        let set = crops::load(data)?;
        eprintln!(
            "crop set {}: {} objects, {} background crops",
            data.display(),
            set.objects.len(),
            set.backgrounds.len()
        );
        make::make_from_crops(&set, &params)?
    } else {
        let (dataset, report) = Dataset::load(data, &Terminal)?;
        eprintln!("{}: {}", data.display(), report.layout);
        print_warnings(&report.warnings);
        let (sets, warnings) = make::make_from_frames(&dataset, &params, &Terminal)?;
        print_warnings(&warnings);
        sets
    };
    for (side, set) in &sets {
        let path = out.join(format!("{side}.pairs"));
        format::write(set, &staged.path().join(format!("{side}.pairs")))?;
        println!(
            "{}: {} pairs ({} positive) from {} objects",
            path.display(),
            set.len(),
            set.positives(),
            set.class_counts().iter().map(|(_, n)| n).sum::<usize>()
        );
    }
    staged.commit()?;
    let total: usize = sets.iter().map(|(_, s)| s.len()).sum();
    let secs = started.elapsed().as_secs_f64();
    eprintln!(
        "{total} pairs in {secs:.1} s ({:.0} pairs/s)",
        total as f64 / secs.max(1e-9)
    );
    Ok(())
}

/// Warnings are counted and shown, a few in full, so that nothing is dropped silently.
pub fn print_warnings(warnings: &[String]) {
    const SHOWN: usize = 10;
    if warnings.is_empty() {
        return;
    }
    eprintln!("{} warning(s):", warnings.len());
    for w in warnings.iter().take(SHOWN) {
        eprintln!("  {w}");
    }
    if warnings.len() > SHOWN {
        eprintln!("  ... and {} more", warnings.len() - SHOWN);
    }
}

/// The background audit of `set` against the data set at `data`, with the crop mode and
/// IoU limit its metadata records.
fn background_audit(file: &Path, set: &PairSet, data: &Path) -> anyhow::Result<BackgroundAudit> {
    let params = set.meta.get("params");
    let crop: CropMode = params
        .and_then(|p| p.get("crop"))
        .and_then(|c| serde_json::from_value(c.clone()).ok())
        .ok_or_else(|| {
            anyhow::anyhow!(
                "{}: the metadata does not say how patches were cut (not made by `sonarmatch \
                 pairs --data`), so its backgrounds cannot be audited",
                file.display()
            )
        })?;
    let max_iou = params
        .and_then(|p| p.get("max_background_iou"))
        .and_then(|v| v.as_f64())
        .map_or(make::DEFAULT_MAX_BACKGROUND_IOU, |v| v as f32);
    if crops::is_crop_set(data) {
        anyhow::bail!(
            "{} is a crop set: its patches were not cut from frames, so there is nothing to \
             re-test (the audit is for files made from box-labelled frames)",
            data.display()
        );
    }
    let (dataset, report) = Dataset::load(data, &Terminal)?;
    print_warnings(&report.warnings);
    audit_backgrounds(set, &dataset, crop, max_iou)
        .map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))
}

fn info(file: &Path, json: bool, data: Option<&Path>) -> anyhow::Result<()> {
    let set: PairSet = format::read(file)?;
    let audit = data.map(|d| background_audit(file, &set, d)).transpose()?;
    let kinds: serde_json::Map<String, serde_json::Value> = set
        .kind_counts()
        .into_iter()
        .map(|(k, n)| (k.as_str().to_string(), n.into()))
        .collect();
    let classes: serde_json::Map<String, serde_json::Value> = set
        .class_counts()
        .into_iter()
        .map(|(c, n)| (c, n.into()))
        .collect();
    let background = set.patch_info.iter().filter(|i| i.class.is_none()).count();
    if json {
        let value = serde_json::json!({
            "file": file.display().to_string(),
            "pairs": set.len(),
            "positives": set.positives(),
            "patches": set.patches.len(),
            "background_patches": background,
            "kinds": kinds,
            "classes": classes,
            "meta": set.meta,
        });
        let mut value = value;
        if let Some(a) = &audit {
            value["background_audit"] = serde_json::to_value(a)?;
        }
        println!("{}", serde_json::to_string_pretty(&value)?);
        return Ok(());
    }
    println!("{}", file.display());
    println!(
        "  pairs      {} ({} positive, {:.1}%)",
        set.len(),
        set.positives(),
        100.0 * set.positives() as f64 / set.len().max(1) as f64
    );
    println!(
        "  patches    {} ({background} background)",
        set.patches.len()
    );
    for (k, n) in set.kind_counts() {
        println!("  {:<10} {n}", k.as_str());
    }
    println!("  classes (objects):");
    for (c, n) in set.class_counts() {
        println!("    {c:<18} {n}");
    }
    for key in ["split", "side", "seed", "dataset"] {
        if let Some(v) = set.meta.get(key) {
            println!("  {key:<10} {v}");
        }
    }
    // The choices a reader of a file most needs to know (the JSON form has them all).
    let params = set.meta.get("params");
    for (key, label) in [
        ("crop", "crop"),
        ("val_classes", "validation classes"),
        ("background_check", "background check"),
        ("background_place", "background place"),
    ] {
        if let Some(v) = params.and_then(|p| p.get(key)) {
            println!("  {label:<10} {v}");
        }
    }
    if let Some(a) = &audit {
        let share = |n: usize| 100.0 * n as f64 / a.patches.max(1) as f64;
        println!("  background patches as cut ({} crops):", a.crop);
        println!(
            "    leave the fan       {} of {} ({:.1}%)",
            a.cut_leaves_fan,
            a.patches,
            share(a.cut_leaves_fan)
        );
        println!(
            "    overlap a box       {} ({:.1}%, IoU at or above the limit)",
            a.cut_overlaps_box,
            share(a.cut_overlaps_box)
        );
        println!(
            "    hold half a box     {} ({:.1}%)",
            a.cut_holds_half_a_box,
            share(a.cut_holds_half_a_box)
        );
        println!("    any of these        {} ({:.1}%)", a.any, share(a.any));
        println!(
            "  object patches as cut: {} of {} leave the fan ({:.1}%)",
            a.objects_cut_leaves_fan,
            a.objects,
            100.0 * a.objects_cut_leaves_fan as f64 / a.objects.max(1) as f64
        );
    }
    Ok(())
}
