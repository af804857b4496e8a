//! Descriptor matching with the two nearest neighbours and Lowe's ratio test.
//!
//! A descriptor of patch A is a good match when its nearest neighbour in patch B is
//! clearly nearer than the second nearest: `d1 < ratio * d2` (Lowe 2004). Float
//! descriptors (SIFT, SURF) use the Euclidean distance, binary ones (ORB, AKAZE) the
//! Hamming distance, as OpenCV's `BFMatcher` does for each.

use crate::distance::squared_l2;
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

/// The two smallest of a query's distances to a set, when the set has at least two
/// members. Squared Euclidean distances rank like the distances themselves (the square
/// root is monotonic), so the float matcher takes roots of these two only.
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

/// Bytes compared at once by the Hamming distance.
const WORD: usize = std::mem::size_of::<u64>();

/// Binary descriptors as rows of `W` 64-bit words, the last one zero-padded (padding
/// bits are zero on both sides, so they add nothing to a distance).
fn to_words<const W: usize>(bytes: usize, data: &[u8]) -> Vec<[u64; W]> {
    data.chunks_exact(bytes)
        .map(|row| {
            let mut words = [0u64; W];
            for (word, chunk) in words.iter_mut().zip(row.chunks(WORD)) {
                let mut w = [0u8; WORD];
                w[..chunk.len()].copy_from_slice(chunk);
                *word = u64::from_ne_bytes(w);
            }
            words
        })
        .collect()
}

/// Targets compared with one query at once: a block of them is stored word by word
/// (`block[k][l]` is word `k` of target `l`), so the distances to the whole block are a
/// few XORs, popcounts and adds: one instruction each for eight targets on AVX-512
/// ([`passes_ratio_avx512`]); x86-64-v3 has no vector popcount, so there each popcount
/// takes a scalar instruction or a table sequence.
const LANES: usize = 8;

/// The targets as blocks of [`LANES`], word-major, and how many lanes of the last block
/// hold targets (the rest are zeros, masked out of the distances).
fn to_blocks<const W: usize>(targets: &[[u64; W]]) -> (Vec<[[u64; LANES]; W]>, usize) {
    let blocks = targets
        .chunks(LANES)
        .map(|chunk| {
            let mut block = [[0u64; LANES]; W];
            for (l, t) in chunk.iter().enumerate() {
                for (k, word) in t.iter().enumerate() {
                    block[k][l] = *word;
                }
            }
            block
        })
        .collect();
    let last = match targets.len() % LANES {
        0 => LANES,
        r => r,
    };
    (blocks, last)
}

/// Hamming distances of one query to the eight targets of a block (zero-padded lanes
/// count as targets of all-zero words).
#[inline(always)]
fn block_distances<const W: usize>(q: &[u64; W], block: &[[u64; LANES]; W]) -> [u32; LANES] {
    let mut d = [0u32; LANES];
    for (word, lanes) in q.iter().zip(block) {
        for (dl, t) in d.iter_mut().zip(lanes) {
            *dl += (word ^ t).count_ones();
        }
    }
    d
}

/// Whether one query passes the ratio test against the target blocks. Each lane keeps
/// the two smallest distances it has seen, updated without branches (`second =
/// min(second, max(best, d))`, then `best = min(best, d)`, [`two_nearest`]'s update);
/// the two smallest of all the targets are among the lanes' two smallest, so the lanes'
/// pairs are merged at the end. Lanes past the last target get the distance `u32::MAX`,
/// which no real distance (at most 64 * W bits) reaches.
#[inline(always)]
fn passes_ratio<const W: usize>(
    q: &[u64; W],
    blocks: &[[[u64; LANES]; W]],
    last: usize,
    ratio: f32,
) -> bool {
    let mut best = [u32::MAX; LANES];
    let mut second = [u32::MAX; LANES];
    let n = blocks.len();
    for (i, block) in blocks.iter().enumerate() {
        let mut d = block_distances(q, block);
        if i + 1 == n {
            for dl in &mut d[last..] {
                *dl = u32::MAX;
            }
        }
        for ((b, s), dl) in best.iter_mut().zip(&mut second).zip(d) {
            *s = (*s).min((*b).max(dl));
            *b = (*b).min(dl);
        }
    }
    lanes_pass(best.into_iter().chain(second).map(u64::from), ratio)
}

