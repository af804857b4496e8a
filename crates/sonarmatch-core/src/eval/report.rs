//! Report building blocks: the paper's Tables 1 to 4 in Markdown with its figures beside
//! ours, the ROC figures like its Fig. 2 and 3, `results.json`, and a plain-text table
//! for the terminal.
//!
//! Every function takes the evaluations of one test split as a map scorer name ->
//! [`Evaluation`] ([`Results`]); names are those of [`paper::METHODS`] (`two-chan-class`,
//! `sift`, ...). A paper method that was not run still gets its row, with the paper's
//! figures and "not run" for ours; a scorer the paper does not have gets a row without
//! the paper's figures.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::paper::{self, PaperFigures, TestSplit};
use super::{plot, Evaluation, RocCurve};
use crate::method::{Family, Method};
use crate::pairs::PairKind;
use crate::{io, Error, Result};

/// Evaluations of one test split, by scorer name.
pub type Results = BTreeMap<String, Evaluation>;

/// The three kinds of the paper's tables, in its column order.
const KINDS: [PairKind; 3] = [PairKind::ObjObjPos, PairKind::ObjObjNeg, PairKind::ObjBgNeg];
/// Column headers of [`KINDS`], as the paper writes them.
const KIND_HEADERS: [&str; 3] = ["Obj-Obj+", "Obj-Obj-", "Obj-Bg-"];
/// What a cell shows when there is no figure.
const NONE: &str = "—";
/// The results' key of the networks' ensemble (the mean match probability of every
/// network's run: `reproduce`'s step of that name), which [`takeaway`] weighs as one more
/// network.
pub const NETWORK_ENSEMBLE: &str = "network-ensemble";
const NOT_RUN: &str = "not run";

/// How the paper's figures stand beside ours.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PaperColumns {
    /// Same data and protocol: the paper's figure and the difference (ours minus paper).
    #[default]
    Compare,
    /// Other data or a smaller budget (the synthetic demo, `--quick`): the paper's
    /// real-data figure as a reference only, without a difference that would invite
    /// comparing the two.
    Reference,
}

impl PaperColumns {
    /// The headers of the paper's columns.
    fn paper_headers(self) -> Vec<&'static str> {
        match self {
            PaperColumns::Compare => vec!["Paper", "Δ"],
            PaperColumns::Reference => vec!["Paper (real data)"],
        }
    }

    /// The headers of a figure column `h` with the paper's beside it.
    fn headers(self, h: &'static str) -> Vec<&'static str> {
        let mut headers = vec![h];
        headers.extend(self.paper_headers());
        headers
    }

    /// The paper's cells: its figure, and the difference when it is shown.
    fn paper_cells(self, paper: String, delta: String) -> Vec<String> {
        match self {
            PaperColumns::Compare => vec![paper, delta],
            PaperColumns::Reference => vec![paper],
        }
    }

    /// Our figure with the paper's cells beside it.
    fn cells(self, [ours, paper, delta]: [String; 3]) -> Vec<String> {
        let mut cells = vec![ours];
        cells.extend(self.paper_cells(paper, delta));
        cells
    }
}

/// One row of a comparison table: what to call it, our evaluation, the paper's figures.
struct Row<'a> {
    labels: Vec<String>,
    ours: Option<&'a Evaluation>,
    paper: Option<&'static PaperFigures>,
}

/// The rows for `scorers` on `split`: the paper's methods first, in its order, then any
/// other scorer of `results` in name order (only when `with_extras`).
fn rows<'a>(
    results: &'a Results,
    split: TestSplit,
    networks_only: bool,
    with_extras: bool,
) -> Vec<Row<'a>> {
    let mut rows = Vec::new();
    for m in paper::METHODS.iter() {
        if networks_only && m.network_columns.is_none() {
            continue;
        }
        let paper = paper::figures(m.name, split);
        let ours = results.get(m.name);
        if paper.is_none() && ours.is_none() {
            continue;
        }
        let labels = match (networks_only, m.network_columns) {
            (true, Some((kind, output))) => vec![kind.into(), output.into()],
            _ => vec![m.label.into()],
        };
        rows.push(Row {
            labels,
            ours,
            paper,
        });
    }
    if with_extras {
        for (name, e) in results {
            if paper::method(name).is_none() {
                let mut labels = vec![name.clone()];
                if networks_only {
                    labels.push(NONE.into());
                }
                rows.push(Row {
                    labels,
                    ours: Some(e),
                    paper: None,
                });
            }
        }
    }
    rows
}

/// An AUC as printed. Every printed figure is rounded by [`rounded`] first, so that the
/// differences beside it agree with it even on exact halves.
fn auc_cell(v: Option<f64>) -> String {
    v.map_or(NONE.into(), |v| format!("{:.3}", rounded(v, 3)))
}

/// A percentage as printed.
fn percent_cell(v: Option<f64>) -> String {
    v.map_or(NONE.into(), |v| format!("{:.1}", rounded(v, 1)))
}

/// `v` rounded to `decimals` places, as the tables print it.
fn rounded(v: f64, decimals: i32) -> f64 {
    let scale = 10f64.powi(decimals);
    (v * scale).round() / scale
}

