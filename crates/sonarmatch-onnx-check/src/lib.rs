//! Runs an exported sonarmatch network in tract on a pair file's pairs: the check that an
//! export computes what the native network does, with a runtime that shares no code with
//! sonarmatch or burn.

use std::path::Path;

use sonarmatch_core::pairs::format;
use sonarmatch_core::PATCH_SIZE;
use tract_onnx::prelude::*;

/// Match probabilities of every pair of `pairs` from the ONNX model in `model`, fed as the
/// export documents: inputs `a` and `b`, `float32 [N, 1, 96, 96]` grey values 0-255.
pub fn scores(model: &Path, pairs: &Path) -> TractResult<Vec<f32>> {
    let set = format::read(pairs)?;
    let n = set.len();
    let side = PATCH_SIZE;
    let plan = tract_onnx::onnx()
        .model_for_path(model)?
        .with_input_fact(0, f32::fact([n, 1, side, side]).into())?
        .with_input_fact(1, f32::fact([n, 1, side, side]).into())?
        .into_optimized()?
        .into_runnable()?;
    let input = |first: bool| -> TractResult<TValue> {
        let values: Vec<f32> = (0..n)
            .flat_map(|i| {
                let (a, b) = set.patches_of(i);
                let p = if first { a } else { b };
                p.pixels().iter().map(|&v| f32::from(v)).collect::<Vec<_>>()
            })
            .collect();
        Ok(
            tract_ndarray::Array4::from_shape_vec((n, 1, side, side), values)?
                .into_tensor()
                .into(),
        )
    };
    let out = plan.run(tvec!(input(true)?, input(false)?))?;
    let out = out[0].clone().into_tensor();
    if out.shape() != [n, 1] {
        anyhow::bail!("output shape {:?}, expected [{n}, 1]", out.shape());
    }
    Ok(out.to_plain_array_view::<f32>()?.iter().copied().collect())
}
