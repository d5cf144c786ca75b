//! A small interpreter for the decoded graph on candle (CPU, f32).
//!
//! Activations of rank 4 are TFLite NHWC tensors; they are held as NCHW candle tensors (the
//! layout of candle's convolutions) and turned back to NHWC where an operator's meaning
//! depends on the element order (RESHAPE, the outputs). Constants are folded at load time:
//! DENSIFY and DEQUANTIZE (float16 weights) run once, convolution filters are laid out for
//! candle once.
//!
//! The convolutions run on one of two [`ConvPath`]s. The default, [`ConvPath::Direct`], is
//! SAMe's own: a 1 x 1, stride-1 CONV_2D (82 to 90 % of the BlazePose models' multiply-adds)
//! is one matrix product on the NCHW planes, DEPTHWISE_CONV_2D a vectorizable loop over the
//! planes ([`depthwise`]), and bias and activation are applied in the same pass over the
//! output. [`ConvPath::Candle`], the baseline, runs every convolution on candle's generic
//! `conv2d` (depthwise as a grouped convolution) with bias and activation as tensor ops.

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor};

use super::TfliteError;
use super::densify::densify;
use super::graph::{Activation, ElementType, Graph, Op, Padding, Window};

/// Which kernels run the convolutions (see the module documentation). Both are
/// deterministic. The 1 x 1 products and the bias and activation are bit-identical on both;
/// the depthwise sums differ in the last bits (candle's gemm fuses multiply-adds).
/// [`ConvPath::Direct`] is faster.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ConvPath {
    /// 1 x 1 stride-1 CONV_2D as one matrix product, DEPTHWISE_CONV_2D on a direct loop,
    /// bias and activation fused into one pass; other CONV_2D kernels on candle's `conv2d`.
    #[default]
    Direct,
    /// Every convolution on candle's generic `conv2d` (depthwise: `groups` = channels), bias
    /// and activation as separate tensor operations: the baseline of the benches.
    Candle,
}

/// One model output: its name, NHWC shape and values.
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    pub name: String,
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

#[derive(Debug, Clone)]
enum Value {
    /// A rank-4 NHWC tensor stored as NCHW.
    Nchw(Tensor),
    /// A tensor in its TFLite layout.
    Plain(Tensor),
}

fn nhwc_to_nchw(t: &Tensor) -> candle_core::Result<Tensor> {
    let r = t.rank();
    let t = if r < 4 {
        let mut shape = vec![1; 4 - r];
        shape.extend_from_slice(t.dims());
        t.reshape(shape)?
    } else {
        t.clone()
    };
    t.permute((0, 3, 1, 2))?.contiguous()
}

impl Value {
    fn nchw(&self) -> candle_core::Result<Tensor> {
        match self {
            Value::Nchw(t) => Ok(t.clone()),
            Value::Plain(t) => nhwc_to_nchw(t),
        }
    }

    fn plain(&self) -> candle_core::Result<Tensor> {
        match self {
            Value::Nchw(t) => t.permute((0, 2, 3, 1))?.contiguous(),
            Value::Plain(t) => Ok(t.clone()),
        }
    }

    fn rank(&self) -> usize {
        match self {
            Value::Nchw(_) => 4,
            Value::Plain(t) => t.rank(),
        }
    }
}

/// A loaded model, ready to run.
#[derive(Debug)]
pub struct Interpreter {
    graph: Graph,
    /// Float constants (after DENSIFY and DEQUANTIZE), TFLite layout.
    consts: HashMap<usize, Tensor>,
    /// Integer constants (pad amounts, sizes).
    ints: HashMap<usize, Vec<i64>>,
    /// CONV_2D filters laid out OIHW for candle, and depthwise filters as candle's grouped
    /// `C x 1 x kh x kw` (the baseline path).
    conv: HashMap<usize, Tensor>,
    /// 1 x 1 CONV_2D filters as `O x C` matrices (the direct path).
    pointwise: HashMap<usize, Tensor>,
    /// Depthwise filters as `kh x kw x C` floats (TFLite's layout without the leading 1).
    taps: HashMap<usize, Vec<f32>>,
    /// Convolution biases as floats (the direct path's fused bias).
    biases: HashMap<usize, Vec<f32>>,
    /// The kernels the convolutions run on.
    path: ConvPath,
    /// Nodes left to run per frame.
    plan: Vec<usize>,
    device: Device,
}

