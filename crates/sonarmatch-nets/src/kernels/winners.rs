//! A conv stage's backward pass computed from the pooling's winners alone, on AVX2 with FMA.
//!
//! Why: after 2x2 max-pooling at most one of every four conv outputs has a gradient (the
//! window's winner), and none where ReLU cut the window off. im2col plus matrix products
//! multiply the whole output gradient, zeros included, so at least three quarters of their
//! work is multiplying by zero; and they were most of a training step (two-chan-class on a
//! Zen 3: a 276 ms step of which the forward pass was 70 ms). Here each filter's active
//! windows become a list of `(where the winner's patch starts, its gradient)`, and the two
//! gradients visit only those:
//!
//! - weight gradient: `dW[o][c][ki][kj] += g * x[c][y + ki][x + kj]`. A kernel row `ki` of up
//!   to [`ROW`] taps is one vector, so a filter's rows of one channel stay in `k` registers
//!   while its list runs past, each entry `k` loads from (a copy of) the image and `k` fused
//!   multiply-adds. The lanes past `k` add neighbouring pixels and are dropped at the end.
//! - input gradient: `dx[c][y + ki][x + kj] += g * W[o][c][ki][kj]`, the same walk with the
//!   weights' rows in registers and a load, fused multiply-add, blend and store of `dx` a
//!   row: the blend keeps the lanes past `k` as they were, so the neighbours a row vector
//!   covers are stored back unchanged (even when `g` is infinite or NaN).
//!
//! A list runs over the windows of a row `STRIDE` apart first (every `STRIDE`-th window, then
//! the next offset), so that within such a pass two consecutive entries on the same conv row
//! start at least `ROW + 1` columns apart and their vectors are disjoint: a load that
//! overlaps a store still in flight cannot take its value from the store and waits for it.
//! (Vectors that run past a row's end, the change from one pass to the next, rows of fewer
//! than `STRIDE` windows and images narrower than `ROW` still overlap at times; that costs
//! time, never correctness, since every load and store happens in program order.)
//!
//! Every sum runs in a fixed order (a thread's images in order, its windows in list order,
//! threads' partial sums in thread order), so a run repeats exactly on the same thread count,
//! as the im2col path does; the two paths agree within rounding.
//!
//! Layouts: images `[n, c, h, w]`, weights `[o, c, k, k]`, output gradient and argmax
//! `[n, o, ph, pw]`.

use super::conv::{check_lengths, over_image_runs, ConvGrads, ConvShape};
use super::direct;
use super::stage::{
    pooled_height, pooled_image_len, pooled_width, window_offset, Argmax, POOL, WINDOW,
};

/// Lanes of one kernel row: a row of up to `ROW` taps is one AVX2 vector.
pub const ROW: usize = 8;

/// Windows between two consecutive entries of a row in a list: their winners' columns are at
/// least `POOL * STRIDE - 1 >= ROW` apart, so their row vectors are disjoint.
const STRIDE: usize = ROW.div_ceil(POOL) + 1;
const _: () = assert!(POOL * STRIDE > ROW, "consecutive entries must not overlap");

/// Whether the stage `s` can take this path: AVX2 and FMA present (and the portable path not
/// forced), a kernel row fits a vector, and the conv output holds at least one window.
pub fn applies(s: &ConvShape) -> bool {
    s.is_valid()
        && s.kernel <= ROW
        && s.out_height() >= POOL
        && s.out_width() >= POOL
        && available()
}

/// Whether this CPU runs this path: AVX2 with FMA, and the portable path not forced.
pub fn available() -> bool {
    direct::available() && direct::supports(direct::Isa::Avx2)
}

/// One active window of one filter: where its winner's patch starts in a channel's plane
/// (`y * w + x`) and the pooled gradient it receives.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    offset: u32,
    grad: f32,
}

