//! The pyramid's reduction: bilinear resampling in Q14 fixed point, kornia-imgproc's
//! `resize_fast_u8` for one channel (its taps from the f64 half-pixel mapping, its
//! rounding), done serially: kornia splits even a 96 x 96 image into rayon tasks.

/// Weights are in units of 1 / 2^14.
const ONE: u32 = 1 << 14;

/// The left source index (at most `source - 2`) and the right neighbour's Q14 weight for
/// destination index `i` at `scale = source / destination`.
fn tap(i: usize, scale: f64, source: usize) -> (usize, u32) {
    let s = (i as f64 + 0.5) * scale - 0.5;
    let left = s.floor() as i64;
    let (left, fraction) = if left < 0 {
        (0, 0.0)
    } else if left >= source as i64 - 1 {
        (source as i64 - 2, 1.0)
    } else {
        (left, s - left as f64)
    };
    let weight = ((fraction * ONE as f64).round() as u32).min(ONE);
    (left as usize, weight)
}

/// `pixels` (`from`, row-major) resampled to `to`. Both sides are at least 2 (a level
/// of a patch always is: the pyramid stops far above).
pub(super) fn reduce(
    pixels: &[u8],
    from: kornia_image::ImageSize,
    to: kornia_image::ImageSize,
) -> Vec<u8> {
    let (scale_x, scale_y) = (
        from.width as f64 / to.width as f64,
        from.height as f64 / to.height as f64,
    );
    let columns: Vec<(usize, u64, u64)> = (0..to.width)
        .map(|x| {
            let (left, w) = tap(x, scale_x, from.width);
            (left, u64::from(w), u64::from(ONE - w))
        })
        .collect();
    // The horizontal pass of a source row, `p[x] (1 - w) + p[x + 1] w` in Q14 (at most
    // 255 * 2^14: 22 bits), is shared by the output rows that read it; the vertical pass
    // then combines two of them in u64 as kornia's one expression does.
    let across = |row: usize, out: &mut Vec<u64>| {
        let source = &pixels[row * from.width..(row + 1) * from.width];
        out.clear();
        out.extend(
            columns
                .iter()
                .map(|&(x, w, w1)| u64::from(source[x]) * w1 + u64::from(source[x + 1]) * w),
        );
    };
    let (mut upper, mut lower) = (Vec::new(), Vec::new());
    let mut loaded = None;
    let mut out = vec![0u8; to.width * to.height];
    for (y, row) in out.chunks_exact_mut(to.width).enumerate() {
        let (top, wy) = tap(y, scale_y, from.height);
        let (wy, wy1) = (u64::from(wy), u64::from(ONE - wy));
        // Downscaling moves `top` on by one or two rows; the same row again only happens
        // when upscaling, which the pyramid never does but this function allows.
        match loaded {
            Some(t) if t == top => {}
            Some(t) if t + 1 == top => {
                std::mem::swap(&mut upper, &mut lower);
                across(top + 1, &mut lower);
            }
            _ => {
                across(top, &mut upper);
                across(top + 1, &mut lower);
            }
        }
        loaded = Some(top);
        for ((o, &u), &l) in row.iter_mut().zip(&upper).zip(&lower) {
            *o = ((u * wy1 + l * wy + (1 << 27)) >> 28) as u8;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use kornia_image::ImageSize;

    #[test]
    fn halving_averages_each_square_of_four() {
        // 4 x 2 to 2 x 1: each output samples the middle of a 2 x 2 square, weights 1/2.
        let pixels = [0u8, 10, 20, 40, 100, 110, 120, 141];
        let from = ImageSize {
            width: 4,
            height: 2,
        };
        let out = reduce(
            &pixels,
            from,
            ImageSize {
                width: 2,
                height: 1,
            },
        );
        // (0 + 10 + 100 + 110) / 4 = 55; (20 + 40 + 120 + 141) / 4 = 80.25 -> 80.
        assert_eq!(out, vec![55, 80]);
    }

    #[test]
    fn the_taps_stay_inside_and_reach_the_last_pixel() {
        // 96 -> 80: scale 1.2; output 0 samples 0.5 * 1.2 - 0.5 = 0.1: pixel 0, weight
        // 0.1 * 16384 = 1638.4 -> 1638; the last one's left tap is at most 94 (95 - 1).
        assert_eq!(tap(0, 1.2, 96), (0, 1638));
        // 2 -> 4: output 0 samples -0.25, clamped to pixel 0 with weight 0; output 3
        // samples 1.25, past the last pair: pixel 0 with weight 1.
        assert_eq!(tap(0, 0.5, 2), (0, 0));
        assert_eq!(tap(3, 0.5, 2), (0, ONE));
        let (left, w) = tap(1, 1.2, 96);
        // 1.5 * 1.2 - 0.5 = 1.3: pixel 1, weight 0.3 * 16384 = 4915.2 -> 4915.
        assert_eq!((left, w), (1, 4915));
        assert!(tap(79, 1.2, 96).0 <= 94);
    }
}