fn run_err(node: usize, op: &Op) -> impl Fn(candle_core::Error) -> TfliteError + '_ {
    move |e| TfliteError::Run {
        node,
        op: op.name(),
        reason: e.to_string(),
    }
}

impl Interpreter {
    /// Prepares `graph`: checks that its input is one float tensor, folds its constants.
    pub fn new(graph: Graph) -> Result<Self, TfliteError> {
        let device = Device::Cpu;
        let mut consts = HashMap::new();
        let mut ints = HashMap::new();
        let mut raw_f16: HashMap<usize, Tensor> = HashMap::new();
        for (i, t) in graph.tensors.iter().enumerate() {
            let Some(data) = &t.data else { continue };
            if t.sparsity.is_some() {
                continue;
            }
            let load = |dtype| {
                Tensor::from_raw_buffer(data, dtype, &t.shape, &device)
                    .map_err(|e| TfliteError::Invalid(format!("constant `{}`: {e}", t.name)))
            };
            match t.dtype {
                ElementType::F32 => {
                    consts.insert(i, load(DType::F32)?);
                }
                ElementType::F16 => {
                    raw_f16.insert(i, load(DType::F16)?);
                }
                ElementType::I32 => {
                    let v = data
                        .chunks_exact(4)
                        .map(|c| i64::from(i32::from_le_bytes([c[0], c[1], c[2], c[3]])))
                        .collect();
                    ints.insert(i, v);
                }
            }
        }
        let mut plan = Vec::new();
        for (n, node) in graph.nodes.iter().enumerate() {
            let out = &graph.tensors[node.output];
            match &node.op {
                Op::Densify { input } => {
                    let t = &graph.tensors[*input];
                    let (Some(sp), Some(data)) = (&t.sparsity, &t.data) else {
                        return Err(TfliteError::Invalid(format!(
                            "node {n}: DENSIFY of `{}`, which is not a sparse constant",
                            t.name
                        )));
                    };
                    let dense = densify(&t.name, &out.shape, t.dtype.size(), sp, data)?;
                    let dtype = match t.dtype {
                        ElementType::F16 => DType::F16,
                        ElementType::F32 => DType::F32,
                        ElementType::I32 => {
                            return Err(TfliteError::Invalid(format!(
                                "node {n}: DENSIFY of integer `{}`",
                                t.name
                            )));
                        }
                    };
                    let d = Tensor::from_raw_buffer(&dense, dtype, &out.shape, &device)
                        .map_err(run_err(n, &node.op))?;
                    match dtype {
                        DType::F16 => raw_f16.insert(node.output, d),
                        _ => consts.insert(node.output, d),
                    };
                }
                Op::Dequantize { input }
                    if raw_f16.contains_key(input) || consts.contains_key(input) =>
                {
                    let src = raw_f16.get(input).or_else(|| consts.get(input));
                    if let Some(src) = src {
                        let f = src.to_dtype(DType::F32).map_err(run_err(n, &node.op))?;
                        consts.insert(node.output, f);
                    }
                }
                _ => plan.push(n),
            }
        }
        let mut conv = HashMap::new();
        let mut pointwise = HashMap::new();
        let mut taps = HashMap::new();
        let mut biases = HashMap::new();
        for &n in &plan {
            let node = &graph.nodes[n];
            let filter_of = |f: &usize| {
                consts.get(f).ok_or_else(|| {
                    TfliteError::Invalid(format!("node {n}: filter is not a float constant"))
                })
            };
            let bias = match &node.op {
                Op::Conv2d { bias, .. } | Op::DepthwiseConv2d { bias, .. } => *bias,
                _ => None,
            };
            if let Some(b) = bias.and_then(|b| consts.get(&b).map(|t| (b, t))) {
                let v = b.1.flatten_all().and_then(|t| t.to_vec1::<f32>());
                biases.insert(b.0, v.map_err(run_err(n, &node.op))?);
            }
            match &node.op {
                Op::Conv2d { filter, .. } => {
                    let w = filter_of(filter)?;
                    if let [o, 1, 1, c] = *w.dims() {
                        let m = w.reshape((o, c)).and_then(|t| t.contiguous());
                        pointwise.insert(*filter, m.map_err(run_err(n, &node.op))?);
                    }
                    let w = w.permute((0, 3, 1, 2)).and_then(|t| t.contiguous());
                    conv.insert(*filter, w.map_err(run_err(n, &node.op))?);
                }
                Op::DepthwiseConv2d { filter, .. } => {
                    let w = filter_of(filter)?;
                    if w.rank() != 4 || w.dims()[0] != 1 {
                        return Err(TfliteError::Invalid(format!(
                            "node {n}: depthwise filter of shape {:?}",
                            w.dims()
                        )));
                    }
                    let v = w
                        .flatten_all()
                        .and_then(|t| t.to_vec1::<f32>())
                        .map_err(run_err(n, &node.op))?;
                    taps.insert(*filter, v);
                    let grouped = w.permute((3, 0, 1, 2)).and_then(|t| t.contiguous());
                    conv.insert(*filter, grouped.map_err(run_err(n, &node.op))?);
                }
                _ => {}
            }
        }
        match graph.inputs.as_slice() {
            [i] if graph.tensors[*i].dtype == ElementType::F32 => {}
            other => {
                return Err(TfliteError::Invalid(format!(
                    "the model has {} inputs; one float input is supported",
                    other.len()
                )));
            }
        }
        Ok(Interpreter {
            graph,
            consts,
            ints,
            conv,
            pointwise,
            taps,
            biases,
            path: ConvPath::default(),
            plan,
            device,
        })
    }

