//! Descriptor matching with the two nearest neighbours and Lowe's ratio test.
//!
//! A descriptor of patch A is a good match when its nearest neighbour in patch B is
//! clearly nearer than the second nearest: `d1 < ratio * d2` (Lowe 2004). Float
//! descriptors (SIFT, SURF) use the Euclidean distance, binary ones (ORB, AKAZE) the
//! Hamming distance, as OpenCV's `BFMatcher` does for each.

use crate::{Error, Result};

/// The descriptors of one patch, one row per keypoint.
#[derive(Debug, Clone, PartialEq)]
pub enum Descriptors {
    /// Real-valued descriptors of `dim` values each, row-major.
    Float { dim: usize, data: Vec<f32> },
    /// Bit-string descriptors of `bytes` bytes each, row-major.
    Binary { bytes: usize, data: Vec<u8> },
}

impl Descriptors {
    /// No descriptors of the given float width (a patch without keypoints).
    pub fn empty_float(dim: usize) -> Descriptors {
        Descriptors::Float {
            dim,
            data: Vec::new(),
        }
    }

    /// No descriptors of the given binary width.
    pub fn empty_binary(bytes: usize) -> Descriptors {
        Descriptors::Binary {
            bytes,
            data: Vec::new(),
        }
    }

    /// Number of descriptors (= keypoints described).
    pub fn len(&self) -> usize {
        match self {
            Descriptors::Float { dim, data } => data.len().checked_div(*dim).unwrap_or(0),
            Descriptors::Binary { bytes, data } => data.len().checked_div(*bytes).unwrap_or(0),
        }
    }

