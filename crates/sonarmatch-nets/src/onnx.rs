//! ONNX export of the five networks, for inference outside sonarmatch (ONNX Runtime,
//! OpenCV's DNN module, TensorRT) on an AUV's onboard computer.
//!
//! The graph uses only Conv, Relu, MaxPool, Flatten, Gemm, Concat and Sigmoid (opset
//! [`OPSET`]; the descriptor network also ReduceSumSquare, Add, Sqrt, Div and Sub for its
//! normalisation and distance, a run scored mirrored also MatMul, Add and Mul, a network
//! with batch normalisation Mul and Add, its inference form, a central-surround network
//! MatMul for its fovea's crop and AveragePool for its surround, a siamese classifier
//! with `diff-product` pair features Sub, Abs and Mul) and has the
//! same interface for every network:
//!
//! - inputs `a` and `b`: `float32 [N, 1, 96, 96]`, grey values **0 to 255** as stored in a
//!   patch (the 1/255 scaling of training is folded into the first convolution's weights);
//!   `N` is a dynamic batch size;
//! - output `match_probability`: `float32 [N, 1]`, the probability that a and b show the
//!   same object, as `sonarmatch score` prints it.
//!
//! A class network's softmax over {no match, match} is exported as a sigmoid of the
//! difference of its two logits (`softmax(l)[1] = sigmoid(l1 - l0)`), folded into its
//! output layer, so that all networks end in one sigmoid. Dropout is the identity at
//! inference and is left out.
//!
//! A run that scores mirrored as well ([`TestViews::Mirrored`], the `best` preset) is
//! exported as it scores: the network once on `(a, b)` and once on both mirrored left to
//! right (a MatMul with the 96x96 exchange matrix, exact in float), the two probabilities
//! averaged (Add, Mul by 0.5); the weights are stored once. A run recorded in four views
//! ([`TestViews::MirroredBothOrders`]) also runs each of those with `a` and `b` swapped:
//! the mean of (a, b)'s and (b, a)'s probabilities for each view, then of the two views,
//! as `Mirrored(BothOrders(net))` scores.
//!
//! The ONNX protobuf is written by the small encoder below (ONNX's `onnx.proto`, the
//! fields this graph needs), so the export needs no protobuf dependency.

use burn::module::Param;
use burn::nn::conv::Conv2d;
use burn::nn::Linear;
use burn::prelude::*;

use crate::data::INPUT_SCALE;
use crate::model::{
    Architecture, Branch, ConvTower, Descriptor, MatchNet, PairFeatures, Siamese, TwoChannel,
    DISTANCE_SHARPNESS, NORM_EPSILON, POOL,
};
use crate::{Error, Result};
use sonarmatch_core::TestViews;

/// The ONNX operator set the graph is written for.
pub const OPSET: i64 = 13;
/// ONNX IR version 8 (ONNX 1.10 and later read it).
const IR_VERSION: i64 = 8;
/// The graph's input and output names.
pub const INPUT_A: &str = "a";
pub const INPUT_B: &str = "b";
pub const OUTPUT: &str = "match_probability";
/// The name of the dynamic batch dimension.
pub const BATCH_DIM: &str = "N";

/// A float tensor to store in the graph.
struct Initializer {
    name: String,
    dims: Vec<i64>,
    values: Vec<f32>,
}

