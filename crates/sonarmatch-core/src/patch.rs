//! 96x96 grey patches, and how they are cut out of a frame (PROTOCOL.md, "Objects and patches").

use image::GrayImage;
use serde::{Deserialize, Serialize};

use crate::geometry::BBox;
use crate::{Error, Result};

/// Side of every patch, in pixels (the paper's 96x96).
pub const PATCH_SIZE: usize = 96;
/// Pixels in one patch.
pub const PATCH_PIXELS: usize = PATCH_SIZE * PATCH_SIZE;

/// One 96x96 grey patch, row-major, 8 bits a pixel. Kept as `u8` until a batch is built,
/// so a pair set of 50,000 pairs stays small in memory.
#[derive(Clone, PartialEq, Eq, Hash)]
pub struct Patch {
    pixels: Box<[u8]>,
}

impl std::fmt::Debug for Patch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mean = self.pixels.iter().map(|&p| p as u64).sum::<u64>() / PATCH_PIXELS as u64;
        write!(f, "Patch(96x96, mean {mean})")
    }
}

impl Patch {
    /// A patch from exactly [`PATCH_PIXELS`] row-major values.
    pub fn from_pixels(pixels: Vec<u8>) -> Result<Patch> {
        if pixels.len() != PATCH_PIXELS {
            return Err(Error::Config(format!(
                "a patch has {PATCH_PIXELS} pixels, got {}",
                pixels.len()
            )));
        }
        Ok(Patch {
            pixels: pixels.into_boxed_slice(),
        })
    }

    /// An all-black patch.
    pub fn zeros() -> Patch {
        Patch {
            pixels: vec![0; PATCH_PIXELS].into_boxed_slice(),
        }
    }

    /// Row-major pixels.
    pub fn pixels(&self) -> &[u8] {
        &self.pixels
    }

    /// The pixel at column `x`, row `y`.
    pub fn get(&self, x: usize, y: usize) -> u8 {
        self.pixels[y * PATCH_SIZE + x]
    }

    /// The patch mirrored left to right (column `x` becomes column `95 - x`): in a sonar
    /// patch, the scene seen from the mirrored bearing at the same range.
    pub fn mirrored(&self) -> Patch {
        let mut pixels = self.pixels.to_vec();
        for row in pixels.chunks_exact_mut(PATCH_SIZE) {
            row.reverse();
        }
        Patch {
            pixels: pixels.into_boxed_slice(),
        }
    }

    /// Grey values scaled to [0, 1], the networks' input scaling.
    pub fn to_f32(&self) -> Vec<f32> {
        self.pixels.iter().map(|&p| p as f32 / 255.0).collect()
    }

    /// The patch as an image, for contact sheets and the CLI.
    pub fn to_image(&self) -> GrayImage {
        GrayImage::from_raw(PATCH_SIZE as u32, PATCH_SIZE as u32, self.pixels.to_vec())
            .unwrap_or_else(|| GrayImage::new(PATCH_SIZE as u32, PATCH_SIZE as u32))
    }

    /// Any grey image resized (bilinear) to 96x96, for crop folders and pair CSVs whose
    /// images are not patch-sized already.
    pub fn from_image(image: &GrayImage) -> Patch {
        let (w, h) = image.dimensions();
        resample(image, BBox::new(0.0, 0.0, w as f32, h as f32))
    }
}

/// How a box becomes the region that is resized to 96x96.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CropMode {
    /// A square of side max(w, h) centred on the box, so the object keeps its aspect;
    /// zero where it leaves the frame. PROTOCOL.md's default.
    #[default]
    Square,
    /// The box itself, stretched to 96x96 (what the author's other code does).
    Stretch,
}

impl std::fmt::Display for CropMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            CropMode::Square => "square",
            CropMode::Stretch => "stretch",
        })
    }
}

/// The region of the frame that `mode` resizes to 96x96 for `bbox` (it may leave the
/// frame): what a patch of the box actually shows.
pub fn cut_box(bbox: &BBox, mode: CropMode) -> BBox {
    match mode {
        CropMode::Stretch => *bbox,
        CropMode::Square => {
            let side = bbox.w.max(bbox.h);
            let (cx, cy) = bbox.center();
            BBox::new(cx - side / 2.0, cy - side / 2.0, side, side)
        }
    }
}

/// Cuts the patch of `bbox` out of `frame`.
pub fn extract_patch(frame: &GrayImage, bbox: &BBox, mode: CropMode) -> Patch {
    resample(frame, cut_box(bbox, mode))
}

/// The frame's value at integer pixel (x, y), 0 outside the frame (the zero padding).
fn pixel_or_zero(frame: &GrayImage, x: i64, y: i64) -> f32 {
    let (w, h) = frame.dimensions();
    if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
        0.0
    } else {
        frame.get_pixel(x as u32, y as u32).0[0] as f32
    }
}

