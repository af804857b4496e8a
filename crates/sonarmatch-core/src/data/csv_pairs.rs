//! A CSV of image-file pairs, `a,b,label[,kind]`, paths relative to the CSV: the way to
//! bring pairs made elsewhere into sonarmatch.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::image_io;
use crate::pairs::{Pair, PairKind, PairSet, PatchInfo};
use crate::{Error, Patch, Result};

/// Whether the first line of a pair CSV is a header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Header {
    /// A header exactly when the first line is the column names `a,b,label` or
    /// `a,b,label,kind` (any case): a data line cannot be that, since `label` is no label.
    #[default]
    Auto,
    /// The first line is a header, whatever it holds.
    Yes,
    /// Every line is data.
    No,
}

/// The column names of a pair CSV.
pub const COLUMNS: [&str; 4] = ["a", "b", "label", "kind"];

fn is_column_header(record: &csv::StringRecord) -> bool {
    (3..=4).contains(&record.len())
        && record
            .iter()
            .zip(COLUMNS)
            .all(|(field, name)| field.eq_ignore_ascii_case(name))
}

/// Reads a pair CSV into a pair set: `a,b,label[,kind]`, fields quoted as RFC 4180 allows,
/// blank lines and lines starting with `#` skipped. Every other line must be a pair, or
/// the import fails naming the file and the line. Images of any size are resized
/// (bilinear) to 96x96; each file is read once.
pub fn import(csv_path: &Path, header: Header) -> Result<PairSet> {
    let file = std::fs::File::open(csv_path).map_err(|e| Error::io(csv_path, e))?;
    let base = csv_path.parent().unwrap_or(Path::new("."));
    let err = |line: u64, message: String| Error::Format {
        path: csv_path.to_path_buf(),
        message: format!("line {line}: {message}"),
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(file);
    let mut patches = Vec::new();
    let mut patch_info = Vec::new();
    let mut index_of: HashMap<PathBuf, u32> = HashMap::new();
    let mut pairs = Vec::new();
    let mut first = true;
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            err(line, format!("not valid CSV: {e}"))
        })?;
        let line_no = record.position().map_or(0, |p| p.line());
        let is_first = std::mem::replace(&mut first, false);
        if is_first
            && (header == Header::Yes || (header == Header::Auto && is_column_header(&record)))
        {
            continue;
        }
        if record.len() < 3 || record.len() > 4 {
            return Err(err(
                line_no,
                format!("expected a,b,label[,kind], got {} fields", record.len()),
            ));
        }
        let label = match &record[2] {
            "1" | "true" => true,
            "0" | "false" => false,
            other => {
                let hint = if is_first && header == Header::Auto {
                    " (a header line must be `a,b,label` or `a,b,label,kind`; --header \
                     skips any first line)"
                } else {
                    ""
                };
                return Err(err(line_no, format!("label {other:?} is not 0 or 1{hint}")));
            }
        };
        let kind = match record.get(3) {
            None | Some("") => PairKind::Unknown,
            Some(k) => k
                .parse::<PairKind>()
                .map_err(|e| err(line_no, e.to_string()))?,
        };
        if kind.label().is_some_and(|l| l != label) {
            return Err(err(
                line_no,
                format!(
                    "kind {kind} contradicts label {}",
                    if label { 1 } else { 0 }
                ),
            ));
        }
        let mut index = |rel: &str| -> Result<u32> {
            if rel.is_empty() {
                return Err(err(line_no, "an image path is empty".into()));
            }
            let path = base.join(rel);
            if let Some(&i) = index_of.get(&path) {
                return Ok(i);
            }
            if !path.is_file() {
                return Err(err(
                    line_no,
                    format!("image {} does not exist", path.display()),
                ));
            }
            let image = image_io::read_gray(&path)?;
            let i = patches.len() as u32;
            patches.push(Patch::from_image(&image));
            patch_info.push(PatchInfo {
                source: rel.to_string(),
                class: None,
                bbox: None,
                box_index: None,
            });
            index_of.insert(path, i);
            Ok(i)
        };
        let a = index(&record[0])?;
        let b = index(&record[1])?;
        pairs.push(Pair { a, b, label, kind });
    }
    if pairs.is_empty() {
        return Err(Error::format(csv_path, "holds no pair"));
    }
    Ok(PairSet {
        patches,
        patch_info,
        pairs,
        meta: serde_json::json!({
            "source": "import-csv",
            "csv": csv_path.file_name().map(|n| n.to_string_lossy().into_owned()),
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn imports_pairs_and_names_missing_files() {
        let dir = std::env::temp_dir().join(format!("sm-csv-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("img")).unwrap();
        image::GrayImage::from_pixel(40, 30, image::Luma([80]))
            .save(dir.join("img/a.png"))
            .unwrap();
        image::GrayImage::from_pixel(96, 96, image::Luma([20]))
            .save(dir.join("img/b.png"))
            .unwrap();
        let csv = dir.join("pairs.csv");
        std::fs::write(
            &csv,
            "a,b,label,kind\nimg/a.png,img/b.png,0,obj-obj-\nimg/a.png,img/a.png,1\n",
        )
        .unwrap();
        let set = import(&csv, Header::Auto).unwrap();
        assert_eq!(set.len(), 2);
        assert_eq!(set.patches.len(), 2, "each file read once");
        assert_eq!(set.pairs[0].kind, PairKind::ObjObjNeg);
        assert_eq!(set.pairs[1].kind, PairKind::Unknown);
        assert_eq!(set.patches[0].get(50, 50), 80, "resized to 96x96");

        std::fs::write(&csv, "img/a.png,img/missing.png,1\n").unwrap();
        let e = import(&csv, Header::Auto).unwrap_err().to_string();
        assert!(e.contains("pairs.csv") && e.contains("missing.png"), "{e}");
        std::fs::write(&csv, "img/a.png,img/b.png,1\nimg/a.png,img/b.png,maybe\n").unwrap();
        let e = import(&csv, Header::Auto).unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
        // A kind that says the opposite of the label is refused where it stands.
        std::fs::write(
            &csv,
            "img/a.png,img/b.png,0\nimg/a.png,img/b.png,0,obj-obj+\n",
        )
        .unwrap();
        let e = import(&csv, Header::Auto).unwrap_err().to_string();
        assert!(
            e.contains("line 2: kind obj-obj+ contradicts label 0"),
            "{e}"
        );

        // A first line that is data with a bad label is an error, never a header.
        std::fs::write(&csv, "img/a.png,img/b.png,2\nimg/a.png,img/b.png,1\n").unwrap();
        let e = import(&csv, Header::Auto).unwrap_err().to_string();
        assert!(e.contains("line 1: label \"2\" is not 0 or 1"), "{e}");
        // Quoted fields (RFC 4180) are data too: the first line is kept.
        std::fs::write(
            &csv,
            "\"img/a.png\",\"img/b.png\",\"1\"\nimg/a.png,img/b.png,0\n",
        )
        .unwrap();
        assert_eq!(import(&csv, Header::Auto).unwrap().len(), 2);
        // --header skips any first line, --no-header none.
        std::fs::write(&csv, "first,second,match\nimg/a.png,img/b.png,0\n").unwrap();
        assert_eq!(import(&csv, Header::Yes).unwrap().len(), 1);
        let e = import(&csv, Header::No).unwrap_err().to_string();
        assert!(e.contains("line 1"), "{e}");
        std::fs::write(&csv, "A,B,Label\nimg/a.png,img/b.png,0\n").unwrap();
        assert_eq!(import(&csv, Header::Auto).unwrap().len(), 1);
        // A path with a comma, quoted.
        std::fs::copy(dir.join("img/a.png"), dir.join("img/a,c.png")).unwrap();
        std::fs::write(&csv, "\"img/a,c.png\",img/b.png,1\n").unwrap();
        assert_eq!(
            import(&csv, Header::Auto).unwrap().patches[0].get(50, 50),
            80
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