/// The ratio test on the lanes' two smallest distances each (the two smallest of all the
/// targets are among them): merged as [`two_nearest`] merges, then `d1 < ratio * d2`.
/// Shared by the portable and the AVX-512 path, so both decide alike.
#[inline(always)]
fn lanes_pass(lanes: impl Iterator<Item = u64>, ratio: f32) -> bool {
    let (mut b1, mut b2) = (u64::MAX, u64::MAX);
    for d in lanes {
        b2 = b2.min(b1.max(d));
        b1 = b1.min(d);
    }
    // Distances are whole numbers of at most 64 * W bits: exact in f32.
    (b1 as f32) < ratio * b2 as f32
}

/// Good matches of `a` against target blocks.
#[inline(always)]
fn count_blocks_portable<const W: usize>(
    a: &[[u64; W]],
    blocks: &[[[u64; LANES]; W]],
    last: usize,
    ratio: f32,
) -> usize {
    a.iter()
        .filter(|q| passes_ratio(q, blocks, last, ratio))
        .count()
}

/// [`passes_ratio`] with AVX-512's 64-bit popcount (`VPOPCNTQ`): a block's eight lanes
/// are one 512-bit register, so a word of the query costs an XOR, a popcount and an add for
/// all eight targets (x86-64-v3, the build's target, has no vector popcount). The same
/// integer arithmetic and the same merge, so the same decisions; measured 1.5-1.9x faster
/// a pair for ORB on a Zen 5 (BENCHMARKS.md).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vpopcntdq")]
fn passes_ratio_avx512<const W: usize>(
    q: &[u64; W],
    blocks: &[[[u64; LANES]; W]],
    last: usize,
    ratio: f32,
) -> bool {
    use std::arch::x86_64::{
        _mm512_add_epi64, _mm512_loadu_epi64, _mm512_mask_blend_epi64, _mm512_max_epu64,
        _mm512_min_epu64, _mm512_popcnt_epi64, _mm512_set1_epi64, _mm512_setzero_si512,
        _mm512_storeu_epi64, _mm512_xor_si512,
    };
    let query = q.map(|w| _mm512_set1_epi64(w as i64));
    let none = _mm512_set1_epi64(-1); // u64::MAX in every lane
    let (mut best, mut second) = (none, none);
    let n = blocks.len();
    for (i, block) in blocks.iter().enumerate() {
        let mut d = _mm512_setzero_si512();
        for (word, lanes) in query.iter().zip(block) {
            // SAFETY: `lanes` is a `[u64; 8]`, 64 readable bytes, and the load is unaligned.
            #[allow(unsafe_code)]
            let t = unsafe { _mm512_loadu_epi64(lanes.as_ptr().cast()) };
            d = _mm512_add_epi64(d, _mm512_popcnt_epi64(_mm512_xor_si512(*word, t)));
        }
        if i + 1 == n {
            // Lanes past the last target: u64::MAX, above every real distance.
            let real: u8 = ((1u16 << last) - 1) as u8;
            d = _mm512_mask_blend_epi64(real, none, d);
        }
        second = _mm512_min_epu64(second, _mm512_max_epu64(best, d));
        best = _mm512_min_epu64(best, d);
    }
    let (mut lanes_best, mut lanes_second) = ([0u64; LANES], [0u64; LANES]);
    // SAFETY: each destination is a `[u64; 8]`, 64 writable bytes; the store is unaligned.
    #[allow(unsafe_code)]
    unsafe {
        _mm512_storeu_epi64(lanes_best.as_mut_ptr().cast(), best);
        _mm512_storeu_epi64(lanes_second.as_mut_ptr().cast(), second);
    }
    // A query against fewer than two targets never gets here (`count_binary` returns first).
    lanes_pass(lanes_best.into_iter().chain(lanes_second), ratio)
}

/// [`count_blocks_portable`] on [`passes_ratio_avx512`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vpopcntdq")]
fn count_blocks_avx512<const W: usize>(
    a: &[[u64; W]],
    blocks: &[[[u64; LANES]; W]],
    last: usize,
    ratio: f32,
) -> usize {
    a.iter()
        .filter(|q| passes_ratio_avx512(q, blocks, last, ratio))
        .count()
}