/// The difference of the two figures as printed, so that a reader who subtracts the
/// printed figures gets the printed difference.
fn delta_auc(ours: Option<f64>, paper: Option<f64>) -> String {
    match (ours, paper) {
        (Some(o), Some(p)) => format!("{:+.3}", rounded(o, 3) - p),
        _ => NONE.into(),
    }
}

/// Difference in percentage points of the figures as printed; `ours` a fraction,
/// `paper` in percent.
fn delta_points(ours: Option<f64>, paper: Option<f64>) -> String {
    match (ours, paper) {
        (Some(o), Some(p)) => format!("{:+.1}", rounded(100.0 * o, 1) - p),
        _ => NONE.into(),
    }
}

/// The AUC cells: ours, its interval, the paper's, the difference, and FPR95.
fn auc_cells(row: &Row, cols: PaperColumns) -> Vec<String> {
    let ours = row.ours.map(|e| e.auc);
    let paper = row.paper.map(|p| p.auc);
    let mut cells = vec![
        row.ours.map_or(NOT_RUN.into(), |e| auc_cell(Some(e.auc))),
        row.ours.map_or(NONE.into(), |e| {
            format!("{:.3}–{:.3}", e.auc_ci[0], e.auc_ci[1])
        }),
    ];
    cells.extend(cols.paper_cells(auc_cell(paper), delta_auc(ours, paper)));
    cells.push(
        row.ours
            .map_or(NONE.into(), |e| format!("{:.1}", 100.0 * e.fpr95)),
    );
    cells
}

fn mean_accuracy_cells(row: &Row, cols: PaperColumns) -> Vec<String> {
    let ours = row.ours.and_then(|e| e.mean_accuracy);
    let paper = row.paper.map(|p| p.mean_accuracy);
    cols.cells([
        percent_cell(ours.map(|v| 100.0 * v)),
        percent_cell(paper),
        delta_points(ours, paper),
    ])
}

fn kind_cells(row: &Row, cols: PaperColumns) -> Vec<String> {
    KINDS
        .iter()
        .enumerate()
        .flat_map(|(i, &k)| {
            let ours = row.ours.and_then(|e| e.kind_accuracy(k));
            let paper = row.paper.map(|p| p.per_kind[i]);
            cols.cells([
                percent_cell(ours.map(|v| 100.0 * v)),
                percent_cell(paper),
                delta_points(ours, paper),
            ])
        })
        .collect()
}

/// The headers of [`auc_cells`].
fn auc_headers(cols: PaperColumns) -> Vec<&'static str> {
    let mut h = vec!["AUC", "95% CI"];
    h.extend(cols.paper_headers());
    h.push("FPR95 %");
    h
}

/// A Markdown table; every cell but those of the first `left` columns right-aligned.
fn markdown(header: &[&str], left: usize, body: &[Vec<String>]) -> String {
    let mut out = String::new();
    let line = |cells: &[String]| format!("| {} |\n", cells.join(" | "));
    out += &line(&header.iter().map(|h| h.to_string()).collect::<Vec<_>>());
    let rule: Vec<String> = (0..header.len())
        .map(|i| {
            if i < left {
                "---".into()
            } else {
                "---:".into()
            }
        })
        .collect();
    out += &line(&rule);
    for cells in body {
        out += &line(cells);
    }
    out
}

/// The paper's Table 1: every method on test split D, AUC, mean accuracy and accuracy per
/// kind (in percent), ours beside the paper's (with the difference, ours minus paper,
/// under [`PaperColumns::Compare`]).
pub fn table1(d: &Results, cols: PaperColumns) -> String {
    let mut header = vec!["Method"];
    header.extend(auc_headers(cols));
    header.extend(cols.headers("Mean acc. %"));
    for h in KIND_HEADERS {
        header.extend(cols.headers(h));
    }
    let body: Vec<Vec<String>> = rows(d, TestSplit::D, false, true)
        .iter()
        .map(|r| {
            let mut cells = r.labels.clone();
            cells.extend(auc_cells(r, cols));
            cells.extend(mean_accuracy_cells(r, cols));
            cells.extend(kind_cells(r, cols));
            cells
        })
        .collect();
    markdown(&header, 1, &body)
}

/// The paper's Tables 2 (D) and 3 (S): the networks' AUC and mean accuracy.
pub fn network_table(results: &Results, split: TestSplit, cols: PaperColumns) -> String {
    let mut header = vec!["Network Type", "Output", "Test Objects"];
    header.extend(auc_headers(cols));
    header.extend(cols.headers("Mean acc. %"));
    let body: Vec<Vec<String>> = rows(results, split, true, true)
        .iter()
        .map(|r| {
            let mut cells = r.labels.clone();
            cells.push(split.objects().into());
            cells.extend(auc_cells(r, cols));
            cells.extend(mean_accuracy_cells(r, cols));
            cells
        })
        .collect();
    markdown(&header, 3, &body)
}

/// The paper's Table 2: networks on test split D.
pub fn table2(d: &Results, cols: PaperColumns) -> String {
    network_table(d, TestSplit::D, cols)
}

/// The paper's Table 3: networks on test split S.
pub fn table3(s: &Results, cols: PaperColumns) -> String {
    network_table(s, TestSplit::S, cols)
}

