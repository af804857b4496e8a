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
    // (name, network, extra train flags): the four networks and the descriptor network,
    // one widened, whose export must follow the wider layers' shapes, and one with batch
    // normalisation, exported as its running statistics' affine map (in the shared
    // branch of a siamese network: both patches' passes and the decision layers), and
    // the central-surround streams (the fovea's crop and the surround's 2x2 means in the
    // graph, each stream normalised), the five-stage tower of 3x3 kernels, and a siamese
    // classifier reading |fa - fb| and fa * fb (Sub, Abs and Mul in the graph).
    let runs: [(&str, &str, &[&str]); 10] = [
        ("two-chan-class", "two-chan-class", &[]),
        ("two-chan-score", "two-chan-score", &[]),
        ("siamese-class", "siamese-class", &[]),
        ("siamese-score", "siamese-score", &[]),
        ("siamese-descriptor", "siamese-descriptor", &[]),
        ("two-chan-class-w2", "two-chan-class", &["--width", "2"]),
        ("siamese-score-bn", "siamese-score", &["--batch-norm"]),
        (
            "two-chan-score-cs",
            "two-chan-score",
            &["--input", "central-surround", "--batch-norm"],
        ),
        (
            "two-chan-class-deep",
            "two-chan-class",
            &["--stages", "five-3x3", "--batch-norm"],
        ),
        (
            "siamese-class-dp",
            "siamese-class",
            &["--pair-features", "diff-product"],
        ),
    ];
    let val = p("d/val.pairs");
    for (model, network, extra) in runs {
        let run_dir = p(model);
        // The validation pairs as training pairs: a few seconds, and trained weights all
        // the same (a fresh network's scores would all sit near 0.5). Small batches, no
        // dropout and He weights for the siamese classifiers (the demo's), because batches
        // of 32 with dropout left two-chan-class and siamese-score within 1e-4 of a
        // constant on an AVX-512 CPU (whose sums differ from AVX2's): too flat to show a
        // wrong export.
        let mut args = vec![
            "train",
            "--model",
            network,
            "--train",
            &val,
            "--val",
            &val,
            "--out",
            &run_dir,
            "--epochs",
            "1",
            "--dropout",
            "0",
            "--init",
            "siamese-he",
            "--batch",
            "8",
        ];
        args.extend_from_slice(extra);
        run(bin, &args);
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
