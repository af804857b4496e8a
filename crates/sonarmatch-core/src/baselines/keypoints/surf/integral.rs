//! Summed-area table: the sum of any axis-aligned box in four look-ups, which is what
//! makes SURF's box filters cost the same at every scale.

/// Integral image of a grey image: `sums[(y * (w + 1)) + x]` is the sum of all pixels
/// left of column `x` and above row `y` (a zero row and column lead).
#[derive(Debug, Clone)]
pub struct IntegralImage {
    width: usize,
    height: usize,
    sums: Vec<f64>,
}

impl IntegralImage {
    /// The integral image of `width * height` row-major grey values.
    /// Missing pixels (a short slice) count as 0.
    pub fn new(pixels: &[u8], width: usize, height: usize) -> IntegralImage {
        let stride = width + 1;
        let mut sums = vec![0.0; stride * (height + 1)];
        for y in 0..height {
            let mut row = 0.0;
            for x in 0..width {
                row += f64::from(pixels.get(y * width + x).copied().unwrap_or(0));
                sums[(y + 1) * stride + x + 1] = sums[y * stride + x + 1] + row;
            }
        }
        IntegralImage {
            width,
            height,
            sums,
        }
    }

    /// Image width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Sum over columns `x0..x1` and rows `y0..y1` (ends exclusive), clipped to the
    /// image: the parts of a box outside the image count as 0, as in OpenCV's SURF.
    pub fn box_sum(&self, x0: i64, y0: i64, x1: i64, y1: i64) -> f64 {
        let clip_x = |v: i64| v.clamp(0, self.width as i64) as usize;
        let clip_y = |v: i64| v.clamp(0, self.height as i64) as usize;
        let (x0, x1, y0, y1) = (clip_x(x0), clip_x(x1), clip_y(y0), clip_y(y1));
        if x1 <= x0 || y1 <= y0 {
            return 0.0;
        }
        let stride = self.width + 1;
        let at = |x: usize, y: usize| self.sums[y * stride + x];
        at(x1, y1) - at(x0, y1) - at(x1, y0) + at(x0, y0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // 1 2 3
    // 4 5 6
    // 7 8 9
    fn three_by_three() -> IntegralImage {
        IntegralImage::new(&[1, 2, 3, 4, 5, 6, 7, 8, 9], 3, 3)
    }

    #[test]
    fn box_sums_by_hand() {
        let ii = three_by_three();
        assert_eq!(ii.box_sum(0, 0, 3, 3), 45.0); // 1+..+9
        assert_eq!(ii.box_sum(1, 1, 3, 3), 28.0); // 5+6+8+9
        assert_eq!(ii.box_sum(0, 1, 1, 3), 11.0); // 4+7
        assert_eq!(ii.box_sum(2, 0, 3, 1), 3.0);
    }

    #[test]
    fn boxes_are_clipped_to_the_image() {
        let ii = three_by_three();
        assert_eq!(ii.box_sum(-5, -5, 10, 10), 45.0);
        assert_eq!(ii.box_sum(-2, 2, 1, 9), 7.0); // only the bottom-left pixel
        assert_eq!(ii.box_sum(3, 0, 6, 3), 0.0); // wholly right of the image
        assert_eq!(ii.box_sum(2, 2, 1, 3), 0.0); // empty box
    }
}
