//! Box-labelled frames on disk: `Images/*.png` beside `BoxAnnotations/*.xml` (the
//! water-tank layout) or `Annotations/*.xml` (Pascal VOC), recognised per file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use image::GrayImage;

use super::annotation::{self, Annotation};
use super::image_io;
use crate::geometry::BBox;
use crate::progress::Reporter;
use crate::{Error, Result};

/// Folders that may hold the annotation XML files, in the order they are looked for.
pub const ANNOTATION_DIRS: &[&str] = &["BoxAnnotations", "Annotations"];
/// Folders that may hold the images an annotation names.
const IMAGE_DIRS: &[&str] = &["Images", "JPEGImages", "images", "."];
/// Image folders of a frame set: a folder of these names without an annotation folder
/// beside it is a frame set that lost its annotations, not a crop set with such a class.
pub const FRAME_IMAGE_DIRS: &[&str] = &["Images", "JPEGImages", "images"];

/// One labelled frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The image file name, as the annotation gives it.
    pub name: String,
    pub image_path: PathBuf,
    pub annotation_path: PathBuf,
    pub width: u32,
    pub height: u32,
    /// Boxes that passed the checks (inside the frame, non-empty), in file order.
    pub objects: Vec<Annotation>,
}

impl Frame {
    /// Decodes the frame's image, checking it has the size its annotation says.
    pub fn load_image(&self) -> Result<GrayImage> {
        let image = image_io::read_gray(&self.image_path)?;
        if image.dimensions() != (self.width, self.height) {
            return Err(Error::format(
                &self.image_path,
                format!(
                    "image is {}x{} but {} says {}x{}",
                    image.width(),
                    image.height(),
                    self.annotation_path.display(),
                    self.width,
                    self.height
                ),
            ));
        }
        Ok(image)
    }
}

/// Problems found while loading that did not stop it: each is counted and shown.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoadReport {
    /// Which layout was recognised, in words (e.g. "frames: Images/ + BoxAnnotations/").
    pub layout: String,
    pub warnings: Vec<String>,
}

/// A set of labelled frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    pub root: PathBuf,
    pub frames: Vec<Frame>,
}

impl Dataset {
    /// Reads every annotation under `root` (frames sorted by annotation file name).
    ///
    /// Malformed XML, a missing image or an unreadable folder is an error naming the file.
    /// A box of zero size or wholly outside its frame is dropped, and a box that crosses the
    /// frame edge is clipped; both are reported in the returned [`LoadReport`].
    pub fn load(root: &Path, reporter: &dyn Reporter) -> Result<(Dataset, LoadReport)> {
        if !root.is_dir() {
            return Err(Error::Dataset(format!(
                "{}: not a folder (expected Images/ and BoxAnnotations/ inside)",
                root.display()
            )));
        }
        let Some(annotation_name) = ANNOTATION_DIRS.iter().find(|d| root.join(d).is_dir()) else {
            if let Some(images) = FRAME_IMAGE_DIRS.iter().find(|d| root.join(d).is_dir()) {
                return Err(Error::Dataset(format!(
                    "{}: has {images}/ but no BoxAnnotations/ or Annotations/ folder beside it: \
                     a frame set whose annotations are missing? (Read as a crop set it would \
                     have a class named {images:?}; if it is one, rename that folder.)",
                    root.display()
                )));
            }
            return Err(Error::Dataset(format!(
                "{}: no BoxAnnotations/ or Annotations/ folder; a frame data set has \
                 Images/*.png and BoxAnnotations/*.xml",
                root.display()
            )));
        };
        let annotation_dir = root.join(annotation_name);
        let mut xml_files: Vec<PathBuf> = std::fs::read_dir(&annotation_dir)
            .map_err(|e| Error::io(&annotation_dir, e))?
            .filter_map(|entry| entry.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("xml")))
            .collect();
        xml_files.sort();
        if xml_files.is_empty() {
            return Err(Error::Dataset(format!(
                "{}: folder holds no .xml annotation",
                annotation_dir.display()
            )));
        }
        let images = FRAME_IMAGE_DIRS
            .iter()
            .find(|d| root.join(d).is_dir())
            .map_or("images beside the XML".to_string(), |d| format!("{d}/"));
        let mut report = LoadReport {
            layout: format!("box-labelled frames ({images} + {annotation_name}/)"),
            warnings: Vec::new(),
        };
        let mut frames = Vec::with_capacity(xml_files.len());
        let bar = reporter.progress("annotations", xml_files.len() as u64);
        for xml in &xml_files {
            frames.push(load_frame(root, xml, &mut report)?);
            bar.inc(1);
        }
        drop(bar);
        Ok((
            Dataset {
                root: root.to_path_buf(),
                frames,
            },
            report,
        ))
    }

    /// Decodes every frame's image and checks its size against its annotation: one problem
    /// (naming the file) for each image that is empty, truncated, not an image or of another
    /// size. Loading reads only image headers, so `inspect` calls this to vouch for them.
    pub fn check_images(&self) -> Vec<String> {
        self.frames
            .iter()
            .filter_map(|f| f.load_image().err().map(|e| e.to_string()))
            .collect()
    }

    /// Boxes per class over all frames, sorted by class name.
    pub fn class_counts(&self) -> BTreeMap<String, usize> {
        let mut counts = BTreeMap::new();
        for frame in &self.frames {
            for object in &frame.objects {
                *counts.entry(object.class.clone()).or_insert(0) += 1;
            }
        }
        counts
    }
}

