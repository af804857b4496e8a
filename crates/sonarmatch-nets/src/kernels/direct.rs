//! Direct 'valid' convolution, forward only, on AVX-512 or AVX2 with FMA: the products read
//! the image itself, with no im2col matrix and no packing of it.
//!
//! Why: with im2col, every input value is copied `k * k` times into a matrix (2.8 MB per image
//! for two-chan's second stage, larger than L2), which `gemm` then reads and packs once more
//! before multiplying; those copies were a quarter of inference time. Here a micro-tile of
//! [`FILTER_BLOCK`] filters by [`TILE`] output positions keeps its 24 sums in registers and,
//! for each of the `c * k * k` taps, loads three vectors straight from the image and
//! multiplies them by one broadcast weight per filter.
//!
//! The trick that makes the image loads contiguous: output positions are numbered over the
//! *input's* width, `p = y * w + x` with `x` running to `w` rather than to the output width
//! `w - k + 1`. Tap `(c, ki, kj)` of position `p` is then image element
//! `c * h * w + ki * w + kj + p` for every `p`, so a run of consecutive positions reads a run of
//! consecutive pixels, across row ends. The `k - 1` last positions of each row are not outputs
//! of the valid convolution (they wrap into the next row) and are never read afterwards; they
//! cost `k - 1` of every `w` products (4% on the first stage, 10% on the second).
//!
//! On AVX2 (16 registers of 8 lanes) the same tile is computed as four sub-tiles of 4 filters
//! by 24 positions. Every output is the same sum either way, in the same order (its bias,
//! then one fused multiply-add a tap, taps in order), so the two instruction sets give the
//! same values.
//!
//! Layouts: image `[c, h, w]`, weights `[o, c, k, k]` (repacked by [`pack_weights`]), output
//! per block of filters `[FILTER_BLOCK][filter_stride]` with row stride `w`.

use super::conv::ConvShape;

/// Filters per micro-tile: accumulator rows, one broadcast weight each.
pub const FILTER_BLOCK: usize = 8;
/// Lanes of an AVX-512 single-precision vector.
const LANES: usize = 16;
/// Vectors per accumulator row: 8 x 3 = 24 of the 32 vector registers hold sums, leaving
/// room for the three image vectors and a broadcast.
const VECTORS: usize = 3;
/// Output positions per micro-tile.
pub const TILE: usize = LANES * VECTORS;

/// The environment variable that forces the portable path (im2col and a matrix product,
/// what a CPU without AVX2 runs) everywhere, so that path is tested on any machine.
pub const PORTABLE_ENV: &str = "SONARMATCH_PORTABLE";

/// The instruction set the direct kernel runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// AVX-512F: the tile in 24 of 32 registers.
    Avx512,
    /// AVX2 and FMA: the tile as four sub-tiles.
    Avx2,
}

/// The instruction set this CPU runs the direct kernel on, checked at run time (AVX-512F
/// first; the build targets x86-64-v3, which has AVX2 and FMA but not AVX-512), or `None`
/// without either or with [`PORTABLE_ENV`] set.
pub fn isa() -> Option<Isa> {
    static ISA: std::sync::OnceLock<Option<Isa>> = std::sync::OnceLock::new();
    *ISA.get_or_init(|| {
        if std::env::var_os(PORTABLE_ENV).is_some_and(|v| !v.is_empty() && v != "0") {
            return None;
        }
        [Isa::Avx512, Isa::Avx2]
            .into_iter()
            .find(|&isa| supports(isa))
    })
}

/// Whether this CPU runs the direct kernel ([`isa`] is not `None`).
pub fn available() -> bool {
    isa().is_some()
}

/// Whether this CPU has `isa`, whatever [`isa`] chose (the tests run every tile it can).
pub(crate) fn supports(isa: Isa) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        match isa {
            Isa::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            Isa::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = isa;
        false
    }
}

/// Whether a convolution of shape `s` can take the direct kernel on this CPU.
pub fn applies(s: &ConvShape) -> bool {
    s.filters.is_multiple_of(FILTER_BLOCK) && s.is_valid() && available()
}