/// The paper's Table 4: the networks' accuracy per kind on D and on S (one row each).
pub fn table4(d: &Results, s: &Results, cols: PaperColumns) -> String {
    let mut header = vec!["Network Type", "Output", "Test Objects"];
    for h in KIND_HEADERS {
        header.extend(cols.headers(h));
    }
    let d_rows = rows(d, TestSplit::D, true, true);
    let s_rows = rows(s, TestSplit::S, true, true);
    let mut body = Vec::new();
    // Interleave by network, D before S, as the paper puts them side by side.
    let mut names: Vec<&Vec<String>> = d_rows.iter().map(|r| &r.labels).collect();
    for r in &s_rows {
        if !names.contains(&&r.labels) {
            names.push(&r.labels);
        }
    }
    for labels in names {
        for (split, split_rows) in [(TestSplit::D, &d_rows), (TestSplit::S, &s_rows)] {
            if let Some(r) = split_rows.iter().find(|r| &r.labels == labels) {
                let mut cells = labels.clone();
                cells.push(split.objects().into());
                cells.extend(kind_cells(r, cols));
                body.push(cells);
            }
        }
    }
    markdown(&header, 3, &body)
}

/// All four tables with headings and the definitions a reader needs, as one Markdown
/// section (headings at level `##`).
pub fn tables_markdown(d: &Results, s: &Results, cols: PaperColumns) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "## Table 1: keypoint matchers, learned baselines and networks, test split D\n\n{}",
        table1(d, cols)
    );
    let _ = writeln!(
        out,
        "## Table 2: networks, test split D\n\n{}",
        table2(d, cols)
    );
    let _ = writeln!(
        out,
        "## Table 3: networks, test split S\n\n{}",
        table3(s, cols)
    );
    let _ = writeln!(
        out,
        "## Table 4: networks' accuracy by pair kind, D and S\n\n{}",
        table4(d, s, cols)
    );
    out += match cols {
        PaperColumns::Compare => NOTES_COMPARE,
        PaperColumns::Reference => NOTES_REFERENCE,
    };
    out += NOTES;
    out += &later_work_markdown();
    out
}

/// One line naming the later results on the same data that sonarmatch aims past.
fn later_work_markdown() -> String {
    let items: Vec<String> = paper::LATER_WORK
        .iter()
        .map(|(name, auc)| format!("{name} {auc:.3}"))
        .collect();
    format!(
        "- Later work on the same data (Mallick, Ploeger and Valdenegro-Toro 2021), AUC on D: {}.\n",
        items.join(", ")
    )
}

/// The one sentence a reader should take away from test split D: how learned matching (the
/// best network, or the networks' ensemble where that is ahead of it) compares with the best
/// keypoint matcher and the best learned baseline, in figures. `None` without a network or
/// without either other family to compare it with.
pub fn takeaway(d: &Results) -> Option<String> {
    let best = |family: Family| {
        d.iter()
            .filter_map(|(name, e)| {
                Method::from_name(name)
                    .filter(|m| m.family() == family)
                    .map(|m| (m, e))
            })
            .max_by(|a, b| a.1.auc.total_cmp(&b.1.auc))
    };
    // The networks' ensemble is learned matching too: the best of it and the single networks
    // speaks for them.
    let single = best(Family::Network);
    let ensemble = d.get(NETWORK_ENSEMBLE);
    let (net, net_eval) = match (single, ensemble) {
        (Some((m, e)), Some(en)) if e.auc >= en.auc => {
            (format!("the best network, {}", m.label()), e)
        }
        (_, Some(en)) => (
            "the networks' ensemble, the mean of their match probabilities".to_string(),
            en,
        ),
        (Some((m, e)), None) => (format!("the best network, {}", m.label()), e),
        (None, None) => return None,
    };
    let net_auc = net_eval.auc;
    let others: Vec<(&str, Method, &Evaluation)> = [
        ("keypoint matcher", Family::Keypoint),
        ("learned baseline", Family::Learned),
    ]
    .into_iter()
    .filter_map(|(what, f)| best(f).map(|(m, e)| (what, m, e)))
    .collect();
    if others.is_empty() {
        return None;
    }
    let compared: Vec<String> = others
        .iter()
        .map(|(what, m, e)| {
            let margin = rounded(net_auc, 3) - rounded(e.auc, 3);
            let verb = if margin > 0.0 { "above" } else { "below" };
            format!(
                "{:.3} {verb} the best {what}, {} ({:.3})",
                margin.abs(),
                m.label(),
                rounded(e.auc, 3)
            )
        })
        .collect();
    let beats_all = others.iter().all(|(_, _, e)| net_auc > e.auc);
    // Ahead by less than the test pairs' bootstrap intervals can tell apart: the network's
    // interval reaches below the other's upper end.
    let close: Vec<String> = others
        .iter()
        .filter(|(_, _, e)| net_eval.auc_ci[0] <= e.auc_ci[1])
        .map(|(_, m, _)| m.label().to_string())
        .collect();
    let verdict = if beats_all && close.is_empty() {
        "learned matching beats keypoint matching and hand-made features on unseen objects, \
         as the paper found"
            .to_string()
    } else if beats_all {
        let whose = match close.as_slice() {
            [one] => format!("that of {one}"),
            many => format!("those of {}", many.join(" and ")),
        };
        format!(
            "learned matching is ahead, but its 95% interval overlaps {whose} (each \
             method's own bootstrap interval, not one of the difference), so this run alone \
             does not show clearly that learned matching beats the classic methods on unseen \
             objects, as the paper found"
        )
    } else {
        "here the networks do not beat every classic method on unseen objects, unlike in the \
         paper"
            .to_string()
    };
    Some(format!(
        "On objects of classes never seen in training (test split D), {net} (AUC {:.3}), is \
         {}: {verdict}.",
        rounded(net_auc, 3),
        compared.join(", and ")
    ))
}