    /// The same model running its convolutions on `path`.
    pub fn with_conv_path(mut self, path: ConvPath) -> Self {
        self.path = path;
        self
    }

    /// The kernels the convolutions run on.
    pub fn conv_path(&self) -> ConvPath {
        self.path
    }

    /// The input's NHWC shape.
    pub fn input_shape(&self) -> &[usize] {
        let i = self.graph.inputs.first().copied().unwrap_or(0);
        &self.graph.tensors[i].shape
    }

    /// The graph (tensors and nodes).
    pub fn graph(&self) -> &Graph {
        &self.graph
    }

    /// Runs the model on `input` (NHWC, row-major, the input's shape) and returns every
    /// output in the model's order.
    pub fn run(&self, input: &[f32]) -> Result<Vec<Output>, TfliteError> {
        let shape = self.input_shape().to_vec();
        let expected: usize = shape.iter().product();
        if input.len() != expected {
            return Err(TfliteError::Input {
                found: input.len(),
                expected,
            });
        }
        let mut values: Vec<Option<Value>> = vec![None; self.graph.tensors.len()];
        let x = Tensor::from_slice(input, shape.as_slice(), &self.device).map_err(|e| {
            TfliteError::Run {
                node: 0,
                op: "input",
                reason: e.to_string(),
            }
        })?;
        values[self.graph.inputs[0]] = Some(Value::Plain(x));
        for &n in &self.plan {
            let node = &self.graph.nodes[n];
            let v = self.eval(n, &node.op, node.output, &values)?;
            values[node.output] = Some(v);
        }
        self.graph
            .outputs
            .iter()
            .map(|&o| {
                let info = &self.graph.tensors[o];
                let v = self.value(o, &values, 0, "output")?;
                let data = v
                    .plain()
                    .and_then(|t| t.flatten_all())
                    .and_then(|t| t.to_vec1::<f32>())
                    .map_err(|e| TfliteError::Run {
                        node: 0,
                        op: "output",
                        reason: e.to_string(),
                    })?;
                Ok(Output {
                    name: info.name.clone(),
                    shape: info.shape.clone(),
                    data,
                })
            })
            .collect()
    }

    fn value(
        &self,
        t: usize,
        values: &[Option<Value>],
        node: usize,
        op: &'static str,
    ) -> Result<Value, TfliteError> {
        if let Some(v) = &values[t] {
            return Ok(v.clone());
        }
        self.consts
            .get(&t)
            .map(|c| Value::Plain(c.clone()))
            .ok_or_else(|| TfliteError::Run {
                node,
                op,
                reason: format!("tensor `{}` has no value", self.graph.tensors[t].name),
            })
    }