fn find_image(root: &Path, xml: &Path, filename: &str) -> Result<PathBuf> {
    // `<filename>` is sometimes a bare name and sometimes a path: only its name counts.
    let name = Path::new(filename)
        .file_name()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(filename));
    IMAGE_DIRS
        .iter()
        .map(|d| root.join(d).join(&name))
        .find(|p| p.is_file())
        .ok_or_else(|| {
            Error::Dataset(format!(
                "{}: names image {filename:?}, which is not in {}/Images/",
                xml.display(),
                root.display()
            ))
        })
}

fn load_frame(root: &Path, xml: &Path, report: &mut LoadReport) -> Result<Frame> {
    let ann = annotation::read(xml)?;
    let image_path = find_image(root, xml, &ann.filename)?;
    let (width, height) = match ann.size {
        Some((w, h)) if w > 0 && h > 0 => (w, h),
        _ => image::ImageReader::open(&image_path)
            .map_err(|e| Error::io(&image_path, e))?
            .with_guessed_format()
            .map_err(|e| Error::io(&image_path, e))?
            .into_dimensions()
            .map_err(|source| Error::Image {
                path: image_path.clone(),
                source,
            })?,
    };
    let mut objects = Vec::with_capacity(ann.objects.len());
    for (index, object) in ann.objects.into_iter().enumerate() {
        match check_box(&object.bbox, width, height) {
            BoxCheck::Ok => objects.push(object),
            BoxCheck::Clipped(bbox) => {
                report.warnings.push(format!(
                    "{}: object {index} ({}) crosses the {width}x{height} frame edge; clipped",
                    xml.display(),
                    object.class
                ));
                objects.push(Annotation {
                    class: object.class,
                    bbox,
                });
            }
            BoxCheck::Rejected(why) => report.warnings.push(format!(
                "{}: object {index} ({}) {why}; dropped",
                xml.display(),
                object.class
            )),
        }
    }
    let name = image_path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| ann.filename.clone());
    Ok(Frame {
        name,
        image_path,
        annotation_path: xml.to_path_buf(),
        width,
        height,
        objects,
    })
}

enum BoxCheck {
    Ok,
    Clipped(BBox),
    Rejected(String),
}

/// Boxes smaller than this (in either side, after clipping) cannot give a meaningful patch.
const MIN_BOX_SIDE: f32 = 1.0;

fn check_box(b: &BBox, width: u32, height: u32) -> BoxCheck {
    if b.w < MIN_BOX_SIDE || b.h < MIN_BOX_SIDE {
        return BoxCheck::Rejected(format!("has zero size ({}x{})", b.w, b.h));
    }
    if b.inside(width, height) {
        return BoxCheck::Ok;
    }
    let x0 = b.x.max(0.0);
    let y0 = b.y.max(0.0);
    let x1 = (b.x + b.w).min(width as f32);
    let y1 = (b.y + b.h).min(height as f32);
    if x1 - x0 < MIN_BOX_SIDE || y1 - y0 < MIN_BOX_SIDE {
        return BoxCheck::Rejected(format!(
            "lies outside the {width}x{height} frame (at {},{} size {}x{})",
            b.x, b.y, b.w, b.h
        ));
    }
    BoxCheck::Clipped(BBox::new(x0, y0, x1 - x0, y1 - y0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_checks() {
        assert!(matches!(
            check_box(&BBox::new(0.0, 0.0, 10.0, 10.0), 20, 20),
            BoxCheck::Ok
        ));
        assert!(matches!(
            check_box(&BBox::new(5.0, 5.0, 0.0, 10.0), 20, 20),
            BoxCheck::Rejected(_)
        ));
        assert!(matches!(
            check_box(&BBox::new(30.0, 5.0, 5.0, 5.0), 20, 20),
            BoxCheck::Rejected(_)
        ));
        // A box from x = 15 to 25 in a 20-wide frame keeps x 15..20: 5 wide.
        match check_box(&BBox::new(15.0, 0.0, 10.0, 10.0), 20, 20) {
            BoxCheck::Clipped(b) => assert_eq!(b, BBox::new(15.0, 0.0, 5.0, 10.0)),
            _ => panic!("expected a clipped box"),
        }
    }
}
