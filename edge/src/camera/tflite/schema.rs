//! The TFLite schema, trimmed to what the BlazePose models need, read into a [`Graph`].
//!
//! Field numbers follow `tensorflow/compiler/mlir/lite/schema/schema.fbs` (TensorFlow,
//! Apache-2.0; file identifier `TFL3`): a field's id is its position in its table, a union
//! field takes two ids (its type, then its value). Only the tables, fields and operators
//! below are read; anything else in a model is an [`TfliteError::UnsupportedOp`] or
//! [`TfliteError::UnsupportedType`].

use super::TfliteError;
use super::flatbuffer::{FlatbufferError, Table};
use super::graph::{
    Activation, ElementType, Graph, Node, Op, Padding, SparseDim, Sparsity, TensorInfo, Window,
};

// Model: version(0) operator_codes(1) subgraphs(2) description(3) buffers(4).
const MODEL_OPERATOR_CODES: usize = 1;
const MODEL_SUBGRAPHS: usize = 2;
const MODEL_BUFFERS: usize = 4;
// OperatorCode: deprecated_builtin_code(0) custom_code(1) version(2) builtin_code(3).
const OPCODE_DEPRECATED: usize = 0;
const OPCODE_CUSTOM: usize = 1;
const OPCODE_BUILTIN: usize = 3;
// SubGraph: tensors(0) inputs(1) outputs(2) operators(3) name(4).
const SUBGRAPH_TENSORS: usize = 0;
const SUBGRAPH_INPUTS: usize = 1;
const SUBGRAPH_OUTPUTS: usize = 2;
const SUBGRAPH_OPERATORS: usize = 3;
// Tensor: shape(0) type(1) buffer(2) name(3) quantization(4) is_variable(5) sparsity(6).
const TENSOR_SHAPE: usize = 0;
const TENSOR_TYPE: usize = 1;
const TENSOR_BUFFER: usize = 2;
const TENSOR_NAME: usize = 3;
const TENSOR_SPARSITY: usize = 6;
// Buffer: data(0) offset(1) size(2).
const BUFFER_DATA: usize = 0;
const BUFFER_OFFSET: usize = 1;
const BUFFER_SIZE: usize = 2;
// Operator: opcode_index(0) inputs(1) outputs(2) builtin_options_type(3) builtin_options(4).
const OPERATOR_OPCODE: usize = 0;
const OPERATOR_INPUTS: usize = 1;
const OPERATOR_OUTPUTS: usize = 2;
const OPERATOR_OPTIONS: usize = 4;
// SparsityParameters: traversal_order(0) block_map(1) dim_metadata(2).
// DimensionMetadata: format(0) dense_size(1) array_segments_type(2) array_segments(3)
// array_indices_type(4) array_indices(5). Int32Vector/Uint16Vector/Uint8Vector: values(0).

// BuiltinOperator codes.
const ADD: i32 = 0;
const CONCATENATION: i32 = 2;
const CONV_2D: i32 = 3;
const DEPTHWISE_CONV_2D: i32 = 4;
const DEPTH_TO_SPACE: i32 = 5;
const DEQUANTIZE: i32 = 6;
const LOGISTIC: i32 = 14;
const MAX_POOL_2D: i32 = 17;
const RESHAPE: i32 = 22;
const RESIZE_BILINEAR: i32 = 23;
const CUSTOM: i32 = 32;
const PAD: i32 = 34;
const DENSIFY: i32 = 124;

/// TFLite names of some builtin operators this interpreter does not run, for errors.
const OTHER_NAMES: &[(i32, &str)] = &[
    (1, "AVERAGE_POOL_2D"),
    (9, "FULLY_CONNECTED"),
    (18, "MUL"),
    (19, "RELU"),
    (21, "RELU6"),
    (25, "SOFTMAX"),
    (28, "TANH"),
    (39, "TRANSPOSE"),
    (40, "MEAN"),
    (41, "SUB"),
    (54, "PRELU"),
    (60, "PADV2"),
    (114, "QUANTIZE"),
    (117, "HARD_SWISH"),
];

/// Limit on one tensor's elements (the models' largest is 256 x 256 x 32).
const MAX_TENSOR_ELEMENTS: usize = 1 << 26;

fn fb(e: FlatbufferError) -> TfliteError {
    TfliteError::Flatbuffer(e)
}