/// Good matches of `a` against target blocks, on the widest popcount this CPU has.
fn count_blocks<const W: usize>(
    a: &[[u64; W]],
    blocks: &[[[u64; LANES]; W]],
    last: usize,
    ratio: f32,
) -> usize {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx512vpopcntdq")
    {
        // Calling a function compiled for CPU features that the build's target does not
        // guarantee (with its loads and stores, the crate's only unsafe code).
        #[allow(unsafe_code)]
        // SAFETY: both features `count_blocks_avx512` is compiled for were detected on
        // this CPU just above; it touches memory only through its safe slice arguments.
        return unsafe { count_blocks_avx512(a, blocks, last, ratio) };
    }
    count_blocks_portable(a, blocks, last, ratio)
}

/// Good matches of binary descriptors `W` words wide: ORB's patches have hundreds of
/// keypoints, so this loop is most of ORB's time.
fn count_binary<const W: usize>(bytes: usize, qa: &[u8], qb: &[u8], ratio: f32) -> usize {
    let (a, b) = (to_words::<W>(bytes, qa), to_words::<W>(bytes, qb));
    if b.len() < 2 {
        return 0;
    }
    let (blocks, last) = to_blocks(&b);
    count_blocks(&a, &blocks, last, ratio)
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
                .filter(|q| {
                    let nearest = two_nearest(qb.chunks_exact(*db).map(|t| squared_l2(q, t)));
                    good(nearest.map(|(d1, d2)| (d1.sqrt(), d2.sqrt())))
                })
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
        ) if da == db && *da > 0 => Ok(match da.div_ceil(WORD) {
            // ORB's 32 bytes and AKAZE's 61 get loops of a fixed width.
            4 => count_binary::<4>(*da, qa, qb, ratio),
            8 => count_binary::<8>(*da, qa, qb, ratio),
            _ => qa
                .chunks_exact(*da)
                .filter(|q| {
                    let distances = qb.chunks_exact(*db).map(|t| hamming_bytes(q, t));
                    good(two_nearest(distances))
                })
                .count(),
        }),
        _ => Err(Error::Config(format!(
            "cannot match descriptors of different kinds or widths: {} against {}",
            describe(a),
            describe(b)
        ))),
    }
}

