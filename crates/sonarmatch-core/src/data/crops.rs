//! Class-per-folder crop sets, the layout of many public sonar patch sets:
//! `ROOT/<class>/**/*.png`, each image one object of that class (of any size), and
//! optionally `ROOT/background/**/*.png` for background patches.

use std::collections::HashMap;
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

/// Folders already read, by canonical path, with the path they were first reached by.
type Visited = HashMap<PathBuf, PathBuf>;

/// Records that `dir` is being read; refuses a folder reached a second time, through a
/// symbolic link (`loop -> .` inside a class folder would otherwise count every crop once
/// per trip round the loop, silently) or two links to one folder (each crop twice).
fn visit(dir: &Path, visited: &mut Visited) -> Result<()> {
    let canonical = std::fs::canonicalize(dir).map_err(|e| Error::io(dir, e))?;
    if let Some(first) = visited.get(&canonical) {
        return Err(Error::Dataset(format!(
            "{}: leads to the folder {} already read as {} (a symbolic link loop or a second \
             link to one folder); its crops would count twice, so remove the link",
            dir.display(),
            canonical.display(),
            first.display()
        )));
    }
    visited.insert(canonical, dir.to_path_buf());
    Ok(())
}

fn images_under(dir: &Path, out: &mut Vec<PathBuf>, visited: &mut Visited) -> Result<()> {
    visit(dir, visited)?;
    let mut entries: Vec<PathBuf> = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        entries.push(entry.map_err(|e| Error::io(dir, e))?.path());
    }
    entries.sort();
    for path in entries {
        if path.is_dir() {
            images_under(&path, out, visited)?;
        } else if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("png"))
        {
            out.push(path);
        }
    }
    Ok(())
}

/// True when `root` looks like a crop set: sub-folders, no annotation folder, and no image
/// folder of a frame set (`Images/` without `BoxAnnotations/` is a frame set that lost its
/// annotations; [`super::Dataset::load`] then says so instead of reading a class "Images").
pub fn is_crop_set(root: &Path) -> bool {
    root.is_dir()
        && !super::frames::ANNOTATION_DIRS
            .iter()
            .any(|d| root.join(d).is_dir())
        && !super::frames::FRAME_IMAGE_DIRS
            .iter()
            .any(|d| root.join(d).is_dir())
        && std::fs::read_dir(root)
            .map(|mut d| d.any(|e| e.is_ok_and(|e| e.path().is_dir())))
            .unwrap_or(false)
}

/// The layout of a crop set, in words, for the commands to say what they recognised.
pub const LAYOUT: &str = "crop set (one folder of PNG crops per class)";

/// Reads every crop under `root`. An empty class folder is an error: it is almost always
/// a mistake, and silently dropping it would change the split.
pub fn load(root: &Path) -> Result<CropSet> {
    load_with(root, None)
}

/// Reads every crop under `root` like [`load`], but an image that does not decode is a
/// problem in the returned list (naming the file) instead of the end of the load, so that
/// `inspect` can report every bad image at once. Everything else is still an error.
pub fn load_checked(root: &Path) -> Result<(CropSet, Vec<String>)> {
    let mut problems = Vec::new();
    let set = load_with(root, Some(&mut problems))?;
    Ok((set, problems))
}

/// [`load`] with undecodable images collected into `problems` when it is given.
fn load_with(root: &Path, mut problems: Option<&mut Vec<String>>) -> Result<CropSet> {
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
    // The root itself counts as read, so that a link back to it is caught too.
    let mut visited = Visited::new();
    visit(root, &mut visited)?;
    for dir in classes {
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut files = Vec::new();
        images_under(&dir, &mut files, &mut visited)?;
        if files.is_empty() {
            return Err(Error::Dataset(format!(
                "{}: class folder holds no PNG image",
                dir.display()
            )));
        }
        let is_background = name.eq_ignore_ascii_case(BACKGROUND_FOLDER);
        for file in files {
            let image = match (image_io::read_gray(&file), problems.as_deref_mut()) {
                (Ok(image), _) => image,
                (Err(e), Some(problems)) => {
                    problems.push(e.to_string());
                    continue;
                }
                (Err(e), None) => return Err(e),
            };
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
        std::fs::remove_dir_all(dir.join("Empty")).unwrap();
        // Bad images stop `load` at the first, and are each listed by `load_checked`.
        std::fs::write(dir.join("Can").join("empty.png"), b"").unwrap();
        std::fs::write(dir.join("Tire").join("text.png"), b"not a png").unwrap();
        let e = load(&dir).unwrap_err().to_string();
        assert!(e.contains("empty.png"), "{e}");
        let (set, problems) = load_checked(&dir).unwrap();
        assert_eq!(set.objects.len(), 5);
        assert_eq!(problems.len(), 2, "{problems:?}");
        assert!(problems[0].contains("empty.png") && problems[1].contains("text.png"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_frame_set_without_annotations_is_not_a_crop_set() {
        let dir = std::env::temp_dir().join(format!("sm-crops-images-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("Images")).unwrap();
        image::GrayImage::from_pixel(8, 8, image::Luma([9]))
            .save(dir.join("Images").join("f.png"))
            .unwrap();
        assert!(!is_crop_set(&dir));
        let e = crate::data::Dataset::load(&dir, &crate::progress::Silent)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("has Images/ but no BoxAnnotations/") && e.contains("rename"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn symbolic_link_loops_are_refused_not_counted_again() {
        let dir = std::env::temp_dir().join(format!("sm-crops-loop-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("Can")).unwrap();
        std::fs::create_dir_all(dir.join("Tire")).unwrap();
        for class in ["Can", "Tire"] {
            image::GrayImage::from_pixel(8, 8, image::Luma([9]))
                .save(dir.join(class).join("0.png"))
                .unwrap();
        }
        assert_eq!(load(&dir).unwrap().objects.len(), 2);
        // `loop -> .` inside a class folder.
        std::os::unix::fs::symlink(".", dir.join("Can").join("loop")).unwrap();
        let e = load(&dir).unwrap_err().to_string();
        assert!(e.contains("loop") && e.contains("count twice"), "{e}");
        std::fs::remove_file(dir.join("Can").join("loop")).unwrap();
        // A link back to the root, and a second link to a class folder.
        std::os::unix::fs::symlink("..", dir.join("Tire").join("up")).unwrap();
        assert!(load(&dir).unwrap_err().to_string().contains("up"));
        std::fs::remove_file(dir.join("Tire").join("up")).unwrap();
        std::os::unix::fs::symlink("../Can", dir.join("Tire").join("cans")).unwrap();
        assert!(load(&dir).unwrap_err().to_string().contains("cans"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
