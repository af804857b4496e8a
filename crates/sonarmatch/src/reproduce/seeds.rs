//! What one training run is worth (issue 13): each network's AUC over its training seeds,
//! the recipe a user should pick ("sonarmatch best": the preset `train --model best` where
//! its step ran, else the network chosen on validation only) and the ensemble of its seeds
//! ("sonarmatch ensemble": the presets' runs together where their ensemble's step ran),
//! from the records of the networks' own steps, of their seeds steps, of the presets' steps
//! and of the presets' ensemble.

use std::fmt::Write as _;

use serde_json::{json, Map, Value};
use sonarmatch_core::eval::report::NETWORK_ENSEMBLE;
use sonarmatch_core::eval::Evaluation;

use super::steps::{StepInputs, StepRecord, PRESET_ENSEMBLE, SEEDS_SUFFIX};
use crate::fit::Preset;

/// One training seed of a network: its validation AUC (on the training classes, what
/// selection may look at) and its test AUCs.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedRun {
    pub seed: u64,
    pub val_auc: Option<f64>,
    pub d_auc: f64,
    pub s_auc: Option<f64>,
}

/// A network's seeds, or a preset's, and the ensemble of all of them.
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkSeeds {
    /// The network's name, or the preset's.
    pub method: String,
    /// The preset's network where these are a preset's seeds.
    pub preset_of: Option<String>,
    /// A network's own step's run first, then the seeds step's; a preset's in its seeds'
    /// order.
    pub runs: Vec<SeedRun>,
    pub ensemble_d: Evaluation,
    pub ensemble_s: Option<Evaluation>,
}

/// The presets' runs as one ensemble: the record of [`PRESET_ENSEMBLE`]'s step.
#[derive(Debug, Clone, PartialEq)]
pub struct PresetEnsemble {
    /// The run directories averaged, relative to the report folder.
    pub members: Vec<String>,
    pub d: Evaluation,
    pub s: Option<Evaluation>,
}

/// Whether a seeds, preset or presets' ensemble record holds what its inputs say it was
/// made of: every seed's figures (a seeds step's after its network's own seed), or every
/// member (the networks' ensemble: as many members as its inputs name), and the
/// ensemble's figures on D (and on S, but for the networks' ensemble). Any other record is. A record cut short or
/// edited by hand that fails this is redone, as a stale one is
/// ([`super::steps::record_state`]).
pub fn well_formed(r: &StepRecord) -> bool {
    let seeds = |skip: usize| {
        let runs: Option<Vec<SeedRun>> = r
            .details
            .get("seeds")
            .and_then(Value::as_array)
            .and_then(|a| a.iter().map(seed_run).collect());
        match (runs, r.inputs.as_ref().and_then(input_seeds)) {
            (Some(runs), Some(named)) => {
                named.len() > skip
                    && named[skip..]
                        .iter()
                        .copied()
                        .eq(runs.iter().map(|r| r.seed))
            }
            _ => false,
        }
    };
    // Both splits' figures, the ensemble's and every seed's: these steps measure both.
    let both = r.d.is_some()
        && r.s.is_some()
        && r.details
            .get("seeds")
            .and_then(Value::as_array)
            .is_some_and(|runs| {
                runs.iter()
                    .all(|s| s.get("s_auc").is_some_and(Value::is_f64))
            });
    if Preset::from_name(&r.step).is_some() {
        both && r.details.get("network").is_some_and(Value::is_string) && seeds(0)
    } else if r.step.ends_with(SEEDS_SUFFIX) {
        both && seeds(1)
    } else if r.step == NETWORK_ENSEMBLE {
        let count = |v: Option<&Value>| v.and_then(Value::as_array).map(Vec::len);
        let named = count(r.inputs.as_ref().and_then(|i| i.settings.get("members")));
        r.d.is_some() && named.is_some() && named == count(r.details.get("members"))
    } else if r.step == PRESET_ENSEMBLE {
        let named = r.inputs.as_ref().and_then(|i| i.settings.get("members"));
        r.s.is_some()
            && preset_ensemble(std::slice::from_ref(r))
                .is_some_and(|p| named.is_some_and(|n| *n == json!(p.members)))
    } else {
        true
    }
}