    /// Whether there is no descriptor at all.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The two smallest distances from a query to a set, when the set has at least two members.
fn two_nearest(distances: impl Iterator<Item = f32>) -> Option<(f32, f32)> {
    let mut best = f32::INFINITY;
    let mut second = f32::INFINITY;
    let mut seen = 0usize;
    for d in distances {
        seen += 1;
        if d < best {
            second = best;
            best = d;
        } else if d < second {
            second = d;
        }
    }
    (seen >= 2).then_some((best, second))
}

/// Euclidean distance of two descriptors.
fn l2(a: &[f32], b: &[f32]) -> f32 {
    crate::distance::squared_l2(a, b).sqrt()
}

/// Bytes compared at once in [`hamming`].
const WORD: usize = std::mem::size_of::<u64>();

fn hamming(a: &[u8], b: &[u8]) -> f32 {
    let (xs, ys) = (a.chunks_exact(WORD), b.chunks_exact(WORD));
    let tail: u32 = xs
        .remainder()
        .iter()
        .zip(ys.remainder())
        .map(|(x, y)| (x ^ y).count_ones())
        .sum();
    let word = |c: &[u8]| {
        let mut w = [0u8; WORD];
        w.copy_from_slice(c);
        u64::from_ne_bytes(w)
    };
    let words: u32 = xs
        .zip(ys)
        .map(|(x, y)| (word(x) ^ word(y)).count_ones())
        .sum();
    (words + tail) as f32
}

/// Number of descriptors of `a` that pass the ratio test against `b`.
///
/// A query needs two neighbours for the test, so fewer than two descriptors in `b`
/// give no good match (OpenCV's `knnMatch(k = 2)` returns one neighbour then, and the
/// usual ratio-test loop skips it). Ties (`d1 == d2`) are ambiguous and do not count.
///
/// # Errors
/// [`Error::Config`] when the two sets are of different kinds or widths, or when
/// `ratio` is not in (0, 1].
pub fn count_good_matches(a: &Descriptors, b: &Descriptors, ratio: f32) -> Result<usize> {
    if !(ratio > 0.0 && ratio <= 1.0) {
        return Err(Error::Config(format!(
            "the ratio test needs a ratio in (0, 1], got {ratio}"
        )));
    }
    let good = |pair: Option<(f32, f32)>| matches!(pair, Some((d1, d2)) if d1 < ratio * d2);
    match (a, b) {
        (Descriptors::Float { dim: da, data: qa }, Descriptors::Float { dim: db, data: qb })
            if da == db && *da > 0 =>
        {
            Ok(qa
                .chunks_exact(*da)
                .filter(|q| good(two_nearest(qb.chunks_exact(*db).map(|t| l2(q, t)))))
                .count())
        }
        (
            Descriptors::Binary {
                bytes: da,
                data: qa,
            },
            Descriptors::Binary {
                bytes: db,
                data: qb,
            },
        ) if da == db && *da > 0 => Ok(qa
            .chunks_exact(*da)
            .filter(|q| good(two_nearest(qb.chunks_exact(*db).map(|t| hamming(q, t)))))
            .count()),
        _ => Err(Error::Config(format!(
            "cannot match descriptors of different kinds or widths: {} against {}",
            describe(a),
            describe(b)
        ))),
    }
}

fn describe(d: &Descriptors) -> String {
    match d {
        Descriptors::Float { dim, .. } => format!("{dim}-d float"),
        Descriptors::Binary { bytes, .. } => format!("{bytes}-byte binary"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn float(rows: &[[f32; 2]]) -> Descriptors {
        Descriptors::Float {
            dim: 2,
            data: rows.iter().flatten().copied().collect(),
        }
    }

    #[test]
    fn float_ratio_test_counts_distinct_nearest_neighbours() {
        // Query (0,0): distances to (1,0) and (10,0) are 1 and 10; 1 < 0.75*10 -> good.
        // Query (5,0): distances 4 and 5; 4 < 0.75*5 = 3.75 is false -> not good.
        let a = float(&[[0.0, 0.0], [5.0, 0.0]]);
        let b = float(&[[1.0, 0.0], [10.0, 0.0]]);
        assert_eq!(count_good_matches(&a, &b, 0.75).unwrap(), 1);
        // With ratio 0.9, 4 < 4.5 -> both good.
        assert_eq!(count_good_matches(&a, &b, 0.9).unwrap(), 2);
    }

    #[test]
    fn hamming_ratio_test() {
        // Query 0b0000_0000 vs 0b0000_0001 (1 bit) and 0b1111_1111 (8 bits): 1 < 6 -> good.
        // Query 0b0000_1111 vs the same: 3 and 4 bits; 3 < 3.0 is false -> not good.
        let a = Descriptors::Binary {
            bytes: 1,
            data: vec![0b0000_0000, 0b0000_1111],
        };
        let b = Descriptors::Binary {
            bytes: 1,
            data: vec![0b0000_0001, 0b1111_1111],
        };
        assert_eq!(count_good_matches(&a, &b, 0.75).unwrap(), 1);
    }

    #[test]
    fn one_neighbour_or_ties_give_no_match() {
        let a = float(&[[0.0, 0.0]]);
        assert_eq!(
            count_good_matches(&a, &float(&[[0.0, 0.0]]), 0.75).unwrap(),
            0
        );
        // Two equally near neighbours: d1 == d2 -> ambiguous.
        let tie = float(&[[1.0, 0.0], [-1.0, 0.0]]);
        assert_eq!(count_good_matches(&a, &tie, 1.0).unwrap(), 0);
        assert_eq!(count_good_matches(&float(&[]), &tie, 0.75).unwrap(), 0);
    }

    #[test]
    fn mismatched_kinds_and_bad_ratio_are_errors() {
        let a = float(&[[0.0, 0.0]]);
        let b = Descriptors::empty_binary(32);
        assert!(count_good_matches(&a, &b, 0.75).is_err());
        assert!(count_good_matches(&a, &a, 0.0).is_err());
        assert!(count_good_matches(&a, &a, 1.5).is_err());
        assert!(count_good_matches(&a, &a, f32::NAN).is_err());
    }

    #[test]
    fn distances_by_hand_at_every_length() {
        // 3-4-5 triangles: 25 components of (3, 4, 0, ...) against zeros, in the 16-wide
        // part and the tail alike.
        for dim in [2usize, 16, 17, 35, 128] {
            let mut a = vec![0.0f32; dim];
            a[0] = 3.0;
            a[dim - 1] += 4.0;
            assert_eq!(l2(&a, &vec![0.0; dim]), 5.0, "dim {dim}");
        }
        let ones = vec![1.0f32; 128];
        assert_eq!(l2(&ones, &vec![0.0; 128]), 128f32.sqrt());
        // Hamming over whole words and a tail: 0xFF against 0x00 is 8 bits a byte.
        for bytes in [1usize, 8, 13, 32, 61] {
            let a = vec![0xFFu8; bytes];
            let mut b = vec![0u8; bytes];
            assert_eq!(hamming(&a, &b), (8 * bytes) as f32, "{bytes} bytes");
            b[bytes - 1] = 0b0101_0101;
            assert_eq!(hamming(&a, &b), (8 * bytes - 4) as f32, "{bytes} bytes");
        }
    }

    #[test]
    fn len_counts_rows() {
        assert_eq!(float(&[[0.0, 1.0], [2.0, 3.0]]).len(), 2);
        assert!(Descriptors::empty_float(128).is_empty());
    }
}
