//! Training-time augmentation that respects sonar geometry (issue 13, section 4).
//!
//! Each training patch is changed on its own (the two patches of a pair independently, so
//! a match must survive a flip or shift of one side): a horizontal mirror (the fan is
//! symmetric about its centre line, and an object seen from the other side mirrors; a
//! vertical flip would put the near range at the far end, so it is not offered), a shift by
//! a few pixels (boxes are not drawn to the pixel), a gain (echo strength varies with
//! range and the sonar's gain setting) and speckle (each pixel times its own factor: the
//! grain of a coherent image differs from look to look). Validation and test patches are
//! never changed.
//! The changes are drawn from a ChaCha8 stream per epoch, so a run is repeatable and a
//! resumed one continues exactly.

use rand::Rng;
use sonarmatch_core::{Patch, PATCH_SIZE};

use crate::{Error, Result};

/// Which changes training applies to each patch; the default is none (the paper's).
///
/// A plain serde struct, not burn's `Config` derive, which writes and requires every
/// field: speckle came later, and a config.json or a `reproduce` record saved before it
/// must read, resume and compare as today's. So `speckle` is left out of the JSON while
/// none and read as none where it is missing, and an unaugmented run records
/// `{"flip": false, "shift": 0, "gain": 0.0}` as it always did.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AugmentConfig {
    /// Mirror left-right with probability 1/2.
    pub flip: bool,
    /// Shift by up to this many pixels in x and in y (uniform, edges repeated).
    pub shift: usize,
    /// Multiply grey values by a factor uniform in [1 - gain, 1 + gain] (clamped to 255).
    pub gain: f32,
    /// Multiply each pixel by its own factor, uniform with mean 1 and this standard
    /// deviation (clamped to 255); `None` is none (`Some(0.0)` is refused by
    /// [`AugmentConfig::validate`], so that one setting has one spelling).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speckle: Option<f32>,
}

impl Default for AugmentConfig {
    fn default() -> Self {
        AugmentConfig::new()
    }
}

/// The most shift allowed: a quarter of the patch.
pub const MAX_SHIFT: usize = PATCH_SIZE / 4;

/// The largest speckle standard deviation allowed: at 0.5 the factors span
/// [1 - 0.5 sqrt 3, 1 + 0.5 sqrt 3] = [0.13, 1.87]; beyond 1 / sqrt 3 they would turn
/// negative.
pub const MAX_SPECKLE: f32 = 0.5;

impl AugmentConfig {
    /// No augmentation (the builder's start).
    pub fn new() -> AugmentConfig {
        AugmentConfig {
            flip: false,
            shift: 0,
            gain: 0.0,
            speckle: None,
        }
    }

    /// No augmentation.
    pub fn none() -> AugmentConfig {
        AugmentConfig::new()
    }

    /// With the mirror on or off.
    pub fn with_flip(mut self, flip: bool) -> AugmentConfig {
        self.flip = flip;
        self
    }

    /// With a shift of up to `shift` pixels.
    pub fn with_shift(mut self, shift: usize) -> AugmentConfig {
        self.shift = shift;
        self
    }

    /// With a gain factor in [1 - `gain`, 1 + `gain`].
    pub fn with_gain(mut self, gain: f32) -> AugmentConfig {
        self.gain = gain;
        self
    }

    /// With speckle of standard deviation `speckle` (`None`: none).
    pub fn with_speckle(mut self, speckle: Option<f32>) -> AugmentConfig {
        self.speckle = speckle;
        self
    }

    /// Whether any change is applied.
    pub fn is_active(&self) -> bool {
        self.flip || self.shift > 0 || self.gain > 0.0 || self.speckle_sd() > 0.0
    }

    /// The speckle standard deviation, 0 when none.
    pub fn speckle_sd(&self) -> f32 {
        self.speckle.unwrap_or(0.0)
    }