/// The file names [`write_report`] writes inside the report folder.
pub const README_NAME: &str = "README.md";
pub const RESULTS_NAME: &str = "results.json";

/// Writes a whole report into `dir`: `README.md` (`intro`, then the four tables, then
/// the ROC figures), `results.json`, and the figures as PNG and SVG. `intro` is Markdown
/// the caller writes: title, data, configuration, which options were used; `beyond` comes
/// after the tables; `extra` adds summaries to `results.json` (see [`merge_extra`]).
/// Returns the README's path.
pub fn write_report(
    dir: &Path,
    intro: &str,
    d: &Results,
    s: &Results,
    cols: PaperColumns,
    beyond: &str,
    extra: &serde_json::Map<String, serde_json::Value>,
) -> Result<PathBuf> {
    let figures = write_roc_figures(dir, d, s)?;
    let mut readme = intro.trim_end().to_string();
    readme += "\n\n";
    readme += &tables_markdown(d, s, cols);
    if !beyond.is_empty() {
        readme += "\n";
        readme += beyond.trim_end();
        readme += "\n";
    }
    if !figures.is_empty() {
        readme += "\n## ROC curves\n\n";
        readme += &figures_markdown(&figures, dir);
    }
    let mut results = results_json(d, s)?;
    merge_extra(&mut results, extra)?;
    io::write_json_atomic(&dir.join(RESULTS_NAME), &results)?;
    let path = dir.join(README_NAME);
    io::write_bytes_atomic(&path, readme.as_bytes())?;
    Ok(path)
}

/// How to read the paper's columns, by [`PaperColumns`].
const NOTES_COMPARE: &str = "\
How to read these tables:
- *Paper* is the figure printed in Valdenegro-Toro (2017); *Δ* is ours minus the paper's
  (AUC in AUC units, accuracies in percentage points).
";
const NOTES_REFERENCE: &str = "\
How to read these tables:
- *Paper (real data)* is the figure printed in Valdenegro-Toro (2017), measured on the real
  water-tank sonar data under the full protocol. These tables come from other data or a
  smaller budget, so that column is a reference for the shape of the results (which family
  leads), not a figure to subtract from ours; no difference is shown.
";
/// How to read the rest of the tables.
const NOTES: &str = "\
- AUC is the exact area under the ROC curve (tied scores count one half); *95% CI* is a
  stratified percentile bootstrap interval of it: it covers the draw of the test pairs
  only, not that of training (another training seed moves a network's AUC on unseen
  classes by more; see the seeds section where there is one). *FPR95* is the false positive rate at the
  first threshold reaching 95% true positive rate (lower is better); the paper has none.
- Accuracies are at each scorer's decision: match probability or score above 0.5, or for
  keypoint matchers at least one good match after Lowe's ratio test.
- *Mean acc.* is the unweighted mean of the three per-kind accuracies, which is how the
  paper computed 13 of its 16 rows (its ORB, RF-Score and SVM-Class rows are not).
";

/// A ROC figure of the report: a file stem, its caption and which curves it shows.
struct FigureSpec {
    stem: &'static str,
    /// Short enough to fit above the chart.
    title: &'static str,
    caption: &'static str,
    /// (scorer, split) of each curve, in legend order.
    curves: &'static [(Method, TestSplit)],
}

const FIGURES: [FigureSpec; 3] = [
    FigureSpec {
        stem: "roc-d-all",
        title: "Test split D: every method",
        caption: "ROC curves of the networks, learned baselines and keypoint matchers on test split D (the paper's Fig. 2)",
        curves: &[
            (Method::TwoChanClass, TestSplit::D),
            (Method::TwoChanScore, TestSplit::D),
            (Method::SiameseClass, TestSplit::D),
            (Method::SiameseScore, TestSplit::D),
            (Method::SvmClass, TestSplit::D),
            (Method::SvrScore, TestSplit::D),
            (Method::RfClass, TestSplit::D),
            (Method::RfScore, TestSplit::D),
            (Method::Sift, TestSplit::D),
            (Method::Surf, TestSplit::D),
            (Method::Orb, TestSplit::D),
            (Method::Akaze, TestSplit::D),
        ],
    },
    FigureSpec {
        stem: "roc-two-chan",
        title: "2-channel networks on S and D",
        caption: "ROC curves of the 2-channel networks on test splits S and D (the paper's Fig. 3a)",
        curves: &[
            (Method::TwoChanClass, TestSplit::S),
            (Method::TwoChanScore, TestSplit::S),
            (Method::TwoChanClass, TestSplit::D),
            (Method::TwoChanScore, TestSplit::D),
        ],
    },
    FigureSpec {
        stem: "roc-siamese",
        title: "Siamese networks on S and D",
        caption: "ROC curves of the Siamese networks on test splits S and D (the paper's Fig. 3b)",
        curves: &[
            (Method::SiameseClass, TestSplit::S),
            (Method::SiameseScore, TestSplit::S),
            (Method::SiameseClass, TestSplit::D),
            (Method::SiameseScore, TestSplit::D),
        ],
    },
];