/// Per-thread buffers, reused across a thread's images.
struct Scratch {
    /// The image, then [`ROW`] zeros: room for the last row vector's overrun.
    image: Vec<f32>,
    /// The image's input gradient, with the same overrun room.
    dx: Vec<f32>,
    /// Every filter's entries, filter after filter.
    entries: Vec<Entry>,
    /// Filter `o`'s entries are `entries[starts[o]..starts[o + 1]]`.
    starts: Vec<usize>,
    /// Weight gradient `[o][c][ki][ROW]`.
    dw: Vec<f32>,
    /// Bias gradient `[o]`.
    db: Vec<f32>,
}

/// Collects each filter's active windows of one image, in list order, and adds their
/// gradients to `db`; returns the largest offset.
fn collect(arg: &[u8], g: &[f32], s: &ConvShape, scratch: &mut Scratch) -> usize {
    let (ph, pw, w) = (pooled_height(s), pooled_width(s), s.width);
    let windows = ph * pw;
    let (entries, starts) = (&mut scratch.entries, &mut scratch.starts);
    entries.clear();
    starts.clear();
    let mut reach = 0;
    for (o, db) in scratch.db.iter_mut().enumerate() {
        starts.push(entries.len());
        let (arg, g) = (&arg[o * windows..][..windows], &g[o * windows..][..windows]);
        let mut sum = 0.0f32;
        for py in 0..ph {
            for first in 0..STRIDE.min(pw) {
                for px in (first..pw).step_by(STRIDE) {
                    let q = py * pw + px;
                    if arg[q] < WINDOW {
                        let offset = window_offset(w, py, px, usize::from(arg[q]));
                        reach = reach.max(offset);
                        // A plane's offsets fit u32: `backward` checks the plane size.
                        entries.push(Entry {
                            offset: offset as u32,
                            grad: g[q],
                        });
                        sum += g[q];
                    }
                }
            }
        }
        *db += sum;
    }
    starts.push(entries.len());
    reach
}

/// Weights `[o, c, k, k]` as `[o][c][ki][ROW]`, each row's lanes past `k` zero.
fn padded_weights(weight: &[f32], s: &ConvShape) -> Vec<f32> {
    let k = s.kernel;
    let mut out = vec![0.0f32; s.filters * s.channels * k * ROW];
    for (row, src) in out.chunks_exact_mut(ROW).zip(weight.chunks_exact(k)) {
        row[..k].copy_from_slice(src);
    }
    out
}

/// Gradients of the stage from the gradient of its pooled output `dy` (`[n, o, ph, pw]`)
/// and the forward pass's winners; the same values as the im2col path
/// ([`super::stage::backward_with`] with [`super::stage::ConvPath::Im2col`]), within rounding.
///
/// # Panics
/// When `x` or `weight` disagrees with `s`, or [`applies`] does not hold for `s`; `dy` and
/// `argmax` are checked by [`super::stage::backward_with`], the one caller.
pub(crate) fn backward(
    x: &[f32],
    weight: &[f32],
    argmax: &Argmax,
    dy: &[f32],
    s: &ConvShape,
    input_grad: bool,
) -> ConvGrads {
    check_lengths(x, weight, s);
    assert!(applies(s), "winners backward: not available for {s:?}");
    let pooled = pooled_image_len(s);
    let plane = s.height * s.width;
    assert!(
        u32::try_from(plane).is_ok(),
        "winners backward: a {}x{} plane is too large",
        s.height,
        s.width
    );
    let (k, image_len) = (s.kernel, s.image_len());
    let wp = padded_weights(weight, s);
    let work = |first: usize, xs: &[f32], mut dxs: Option<&mut [f32]>| {
        let mut scratch = Scratch {
            image: vec![0.0; image_len + ROW],
            dx: if input_grad {
                vec![0.0; image_len + ROW]
            } else {
                Vec::new()
            },
            entries: Vec::new(),
            starts: Vec::new(),
            dw: vec![0.0; wp.len()],
            db: vec![0.0; s.filters],
        };
        for (i, img) in xs.chunks_exact(image_len).enumerate() {
            let n = first + i;
            let reach = collect(
                &argmax.0[n * pooled..][..pooled],
                &dy[n * pooled..][..pooled],
                s,
                &mut scratch,
            );
            scratch.image[..image_len].copy_from_slice(img);
            weight_grad(&mut scratch, s, reach);
            if let Some(dxs) = dxs.as_deref_mut() {
                input_grad_into(&mut scratch, &wp, s, reach);
                dxs[i * image_len..(i + 1) * image_len].copy_from_slice(&scratch.dx[..image_len]);
            }
        }
        (scratch.dw, scratch.db)
    };
    let (partials, dx) = over_image_runs(x, image_len, input_grad, work);
    let mut dw_total = vec![0.0f32; s.weight_len()];
    let mut db_total = vec![0.0f32; s.filters];
    for (dw, db) in partials {
        for (out, row) in dw_total.chunks_exact_mut(k).zip(dw.chunks_exact(ROW)) {
            out.iter_mut().zip(row).for_each(|(a, b)| *a += b);
        }
        db_total.iter_mut().zip(&db).for_each(|(a, b)| *a += b);
    }
    ConvGrads {
        input: dx,
        weight: dw_total,
        bias: db_total,
    }
}