    fn eval(
        &self,
        n: usize,
        op: &Op,
        output: usize,
        values: &[Option<Value>],
    ) -> Result<Value, TfliteError> {
        let err = run_err(n, op);
        let get = |t: usize| self.value(t, values, n, op.name());
        let ints = |t: usize| {
            self.ints.get(&t).ok_or_else(|| TfliteError::Run {
                node: n,
                op: op.name(),
                reason: "expects an integer constant".into(),
            })
        };
        let out_shape = &self.graph.tensors[output].shape;
        Ok(match op {
            Op::Conv2d {
                input,
                filter,
                bias,
                window,
            } => {
                let x = get(*input)?.nchw().map_err(&err)?;
                let unprepared = || TfliteError::Run {
                    node: n,
                    op: op.name(),
                    reason: "filter not prepared".into(),
                };
                let direct = match self.pointwise.get(filter) {
                    Some(m) if self.path == ConvPath::Direct && window.stride == [1, 1] => Some(m),
                    _ => None,
                };
                let y = match direct {
                    Some(m) => {
                        let b = self.bias_values(*bias, n, op)?;
                        pointwise(&x, m, b, window.activation).map_err(&err)?
                    }
                    None => {
                        let w = self.conv.get(filter).ok_or_else(unprepared)?;
                        let (_, _, kh, kw) = w.dims4().map_err(&err)?;
                        let y = conv2d(&x, w, window, [kh, kw], 1).map_err(&err)?;
                        self.bias_act(y, *bias, window.activation).map_err(&err)?
                    }
                };
                Value::Nchw(y)
            }
            Op::DepthwiseConv2d {
                input,
                filter,
                bias,
                window,
                multiplier,
            } => {
                let x = get(*input)?.nchw().map_err(&err)?;
                let kdims = &self.graph.tensors[*filter].shape;
                if kdims.len() != 4 {
                    return Err(TfliteError::Run {
                        node: n,
                        op: op.name(),
                        reason: format!("filter shape {kdims:?}"),
                    });
                }
                let taps = self.taps.get(filter).ok_or_else(|| TfliteError::Run {
                    node: n,
                    op: op.name(),
                    reason: "filter not prepared".into(),
                })?;
                let x = if *multiplier > 1 {
                    // Each input channel feeds `multiplier` consecutive output channels.
                    let (b, c, h, w) = x.dims4().map_err(&err)?;
                    x.unsqueeze(2)
                        .and_then(|t| t.broadcast_as((b, c, *multiplier, h, w)))
                        .and_then(|t| t.reshape((b, c * multiplier, h, w)))
                        .map_err(&err)?
                } else {
                    x
                };
                let k = [kdims[1], kdims[2]];
                let y = match self.path {
                    ConvPath::Direct => {
                        let b = self.bias_values(*bias, n, op)?;
                        depthwise(&x, taps, window, k, b, window.activation).map_err(&err)?
                    }
                    ConvPath::Candle => {
                        let w = self.conv.get(filter).ok_or_else(|| TfliteError::Run {
                            node: n,
                            op: op.name(),
                            reason: "filter not prepared".into(),
                        })?;
                        let groups = w.dims4().map_err(&err)?.0;
                        let y = conv2d(&x, w, window, k, groups).map_err(&err)?;
                        self.bias_act(y, *bias, window.activation).map_err(&err)?
                    }
                };
                Value::Nchw(y)
            }
            Op::MaxPool2d {
                input,
                window,
                filter,
            } => {
                let x = get(*input)?.nchw().map_err(&err)?;
                let (_, _, h, w) = x.dims4().map_err(&err)?;
                let [pt, pb] = same_pad(window.padding, h, filter[0], window.stride[0], 1);
                let [pl, pr] = same_pad(window.padding, w, filter[1], window.stride[1], 1);
                let x = pad_value(&x, [pt, pb, pl, pr], f32::NEG_INFINITY).map_err(&err)?;
                let y = x
                    .max_pool2d_with_stride(
                        (filter[0], filter[1]),
                        (window.stride[0], window.stride[1]),
                    )
                    .map_err(&err)?;
                Value::Nchw(activate(y, window.activation).map_err(&err)?)
            }
            Op::Add { a, b, activation } => {
                let (a, b) = (get(*a)?, get(*b)?);
                if a.rank() == 4 || b.rank() == 4 {
                    let y = a
                        .nchw()
                        .and_then(|a| b.nchw().and_then(|b| a.broadcast_add(&b)));
                    Value::Nchw(y.and_then(|y| activate(y, *activation)).map_err(&err)?)
                } else {
                    let y = a
                        .plain()
                        .and_then(|a| b.plain().and_then(|b| a.broadcast_add(&b)));
                    Value::Plain(y.and_then(|y| activate(y, *activation)).map_err(&err)?)
                }
            }
            Op::Pad { input, paddings } => {
                let x = get(*input)?;
                let p = ints(*paddings)?;
                let rank = x.rank();
                if p.len() != 2 * rank || p.iter().any(|v| *v < 0 || *v > 4096) {
                    return Err(TfliteError::Run {
                        node: n,
                        op: op.name(),
                        reason: format!("paddings {p:?} for rank {rank}"),
                    });
                }
                let p: Vec<usize> = p.iter().map(|v| *v as usize).collect();
                if rank == 4 {
                    let mut t = x.nchw().map_err(&err)?;
                    for (logical, physical) in [(0, 0), (1, 2), (2, 3), (3, 1)] {
                        t = t
                            .pad_with_zeros(physical, p[2 * logical], p[2 * logical + 1])
                            .map_err(&err)?;
                    }
                    Value::Nchw(t)
                } else {
                    let mut t = x.plain().map_err(&err)?;
                    for d in 0..rank {
                        t = t.pad_with_zeros(d, p[2 * d], p[2 * d + 1]).map_err(&err)?;
                    }
                    Value::Plain(t)
                }
            }
            Op::ResizeBilinear {
                input,
                size,
                align_corners,
                half_pixel_centers,
            } => {
                let x = get(*input)?.nchw().map_err(&err)?;
                let s = ints(*size)?;
                let [h, w] = s.as_slice() else {
                    return Err(TfliteError::Run {
                        node: n,
                        op: op.name(),
                        reason: format!("size {s:?}"),
                    });
                };
                if *align_corners == *half_pixel_centers {
                    return Err(TfliteError::Run {
                        node: n,
                        op: op.name(),
                        reason: "only one of align_corners and half_pixel_centers is supported"
                            .into(),
                    });
                }
                let y = x
                    .upsample_bilinear2d(*h as usize, *w as usize, *align_corners)
                    .map_err(&err)?;
                Value::Nchw(y)
            }
            Op::Reshape { input } => {
                let x = get(*input)?.plain().map_err(&err)?;
                Value::Plain(x.reshape(out_shape.as_slice()).map_err(&err)?)
            }
            Op::Logistic { input } => {
                let x = get(*input)?;
                let s = |t: Tensor| t.neg()?.exp()?.affine(1.0, 1.0)?.recip();
                match x {
                    Value::Nchw(t) => Value::Nchw(s(t).map_err(&err)?),
                    Value::Plain(t) => Value::Plain(s(t).map_err(&err)?),
                }
            }
            Op::Dequantize { input } => {
                let x = get(*input)?;
                Value::Plain(
                    x.plain()
                        .and_then(|t| t.to_dtype(DType::F32))
                        .map_err(&err)?,
                )
            }
            Op::Densify { .. } => {
                return Err(TfliteError::Run {
                    node: n,
                    op: op.name(),
                    reason: "DENSIFY of a non-constant".into(),
                });
            }
            Op::Concatenation {
                inputs,
                axis,
                activation,
            } => {
                let xs = inputs
                    .iter()
                    .map(|&i| get(i))
                    .collect::<Result<Vec<_>, _>>()?;
                let rank = out_shape.len();
                let axis = if *axis < 0 {
                    *axis + rank as i32
                } else {
                    *axis
                };
                if axis < 0 || axis as usize >= rank {
                    return Err(TfliteError::Run {
                        node: n,
                        op: op.name(),
                        reason: format!("axis {axis} for rank {rank}"),
                    });
                }
                let axis = axis as usize;
                if rank == 4 {
                    let ts = xs
                        .iter()
                        .map(Value::nchw)
                        .collect::<Result<Vec<_>, _>>()
                        .map_err(&err)?;
                    let physical = [0, 2, 3, 1][axis];
                    let y = Tensor::cat(&ts, physical).map_err(&err)?;
                    Value::Nchw(activate(y, *activation).map_err(&err)?)
                } else {
                    let ts = xs
                        .iter()
                        .map(Value::plain)
                        .collect::<Result<Vec<_>, _>>()
                        .map_err(&err)?;
                    let y = Tensor::cat(&ts, axis).map_err(&err)?;
                    Value::Plain(activate(y, *activation).map_err(&err)?)
                }
            }
            Op::DepthToSpace { input, block } => {
                let x = get(*input)?.nchw().map_err(&err)?;
                let (b, c, h, w) = x.dims4().map_err(&err)?;
                let k = *block;
                let c_out = c / (k * k);
                let y = x
                    .reshape((b, k, k, c_out, h, w))
                    .and_then(|t| t.permute((0, 3, 4, 1, 5, 2)))
                    .and_then(|t| t.contiguous())
                    .and_then(|t| t.reshape((b, c_out, h * k, w * k)))
                    .map_err(&err)?;
                Value::Nchw(y)
            }
        })
    }

