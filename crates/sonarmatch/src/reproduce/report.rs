//! Assembling `REPORT/README.md`, `results.json` and the ROC figures from whatever steps
//! have finished.

use std::fmt::Write as _;

use std::path::{Component, Path, PathBuf};

use sonarmatch_core::eval::report::{self, PaperColumns, Results};
use sonarmatch_core::pairs::generate::NegativePool;

use sonarmatch_core::{Family, Method};

use super::seeds;
use super::steps::{
    read_record, record_state, runs_changed, Plan, RecordState, Step, StepInputs, StepRecord,
    PRESET_ENSEMBLE, SEEDS_SUFFIX,
};
use crate::fit::Preset;
use crate::Result;

/// What [`assemble`] wrote, for the caller to show.
#[derive(Debug, Clone, PartialEq)]
pub struct Assembled {
    /// The headline table (test split D, best first) as plain text.
    pub table: String,
    /// The report's Markdown file.
    pub readme: PathBuf,
    /// Steps whose records were left out, with why (made from other inputs).
    pub stale: Vec<(String, String)>,
    /// What a reader should take away, in one sentence (also in the report).
    pub takeaway: Option<String>,
}

/// `target` relative to the folder `base` (both made absolute first), so that a committed
/// report names its data without the path of the machine that made it.
pub fn relative_to(target: &Path, base: &Path) -> PathBuf {
    let absolute = |p: &Path| {
        std::fs::canonicalize(p).unwrap_or_else(|_| {
            std::env::current_dir()
                .map(|cwd| cwd.join(p))
                .unwrap_or_else(|_| p.to_path_buf())
        })
    };
    let (target, base) = (absolute(target), absolute(base));
    let t: Vec<Component> = target.components().collect();
    let b: Vec<Component> = base.components().collect();
    let common = t.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut rel = PathBuf::new();
    for _ in common..b.len() {
        rel.push("..");
    }
    for c in &t[common..] {
        rel.push(c);
    }
    if rel.as_os_str().is_empty() {
        rel.push(".");
    }
    rel
}

/// How the networks score test pairs, where not each pair as it is: a table that sets a
/// mirrored network beside plain methods says so.
fn test_views_note(b: &super::steps::Budget) -> String {
    let views = |v: sonarmatch_core::TestViews| v != sonarmatch_core::TestViews::Plain;
    match (b.test_views, b.descriptor_test_views) {
        (all, _) if views(all) => format!("; the networks score test pairs {}", all.name()),
        (_, Some(d)) if views(d) => {
            format!("; siamese-descriptor scores test pairs {}", d.name())
        }
        _ => String::new(),
    }
}

/// The machine, in a line: CPU model and the cores the process may use.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{cpu}, {cores} cores available, {}", std::env::consts::OS)
}