fn invalid(what: impl Into<String>) -> TfliteError {
    TfliteError::Invalid(what.into())
}

/// Reads a `.tflite` file's bytes into a [`Graph`] (the first subgraph).
pub fn decode(buf: &[u8]) -> Result<Graph, TfliteError> {
    if buf.get(4..8) != Some(b"TFL3".as_slice()) {
        return Err(TfliteError::NotTflite);
    }
    let model = Table::root(buf).map_err(fb)?;
    let codes = model
        .vector(MODEL_OPERATOR_CODES, 4, "Model.operator_codes")
        .map_err(fb)?
        .ok_or_else(|| invalid("the model has no operator codes"))?;
    let mut opcodes = Vec::with_capacity(codes.len());
    for i in 0..codes.len() {
        let t = codes.table(i, "Model.operator_codes").map_err(fb)?;
        let deprecated = i32::from(
            t.u8(OPCODE_DEPRECATED, 0, "OperatorCode.deprecated_builtin_code")
                .map_err(fb)? as i8,
        );
        let builtin = t
            .i32(OPCODE_BUILTIN, 0, "OperatorCode.builtin_code")
            .map_err(fb)?;
        let code = deprecated.max(builtin);
        let custom = t
            .string(OPCODE_CUSTOM, "OperatorCode.custom_code")
            .map_err(fb)?
            .map(str::to_owned);
        opcodes.push((code, custom));
    }
    let subgraphs = model
        .vector(MODEL_SUBGRAPHS, 4, "Model.subgraphs")
        .map_err(fb)?
        .ok_or_else(|| invalid("the model has no subgraph"))?;
    if subgraphs.len() != 1 {
        return Err(invalid(format!(
            "the model has {} subgraphs; one is supported",
            subgraphs.len()
        )));
    }
    let sub = subgraphs.table(0, "Model.subgraphs").map_err(fb)?;
    let buffers = model
        .vector(MODEL_BUFFERS, 4, "Model.buffers")
        .map_err(fb)?
        .ok_or_else(|| invalid("the model has no buffers"))?;

    let tensor_vec = sub
        .vector(SUBGRAPH_TENSORS, 4, "SubGraph.tensors")
        .map_err(fb)?
        .ok_or_else(|| invalid("the subgraph has no tensors"))?;
    let mut tensors = Vec::with_capacity(tensor_vec.len());
    for i in 0..tensor_vec.len() {
        let t = tensor_vec.table(i, "SubGraph.tensors").map_err(fb)?;
        tensors.push(tensor(buf, &t, i, &buffers)?);
    }
    let index = |v: i32, what: &str| -> Result<usize, TfliteError> {
        usize::try_from(v)
            .ok()
            .filter(|i| *i < tensors.len())
            .ok_or_else(|| invalid(format!("{what}: tensor index {v} out of range")))
    };
    let inputs = sub
        .i32s(SUBGRAPH_INPUTS, "SubGraph.inputs")
        .map_err(fb)?
        .into_iter()
        .map(|v| index(v, "subgraph input"))
        .collect::<Result<Vec<_>, _>>()?;
    let outputs = sub
        .i32s(SUBGRAPH_OUTPUTS, "SubGraph.outputs")
        .map_err(fb)?
        .into_iter()
        .map(|v| index(v, "subgraph output"))
        .collect::<Result<Vec<_>, _>>()?;

    let ops = sub
        .vector(SUBGRAPH_OPERATORS, 4, "SubGraph.operators")
        .map_err(fb)?
        .ok_or_else(|| invalid("the subgraph has no operators"))?;
    let mut nodes = Vec::with_capacity(ops.len());
    for i in 0..ops.len() {
        let t = ops.table(i, "SubGraph.operators").map_err(fb)?;
        let opcode = t
            .u32(OPERATOR_OPCODE, 0, "Operator.opcode_index")
            .map_err(fb)? as usize;
        let (code, custom) = opcodes
            .get(opcode)
            .ok_or_else(|| invalid(format!("operator {i}: opcode index {opcode} out of range")))?;
        let ins = t
            .i32s(OPERATOR_INPUTS, "Operator.inputs")
            .map_err(fb)?
            .into_iter()
            // -1 marks an omitted optional input.
            .map(|v| (v >= 0).then(|| index(v, "operator input")).transpose())
            .collect::<Result<Vec<_>, _>>()?;
        let outs = t.i32s(OPERATOR_OUTPUTS, "Operator.outputs").map_err(fb)?;
        let [out] = outs.as_slice() else {
            return Err(invalid(format!(
                "operator {i}: {} outputs; one is supported",
                outs.len()
            )));
        };
        let options = t
            .table(OPERATOR_OPTIONS, "Operator.builtin_options")
            .map_err(fb)?;
        let op = operator(i, *code, custom.as_deref(), &ins, options)?;
        nodes.push(Node {
            op,
            output: index(*out, "operator output")?,
        });
    }
    Ok(Graph {
        tensors,
        nodes,
        inputs,
        outputs,
    })
}

