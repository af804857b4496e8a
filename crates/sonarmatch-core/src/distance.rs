//! The squared Euclidean distance that keypoint matching, the kernel machines and
//! descriptor retrieval all use, written once.

/// Independent partial sums in [`squared_l2`]: a single running sum is a chain the
/// compiler must keep in order, while 16 of them vectorise (OpenCV's matcher sums in SIMD
/// lanes too).
const L2_LANES: usize = 16;

/// `|a - b|^2` of two equally long vectors, in [`L2_LANES`] partial sums, then the tail: the
/// keypoint matcher's descriptor distance (its square root), the kernel machines' RBF
/// argument and retrieval's ranking distance.
pub fn squared_l2(a: &[f32], b: &[f32]) -> f32 {
    debug_assert_eq!(a.len(), b.len(), "squared_l2 of vectors of unequal length");
    let mut acc = [0.0f32; L2_LANES];
    let (xs, ys) = (a.chunks_exact(L2_LANES), b.chunks_exact(L2_LANES));
    let tail: f32 = xs
        .remainder()
        .iter()
        .zip(ys.remainder())
        .map(|(x, y)| (x - y) * (x - y))
        .sum();
    for (x, y) in xs.zip(ys) {
        for ((acc, x), y) in acc.iter_mut().zip(x).zip(y) {
            *acc += (x - y) * (x - y);
        }
    }
    acc.iter().sum::<f32>() + tail
}

#[cfg(test)]
mod tests {
    use super::squared_l2;

    #[test]
    fn squared_l2_sums_every_coordinate() {
        // 35 coordinates (two blocks of 16 and a tail of 3), each differing by 0.5: 35/4.
        let a = vec![1.0f32; 35];
        let b = vec![0.5f32; 35];
        assert!((squared_l2(&a, &b) - 8.75).abs() < 1e-6);
    }
}