/// Writes the report from the finished steps made from the plan's inputs; returns the
/// headline table (test split D) for the terminal and the steps left out as stale.
pub fn assemble(plan: &Plan, title: &str) -> Result<Assembled> {
    let mut records: Vec<StepRecord> = Vec::new();
    let mut stale = Vec::new();
    // Every method step reads the same pair files under the same seed, so their inputs are
    // fingerprinted once here, not once a step (the files are tens of MB); the budget is
    // each method's own.
    let pairs_inputs = plan.inputs(&Step::Pairs)?;
    let mut method_inputs = None;
    let steps = plan.expand(&Step::all());
    for step in &steps {
        let record = plan.read_step_record(step)?;
        let now = match step {
            Step::Pairs => pairs_inputs.clone(),
            Step::Method(m) => {
                let shared = match &method_inputs {
                    Some(inputs) => inputs,
                    None => method_inputs.insert(plan.inputs(step)?),
                };
                match shared {
                    Some(inputs) => Some(StepInputs {
                        settings: plan.method_settings(*m)?,
                        ..inputs.clone()
                    }),
                    None => None,
                }
            }
            // Each seeds step's inputs name its network's own weights, the ensemble's every
            // network's.
            Step::Seeds(_) | Step::Preset(_) | Step::PresetEnsemble | Step::Ensemble => {
                plan.inputs(step)?
            }
        };
        let mut state = plan.pairs_written(step, record_state(record.as_ref(), now.as_ref()));
        if let (RecordState::Current, Some(r)) = (&state, &record) {
            if let Some(why) = runs_changed(plan, step, r)? {
                state = RecordState::Stale(why);
            }
        }
        match state {
            RecordState::Current => records.extend(record),
            RecordState::Stale(why) => stale.push((step.label(), why)),
            RecordState::Missing => {}
        }
    }
    if plan.seeds <= 1 {
        // Seeds records of an earlier run with --seeds: left out, and said so.
        for m in Method::of_family(Family::Network) {
            let step = Step::Seeds(m);
            if let Some(r) = read_record(&plan.record_path(&step))? {
                let n = r
                    .inputs
                    .as_ref()
                    .and_then(|i| i.settings.get("seeds"))
                    .and_then(|s| s.as_array())
                    .map_or(0, Vec::len);
                stale.push((
                    step.label(),
                    format!("it was made with --seeds {n} (give --seeds {n} to include it)"),
                ));
            }
        }
    }
    // Table 1 and the figures hold each method's own run; the seeds steps go to their
    // own section and summaries.
    let networks = seeds::collect(&records, plan.seed);
    let presets = seeds::preset_ensemble(&records);
    let (seeds_records, records): (Vec<StepRecord>, Vec<StepRecord>) =
        records.into_iter().partition(|r| {
            r.step.ends_with(SEEDS_SUFFIX)
                || r.step == PRESET_ENSEMBLE
                || Preset::from_name(&r.step).is_some()
        });
    let mut d = Results::new();
    let mut s = Results::new();
    for r in &records {
        if let Some(e) = &r.d {
            d.insert(r.step.clone(), e.clone());
        }
        if let Some(e) = &r.s {
            s.insert(r.step.clone(), e.clone());
        }
    }
    let mut md = String::new();
    let _ = writeln!(md, "# {title}\n");
    let beside = match plan.paper_columns {
        PaperColumns::Compare => "stand beside ours",
        PaperColumns::Reference => {
            "stand beside ours as references only: they were measured on the real water-tank \
             data under the full protocol, these were not"
        }
    };
    let _ = writeln!(
        md,
        "Regenerated by `sonarmatch reproduce` (sonarmatch {}). Every number below was measured \
         by the steps listed here; the paper's figures (Valdenegro-Toro 2017, as listed in \
         PROTOCOL.md) {beside}.\n",
        env!("CARGO_PKG_VERSION")
    );
    let takeaway = report::takeaway(&d);
    if let Some(t) = &takeaway {
        let _ = writeln!(md, "**Takeaway.** {t}\n");
    }
    // Missing are the steps a run takes by default (the presets' not under --quick).
    let defaults = plan.expand(&plan.default_steps());
    let missing: Vec<&Step> = defaults
        .iter()
        .filter(|step| {
            let label = step.label();
            let done = records.iter().any(|r| r.step == label)
                || networks.iter().any(|s| s.step() == label)
                || (label == PRESET_ENSEMBLE && presets.is_some());
            !done
        })
        .collect();
    if !missing.is_empty() {
        // A step left out as stale was run, under other inputs or runs: said apart from
        // the steps never run, and redone by the same command.
        let (out_of_date, not_run): (Vec<String>, Vec<String>) = missing
            .iter()
            .map(|s| s.label())
            .partition(|label| stale.iter().any(|(l, _)| l == label));
        let mut parts = Vec::new();
        if !not_run.is_empty() {
            parts.push(format!("steps not run yet: {}", not_run.join(", ")));
        }
        if !out_of_date.is_empty() {
            parts.push(format!(
                "steps out of date (their inputs or runs changed since): {}",
                out_of_date.join(", ")
            ));
        }
        // A seeds step is selected by its network's name.
        let mut names: Vec<&str> = missing.iter().map(|s| s.name()).collect();
        names.dedup();
        let _ = writeln!(
            md,
            "**Incomplete**: {}. `sonarmatch reproduce ... --steps {}` runs them.\n",
            parts.join("; "),
            names.join(",")
        );
    }
    md += &how_it_was_made(plan, &[records.as_slice(), &seeds_records].concat());

    let beyond = [
        seeds::markdown(&networks, presets.as_ref()),
        by_class_markdown(&records),
        retrieval_markdown(&records),
    ]
    .into_iter()
    .filter(|m| !m.is_empty())
    .collect::<Vec<_>>()
    .join("\n");
    let readme = report::write_report(
        &plan.out,
        &md,
        &d,
        &s,
        plan.paper_columns,
        &beyond,
        &seeds::results_extra(&networks, presets.as_ref()),
    )?;

    let mut headline: Vec<_> = d.values().map(|e| e.without_roc()).collect();
    headline.sort_by(|a, b| b.auc.total_cmp(&a.auc));
    Ok(Assembled {
        table: report::text_table(&headline),
        readme,
        stale,
        takeaway,
    })
}