fn tensor(
    file: &[u8],
    t: &Table<'_>,
    i: usize,
    buffers: &super::flatbuffer::Vector<'_>,
) -> Result<TensorInfo, TfliteError> {
    let name = t
        .string(TENSOR_NAME, "Tensor.name")
        .map_err(fb)?
        .unwrap_or("")
        .to_owned();
    let shape = t
        .i32s(TENSOR_SHAPE, "Tensor.shape")
        .map_err(fb)?
        .into_iter()
        .map(|d| usize::try_from(d).map_err(|_| invalid(format!("tensor `{name}`: dim {d}"))))
        .collect::<Result<Vec<_>, _>>()?;
    let elements = shape
        .iter()
        .try_fold(1usize, |a, d| a.checked_mul(*d))
        .filter(|n| *n <= MAX_TENSOR_ELEMENTS)
        .ok_or_else(|| invalid(format!("tensor `{name}`: shape {shape:?} too large")))?;
    let code = t.u8(TENSOR_TYPE, 0, "Tensor.type").map_err(fb)?;
    let dtype = match code {
        0 => ElementType::F32,
        1 => ElementType::F16,
        2 => ElementType::I32,
        other => {
            return Err(TfliteError::UnsupportedType {
                tensor: name,
                code: other,
            });
        }
    };
    let buffer = t.u32(TENSOR_BUFFER, 0, "Tensor.buffer").map_err(fb)? as usize;
    let data = if buffer == 0 {
        None
    } else {
        if buffer >= buffers.len() {
            return Err(invalid(format!(
                "tensor `{name}` (#{i}): buffer {buffer} out of range"
            )));
        }
        let b = buffers.table(buffer, "Model.buffers").map_err(fb)?;
        let inline = b.vector(BUFFER_DATA, 1, "Buffer.data").map_err(fb)?;
        let offset = b.u64(BUFFER_OFFSET, 0, "Buffer.offset").map_err(fb)?;
        match inline {
            Some(v) if v.len() > 0 => Some(v.bytes().to_vec()),
            _ if offset > 1 => {
                let size = b.u64(BUFFER_SIZE, 0, "Buffer.size").map_err(fb)?;
                let (o, s) = (offset as usize, size as usize);
                let bytes = o.checked_add(s).and_then(|end| file.get(o..end)).ok_or(
                    TfliteError::Flatbuffer(FlatbufferError {
                        offset: o,
                        what: "Buffer.offset/size",
                    }),
                )?;
                Some(bytes.to_vec())
            }
            _ => None,
        }
    };
    let sparsity = match t.table(TENSOR_SPARSITY, "Tensor.sparsity").map_err(fb)? {
        None => None,
        Some(s) => Some(sparsity(&s, &name)?),
    };
    if let (Some(d), None) = (&data, &sparsity) {
        if d.len() != elements * dtype.size() {
            return Err(invalid(format!(
                "tensor `{name}`: {} bytes of data for shape {shape:?}",
                d.len()
            )));
        }
    }
    Ok(TensorInfo {
        name,
        shape,
        dtype,
        data,
        sparsity,
    })
}

