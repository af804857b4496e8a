//! SIFT (Lowe 2004) as OpenCV's `cv::SIFT` computes it (its defaults: three layers an
//! octave, sigma 1.6, edge threshold 10, the first octave upsampled 2x), written here
//! for 96 x 96 patches: one thread a patch, the pyramid and every scratch buffer kept
//! per thread between patches, and the blurs, extremum search and transcendental
//! functions as loops the compiler vectorises.
//!
//! Every value is computed as kornia-imgproc's OpenCV-faithful SIFT computes it on x86
//! (which this crate used before), operation for operation in the same order, so the
//! keypoints and descriptors are bit for bit kornia's: the tests compare the two on
//! synthetic and real patches. kornia's, and so this, are not bit for bit OpenCV's (the
//! magnitude is a square root here, OpenCV composes estimates), but give OpenCV's
//! keypoint counts and AUC on the water-tank pairs to the third digit (BENCHMARKS.md).
//!
//! - [`scale_space`]: upsample, Gaussian layers, differences of Gaussians;
//! - [`extrema`]: the 26-neighbour extremum search and its quadratic refinement;
//! - [`orientation`]: one keypoint per dominant gradient direction;
//! - [`descriptor`]: the 4 x 4 x 8 histogram;
//! - [`samples`]: the gradient samples of a window, which those two take;
//! - [`fastmath`]: OpenCV's exponential and angle, and the magnitude.

mod descriptor;
mod extrema;
mod fastmath;
mod orientation;
mod samples;
mod scale_space;

use std::cell::RefCell;

use super::matching::Descriptors;
use crate::{Patch, Result, PATCH_SIZE};
use descriptor::DescriptorScratch;
use extrema::{ExtremaScratch, Extremum};
use orientation::Oriented;
use samples::Samples;
use scale_space::BlurScratch;

/// OpenCV's default contrast threshold (`contrastThreshold = 0.04`).
pub const DEFAULT_CONTRAST_THRESHOLD: f64 = 0.04;

/// Values in one descriptor: a 4 x 4 grid of 8-bin histograms.
pub const DESCRIPTOR_LEN: usize = descriptor::LEN;

/// Layers an octave (`nOctaveLayers`).
const LAYERS: usize = 3;
/// Gaussian layers an octave: two more than the layers searched, and one more for the
/// differences.
const GAUSSIANS: usize = LAYERS + 3;
/// Difference-of-Gaussian layers an octave.
const DOGS: usize = LAYERS + 2;
/// Pixels at the border of a layer where no extremum is searched (`SIFT_IMG_BORDER`).
const IMG_BORDER: usize = 5;
/// Blur the camera is assumed to have (`SIFT_INIT_SIGMA`).
const INIT_SIGMA: f32 = 0.5;
/// The pyramid stops before an octave narrower than this.
const MIN_OCTAVE_SIDE: usize = 16;

/// The detector's parameters: OpenCV's defaults but for the contrast threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Config {
    contrast: f64,
    edge: f64,
    sigma: f64,
}

impl Config {
    fn with_contrast(contrast: f64) -> Config {
        Config {
            contrast,
            edge: 10.0,
            sigma: 1.6,
        }
    }
}

/// One described keypoint in patch coordinates, as `cv::KeyPoint` has it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Keypoint {
    x: f32,
    y: f32,
    size: f32,
    /// Degrees, counter-clockwise.
    angle: f32,
    response: f32,
    /// OpenCV's packed octave (octave -1 is the upsampled one), layer and sub-layer.
    octave: i32,
}

/// Every buffer of one patch's pass, kept per thread between patches.
#[derive(Default)]
struct Workspace {
    /// The patch as grey values 0..255 (OpenCV's scale, not 0..1).
    pixels: Vec<f32>,
    upsampled: Vec<f32>,
    rows: Vec<f32>,
    tmp: Vec<f32>,
    /// `pyramid[octave][layer]`: kept whole, as descriptors are taken after the cut to
    /// the final keypoints.
    pyramid: Vec<Vec<Vec<f32>>>,
    dog: Vec<f32>,
    blur: BlurScratch,
    extrema: ExtremaScratch,
    orientation: Samples,
    descriptor: DescriptorScratch,
}

thread_local! {
    static WORKSPACE: RefCell<Workspace> = RefCell::new(Workspace::default());
}