/// One graph node.
struct Node {
    op: &'static str,
    inputs: Vec<String>,
    output: String,
    attributes: Vec<(&'static str, Attribute)>,
}

enum Attribute {
    Int(i64),
    Ints(Vec<i64>),
}

/// The graph under construction: nodes in order, each output named after its node.
#[derive(Default)]
struct Graph {
    nodes: Vec<Node>,
    initializers: Vec<Initializer>,
}

impl Graph {
    /// Adds a node and returns the name of its output.
    fn node(
        &mut self,
        op: &'static str,
        inputs: Vec<String>,
        attributes: Vec<(&'static str, Attribute)>,
    ) -> String {
        let output = format!("{}_{}", op.to_ascii_lowercase(), self.nodes.len());
        self.nodes.push(Node {
            op,
            inputs,
            output: output.clone(),
            attributes,
        });
        output
    }

    /// Stores a tensor under `name`, once: a second call with the name (the second
    /// siamese branch, the mirrored view's pass) reuses the first one's tensor, which holds
    /// the same weights.
    fn initializer(&mut self, name: String, dims: Vec<i64>, values: Vec<f32>) -> String {
        let stored = self.initializers.iter().find(|t| t.name == name);
        debug_assert!(
            stored.is_none_or(|t| t.dims == dims && t.values == values),
            "two different tensors named {name}"
        );
        if stored.is_none() {
            self.initializers.push(Initializer {
                name: name.clone(),
                dims,
                values,
            });
        }
        name
    }
}

fn values<const D: usize>(t: Tensor<D>, what: &str) -> Result<Vec<f32>> {
    t.into_data()
        .try_to_vec::<f32>()
        .map_err(|e| Error::Config(format!("cannot read the {what} weights: {e:?}")))
}

fn bias<const D: usize>(b: &Option<Param<Tensor<D>>>, len: usize, what: &str) -> Result<Vec<f32>> {
    match b {
        Some(b) => values(b.val(), what),
        None => Ok(vec![0.0; len]),
    }
}

/// The weights of a convolution as `(W [out, in, k, k], b [out])`, W multiplied by `scale`.
fn conv_weights(conv: &Conv2d, scale: f32, what: &str) -> Result<(Vec<i64>, Vec<f32>, Vec<f32>)> {
    let w = conv.weight.val();
    let dims: Vec<i64> = w.dims().iter().map(|&d| d as i64).collect();
    let mut wv = values(w, what)?;
    for v in &mut wv {
        *v *= scale;
    }
    let out = dims.first().copied().unwrap_or(0) as usize;
    Ok((dims, wv, bias(&conv.bias, out, what)?))
}

/// The weights of a linear layer as `(W [in, out], b [out])` (burn's layout, which is
/// Gemm's B without transposition).
fn linear_weights(linear: &Linear, what: &str) -> Result<(usize, usize, Vec<f32>, Vec<f32>)> {
    let w = linear.weight.val();
    let [inputs, outputs] = w.dims();
    Ok((
        inputs,
        outputs,
        values(w, what)?,
        bias(&linear.bias, outputs, what)?,
    ))
}

/// Emits the conv tower on `x`: Conv (valid, the stage's kernel) -> Relu -> MaxPool (2x2, stride 2) per
/// stage, with Mul -> Add after it where the stage normalises its batch, then Flatten. `input_scale` multiplies the first stage's weights.
fn tower(
    g: &mut Graph,
    t: &ConvTower,
    x: String,
    prefix: &str,
    input_scale: f32,
) -> Result<String> {
    let mut x = x;
    for (i, stage) in t.stages().iter().enumerate() {
        let scale = if i == 0 { input_scale } else { 1.0 };
        let what = format!("{prefix}conv{}", i + 1);
        let (dims, w, b) = conv_weights(stage.conv(), scale, &what)?;
        // [out, in, k, k]: the paper's 5x5, or the five-stage tower's 3x3.
        let (out, k) = (dims[0], dims[3]);
        let w = g.initializer(format!("{what}.weight"), dims, w);
        let b = g.initializer(format!("{what}.bias"), vec![out], b);
        x = g.node(
            "Conv",
            vec![x, w, b],
            vec![
                ("kernel_shape", Attribute::Ints(vec![k, k])),
                ("pads", Attribute::Ints(vec![0, 0, 0, 0])),
                ("strides", Attribute::Ints(vec![1, 1])),
            ],
        );
        x = g.node("Relu", vec![x], vec![]);
        let p = POOL as i64;
        x = g.node(
            "MaxPool",
            vec![x],
            vec![
                ("kernel_shape", Attribute::Ints(vec![p, p])),
                ("strides", Attribute::Ints(vec![p, p])),
            ],
        );
        if let Some(norm) = stage.norm() {
            // Batch normalisation at inference is one affine map a channel:
            // x * scale + shift, scale = gamma / sqrt(var + eps), shift = beta - mean * scale.
            let what = format!("{prefix}norm{}", i + 1);
            let gamma = values(norm.gamma.val(), &what)?;
            let beta = values(norm.beta.val(), &what)?;
            let mean = values(norm.running_mean.value(), &what)?;
            let var = values(norm.running_var.value(), &what)?;
            let eps = norm.epsilon as f32;
            let scale: Vec<f32> = gamma
                .iter()
                .zip(&var)
                .map(|(g, v)| g / (v + eps).sqrt())
                .collect();
            let shift: Vec<f32> = beta
                .iter()
                .zip(&mean)
                .zip(&scale)
                .map(|((b, m), s)| b - m * s)
                .collect();
            let dims = vec![1, scale.len() as i64, 1, 1];
            let scale = g.initializer(format!("{what}.scale"), dims.clone(), scale);
            let shift = g.initializer(format!("{what}.shift"), dims, shift);
            x = g.node("Mul", vec![x, scale], vec![]);
            x = g.node("Add", vec![x, shift], vec![]);
        }
    }
    Ok(g.node("Flatten", vec![x], vec![("axis", Attribute::Int(1))]))
}

/// Emits `x W + b` (Gemm) from `linear`'s weights, named `what`.
fn gemm(g: &mut Graph, linear: &Linear, x: String, what: &str) -> Result<String> {
    let (inputs, outputs, w, b) = linear_weights(linear, what)?;
    gemm_from(g, x, what, (inputs, outputs, w, b))
}

fn gemm_from(
    g: &mut Graph,
    x: String,
    what: &str,
    (inputs, outputs, w, b): (usize, usize, Vec<f32>, Vec<f32>),
) -> Result<String> {
    let w = g.initializer(
        format!("{what}.weight"),
        vec![inputs as i64, outputs as i64],
        w,
    );
    let b = g.initializer(format!("{what}.bias"), vec![outputs as i64], b);
    Ok(g.node("Gemm", vec![x, w, b], vec![]))
}

/// The output layer, ending in the match probability's logit `[N, 1]`: a score head as it
/// is, a class head as the difference of its match and no-match logits.
fn output_logit(g: &mut Graph, linear: &Linear, x: String, class: bool) -> Result<String> {
    let (inputs, outputs, w, b) = linear_weights(linear, "output")?;
    let folded = if class {
        if outputs != 2 {
            return Err(Error::Config(format!(
                "a class head has 2 outputs, this one {outputs}"
            )));
        }
        // Row-major [inputs, 2]: column 1 (match) minus column 0 (no match).
        let w: Vec<f32> = w.chunks_exact(2).map(|r| r[1] - r[0]).collect();
        (inputs, 1, w, vec![b[1] - b[0]])
    } else {
        (inputs, outputs, w, b)
    };
    gemm_from(g, x, "output", folded)
}

/// The graph's two inputs as one pass sees them: the names of `a` and `b`.
type Inputs<'a> = (&'a str, &'a str);

fn two_channel(g: &mut Graph, net: &TwoChannel, class: bool, (a, b): Inputs) -> Result<String> {
    let x = g.node(
        "Concat",
        vec![a.into(), b.into()],
        vec![("axis", Attribute::Int(1))],
    );
    let x = match net.surround() {
        None => tower(g, net.tower(), x, "", 1.0 / INPUT_SCALE)?,
        Some(stream) => {
            let centre = fovea(g, x.clone());
            let p = POOL as i64;
            let whole = g.node(
                "AveragePool",
                vec![x],
                vec![
                    ("kernel_shape", Attribute::Ints(vec![p, p])),
                    ("strides", Attribute::Ints(vec![p, p])),
                ],
            );
            let centre = tower(g, net.tower(), centre, "", 1.0 / INPUT_SCALE)?;
            let whole = tower(g, stream, whole, "surround.", 1.0 / INPUT_SCALE)?;
            g.node(
                "Concat",
                vec![centre, whole],
                vec![("axis", Attribute::Int(1))],
            )
        }
    };
    let x = gemm(g, net.fc1().linear(), x, "fc1")?;
    let x = g.node("Relu", vec![x], vec![]);
    let x = gemm(g, net.fc2().linear(), x, "fc2")?;
    let x = g.node("Relu", vec![x], vec![]);
    output_logit(g, net.output(), x, class)
}

/// The central half of `x: [N, C, 96, 96]` in both directions, `[N, C, 48, 48]` (the
/// central-surround network's fovea): `R x K` with `R` `[48, 96]` and `K` `[96, 48]`
/// picking rows and columns 24 to 71, as [`mirrored`] picks with a matrix.
fn fovea(g: &mut Graph, x: String) -> String {
    let side = crate::model::INPUT_SIZE;
    let (half, start) = (side / 2, side / 4);
    let mut rows = vec![0.0f32; half * side];
    let mut columns = vec![0.0f32; side * half];
    for i in 0..half {
        rows[i * side + start + i] = 1.0;
        columns[(start + i) * half + i] = 1.0;
    }
    let rows = g.initializer("fovea_rows".into(), vec![half as i64, side as i64], rows);
    let columns = g.initializer(
        "fovea_columns".into(),
        vec![side as i64, half as i64],
        columns,
    );
    let x = g.node("MatMul", vec![rows, x], vec![]);
    g.node("MatMul", vec![x, columns], vec![])
}

/// One branch on `input`, ending in the sigmoid (siamese) or in its linear output layer
/// (descriptor); a second call reuses the first call's weights (the same initializer
/// names, stored once), which is what makes the network siamese in the graph too.
fn branch(g: &mut Graph, b: &Branch, input: &str, sigmoid: bool) -> Result<String> {
    let x = tower(g, b.tower(), input.into(), "branch.", 1.0 / INPUT_SCALE)?;
    let x = gemm(g, b.fc1().linear(), x, "branch.fc1")?;
    let x = g.node("Relu", vec![x], vec![]);
    let x = gemm(g, b.output(), x, "branch.output")?;
    Ok(if sigmoid {
        g.node("Sigmoid", vec![x], vec![])
    } else {
        x
    })
}

fn siamese(g: &mut Graph, net: &Siamese, class: bool, (a, b): Inputs) -> Result<String> {
    let fa = branch(g, net.branch(), a, true)?;
    let fb = branch(g, net.branch(), b, true)?;
    let (first, second) = match net.pair_features() {
        PairFeatures::Concat => (fa, fb),
        PairFeatures::DiffProduct => {
            let diff = g.node("Sub", vec![fa.clone(), fb.clone()], vec![]);
            let diff = g.node("Abs", vec![diff], vec![]);
            (diff, g.node("Mul", vec![fa, fb], vec![]))
        }
    };
    let x = g.node(
        "Concat",
        vec![first, second],
        vec![("axis", Attribute::Int(1))],
    );
    let x = gemm(g, net.fc1().linear(), x, "fc1")?;
    let x = g.node("Relu", vec![x], vec![]);
    output_logit(g, net.output(), x, class)
}

/// `sqrt(sum(x^2 over axis 1) + eps)`, `[N, D]` -> `[N, 1]`, as `model::l2_normalise` and
/// `model::row_distance` compute it (the same epsilon).
fn row_norm(g: &mut Graph, x: String, eps: &str) -> String {
    let sq = g.node(
        "ReduceSumSquare",
        vec![x],
        vec![
            ("axes", Attribute::Ints(vec![1])),
            ("keepdims", Attribute::Int(1)),
        ],
    );
    let sq = g.node("Add", vec![sq, eps.into()], vec![]);
    g.node("Sqrt", vec![sq], vec![])
}

/// The descriptor network: both unit descriptors, their distance `d`, and the logit
/// `k (t - d)` of [`crate::model::distance_to_probability_at`] as a 1x1 Gemm, `t` the
/// run's decision distance.
fn descriptor(g: &mut Graph, net: &Descriptor, decision: f32, (a, b): Inputs) -> Result<String> {
    let eps = g.initializer("norm_epsilon".into(), vec![1], vec![NORM_EPSILON]);
    let mut unit = Vec::new();
    for input in [a, b] {
        let x = branch(g, net.branch(), input, false)?;
        let norm = row_norm(g, x.clone(), &eps);
        unit.push(g.node("Div", vec![x, norm], vec![]));
    }
    let diff = g.node("Sub", unit, vec![]);
    let d = row_norm(g, diff, &eps);
    let k = DISTANCE_SHARPNESS;
    gemm_from(
        g,
        d,
        "distance_to_logit",
        (1, 1, vec![-k], vec![k * decision]),
    )
}

/// The match probability of `net` on one view of the pair, `[N, 1]`.
fn probability(g: &mut Graph, net: &MatchNet, decision: f32, inputs: Inputs) -> Result<String> {
    let logit = match net {
        MatchNet::TwoChanClass(n) => two_channel(g, n, true, inputs)?,
        MatchNet::TwoChanScore(n) => two_channel(g, n, false, inputs)?,
        MatchNet::SiameseClass(n) => siamese(g, n, true, inputs)?,
        MatchNet::SiameseScore(n) => siamese(g, n, false, inputs)?,
        MatchNet::SiameseDescriptor(n) => descriptor(g, n, decision, inputs)?,
    };
    Ok(g.node("Sigmoid", vec![logit], vec![]))
}

/// `x` `[N, 1, H, W]` mirrored left to right: times the `W x W` exchange matrix (ones on
/// the anti-diagonal), so each output pixel is one input pixel times one plus zeros.
fn mirrored(g: &mut Graph, x: &str) -> String {
    let side = crate::model::INPUT_SIZE;
    let mut exchange = vec![0.0f32; side * side];
    for row in 0..side {
        exchange[row * side + (side - 1 - row)] = 1.0;
    }
    let exchange = g.initializer(
        "mirror_exchange".into(),
        vec![side as i64, side as i64],
        exchange,
    );
    g.node("MatMul", vec![x.into(), exchange], vec![])
}

/// The ONNX model of `net` (an `architecture` network), as protobuf bytes, scoring the
/// `views` its run records.
///
/// `decision` is the descriptor network's decision distance (the probability's one half);
/// the other networks do not use it.
pub fn export(
    net: &MatchNet,
    architecture: Architecture,
    decision: f32,
    views: TestViews,
) -> Result<Vec<u8>> {
    Ok(encode_model(&graph(net, decision, views)?, architecture))
}

/// The graph [`export`] encodes.
fn graph(net: &MatchNet, decision: f32, views: TestViews) -> Result<Graph> {
    let mut g = Graph::default();
    // The mean of two probabilities, as `sonarmatch_core`'s two-view scorers take it.
    let mean = |g: &mut Graph, p: String, q: String| {
        let sum = g.node("Add", vec![p, q], vec![]);
        let half = g.initializer("one_half".into(), vec![1], vec![0.5]);
        g.node("Mul", vec![sum, half], vec![])
    };
    // The pair in the order given, or in both orders (`BothOrders`: the mean of (a, b)'s
    // and (b, a)'s).
    let both_orders = views.both_orders();
    let ordered = |g: &mut Graph, a: &str, b: &str| -> Result<String> {
        let given = probability(g, net, decision, (a, b))?;
        if !both_orders {
            return Ok(given);
        }
        let swapped = probability(g, net, decision, (b, a))?;
        Ok(mean(g, given, swapped))
    };
    let plain = ordered(&mut g, INPUT_A, INPUT_B)?;
    if views.mirrors() {
        let (a, b) = (mirrored(&mut g, INPUT_A), mirrored(&mut g, INPUT_B));
        let flipped = ordered(&mut g, &a, &b)?;
        mean(&mut g, plain, flipped);
    }
    // The last node (the sigmoid, or the mean of the two views) writes the graph's output
    // under its documented name.
    if let Some(last) = g.nodes.last_mut() {
        last.output = OUTPUT.to_string();
    }
    Ok(g)
}

// ---- protobuf encoding (field numbers from onnx.proto) ----

/// Protobuf wire types.
const VARINT: u32 = 0;
const LEN: u32 = 2;
#[cfg(test)]
const FIXED32: u32 = 5;

#[derive(Default)]
struct Pb(Vec<u8>);

impl Pb {
    fn varint(&mut self, mut v: u64) {
        while v >= 0x80 {
            self.0.push((v as u8) | 0x80);
            v >>= 7;
        }
        self.0.push(v as u8);
    }
    fn key(&mut self, field: u32, wire: u32) {
        self.varint(u64::from(field << 3 | wire));
    }
    fn int(&mut self, field: u32, v: i64) {
        self.key(field, VARINT);
        // Negative int64 values are ten-byte two's complement varints.
        self.varint(v as u64);
    }
    fn bytes(&mut self, field: u32, b: &[u8]) {
        self.key(field, LEN);
        self.varint(b.len() as u64);
        self.0.extend_from_slice(b);
    }
    fn string(&mut self, field: u32, s: &str) {
        self.bytes(field, s.as_bytes());
    }
    fn message(&mut self, field: u32, m: Pb) {
        self.bytes(field, &m.0);
    }
    #[cfg(test)]
    fn float(&mut self, field: u32, v: f32) {
        self.key(field, FIXED32);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
}

/// TensorProto.DataType FLOAT.
const FLOAT: i64 = 1;
/// AttributeProto.AttributeType INT and INTS.
const ATTR_INT: i64 = 2;
const ATTR_INTS: i64 = 7;

fn tensor(t: &Initializer) -> Pb {
    let mut m = Pb::default();
    for &d in &t.dims {
        m.int(1, d);
    }
    m.int(2, FLOAT);
    m.string(8, &t.name);
    let raw: Vec<u8> = t.values.iter().flat_map(|v| v.to_le_bytes()).collect();
    m.bytes(9, &raw);
    m
}

fn attribute(name: &str, a: &Attribute) -> Pb {
    let mut m = Pb::default();
    m.string(1, name);
    match a {
        Attribute::Int(v) => {
            m.int(3, *v);
            m.int(20, ATTR_INT);
        }
        Attribute::Ints(vs) => {
            for &v in vs {
                m.int(8, v);
            }
            m.int(20, ATTR_INTS);
        }
    }
    m
}

fn node(n: &Node, index: usize) -> Pb {
    let mut m = Pb::default();
    for i in &n.inputs {
        m.string(1, i);
    }
    m.string(2, &n.output);
    m.string(3, &format!("{}{index}", n.op));
    m.string(4, n.op);
    for (name, a) in &n.attributes {
        m.message(5, attribute(name, a));
    }
    m
}

/// ValueInfoProto of a float tensor whose first dimension is [`BATCH_DIM`].
fn value_info(name: &str, rest: &[i64]) -> Pb {
    let mut shape = Pb::default();
    let mut batch = Pb::default();
    batch.string(2, BATCH_DIM);
    shape.message(1, batch);
    for &d in rest {
        let mut dim = Pb::default();
        dim.int(1, d);
        shape.message(1, dim);
    }
    let mut tensor_type = Pb::default();
    tensor_type.int(1, FLOAT);
    tensor_type.message(2, shape);
    let mut type_proto = Pb::default();
    type_proto.message(1, tensor_type);
    let mut m = Pb::default();
    m.string(1, name);
    m.message(2, type_proto);
    m
}

fn encode_model(g: &Graph, architecture: Architecture) -> Vec<u8> {
    let side = crate::model::INPUT_SIZE as i64;
    let mut graph = Pb::default();
    for (i, n) in g.nodes.iter().enumerate() {
        graph.message(1, node(n, i));
    }
    graph.string(2, architecture.name());
    for t in &g.initializers {
        graph.message(5, tensor(t));
    }
    graph.string(
        10,
        "sonarmatch matching network: inputs a, b float32 [N,1,96,96] with grey values 0-255; \
         output match_probability float32 [N,1]",
    );
    for name in [INPUT_A, INPUT_B] {
        graph.message(11, value_info(name, &[1, side, side]));
    }
    graph.message(12, value_info(OUTPUT, &[1]));

    let mut model = Pb::default();
    model.int(1, IR_VERSION);
    model.string(2, "sonarmatch");
    model.string(3, env!("CARGO_PKG_VERSION"));
    let mut opset = Pb::default();
    opset.string(1, "");
    opset.int(2, OPSET);
    model.message(8, opset);
    model.message(7, graph);
    model.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fovea_matrices_pick_rows_and_columns_24_to_71() {
        let mut g = Graph::default();
        fovea(&mut g, "x".into());
        let find = |name: &str| g.initializers.iter().find(|t| t.name == name);
        let (Some(rows), Some(columns)) = (find("fovea_rows"), find("fovea_columns")) else {
            panic!("both matrices are stored");
        };
        assert_eq!(
            (rows.dims.clone(), columns.dims.clone()),
            (vec![48, 96], vec![96, 48])
        );
        // R [48, 96] has its ones at (i, 24 + i), K [96, 48] at (24 + i, i): 48 each.
        let ones = |t: &Initializer| -> Vec<usize> {
            (0..t.values.len())
                .filter(|&i| t.values[i] == 1.0)
                .collect()
        };
        assert_eq!(
            ones(rows),
            (0..48).map(|i| i * 96 + 24 + i).collect::<Vec<_>>()
        );
        assert_eq!(
            ones(columns),
            (0..48).map(|i| (24 + i) * 48 + i).collect::<Vec<_>>()
        );
        assert_eq!(rows.values.iter().sum::<f32>(), 48.0);
        assert_eq!(columns.values.iter().sum::<f32>(), 48.0);
        // Rows first, then columns: R x, then (R x) K.
        let ops: Vec<_> = g.nodes.iter().map(|n| (n.op, n.inputs.clone())).collect();
        assert_eq!(
            ops[0],
            ("MatMul", vec!["fovea_rows".to_string(), "x".to_string()])
        );
        assert_eq!(ops[1].1[1], "fovea_columns");
    }

    #[test]
    fn a_four_view_export_adds_passes_not_weights() {
        let device = burn::tensor::Device::flex();
        let net = crate::model::ModelConfig::new(Architecture::TwoChanClass).init(&device);
        let size = |views| {
            export(&net, Architecture::TwoChanClass, 0.5, views)
                .unwrap()
                .len()
        };
        let (plain, mirrored, four) = (
            size(TestViews::Plain),
            size(TestViews::Mirrored),
            size(TestViews::MirroredBothOrders),
        );
        // The weights are most of the bytes and stored once: each view adds nodes (and
        // the mirror its exchange matrix, 96 x 96 floats), not another copy of them.
        assert!(plain < mirrored && mirrored < four);
        let exchange = 96 * 96 * 4;
        assert!(
            mirrored - plain < exchange + plain / 10,
            "{plain} {mirrored}"
        );
        assert!(four - mirrored < plain / 5, "{mirrored} {four}");
        // Four passes: each a sigmoid, after the concatenation of its two inputs in the
        // order of its view; the two mirrors; and three means (Mul by one half).
        let g = graph(&net, 0.5, TestViews::MirroredBothOrders).unwrap();
        let ops = |op: &str| g.nodes.iter().filter(|n| n.op == op).collect::<Vec<_>>();
        assert_eq!(ops("Sigmoid").len(), 4);
        let mirrors: Vec<String> = ops("MatMul").iter().map(|n| n.output.clone()).collect();
        assert_eq!(mirrors.len(), 2);
        let halves = ops("Mul");
        assert_eq!(halves.len(), 3);
        assert!(halves.iter().all(|n| n.inputs[1] == "one_half"));
        let concats: Vec<Vec<String>> = ops("Concat").iter().map(|n| n.inputs.clone()).collect();
        let (a, b, ma, mb) = (
            INPUT_A.to_string(),
            INPUT_B.to_string(),
            &mirrors[0],
            &mirrors[1],
        );
        assert_eq!(
            concats,
            [
                vec![a.clone(), b.clone()],
                vec![b, a],
                vec![ma.clone(), mb.clone()],
                vec![mb.clone(), ma.clone()]
            ]
        );
        assert_eq!(g.nodes.last().map(|n| n.output.as_str()), Some(OUTPUT));
    }

    #[test]
    fn a_mirrored_export_stores_the_weights_once_and_averages_two_passes() {
        let device = burn::tensor::Device::flex();
        let net = crate::model::ModelConfig::new(Architecture::SiameseDescriptor).init(&device);
        let graph = |views| {
            let mut g = Graph::default();
            let plain = probability(&mut g, &net, 0.5, (INPUT_A, INPUT_B)).unwrap();
            if views == TestViews::Mirrored {
                let (a, b) = (mirrored(&mut g, INPUT_A), mirrored(&mut g, INPUT_B));
                probability(&mut g, &net, 0.5, (&a, &b)).unwrap();
            }
            (g, plain)
        };
        let (plain, _) = graph(TestViews::Plain);
        let (both, _) = graph(TestViews::Mirrored);
        // One more tensor (the exchange matrix, stored once for both inputs); every
        // weight once.
        assert_eq!(both.initializers.len(), plain.initializers.len() + 1);
        // Twice the nodes, and the two MatMuls that mirror a and b.
        assert_eq!(both.nodes.len(), 2 * plain.nodes.len() + 2);
        let exchange = both
            .initializers
            .iter()
            .find(|t| t.name == "mirror_exchange")
            .unwrap();
        // Row r has its one in column 95 - r: x times it reverses every row of x.
        assert_eq!(exchange.values[95], 1.0);
        assert_eq!(exchange.values[96 + 94], 1.0);
        assert_eq!(exchange.values.iter().sum::<f32>(), 96.0);
        let bytes = export(
            &net,
            Architecture::SiameseDescriptor,
            0.5,
            TestViews::Mirrored,
        )
        .unwrap();
        assert!(
            bytes.len()
                > export(&net, Architecture::SiameseDescriptor, 0.5, TestViews::Plain)
                    .unwrap()
                    .len()
        );
    }

    #[test]
    fn varints_are_little_endian_base_128() {
        // 300 = 0b1_0010_1100: low seven bits 0101100 with the continuation bit, then 10.
        let mut p = Pb::default();
        p.varint(300);
        assert_eq!(p.0, [0xac, 0x02]);
        // Field 1, varint 150: the protobuf guide's example, 08 96 01.
        let mut p = Pb::default();
        p.int(1, 150);
        assert_eq!(p.0, [0x08, 0x96, 0x01]);
        // -1 as int64 takes ten bytes.
        let mut p = Pb::default();
        p.int(1, -1);
        assert_eq!(p.0.len(), 11);
        // Field 2, string "testing": 12 07 74 65 73 74 69 6e 67.
        let mut p = Pb::default();
        p.string(2, "testing");
        assert_eq!(p.0, [0x12, 0x07, b't', b'e', b's', b't', b'i', b'n', b'g']);
        let mut p = Pb::default();
        p.float(2, 1.0);
        assert_eq!(p.0, [0x15, 0x00, 0x00, 0x80, 0x3f]);
    }
}