/// Checks that every row vector an entry touches in channel `c`'s plane lies within `len`
/// elements: the bound both kernels' unsafe loads and stores rely on.
fn check_reach(s: &ConvShape, reach: usize, len: usize) {
    let last = (s.channels - 1) * s.height * s.width + reach + (s.kernel - 1) * s.width + ROW;
    assert!(
        last <= len,
        "winners backward: an entry reaches {last} of {len} elements"
    );
}

/// Calls `$f::<K>(args)` with the kernel side `$k` as a constant, so that a row's vectors
/// live in registers (`$k <= ROW`, checked by `applies`).
macro_rules! with_kernel {
    ($k:expr, $($f:ident)::+, $($arg:expr),*) => {
        match $k {
            1 => $($f)::+::<1>($($arg),*),
            2 => $($f)::+::<2>($($arg),*),
            3 => $($f)::+::<3>($($arg),*),
            4 => $($f)::+::<4>($($arg),*),
            5 => $($f)::+::<5>($($arg),*),
            6 => $($f)::+::<6>($($arg),*),
            7 => $($f)::+::<7>($($arg),*),
            8 => $($f)::+::<8>($($arg),*),
            k => panic!("winners backward: kernel {k} wider than a row vector"),
        }
    };
}

/// Adds the image's weight gradient to `scratch.dw`.
fn weight_grad(scratch: &mut Scratch, s: &ConvShape, reach: usize) {
    check_reach(s, reach, scratch.image.len());
    let (c_n, k, w, plane) = (s.channels, s.kernel, s.width, s.height * s.width);
    assert_eq!(scratch.dw.len(), s.filters * c_n * k * ROW);
    for c in 0..c_n {
        let base = scratch.image[c * plane..].as_ptr();
        for o in 0..s.filters {
            let entries = &scratch.entries[scratch.starts[o]..scratch.starts[o + 1]];
            let acc = scratch.dw[(o * c_n + c) * k * ROW..][..k * ROW].as_mut_ptr();
            // SAFETY: AVX2 and FMA are present (`backward` asserted `applies`). Each entry
            // reads `base + offset + ki * w .. + ROW` for ki < k, within the image buffer
            // (`check_reach` with the largest offset); `acc` is k * ROW elements of `dw`.
            unsafe { with_kernel!(k, avx2::weight_grad, base, w, entries, acc) };
        }
    }
}