/// The presets' ensemble among `records`, if its step ran and its record parses (whether
/// it holds the members its inputs name is [`well_formed`]'s check).
pub fn preset_ensemble(records: &[StepRecord]) -> Option<PresetEnsemble> {
    let r = records.iter().find(|r| r.step == PRESET_ENSEMBLE)?;
    Some(PresetEnsemble {
        members: r
            .details
            .get("members")?
            .as_array()?
            .iter()
            .map(|m| m.as_str().map(String::from))
            .collect::<Option<Vec<_>>>()?,
        d: r.d.as_ref()?.without_roc(),
        s: r.s.as_ref().map(Evaluation::without_roc),
    })
}

/// "sonarmatch ensemble" beside "sonarmatch best" `b`: the presets' ensemble where `b` is
/// a preset and that ensemble ran, else the ensemble of `b`'s seeds.
struct Chosen<'a> {
    method: &'a str,
    members: usize,
    d: &'a Evaluation,
    s: Option<&'a Evaluation>,
    /// How the report's sentence says what was averaged.
    what: String,
}

fn sonarmatch_ensemble<'a>(b: &'a NetworkSeeds, presets: Option<&'a PresetEnsemble>) -> Chosen<'a> {
    match presets.filter(|_| b.preset_of.is_some()) {
        Some(p) => Chosen {
            method: PRESET_ENSEMBLE,
            members: p.members.len(),
            d: &p.d,
            s: p.s.as_ref(),
            what: format!(
                "the presets' {} runs averaged (`{PRESET_ENSEMBLE}`: every seed of every \
                 `train --model` preset above; {PRESET_ENSEMBLE_CHOSEN_BY})",
                p.members.len()
            ),
        },
        None => Chosen {
            method: &b.method,
            members: b.runs.len(),
            d: &b.ensemble_d,
            s: b.ensemble_s.as_ref(),
            what: format!("its {} seeds averaged", b.runs.len()),
        },
    }
}

