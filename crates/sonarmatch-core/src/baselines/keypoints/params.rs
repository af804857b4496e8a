//! Which keypoint method, and its validated parameters.

use serde::{Deserialize, Serialize};

use super::{akaze, orb, sift, surf};
use crate::method::Method;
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

    /// The registry's method.
    pub fn method(self) -> Method {
        match self {
            KeypointMethod::Sift => Method::Sift,
            KeypointMethod::Surf => Method::Surf,
            KeypointMethod::Orb => Method::Orb,
            KeypointMethod::Akaze => Method::Akaze,
        }
    }

    /// The keypoint method behind a registry method, if it is one.
    pub fn from_method(method: Method) -> Option<KeypointMethod> {
        Self::ALL.into_iter().find(|k| k.method() == method)
    }

    /// The scorer name (the registry's): `sift`, `surf`, `orb` or `akaze`.
    pub fn name(self) -> &'static str {
        self.method().name()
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

/// Whose code detects and describes keypoints; matching is always this crate's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum KeypointBackend {
    /// This crate's matchers (kornia-imgproc, akaze, our SURF): pure Rust.
    Native,
    /// OpenCV's SIFT, ORB and AKAZE; needs the cargo feature `opencv`.
    OpenCv,
}

/// Prefix of the OpenCV matchers' scorer names (`opencv-sift`).
const OPENCV_PREFIX: &str = "opencv-";

impl KeypointBackend {
    /// Whether this build can run OpenCV's matchers.
    pub const OPENCV_BUILT_IN: bool = cfg!(feature = "opencv");

    /// The scorer name of `method` run by this backend: `sift` or `opencv-sift`.
    pub fn scorer_name(self, method: KeypointMethod) -> String {
        match self {
            KeypointBackend::Native => method.name().to_string(),
            KeypointBackend::OpenCv => format!("{OPENCV_PREFIX}{}", method.name()),
        }
    }

    /// The method and backend a scorer name means (`orb`, `opencv-orb`), if any.
    pub fn parse_scorer_name(name: &str) -> Option<(KeypointMethod, KeypointBackend)> {
        let lower = name.to_ascii_lowercase();
        match lower.strip_prefix(OPENCV_PREFIX) {
            Some(rest) => KeypointMethod::from_name(rest).map(|m| (m, KeypointBackend::OpenCv)),
            None => KeypointMethod::from_name(&lower).map(|m| (m, KeypointBackend::Native)),
        }
    }

    /// Checks that this backend can run `method` in this build.
    ///
    /// # Errors
    /// [`Error::Config`] for OpenCV without the `opencv` feature, and for OpenCV's SURF.
    pub fn check(self, method: KeypointMethod) -> Result<()> {
        if self == KeypointBackend::Native {
            return Ok(());
        }
        if method == KeypointMethod::Surf {
            return Err(no_opencv_surf());
        }
        if !Self::OPENCV_BUILT_IN {
            return Err(opencv_not_built_in(method));
        }
        Ok(())
    }
}

/// The error for OpenCV's SURF.
pub(crate) fn no_opencv_surf() -> Error {
    Error::Config(
        "opencv-surf: SURF is in OpenCV's non-free xfeatures2d module, which Debian's OpenCV \
         lacks; use the native `surf`"
            .into(),
    )
}

/// The error for an OpenCV matcher in a build without the `opencv` feature.
pub(crate) fn opencv_not_built_in(method: KeypointMethod) -> Error {
    Error::Config(format!(
        "{}: this sonarmatch was built without OpenCV; rebuild with `--features opencv` \
         (needs Debian's libopencv-dev, clang and libclang-dev)",
        KeypointBackend::OpenCv.scorer_name(method)
    ))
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
    fn scorer_names_carry_the_backend() {
        for m in KeypointMethod::ALL {
            for b in [KeypointBackend::Native, KeypointBackend::OpenCv] {
                assert_eq!(
                    KeypointBackend::parse_scorer_name(&b.scorer_name(m)),
                    Some((m, b))
                );
            }
        }
        assert_eq!(
            KeypointBackend::OpenCv.scorer_name(KeypointMethod::Orb),
            "opencv-orb"
        );
        assert_eq!(
            KeypointBackend::parse_scorer_name("OpenCV-AKAZE"),
            Some((KeypointMethod::Akaze, KeypointBackend::OpenCv))
        );
        assert_eq!(KeypointBackend::parse_scorer_name("opencv-brisk"), None);
        assert_eq!(KeypointBackend::parse_scorer_name("opencv"), None);
    }

    #[test]
    fn opencv_refuses_surf_and_needs_the_feature() {
        let surf = KeypointBackend::OpenCv.check(KeypointMethod::Surf);
        assert!(surf.unwrap_err().to_string().contains("xfeatures2d"));
        let sift = KeypointBackend::OpenCv.check(KeypointMethod::Sift);
        assert_eq!(sift.is_ok(), KeypointBackend::OPENCV_BUILT_IN);
        if let Err(e) = sift {
            assert!(e.to_string().contains("--features opencv"), "{e}");
        }
        for m in KeypointMethod::ALL {
            assert!(KeypointBackend::Native.check(m).is_ok());
        }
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
