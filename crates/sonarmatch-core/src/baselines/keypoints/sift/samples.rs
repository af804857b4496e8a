//! The gradient samples of a window around a keypoint, which the orientation histogram
//! and the descriptor both take: central differences gathered one run of pixels at a
//! time, then the exponentials of their weights, their magnitudes and their angles in
//! one pass each over all samples (loops that vectorise).

use super::fastmath::{exp_in_place, magnitude_and_angle};

/// One value of each per sample; the caller writes the weights' exponents.
#[derive(Default)]
pub(super) struct Samples {
    pub dx: Vec<f32>,
    pub dy: Vec<f32>,
    /// The Gaussian weight's exponent, then (after [`Samples::finish`]) the weight.
    pub weight: Vec<f32>,
    pub mag: Vec<f32>,
    /// Degrees, counter-clockwise from +x, in [0, 360].
    pub ang: Vec<f32>,
}

impl Samples {
    /// Room for `n` samples. Every one is written before it is read, so what a previous
    /// keypoint left in the buffers is never seen.
    pub fn resize(&mut self, n: usize) {
        for v in [
            &mut self.dx,
            &mut self.dy,
            &mut self.weight,
            &mut self.mag,
            &mut self.ang,
        ] {
            v.resize(n, 0.0);
        }
    }

    /// The gradients `(x + 1) - (x - 1)` and `(y - 1) - (y + 1)` (OpenCV's signs: y up)
    /// of the `len` pixels of row `row` of `img` (`w` wide) from column `col` on, into
    /// samples `start..start + len`. The run must keep one pixel from every edge.
    pub fn gradients(
        &mut self,
        img: &[f32],
        w: usize,
        row: usize,
        col: usize,
        start: usize,
        len: usize,
    ) {
        let at = |r: usize| &img[r * w + col - 1..r * w + col + len + 1];
        let (here, up, down) = (at(row), at(row - 1), at(row + 1));
        let dx = &mut self.dx[start..start + len];
        let dy = &mut self.dy[start..start + len];
        for t in 0..len {
            dx[t] = here[t + 2] - here[t];
            dy[t] = up[t + 1] - down[t + 1];
        }
    }

    /// Turns the exponents into weights and computes the magnitudes and angles.
    pub fn finish(&mut self) {
        exp_in_place(&mut self.weight);
        magnitude_and_angle(&self.dx, &self.dy, &mut self.mag, &mut self.ang);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradients_point_right_and_up() {
        // 4 x 3 image, grey value 10 x + 100 (2 - y): rising right and up.
        let img: Vec<f32> = (0..12)
            .map(|i| 10.0 * (i % 4) as f32 + 100.0 * (2 - i / 4) as f32)
            .collect();
        let mut s = Samples::default();
        s.resize(2);
        s.gradients(&img, 4, 1, 1, 0, 2);
        assert_eq!(s.dx, [20.0, 20.0]);
        assert_eq!(s.dy, [200.0, 200.0]);
        s.weight.fill(0.0);
        s.finish();
        assert_eq!(s.weight, [1.0, 1.0]);
        assert!((s.mag[0] - 201.0).abs() < 0.1);
        assert!((s.ang[0] - 84.29).abs() < 0.01);
    }
}