fn index_vector(
    t: &Table<'_>,
    type_id: usize,
    what: &'static str,
) -> Result<Vec<usize>, TfliteError> {
    let kind = t.u8(type_id, 0, what).map_err(fb)?;
    let Some(v) = t.table(type_id + 1, what).map_err(fb)? else {
        return Err(invalid(format!("{what}: missing")));
    };
    let (elem, read): (usize, fn(&[u8]) -> usize) = match kind {
        1 => (4, |c| {
            i32::from_le_bytes([c[0], c[1], c[2], c[3]]).max(0) as usize
        }),
        2 => (2, |c| usize::from(u16::from_le_bytes([c[0], c[1]]))),
        3 => (1, |c| usize::from(c[0])),
        other => return Err(invalid(format!("{what}: index vector type {other}"))),
    };
    let values = v.vector(0, elem, what).map_err(fb)?;
    Ok(values.map_or_else(Vec::new, |v| {
        v.bytes().chunks_exact(elem).map(read).collect()
    }))
}

fn sparsity(s: &Table<'_>, name: &str) -> Result<Sparsity, TfliteError> {
    let order = |v: Vec<i32>| {
        v.into_iter()
            .map(|d| {
                usize::try_from(d)
                    .map_err(|_| invalid(format!("tensor `{name}`: sparsity index {d}")))
            })
            .collect::<Result<Vec<_>, _>>()
    };
    let traversal_order = order(
        s.i32s(0, "SparsityParameters.traversal_order")
            .map_err(fb)?,
    )?;
    let block_map = order(s.i32s(1, "SparsityParameters.block_map").map_err(fb)?)?;
    let meta = s
        .vector(2, 4, "SparsityParameters.dim_metadata")
        .map_err(fb)?
        .ok_or_else(|| invalid(format!("tensor `{name}`: sparsity without dim_metadata")))?;
    let mut dims = Vec::with_capacity(meta.len());
    for i in 0..meta.len() {
        let d = meta
            .table(i, "SparsityParameters.dim_metadata")
            .map_err(fb)?;
        let format = d.u8(0, 0, "DimensionMetadata.format").map_err(fb)?;
        dims.push(match format {
            0 => {
                let size = d.i32(1, 0, "DimensionMetadata.dense_size").map_err(fb)?;
                SparseDim::Dense {
                    size: usize::try_from(size)
                        .map_err(|_| invalid(format!("tensor `{name}`: dense size {size}")))?,
                }
            }
            1 => SparseDim::Csr {
                segments: index_vector(&d, 2, "DimensionMetadata.array_segments")?,
                indices: index_vector(&d, 4, "DimensionMetadata.array_indices")?,
            },
            other => {
                return Err(invalid(format!(
                    "tensor `{name}`: dimension format {other}"
                )));
            }
        });
    }
    Ok(Sparsity {
        traversal_order,
        block_map,
        dims,
    })
}

fn activation(code: u8, node: usize) -> Result<Activation, TfliteError> {
    Ok(match code {
        0 => Activation::None,
        1 => Activation::Relu,
        2 => Activation::ReluN1To1,
        3 => Activation::Relu6,
        4 => Activation::Tanh,
        other => {
            return Err(invalid(format!(
                "operator {node}: fused activation {other} is not supported"
            )));
        }
    })
}

fn window(
    o: &Table<'_>,
    node: usize,
    [padding, stride_w, stride_h, act, dil_w, dil_h]: [Option<usize>; 6],
) -> Result<Window, TfliteError> {
    let get = |id: Option<usize>, default: i32, what: &'static str| -> Result<usize, TfliteError> {
        match id {
            None => Ok(default as usize),
            Some(id) => {
                let v = o.i32(id, default, what).map_err(fb)?;
                usize::try_from(v)
                    .ok()
                    .filter(|v| (1..=64).contains(v))
                    .ok_or_else(|| invalid(format!("operator {node}: {what} = {v}")))
            }
        }
    };
    let padding = match o.u8(padding.unwrap_or(0), 0, "padding").map_err(fb)? {
        0 => Padding::Same,
        1 => Padding::Valid,
        other => return Err(invalid(format!("operator {node}: padding {other}"))),
    };
    Ok(Window {
        padding,
        stride: [get(stride_h, 1, "stride_h")?, get(stride_w, 1, "stride_w")?],
        dilation: [get(dil_h, 1, "dilation_h")?, get(dil_w, 1, "dilation_w")?],
        activation: match act {
            Some(id) => activation(o.u8(id, 0, "fused_activation_function").map_err(fb)?, node)?,
            None => Activation::None,
        },
    })
}