/// The 128-d descriptors of one patch's keypoints, with the given contrast threshold.
pub(crate) fn describe(patch: &Patch, contrast_threshold: f64) -> Result<Descriptors> {
    let config = Config::with_contrast(contrast_threshold);
    let data = WORKSPACE.with(|ws| {
        let ws = &mut *ws.borrow_mut();
        let mut pixels = std::mem::take(&mut ws.pixels);
        pixels.clear();
        pixels.extend(patch.pixels().iter().map(|&p| f32::from(p)));
        let (_, data) = detect_and_describe(ws, &pixels, PATCH_SIZE, PATCH_SIZE, &config);
        ws.pixels = pixels;
        data
    });
    Ok(Descriptors::Float {
        dim: DESCRIPTOR_LEN,
        data,
    })
}

/// OpenCV's octave count for an upsampled base of side `side`: `round(log2 side - 2) + 1`.
fn octave_count(side: usize) -> usize {
    let v = (side as f64).ln() / std::f64::consts::LN_2 - 2.0;
    (v.round_ties_even() as i32 + 1).max(1) as usize
}

/// The incremental blur of each Gaussian layer from the one below (layer 0 has none).
fn layer_sigmas(sigma: f64) -> [f64; GAUSSIANS] {
    let k = 2f64.powf(1.0 / LAYERS as f64);
    let mut sigmas = [sigma; GAUSSIANS];
    for (i, s) in sigmas.iter_mut().enumerate().skip(1) {
        let previous = k.powf(i as f64 - 1.0) * sigma;
        let total = previous * k;
        *s = (total * total - previous * previous).sqrt();
    }
    sigmas
}

