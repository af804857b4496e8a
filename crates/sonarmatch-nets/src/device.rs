//! Which burn backend runs the networks.
//!
//! The CPU backend is burn's pure-Rust `flex` (with its rayon threads and SIMD kernels),
//! the fastest pure-Rust CPU backend burn 0.22.1 offers here (BENCHMARKS.md). The GPU goes
//! through burn's `wgpu` backend, compiled in with the crate feature `wgpu`.

use burn::tensor::Device;

use crate::{Error, Result};

/// A backend choice, as `--device` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DeviceKind {
    /// burn's flex backend: pure Rust, multi-threaded.
    #[default]
    Cpu,
    /// burn's wgpu backend (needs the `wgpu` feature).
    Wgpu,
    /// burn's deprecated ndarray backend (needs the `ndarray` feature; benchmarks only).
    Ndarray,
}

impl DeviceKind {
    /// Every backend, built in or not (the error of [`DeviceKind::device`] says how to get one).
    pub const ALL: [DeviceKind; 3] = [DeviceKind::Cpu, DeviceKind::Wgpu, DeviceKind::Ndarray];

    /// The `--device` name.
    pub fn name(self) -> &'static str {
        match self {
            DeviceKind::Cpu => "cpu",
            DeviceKind::Wgpu => "wgpu",
            DeviceKind::Ndarray => "ndarray",
        }
    }

    /// The burn device for inference (no autodiff).
    pub fn device(self) -> Result<Device> {
        match self {
            DeviceKind::Cpu => Ok(Device::flex()),
            #[cfg(feature = "wgpu")]
            DeviceKind::Wgpu => Ok(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
            #[cfg(not(feature = "wgpu"))]
            DeviceKind::Wgpu => Err(Error::Device(
                "wgpu".into(),
                "this build has no GPU backend; rebuild with `--features wgpu`".into(),
            )),
            #[cfg(feature = "ndarray")]
            #[allow(deprecated)]
            DeviceKind::Ndarray => Ok(Device::ndarray()),
            #[cfg(not(feature = "ndarray"))]
            DeviceKind::Ndarray => Err(Error::Device(
                "ndarray".into(),
                "this build has no ndarray backend; rebuild with `--features ndarray`".into(),
            )),
        }
    }

    /// The burn device for training (autodiff on).
    pub fn training_device(self) -> Result<Device> {
        Ok(self.device()?.autodiff())
    }
}

impl std::fmt::Display for DeviceKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for DeviceKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        DeviceKind::ALL
            .into_iter()
            .find(|d| d.name() == s)
            .ok_or_else(|| Error::Device(s.into(), "expected cpu, wgpu or ndarray".into()))
    }
}
