//! Every network, trained briefly by the binary and exported, runs in tract to the
//! binary's scores (to 1e-5) on the test pairs of synthetic sonar.

use std::path::Path;
use std::process::Command;

fn run(bin: &Path, args: &[&str]) {
    let out = Command::new(bin).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "sonarmatch {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn csv_scores(path: &Path) -> Vec<f32> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("scorer,index,label,kind,score"));
    lines
        .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
        .collect()
}

#[test]
fn exports_run_in_tract_to_the_binarys_scores() {
    let Some(bin) = std::env::var_os("SONARMATCH_BIN") else {
        eprintln!("skipped: set SONARMATCH_BIN to a sonarmatch binary (.ci/run does)");
        return;
    };
    let bin = Path::new(&bin);
    let tmp = tempfile::tempdir().unwrap();
    let p = |name: &str| tmp.path().join(name).to_string_lossy().into_owned();
    run(
        bin,
        &[
            "synth",
            "--out",
            &p("data"),
            "--frames",
            "40",
            "--seed",
            "3",
        ],
    );
    run(
        bin,
        &[
            "pairs",
            "--data",
            &p("data"),
            "--split",
            "d",
            "--seed",
            "5",
            "--out",
            &p("d"),
        ],
    );
    let test = p("d/test.pairs");
    for model in [
        "two-chan-class",
        "two-chan-score",
        "siamese-class",
        "siamese-score",
        "siamese-descriptor",
    ] {
        let run_dir = p(model);
        // The validation pairs as training pairs: a few seconds, and trained weights all
        // the same (a fresh network's scores would all sit near 0.5).
        run(
            bin,
            &[
                "train",
                "--model",
                model,
                "--train",
                &p("d/val.pairs"),
                "--val",
                &p("d/val.pairs"),
                "--out",
                &run_dir,
                "--epochs",
                "1",
                "--batch",
                "32",
            ],
        );
        let onnx = p(&format!("{model}.onnx"));
        run(bin, &["export", "--model", &run_dir, "--out", &onnx]);
        let csv = p(&format!("{model}.csv"));
        run(
            bin,
            &[
                "score", "--model", &run_dir, "--pairs", &test, "--out", &csv,
            ],
        );
        let native = csv_scores(Path::new(&csv));
        let tract = sonarmatch_onnx_check::scores(Path::new(&onnx), Path::new(&test)).unwrap();
        assert_eq!(native.len(), tract.len(), "{model}");
        for (i, (n, t)) in native.iter().zip(&tract).enumerate() {
            assert!(
                (n - t).abs() < 1e-5,
                "{model} pair {i}: native {n}, tract {t}"
            );
        }
        assert!(
            native.iter().any(|&s| (s - native[0]).abs() > 1e-4),
            "{model}: {native:?}"
        );
    }
}