    /// The float values of a convolution's bias (`None` without one).
    fn bias_values(
        &self,
        bias: Option<usize>,
        node: usize,
        op: &Op,
    ) -> Result<Option<&[f32]>, TfliteError> {
        bias.map(|b| {
            self.biases
                .get(&b)
                .map(Vec::as_slice)
                .ok_or_else(|| TfliteError::Run {
                    node,
                    op: op.name(),
                    reason: "bias is not a float constant".into(),
                })
        })
        .transpose()
    }

    fn bias_act(
        &self,
        y: Tensor,
        bias: Option<usize>,
        act: Activation,
    ) -> candle_core::Result<Tensor> {
        let y = match bias.and_then(|b| self.consts.get(&b)) {
            Some(b) => {
                let c = b.elem_count();
                y.broadcast_add(&b.reshape((1, c, 1, 1))?)?
            }
            None => y,
        };
        activate(y, act)
    }
}

/// `[before, after]` padding of one axis (TFLite's SAME: the extra pixel goes after).
fn same_pad(padding: Padding, size: usize, k: usize, stride: usize, dilation: usize) -> [usize; 2] {
    match padding {
        Padding::Valid => [0, 0],
        Padding::Same => {
            let out = size.div_ceil(stride);
            let span = (k - 1) * dilation + 1;
            let total = ((out - 1) * stride + span).saturating_sub(size);
            [total / 2, total - total / 2]
        }
    }
}