fn operator(
    node: usize,
    code: i32,
    custom: Option<&str>,
    ins: &[Option<usize>],
    options: Option<Table<'_>>,
) -> Result<Op, TfliteError> {
    let name = || match code {
        CUSTOM => format!("CUSTOM({})", custom.unwrap_or("")),
        _ => OTHER_NAMES
            .iter()
            .find(|(c, _)| *c == code)
            .map_or_else(|| format!("BUILTIN_{code}"), |(_, n)| (*n).to_owned()),
    };
    let input = |k: usize| -> Result<usize, TfliteError> {
        ins.get(k)
            .copied()
            .flatten()
            .ok_or_else(|| invalid(format!("operator {node}: input {k} missing")))
    };
    let opts = || options.ok_or_else(|| invalid(format!("operator {node}: options missing")));
    Ok(match code {
        CONV_2D => Op::Conv2d {
            input: input(0)?,
            filter: input(1)?,
            bias: ins.get(2).copied().flatten(),
            window: window(
                &opts()?,
                node,
                [Some(0), Some(1), Some(2), Some(3), Some(4), Some(5)],
            )?,
        },
        DEPTHWISE_CONV_2D => {
            let o = opts()?;
            let multiplier = o.i32(3, 1, "depth_multiplier").map_err(fb)?;
            Op::DepthwiseConv2d {
                input: input(0)?,
                filter: input(1)?,
                bias: ins.get(2).copied().flatten(),
                window: window(
                    &o,
                    node,
                    [Some(0), Some(1), Some(2), Some(4), Some(5), Some(6)],
                )?,
                multiplier: usize::try_from(multiplier)
                    .ok()
                    .filter(|m| (1..=64).contains(m))
                    .ok_or_else(|| {
                        invalid(format!("operator {node}: depth multiplier {multiplier}"))
                    })?,
            }
        }
        MAX_POOL_2D => {
            let o = opts()?;
            let w = window(&o, node, [Some(0), Some(1), Some(2), Some(5), None, None])?;
            let f = |id: usize, what: &'static str| -> Result<usize, TfliteError> {
                let v = o.i32(id, 1, what).map_err(fb)?;
                usize::try_from(v)
                    .ok()
                    .filter(|v| (1..=64).contains(v))
                    .ok_or_else(|| invalid(format!("operator {node}: {what} = {v}")))
            };
            Op::MaxPool2d {
                input: input(0)?,
                window: w,
                filter: [f(4, "filter_height")?, f(3, "filter_width")?],
            }
        }
        ADD => Op::Add {
            a: input(0)?,
            b: input(1)?,
            activation: match options {
                Some(o) => activation(o.u8(0, 0, "fused_activation_function").map_err(fb)?, node)?,
                None => Activation::None,
            },
        },
        PAD => Op::Pad {
            input: input(0)?,
            paddings: input(1)?,
        },
        RESIZE_BILINEAR => {
            let (align_corners, half_pixel_centers) = match options {
                Some(o) => (
                    o.bool(2, "align_corners").map_err(fb)?,
                    o.bool(3, "half_pixel_centers").map_err(fb)?,
                ),
                None => (false, false),
            };
            Op::ResizeBilinear {
                input: input(0)?,
                size: input(1)?,
                align_corners,
                half_pixel_centers,
            }
        }
        RESHAPE => Op::Reshape { input: input(0)? },
        LOGISTIC => Op::Logistic { input: input(0)? },
        DEQUANTIZE => Op::Dequantize { input: input(0)? },
        DENSIFY => Op::Densify { input: input(0)? },
        CONCATENATION => {
            let o = opts()?;
            Op::Concatenation {
                inputs: (0..ins.len()).map(input).collect::<Result<_, _>>()?,
                axis: o.i32(0, 0, "axis").map_err(fb)?,
                activation: activation(o.u8(1, 0, "fused_activation_function").map_err(fb)?, node)?,
            }
        }
        DEPTH_TO_SPACE => {
            let block = opts()?.i32(0, 0, "block_size").map_err(fb)?;
            Op::DepthToSpace {
                input: input(0)?,
                block: usize::try_from(block)
                    .ok()
                    .filter(|b| (1..=16).contains(b))
                    .ok_or_else(|| invalid(format!("operator {node}: block size {block}")))?,
            }
        }
        _ => {
            return Err(TfliteError::UnsupportedOp { node, op: name() });
        }
    })
}