/// The retrieval section: every step whose record holds `details.retrieval` (the siamese
/// networks' descriptors, SIFT's mean descriptor), in registry order.
/// "AUC by test class": for every step that recorded its split D figures by class, each
/// class's AUC (its matches against the negatives it is part of).
fn by_class_markdown(records: &[StepRecord]) -> String {
    // (step, [(class, AUC)]) of each step that has the figures.
    type ClassAucs = Vec<(String, Option<f64>)>;
    let per_step: Vec<(&str, ClassAucs)> = records
        .iter()
        .filter_map(|r| {
            let classes = r.details.pointer("/by_class_d/classes")?.as_array()?;
            let figures = classes
                .iter()
                .filter_map(|c| {
                    let name = c.get("class")?.as_str()?.to_string();
                    Some((name, c.get("auc").and_then(|a| a.as_f64())))
                })
                .collect();
            Some((r.step.as_str(), figures))
        })
        .collect();
    let mut classes: Vec<&str> = per_step
        .iter()
        .flat_map(|(_, f)| f.iter().map(|(c, _)| c.as_str()))
        .collect();
    classes.sort_unstable();
    classes.dedup();
    if classes.is_empty() {
        return String::new();
    }
    let mut md = String::from(
        "## Beyond the paper: AUC by test class, split D\n\n\
         Each class's matches against the negatives it takes part in (with another class or \
         with background), from the same scores as Table 1. `steps/<step>.json` has, under \
         `details.by_class_d`, the share called a match for every ordered pairing (class of \
         a | class of b).\n\n",
    );
    let _ = writeln!(md, "| method | {} |", classes.join(" | "));
    let _ = writeln!(md, "|---|{}", "---:|".repeat(classes.len()));
    for (step, figures) in &per_step {
        let cells: Vec<String> = classes
            .iter()
            .map(|c| {
                figures
                    .iter()
                    .find(|(name, _)| name == c)
                    .and_then(|(_, auc)| *auc)
                    .map_or_else(|| "-".to_string(), |a| format!("{a:.3}"))
            })
            .collect();
        let _ = writeln!(md, "| {step} | {} |", cells.join(" | "));
    }
    md
}

