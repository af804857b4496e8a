//! Times the four networks for `bench/compare-pytorch.sh`: one full training step
//! (forward, backward, Adam) at batch 128, inference at batch 128, and latency at batch 1.
//!
//! `cargo run --release -p sonarmatch-nets --example bench_nets -- OUT.json [cpu|ndarray|wgpu] [NETWORK]`
//! Inputs are uniform random patches; thread count is rayon's (`RAYON_NUM_THREADS`).
//! NETWORK times one network only; `SONARMATCH_BENCH_LATENCY_RUNS=N` repeats the batch-1
//! measurement N times (default 200), long enough to profile it with `perf record`.
//! Also measures the machine's single-precision matrix-product rate on the same threads
//! (a 1024^3 product with `gemm`, the crate under the convolution kernels) and reports each
//! network's inference as a fraction of it. `SONARMATCH_REFERENCE_CONV=1` times burn's own
//! convolution, ReLU and pooling instead of the fused kernels (the "before").
//! `SONARMATCH_BENCH_BATCH_NORM=1` times the networks with batch normalisation after each
//! conv stage (`train --batch-norm`).

use std::time::Instant;

use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::tensor::Distribution;
use sonarmatch_nets::model::{Architecture, ModelConfig};
use sonarmatch_nets::training::{TrainingConfig, ADAM_EPSILON};
use sonarmatch_nets::DeviceKind;

/// The paper's batch size.
const BATCH: usize = 128;
/// Untimed repetitions first (allocator and thread-pool warm-up).
const WARMUP: usize = 2;
/// Timed training steps.
const STEPS: usize = 6;
/// Timed inference batches: more than training steps, since each is a third as long.
const INFER_STEPS: usize = 20;
/// Timed batch-1 forward passes (default): batch-1 times move by tens of percent from run
/// to run, so many of them.
const LATENCY_RUNS: usize = 200;
const SIZE: usize = sonarmatch_nets::model::INPUT_SIZE;

fn inputs(batch: usize, device: &Device) -> (Tensor<4>, Tensor<4>, Tensor<1, Int>) {
    let shape = [batch, 1, SIZE, SIZE];
    let a = Tensor::<4>::random(shape, Distribution::Uniform(0.0, 1.0), device);
    let b = Tensor::<4>::random(shape, Distribution::Uniform(0.0, 1.0), device);
    let labels: Vec<i64> = (0..batch as i64).map(|i| i % 2).collect();
    let labels = Tensor::<1, Int>::from_data(TensorData::new(labels, [batch]), device);
    (a, b, labels)
}

/// Side of the square matrices of the peak measurement.
const PEAK_N: usize = 1024;
/// Timed products per round of the peak measurement.
const PEAK_RUNS: usize = 10;
/// Rounds of the peak measurement; the fastest counts (a round of 40 ms can lose a third
/// of its rate to another process on a shared machine, and the peak is what the machine can
/// do, so the best round is the measurement).
const PEAK_ROUNDS: usize = 5;

/// GFLOP/s of an `n x n` single-precision product on rayon's threads: the machine's
/// practical ceiling for these kernels.
fn matmul_peak_gflops() -> f64 {
    let n = PEAK_N;
    let a = vec![1.0f32; n * n];
    let b = vec![0.5f32; n * n];
    let mut c = vec![0.0f32; n * n];
    let product = |c: &mut [f32]| unsafe {
        // SAFETY: three distinct n x n row-major buffers of exactly n * n elements.
        gemm::gemm(
            n,
            n,
            n,
            c.as_mut_ptr(),
            1,
            n as isize,
            false,
            a.as_ptr(),
            1,
            n as isize,
            b.as_ptr(),
            1,
            n as isize,
            0.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::Rayon(0),
        );
    };
    product(&mut c);
    let best = (0..PEAK_ROUNDS)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..PEAK_RUNS {
                product(&mut c);
            }
            start.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min);
    (2 * n * n * n * PEAK_RUNS) as f64 / best / 1e9
}

/// Multiply-adds x 2 of one forward pass on one pair: the four conv stages and the FC layers.
fn forward_flops(architecture: Architecture) -> f64 {
    use sonarmatch_nets::model::{
        BRANCH_FEATURES, BRANCH_FILTERS, DECISION_HIDDEN, FINAL_MAP, KERNEL, TWO_CHAN_FC,
        TWO_CHAN_FILTERS,
    };
    let tower = |channels_in: usize, filters: &[usize]| {
        let (mut c, mut side, mut flops) = (channels_in, SIZE, 0usize);
        for &f in filters {
            let out = side + 1 - KERNEL;
            flops += 2 * f * c * KERNEL * KERNEL * out * out;
            c = f;
            side = out / 2;
        }
        flops
    };
    let fc = |i: usize, o: usize| 2 * i * o;
    let outputs = architecture.head().outputs();
    let total = match architecture {
        Architecture::TwoChanClass | Architecture::TwoChanScore => {
            tower(2, &TWO_CHAN_FILTERS)
                + fc(TWO_CHAN_FILTERS[3] * FINAL_MAP * FINAL_MAP, TWO_CHAN_FC[0])
                + fc(TWO_CHAN_FC[0], TWO_CHAN_FC[1])
                + fc(TWO_CHAN_FC[1], outputs)
        }
        Architecture::SiameseClass | Architecture::SiameseScore => {
            let branch = tower(1, &BRANCH_FILTERS)
                + fc(BRANCH_FILTERS[3] * FINAL_MAP * FINAL_MAP, BRANCH_FEATURES)
                + fc(BRANCH_FEATURES, BRANCH_FEATURES);
            2 * branch + fc(2 * BRANCH_FEATURES, DECISION_HIDDEN) + fc(DECISION_HIDDEN, outputs)
        }
        // Two branches and a distance (a few hundred operations, left out).
        Architecture::SiameseDescriptor => {
            2 * (tower(1, &BRANCH_FILTERS)
                + fc(BRANCH_FILTERS[3] * FINAL_MAP * FINAL_MAP, BRANCH_FEATURES)
                + fc(BRANCH_FEATURES, BRANCH_FEATURES))
        }
    };
    total as f64
}

