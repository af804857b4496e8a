//! The sonar's field of view: a fan, outside of which every pixel is exactly 0.
//!
//! Inside the fan some pixels are 0 too (dark water, dropouts), so `pixel > 0` alone
//! would punch holes into it. The fan is convex in both directions (a ring sector of
//! small opening angle, seen through a rotation), so a pixel is taken to be inside
//! when it lies between the first and last non-zero pixel of its row *and* of its
//! column. That fills every interior hole and leaves the outside, which is exactly 0,
//! untouched.

use image::GrayImage;

/// Which pixels of a frame lie inside the sonar fan.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FanMask {
    width: u32,
    height: u32,
    inside: Vec<bool>,
}

/// The inclusive span of non-zero indices in `values`, or `None` when all are zero.
fn nonzero_span(values: impl Iterator<Item = u8>) -> Option<(u32, u32)> {
    let mut span: Option<(u32, u32)> = None;
    for (i, v) in values.enumerate() {
        if v != 0 {
            let i = i as u32;
            span = Some(match span {
                None => (i, i),
                Some((first, _)) => (first, i),
            });
        }
    }
    span
}

impl FanMask {
    /// Finds the fan of a frame.
    pub fn from_frame(frame: &GrayImage) -> FanMask {
        let (width, height) = frame.dimensions();
        let rows: Vec<Option<(u32, u32)>> = (0..height)
            .map(|y| nonzero_span((0..width).map(|x| frame.get_pixel(x, y).0[0])))
            .collect();
        let cols: Vec<Option<(u32, u32)>> = (0..width)
            .map(|x| nonzero_span((0..height).map(|y| frame.get_pixel(x, y).0[0])))
            .collect();
        let within = |span: Option<(u32, u32)>, i: u32| span.is_some_and(|(a, b)| a <= i && i <= b);
        let mut inside = Vec::with_capacity((width * height) as usize);
        for (y, &row) in rows.iter().enumerate() {
            for (x, &col) in cols.iter().enumerate() {
                inside.push(within(row, x as u32) && within(col, y as u32));
            }
        }
        FanMask {
            width,
            height,
            inside,
        }
    }

    /// True when pixel (`x`, `y`) (rounded down) is inside the frame and the fan.
    pub fn contains(&self, x: f32, y: f32) -> bool {
        if !(x >= 0.0 && y >= 0.0) {
            return false;
        }
        let (xi, yi) = (x.floor() as u32, y.floor() as u32);
        xi < self.width && yi < self.height && self.inside[(yi * self.width + xi) as usize]
    }

    /// Share of the frame inside the fan.
    pub fn coverage(&self) -> f64 {
        self.inside.iter().filter(|&&v| v).count() as f64 / self.inside.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fills_interior_zeros_and_keeps_the_outside() {
        // A 7x5 frame: non-zero block at columns 1..=5, rows 1..=3, with a zero hole at (3, 2).
        let mut frame = GrayImage::new(7, 5);
        for y in 1..=3 {
            for x in 1..=5 {
                frame.put_pixel(x, y, image::Luma([50]));
            }
        }
        frame.put_pixel(3, 2, image::Luma([0]));
        let fan = FanMask::from_frame(&frame);
        assert!(fan.contains(3.0, 2.0), "interior hole is inside");
        assert!(fan.contains(1.0, 1.0) && fan.contains(5.9, 3.9));
        assert!(!fan.contains(0.0, 2.0) && !fan.contains(6.0, 2.0) && !fan.contains(3.0, 0.0));
        assert!(!fan.contains(-0.5, 2.0) && !fan.contains(3.0, 5.0));
        // 15 of 35 pixels.
        assert!((fan.coverage() - 15.0 / 35.0).abs() < 1e-12);
    }

    #[test]
    fn a_triangle_keeps_its_slanted_edge() {
        // Row y holds non-zero pixels at x <= y: the upper-right triangle stays outside.
        let frame = GrayImage::from_fn(6, 6, |x, y| image::Luma([if x <= y { 9 } else { 0 }]));
        let fan = FanMask::from_frame(&frame);
        assert!(fan.contains(2.0, 4.0));
        assert!(!fan.contains(4.0, 2.0));
    }
}
