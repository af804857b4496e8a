//! Every pair's score as CSV, `scorer,index,label,kind,score` (index into the pair file,
//! label 1 for a match): what `sonarmatch score --out` and `evaluate --scores` write, for
//! plotting or testing elsewhere. Written with the `csv` crate (RFC 4180 quoting) and
//! atomically.

use std::path::Path;

use crate::pairs::PairSet;
use crate::{io, Error, Result};

/// The header line's columns.
pub const COLUMNS: [&str; 5] = ["scorer", "index", "label", "kind", "score"];

/// Writes one row a pair for each `(scorer name, scores)` of `runs`, scores in pair order.
///
/// # Errors
/// When a run has not one score a pair of `set`, or the file cannot be written.
pub fn write(path: &Path, set: &PairSet, runs: &[(&str, &[f32])]) -> Result<()> {
    for (name, scores) in runs {
        if scores.len() != set.len() {
            return Err(Error::Config(format!(
                "{}: {name} has {} scores for {} pairs",
                path.display(),
                scores.len(),
                set.len()
            )));
        }
    }
    io::write_atomic(path, |w| {
        let mut out = csv::Writer::from_writer(w);
        out.write_record(COLUMNS).map_err(std::io::Error::other)?;
        for (name, scores) in runs {
            for (i, (pair, score)) in set.pairs.iter().zip(scores.iter()).enumerate() {
                let label = u8::from(pair.label).to_string();
                out.write_record([
                    *name,
                    &i.to_string(),
                    &label,
                    &pair.kind.to_string(),
                    &score.to_string(),
                ])
                .map_err(std::io::Error::other)?;
            }
        }
        out.flush()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::test_support::pair_set;
    use crate::pairs::PairKind;

    #[test]
    fn rows_are_quoted_where_needed_and_read_back() {
        let set = pair_set(
            &[0, 9],
            &[
                (0, 1, false, PairKind::ObjBgNeg),
                (1, 1, true, PairKind::ObjObjPos),
            ],
        );
        let dir = std::env::temp_dir().join(format!("sm-scores-{}", std::process::id()));
        let path = dir.join("s.csv");
        let scores = [0.0f32, 0.25];
        write(&path, &set, &[("a,b", &scores)]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("scorer,index,label,kind,score"));
        let first = lines.next().unwrap();
        assert!(first.starts_with("\"a,b\",0,"), "{first}");
        assert!(first.ends_with(",0"), "{first}");
        let mut reader = csv::Reader::from_path(&path).unwrap();
        assert_eq!(reader.records().count(), set.len());
        assert!(write(&path, &set, &[("x", &scores[..1])]).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