fn pad_value(x: &Tensor, [t, b, l, r]: [usize; 4], value: f32) -> candle_core::Result<Tensor> {
    if t + b + l + r == 0 {
        return Ok(x.clone());
    }
    if value == 0.0 {
        return x.pad_with_zeros(2, t, b)?.pad_with_zeros(3, l, r);
    }
    let (n, c, h, w) = x.dims4()?;
    let full = |hh, ww| Tensor::full(value, (n, c, hh, ww), x.device());
    let mut parts = Vec::new();
    if t > 0 {
        parts.push(full(t, w)?);
    }
    parts.push(x.clone());
    if b > 0 {
        parts.push(full(b, w)?);
    }
    let x = Tensor::cat(&parts, 2)?;
    let hh = h + t + b;
    let mut parts = Vec::new();
    if l > 0 {
        parts.push(full(hh, l)?);
    }
    parts.push(x);
    if r > 0 {
        parts.push(full(hh, r)?);
    }
    Tensor::cat(&parts, 3)
}

/// candle's `conv2d` with TFLite's padding (asymmetric SAME padding done beforehand).
fn conv2d(
    x: &Tensor,
    w: &Tensor,
    win: &Window,
    [kh, kw]: [usize; 2],
    groups: usize,
) -> candle_core::Result<Tensor> {
    let (_, _, h, wd) = x.dims4()?;
    if win.stride[0] != win.stride[1] || win.dilation[0] != win.dilation[1] {
        candle_core::bail!(
            "unequal strides or dilations {:?} {:?}",
            win.stride,
            win.dilation
        );
    }
    let [pt, pb] = same_pad(win.padding, h, kh, win.stride[0], win.dilation[0]);
    let [pl, pr] = same_pad(win.padding, wd, kw, win.stride[1], win.dilation[1]);
    let (x, p) = if pt == pb && pl == pr && pt == pl {
        (x.clone(), pt)
    } else {
        (pad_value(x, [pt, pb, pl, pr], 0.0)?, 0)
    };
    x.conv2d(w, p, win.stride[0], win.dilation[0], groups)
}

/// A 1 x 1, stride-1 convolution of the NCHW `x` with the `O x C` matrix `m`: per image one
/// matrix product `m · x[C, H·W]` (the one candle's `conv2d` makes for this case, so the sums
/// are the same), then `+ bias` and the activation in one pass over the output.
fn pointwise(
    x: &Tensor,
    m: &Tensor,
    bias: Option<&[f32]>,
    act: Activation,
) -> candle_core::Result<Tensor> {
    let (n, c, h, w) = x.dims4()?;
    let (o, cm) = m.dims2()?;
    if cm != c || bias.is_some_and(|b| b.len() != o) {
        candle_core::bail!(
            "1x1 filter {o}x{cm} (bias {:?}) for {c} channels",
            bias.map(<[f32]>::len)
        );
    }
    let x = x.contiguous()?;
    let mut out = Vec::with_capacity(n * o * h * w);
    for b in 0..n {
        let y = m.matmul(&x.get(b)?.reshape((c, h * w))?)?;
        out.extend(y.flatten_all()?.to_vec1::<f32>()?);
    }
    for plane in out.chunks_exact_mut(o * h * w) {
        bias_act_planes(plane, h * w, bias, act);
    }
    Tensor::from_vec(out, (n, o, h, w), x.device())
}

