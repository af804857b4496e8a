//! Orientation: the angle of a keypoint's intensity centroid over a disk of radius 15
//! (Rosin's moments, as ORB takes them), in integers, so that any order of the sums gives
//! kornia's values exactly.

/// The intensity centroid is taken over a disk of this radius.
const CENTROID_RADIUS: i32 = 15;
/// The disk's half-width at each row offset 0..=15 (ORB's `umax`, made symmetric about
/// the diagonals).
const DISK_HALF_WIDTH: [i32; 16] = [15, 15, 15, 15, 14, 14, 14, 13, 13, 12, 11, 10, 9, 8, 6, 3];

/// Each row's running sums of `I` and of `x * I` (integer, exact), from which any run of
/// a row gives its sum and its first moment in two subtractions: the intensity centroid
/// then costs 31 rows, not 700 pixels.
pub(super) struct RowSums {
    width: usize,
    /// `(width + 1)` entries a row: the sums over the row's first `x` pixels.
    sums: Vec<i32>,
    moments: Vec<i32>,
}

impl RowSums {
    /// The sums of a row-major image `width` wide (at least 1).
    pub(super) fn new(pixels: &[u8], width: usize) -> RowSums {
        let rows = pixels.len().checked_div(width).unwrap_or(0);
        let mut sums = vec![0i32; rows * (width + 1)];
        let mut moments = vec![0i32; rows * (width + 1)];
        let runs = sums
            .chunks_exact_mut(width + 1)
            .zip(moments.chunks_exact_mut(width + 1));
        for (row, (sums, moments)) in pixels.chunks_exact(width).zip(runs) {
            let (mut sum, mut moment) = (0i32, 0i32);
            let outputs = sums[1..].iter_mut().zip(&mut moments[1..]);
            // Wrapping: past 4,105 columns the moment leaves i32, but a run's is the
            // difference of two of them, exact modulo 2^32 and small (a disk's moment).
            for (x, (&p, (s, m))) in row.iter().zip(outputs).enumerate() {
                sum = sum.wrapping_add(i32::from(p));
                moment = moment.wrapping_add((x as i32).wrapping_mul(i32::from(p)));
                *s = sum;
                *m = moment;
            }
        }
        RowSums {
            width,
            sums,
            moments,
        }
    }

    /// `(sum I, sum (x - col) I)` over columns `col - half ..= col + half` of `row`.
    fn span(&self, row: usize, col: usize, half: usize) -> (i32, i32) {
        let base = row * (self.width + 1);
        let (from, to) = (base + col - half, base + col + half + 1);
        let sum = self.sums[to].wrapping_sub(self.sums[from]);
        let moment = self.moments[to].wrapping_sub(self.moments[from]);
        (sum, moment.wrapping_sub((col as i32).wrapping_mul(sum)))
    }
}

/// The angle of the intensity centroid of the disk around `(row, col)`: `atan2(m01,
/// m10)` with `m10 = sum u * I` and `m01 = sum v * I` over the disk, `u` along the row
/// and `v` down the columns (integer moments, so the order of the sums cannot change
/// them). The caller keeps the disk inside the image.
pub(super) fn centroid_angle(sums: &RowSums, row: usize, col: usize) -> f32 {
    let (_, mut m10) = sums.span(row, col, CENTROID_RADIUS as usize);
    let mut m01 = 0i32;
    for (v, &half) in DISK_HALF_WIDTH.iter().enumerate().skip(1) {
        let half = half as usize;
        let (below, below_moment) = sums.span(row + v, col, half);
        let (above, above_moment) = sums.span(row - v, col, half);
        m10 += below_moment + above_moment;
        m01 += v as i32 * (below - above);
    }
    (m01 as f32).atan2(m10 as f32)
}