/// A figure written by [`write_roc_figures`].
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub caption: String,
    pub png: PathBuf,
    pub svg: PathBuf,
}

/// Writes the paper's ROC figures (Fig. 2: everything on D; Fig. 3a and 3b: the 2-channel
/// and Siamese networks on S and D), each as PNG and SVG, into `dir`. A figure none of
/// whose scorers was evaluated (or whose evaluations carry no curve) is left out.
pub fn write_roc_figures(dir: &Path, d: &Results, s: &Results) -> Result<Vec<Figure>> {
    let mut written = Vec::new();
    for spec in &FIGURES {
        let mut curves: Vec<(String, &RocCurve)> = Vec::new();
        for &(method, split) in spec.curves {
            let results = match split {
                TestSplit::D => d,
                TestSplit::S => s,
            };
            if let Some(e) = results.get(method.name()).filter(|e| !e.roc.is_empty()) {
                curves.push((format!("{} {split}", method.label()), &e.roc));
            }
        }
        if curves.is_empty() {
            continue;
        }
        let named: Vec<(&str, &RocCurve)> = curves.iter().map(|(n, c)| (n.as_str(), *c)).collect();
        let figure = Figure {
            caption: spec.caption.to_string(),
            png: dir.join(format!("{}.png", spec.stem)),
            svg: dir.join(format!("{}.svg", spec.stem)),
        };
        plot::roc_figure(&named, spec.title, &figure.png)?;
        plot::roc_figure(&named, spec.title, &figure.svg)?;
        written.push(figure);
    }
    Ok(written)
}

/// Markdown that shows `figures`, with links relative to `report_dir` (where README.md is).
pub fn figures_markdown(figures: &[Figure], report_dir: &Path) -> String {
    let relative = |p: &Path| {
        p.strip_prefix(report_dir)
            .unwrap_or(p)
            .to_string_lossy()
            .replace('\\', "/")
    };
    let mut out = String::new();
    for f in figures {
        let _ = writeln!(
            out,
            "![{}]({})\n\n*{}.* ([SVG]({}))\n",
            f.caption,
            relative(&f.png),
            f.caption,
            relative(&f.svg)
        );
    }
    out
}

/// `results.json`: `{"d": {scorer: evaluation}, "s": {...}}`, each evaluation with the
/// keys of `evaluate --json` but without its ROC points (they are in the figures).
pub fn results_json(d: &Results, s: &Results) -> Result<serde_json::Value> {
    let strip = |r: &Results| -> BTreeMap<String, Evaluation> {
        r.iter()
            .map(|(k, e)| (k.clone(), e.without_roc()))
            .collect()
    };
    let value = serde_json::json!({
        TestSplit::D.key(): strip(d),
        TestSplit::S.key(): strip(s),
    });
    // `json!` serialises through `to_value`, which cannot fail for these plain types, but
    // a NaN would become null: refuse it rather than write a silently wrong file.
    for (split, r) in [(TestSplit::D, d), (TestSplit::S, s)] {
        if let Some((name, _)) = r.iter().find(|(_, e)| e.auc.is_nan() || e.fpr95.is_nan()) {
            return Err(Error::Config(format!(
                "results of {name} on split {split} hold NaN"
            )));
        }
    }
    Ok(value)
}

/// Adds `extra`'s keys to a [`results_json`] value: an object under `d` or `s` joins that
/// split's scorers (a summary such as `d.best`), any other key goes beside them.
///
/// # Errors
/// A key that is already there: a summary never hides a scorer's row.
pub fn merge_extra(
    results: &mut serde_json::Value,
    extra: &serde_json::Map<String, serde_json::Value>,
) -> Result<()> {
    let Some(top) = results.as_object_mut() else {
        return Err(Error::Config("results are not a JSON object".into()));
    };
    for (key, value) in extra {
        match (top.get_mut(key), value) {
            (Some(serde_json::Value::Object(into)), serde_json::Value::Object(from)) => {
                for (k, v) in from {
                    if into.contains_key(k) {
                        return Err(Error::Config(format!(
                            "results.json: {key}.{k} is both a scorer and a summary"
                        )));
                    }
                    into.insert(k.clone(), v.clone());
                }
            }
            (Some(_), _) => {
                return Err(Error::Config(format!("results.json: {key} is given twice")))
            }
            (None, _) => {
                top.insert(key.clone(), value.clone());
            }
        }
    }
    Ok(())
}

/// Writes [`results_json`] to `path`, atomically.
pub fn write_results_json(path: &Path, d: &Results, s: &Results) -> Result<()> {
    io::write_json_atomic(path, &results_json(d, s)?)
}