/// `+ bias[ch]` and the activation on the channel planes (`plane` values each) of one image,
/// the operations and order of candle's `broadcast_add`, `relu` / `clamp` (maximum, then
/// minimum) and `tanh`, so the result is bit-identical to the tensor-op path.
fn bias_act_planes(values: &mut [f32], plane: usize, bias: Option<&[f32]>, act: Activation) {
    let clamp = |v: f32, lo: f32, hi: f32| {
        let v = if v < lo { lo } else { v };
        if v > hi { hi } else { v }
    };
    for (ch, p) in values.chunks_exact_mut(plane).enumerate() {
        let b = bias.map(|b| b[ch]);
        for v in p.iter_mut() {
            if let Some(b) = b {
                *v += b;
            }
            *v = match act {
                Activation::None => *v,
                Activation::Relu => v.max(0.0),
                Activation::Relu6 => clamp(*v, 0.0, 6.0),
                Activation::ReluN1To1 => clamp(*v, -1.0, 1.0),
                Activation::Tanh => v.tanh(),
            };
        }
    }
}

/// Depthwise convolution on the contiguous NCHW values: each output channel is its input
/// channel correlated with its own `kh x kw` kernel (TFLite's SAME/VALID padding, strides,
/// dilations), taps accumulated in a fixed order, then `+ bias` and the activation. One
/// thread: splitting the planes over the two cores was slower on the shared 2-core machine.
fn depthwise(
    x: &Tensor,
    taps: &[f32],
    win: &Window,
    [kh, kw]: [usize; 2],
    bias: Option<&[f32]>,
    act: Activation,
) -> candle_core::Result<Tensor> {
    let (n, c, h, w) = x.dims4()?;
    if taps.len() != kh * kw * c || bias.is_some_and(|b| b.len() != c) {
        candle_core::bail!(
            "{} filter values (bias {:?}) for {kh}x{kw}x{c}",
            taps.len(),
            bias.map(<[f32]>::len)
        );
    }
    let xs = x.flatten_all()?.to_vec1::<f32>()?;
    let [sh, sw] = win.stride;
    let [dh, dw] = win.dilation;
    let [pt, pb] = same_pad(win.padding, h, kh, sh, dh);
    let [pl, pr] = same_pad(win.padding, w, kw, sw, dw);
    let (hp, wp) = (h + pt + pb, w + pl + pr);
    let (span_h, span_w) = ((kh - 1) * dh + 1, (kw - 1) * dw + 1);
    if hp < span_h || wp < span_w {
        candle_core::bail!("kernel {kh}x{kw} larger than the padded input {hp}x{wp}");
    }
    let ho = (hp - span_h) / sh + 1;
    let wo = (wp - span_w) / sw + 1;
    let mut out = vec![0f32; n * c * ho * wo];
    let run_plane = |plane: usize, dst: &mut [f32]| {
        let ch = plane % c;
        let src = &xs[plane * h * w..(plane + 1) * h * w];
        for i in 0..kh {
            for j in 0..kw {
                let wt = taps[(i * kw + j) * c + ch];
                // Only the columns that read inside the row: a tight loop the compiler
                // vectorizes; the per-output order of the taps stays (i, j) row-major.
                let shift = (j * dw) as isize - pl as isize;
                let cols = valid_columns(shift, sw, w, wo);
                if cols.is_empty() {
                    continue;
                }
                let first = (cols.start * sw).saturating_add_signed(shift);
                for (oy, drow) in dst.chunks_exact_mut(wo).enumerate() {
                    let iy = (oy * sh + i * dh) as isize - pt as isize;
                    if iy < 0 || iy >= h as isize {
                        continue;
                    }
                    let row = &src[iy as usize * w + first..(iy as usize + 1) * w];
                    let drow = &mut drow[cols.clone()];
                    if sw == 1 {
                        for (d, v) in drow.iter_mut().zip(row) {
                            *d += wt * v;
                        }
                    } else {
                        for (d, v) in drow.iter_mut().zip(row.iter().step_by(sw)) {
                            *d += wt * v;
                        }
                    }
                }
            }
        }
        bias_act_planes(dst, ho * wo, bias.map(|b| &b[ch..=ch]), act);
    };
    for (plane, dst) in out.chunks_exact_mut(ho * wo).enumerate() {
        run_plane(plane, dst);
    }
    Tensor::from_vec(out, (n, c, ho, wo), x.device())
}

