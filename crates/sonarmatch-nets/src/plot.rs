//! `loss.png`: training loss (blue) and validation loss (orange) per epoch, on a shared
//! vertical axis from 0 to the largest loss, one grid line an epoch. Drawn by hand
//! with `image` so the crate needs no plotting library or font.

use std::path::Path;

use image::{Rgb, RgbImage};
use sonarmatch_core::io::write_bytes_atomic;

use crate::run_dir::EpochRecord;
use crate::{Error, Result};

const WIDTH: u32 = 640;
const HEIGHT: u32 = 400;
/// Blank border around the plot area, in pixels.
const MARGIN: u32 = 30;
/// Side of the square drawn at each epoch's value.
const MARK: i64 = 3;
const BACKGROUND: Rgb<u8> = Rgb([255, 255, 255]);
const GRID: Rgb<u8> = Rgb([220, 220, 220]);
const AXIS: Rgb<u8> = Rgb([0, 0, 0]);
/// Matplotlib's first two colours, so the figure reads like the PyTorch reference's.
pub const TRAIN_COLOUR: Rgb<u8> = Rgb([31, 119, 180]);
pub const VAL_COLOUR: Rgb<u8> = Rgb([255, 127, 14]);

/// Picks one loss out of an epoch's record.
type Series = fn(&EpochRecord) -> f64;

/// Draws the loss curves of `history`.
pub fn draw(history: &[EpochRecord]) -> RgbImage {
    let mut img = RgbImage::from_pixel(WIDTH, HEIGHT, BACKGROUND);
    let (x0, y0) = (MARGIN as f64, (HEIGHT - MARGIN) as f64);
    let (w, h) = ((WIDTH - 2 * MARGIN) as f64, (HEIGHT - 2 * MARGIN) as f64);
    let max_loss = history
        .iter()
        .flat_map(|r| [r.train_loss, r.val_loss])
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max)
        .max(f64::MIN_POSITIVE);
    let epochs = history.len().max(2);
    let to_px = |i: usize, loss: f64| {
        let x = x0 + w * i as f64 / (epochs - 1) as f64;
        let y = y0 - h * (loss / max_loss).clamp(0.0, 1.0);
        (x, y)
    };
    for i in 0..epochs {
        let (x, _) = to_px(i, 0.0);
        line(&mut img, (x, y0), (x, y0 - h), GRID);
    }
    line(&mut img, (x0, y0), (x0 + w, y0), AXIS);
    line(&mut img, (x0, y0), (x0, y0 - h), AXIS);
    let series: [(Series, Rgb<u8>); 2] = [
        (|r| r.train_loss, TRAIN_COLOUR),
        (|r| r.val_loss, VAL_COLOUR),
    ];
    for (value, colour) in series {
        let points: Vec<(f64, f64)> = history
            .iter()
            .enumerate()
            .map(|(i, r)| to_px(i, value(r)))
            .collect();
        for pair in points.windows(2) {
            line(&mut img, pair[0], pair[1], colour);
        }
        for &(x, y) in &points {
            for dy in -MARK..=MARK {
                for dx in -MARK..=MARK {
                    put(&mut img, x as i64 + dx, y as i64 + dy, colour);
                }
            }
        }
    }
    img
}

/// Draws the curves and writes them to `path` as PNG, atomically.
pub fn write(history: &[EpochRecord], path: &Path) -> Result<()> {
    let img = draw(history);
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| Error::Plot {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    write_bytes_atomic(path, &png)?;
    Ok(())
}

fn put(img: &mut RgbImage, x: i64, y: i64, colour: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, colour);
    }
}

/// A straight line, sampled densely enough to leave no gaps.
fn line(img: &mut RgbImage, from: (f64, f64), to: (f64, f64), colour: Rgb<u8>) {
    let steps = (to.0 - from.0)
        .abs()
        .max((to.1 - from.1).abs())
        .ceil()
        .max(1.0) as usize;
    for s in 0..=steps {
        let t = s as f64 / steps as f64;
        let x = from.0 + (to.0 - from.0) * t;
        let y = from.1 + (to.1 - from.1) * t;
        put(img, x.round() as i64, y.round() as i64, colour);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(epoch: usize, train_loss: f64, val_loss: f64) -> EpochRecord {
        EpochRecord {
            epoch,
            train_loss,
            train_accuracy: 0.0,
            val_loss,
            val_accuracy: 0.0,
            val_auc: 0.5,
            train_items: 0,
            train_pairs_per_s: 0.0,
            seconds: 0.0,
        }
    }

    #[test]
    fn curves_land_where_expected() {
        // Two epochs, max loss 1.0: epoch 1's train loss 1.0 sits at the top-left corner of
        // the plot area (x 30, y 30); epoch 2's val loss 0.5 half-way up the right edge
        // (x 610, y 370 - 170 = 200).
        let img = draw(&[record(1, 1.0, 0.8), record(2, 0.6, 0.5)]);
        assert_eq!(*img.get_pixel(MARGIN, MARGIN), TRAIN_COLOUR);
        assert_eq!(*img.get_pixel(WIDTH - MARGIN, 200), VAL_COLOUR);
        assert_eq!(*img.get_pixel(5, 5), BACKGROUND);
        // One epoch, or none, still draws.
        draw(&[record(1, 0.7, 0.7)]);
        draw(&[]);
    }
}