/// Batch-1 repetitions: [`LATENCY_RUNS`] unless `SONARMATCH_BENCH_LATENCY_RUNS` says more.
fn latency_runs() -> usize {
    std::env::var("SONARMATCH_BENCH_LATENCY_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&n| n > 0)
        .unwrap_or(LATENCY_RUNS)
}

/// Whether `SONARMATCH_BENCH_BATCH_NORM=1` asks for batch-normalised networks.
fn batch_norm() -> bool {
    std::env::var("SONARMATCH_BENCH_BATCH_NORM").is_ok_and(|v| v == "1")
}

fn sync(t: Tensor<2>) {
    // Reading the values back waits for any asynchronous backend (wgpu) to finish.
    let _ = t.into_data();
}

fn bench(architecture: Architecture, kind: DeviceKind, peak_gflops: f64) -> serde_json::Value {
    let device = kind.training_device().expect("device");
    let plain = kind.device().expect("device");
    device.seed(1);
    let config = ModelConfig::new(architecture).with_batch_norm(batch_norm());
    let mut model = config.init(&device);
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
        let loss = sonarmatch_nets::training::loss(
            architecture.head(),
            logits,
            labels.clone(),
            None,
            &device,
        );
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
    for _ in 0..INFER_STEPS {
        sync(net.forward(a.clone(), b.clone()));
    }
    let infer_pairs_s = (BATCH * INFER_STEPS) as f64 / start.elapsed().as_secs_f64();

    let (a1, b1, _) = inputs(1, &plain);
    for _ in 0..WARMUP * 5 {
        sync(net.forward(a1.clone(), b1.clone()));
    }
    let runs = latency_runs();
    let start = Instant::now();
    for _ in 0..runs {
        sync(net.forward(a1.clone(), b1.clone()));
    }
    let latency_b1_ms = start.elapsed().as_secs_f64() * 1e3 / runs as f64;
    let flops = forward_flops(architecture);
    let infer_gflops = infer_pairs_s * flops / 1e9;
    let peak_fraction = infer_gflops / peak_gflops;
    eprintln!(
        "{architecture:>15} ({kind}): train {train_pairs_s:7.1} pairs/s, infer {infer_pairs_s:7.1} pairs/s \
         ({infer_gflops:.0} GFLOP/s, {:.0}% of the matrix-product peak), latency {latency_b1_ms:6.2} ms",
        100.0 * peak_fraction
    );
    serde_json::json!({
        "train_pairs_s": train_pairs_s,
        "infer_pairs_s": infer_pairs_s,
        "latency_b1_ms": latency_b1_ms,
        "forward_mflop_per_pair": flops / 1e6,
        "infer_gflop_s": infer_gflops,
        "matmul_peak_gflop_s": peak_gflops,
        "infer_peak_fraction": peak_fraction,
        // Which forward convolution ran: the direct tile's instruction set, or im2col.
        "direct_conv": format!("{:?}", sonarmatch_nets::kernels::direct::isa()),
        // Which backward pass ran: the winners' (AVX2) or im2col's matrix products.
        "conv_backward": if sonarmatch_nets::kernels::winners::available() { "winners" } else { "im2col" },
        "batch_norm": batch_norm(),
        "backend": if sonarmatch_nets::kernels::is_fast(&kind.device().expect("device")) {
            format!("{} + sonarmatch kernels", kind.name())
        } else {
            kind.name().to_string()
        },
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
    let peak = matmul_peak_gflops();
    eprintln!(
        "matrix product {PEAK_N}^3 f32 on {} threads: {peak:.0} GFLOP/s",
        rayon::current_num_threads()
    );
    let only: Option<Architecture> = args.next().map(|name| {
        name.parse()
            .expect("network: two-chan-class, two-chan-score, ...")
    });
    let mut results = serde_json::Map::new();
    for architecture in Architecture::ALL
        .into_iter()
        .filter(|a| only.is_none_or(|o| o == *a))
    {
        results.insert(
            architecture.name().to_string(),
            bench(architecture, kind, peak),
        );
    }
    let text = serde_json::to_string_pretty(&results).expect("json");
    sonarmatch_core::io::write_bytes_atomic(std::path::Path::new(&out), text.as_bytes())
        .expect("write results");
}