/// Detects, orients and describes the keypoints of a `w x h` image of grey values
/// 0..255 (each side at least 8, so that the 2x base is an octave): the keypoints in
/// OpenCV's final order (the tests compare them) and their descriptors, row-major.
fn detect_and_describe(
    ws: &mut Workspace,
    src: &[f32],
    w: usize,
    h: usize,
    config: &Config,
) -> (Vec<Keypoint>, Vec<f32>) {
    // Octave o's sides: the 2x base halved o times (each halving rounds down).
    let side = |octave: usize| ((2 * w) >> octave, (2 * h) >> octave);
    let (cw, ch) = side(0);
    let plane = cw * ch;
    // OpenCV's octave count, of which those at least MIN_OCTAVE_SIDE wide and high are
    // built and searched.
    let octaves = (0..octave_count(cw.min(ch)))
        .take_while(|&o| side(o).0 >= MIN_OCTAVE_SIDE && side(o).1 >= MIN_OCTAVE_SIDE)
        .count();
    if octaves == 0 {
        return (Vec::new(), Vec::new());
    }
    ws.upsampled.resize(plane, 0.0);
    ws.rows.resize(cw * h, 0.0);
    ws.tmp.resize(plane, 0.0);
    ws.dog.resize(DOGS * plane, 0.0);
    ws.pyramid.resize_with(octaves, Vec::new);
    for (o, layers) in ws.pyramid.iter_mut().enumerate() {
        let (ow, oh) = side(o);
        layers.resize_with(GAUSSIANS, Vec::new);
        for l in layers.iter_mut() {
            l.resize(ow * oh, 0.0);
        }
    }

    let sigma = config.sigma as f32;
    // The upsampled image counts as blurred by twice the camera's sigma.
    let base_sigma = f64::from(
        (sigma * sigma - INIT_SIGMA * INIT_SIGMA * 4.0)
            .max(0.01)
            .sqrt(),
    );
    let base_kernel =
        scale_space::gaussian_kernel(scale_space::kernel_size(base_sigma), base_sigma);
    let sigmas = layer_sigmas(config.sigma);
    let kernels: Vec<Vec<f32>> = sigmas[1..]
        .iter()
        .map(|&s| scale_space::gaussian_kernel(scale_space::kernel_size(s), s))
        .collect();

    scale_space::upsample_2x(src, w, h, &mut ws.upsampled, &mut ws.rows);
    scale_space::blur_rows(
        &ws.upsampled,
        &mut ws.tmp,
        cw,
        ch,
        &base_kernel,
        &mut ws.blur,
    );
    scale_space::blur_columns(
        &ws.tmp,
        &mut ws.pyramid[0][0],
        cw,
        ch,
        &base_kernel,
        None,
        &mut ws.blur,
    );

    let mut found: Vec<(Oriented, usize)> = Vec::new();
    let mut extrema: Vec<Extremum> = Vec::new();
    let mut oriented: Vec<Oriented> = Vec::new();
    for octave in 0..octaves {
        let (cw, ch) = side(octave);
        let p = cw * ch;
        let layers = &mut ws.pyramid[octave];
        for (i, kernel) in kernels.iter().enumerate().map(|(i, k)| (i + 1, k)) {
            scale_space::blur_rows(
                &layers[i - 1][..p],
                &mut ws.tmp[..p],
                cw,
                ch,
                kernel,
                &mut ws.blur,
            );
            let (below, above) = layers.split_at_mut(i);
            let dog = &mut ws.dog[(i - 1) * p..i * p];
            scale_space::blur_columns(
                &ws.tmp[..p],
                &mut above[0][..p],
                cw,
                ch,
                kernel,
                Some((&below[i - 1][..p], dog)),
                &mut ws.blur,
            );
        }
        extrema.clear();
        extrema::find(
            &ws.dog[..DOGS * p],
            cw,
            ch,
            octave,
            config,
            &mut ws.extrema,
            &mut extrema,
        );
        for e in &extrema {
            // In the Gaussian layer the refinement ended in (it can move to a neighbour).
            let gaussian = &layers[e.layer][..p];
            orientation::assign(gaussian, cw, ch, e, &mut ws.orientation, &mut oriented);
            found.extend(oriented.drain(..).map(|o| (o, octave)));
        }
        if octave + 1 < octaves {
            let (current, next) = ws.pyramid.split_at_mut(octave + 1);
            scale_space::halve(&current[octave][LAYERS][..p], cw, ch, &mut next[0][0]);
        }
    }

    // Back to the patch's pixels (octave -1 was upsampled 2x).
    let keypoints: Vec<Keypoint> = found
        .iter()
        .map(|(o, _)| {
            let packed = o.extremum.packed;
            Keypoint {
                x: o.extremum.x * 0.5,
                y: o.extremum.y * 0.5,
                size: o.extremum.size * 0.5,
                angle: o.angle,
                response: o.extremum.response,
                octave: (packed & !255) | ((packed - 1) & 255),
            }
        })
        .collect();
    let order = sorted_unique(&keypoints);
    let mut descriptors = vec![0.0f32; order.len() * descriptor::LEN];
    for (out, &i) in descriptors.chunks_exact_mut(descriptor::LEN).zip(&order) {
        let (o, octave) = found[i];
        let (gw, gh) = side(octave);
        let to_octave = 1.0 / (1u32 << octave) as f32;
        // The descriptor's rotation is clockwise.
        let angle = orientation::snap_full_turn(360.0 - o.angle);
        descriptor::describe(
            &ws.pyramid[octave][o.extremum.layer][..gw * gh],
            gw,
            gh,
            o.extremum.x * to_octave,
            o.extremum.y * to_octave,
            o.extremum.size * to_octave * 0.5,
            angle,
            &mut ws.descriptor,
            out,
        );
    }
    (order.iter().map(|&i| keypoints[i]).collect(), descriptors)
}

/// `KeyPointsFilter::removeDuplicatedSorted`: indices of the keypoints sorted by x and y
/// ascending, size descending, angle ascending, response and octave descending, without
/// those equal to their predecessor in position, size and angle.
fn sorted_unique(kps: &[Keypoint]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..kps.len()).collect();
    order.sort_by(|&a, &b| {
        let (p, q) = (&kps[a], &kps[b]);
        p.x.total_cmp(&q.x)
            .then(p.y.total_cmp(&q.y))
            .then(q.size.total_cmp(&p.size))
            .then(p.angle.total_cmp(&q.angle))
            .then(q.response.total_cmp(&p.response))
            .then(q.octave.cmp(&p.octave))
            .then(a.cmp(&b))
    });
    let same = |a: &Keypoint, b: &Keypoint| {
        a.x == b.x && a.y == b.y && a.size == b.size && a.angle == b.angle
    };
    let mut out: Vec<usize> = Vec::with_capacity(order.len());
    for i in order {
        if out.last().is_some_and(|&p| same(&kps[p], &kps[i])) {
            continue;
        }
        out.push(i);
    }
    out
}

#[cfg(test)]
mod tests;
