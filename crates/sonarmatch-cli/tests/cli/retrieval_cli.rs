//! `embed`, `index`, `retrieve` and `evaluate --descriptors` together: a descriptor
//! network trained briefly, its descriptors searched exactly and through the graph, and
//! every refusal of input that does not belong together.

use crate::common::{json, sonarmatch, Fixture};
use predicates::prelude::*;

/// `sonarmatch index --kind KIND --descriptors DESCRIPTORS --out OUT`, to be asserted.
fn index_cmd(
    kind: &str,
    descriptors: &std::path::Path,
    out: &std::path::Path,
) -> assert_cmd::Command {
    let mut cmd = sonarmatch();
    cmd.args(["index", "--kind", kind, "--descriptors"])
        .arg(descriptors)
        .arg("--out")
        .arg(out);
    cmd
}

fn train(fx: &Fixture, model: &str, out: &std::path::Path) {
    fx.train(&["--model", model, "--epochs", "1", "--batch", "64"], out)
        .assert()
        .success();
}

/// `sonarmatch embed --model MODEL --pairs PAIRS --out OUT`, for further flags and the assert.
fn embed(
    model: impl AsRef<std::ffi::OsStr>,
    pairs: &std::path::Path,
    out: &std::path::Path,
) -> assert_cmd::Command {
    let mut cmd = sonarmatch();
    cmd.args(["embed", "--model"])
        .arg(model)
        .arg("--pairs")
        .arg(pairs)
        .arg("--out")
        .arg(out);
    cmd
}

fn write_png(path: &std::path::Path, w: u32, h: u32) {
    image::GrayImage::from_fn(w, h, |x, y| image::Luma([((x * 7 + y * 3) % 256) as u8]))
        .save(path)
        .unwrap();
}