/// The mean and the sample standard deviation (`None` for fewer than two values).
pub fn mean_sd(values: &[f64]) -> Option<(f64, Option<f64>)> {
    if values.is_empty() {
        return None;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let sd = (values.len() > 1)
        .then(|| (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    Some((mean, sd))
}

impl NetworkSeeds {
    /// As the report's tables name it: a preset as its `--model` value and its network.
    fn display_name(&self) -> String {
        match &self.preset_of {
            Some(network) => format!("`--model {}` ({network})", self.method),
            None => self.method.clone(),
        }
    }

    /// The label of the step whose record holds the seeds.
    pub fn step(&self) -> String {
        match self.preset_of {
            Some(_) => self.method.clone(),
            None => format!("{}{SEEDS_SUFFIX}", self.method),
        }
    }
    fn d(&self) -> Vec<f64> {
        self.runs.iter().map(|r| r.d_auc).collect()
    }
    fn s(&self) -> Option<Vec<f64>> {
        self.runs.iter().map(|r| r.s_auc).collect()
    }
    /// The mean validation AUC over seeds, when every seed has one.
    fn val(&self) -> Option<f64> {
        let v: Option<Vec<f64>> = self.runs.iter().map(|r| r.val_auc).collect();
        mean_sd(&v?).map(|(m, _)| m)
    }
}

/// The validation AUC a network step recorded (its best epoch's).
fn record_val_auc(r: &StepRecord) -> Option<f64> {
    r.details
        .pointer("/summary/best_val_auc")
        .and_then(Value::as_f64)
}

/// One seed's figures as a seeds or preset step records them.
fn seed_run(r: &Value) -> Option<SeedRun> {
    Some(SeedRun {
        seed: r.get("seed")?.as_u64()?,
        val_auc: r.get("val_auc").and_then(Value::as_f64),
        d_auc: r.get("d_auc")?.as_f64()?,
        s_auc: r.get("s_auc").and_then(Value::as_f64),
    })
}

/// The training seeds a seeds or preset step's inputs name, if they name them.
pub(crate) fn input_seeds(inputs: &StepInputs) -> Option<Vec<u64>> {
    inputs
        .settings
        .get("seeds")?
        .as_array()?
        .iter()
        .map(Value::as_u64)
        .collect()
}

/// Every network with both its own record and a seeds record, in the order of `records`,
/// then every preset with a record; a record that is not [`well_formed`] is left out (the
/// steps redo such a record, and the report names it as stale). `seed` is the plan's (that
/// of the networks' own steps).
pub fn collect(records: &[StepRecord], seed: u64) -> Vec<NetworkSeeds> {
    let presets = records.iter().filter_map(|r| {
        Preset::from_name(&r.step)?;
        let n = NetworkSeeds {
            method: r.step.clone(),
            preset_of: Some(r.details.get("network")?.as_str()?.to_string()),
            runs: r
                .details
                .get("seeds")?
                .as_array()?
                .iter()
                .map(seed_run)
                .collect::<Option<Vec<_>>>()?,
            ensemble_d: r.d.as_ref()?.without_roc(),
            ensemble_s: r.s.as_ref().map(Evaluation::without_roc),
        };
        well_formed(r).then_some(n)
    });
    records
        .iter()
        .filter_map(|seeds| {
            let method = seeds.step.strip_suffix(SEEDS_SUFFIX)?;
            let own = records.iter().find(|r| r.step == method)?;
            let mut runs = vec![SeedRun {
                seed,
                val_auc: record_val_auc(own),
                d_auc: own.d.as_ref()?.auc,
                s_auc: own.s.as_ref().map(|e| e.auc),
            }];
            for r in seeds.details.get("seeds")?.as_array()? {
                runs.push(seed_run(r)?);
            }
            if !well_formed(seeds) {
                return None;
            }
            Some(NetworkSeeds {
                method: method.to_string(),
                preset_of: None,
                runs,
                ensemble_d: seeds.d.as_ref()?.without_roc(),
                ensemble_s: seeds.s.as_ref().map(Evaluation::without_roc),
            })
        })
        .chain(presets)
        .collect()
}

/// The recipe to pick: the preset `best`, whose recipe the ablations chose; without it, the
/// network with the highest mean validation AUC over its seeds (the first on a tie), so
/// that the test classes choose nothing (another preset, an ensemble partner, is not
/// picked).
pub fn best(networks: &[NetworkSeeds]) -> Option<&NetworkSeeds> {
    if let Some(preset) = networks
        .iter()
        .find(|n| n.preset_of.is_some() && n.method == Preset::Best.name())
    {
        return Some(preset);
    }
    networks
        .iter()
        .filter(|n| n.preset_of.is_none() && n.val().is_some())
        .fold(None, |best: Option<&NetworkSeeds>, n| match best {
            Some(b) if b.val() >= n.val() => Some(b),
            _ => Some(n),
        })
}

const CHOSEN_BY: &str = "the highest mean validation AUC over seeds (training classes only)";
/// How a preset was chosen, said plainly: on split D's test classes, over other seeds.
const PRESET_CHOSEN_BY: &str = "the preset, whose recipe docs/results/ablations.md chose \
     by its AUC on the water-tank data's split D (the pairs of seed 42, training seeds 1-12): \
     on those test pairs its figure here is optimistic, since their classes chose the recipe; \
     validation and these training seeds chose nothing";

/// How the presets' ensemble was chosen, said as plainly.
const PRESET_ENSEMBLE_CHOSEN_BY: &str = "its members' recipes were chosen as `best`'s was, by \
     the AUC of twelve runs (training seeds 7-12) as one ensemble on the water-tank data's \
     split D (the pairs of seed 42), so its figure on those test pairs is optimistic too";

/// How `b` came to be "sonarmatch best".
fn chosen_by(b: &NetworkSeeds) -> &'static str {
    if b.preset_of.is_some() {
        PRESET_CHOSEN_BY
    } else {
        CHOSEN_BY
    }
}

/// `results.json`'s summaries: `seeds` (each network's figures by seed), and under `d` and
/// `s` the `best` network (its mean AUC over seeds, and each seed's) and the `ensemble`:
/// the presets' ensemble where it ran beside a preset, else that of `best`'s seeds. Empty
/// without seeds records.
pub fn results_extra(
    networks: &[NetworkSeeds],
    presets: Option<&PresetEnsemble>,
) -> Map<String, Value> {
    let mut extra = Map::new();
    if networks.is_empty() {
        return extra;
    }
    let per_network: Map<String, Value> = networks
        .iter()
        .map(|n| {
            let d = mean_sd(&n.d());
            let s = n.s().and_then(|s| mean_sd(&s));
            let value = json!({
                "seeds": n.runs.iter().map(|r| r.seed).collect::<Vec<_>>(),
                "val_auc": n.runs.iter().map(|r| r.val_auc).collect::<Vec<_>>(),
                "d_auc": n.d(),
                "s_auc": n.runs.iter().map(|r| r.s_auc).collect::<Vec<_>>(),
                "d_mean": d.map(|x| x.0), "d_sd": d.and_then(|x| x.1),
                "s_mean": s.map(|x| x.0), "s_sd": s.and_then(|x| x.1),
                "ensemble_d_auc": n.ensemble_d.auc,
                "ensemble_s_auc": n.ensemble_s.as_ref().map(|e| e.auc),
            });
            (n.method.clone(), value)
        })
        .collect();
    extra.insert("seeds".into(), Value::Object(per_network));
    let Some(b) = best(networks) else {
        return extra;
    };
    let seeds: Vec<u64> = b.runs.iter().map(|r| r.seed).collect();
    let chosen = sonarmatch_ensemble(b, presets);
    let split = |per_seed: Option<Vec<f64>>, ensemble: Option<&Evaluation>| -> Value {
        let stats = per_seed.as_deref().and_then(mean_sd);
        json!({
            "best": {
                "method": b.method,
                "network": b.preset_of.as_deref().unwrap_or(&b.method),
                "chosen_by": chosen_by(b),
                "seeds": seeds,
                "auc": stats.map(|x| x.0),
                "auc_sd": stats.and_then(|x| x.1),
                "per_seed": per_seed,
                "val_auc": b.val(),
            },
            "ensemble": ensemble.map(|e| json!({
                "method": chosen.method,
                "members": chosen.members,
                "auc": e.auc,
                "auc_ci": e.auc_ci,
                "fpr95": e.fpr95,
                "accuracy": e.accuracy,
            })),
        })
    };
    extra.insert("d".into(), split(Some(b.d()), Some(chosen.d)));
    extra.insert("s".into(), split(b.s(), chosen.s));
    extra
}

fn auc(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.3}"))
}

fn mean_sd_cell(values: Option<Vec<f64>>) -> String {
    match values.as_deref().and_then(mean_sd) {
        Some((m, Some(sd))) => format!("{m:.3} ± {sd:.3}"),
        Some((m, None)) => format!("{m:.3}"),
        None => "-".into(),
    }
}

/// The report's section on seeds; empty without seeds records.
pub fn markdown(networks: &[NetworkSeeds], presets: Option<&PresetEnsemble>) -> String {
    if networks.is_empty() {
        return String::new();
    }
    let mut md = String::from(
        "## Beyond the paper: what one training run is worth\n\n\
         Each network below trained with several seeds on the same pairs (Table 1 has a \
         network's first seed's run; a preset's row, `train --model NAME`, is its own recipe \
         over its own seeds). The spread over seeds is what a user who trains one model should \
         expect; the 95% intervals of the tables above cover the draw of the test pairs \
         only. The ensemble averages the match probabilities of all the network's seeds.\n\n\
         | network | seeds | validation AUC (mean) | D AUC by seed | D mean ± sd | S mean ± sd | \
         ensemble D [95% CI] | ensemble S |\n|---|---|---:|---|---:|---:|---:|---:|\n",
    );
    for n in networks {
        let seeds: Vec<String> = n.runs.iter().map(|r| r.seed.to_string()).collect();
        let by_seed: Vec<String> = n.runs.iter().map(|r| format!("{:.3}", r.d_auc)).collect();
        let e = &n.ensemble_d;
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {:.3} [{:.3}, {:.3}] | {} |",
            n.display_name(),
            seeds.join(", "),
            auc(n.val()),
            by_seed.join(", "),
            mean_sd_cell(Some(n.d())),
            mean_sd_cell(n.s()),
            e.auc,
            e.auc_ci[0],
            e.auc_ci[1],
            auc(n.ensemble_s.as_ref().map(|e| e.auc)),
        );
    }
    if let Some(b) = best(networks) {
        let e = sonarmatch_ensemble(b, presets);
        let _ = writeln!(
            md,
            "\n**sonarmatch best**, {}: {}, D \
             AUC {} over {} seeds. \
             **sonarmatch ensemble**, {}: D AUC {:.3} [{:.3}, {:.3}], S {}. \
             `results.json` has them under `d.best`, `d.ensemble`, `s.best` and `s.ensemble`.",
            // Only the networks' own rows were candidates (no other preset is picked).
            match (
                &b.preset_of,
                networks.iter().filter(|n| n.preset_of.is_none()).count()
            ) {
                (Some(_), _) => PRESET_CHOSEN_BY.to_string(),
                (None, 1) => "the only network above".to_string(),
                (None, n) => format!("chosen among the {n} networks above by {CHOSEN_BY}"),
            },
            b.display_name(),
            mean_sd_cell(Some(b.d())),
            b.runs.len(),
            e.what,
            e.d.auc,
            e.d.auc_ci[0],
            e.d.auc_ci[1],
            auc(e.s.map(|e| e.auc)),
        );
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    fn evaluation(auc: f64) -> Evaluation {
        serde_json::from_value(json!({
            "scorer": "x", "pairs": 4, "positives": 2, "threshold": 0.5, "auc": auc,
            "auc_ci": [auc - 0.01, auc + 0.01], "bootstrap_resamples": 0, "bootstrap_seed": 0,
            "fpr95": 0.5, "accuracy": 0.75, "mean_accuracy": null, "per_kind": {},
            "per_kind_pairs": {}
        }))
        .unwrap()
    }

    /// A step's record; a seeds or preset step's inputs name the seeds its details hold
    /// (a network's own seed 42 first for a seeds step), as a finished step's do.
    fn record(step: &str, d: f64, s: Option<f64>, details: Value) -> StepRecord {
        let mut seeds: Vec<u64> = details
            .get("seeds")
            .and_then(Value::as_array)
            .map(|a| a.iter().filter_map(|r| r["seed"].as_u64()).collect())
            .unwrap_or_default();
        if step.ends_with(SEEDS_SUFFIX) {
            seeds.insert(0, 42);
        }
        let settings = match step {
            PRESET_ENSEMBLE => json!({ "members": details["members"] }),
            _ => json!({ "seeds": seeds }),
        };
        StepRecord {
            step: step.into(),
            inputs: Some(super::super::steps::StepInputs {
                fingerprint: "f".into(),
                seed: 42,
                settings,
            }),
            seconds: 1.0,
            budget: super::super::steps::Budget::quick(),
            d: Some(evaluation(d)),
            s: s.map(evaluation),
            details,
        }
    }

    fn network(
        name: &str,
        own: (f64, f64, f64),
        others: &[(u64, f64, f64, f64)],
    ) -> [StepRecord; 2] {
        let seeds: Vec<Value> = others
            .iter()
            .map(|&(seed, val, d, s)| json!({"seed": seed, "val_auc": val, "d_auc": d, "s_auc": s}))
            .collect();
        [
            record(
                name,
                own.1,
                Some(own.2),
                json!({"summary": {"best_val_auc": own.0}}),
            ),
            record(
                &format!("{name}.seeds"),
                0.95,
                Some(0.99),
                json!({"seeds": seeds}),
            ),
        ]
    }

    #[test]
    fn mean_and_sample_sd_by_hand() {
        // 0.8, 0.9, 1.0: mean 0.9, squares 0.01 + 0 + 0.01 over n - 1 = 2 gives sd 0.1.
        let (m, sd) = mean_sd(&[0.8, 0.9, 1.0]).unwrap();
        assert!((m - 0.9).abs() < 1e-12 && (sd.unwrap() - 0.1).abs() < 1e-12);
        assert_eq!(mean_sd(&[0.5]), Some((0.5, None)));
        assert_eq!(mean_sd(&[]), None);
    }

    #[test]
    fn best_is_chosen_on_validation_not_on_test() {
        let mut records = Vec::new();
        // two-chan-class: higher test AUC, lower validation; siamese-descriptor the reverse.
        records.extend(network(
            "two-chan-class",
            (0.90, 0.95, 0.96),
            &[(43, 0.92, 0.93, 0.95), (44, 0.91, 0.94, 0.97)],
        ));
        records.extend(network(
            "siamese-descriptor",
            (0.98, 0.80, 0.96),
            &[(43, 0.97, 0.90, 0.96), (44, 0.99, 0.85, 0.96)],
        ));
        records.push(record("sift", 0.8, None, json!({})));
        let networks = collect(&records, 42);
        assert_eq!(networks.len(), 2);
        assert_eq!(
            networks[0].runs.iter().map(|r| r.seed).collect::<Vec<_>>(),
            [42, 43, 44]
        );
        let b = best(&networks).unwrap();
        assert_eq!(b.method, "siamese-descriptor");
        let extra = results_extra(&networks, None);
        // (0.80 + 0.90 + 0.85) / 3 = 0.85; deviations -0.05, 0.05, 0: sd 0.05.
        let auc = extra["d"]["best"]["auc"].as_f64().unwrap();
        let sd = extra["d"]["best"]["auc_sd"].as_f64().unwrap();
        assert!(
            (auc - 0.85).abs() < 1e-12 && (sd - 0.05).abs() < 1e-12,
            "{auc} {sd}"
        );
        assert_eq!(extra["d"]["best"]["per_seed"], json!([0.80, 0.90, 0.85]));
        assert_eq!(extra["d"]["ensemble"]["auc"], 0.95);
        assert_eq!(extra["s"]["ensemble"]["auc"], 0.99);
        assert_eq!(
            extra["seeds"]["two-chan-class"]["d_auc"],
            json!([0.95, 0.93, 0.94])
        );
        let md = markdown(&networks, None);
        assert!(
            md.contains(
                "| two-chan-class | 42, 43, 44 | 0.910 | 0.950, 0.930, 0.940 | 0.940 ± 0.010 |"
            ),
            "{md}"
        );
        assert!(md.contains("**sonarmatch best**"), "{md}");
        assert!(
            md.contains("among the 2 networks above by the highest mean validation AUC"),
            "{md}"
        );
        assert!(
            md.contains("siamese-descriptor, D AUC 0.850 ± 0.050 over 3 seeds"),
            "{md}"
        );
        // With one network there is no choice to describe.
        let md = markdown(&networks[1..], None);
        assert!(
            md.contains("**sonarmatch best**, the only network above: siamese-descriptor"),
            "{md}"
        );
    }

    #[test]
    fn a_preset_is_sonarmatch_best_whatever_validation_says() {
        let mut records = Vec::new();
        // A network with the higher validation AUC than the preset's...
        records.extend(network(
            "two-chan-class",
            (0.99, 0.95, 0.96),
            &[(43, 0.99, 0.93, 0.95)],
        ));
        // ... and the preset, whose record holds every seed and its ensemble.
        let seeds = json!([
            {"seed": 42, "val_auc": 0.90, "d_auc": 0.91, "s_auc": 0.94},
            {"seed": 43, "val_auc": 0.90, "d_auc": 0.93, "s_auc": 0.95},
            {"seed": 44, "val_auc": 0.90, "d_auc": 0.89, "s_auc": 0.96},
        ]);
        records.push(record(
            "best",
            0.94,
            Some(0.97),
            json!({"preset": "best", "network": "siamese-descriptor", "seeds": seeds}),
        ));
        let networks = collect(&records, 42);
        assert_eq!(networks.len(), 2);
        assert_eq!(networks[1].step(), "best");
        assert_eq!(networks[0].step(), "two-chan-class.seeds");
        let b = best(&networks).unwrap();
        assert_eq!(b.method, "best");
        let extra = results_extra(&networks, None);
        // (0.91 + 0.93 + 0.89) / 3 = 0.91; deviations 0, 0.02, -0.02: sd 0.02.
        let d = &extra["d"]["best"];
        assert!((d["auc"].as_f64().unwrap() - 0.91).abs() < 1e-12, "{d}");
        assert!((d["auc_sd"].as_f64().unwrap() - 0.02).abs() < 1e-12, "{d}");
        assert_eq!(d["network"], "siamese-descriptor");
        assert_eq!(d["seeds"], json!([42, 43, 44]));
        assert_eq!(d["chosen_by"], PRESET_CHOSEN_BY);
        assert!(!PRESET_CHOSEN_BY.contains("  "), "{PRESET_CHOSEN_BY}");
        assert_eq!(extra["d"]["ensemble"]["auc"], 0.94);
        assert_eq!(extra["s"]["ensemble"]["auc"], 0.97);
        assert_eq!(extra["seeds"]["best"]["d_auc"], json!([0.91, 0.93, 0.89]));
        let md = markdown(&networks, None);
        assert!(
            md.contains("| `--model best` (siamese-descriptor) | 42, 43, 44 | 0.900 | 0.910, 0.930, 0.890 | 0.910 ± 0.020 | 0.950 ± 0.010 |"),
            "{md}"
        );
        assert!(
            md.contains("**sonarmatch best**, the preset, whose recipe"),
            "{md}"
        );
        // With the presets' ensemble beside it, that is "sonarmatch ensemble"; best stays
        // the preset's seeds.
        records.push(record(
            PRESET_ENSEMBLE,
            0.96,
            Some(0.98),
            json!({"members": ["work/runs/best.seed42", "work/runs/best-descriptor.seed42"]}),
        ));
        let presets = preset_ensemble(&records).unwrap();
        assert_eq!(presets.members.len(), 2);
        let extra = results_extra(&networks, Some(&presets));
        assert_eq!(extra["d"]["ensemble"]["auc"], 0.96);
        assert_eq!(extra["d"]["ensemble"]["method"], PRESET_ENSEMBLE);
        assert_eq!(extra["d"]["ensemble"]["members"], 2);
        assert_eq!(extra["s"]["ensemble"]["auc"], 0.98);
        assert_eq!(extra["d"]["best"]["per_seed"], json!([0.91, 0.93, 0.89]));
        let md = markdown(&networks, Some(&presets));
        assert!(
            md.contains("**sonarmatch ensemble**, the presets' 2 runs averaged (`best-ensemble`"),
            "{md}"
        );
        assert!(
            md.contains(": D AUC 0.960 [0.950, 0.970], S 0.980."),
            "{md}"
        );
        assert!(!PRESET_ENSEMBLE_CHOSEN_BY.contains("  "));
        // Without a preset as best (no preset's record), its seeds' ensemble as before.
        let extra = results_extra(&networks[..1], Some(&presets));
        assert_eq!(extra["d"]["ensemble"]["method"], "two-chan-class");
        // A record without its members is no ensemble of the presets.
        let broken = record(PRESET_ENSEMBLE, 0.9, None, json!({}));
        assert!(preset_ensemble(&[broken]).is_none());
        // The partner preset alone is not "sonarmatch best", whatever its validation.
        let partner = record(
            "best-descriptor",
            0.99,
            Some(0.9),
            json!({"preset": "best-descriptor", "network": "siamese-descriptor",
                   "seeds": [{"seed": 42, "val_auc": 1.0, "d_auc": 0.99, "s_auc": 0.9}]}),
        );
        let only_partner = collect(&[records[0].clone(), records[1].clone(), partner], 42);
        assert_eq!(only_partner.len(), 2);
        assert_eq!(best(&only_partner).unwrap().method, "two-chan-class");
        // ... and not counted as a candidate.
        let md = markdown(&only_partner, None);
        assert!(
            md.contains("**sonarmatch best**, the only network above: two-chan-class"),
            "{md}"
        );
        // A record without a seed its inputs name (cut short, or edited by hand) is no
        // preset's seeds, and is named as left out.
        let mut cut = records[2].clone();
        cut.details["seeds"].as_array_mut().unwrap().pop();
        assert!(!well_formed(&cut));
        // Nor is one without a split's figures, the ensemble's or a seed's.
        let mut no_s = records[2].clone();
        no_s.s = None;
        assert!(!well_formed(&no_s));
        let mut no_seed_s = records[2].clone();
        no_seed_s.details["seeds"][1]
            .as_object_mut()
            .unwrap()
            .remove("s_auc");
        assert!(!well_formed(&no_seed_s));
        assert!(collect(std::slice::from_ref(&cut), 42).is_empty());
        assert!(records.iter().all(well_formed), "{records:?}");
        let mut emptied = records[1].clone();
        emptied.details["seeds"] = json!([]);
        assert!(!well_formed(&emptied), "a seeds record emptied by hand");
        assert!(collect(&[records[0].clone(), emptied], 42).is_empty());
        // The presets' ensemble: its members must be those its inputs name.
        let mut other = records[3].clone();
        other.details["members"] = json!(["work/runs/best.seed42"]);
        assert!(!well_formed(&other));
        // A preset's record that is not well formed is no preset's seeds.
        let broken = record("best", 0.9, None, json!({"preset": "best"}));
        assert!(collect(&[broken], 42).is_empty());
    }

    #[test]
    fn nothing_without_seeds_records() {
        let records = vec![record("two-chan-class", 0.9, Some(0.9), json!({}))];
        let networks = collect(&records, 42);
        assert!(networks.is_empty());
        assert!(results_extra(&networks, None).is_empty());
        assert_eq!(markdown(&networks, None), "");
    }
}