/// Writes the image's input gradient into `scratch.dx`.
fn input_grad_into(scratch: &mut Scratch, wp: &[f32], s: &ConvShape, reach: usize) {
    check_reach(s, reach, scratch.dx.len());
    let (c_n, k, w, plane) = (s.channels, s.kernel, s.width, s.height * s.width);
    assert_eq!(wp.len(), s.filters * c_n * k * ROW);
    scratch.dx.fill(0.0);
    for c in 0..c_n {
        let base = scratch.dx[c * plane..].as_mut_ptr();
        for o in 0..s.filters {
            let entries = &scratch.entries[scratch.starts[o]..scratch.starts[o + 1]];
            let rows = wp[(o * c_n + c) * k * ROW..][..k * ROW].as_ptr();
            // SAFETY: AVX2 and FMA are present (`backward` asserted `applies`). Each entry
            // reads and writes `base + offset + ki * w .. + ROW` for ki < k, within the dx
            // buffer (`check_reach`), which nothing else borrows meanwhile; `rows` is
            // k * ROW elements of `wp`.
            unsafe { with_kernel!(k, avx2::input_grad, base, w, entries, rows) };
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Entry, ROW};
    use std::arch::x86_64::{
        __m256, _mm256_blendv_ps, _mm256_castsi256_ps, _mm256_fmadd_ps, _mm256_loadu_ps,
        _mm256_set1_ps, _mm256_setr_epi32, _mm256_storeu_ps,
    };

    /// `acc[ki][..] += sum over entries of grad * base[offset + ki * w ..][..ROW]`.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; `base + offset + ki * w .. + ROW` is readable for every
    /// entry and `ki < K`; `acc .. + K * ROW` is readable and writable.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn weight_grad<const K: usize>(
        base: *const f32,
        w: usize,
        entries: &[Entry],
        acc: *mut f32,
    ) {
        // SAFETY: `acc .. + K * ROW` is readable (the contract).
        let mut sums: [__m256; K] =
            std::array::from_fn(|ki| unsafe { _mm256_loadu_ps(acc.add(ki * ROW)) });
        for e in entries {
            let g = _mm256_set1_ps(e.grad);
            let p = base.wrapping_add(e.offset as usize);
            for (ki, sum) in sums.iter_mut().enumerate() {
                // SAFETY: `p + ki * w .. + ROW` is readable (the contract).
                *sum = _mm256_fmadd_ps(g, unsafe { _mm256_loadu_ps(p.add(ki * w)) }, *sum);
            }
        }
        for (ki, sum) in sums.iter().enumerate() {
            // SAFETY: `acc .. + K * ROW` is writable (the contract).
            unsafe { _mm256_storeu_ps(acc.add(ki * ROW), *sum) };
        }
    }

    /// `base[offset + ki * w ..][..ROW] += grad * rows[ki][..]` for every entry, in order.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; `base + offset + ki * w .. + ROW` is readable and writable
    /// for every entry and `ki < K`, and `rows .. + K * ROW` readable.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn input_grad<const K: usize>(
        base: *mut f32,
        w: usize,
        entries: &[Entry],
        rows: *const f32,
    ) {
        // SAFETY: `rows .. + K * ROW` is readable (the contract).
        let weights: [__m256; K] =
            std::array::from_fn(|ki| unsafe { _mm256_loadu_ps(rows.add(ki * ROW)) });
        // Lanes below K set (sign bit): the sum is taken there, the old value elsewhere.
        let lane = |l: i32| if l < K as i32 { -1 } else { 0 };
        let taps = _mm256_castsi256_ps(_mm256_setr_epi32(
            lane(0),
            lane(1),
            lane(2),
            lane(3),
            lane(4),
            lane(5),
            lane(6),
            lane(7),
        ));
        for e in entries {
            let g = _mm256_set1_ps(e.grad);
            let p = base.wrapping_add(e.offset as usize);
            for (ki, &row) in weights.iter().enumerate() {
                // SAFETY: `p + ki * w .. + ROW` is readable and writable (the contract).
                unsafe {
                    let q = p.add(ki * w);
                    let old = _mm256_loadu_ps(q);
                    let new = _mm256_blendv_ps(old, _mm256_fmadd_ps(g, row, old), taps);
                    _mm256_storeu_ps(q, new);
                }
            }
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod avx2 {
    use super::Entry;

    // `applies` is false off x86-64, so `backward` panics before these are reached.
    pub(super) unsafe fn weight_grad<const K: usize>(
        _: *const f32,
        _: usize,
        _: &[Entry],
        _: *mut f32,
    ) {
        unreachable!("winners backward off x86-64")
    }
    pub(super) unsafe fn input_grad<const K: usize>(
        _: *mut f32,
        _: usize,
        _: &[Entry],
        _: *const f32,
    ) {
        unreachable!("winners backward off x86-64")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::stage::{backward_with, forward_with, ConvPath};
    use crate::kernels::test_data::pseudo_random;

    #[test]
    fn lists_a_rows_windows_stride_apart() {
        // One filter, 1x1 kernel on a 2 x 12 image: the conv output is 2 x 12, one row of 6
        // windows. Winners alternate 0, 1, 2, 3, 0, INACTIVE. With STRIDE 5 the list visits
        // windows 0 and 5 (5 inactive: skipped), then 1, 2, 3, 4.
        let s = ConvShape {
            batch: 1,
            channels: 1,
            height: 2,
            width: 12,
            filters: 1,
            kernel: 1,
        };
        assert_eq!(STRIDE, 5);
        let arg = [0u8, 1, 2, 3, 0, WINDOW];
        let g = [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0];
        let mut scratch = Scratch {
            image: Vec::new(),
            dx: Vec::new(),
            entries: Vec::new(),
            starts: Vec::new(),
            dw: Vec::new(),
            db: vec![0.0],
        };
        let reach = collect(&arg, &g, &s, &mut scratch);
        // Window px's position d sits at row d / 2, column 2 px + d % 2.
        let got: Vec<(u32, f32)> = scratch.entries.iter().map(|e| (e.offset, e.grad)).collect();
        assert_eq!(
            got,
            vec![(0, 1.0), (3, 2.0), (12 + 4, 3.0), (12 + 7, 4.0), (8, 5.0)]
        );
        assert_eq!(scratch.starts, vec![0, 5]);
        assert_eq!(reach, 19);
        assert_eq!(scratch.db, vec![15.0]);
    }

    /// The winners path against im2col on the same stages: odd sizes (a trailing row and
    /// column dropped by the pooling), one channel and many, every kernel 1-8, widths under
    /// 8, a batch that splits unevenly over the threads, with and without the input gradient.
    #[test]
    fn agrees_with_the_im2col_gradients() {
        // (batch, channels, height, width, filters, kernel): widths under ROW make an
        // entry's own row vectors overlap.
        let shapes = [
            (3, 2, 24, 25, 16, 5),
            (5, 16, 21, 22, 32, 5),
            (2, 1, 13, 14, 3, 3),
            (1, 4, 12, 13, 8, 8),
            (4, 3, 9, 10, 5, 1),
            (3, 2, 5, 4, 4, 3),
            (2, 1, 6, 3, 2, 1),
            (2, 3, 11, 7, 4, 2),
            (3, 2, 10, 9, 5, 4),
            (2, 2, 12, 11, 3, 6),
            (2, 1, 9, 9, 2, 7),
        ];
        let (mut active, mut inactive) = (0, 0);
        for (batch, channels, height, width, filters, kernel) in shapes {
            let s = ConvShape {
                batch,
                channels,
                height,
                width,
                filters,
                kernel,
            };
            if !available() {
                eprintln!("skipped: this CPU has no AVX2 with FMA (im2col is used instead)");
                return;
            }
            assert!(applies(&s), "{s:?}");
            let x = pseudo_random(s.input_len(), 21);
            let w = pseudo_random(s.weight_len(), 22);
            let b = pseudo_random(s.filters, 23);
            let (_, argmax) = forward_with(&x, &w, &b, &s, ConvPath::Im2col, true);
            let argmax = argmax.expect("argmax");
            inactive += argmax.0.iter().filter(|&&a| a == WINDOW).count();
            active += argmax.0.iter().filter(|&&a| a < WINDOW).count();
            let dy = pseudo_random(argmax.0.len(), 24);
            for input_grad in [true, false] {
                let ours = backward_with(&x, &w, &argmax, &dy, &s, input_grad, ConvPath::Direct);
                let theirs = backward_with(&x, &w, &argmax, &dy, &s, input_grad, ConvPath::Im2col);
                let close = |a: &[f32], b: &[f32], what: &str| {
                    assert_eq!(a.len(), b.len(), "{s:?}: {what} length");
                    for (i, (p, q)) in a.iter().zip(b).enumerate() {
                        assert!(
                            (p - q).abs() <= 1e-4 * (1.0 + q.abs()),
                            "{s:?}: {what}[{i}] {p} vs {q}"
                        );
                    }
                };
                close(&ours.weight, &theirs.weight, "dW");
                close(&ours.bias, &theirs.bias, "db");
                assert_eq!(ours.input.is_some(), input_grad);
                if let (Some(a), Some(b)) = (&ours.input, &theirs.input) {
                    close(a, b, "dx");
                }
            }
        }
        // Both kinds of window were exercised.
        assert!(
            active > 0 && inactive > 0,
            "{active} active, {inactive} inactive"
        );
    }

    /// An infinite pooled gradient reaches only its own patch's pixels: the row vectors'
    /// lanes past the kernel are stored back unchanged, not as `inf * 0 = NaN`.
    #[test]
    fn a_non_finite_gradient_stays_in_its_patch() {
        let s = ConvShape {
            batch: 1,
            channels: 1,
            height: 6,
            width: 6,
            filters: 1,
            kernel: 3,
        };
        if !applies(&s) {
            eprintln!("skipped: this CPU has no AVX2 with FMA");
            return;
        }
        // Four pooled windows; only the first active, its winner at position 0 (conv
        // output (0, 0)), so its patch is rows 0-2, columns 0-2 of the image.
        let argmax = Argmax(vec![0, WINDOW, WINDOW, WINDOW]);
        let dy = [f32::INFINITY, 1.0, 1.0, 1.0];
        let (x, w) = (vec![1.0f32; 36], vec![1.0f32; 9]);
        let g = backward(&x, &w, &argmax, &dy, &s, true);
        let dx = g.input.expect("asked for the input gradient");
        for (i, v) in dx.iter().enumerate() {
            let (y, x) = (i / 6, i % 6);
            if y < 3 && x < 3 {
                assert_eq!(*v, f32::INFINITY, "pixel ({y}, {x})");
            } else {
                assert_eq!(*v, 0.0, "pixel ({y}, {x})");
            }
        }
    }

    #[test]
    fn repeats_exactly() {
        let s = ConvShape {
            batch: 7,
            channels: 3,
            height: 20,
            width: 18,
            filters: 8,
            kernel: 5,
        };
        if !applies(&s) {
            eprintln!("skipped: this CPU has no AVX2 with FMA");
            return;
        }
        let x = pseudo_random(s.input_len(), 31);
        let w = pseudo_random(s.weight_len(), 32);
        let (_, argmax) = forward_with(&x, &w, &[0.0; 8], &s, ConvPath::Im2col, true);
        let argmax = argmax.expect("argmax");
        let dy = pseudo_random(argmax.0.len(), 33);
        let first = backward(&x, &w, &argmax, &dy, &s, true);
        assert_eq!(backward(&x, &w, &argmax, &dy, &s, true), first);
    }
}