#[test]
fn descriptors_index_and_retrieve() {
    let fx = Fixture::new(40);
    let run = fx.path("desc");
    train(&fx, "siamese-descriptor", &run);
    let desc = fx.path("test.desc");
    let csv = fx.path("test.csv");
    embed(&run, &fx.side("test"), &desc)
        .arg("--csv")
        .arg(&csv)
        .assert()
        .success()
        .stderr(predicate::str::contains("siamese-descriptor (96 wide)"));
    // One CSV row a patch, 96 values each.
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert!(rows.len() > 10);
    assert!(rows.iter().all(|r| r.split(',').count() == 96));
    // A second embed onto the same file needs --force.
    embed(&run, &fx.side("test"), &desc)
        .assert()
        .failure()
        .stderr(predicate::str::contains("exists; pass --force"));
    // --out and --csv are one output: when the CSV cannot be written (its folder would be
    // inside a file), no descriptor file appears either.
    let blocked = fx.path("blocked.desc");
    embed(&run, &fx.side("test"), &blocked)
        .arg("--csv")
        .arg(csv.join("x.csv"))
        .assert()
        .failure()
        .stderr(predicate::str::contains("test.csv"));
    assert!(!blocked.exists());

    // Retrieval figures, as JSON.
    let eval = fx.path("retrieval.json");
    sonarmatch()
        .args(["evaluate", "--descriptors"])
        .arg(&desc)
        .arg("--json")
        .arg(&eval)
        .assert()
        .success()
        .stdout(predicate::str::contains("mAP"));
    let r = json(&eval);
    let map = r["retrieval"]["overall"]["map"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&map), "{map}");
    assert_eq!(r["model"]["name"], "siamese-descriptor");

    // Without the `hnsw` feature (the default build) a graph index is refused with how to
    // get one, and nothing is written.
    #[cfg(not(feature = "hnsw"))]
    {
        let folder = fx.path("hnsw.index");
        index_cmd("hnsw", &desc, &folder)
            .assert()
            .failure()
            .stderr(predicate::str::contains("--features hnsw"));
        assert!(
            !folder.exists(),
            "a refused index left {}",
            folder.display()
        );
    }
    // Exact and graph indexes: a gallery patch's nearest neighbour is itself.
    let kinds: &[&str] = if cfg!(feature = "hnsw") {
        &["exact", "hnsw"]
    } else {
        &["exact"]
    };
    for &kind in kinds {
        let folder = fx.path(&format!("{kind}.index"));
        index_cmd(kind, &desc, &folder).assert().success();
        let hits = fx.path(&format!("{kind}.csv"));
        sonarmatch()
            .args(["retrieve", "--k", "3", "--index"])
            .arg(&folder)
            .arg("--query")
            .arg(&desc)
            .arg("--out")
            .arg(&hits)
            .assert()
            .success();
        let mut reader = csv::Reader::from_path(&hits).unwrap();
        let mut self_first = 0;
        let mut queries = 0;
        for rec in reader.records() {
            let rec = rec.unwrap();
            if &rec[2] == "1" {
                queries += 1;
                self_first += usize::from(rec[0] == rec[3]);
            }
        }
        assert!(queries > 10);
        // Exact search always finds the query itself (distance 0) first, unless another
        // patch has the very same descriptor; the graph nearly always.
        assert!(
            self_first * 10 >= queries * 9,
            "{kind}: {self_first} of {queries}"
        );
    }

    // A query image of the wrong size is refused by name; a right one is described.
    let index = fx.path("exact.index");
    let good = fx.path("good.png");
    let bad = fx.path("bad.png");
    write_png(&good, 96, 96);
    write_png(&bad, 120, 80);
    sonarmatch()
        .args(["retrieve", "--index"])
        .arg(&index)
        .arg("--model")
        .arg(&run)
        .arg("--query-image")
        .arg(&good)
        .arg(&bad)
        .assert()
        .failure()
        .stderr(predicate::str::contains("bad.png").and(predicate::str::contains("120x80")));
    sonarmatch()
        .args(["retrieve", "--k", "2", "--index"])
        .arg(&index)
        .arg("--model")
        .arg(&run)
        .arg("--query-image")
        .arg(&good)
        .assert()
        .success()
        .stdout(predicate::str::contains("good.png"));

    // Mirrored descriptors are another model's: named so, and refused by a plain index.
    let mirrored = fx.path("mirrored.desc");
    embed(
        format!("mirrored:{}", run.display()),
        &fx.side("test"),
        &mirrored,
    )
    .assert()
    .success()
    .stderr(predicate::str::contains(
        "mirrored(siamese-descriptor) (96 wide)",
    ));
    sonarmatch()
        .args(["retrieve", "--index"])
        .arg(&index)
        .arg("--query")
        .arg(&mirrored)
        .assert()
        .failure()
        .stderr(predicate::str::contains("mirrored(siamese-descriptor)"));
    sonarmatch()
        .args(["retrieve", "--index"])
        .arg(&index)
        .arg("--model")
        .arg(format!("mirrored:{}", run.display()))
        .arg("--query-image")
        .arg(&good)
        .assert()
        .failure()
        .stderr(predicate::str::contains("mirrored(siamese-descriptor)"));
    // An index of mirrored descriptors answers queries described the same way.
    let mirrored_index = fx.path("mirrored.index");
    index_cmd("exact", &mirrored, &mirrored_index)
        .assert()
        .success();
    sonarmatch()
        .args(["retrieve", "--k", "2", "--index"])
        .arg(&mirrored_index)
        .arg("--model")
        .arg(format!("mirrored:{}", run.display()))
        .arg("--query-image")
        .arg(&good)
        .assert()
        .success()
        .stdout(predicate::str::contains("good.png"));

    // Descriptors of another model are refused by the index.
    let sift = fx.path("sift.desc");
    embed("sift-mean", &fx.side("test"), &sift)
        .assert()
        .success();
    sonarmatch()
        .args(["retrieve", "--index"])
        .arg(&index)
        .arg("--query")
        .arg(&sift)
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "128-wide descriptors of sift-mean",
        ));
    sonarmatch()
        .args(["retrieve", "--index"])
        .arg(&index)
        .arg("--model")
        .arg("sift-mean")
        .arg("--query-image")
        .arg(&good)
        .assert()
        .failure()
        .stderr(predicate::str::contains("--model sift-mean"));
    // A pair file is not a descriptor file.
    sonarmatch()
        .args(["index", "--descriptors"])
        .arg(fx.side("test"))
        .arg("--out")
        .arg(fx.path("wrong.index"))
        .assert()
        .failure()
        .stderr(
            predicate::str::contains("test.pairs").and(predicate::str::contains("not descriptors")),
        );
}

#[test]
fn two_channel_networks_have_no_descriptor() {
    let fx = Fixture::new(30);
    let run = fx.path("2ch");
    train(&fx, "two-chan-score", &run);
    embed(&run, &fx.side("test"), &fx.path("x.desc"))
        .assert()
        .failure()
        .stderr(predicate::str::contains("no descriptor of one"));
    assert!(!fx.path("x.desc").exists());
}