    /// Refuses a shift beyond [`MAX_SHIFT`], a gain outside [0, 1) or a speckle outside
    /// (0, [`MAX_SPECKLE`]], naming the value.
    pub fn validate(&self) -> Result<()> {
        if self.shift > MAX_SHIFT {
            return Err(Error::Config(format!(
                "augmentation shift must be at most {MAX_SHIFT} pixels, got {}",
                self.shift
            )));
        }
        if !(self.gain.is_finite() && (0.0..1.0).contains(&self.gain)) {
            return Err(Error::Config(format!(
                "augmentation gain must be in [0, 1), got {}",
                self.gain
            )));
        }
        if let Some(speckle) = self.speckle {
            if !(speckle.is_finite() && speckle > 0.0 && speckle <= MAX_SPECKLE) {
                return Err(Error::Config(format!(
                    "augmentation speckle must be in (0, {MAX_SPECKLE}] (none: leave it out), \
                     got {speckle}"
                )));
            }
        }
        Ok(())
    }

    /// `patch` changed as drawn from `rng`: the mirror, then the shift, then the gain, then
    /// the speckle (drawn last, so that runs without it keep their streams).
    pub fn apply(&self, patch: &Patch, rng: &mut impl Rng) -> Patch {
        let flip = self.flip && rng.random_bool(0.5);
        let s = self.shift as i64;
        let (dx, dy) = if s > 0 {
            (rng.random_range(-s..=s), rng.random_range(-s..=s))
        } else {
            (0, 0)
        };
        let gain = if self.gain > 0.0 {
            rng.random_range(1.0 - self.gain..=1.0 + self.gain)
        } else {
            1.0
        };
        let moved = transform(patch, flip, dx, dy, gain);
        let sd = self.speckle_sd();
        if sd > 0.0 {
            // One random byte a pixel picks its factor: 256 levels are far finer than the
            // grey values' own rounding, and a byte costs an eighth of a u64 draw.
            let mut bytes = vec![0u8; PATCH_SIZE * PATCH_SIZE];
            rng.fill(&mut bytes[..]);
            speckled(&moved, sd, &bytes)
        } else {
            moved
        }
    }
}

/// The factor random byte `k` stands for at speckle standard deviation `sd`: the
/// midpoints of 256 equal steps of the uniform distribution on [1 - sd sqrt 3,
/// 1 + sd sqrt 3] (mean 1, standard deviation `sd`).
fn speckle_factor(k: u8, sd: f32) -> f32 {
    let unit = (2.0 * f32::from(k) + 1.0) / 256.0 - 1.0;
    1.0 + sd * 3f32.sqrt() * unit
}

/// `patch` with pixel `i` multiplied by `speckle_factor(bytes[i], sd)`, rounded and
/// clamped to [0, 255]. Private: its one caller, [`AugmentConfig::apply`], draws one byte a
/// pixel, the length the fallback below relies on.
fn speckled(patch: &Patch, sd: f32, bytes: &[u8]) -> Patch {
    debug_assert_eq!(bytes.len(), patch.pixels().len(), "one byte a pixel");
    let factors: Vec<f32> = (0..=255u8).map(|k| speckle_factor(k, sd)).collect();
    let out = patch
        .pixels()
        .iter()
        .zip(bytes)
        .map(|(&v, &k)| {
            (f32::from(v) * factors[usize::from(k)])
                .round()
                .clamp(0.0, 255.0) as u8
        })
        .collect();
    // The length is the patch's: `bytes` has one byte a pixel by construction.
    Patch::from_pixels(out).unwrap_or_else(|_| patch.clone())
}

