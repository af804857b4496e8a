//! A synthetic forward-looking sonar: the built-in default data, so that every command works
//! with nothing downloaded.
//!
//! [`generate`] writes frames and annotations in the water-tank layout
//! (`DIR/Images/<name>.png`, 8-bit grey 320x480, and `DIR/BoxAnnotations/<name>.xml`), so
//! everything that reads the real data reads these too. What the frames model, and what they
//! do not, is in `docs/synthetic-sonar.md`.
//!
//! - [`fan`]: the field of view and the polar/Cartesian mapping, measured on the real frames.
//! - [`objects`]: ten debris classes as height fields, with per-instance variation.
//! - [`render`]: scenes (objects, clutter, tank wall) and the imaging: highlight, shadow,
//!   range-dependent gain, blur, speckle.
//! - [`xml`]: the annotation writer.

pub mod fan;
pub mod objects;
pub mod render;
pub mod xml;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use image::{GrayImage, ImageEncoder};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::{Error, Result};
use objects::{ObjectClass, Shape};
use render::{Label, Scene, SceneSettings};

/// Classes on the training side of split D on synthetic data (the real data's own split D
/// train classes: the synthetic classes carry the real names).
pub const SYNTH_TRAIN_CLASSES: &[&str] = crate::pairs::split::WATERTANK_D_TRAIN;
/// Classes held out as unseen on the test side of split D on synthetic data.
pub const SYNTH_TEST_CLASSES: &[&str] = crate::pairs::split::WATERTANK_D_TEST;

/// Prefix of every file the generator writes; `--overwrite` removes only files that have it.
pub const FRAME_PREFIX: &str = "synth-";
/// Sub-folder of the frames, as in the water-tank layout.
pub const IMAGES_DIR: &str = "Images";
/// Sub-folder of the annotations, as in the water-tank layout.
pub const ANNOTATIONS_DIR: &str = "BoxAnnotations";

/// Most objects one frame can hold: more would not fit apart in the fan.
const MAX_OBJECTS_PER_FRAME: usize = 8;
/// Most frames one call writes: a guard against a typo filling the disk.
const MAX_FRAMES: usize = 1_000_000;

/// What to generate. Build it with [`SynthConfig::default`] and change fields; [`generate`]
/// validates it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SynthConfig {
    /// Number of frames.
    pub frames: usize,
    /// Seed of every random choice: the same seed gives byte-identical files.
    pub seed: u64,
    /// Fewest labelled objects a frame tries to hold.
    pub min_objects: usize,
    /// Most labelled objects a frame holds.
    pub max_objects: usize,
    /// Distinct instances of each class (each seen in many poses and ranges).
    pub instances_per_class: usize,
    /// Chance that a frame shows the tank wall (labelled `Wall`).
    pub wall_probability: f64,
    /// Most unlabelled rocks and lumps of clutter in a frame.
    pub max_clutter: usize,
    /// Replace the synthetic frames already in the output folder instead of refusing.
    pub overwrite: bool,
}

impl Default for SynthConfig {
    /// 300 frames of 2 to 4 objects: about 900 objects, 90 a class, enough for the pairs of
    /// Algorithm 1 and split D, and written in a few seconds.
    fn default() -> Self {
        SynthConfig {
            frames: 300,
            seed: 1,
            min_objects: 2,
            max_objects: 4,
            instances_per_class: 6,
            wall_probability: 0.5,
            max_clutter: 20,
            overwrite: false,
        }
    }
}

impl SynthConfig {
    /// Checks every field, naming the one at fault.
    pub fn validate(&self) -> Result<()> {
        if self.frames == 0 || self.frames > MAX_FRAMES {
            return Err(Error::Config(format!(
                "frames must be 1 to {MAX_FRAMES}, got {}",
                self.frames
            )));
        }
        if self.max_objects == 0 || self.max_objects > MAX_OBJECTS_PER_FRAME {
            return Err(Error::Config(format!(
                "max_objects must be 1 to {MAX_OBJECTS_PER_FRAME}, got {}",
                self.max_objects
            )));
        }
        if self.min_objects > self.max_objects {
            return Err(Error::Config(format!(
                "min_objects ({}) exceeds max_objects ({})",
                self.min_objects, self.max_objects
            )));
        }
        if self.instances_per_class == 0 {
            return Err(Error::Config(
                "instances_per_class must be at least 1, got 0".to_string(),
            ));
        }
        if !(0.0..=1.0).contains(&self.wall_probability) {
            return Err(Error::Config(format!(
                "wall_probability must be in [0, 1], got {}",
                self.wall_probability
            )));
        }
        Ok(())
    }