/// Bilinear resampling of `region` to 96x96 with pixel-centre alignment (the convention of
/// OpenCV's and PIL's bilinear resize): output pixel i samples source position
/// `x + (i + 0.5) * w / 96 - 0.5`.
fn resample(frame: &GrayImage, region: BBox) -> Patch {
    let scale_x = region.w / PATCH_SIZE as f32;
    let scale_y = region.h / PATCH_SIZE as f32;
    let mut pixels = Vec::with_capacity(PATCH_PIXELS);
    for j in 0..PATCH_SIZE {
        let sy = region.y + (j as f32 + 0.5) * scale_y - 0.5;
        let y0 = sy.floor();
        let fy = sy - y0;
        for i in 0..PATCH_SIZE {
            let sx = region.x + (i as f32 + 0.5) * scale_x - 0.5;
            let x0 = sx.floor();
            let fx = sx - x0;
            let (x0, y0i) = (x0 as i64, y0 as i64);
            let top =
                pixel_or_zero(frame, x0, y0i) * (1.0 - fx) + pixel_or_zero(frame, x0 + 1, y0i) * fx;
            let bottom = pixel_or_zero(frame, x0, y0i + 1) * (1.0 - fx)
                + pixel_or_zero(frame, x0 + 1, y0i + 1) * fx;
            let value = top * (1.0 - fy) + bottom * fy;
            pixels.push(value.round().clamp(0.0, 255.0) as u8);
        }
    }
    Patch {
        pixels: pixels.into_boxed_slice(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirroring_reverses_each_row_and_twice_is_the_patch() {
        let pixels: Vec<u8> = (0..PATCH_PIXELS).map(|i| (i % 251) as u8).collect();
        let p = Patch::from_pixels(pixels).unwrap();
        let m = p.mirrored();
        // Row 0: pixel 0 goes to column 95; row 1 starts at index 96, value 96.
        assert_eq!(m.get(95, 0), 0);
        assert_eq!(m.get(0, 0), 95);
        assert_eq!(m.get(95, 1), 96);
        assert_eq!(m.get(0, 1), 191);
        assert_eq!(m.mirrored(), p);
    }

    #[test]
    fn square_region_is_centred_on_the_box() {
        // A 20x10 box at (10, 20): centre (20, 25), side 20, so the square starts at (10, 15).
        let r = cut_box(&BBox::new(10.0, 20.0, 20.0, 10.0), CropMode::Square);
        assert_eq!(r, BBox::new(10.0, 15.0, 20.0, 20.0));
        let s = cut_box(&BBox::new(10.0, 20.0, 20.0, 10.0), CropMode::Stretch);
        assert_eq!((s.w, s.h), (20.0, 10.0));
    }

    #[test]
    fn identity_resample_keeps_pixels() {
        // A 96x96 region resized to 96x96 samples exactly the pixel centres.
        let frame = GrayImage::from_fn(100, 100, |x, y| image::Luma([((x * 3 + y) % 256) as u8]));
        let p = extract_patch(&frame, &BBox::new(2.0, 3.0, 96.0, 96.0), CropMode::Stretch);
        assert_eq!(p.get(0, 0), frame.get_pixel(2, 3).0[0]);
        assert_eq!(p.get(95, 95), frame.get_pixel(97, 98).0[0]);
    }

    #[test]
    fn upscale_by_two_interpolates_half_way() {
        // A 48-wide box doubled: output pixel 1 samples x = 0 + 1.5 * 0.5 - 0.5 = 0.25,
        // so 0.75 * p(0) + 0.25 * p(1). Columns 0 and 1 hold 0 and 100: expect 25.
        let frame = GrayImage::from_fn(48, 48, |x, _| image::Luma([if x == 0 { 0 } else { 100 }]));
        let p = extract_patch(&frame, &BBox::new(0.0, 0.0, 48.0, 48.0), CropMode::Stretch);
        assert_eq!(p.get(1, 10), 25);
        // Output pixel 0 samples x = -0.25: 0.25 of the zero padding and 0.75 of p(0) = 0.
        assert_eq!(p.get(0, 10), 0);
        assert_eq!(p.get(50, 10), 100);
    }

    #[test]
    fn pads_with_zero_outside_the_frame() {
        let frame = GrayImage::from_pixel(50, 50, image::Luma([200]));
        // A box at the left edge, twice as tall as wide: the square reaches past x = 0.
        let p = extract_patch(&frame, &BBox::new(0.0, 0.0, 10.0, 20.0), CropMode::Square);
        assert_eq!(p.get(0, 48), 0);
        assert_eq!(p.get(95, 48), 200);
    }

    #[test]
    fn from_pixels_checks_the_size() {
        assert!(Patch::from_pixels(vec![0; 10]).is_err());
        assert_eq!(
            Patch::from_pixels(vec![7; PATCH_PIXELS]).unwrap().get(5, 5),
            7
        );
        assert_eq!(Patch::zeros().to_f32().iter().sum::<f32>(), 0.0);
    }
}