/// The patch mirrored (when `flip`), moved by (`dx`, `dy`) pixels (output pixel (x, y)
/// shows input pixel (x - dx, y - dy), clamped to the edge) and scaled by `gain`.
pub fn transform(patch: &Patch, flip: bool, dx: i64, dy: i64, gain: f32) -> Patch {
    let n = PATCH_SIZE as i64;
    let src = patch.pixels();
    let mut out = Vec::with_capacity(src.len());
    for y in 0..n {
        let sy = (y - dy).clamp(0, n - 1);
        for x in 0..n {
            let sx = (x - dx).clamp(0, n - 1);
            let sx = if flip { n - 1 - sx } else { sx };
            let v = src[(sy * n + sx) as usize];
            out.push(if gain == 1.0 {
                v
            } else {
                (f32::from(v) * gain).round().clamp(0.0, 255.0) as u8
            });
        }
    }
    // The length is PATCH_SIZE squared by construction.
    Patch::from_pixels(out).unwrap_or_else(|_| patch.clone())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Pixel (x, y) holds x + 2y (mod 256 for the largest).
    fn ramp() -> Patch {
        let n = PATCH_SIZE;
        Patch::from_pixels((0..n * n).map(|i| ((i % n) + 2 * (i / n)) as u8).collect()).unwrap()
    }

    #[test]
    fn mirror_shift_and_gain_by_hand() {
        let p = ramp();
        let last = PATCH_SIZE - 1;
        // Mirrored: (0, 0) shows (95, 0) = 95; (95, 1) shows (0, 1) = 2.
        let m = transform(&p, true, 0, 0, 1.0);
        assert_eq!(m.get(0, 0), 95);
        assert_eq!(m.get(last, 1), 2);
        // Shifted right by 3 and down by 1: (10, 10) shows (7, 9) = 25; (0, 0) repeats the
        // edge (0, 0) = 0; (95, 95) shows (92, 94) = 280 - 256 = 24 after the u8 wrap of ramp.
        let s = transform(&p, false, 3, 1, 1.0);
        assert_eq!(s.get(10, 10), 7 + 18);
        assert_eq!(s.get(0, 0), 0);
        assert_eq!(s.get(last, last), p.get(92, 94));
        // Gain 1.5: 25 -> 37.5 rounds to 38; (90, 50) = 190 -> 285 clamps to 255.
        let g = transform(&p, false, 0, 0, 1.5);
        assert_eq!(g.get(25, 0), 38);
        assert_eq!(g.get(90, 50), 255);
    }

    #[test]
    fn speckle_by_hand() {
        // Byte 0 at sd 0.2: 1 + 0.2 sqrt 3 (1/256 - 1) = 0.65494; byte 255: 1.34506.
        assert!((speckle_factor(0, 0.2) - 0.654_94).abs() < 1e-5);
        assert!((speckle_factor(255, 0.2) - 1.345_06).abs() < 1e-5);
        // The 256 factors have mean 1 and standard deviation sd (to 1e-4).
        let f: Vec<f64> = (0..=255u8)
            .map(|k| f64::from(speckle_factor(k, 0.3)))
            .collect();
        let mean = f.iter().sum::<f64>() / 256.0;
        let sd = (f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 256.0).sqrt();
        assert!((mean - 1.0).abs() < 1e-6, "{mean}");
        assert!((sd - 0.3).abs() < 1e-4, "{sd}");
        // A patch of 100s: byte 0 gives 65.494 -> 65, byte 255 gives 134.506 -> 135; 250
        // at byte 255 gives 336 and clamps to 255.
        let flat = Patch::from_pixels(vec![100; PATCH_SIZE * PATCH_SIZE]).unwrap();
        let mut bytes = vec![128u8; PATCH_SIZE * PATCH_SIZE];
        bytes[0] = 0;
        bytes[1] = 255;
        let s = speckled(&flat, 0.2, &bytes);
        assert_eq!((s.get(0, 0), s.get(1, 0)), (65, 135));
        // Byte 128: 1 + 0.2 sqrt 3 / 256 = 1.00135: 100 stays 100.
        assert_eq!(s.get(2, 0), 100);
        let bright = Patch::from_pixels(vec![250; PATCH_SIZE * PATCH_SIZE]).unwrap();
        assert_eq!(speckled(&bright, 0.2, &bytes).get(1, 0), 255);
    }

    #[test]
    fn speckle_is_drawn_after_the_other_changes_and_leaves_their_draws_alone() {
        let p = ramp();
        let plain = AugmentConfig::new().with_shift(2).with_gain(0.1);
        let speckled_too = plain.clone().with_speckle(Some(0.2));
        let mut r1 = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut r2 = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let a = plain.apply(&p, &mut r1);
        let b = speckled_too.apply(&p, &mut r2);
        // The same mirror, shift and gain drawn first, then one byte a pixel from where
        // they left the stream.
        let mut bytes = vec![0u8; PATCH_SIZE * PATCH_SIZE];
        r1.fill(&mut bytes[..]);
        assert_eq!(b, speckled(&a, 0.2, &bytes));
        // Both streams are now at the same place.
        assert_eq!(r1.random::<u64>(), r2.random::<u64>());
        // The speckle moved pixels both ways.
        let ups = a
            .pixels()
            .iter()
            .zip(b.pixels())
            .filter(|(x, y)| y > x)
            .count();
        let downs = a
            .pixels()
            .iter()
            .zip(b.pixels())
            .filter(|(x, y)| y < x)
            .count();
        assert!(ups > 1000 && downs > 1000, "{ups} up, {downs} down");
    }

    #[test]
    fn a_config_without_speckle_is_written_and_read_as_before_it_existed() {
        let old = r#"{"flip":true,"shift":4,"gain":0.2}"#;
        let c: AugmentConfig = serde_json::from_str(old).unwrap();
        assert_eq!(
            c,
            AugmentConfig::new()
                .with_flip(true)
                .with_shift(4)
                .with_gain(0.2)
        );
        assert_eq!(c.speckle, None);
        assert_eq!(serde_json::to_string(&c).unwrap(), old);
        let with = c.with_speckle(Some(0.25));
        assert_eq!(
            serde_json::to_string(&with).unwrap(),
            r#"{"flip":true,"shift":4,"gain":0.2,"speckle":0.25}"#
        );
    }

    #[test]
    fn no_augmentation_leaves_the_patch_and_draws_nothing() {
        let p = ramp();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let none = AugmentConfig::none();
        assert!(!none.is_active());
        assert_eq!(none.apply(&p, &mut rng), p);
        let mut fresh = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        assert_eq!(rng.random::<u64>(), fresh.random::<u64>());
    }

    #[test]
    fn the_same_stream_gives_the_same_changes() {
        let p = ramp();
        let aug = AugmentConfig::new()
            .with_flip(true)
            .with_shift(4)
            .with_gain(0.2);
        let draw = |seed| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            (0..8).map(|_| aug.apply(&p, &mut rng)).collect::<Vec<_>>()
        };
        assert_eq!(draw(7), draw(7));
        assert_ne!(draw(7), draw(8));
        // Some of the eight draws mirror, shift or scale: not all are the input.
        assert!(draw(7).iter().any(|q| q != &p));
    }

    #[test]
    fn out_of_range_settings_are_refused_with_the_value() {
        let e = AugmentConfig::new().with_shift(40).validate().unwrap_err();
        assert!(e.to_string().contains("40"), "{e}");
        let e = AugmentConfig::new().with_gain(1.5).validate().unwrap_err();
        assert!(e.to_string().contains("1.5"), "{e}");
        assert!(AugmentConfig::new().with_gain(f32::NAN).validate().is_err());
        let e = AugmentConfig::new()
            .with_speckle(Some(0.7))
            .validate()
            .unwrap_err();
        assert!(e.to_string().contains("0.7"), "{e}");
        let e = AugmentConfig::new()
            .with_speckle(Some(-0.1))
            .validate()
            .unwrap_err();
        assert!(e.to_string().contains("-0.1"), "{e}");
        // None is spelled None, not Some(0).
        let e = AugmentConfig::new()
            .with_speckle(Some(0.0))
            .validate()
            .unwrap_err();
        assert!(e.to_string().contains("leave it out"), "{e}");
        AugmentConfig::new()
            .with_flip(true)
            .with_shift(MAX_SHIFT)
            .with_gain(0.3)
            .with_speckle(Some(MAX_SPECKLE))
            .validate()
            .unwrap();
    }
}
