//! Class-per-folder crop sets, the layout of many public sonar patch sets:
//! `ROOT/<class>/**/*.png`, each image one object of that class (of any size), and
//! optionally `ROOT/background/**/*.png` for background patches.

use std::path::{Path, PathBuf};

use super::image_io;
use crate::pairs::PatchInfo;
use crate::{Error, Patch, Result};

/// The folder name (any case) that holds background crops rather than a class.
pub const BACKGROUND_FOLDER: &str = "background";

/// One crop: its patch (resized to 96x96) and provenance.
#[derive(Debug, Clone, PartialEq)]
pub struct Crop {
    pub patch: Patch,
    pub info: PatchInfo,
}

/// A crop set: objects with their class, and background crops.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CropSet {
    pub objects: Vec<Crop>,
    pub backgrounds: Vec<Crop>,
}

fn images_under(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            images_under(&path, out)?;
        } else if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("png"))
        {
            out.push(path);
        }
    }
    Ok(())
}

/// True when `root` looks like a crop set: sub-folders, no annotation folder.
pub fn is_crop_set(root: &Path) -> bool {
    root.is_dir()
        && !root.join("BoxAnnotations").is_dir()
        && !root.join("Annotations").is_dir()
        && std::fs::read_dir(root)
            .map(|mut d| d.any(|e| e.is_ok_and(|e| e.path().is_dir())))
            .unwrap_or(false)
}

/// Reads every crop under `root`. An empty class folder is an error: it is almost always
/// a mistake, and silently dropping it would change the split.
pub fn load(root: &Path) -> Result<CropSet> {
    let mut classes: Vec<PathBuf> = std::fs::read_dir(root)
        .map_err(|e| Error::io(root, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    classes.sort();
    if classes.is_empty() {
        return Err(Error::Dataset(format!(
            "{}: no class folders (a crop set has one folder per class holding PNG crops)",
            root.display()
        )));
    }
    let mut set = CropSet::default();
    for dir in classes {
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut files = Vec::new();
        images_under(&dir, &mut files)?;
        if files.is_empty() {
            return Err(Error::Dataset(format!(
                "{}: class folder holds no PNG image",
                dir.display()
            )));
        }
        let is_background = name.eq_ignore_ascii_case(BACKGROUND_FOLDER);
        for file in files {
            let image = image_io::read_gray(&file)?;
            let rel = file
                .strip_prefix(root)
                .unwrap_or(&file)
                .to_string_lossy()
                .into_owned();
            let crop = Crop {
                patch: Patch::from_image(&image),
                info: PatchInfo {
                    source: rel,
                    class: (!is_background).then(|| name.clone()),
                    bbox: None,
                    box_index: None,
                },
            };
            if is_background {
                set.backgrounds.push(crop);
            } else {
                set.objects.push(crop);
            }
        }
    }
    Ok(set)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_classes_and_background_and_rejects_empty_folders() {
        let dir = std::env::temp_dir().join(format!("sm-crops-{}", std::process::id()));
        for (class, n) in [("Can", 2), ("Tire", 3), ("Background", 1)] {
            std::fs::create_dir_all(dir.join(class)).unwrap();
            for i in 0..n {
                image::GrayImage::from_pixel(30 + i, 20, image::Luma([10 * i as u8]))
                    .save(dir.join(class).join(format!("{i}.png")))
                    .unwrap();
            }
        }
        assert!(is_crop_set(&dir));
        let set = load(&dir).unwrap();
        assert_eq!(set.objects.len(), 5);
        assert_eq!(set.backgrounds.len(), 1);
        assert_eq!(set.objects[0].info.class.as_deref(), Some("Can"));
        std::fs::create_dir_all(dir.join("Empty")).unwrap();
        let e = load(&dir).unwrap_err().to_string();
        assert!(e.contains("Empty"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