fn retrieval_markdown(records: &[StepRecord]) -> String {
    let mut rows = String::new();
    let mut failures = String::new();
    let cell = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.3}"));
    for r in records {
        let Some(ret) = r.details.get("retrieval") else {
            continue;
        };
        let model = ret.get("model").and_then(|m| m.as_str()).unwrap_or(&r.step);
        if let Some(e) = ret.get("error").and_then(|e| e.as_str()) {
            let _ = writeln!(failures, "- {}: not measured: {e}", r.step);
            continue;
        }
        // The same step's verification AUC, so that the descriptor's pairwise figure sits
        // beside its ranking figures.
        let mut cells = vec![format!(
            "| {model} | {} |",
            cell(r.d.as_ref().map(|e| e.auc))
        )];
        for split in ["d", "s"] {
            let o = ret.get(split).and_then(|x| x.get("overall"));
            let at = |k: u64| {
                o.and_then(|o| o.get("recall_at"))
                    .and_then(|v| v.as_array())
                    .and_then(|a| {
                        a.iter()
                            .find(|p| p.get(0).and_then(|x| x.as_u64()) == Some(k))
                            .and_then(|p| p.get(1).and_then(|x| x.as_f64()))
                    })
            };
            let map = o.and_then(|o| o.get("map")).and_then(|m| m.as_f64());
            cells.push(format!(
                " {} | {} | {} |",
                cell(map),
                cell(at(1)),
                cell(at(10))
            ));
        }
        rows += &cells.concat();
        rows.push('\n');
    }
    if rows.is_empty() && failures.is_empty() {
        return String::new();
    }
    let mut md = String::from(
        "## Beyond the paper: retrieval\n\n\
         One descriptor a test patch (the siamese branches, the descriptor network trained for \
         it, and the mean SIFT descriptor of a patch); every object patch queries all the \
         others, background patches included as distractors, and its positives are the other \
         objects of its class. mAP is the mean average precision; R@k the share of queries with \
         a positive among their k nearest (R@1: the best match is of the same class). D AUC is \
         the same step's verification AUC on the test pairs of split D (Table 1).\n\n\
         | descriptor | D AUC | D mAP | D R@1 | D R@10 | S mAP | S R@1 | S R@10 |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    md += &rows;
    if !failures.is_empty() {
        md.push('\n');
        md += &failures;
    }
    md
}

fn how_it_was_made(plan: &Plan, records: &[StepRecord]) -> String {
    let mut md = String::from("## How it was made\n\n");
    let _ = writeln!(
        md,
        "- Data: `{}` (relative to this report)",
        relative_to(&plan.data, &plan.out).display()
    );
    let _ = writeln!(
        md,
        "- Seed: {} (pairs, splits, training, bootstrap)",
        plan.seed
    );
    let _ = writeln!(
        md,
        "- Pairs: split D train classes {}; test classes {}; {} crops; partners of \
         object-object negatives drawn from the {}; {}/{}/{} pairs per object.",
        plan.pairs.train_classes.join(", "),
        plan.pairs.test_classes.join(", "),
        plan.pairs.crop,
        match plan.pairs.negatives_from {
            NegativePool::Side => "same side of the split",
            NegativePool::Any => "whole data set",
        },
        plan.pairs.counts.positives,
        plan.pairs.counts.object_negatives,
        plan.pairs.counts.background_negatives,
    );
    let b = &plan.budget;
    let cap = |v: Option<usize>| v.map_or("all".to_string(), |n| format!("at most {n}"));
    let _ = writeln!(
        md,
        "- Budget of the last run (each step's own is in the table below and its record): \
         {} epochs, batch {}, Adam learning rate {}, train pairs {}, validation pairs {}, \
         test pairs {}; device {}; initial weights {}; swapped pairs batched {}{}{}{}{}{}.",
        b.epochs,
        b.batch_size,
        b.learning_rate,
        match b.descriptor_train_pairs {
            Some(n) => format!(
                "{} ({} for siamese-descriptor)",
                cap(b.max_train_pairs),
                cap(Some(n))
            ),
            None => cap(b.max_train_pairs),
        },
        cap(b.max_val_pairs),
        cap(b.max_test_pairs),
        b.device.name(),
        b.init.name(),
        b.swap_batching.name(),
        b.weight_average
            .map_or(String::new(), |d| format!("; weights averaged, decay {d}")),
        test_views_note(b),
        match b.collapse_restarts {
            0 => String::new(),
            n => format!(
                "; a network whose first epoch ends collapsed (one score for every validation \
                 pair, or a validation AUC within two standard errors of chance) starts again \
                 from new weights, at most {}",
                match n {
                    1 => "once".to_string(),
                    n => format!("{n} times"),
                }
            ),
        },
        if b.hard_negative_weight == sonarmatch_nets::training::PAPER_HARD_NEGATIVE_WEIGHT {
            String::new()
        } else {
            format!(
                "; each obj-obj- training pair weighs {} in the networks' loss",
                b.hard_negative_weight
            )
        },
        if b.dropout == sonarmatch_nets::model::DROPOUT {
            String::new()
        } else {
            format!(
                "; dropout {} (the paper's {})",
                b.dropout,
                sonarmatch_nets::model::DROPOUT
            )
        }
    );
    let _ = writeln!(md, "- Machine: {}\n", machine());
    md += "| step | time | notes |\n|---|---:|---|\n";
    for r in records {
        let _ = writeln!(md, "| {} | {:.0} s | {} |", r.step, r.seconds, step_note(r));
    }
    md += "\nPer-step details (configurations, tuned thresholds, training history) are in \
           `steps/<step>.json`; `results.json` holds every row.\n";
    md
}

