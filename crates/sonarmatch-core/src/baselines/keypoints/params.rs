//! Which keypoint method, and its validated parameters.

use serde::{Deserialize, Serialize};

use super::{akaze, orb, sift, surf};
use crate::{Error, Result};

/// Lowe's ratio (PROTOCOL.md: 0.75).
pub const DEFAULT_RATIO: f32 = 0.75;

/// The four keypoint methods of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum KeypointMethod {
    /// Scale-invariant feature transform, 128-d float descriptor.
    Sift,
    /// Speeded-up robust features, 64-d float descriptor.
    Surf,
    /// Oriented FAST and rotated BRIEF, 256-bit descriptor.
    Orb,
    /// Accelerated KAZE, M-LDB binary descriptor.
    Akaze,
}

impl KeypointMethod {
    /// All four, in the paper's table order.
    pub const ALL: [KeypointMethod; 4] = [
        KeypointMethod::Sift,
        KeypointMethod::Surf,
        KeypointMethod::Orb,
        KeypointMethod::Akaze,
    ];

    /// The scorer name: `sift`, `surf`, `orb` or `akaze`.
    pub fn name(self) -> &'static str {
        match self {
            KeypointMethod::Sift => "sift",
            KeypointMethod::Surf => "surf",
            KeypointMethod::Orb => "orb",
            KeypointMethod::Akaze => "akaze",
        }
    }

    /// The method with this scorer name (case-insensitive), if any.
    pub fn from_name(name: &str) -> Option<KeypointMethod> {
        Self::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(name))
    }

    /// What the detector threshold means for this method, for help texts and errors.
    pub fn threshold_meaning(self) -> &'static str {
        match self {
            KeypointMethod::Sift => "DoG contrast threshold (OpenCV contrastThreshold)",
            KeypointMethod::Surf => "Hessian determinant threshold on 0..255 grey values",
            KeypointMethod::Orb => "FAST threshold in grey levels",
            KeypointMethod::Akaze => "Hessian detector threshold on 0..1 grey values",
        }
    }
}

impl std::fmt::Display for KeypointMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Parameters of a keypoint matcher. The one detector threshold is what tuning changes;
/// its meaning depends on the method (see [`KeypointMethod::threshold_meaning`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KeypointParams {
    /// Detector threshold: lower finds more keypoints.
    pub detector_threshold: f64,
    /// Lowe's ratio: a match is good when `d1 < ratio * d2`.
    pub ratio: f32,
}

impl KeypointParams {
    /// The library defaults (those of OpenCV) and ratio 0.75.
    pub fn default_for(method: KeypointMethod) -> KeypointParams {
        let detector_threshold = match method {
            KeypointMethod::Sift => sift::DEFAULT_CONTRAST_THRESHOLD,
            KeypointMethod::Surf => surf::DEFAULT_HESSIAN_THRESHOLD,
            KeypointMethod::Orb => orb::DEFAULT_FAST_THRESHOLD,
            KeypointMethod::Akaze => akaze::DEFAULT_DETECTOR_THRESHOLD,
        };
        KeypointParams {
            detector_threshold,
            ratio: DEFAULT_RATIO,
        }
    }

    /// Checks the parameters for `method`.
    ///
    /// # Errors
    /// [`Error::Config`] naming the bad value: a threshold that is not finite and
    /// positive (ORB's FAST threshold must also lie in [1, 255] grey levels), or a ratio
    /// outside (0, 1].
    pub fn validate(&self, method: KeypointMethod) -> Result<()> {
        let t = self.detector_threshold;
        if !(t.is_finite() && t > 0.0) {
            return Err(Error::Config(format!(
                "{method}: the {} must be finite and positive, got {t}",
                method.threshold_meaning()
            )));
        }
        if method == KeypointMethod::Orb && !(orb::MIN_FAST_THRESHOLD..=255.0).contains(&t) {
            return Err(Error::Config(format!(
                "orb: the FAST threshold must lie in [{}, 255] grey levels, got {t}",
                orb::MIN_FAST_THRESHOLD
            )));
        }
        if !(self.ratio > 0.0 && self.ratio <= 1.0) {
            return Err(Error::Config(format!(
                "{method}: Lowe's ratio must lie in (0, 1], got {}",
                self.ratio
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for m in KeypointMethod::ALL {
            assert_eq!(KeypointMethod::from_name(m.name()), Some(m));
        }
        assert_eq!(
            KeypointMethod::from_name("SIFT"),
            Some(KeypointMethod::Sift)
        );
        assert_eq!(KeypointMethod::from_name("brisk"), None);
    }

    #[test]
    fn defaults_validate_and_bad_values_do_not() {
        for m in KeypointMethod::ALL {
            let p = KeypointParams::default_for(m);
            assert!(p.validate(m).is_ok(), "{m}");
            assert_eq!(p.ratio, 0.75);
            for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
                let q = KeypointParams {
                    detector_threshold: bad,
                    ..p
                };
                assert!(q.validate(m).is_err(), "{m} {bad}");
            }
            let r = KeypointParams { ratio: 1.5, ..p };
            assert!(r.validate(m).is_err());
        }
        let orb = KeypointParams {
            detector_threshold: 300.0,
            ..KeypointParams::default_for(KeypointMethod::Orb)
        };
        assert!(orb.validate(KeypointMethod::Orb).is_err());
    }
}