    fn scene_settings(&self) -> SceneSettings {
        SceneSettings {
            min_objects: self.min_objects,
            max_objects: self.max_objects,
            wall_probability: self.wall_probability,
            max_clutter: self.max_clutter,
        }
    }
}

/// What [`generate`] wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SynthSummary {
    pub frames: usize,
    /// Labelled objects per class name (Wall boxes not included).
    pub objects: BTreeMap<String, usize>,
    /// Frames that show the tank wall.
    pub walls: usize,
    pub images_dir: PathBuf,
    pub annotations_dir: PathBuf,
}

/// Whether the data set in `data` is one [`generate`] wrote: it has frames, and every
/// frame's name starts with [`FRAME_PREFIX`]. A report on such data shows the paper's
/// real-data figures as references, not as figures to compare with.
pub fn is_synthetic(data: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(data.join(IMAGES_DIR)) else {
        return false;
    };
    let mut any = false;
    for entry in entries {
        let Ok(entry) = entry else { return false };
        if !entry
            .file_name()
            .to_string_lossy()
            .starts_with(FRAME_PREFIX)
        {
            return false;
        }
        any = true;
    }
    any
}

/// The file stem of frame `index`: zero-padded so that names sort in frame order.
pub fn frame_name(index: usize) -> String {
    format!("{FRAME_PREFIX}{index:05}")
}

/// The object instances of a data set: `instances_per_class` of every class, class by class.
pub fn instances(config: &SynthConfig) -> Vec<Shape> {
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    ObjectClass::ALL
        .iter()
        .flat_map(|&class| (0..config.instances_per_class).map(move |_| class))
        .map(|class| Shape::random(class, &mut rng))
        .collect()
}

/// Renders frame `index` of the data set `config` describes, in memory. Every frame draws
/// from its own random stream, so a frame does not depend on how many came before it.
pub fn render_frame(
    config: &SynthConfig,
    instances: &[Shape],
    index: usize,
) -> (GrayImage, Vec<Label>) {
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    // Stream 0 made the instances.
    rng.set_stream(index as u64 + 1);
    let scene = Scene::random(instances, config.scene_settings(), &mut rng);
    let image = scene.render(&mut rng);
    (image, scene.labels().to_vec())
}

/// Checks that `dir` (if it exists) holds only frames of an earlier run, and those only when
/// `overwrite` allows replacing them; refuses a folder that holds anything else.
fn check_existing(dir: &Path, extension: &str, overwrite: bool) -> Result<()> {
    if !dir.exists() {
        return Ok(());
    }
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    for entry in entries {
        let path = entry.map_err(|e| Error::io(dir, e))?.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        let ours = name.starts_with(FRAME_PREFIX) && name.ends_with(extension);
        if !ours {
            return Err(Error::Dataset(format!(
                "{}: holds {}, which is not a synthetic frame; write to an empty folder",
                dir.display(),
                path.display()
            )));
        }
        if !overwrite {
            return Err(Error::Dataset(format!(
                "{}: already holds synthetic frames ({name}); pass overwrite (--overwrite) to replace them",
                dir.display()
            )));
        }
    }
    Ok(())
}