/// Hamming distance of two byte strings of any length.
fn hamming_bytes(a: &[u8], b: &[u8]) -> f32 {
    let words: u32 = a.iter().zip(b).map(|(x, y)| (x ^ y).count_ones()).sum();
    words as f32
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

    /// Bit strings from a fixed xorshift, so that the test needs no RNG crate.
    fn bits(n: usize, bytes: usize, seed: u64) -> Vec<u8> {
        let mut x = seed | 1;
        (0..n * bytes)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                x as u8
            })
            .collect()
    }

    #[test]
    fn every_popcount_path_counts_the_same_matches() {
        // Against the byte-by-byte Hamming loop (`hamming_bytes` and `two_nearest`, the
        // path for other widths), for ORB's 32 bytes and AKAZE's 61, target counts that
        // fill the last block of eight and leave it 1 to 7 lanes short, and ratios at
        // which ties and near-ties decide. On an AVX-512 CPU this runs the VPOPCNTQ path.
        for bytes in [32usize, 61] {
            for targets in [2usize, 7, 8, 9, 15, 16, 17, 40] {
                let (qa, qb) = (
                    bits(50, bytes, 3),
                    bits(targets, bytes, 11 + targets as u64),
                );
                for ratio in [0.6f32, 0.8, 0.9, 1.0] {
                    let by_bytes = qa
                        .chunks_exact(bytes)
                        .filter(|q| {
                            let d = qb.chunks_exact(bytes).map(|t| hamming_bytes(q, t));
                            matches!(two_nearest(d), Some((d1, d2)) if d1 < ratio * d2)
                        })
                        .count();
                    let (a, b) = (
                        Descriptors::Binary {
                            bytes,
                            data: qa.clone(),
                        },
                        Descriptors::Binary {
                            bytes,
                            data: qb.clone(),
                        },
                    );
                    let counted = count_good_matches(&a, &b, ratio).unwrap();
                    assert_eq!(
                        counted, by_bytes,
                        "{bytes} bytes, {targets} targets, {ratio}"
                    );
                    // The portable blocks as well, whatever this CPU dispatches to.
                    let portable = match bytes.div_ceil(WORD) {
                        4 => {
                            let (wa, wb) = (to_words::<4>(bytes, &qa), to_words::<4>(bytes, &qb));
                            let (blocks, last) = to_blocks(&wb);
                            count_blocks_portable(&wa, &blocks, last, ratio)
                        }
                        _ => {
                            let (wa, wb) = (to_words::<8>(bytes, &qa), to_words::<8>(bytes, &qb));
                            let (blocks, last) = to_blocks(&wb);
                            count_blocks_portable(&wa, &blocks, last, ratio)
                        }
                    };
                    assert_eq!(
                        portable, by_bytes,
                        "{bytes} bytes, {targets} targets, {ratio}"
                    );
                }
            }
        }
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
            assert_eq!(squared_l2(&a, &vec![0.0; dim]), 25.0, "dim {dim}");
        }
        // Hamming over whole words and a zero-padded last word: 0xFF against 0x00 is 8
        // bits a byte. The block's first lane holds `b`, the others are padding (zeros).
        fn hamming(a: &[u8], b: &[u8]) -> u32 {
            let (q, t) = (to_words::<8>(a.len(), a), to_words::<8>(b.len(), b));
            let (blocks, last) = to_blocks(&t);
            assert_eq!((blocks.len(), last), (1, 1));
            block_distances(&q[0], &blocks[0])[0]
        }
        for bytes in [1usize, 8, 13, 32, 61] {
            let a = vec![0xFFu8; bytes];
            let mut b = vec![0u8; bytes];
            assert_eq!(hamming(&a, &b), 8 * bytes as u32, "{bytes} bytes");
            assert_eq!(hamming_bytes(&a, &b), (8 * bytes) as f32, "{bytes} bytes");
            b[bytes - 1] = 0b0101_0101;
            assert_eq!(hamming(&a, &b), 8 * bytes as u32 - 4, "{bytes} bytes");
            assert_eq!(
                hamming_bytes(&a, &b),
                (8 * bytes - 4) as f32,
                "{bytes} bytes"
            );
        }
    }

    /// The ratio test written the plain way: every distance as a float, sorted.
    fn good_matches_by_sorting(a: &[u8], b: &[u8], bytes: usize, ratio: f32) -> usize {
        a.chunks_exact(bytes)
            .filter(|q| {
                let mut d: Vec<f32> = b.chunks_exact(bytes).map(|t| hamming_bytes(q, t)).collect();
                d.sort_by(f32::total_cmp);
                d.len() >= 2 && d[0] < ratio * d[1]
            })
            .count()
    }

    #[test]
    fn fixed_width_binary_matching_counts_what_sorting_counts() {
        // Pseudo-random bytes (a 64-bit LCG), few distinct values so that ties occur.
        let mut state = 7u64;
        let mut byte = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            [0u8, 1, 3, 0xF0, 0xFF][(state >> 33) as usize % 5]
        };
        for bytes in [13usize, 32, 61] {
            for (na, nb) in [
                (0usize, 5usize),
                (5, 0),
                (5, 1),
                (40, 2),
                (9, 8),
                (9, 16),
                (60, 90),
            ] {
                let a: Vec<u8> = (0..na * bytes).map(|_| byte()).collect();
                let b: Vec<u8> = (0..nb * bytes).map(|_| byte()).collect();
                let (da, db) = (
                    Descriptors::Binary {
                        bytes,
                        data: a.clone(),
                    },
                    Descriptors::Binary {
                        bytes,
                        data: b.clone(),
                    },
                );
                for ratio in [0.75f32, 1.0] {
                    assert_eq!(
                        count_good_matches(&da, &db, ratio).unwrap(),
                        good_matches_by_sorting(&a, &b, bytes, ratio),
                        "{bytes} bytes, {na} against {nb}, ratio {ratio}"
                    );
                }
            }
        }
    }

    #[test]
    fn len_counts_rows() {
        assert_eq!(float(&[[0.0, 1.0], [2.0, 3.0]]).len(), 2);
        assert!(Descriptors::empty_float(128).is_empty());
    }
}