/// Where each tap and tile of one convolution shape reads and writes.
///
/// Every field is private and derived from one shape by [`Plan::new`], so that the bounds
/// [`conv_block`] checks before its unsafe loads and stores are the true ones: a caller
/// cannot shrink `read_len` or widen `filter_stride` and so make the kernel read or write
/// past a buffer.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Image offset of each tap `(c, ki, kj)`, in im2col row order.
    offsets: Vec<usize>,
    /// Micro-tiles covering the `(h - k + 1) * w` output positions.
    tiles: usize,
    /// Row stride of the output: the input width.
    row_stride: usize,
    /// Elements between two filters' outputs in a block's output buffer.
    filter_stride: usize,
    /// Image elements the tiles read: the image plus the overrun of the last tile.
    read_len: usize,
}

impl Plan {
    /// The plan for `s`, a valid shape ([`ConvShape::is_valid`]: a kernel of at least 1).
    pub fn new(s: &ConvShape) -> Plan {
        let k = s.kernel;
        let plane = s.height * s.width;
        let offsets = (0..s.taps())
            .map(|t| {
                let (c, ki, kj) = (t / (k * k), t / k % k, t % k);
                c * plane + ki * s.width + kj
            })
            .collect();
        let positions = s.out_height() * s.width;
        let tiles = positions.div_ceil(TILE);
        let filter_stride = tiles * TILE;
        // The last tile's last lane reads tap (c-1, k-1, k-1) at position filter_stride - 1.
        let read_len =
            s.channels.saturating_sub(1) * plane + (k - 1) * s.width + (k - 1) + filter_stride;
        Plan {
            offsets,
            tiles,
            row_stride: s.width,
            filter_stride,
            read_len,
        }
    }

    /// Row stride of the output: the input width.
    pub fn row_stride(&self) -> usize {
        self.row_stride
    }

    /// Elements between two filters' outputs in a block's output buffer.
    pub fn filter_stride(&self) -> usize {
        self.filter_stride
    }

    /// Image elements the tiles read: the image plus the overrun of the last tile.
    pub fn read_len(&self) -> usize {
        self.read_len
    }

    /// Elements of one block's output buffer.
    pub fn block_len(&self) -> usize {
        FILTER_BLOCK * self.filter_stride
    }
}

/// Weights `[o, c, k, k]` as `[o / FILTER_BLOCK][tap][FILTER_BLOCK]`: a tap's weights for
/// a block's filters side by side, read in order by the micro-kernel.
///
/// # Panics
/// When the filters are not a multiple of [`FILTER_BLOCK`] or the length disagrees with `s`.
pub fn pack_weights(weight: &[f32], s: &ConvShape) -> Vec<f32> {
    assert!(
        s.filters.is_multiple_of(FILTER_BLOCK),
        "direct conv: filters of {s:?}"
    );
    assert_eq!(
        weight.len(),
        s.weight_len(),
        "direct conv: weights of {s:?}"
    );
    let taps = s.taps();
    let mut packed = vec![0.0f32; weight.len()];
    for (b, block) in packed.chunks_mut(taps * FILTER_BLOCK).enumerate() {
        for (t, lanes) in block.chunks_mut(FILTER_BLOCK).enumerate() {
            for (j, v) in lanes.iter_mut().enumerate() {
                *v = weight[(b * FILTER_BLOCK + j) * taps + t];
            }
        }
    }
    packed
}

/// One block of [`FILTER_BLOCK`] filters over one image: `out[f][y * w + x] = bias[f] +
/// sum over taps`, valid where `x < w - k + 1`.
///
/// `image` holds at least [`Plan::read_len`] elements (the image, then anything: what lies
/// past it only reaches positions that are not outputs), `packed` is the block's part of
/// [`pack_weights`], `bias` the block's biases and `out` [`Plan::block_len`] elements.
///
/// # Panics
/// When a slice is shorter than stated above, or the CPU has neither instruction set.
pub fn conv_block(image: &[f32], packed: &[f32], bias: &[f32], plan: &Plan, out: &mut [f32]) {
    match isa() {
        Some(isa) => conv_block_on(isa, image, packed, bias, plan, out),
        None => panic!("direct conv: the CPU has neither AVX-512F nor AVX2 with FMA"),
    }
}