/// Encodes an 8-bit grey image as PNG.
fn encode_png(image: &GrayImage, path: &Path) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(
            image.as_raw(),
            image.width(),
            image.height(),
            image::ExtendedColorType::L8,
        )
        .map_err(|source| Error::Image {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(bytes)
}

/// Writes the synthetic data set `config` describes under `out_dir` in the water-tank layout,
/// with a progress bar, and says what it wrote.
pub fn generate(
    config: &SynthConfig,
    out_dir: &Path,
    reporter: &dyn crate::progress::Reporter,
) -> Result<SynthSummary> {
    config.validate()?;
    // The whole set is staged beside `out_dir` and swapped in at the end (io::OutputSet), so
    // that a kill, a full disk or a second writer never leaves a frame whose PNG and XML come
    // from different runs, and an older set is replaced whole.
    let staged = crate::io::OutputSet::begin(out_dir, |name, is_dir| {
        is_dir && (name == IMAGES_DIR || name == ANNOTATIONS_DIR)
    })?;
    check_existing(&out_dir.join(IMAGES_DIR), ".png", config.overwrite)?;
    check_existing(&out_dir.join(ANNOTATIONS_DIR), ".xml", config.overwrite)?;
    let images_dir = staged.path().join(IMAGES_DIR);
    let annotations_dir = staged.path().join(ANNOTATIONS_DIR);
    for dir in [&images_dir, &annotations_dir] {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let shapes = instances(config);
    let mut objects: BTreeMap<String, usize> = ObjectClass::ALL
        .iter()
        .map(|c| (c.name().to_string(), 0))
        .collect();
    let mut walls = 0;
    let bar = reporter.progress("synth", config.frames as u64);
    // Frames are independent (each has its own random stream), so they are rendered in
    // parallel, each thread taking every `threads`-th frame; the files do not depend on it.
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(config.frames);
    let results: Vec<Result<Vec<Label>>> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|t| {
                let (shapes, bar) = (&shapes, &bar);
                let (images_dir, annotations_dir) = (&images_dir, &annotations_dir);
                scope.spawn(move || -> Result<Vec<Label>> {
                    let mut all = Vec::new();
                    for index in (t..config.frames).step_by(threads) {
                        let (image, labels) = render_frame(config, shapes, index);
                        let name = frame_name(index);
                        let png_name = format!("{name}.png");
                        let png_path = images_dir.join(&png_name);
                        crate::io::write_bytes_atomic(&png_path, &encode_png(&image, &png_path)?)?;
                        let xml_path = annotations_dir.join(format!("{name}.xml"));
                        let text = xml::annotation(&png_name, &labels);
                        crate::io::write_bytes_atomic(&xml_path, text.as_bytes())?;
                        all.extend(labels);
                        bar.inc(1);
                    }
                    Ok(all)
                })
            })
            .collect();
        workers
            .into_iter()
            .map(|w| {
                w.join().unwrap_or_else(|_| {
                    Err(Error::Dataset(
                        "a synthetic-frame worker thread panicked".to_string(),
                    ))
                })
            })
            .collect()
    });
    for labels in results {
        for label in labels? {
            if label.name == render::WALL_CLASS {
                walls += 1;
            } else {
                *objects.entry(label.name.to_string()).or_default() += 1;
            }
        }
    }
    drop(bar);
    staged.commit()?;
    Ok(SynthSummary {
        frames: config.frames,
        objects,
        walls,
        images_dir: out_dir.join(IMAGES_DIR),
        annotations_dir: out_dir.join(ANNOTATIONS_DIR),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::progress::Silent;

    fn temp_dir(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("sm-synth-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn small(seed: u64) -> SynthConfig {
        SynthConfig {
            frames: 6,
            seed,
            ..SynthConfig::default()
        }
    }

    fn read_all(dir: &Path) -> Vec<(String, Vec<u8>)> {
        let mut files = Vec::new();
        for sub in [IMAGES_DIR, ANNOTATIONS_DIR] {
            let mut names: Vec<_> = std::fs::read_dir(dir.join(sub))
                .unwrap()
                .map(|e| e.unwrap().path())
                .collect();
            names.sort();
            for p in names {
                files.push((p.display().to_string(), std::fs::read(&p).unwrap()));
            }
        }
        files
    }

    #[test]
    fn same_seed_same_bytes_other_seed_other_bytes() {
        let (a, b, c) = (temp_dir("a"), temp_dir("b"), temp_dir("c"));
        let sa = generate(&small(9), &a, &Silent).unwrap();
        generate(&small(9), &b, &Silent).unwrap();
        generate(&small(10), &c, &Silent).unwrap();
        let (fa, fb, fc) = (read_all(&a), read_all(&b), read_all(&c));
        assert_eq!(fa.len(), 12);
        assert_eq!(sa.frames, 6);
        for ((_, x), (_, y)) in fa.iter().zip(&fb) {
            assert_eq!(x, y);
        }
        assert!(fa.iter().zip(&fc).any(|((_, x), (_, y))| x != y));
        for d in [a, b, c] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }

    #[test]
    fn refuses_an_occupied_folder_unless_told_to_overwrite() {
        let dir = temp_dir("over");
        generate(&small(1), &dir, &Silent).unwrap();
        let again = generate(&small(1), &dir, &Silent).unwrap_err().to_string();
        assert!(again.contains("overwrite"), "{again}");
        let over = SynthConfig {
            frames: 2,
            overwrite: true,
            ..small(1)
        };
        generate(&over, &dir, &Silent).unwrap();
        // The 6 old frames are gone, not mixed with the 2 new ones.
        assert_eq!(std::fs::read_dir(dir.join(IMAGES_DIR)).unwrap().count(), 2);
        std::fs::write(dir.join(IMAGES_DIR).join("real.png"), b"x").unwrap();
        let foreign = generate(&over, &dir, &Silent).unwrap_err().to_string();
        assert!(foreign.contains("real.png"), "{foreign}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_set_is_written_whole_under_a_lock() {
        let dir = temp_dir("whole");
        generate(&small(1), &dir, &Silent).unwrap();
        let before = read_all(&dir);
        // A second writer (here: a held lock) is refused, naming the lock file, and the set
        // already there is left as it was.
        let lock = crate::io::OutputLock::acquire(&dir).unwrap();
        let over = SynthConfig {
            overwrite: true,
            ..small(2)
        };
        let err = generate(&over, &dir, &Silent).unwrap_err().to_string();
        assert!(
            err.contains(".lock") && err.contains("another sonarmatch"),
            "{err}"
        );
        drop(lock);
        assert_eq!(read_all(&dir), before);
        // A top-level entry that is not part of the set is refused rather than deleted.
        std::fs::write(dir.join("notes.txt"), b"mine").unwrap();
        let err = generate(&over, &dir, &Silent).unwrap_err().to_string();
        assert!(err.contains("notes.txt"), "{err}");
        std::fs::remove_file(dir.join("notes.txt")).unwrap();
        generate(&over, &dir, &Silent).unwrap();
        assert_ne!(read_all(&dir), before);
        // Nothing staged is left beside the set.
        let parent = dir.parent().unwrap();
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        let leftovers: Vec<_> = std::fs::read_dir(parent)
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(&format!(".{name}")))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn rejects_bad_configs_by_name() {
        let cases = [
            (
                SynthConfig {
                    frames: 0,
                    ..SynthConfig::default()
                },
                "frames",
            ),
            (
                SynthConfig {
                    max_objects: 9,
                    ..SynthConfig::default()
                },
                "max_objects",
            ),
            (
                SynthConfig {
                    min_objects: 5,
                    ..SynthConfig::default()
                },
                "min_objects",
            ),
            (
                SynthConfig {
                    instances_per_class: 0,
                    ..SynthConfig::default()
                },
                "instances_per_class",
            ),
            (
                SynthConfig {
                    wall_probability: 1.5,
                    ..SynthConfig::default()
                },
                "wall_probability",
            ),
        ];
        for (config, field) in cases {
            let err = config.validate().unwrap_err().to_string();
            assert!(err.contains(field), "{err}");
        }
        assert!(SynthConfig::default().validate().is_ok());
    }

    #[test]
    fn class_lists_name_every_class_once() {
        assert!(ObjectClass::ALL.len() >= 8);
        let mut listed: Vec<&str> = SYNTH_TRAIN_CLASSES
            .iter()
            .chain(SYNTH_TEST_CLASSES)
            .copied()
            .collect();
        listed.sort();
        let mut all: Vec<&str> = ObjectClass::ALL.iter().map(|c| c.name()).collect();
        all.sort();
        assert_eq!(listed, all);
    }

    #[test]
    fn the_default_data_set_holds_every_class_many_times() {
        // 60 frames of 2 to 4 objects: about 180 objects, 18 a class; each class needs at
        // least 2 objects for Algorithm 1's positives, and here gets far more.
        let config = SynthConfig {
            frames: 60,
            ..SynthConfig::default()
        };
        let shapes = instances(&config);
        assert_eq!(shapes.len(), 10 * config.instances_per_class);
        let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
        let mut total = 0;
        for i in 0..config.frames {
            let (_, labels) = render_frame(&config, &shapes, i);
            for l in labels.iter().filter(|l| l.name != render::WALL_CLASS) {
                *counts.entry(l.name).or_default() += 1;
                total += 1;
            }
        }
        assert_eq!(counts.len(), 10, "{counts:?}");
        assert!(counts.values().all(|&n| n >= 5), "{counts:?}");
        assert!(total >= 2 * config.frames, "{total} objects");
    }
}
