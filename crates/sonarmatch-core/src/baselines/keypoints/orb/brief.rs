//! Rotated BRIEF: 256 comparisons of pixel pairs of the blurred level around a keypoint,
//! the pattern turned by the keypoint's angle (rounded as kornia rounds it).

use super::pattern::PATTERN;

/// The pattern's coordinates apart (x0, y0, x1, y1 of every pair), as f32 for
/// [`offsets`]'s vectorised loop.
struct Columns {
    x0: [f32; 256],
    y0: [f32; 256],
    x1: [f32; 256],
    y1: [f32; 256],
}

const COLUMNS: Columns = {
    let mut c = Columns {
        x0: [0.0; 256],
        y0: [0.0; 256],
        x1: [0.0; 256],
        y1: [0.0; 256],
    };
    let mut j = 0;
    while j < 256 {
        c.x0[j] = PATTERN[j][0] as f32;
        c.y0[j] = PATTERN[j][1] as f32;
        c.x1[j] = PATTERN[j][2] as f32;
        c.y1[j] = PATTERN[j][3] as f32;
        j += 1;
    }
    c
};

/// The pattern rotated by `angle`, as offsets in a row-major image `width` wide: each
/// point `(x, y)` becomes the row offset `round(sin x + cos y)` and the column offset
/// `round(cos x - sin y)`, rounded half to even, with kornia's f32 operations in kornia's
/// order. The rotated points stay within 19 pixels, so the conversions are exact.
pub(super) fn offsets(angle: f32, width: usize) -> ([i32; 256], [i32; 256]) {
    let (sin, cos) = (angle.sin(), angle.cos());
    let width = width as i32;
    let mut first = [0i32; 256];
    let mut second = [0i32; 256];
    let rotate = |x: &[f32; 256], y: &[f32; 256], out: &mut [i32; 256]| {
        for ((o, &x), &y) in out.iter_mut().zip(x).zip(y) {
            let row = round_ties_even_small(sin * x + cos * y);
            let col = round_ties_even_small(cos * x - sin * y);
            *o = row * width + col;
        }
    };
    rotate(&COLUMNS.x0, &COLUMNS.y0, &mut first);
    rotate(&COLUMNS.x1, &COLUMNS.y1, &mut second);
    (first, second)
}

/// `v.round_ties_even() as i32` for `|v| < 2^22`, in a form that vectorises (LLVM leaves
/// the saturating float-to-int conversion scalar): adding 1.5 * 2^23 puts `v` where the
/// spacing of f32 is 1, so the addition itself rounds it half to even, and the integer
/// sits in the low bits of the sum.
#[inline(always)]
pub(super) fn round_ties_even_small(v: f32) -> i32 {
    const SHIFT: f32 = 12_582_912.0;
    (v + SHIFT).to_bits() as i32 - SHIFT.to_bits() as i32
}

/// Rotated BRIEF at the pixel `centre` of a blurred level: bit `i` of byte `k` is set when
/// the first point of pair `8k + i` is darker than its second.
pub(super) fn brief(blurred: &[u8], width: usize, centre: isize, angle: f32) -> [u8; 32] {
    let (first, second) = offsets(angle, width);
    let at = |offset: i32| blurred[(centre + offset as isize) as usize];
    // Gathered first, then compared and packed in loops that vectorise.
    let (a, b) = (first.map(at), second.map(at));
    let mut darker = [0u8; 256];
    for ((d, &a), &b) in darker.iter_mut().zip(&a).zip(&b) {
        *d = u8::from(a < b);
    }
    let mut descriptor = [0u8; 32];
    for (byte, bits) in descriptor.iter_mut().zip(darker.chunks_exact(8)) {
        *byte = pack_bits(bits);
    }
    descriptor
}

/// Eight 0/1 bytes as the bits of one byte, the first the lowest: each byte's bit moves
/// to bit 56 + i of the product, no two of them overlapping or carrying into another.
#[inline(always)]
pub(super) fn pack_bits(bits: &[u8]) -> u8 {
    let mut word = [0u8; 8];
    word.copy_from_slice(bits);
    (u64::from_le_bytes(word).wrapping_mul(0x0102_0408_1020_4080) >> 56) as u8
}