/// A plain-text table of `evaluations` for the terminal: one row a scorer.
pub fn text_table(evaluations: &[Evaluation]) -> String {
    let mut header: Vec<String> = ["scorer", "pairs", "AUC", "95% CI", "FPR95", "acc"]
        .map(String::from)
        .to_vec();
    header.extend(KINDS.iter().map(|k| k.as_str().to_string()));
    header.push("mean".into());
    let pct = |v: Option<f64>| v.map_or(NONE.to_string(), |v| format!("{:.1}%", 100.0 * v));
    let mut rows = vec![header];
    for e in evaluations {
        let mut row = vec![
            e.scorer.clone(),
            e.pairs.to_string(),
            format!("{:.3}", e.auc),
            format!("[{:.3}, {:.3}]", e.auc_ci[0], e.auc_ci[1]),
            pct(Some(e.fpr95)),
            pct(Some(e.accuracy)),
        ];
        row.extend(KINDS.iter().map(|&k| pct(e.kind_accuracy(k))));
        row.push(pct(e.mean_accuracy));
        rows.push(row);
    }
    let columns = rows[0].len();
    let widths: Vec<usize> = (0..columns)
        .map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0))
        .collect();
    let mut out = String::new();
    for row in &rows {
        let cells: Vec<String> = row
            .iter()
            .zip(&widths)
            .enumerate()
            .map(|(c, (cell, &w))| {
                if c == 0 {
                    format!("{cell:<w$}")
                } else {
                    format!("{cell:>w$}")
                }
            })
            .collect();
        out += cells.join("  ").trim_end();
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::{evaluate_scores, EvalOptions};
    use PairKind::*;

    /// An evaluation whose AUC is 0.75 and whose accuracies are worked out below.
    fn toy(name: &str) -> Evaluation {
        // scores 0.9+ 0.4+ | 0.6- 0.2- (obj-obj-) | 0.5- 0.1- (obj-bg-), decided at > 0.5:
        // obj-obj+ 1/2, obj-obj- 1/2, obj-bg- 2/2; mean of kinds 2/3 = 66.7%.
        // AUC (4 + 2) / 8 = 0.75.
        let scores = [0.9, 0.4, 0.6, 0.2, 0.5, 0.1];
        let labels = [true, true, false, false, false, false];
        let kinds = [
            ObjObjPos, ObjObjPos, ObjObjNeg, ObjObjNeg, ObjBgNeg, ObjBgNeg,
        ];
        evaluate_scores(name, &scores, &labels, &kinds, 0.5, &EvalOptions::default()).unwrap()
    }

    fn line_of<'a>(table: &'a str, start: &str) -> &'a str {
        table
            .lines()
            .find(|l| l.starts_with(start))
            .unwrap_or_else(|| panic!("no row {start:?} in\n{table}"))
    }

    #[test]
    fn table1_puts_the_paper_beside_ours_with_the_difference() {
        let d: Results = [("sift".to_string(), toy("sift"))].into();
        let t = table1(&d, PaperColumns::Compare);
        // SIFT: ours 0.750, paper 0.610, delta +0.140; mean 66.7 vs 54.0: +12.7;
        // obj-obj+ 50.0 vs 74.5: -24.5; obj-obj- 50.0 vs 43.6: +6.4; obj-bg- 100 vs 44: +56.
        let sift = line_of(&t, "| SIFT |");
        assert!(sift.contains("| 0.750 |"), "{sift}");
        assert!(sift.contains("| 0.610 | +0.140 |"), "{sift}");
        assert!(sift.contains("| 66.7 | 54.0 | +12.7 |"), "{sift}");
        assert!(sift.contains("| 50.0 | 74.5 | -24.5 |"), "{sift}");
        assert!(sift.contains("| 50.0 | 43.6 | +6.4 |"), "{sift}");
        assert!(sift.ends_with("| 100.0 | 44.0 | +56.0 |"), "{sift}");
        // A method not run keeps the paper's figures.
        let orb = line_of(&t, "| ORB |");
        assert!(
            orb.starts_with("| ORB | not run | — | 0.682 | — |"),
            "{orb}"
        );
        // Header, rule, and the paper's 12 methods.
        assert_eq!(t.lines().count(), 2 + 12);
    }

    #[test]
    fn differences_are_those_of_the_printed_figures() {
        // Accuracies are counts over a few thousand pairs, so exact halves such as
        // 52/4160 = 1.25% are common; the printed figure and the difference must round
        // them the same way. Check that printed ours - paper = printed difference.
        let paper = 86.6;
        for k in 0..=4160 {
            let ours = k as f64 / 4160.0;
            let cell: f64 = percent_cell(Some(100.0 * ours)).parse().unwrap();
            let delta: f64 = delta_points(Some(ours), Some(paper)).parse().unwrap();
            assert!(
                (cell - paper - delta).abs() < 1e-9,
                "{k}: {cell} - {paper} vs {delta}"
            );
        }
        for k in 0..2000 {
            let ours = k as f64 / 2000.0;
            let cell: f64 = auc_cell(Some(ours)).parse().unwrap();
            let delta: f64 = delta_auc(Some(ours), Some(0.910)).parse().unwrap();
            assert!(
                (cell - 0.910 - delta).abs() < 1e-9,
                "{k}: {cell} vs {delta}"
            );
        }
        assert_eq!(delta_auc(None, Some(0.910)), NONE);
    }

    #[test]
    fn scorers_the_paper_lacks_get_rows_without_its_figures() {
        let d: Results = [("densenet".to_string(), toy("densenet"))].into();
        let t = table1(&d, PaperColumns::Compare);
        assert!(line_of(&t, "| densenet | 0.750 |").contains("| — | — |"));
        let t2 = table2(&d, PaperColumns::Compare);
        assert!(line_of(&t2, "| densenet | — | Different | 0.750 |").len() > 10);
    }

    #[test]
    fn network_tables_and_table4_cover_both_splits() {
        let d: Results = [("two-chan-class".to_string(), toy("two-chan-class"))].into();
        let s: Results = [("two-chan-class".to_string(), toy("two-chan-class"))].into();
        let t3 = table3(&s, PaperColumns::Compare);
        // Paper S: AUC 0.944, mean 86.7: deltas -0.194 and -20.0.
        let row = line_of(&t3, "| 2-Chan CNN | 2 Class | Same | 0.750 |");
        assert!(row.contains("| 0.944 | -0.194 |"), "{row}");
        assert!(row.ends_with("| 66.7 | 86.7 | -20.0 |"), "{row}");
        // Siamese rows are there with the paper's figures even though not run.
        assert!(line_of(&t3, "| Siamese CNN | Score | Same | not run |").contains("0.895"));
        let t4 = table4(&d, &s, PaperColumns::Compare);
        let rows: Vec<&str> = t4.lines().skip(2).collect();
        // Four networks, each on D then S.
        assert_eq!(rows.len(), 8, "{t4}");
        assert!(rows[0].starts_with("| 2-Chan CNN | 2 Class | Different | 50.0 | 67.3 | -17.3 |"));
        assert!(rows[1].starts_with("| 2-Chan CNN | 2 Class | Same | 50.0 | 86.6 | -36.6 |"));
        let all = tables_markdown(&d, &s, PaperColumns::Compare);
        assert_eq!(all.matches("\n## Table").count() + 1, 4);
    }

    #[test]
    fn results_json_has_both_splits_without_curves() {
        let d: Results = [("sift".to_string(), toy("sift"))].into();
        let s = Results::new();
        let v = results_json(&d, &s).unwrap();
        assert_eq!(v["d"]["sift"]["auc"], 0.75);
        assert!(v["d"]["sift"].get("roc").is_none());
        assert_eq!(v["d"]["sift"]["per_kind"]["obj-bg-"], 1.0);
        assert!(v["s"].as_object().unwrap().is_empty());
    }

    #[test]
    fn extra_summaries_join_their_split_and_never_replace_a_scorer() {
        let d: Results = [("sift".to_string(), toy("sift"))].into();
        let mut v = results_json(&d, &Results::new()).unwrap();
        let extra = serde_json::json!({"d": {"best": {"auc": 0.9}}, "seeds": {"n": 3}});
        merge_extra(&mut v, extra.as_object().unwrap()).unwrap();
        assert_eq!(v["d"]["best"]["auc"], 0.9);
        assert_eq!(v["d"]["sift"]["auc"], 0.75);
        assert_eq!(v["seeds"]["n"], 3);
        let clash = serde_json::json!({"d": {"sift": 1}});
        let err = merge_extra(&mut v, clash.as_object().unwrap()).unwrap_err();
        assert!(err.to_string().contains("d.sift"), "{err}");
        let twice = serde_json::json!({"seeds": 1});
        assert!(merge_extra(&mut v, twice.as_object().unwrap()).is_err());
    }

    #[test]
    fn figures_are_written_for_the_scorers_present() {
        let dir = std::env::temp_dir().join(format!("sm-report-{}", std::process::id()));
        let d: Results = [
            ("two-chan-class".to_string(), toy("two-chan-class")),
            ("sift".to_string(), toy("sift")),
        ]
        .into();
        let figures = write_roc_figures(&dir, &d, &Results::new()).unwrap();
        // Fig. 2 (two curves) and Fig. 3a (D only); no Siamese curve, so no Fig. 3b.
        assert_eq!(figures.len(), 2);
        assert!(figures.iter().all(|f| f.png.is_file() && f.svg.is_file()));
        let svg = std::fs::read_to_string(&figures[0].svg).unwrap();
        assert!(svg.contains("2-Chan CNN Class D (AUC 0.750)"));
        let md = figures_markdown(&figures, &dir);
        assert!(md.contains("](roc-d-all.png)"), "{md}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn write_report_assembles_readme_results_and_figures() {
        let dir = std::env::temp_dir().join(format!("sm-report-all-{}", std::process::id()));
        let d: Results = [(
            Method::SiameseScore.name().to_string(),
            toy(Method::SiameseScore.name()),
        )]
        .into();
        let s: Results = [(
            Method::SiameseScore.name().to_string(),
            toy(Method::SiameseScore.name()),
        )]
        .into();
        let readme = write_report(
            &dir,
            "# Report\n\nIntro.\n",
            &d,
            &s,
            PaperColumns::Compare,
            "",
            &serde_json::Map::new(),
        )
        .unwrap();
        let text = std::fs::read_to_string(&readme).unwrap();
        assert!(
            text.starts_with("# Report\n\nIntro.\n\n## Table 1"),
            "{text}"
        );
        assert!(text.contains("DenseNet two-channel 0.955"));
        // Fig. 2 and Fig. 3b have a Siamese curve; Fig. 3a has none.
        assert!(text.contains("](roc-d-all.png)") && text.contains("](roc-siamese.svg)"));
        assert!(!text.contains("roc-two-chan"));
        let results: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(RESULTS_NAME)).unwrap())
                .unwrap();
        assert_eq!(results["s"][Method::SiameseScore.name()]["pairs"], 6);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// [`toy`] with its AUC set to `auc`.
    /// (with its 95% interval +-0.01).
    fn with_auc(name: &str, auc: f64) -> (String, Evaluation) {
        let mut e = toy(name);
        e.auc = auc;
        e.auc_ci = [auc - 0.01, auc + 0.01];
        (name.to_string(), e)
    }

    #[test]
    fn the_takeaway_compares_the_best_of_each_family() {
        let d: Results = [
            with_auc("two-chan-class", 0.91),
            with_auc("siamese-score", 0.70),
            with_auc("sift", 0.61),
            with_auc("orb", 0.65),
            with_auc("rf-score", 0.78),
        ]
        .into();
        let t = takeaway(&d).unwrap();
        // 0.910 - 0.650 (ORB, the better keypoint matcher) and 0.910 - 0.780 (RF-Score).
        assert!(t.contains("2-Chan CNN Class (AUC 0.910)"), "{t}");
        assert!(
            t.contains("0.260 above the best keypoint matcher, ORB (0.650)"),
            "{t}"
        );
        assert!(
            t.contains("0.130 above the best learned baseline, RF-Score (0.780)"),
            "{t}"
        );
        assert!(
            t.contains("as the paper found") && !t.contains("overlaps"),
            "{t}"
        );
        let d: Results = [with_auc("two-chan-class", 0.70), with_auc("sift", 0.80)].into();
        let t = takeaway(&d).unwrap();
        assert!(
            t.contains("0.100 below the best keypoint matcher, SIFT (0.800)"),
            "{t}"
        );
        assert!(t.contains("unlike in the paper"), "{t}");
        assert!(!t.contains("learned baseline"), "{t}");
        // Ahead by 0.015 with intervals of +-0.01: [0.805, 0.825] reaches below SIFT's upper
        // end 0.810, so the sentence says the pairs do not separate them.
        let d: Results = [with_auc("two-chan-class", 0.815), with_auc("sift", 0.80)].into();
        let t = takeaway(&d).unwrap();
        assert!(t.contains("0.015 above the best keypoint matcher"), "{t}");
        assert!(
            t.contains("overlaps that of SIFT") && t.contains("does not show clearly"),
            "{t}"
        );
        // The networks' ensemble speaks for the networks where it is ahead of the best one.
        let d: Results = [
            with_auc("two-chan-class", 0.80),
            with_auc(NETWORK_ENSEMBLE, 0.86),
            with_auc("sift", 0.81),
        ]
        .into();
        let t = takeaway(&d).unwrap();
        assert!(
            t.contains("the networks' ensemble, the mean of their match probabilities (AUC 0.860), is 0.050 above the best keypoint matcher, SIFT (0.810)"),
            "{t}"
        );
        let d: Results = [
            with_auc("two-chan-class", 0.90),
            with_auc(NETWORK_ENSEMBLE, 0.86),
            with_auc("sift", 0.81),
        ]
        .into();
        let t = takeaway(&d).unwrap();
        assert!(
            t.contains("the best network, 2-Chan CNN Class (AUC 0.900), is 0.090 above"),
            "{t}"
        );
        // Nothing to compare: no sentence.
        assert_eq!(takeaway(&[with_auc("sift", 0.8)].into()), None);
        assert_eq!(takeaway(&[with_auc("two-chan-class", 0.8)].into()), None);
    }

    #[test]
    fn reference_columns_show_the_paper_without_a_difference() {
        let d: Results = [("sift".to_string(), toy("sift"))].into();
        let t = table1(&d, PaperColumns::Reference);
        assert!(!t.contains('Δ'), "{t}");
        let header = t.lines().next().unwrap();
        assert!(header.starts_with("| Method | AUC | 95% CI | Paper (real data) | FPR95 % |"));
        // SIFT: ours 0.750 beside the paper's 0.610, then mean 66.7 beside 54.0.
        let sift = line_of(&t, "| SIFT |");
        assert!(sift.starts_with("| SIFT | 0.750 |"), "{sift}");
        assert!(
            sift.contains("| 0.610 |") && !sift.contains("+0.140"),
            "{sift}"
        );
        assert_eq!(
            sift.split('|').count(),
            header.split('|').count(),
            "{header}\n{sift}"
        );
        let all = tables_markdown(&d, &Results::new(), PaperColumns::Reference);
        assert!(all.contains("not a figure to subtract"), "{all}");
    }

    #[test]
    fn text_table_aligns_one_row_a_scorer() {
        let t = text_table(&[toy("sift"), toy("a-longer-name")]);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 3);
        assert!(lines[1].starts_with("sift               6  0.750"), "{t}");
        assert!(lines[2].ends_with("50.0%     50.0%   100.0%  66.7%"), "{t}");
    }
}
