//! Times the four networks for `bench/compare-pytorch.sh`: one full training step
//! (forward, backward, Adam) at batch 128, inference at batch 128, and latency at batch 1.
//!
//! `cargo run --release -p sonarmatch-nets --example bench_nets -- OUT.json [cpu|ndarray|wgpu]`
//! Inputs are uniform random patches; thread count is rayon's (`RAYON_NUM_THREADS`).

use std::time::Instant;

use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::tensor::Distribution;
use sonarmatch_nets::model::{Architecture, Head, ModelConfig};
use sonarmatch_nets::training::{TrainingConfig, ADAM_EPSILON};
use sonarmatch_nets::DeviceKind;

/// The paper's batch size.
const BATCH: usize = 128;
/// Untimed repetitions first (allocator and thread-pool warm-up).
const WARMUP: usize = 2;
/// Timed training steps / inference batches.
const STEPS: usize = 6;
/// Timed batch-1 forward passes.
const LATENCY_RUNS: usize = 50;
const SIZE: usize = sonarmatch_nets::model::INPUT_SIZE;

fn inputs(batch: usize, device: &Device) -> (Tensor<4>, Tensor<4>, Tensor<1, Int>) {
    let shape = [batch, 1, SIZE, SIZE];
    let a = Tensor::<4>::random(shape, Distribution::Uniform(0.0, 1.0), device);
    let b = Tensor::<4>::random(shape, Distribution::Uniform(0.0, 1.0), device);
    let labels: Vec<i64> = (0..batch as i64).map(|i| i % 2).collect();
    let labels = Tensor::<1, Int>::from_data(TensorData::new(labels, [batch]), device);
    (a, b, labels)
}

fn sync(t: Tensor<2>) {
    // Reading the values back waits for any asynchronous backend (wgpu) to finish.
    let _ = t.into_data();
}

fn bench(architecture: Architecture, kind: DeviceKind) -> serde_json::Value {
    let device = kind.training_device().expect("device");
    let plain = kind.device().expect("device");
    device.seed(1);
    let mut model = ModelConfig::new(architecture).init(&device);
    let mut optim = burn::optim::AdamConfig::new()
        .with_epsilon(ADAM_EPSILON)
        .init();
    let lr = TrainingConfig::paper(
        ModelConfig::new(architecture),
        sonarmatch_nets::training::DataConfig::new(String::new(), String::new(), 0, 0),
    )
    .learning_rate;
    let (a, b, labels) = inputs(BATCH, &device);
    let mut step = |model: sonarmatch_nets::MatchNet| {
        let logits = model.forward(a.clone(), b.clone());
        let loss = match architecture.head() {
            Head::Class => {
                burn::nn::loss::CrossEntropyLoss::new(None, &device).forward(logits, labels.clone())
            }
            Head::Score => burn::nn::loss::BinaryCrossEntropyLossConfig::new()
                .with_logits(true)
                .init(&device)
                .forward(logits, labels.clone().unsqueeze_dim(1)),
        };
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        let model = optim.step(lr, model, grads);
        let _: f32 = loss.into_scalar();
        model
    };
    for _ in 0..WARMUP {
        model = step(model);
    }
    let start = Instant::now();
    for _ in 0..STEPS {
        model = step(model);
    }
    let train_pairs_s = (BATCH * STEPS) as f64 / start.elapsed().as_secs_f64();

    let net = model.valid();
    let (a, b, _) = inputs(BATCH, &plain);
    for _ in 0..WARMUP {
        sync(net.forward(a.clone(), b.clone()));
    }
    let start = Instant::now();
    for _ in 0..STEPS {
        sync(net.forward(a.clone(), b.clone()));
    }
    let infer_pairs_s = (BATCH * STEPS) as f64 / start.elapsed().as_secs_f64();

    let (a1, b1, _) = inputs(1, &plain);
    for _ in 0..WARMUP * 5 {
        sync(net.forward(a1.clone(), b1.clone()));
    }
    let start = Instant::now();
    for _ in 0..LATENCY_RUNS {
        sync(net.forward(a1.clone(), b1.clone()));
    }
    let latency_b1_ms = start.elapsed().as_secs_f64() * 1e3 / LATENCY_RUNS as f64;
    eprintln!(
        "{architecture:>15} ({kind}): train {train_pairs_s:7.1} pairs/s, infer {infer_pairs_s:7.1} pairs/s, latency {latency_b1_ms:6.2} ms"
    );
    serde_json::json!({
        "train_pairs_s": train_pairs_s,
        "infer_pairs_s": infer_pairs_s,
        "latency_b1_ms": latency_b1_ms,
        "backend": kind.name(),
    })
}

fn main() {
    let mut args = std::env::args().skip(1);
    let out = args
        .next()
        .unwrap_or_else(|| "target/bench/sonarmatch.json".into());
    let kind: DeviceKind = args
        .next()
        .unwrap_or_else(|| "cpu".into())
        .parse()
        .expect("device: cpu, ndarray or wgpu");
    let mut results = serde_json::Map::new();
    for architecture in Architecture::ALL {
        results.insert(architecture.name().to_string(), bench(architecture, kind));
    }
    let text = serde_json::to_string_pretty(&results).expect("json");
    sonarmatch_core::io::write_bytes_atomic(std::path::Path::new(&out), text.as_bytes())
        .expect("write results");
}
