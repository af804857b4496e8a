//! From u8 patch pairs to network input.
//!
//! Input scaling: a grey value `v` in 0..=255 becomes `v / 255` in [0, 1]
//! ([`Patch::to_f32`]), with no mean subtraction, for both patches and every network;
//! PyTorch's bench script does the same.

use burn::prelude::*;
use sonarmatch_core::{Patch, PATCH_PIXELS, PATCH_SIZE};

/// The value a grey level is divided by (u8 -> [0, 1]).
pub const INPUT_SCALE: f32 = 255.0;

/// One batch of pairs on a device.
#[derive(Debug, Clone)]
pub struct PairBatch {
    /// First patches, `[B, 1, 96, 96]`, values in [0, 1].
    pub a: Tensor<4>,
    /// Second patches, `[B, 1, 96, 96]`, values in [0, 1].
    pub b: Tensor<4>,
    /// 1 for a match, 0 otherwise, `[B]`.
    pub labels: Tensor<1, Int>,
}

/// One training or scoring item: two patches and the label (false when unknown).
#[derive(Debug, Clone, Copy)]
pub struct PairItem<'a> {
    pub a: &'a Patch,
    pub b: &'a Patch,
    pub label: bool,
}

/// Builds [`PairBatch`]es on one device.
#[derive(Debug, Clone)]
pub struct PairBatcher {
    device: Device,
}

impl PairBatcher {
    /// A batcher putting its tensors on `device`.
    pub fn new(device: Device) -> PairBatcher {
        PairBatcher { device }
    }

    /// The device its tensors go to.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Stacks `items` into one batch.
    pub fn batch(&self, items: &[PairItem<'_>]) -> PairBatch {
        let n = items.len();
        let mut a = Vec::with_capacity(n * PATCH_PIXELS);
        let mut b = Vec::with_capacity(n * PATCH_PIXELS);
        for item in items {
            push_scaled(&mut a, item.a);
            push_scaled(&mut b, item.b);
        }
        let shape = [n, 1, PATCH_SIZE, PATCH_SIZE];
        let labels: Vec<i64> = items.iter().map(|i| i64::from(i.label)).collect();
        PairBatch {
            a: Tensor::from_data(TensorData::new(a, shape), &self.device),
            b: Tensor::from_data(TensorData::new(b, shape), &self.device),
            labels: Tensor::from_data(TensorData::new(labels, [n]), &self.device),
        }
    }
}

impl PairBatcher {
    /// Stacks single patches into one `[B, 1, 96, 96]` tensor (for descriptors).
    pub fn patches(&self, patches: &[&Patch]) -> Tensor<4> {
        let mut x = Vec::with_capacity(patches.len() * PATCH_PIXELS);
        for p in patches {
            push_scaled(&mut x, p);
        }
        let shape = [patches.len(), 1, PATCH_SIZE, PATCH_SIZE];
        Tensor::from_data(TensorData::new(x, shape), &self.device)
    }
}

fn push_scaled(out: &mut Vec<f32>, patch: &Patch) {
    out.extend(patch.pixels().iter().map(|&p| f32::from(p) / INPUT_SCALE));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batch_scales_to_unit_range_and_keeps_order() {
        let dark = Patch::zeros();
        let bright = Patch::from_pixels(vec![255; PATCH_PIXELS]).unwrap();
        let mut mid = vec![0u8; PATCH_PIXELS];
        mid[PATCH_SIZE + 2] = 51; // row 1, column 2: 51 / 255 = 0.2
        let mid = Patch::from_pixels(mid).unwrap();
        let items = [
            PairItem {
                a: &dark,
                b: &bright,
                label: true,
            },
            PairItem {
                a: &mid,
                b: &dark,
                label: false,
            },
        ];
        let batch = PairBatcher::new(Device::flex()).batch(&items);
        assert_eq!(batch.a.dims(), [2, 1, 96, 96]);
        let a: Vec<f32> = batch.a.into_data().try_to_vec().unwrap();
        let b: Vec<f32> = batch.b.into_data().try_to_vec().unwrap();
        assert_eq!(a[0], 0.0);
        assert_eq!(b[0], 1.0);
        assert!((a[PATCH_PIXELS + PATCH_SIZE + 2] - 0.2).abs() < 1e-6);
        let labels: Vec<i64> = batch
            .labels
            .into_data()
            .convert::<i64>()
            .try_to_vec()
            .unwrap();
        assert_eq!(labels, vec![1, 0]);
    }
}