/// The output columns `ox < wo` whose input column `ox · stride + shift` lies in `0..w`.
fn valid_columns(shift: isize, stride: usize, w: usize, wo: usize) -> std::ops::Range<usize> {
    let s = stride as isize;
    let lo = if shift >= 0 { 0 } else { (-shift + s - 1) / s };
    let last = w as isize - 1 - shift;
    let hi = if last < 0 {
        0
    } else {
        (last / s + 1).min(wo as isize)
    };
    lo as usize..hi.max(lo) as usize
}

fn activate(y: Tensor, act: Activation) -> candle_core::Result<Tensor> {
    match act {
        Activation::None => Ok(y),
        Activation::Relu => y.relu(),
        Activation::Relu6 => y.clamp(0f32, 6f32),
        Activation::ReluN1To1 => y.clamp(-1f32, 1f32),
        Activation::Tanh => y.tanh(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The depthwise kernel against candle's grouped `conv2d` on odd sizes, SAME and VALID
    /// padding, strides 1 and 2, dilation 2: the edge columns and rows are where the direct
    /// loop's ranges could go wrong.
    #[test]
    fn depthwise_matches_candle_grouped_conv() {
        for (c, h, w) in [(3, 7, 9), (8, 16, 15)] {
            depthwise_case(c, h, w);
        }
    }

    fn depthwise_case(c: usize, h: usize, w: usize) {
        let dev = Device::Cpu;
        let xs: Vec<f32> = (0..c * h * w)
            .map(|i| ((i * 37) % 23) as f32 - 11.0)
            .collect();
        let x = Tensor::from_vec(xs, (1, c, h, w), &dev).unwrap();
        for (padding, stride, dilation, k, activation) in [
            (Padding::Same, 1, 1, 3, Activation::None),
            (Padding::Same, 2, 1, 3, Activation::None),
            (Padding::Same, 2, 1, 5, Activation::None),
            (Padding::Valid, 2, 1, 3, Activation::None),
            (Padding::Same, 1, 2, 3, Activation::None),
            (Padding::Same, 2, 1, 5, Activation::Relu6),
        ] {
            let taps: Vec<f32> = (0..k * k * c)
                .map(|i| ((i * 13) % 7) as f32 - 3.0)
                .collect();
            let bias: Vec<f32> = (0..c).map(|i| i as f32 * 0.5 - 1.0).collect();
            let win = Window {
                padding,
                stride: [stride; 2],
                dilation: [dilation; 2],
                activation,
            };
            let ours = depthwise(&x, &taps, &win, [k, k], Some(&bias), win.activation).unwrap();
            let filter = Tensor::from_vec(taps, (1, k, k, c), &dev)
                .and_then(|t| t.permute((3, 0, 1, 2)))
                .and_then(|t| t.contiguous())
                .unwrap();
            let b = Tensor::from_vec(bias, (1, c, 1, 1), &dev).unwrap();
            let theirs = conv2d(&x, &filter, &win, [k, k], c)
                .and_then(|y| y.broadcast_add(&b))
                .and_then(|y| activate(y, win.activation))
                .unwrap();
            assert_eq!(
                ours.dims(),
                theirs.dims(),
                "{padding:?} {stride} {dilation} {k}"
            );
            let (a, b): (Vec<f32>, Vec<f32>) = (
                ours.flatten_all().unwrap().to_vec1().unwrap(),
                theirs.flatten_all().unwrap().to_vec1().unwrap(),
            );
            // Small integers: every sum is exact, whatever the order.
            assert_eq!(
                a, b,
                "{padding:?} stride {stride} dilation {dilation} kernel {k}"
            );
        }
    }

    #[test]
    fn valid_columns_stay_inside_the_row() {
        for (shift, stride, w, wo) in [(-2, 1, 9, 9), (-1, 2, 9, 5), (2, 1, 9, 9), (3, 2, 4, 4)] {
            let r = valid_columns(shift, stride, w, wo);
            for ox in 0..wo {
                let ix = (ox * stride) as isize + shift;
                assert_eq!(
                    r.contains(&ox),
                    ix >= 0 && ix < w as isize,
                    "{shift} {stride} {ox}"
                );
            }
        }
    }
}
