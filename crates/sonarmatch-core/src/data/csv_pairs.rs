//! A CSV of image-file pairs, `a,b,label[,kind]`, paths relative to the CSV: the way to
//! bring pairs made elsewhere into sonarmatch.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::image_io;
use crate::pairs::{Pair, PairKind, PairSet, PatchInfo};
use crate::{Error, Patch, Result};

/// Reads a pair CSV into a pair set. A first line whose label is not 0 or 1 is taken as a
/// header. Images of any size are resized (bilinear) to 96x96; each file is read once.
pub fn import(csv: &Path) -> Result<PairSet> {
    let text = std::fs::read_to_string(csv).map_err(|e| Error::io(csv, e))?;
    let base = csv.parent().unwrap_or(Path::new("."));
    let err = |line: usize, message: String| Error::Format {
        path: csv.to_path_buf(),
        message: format!("line {line}: {message}"),
    };
    let mut patches = Vec::new();
    let mut patch_info = Vec::new();
    let mut index_of: HashMap<PathBuf, u32> = HashMap::new();
    let mut pairs = Vec::new();
    for (n, raw) in text.lines().enumerate() {
        let line_no = n + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() < 3 || fields.len() > 4 {
            return Err(err(
                line_no,
                format!("expected a,b,label[,kind], got {} fields", fields.len()),
            ));
        }
        let label = match fields[2] {
            "1" | "true" => true,
            "0" | "false" => false,
            other if n == 0 && pairs.is_empty() => {
                let _ = other; // a header line such as `a,b,label,kind`
                continue;
            }
            other => return Err(err(line_no, format!("label {other:?} is not 0 or 1"))),
        };
        let kind = match fields.get(3) {
            None | Some(&"") => PairKind::Unknown,
            Some(k) => k
                .parse::<PairKind>()
                .map_err(|e| err(line_no, e.to_string()))?,
        };
        let mut index = |rel: &str| -> Result<u32> {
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
        let a = index(fields[0])?;
        let b = index(fields[1])?;
        pairs.push(Pair { a, b, label, kind });
    }
    if pairs.is_empty() {
        return Err(Error::format(csv, "holds no pair"));
    }
    Ok(PairSet {
        patches,
        patch_info,
        pairs,
        meta: serde_json::json!({
            "source": "import-csv",
            "csv": csv.file_name().map(|n| n.to_string_lossy().into_owned()),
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
        let set = import(&csv).unwrap();
        assert_eq!(set.len(), 2);
        assert_eq!(set.patches.len(), 2, "each file read once");
        assert_eq!(set.pairs[0].kind, PairKind::ObjObjNeg);
        assert_eq!(set.pairs[1].kind, PairKind::Unknown);
        assert_eq!(set.patches[0].get(50, 50), 80, "resized to 96x96");

        std::fs::write(&csv, "img/a.png,img/missing.png,1\n").unwrap();
        let e = import(&csv).unwrap_err().to_string();
        assert!(e.contains("pairs.csv") && e.contains("missing.png"), "{e}");
        std::fs::write(&csv, "img/a.png,img/b.png,1\nimg/a.png,img/b.png,maybe\n").unwrap();
        let e = import(&csv).unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