/// [`conv_block`] on a given instruction set.
///
/// # Panics
/// As [`conv_block`], and when the CPU lacks `isa`.
fn conv_block_on(
    isa: Isa,
    image: &[f32],
    packed: &[f32],
    bias: &[f32],
    plan: &Plan,
    out: &mut [f32],
) {
    assert!(
        image.len() >= plan.read_len
            && packed.len() == plan.offsets.len() * FILTER_BLOCK
            && bias.len() == FILTER_BLOCK
            && out.len() >= plan.block_len(),
        "direct conv: buffers too short for the plan"
    );
    assert!(supports(isa), "direct conv: the CPU lacks {isa:?}");
    #[cfg(target_arch = "x86_64")]
    for t in 0..plan.tiles {
        let p = t * TILE;
        let (src, dst) = (
            image.as_ptr().wrapping_add(p),
            out.as_mut_ptr().wrapping_add(p),
        );
        let (w, b) = (packed.as_ptr(), bias.as_ptr());
        // SAFETY: the tile's instruction set is present (asserted). The tile reads
        // image[offset + p .. offset + p + TILE] for each tap offset, all below read_len
        // (Plan::new's bound) and so within `image` (asserted); it reads
        // packed[..taps * FILTER_BLOCK] and bias[..FILTER_BLOCK] (asserted), and writes
        // out[f * filter_stride + p .. + TILE] for f < FILTER_BLOCK, below block_len
        // (asserted).
        unsafe {
            match isa {
                Isa::Avx512 => avx512::tile(src, &plan.offsets, w, b, dst, plan.filter_stride),
                Isa::Avx2 => avx2::tile(src, &plan.offsets, w, b, dst, plan.filter_stride),
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{FILTER_BLOCK, LANES, VECTORS};
    use std::arch::x86_64::{
        __m512, _mm512_fmadd_ps, _mm512_loadu_ps, _mm512_set1_ps, _mm512_storeu_ps,
    };

    /// `dst[f * stride + i] = bias[f] + sum_t w[t][f] * src[offsets[t] + i]` for
    /// `f < FILTER_BLOCK`, `i < TILE`.
    ///
    /// # Safety
    /// The CPU has AVX-512F; `src + offsets[t] .. + TILE` is readable for every t; `w` holds
    /// `offsets.len() * FILTER_BLOCK` values, `bias` FILTER_BLOCK; `dst + f * stride .. + TILE`
    /// is writable for every f.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn tile(
        src: *const f32,
        offsets: &[usize],
        w: *const f32,
        bias: *const f32,
        dst: *mut f32,
        stride: usize,
    ) {
        // Each sum starts from its bias, so the bias is added once, with no pass of its own.
        let mut acc: [[__m512; VECTORS]; FILTER_BLOCK] = std::array::from_fn(|f| {
            // SAFETY: f < FILTER_BLOCK, and `bias` holds FILTER_BLOCK values (the contract).
            [_mm512_set1_ps(unsafe { *bias.add(f) }); VECTORS]
        });
        for (t, &offset) in offsets.iter().enumerate() {
            // SAFETY: `src + offset .. + TILE` is readable (the contract), and the loads
            // cover j * LANES .. + LANES for j < VECTORS, that is .. TILE; t < offsets.len(),
            // so `w + t * FILTER_BLOCK` is within `w`'s offsets.len() * FILTER_BLOCK values.
            let (v, wt) = unsafe {
                let p = src.add(offset);
                let v: [__m512; VECTORS] =
                    std::array::from_fn(|j| _mm512_loadu_ps(p.add(j * LANES)));
                (v, w.add(t * FILTER_BLOCK))
            };
            for (f, row) in acc.iter_mut().enumerate() {
                // SAFETY: f < FILTER_BLOCK values from `wt`, inside `w` (see above).
                let weight = _mm512_set1_ps(unsafe { *wt.add(f) });
                for (sum, &x) in row.iter_mut().zip(&v) {
                    *sum = _mm512_fmadd_ps(weight, x, *sum);
                }
            }
        }
        for (f, row) in acc.iter().enumerate() {
            for (j, &sum) in row.iter().enumerate() {
                // SAFETY: `dst + f * stride .. + TILE` is writable for f < FILTER_BLOCK (the
                // contract), and j * LANES + LANES <= TILE.
                unsafe { _mm512_storeu_ps(dst.add(f * stride + j * LANES), sum) };
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{FILTER_BLOCK, TILE};
    use std::arch::x86_64::{
        __m256, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_set1_ps, _mm256_storeu_ps,
    };

    /// Lanes of an AVX2 single-precision vector.
    const LANES: usize = 8;
    /// Filters and vectors of a sub-tile: 4 x 3 = 12 of the 16 registers hold sums, with
    /// three image vectors and a broadcast beside them.
    const FILTERS: usize = 4;
    const VECTORS: usize = 3;
    /// Output positions of a sub-tile.
    const SPAN: usize = LANES * VECTORS;
    // The sub-tiles cover the tile exactly, which the loads' and stores' bounds rely on.
    const _: () = assert!(TILE.is_multiple_of(SPAN) && FILTER_BLOCK.is_multiple_of(FILTERS));

    /// As `avx512::tile`: `dst[f * stride + i] = bias[f] + sum_t w[t][f] * src[offsets[t] +
    /// i]` for `f < FILTER_BLOCK`, `i < TILE`, a sub-tile of [`FILTERS`] filters by [`SPAN`]
    /// positions at a time, each sum in the same order.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; otherwise as `avx512::tile`.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn tile(
        src: *const f32,
        offsets: &[usize],
        w: *const f32,
        bias: *const f32,
        dst: *mut f32,
        stride: usize,
    ) {
        for f0 in (0..FILTER_BLOCK).step_by(FILTERS) {
            for p0 in (0..TILE).step_by(SPAN) {
                let mut acc: [[__m256; VECTORS]; FILTERS] = std::array::from_fn(|f| {
                    // SAFETY: f0 + f < FILTER_BLOCK values in `bias` (the contract).
                    [_mm256_set1_ps(unsafe { *bias.add(f0 + f) }); VECTORS]
                });
                for (t, &offset) in offsets.iter().enumerate() {
                    // SAFETY: `src + offset .. + TILE` is readable (the contract), and the
                    // loads cover p0 + j * LANES .. + LANES for j < VECTORS, below p0 + SPAN
                    // <= TILE; `w + t * FILTER_BLOCK + f0 + f` for f < FILTERS is below
                    // (t + 1) * FILTER_BLOCK, inside `w`.
                    let (v, wt) = unsafe {
                        let p = src.add(offset + p0);
                        let v: [__m256; VECTORS] =
                            std::array::from_fn(|j| _mm256_loadu_ps(p.add(j * LANES)));
                        (v, w.add(t * FILTER_BLOCK + f0))
                    };
                    for (f, row) in acc.iter_mut().enumerate() {
                        // SAFETY: f < FILTERS values from `wt`, inside `w` (see above).
                        let weight = _mm256_set1_ps(unsafe { *wt.add(f) });
                        for (sum, &x) in row.iter_mut().zip(&v) {
                            *sum = _mm256_fmadd_ps(weight, x, *sum);
                        }
                    }
                }
                for (f, row) in acc.iter().enumerate() {
                    for (j, &sum) in row.iter().enumerate() {
                        // SAFETY: `dst + (f0 + f) * stride .. + TILE` is writable (the
                        // contract), and p0 + j * LANES + LANES <= TILE.
                        unsafe {
                            _mm256_storeu_ps(dst.add((f0 + f) * stride + p0 + j * LANES), sum)
                        };
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::test_data::{naive_forward, pseudo_random};

    /// Every filter block of `s` over `image` on `isa`: `out[b]` is block `b`'s output.
    fn blocks(isa: Isa, image: &[f32], w: &[f32], bias: &[f32], s: &ConvShape) -> Vec<Vec<f32>> {
        let (plan, packed, taps) = (Plan::new(s), pack_weights(w, s), s.taps());
        (0..s.filters / FILTER_BLOCK)
            .map(|b| {
                let mut out = vec![0.0f32; plan.block_len()];
                conv_block_on(
                    isa,
                    image,
                    &packed[b * taps * FILTER_BLOCK..(b + 1) * taps * FILTER_BLOCK],
                    &bias[b * FILTER_BLOCK..(b + 1) * FILTER_BLOCK],
                    &plan,
                    &mut out,
                );
                out
            })
            .collect()
    }

    #[test]
    fn packs_a_taps_weights_side_by_side() {
        // 8 filters, 1 channel, 1x1 kernel: taps = 1, so the block is the 8 weights in order;
        // with a 2x2 kernel (4 taps), packed[t * 8 + j] = w[j][t].
        let s = ConvShape {
            batch: 1,
            channels: 1,
            height: 3,
            width: 3,
            filters: 8,
            kernel: 2,
        };
        let w: Vec<f32> = (0..32).map(|v| v as f32).collect();
        let p = pack_weights(&w, &s);
        assert_eq!(&p[..8], &[0.0, 4.0, 8.0, 12.0, 16.0, 20.0, 24.0, 28.0]);
        assert_eq!(&p[8..16], &[1.0, 5.0, 9.0, 13.0, 17.0, 21.0, 25.0, 29.0]);
    }

    #[test]
    fn plan_of_the_first_stage() {
        // 2 x 96 x 96, 5x5: 92 output rows of 96 positions = 8832 = 184 tiles of 48, no
        // remainder; the last read is tap (1, 4, 4) of position 8831:
        // 9216 + 4 * 96 + 4 + 8831 = 18435, so 18436 elements.
        let s = ConvShape {
            batch: 1,
            channels: 2,
            height: 96,
            width: 96,
            filters: 16,
            kernel: 5,
        };
        let plan = Plan::new(&s);
        assert_eq!(plan.tiles, 184);
        assert_eq!(plan.filter_stride(), 8832);
        assert_eq!(plan.read_len(), 18436);
        assert_eq!(plan.offsets[26], 9216 + 1);
    }

    #[test]
    fn each_output_is_the_bias_then_one_fused_multiply_add_a_tap_in_order() {
        // What makes the AVX-512 and AVX2 tiles give the same values: each computes this
        // sum exactly, so each equals f32::mul_add applied tap by tap, to the bit. Every
        // tile this CPU can run is checked (both on an AVX-512 CPU), whatever `isa` picks.
        let isas: Vec<Isa> = [Isa::Avx512, Isa::Avx2]
            .into_iter()
            .filter(|&i| supports(i))
            .collect();
        if isas.is_empty() {
            eprintln!("skipped: this CPU has neither AVX-512F nor AVX2 (im2col is used instead)");
            return;
        }
        let s = ConvShape {
            batch: 1,
            channels: 3,
            height: 14,
            width: 11,
            filters: 16,
            kernel: 3,
        };
        let plan = Plan::new(&s);
        let mut image = pseudo_random(s.image_len(), 4);
        let w = pseudo_random(s.weight_len(), 5);
        let bias = pseudo_random(s.filters, 6);
        image.resize(plan.read_len().max(s.image_len()), 0.0);
        let (taps, k) = (s.taps(), s.kernel);
        for isa in isas {
            for (b, out) in blocks(isa, &image, &w, &bias, &s).iter().enumerate() {
                for j in 0..FILTER_BLOCK {
                    let f = b * FILTER_BLOCK + j;
                    for y in 0..s.out_height() {
                        for x in 0..s.out_width() {
                            let mut sum = bias[f];
                            for t in 0..taps {
                                let (c, ki, kj) = (t / (k * k), t / k % k, t % k);
                                let v = image[c * s.height * s.width + (y + ki) * s.width + x + kj];
                                sum = w[f * taps + t].mul_add(v, sum);
                            }
                            let got = out[j * plan.filter_stride() + y * plan.row_stride() + x];
                            assert_eq!(got.to_bits(), sum.to_bits(), "{isa:?} f{f} ({y},{x})");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn agrees_with_the_definition_on_every_valid_position() {
        if !available() {
            eprintln!("skipped: this CPU has neither AVX-512F nor AVX2 (im2col is used instead)");
            return;
        }
        for (channels, side, filters) in [(2, 13, 8), (3, 21, 16), (1, 96, 8)] {
            let s = ConvShape {
                batch: 1,
                channels,
                height: side,
                width: side - 2,
                filters,
                kernel: 5,
            };
            let plan = Plan::new(&s);
            let x = pseudo_random(s.image_len(), 1);
            let w = pseudo_random(s.weight_len(), 2);
            let bias = pseudo_random(s.filters, 3);
            let mut image = x.clone();
            image.resize(plan.read_len().max(x.len()), f32::NAN);
            let expected = naive_forward(&x, &w, &bias, &s);
            let (oh, ow) = (s.out_height(), s.out_width());
            let isa = isa().expect("available");
            for (b, out) in blocks(isa, &image, &w, &bias, &s).iter().enumerate() {
                for j in 0..FILTER_BLOCK {
                    let f = b * FILTER_BLOCK + j;
                    for y in 0..oh {
                        for xx in 0..ow {
                            let e = expected[(f * oh + y) * ow + xx];
                            let got = out[j * plan.filter_stride() + y * plan.row_stride() + xx];
                            // NaN past the image would show here if a valid output read it.
                            assert!(
                                (got - e).abs() < 1e-4,
                                "{s:?} f{f} ({y},{xx}): {got} vs {e}"
                            );
                        }
                    }
                }
            }
        }
    }
}