fn step_note(r: &StepRecord) -> String {
    let d = &r.details;
    if let Some(k) = d.get("keypoints_per_test_patch").and_then(|v| v.as_f64()) {
        let t = d
            .pointer("/params/detector_threshold")
            .and_then(|v| v.as_f64())
            .unwrap_or(f64::NAN);
        return format!(
            "{k:.1} keypoints per test patch; detector threshold {t:.3e} tuned on validation"
        );
    }
    if let Some(best) = d.pointer("/summary/best_epoch").and_then(|v| v.as_u64()) {
        let auc = d
            .pointer("/summary/best_val_auc")
            .and_then(|v| v.as_f64())
            .unwrap_or(f64::NAN);
        let restarts = match d.pointer("/summary/restarts").and_then(|v| v.as_u64()) {
            None | Some(0) => String::new(),
            Some(1) => "; restarted once after a collapsed first epoch".to_string(),
            Some(n) => format!("; restarted {n} times after collapsed first epochs"),
        };
        return format!(
            "{} epochs, batch {}, {} training pairs; best epoch {best} (validation AUC \
             {auc:.3}){restarts}",
            r.budget.epochs,
            r.budget.batch_size,
            r.budget
                .max_train_pairs
                .map_or("all".to_string(), |n| format!("at most {n}"))
        );
    }
    if r.step == PRESET_ENSEMBLE {
        let members = d
            .get("members")
            .and_then(|v| v.as_array())
            .map_or(0, Vec::len);
        return format!(
            "the mean match probability of the presets' {members} runs (every seed of each \
             `train --model` preset); trains nothing"
        );
    }
    if r.step == Step::Ensemble.label() {
        let members = d
            .get("members")
            .and_then(|v| v.as_array())
            .map_or(0, Vec::len);
        return format!(
            "the mean match probability of the {members} networks' own runs; trains nothing"
        );
    }
    if let Some(rows) = d.pointer("/train/fitted_rows").and_then(|v| v.as_u64()) {
        return format!("fitted on {rows} feature rows (pairs and their swapped copies)");
    }
    if let Some(seeds) = d.get("seeds").and_then(|v| v.as_array()) {
        let listed: Vec<String> = seeds
            .iter()
            .filter_map(|s| s.get("seed").and_then(|v| v.as_u64()))
            .map(|s| s.to_string())
            .collect();
        if let Some(preset) = d.get("preset").and_then(|v| v.as_str()) {
            let b = &r.budget;
            let schedule = r
                .inputs
                .as_ref()
                .and_then(|i| i.settings.pointer("/recipe/lr_schedule"))
                .and_then(|v| v.as_str())
                .unwrap_or("constant");
            return format!(
                "`train --model {preset}`, its own recipe whatever the budget above says but \
                 the device and the caps on pairs ({}{} epoch{}, batch {}, Adam learning rate {} \
                 with a {schedule} schedule{}{}{}), trained with seeds {}, {}; the ensemble of \
                 the {} runs",
                if b.batch_norm {
                    format!(
                        "batch normalisation with {} statistics, ",
                        b.norm_statistics.name()
                    )
                } else {
                    String::new()
                },
                b.epochs,
                if b.epochs == 1 { "" } else { "s" },
                b.batch_size,
                b.learning_rate,
                b.weight_average.map_or(String::new(), |d| format!(
                    ", weights averaged with decay {d}"
                )),
                // The paper's dropout goes unsaid, as in the budget line above.
                if b.dropout == sonarmatch_nets::model::DROPOUT {
                    String::new()
                } else {
                    format!(", dropout {}", b.dropout)
                },
                match b.test_views {
                    sonarmatch_core::TestViews::Plain => String::new(),
                    v => format!(", scored {}", v.name()),
                },
                listed.join(", "),
                r.budget
                    .max_train_pairs
                    .map_or("all training pairs".to_string(), |n| format!(
                        "at most {n} training pairs"
                    )),
                seeds.len()
            );
        }
        return format!(
            "trained again with seed{} {} under the same budget; the ensemble of all {} runs",
            if listed.len() == 1 { "" } else { "s" },
            listed.join(", "),
            seeds.len() + 1
        );
    }
    if let Some(p) = d.get("pairs") {
        return format!("pairs written: {p}");
    }
    String::new()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_presets_note_names_its_dropout_where_it_is_not_the_papers() {
        use super::super::steps::Budget;
        let note = |dropout: f64| {
            let mut budget = Budget::full();
            budget.epochs = 1;
            budget.dropout = dropout;
            step_note(&StepRecord {
                step: "best-descriptor".into(),
                inputs: None,
                seconds: 1.0,
                budget,
                d: None,
                s: None,
                details: serde_json::json!({"preset": "best-descriptor",
                    "seeds": [{"seed": 42}, {"seed": 43}]}),
            })
        };
        let without = note(0.0);
        assert!(without.contains("1 epoch, batch 128"), "{without}");
        assert!(without.contains(", dropout 0)"), "{without}");
        assert!(without.contains("seeds 42, 43"), "{without}");
        assert!(!note(sonarmatch_nets::model::DROPOUT).contains("dropout"));
    }

    #[test]
    fn the_budget_line_says_which_networks_score_mirrored() {
        use super::super::steps::Budget;
        use sonarmatch_core::TestViews;
        assert_eq!(test_views_note(&Budget::full()), "");
        assert_eq!(
            test_views_note(&Budget::quick()),
            "; siamese-descriptor scores test pairs mirrored"
        );
        let mut all = Budget::full();
        all.test_views = TestViews::Mirrored;
        assert_eq!(
            test_views_note(&all),
            "; the networks score test pairs mirrored"
        );
    }

    fn record(step: &str, details: serde_json::Value) -> StepRecord {
        StepRecord {
            step: step.into(),
            inputs: None,
            seconds: 1.0,
            budget: super::super::steps::Budget::quick(),
            d: Some(
                serde_json::from_value(serde_json::json!({
                    "scorer": step, "pairs": 4, "positives": 2, "threshold": 0.5, "auc": 0.75,
                    "auc_ci": [0.5, 1.0], "bootstrap_resamples": 0, "bootstrap_seed": 0,
                    "fpr95": 0.5, "accuracy": 0.75, "mean_accuracy": null, "per_kind": {},
                    "per_kind_pairs": {}
                }))
                .unwrap(),
            ),
            s: None,
            details,
        }
    }

    #[test]
    fn retrieval_rows_come_from_the_records_that_have_them() {
        let figures = |map: f64, r1: f64, r10: f64| {
            serde_json::json!({"overall": {"queries": 3, "map": map,
                "recall_at": [[1, r1], [5, 0.9], [10, r10]]}})
        };
        let records = vec![
            record("two-chan-class", serde_json::json!({})),
            record(
                "sift",
                serde_json::json!({"retrieval": {"model": "sift-mean", "d": figures(0.5, 0.25, 0.75)}}),
            ),
            record(
                "siamese-descriptor",
                serde_json::json!({"retrieval": {"model": "siamese-descriptor",
                    "d": figures(0.8124, 0.5, 1.0), "s": figures(0.9, 1.0, 1.0)}}),
            ),
        ];
        let md = retrieval_markdown(&records);
        assert!(md.starts_with("## Beyond the paper: retrieval"));
        // record() gives every step a D evaluation of AUC 0.75.
        assert!(
            md.contains("| sift-mean | 0.750 | 0.500 | 0.250 | 0.750 | - | - | - |"),
            "{md}"
        );
        assert!(
            md.contains(
                "| siamese-descriptor | 0.750 | 0.812 | 0.500 | 1.000 | 0.900 | 1.000 | 1.000 |"
            ),
            "{md}"
        );
        assert!(!md.contains("two-chan-class"));
        assert_eq!(retrieval_markdown(&records[..1]), "");
        // A figure the record lacks is a dash, never a zero; a failure is said, not hidden.
        let partial = vec![
            record(
                "siamese-class",
                serde_json::json!({"retrieval": {"model": "siamese-class",
                    "d": {"overall": {"queries": 3, "map": 0.25, "recall_at": [[1, 0.5]]}}}}),
            ),
            record(
                "siamese-score",
                serde_json::json!({"retrieval": {"error": "no query has a positive"}}),
            ),
        ];
        let md = retrieval_markdown(&partial);
        assert!(
            md.contains("| siamese-class | 0.750 | 0.250 | 0.500 | - | - | - | - |"),
            "{md}"
        );
        assert!(
            md.contains("- siamese-score: not measured: no query has a positive"),
            "{md}"
        );
    }

    #[test]
    fn by_class_rows_list_every_class_with_a_dash_where_one_is_missing() {
        let classes = |v: serde_json::Value| serde_json::json!({"by_class_d": {"classes": v}});
        let records = vec![
            record("sift", serde_json::json!({})),
            record(
                "orb",
                classes(serde_json::json!([
                    {"class": "Valve", "auc": 0.8125},
                    {"class": "Can", "auc": null}
                ])),
            ),
            record(
                "two-chan-class",
                classes(serde_json::json!([{"class": "Can", "auc": 0.5}])),
            ),
        ];
        let md = by_class_markdown(&records);
        assert!(md.contains("| method | Can | Valve |"), "{md}");
        assert!(md.contains("| orb | - | 0.812 |"), "{md}");
        assert!(md.contains("| two-chan-class | 0.500 | - |"), "{md}");
        assert!(!md.contains("| sift"), "{md}");
        assert_eq!(by_class_markdown(&records[..1]), "");
    }

    #[test]
    fn relative_paths_climb_and_descend() {
        let root = tempfile::tempdir().unwrap();
        let data = root.path().join("shared/data/watertank");
        let out = root.path().join("main/docs/results/watertank");
        std::fs::create_dir_all(&data).unwrap();
        std::fs::create_dir_all(&out).unwrap();
        assert_eq!(
            relative_to(&data, &out),
            Path::new("../../../../shared/data/watertank")
        );
        assert_eq!(relative_to(&out, &out), Path::new("."));
        assert_eq!(relative_to(&out.join("x"), &out), Path::new("x"));
    }
}
