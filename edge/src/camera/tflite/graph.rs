//! The decoded TFLite graph: tensors, constant data and the operators this interpreter runs.

/// Element type of a tensor (TFLite `TensorType`; only the ones the models use).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ElementType {
    F32,
    F16,
    I32,
}

impl ElementType {
    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            ElementType::F32 | ElementType::I32 => 4,
            ElementType::F16 => 2,
        }
    }
}

/// A dimension's storage in a sparse tensor (TFLite `DimensionMetadata`).
#[derive(Debug, Clone, PartialEq)]
pub enum SparseDim {
    Dense {
        size: usize,
    },
    /// Compressed: `segments[i]..segments[i + 1]` are the stored positions of parent `i`,
    /// `indices[p]` the coordinate at position `p`.
    Csr {
        segments: Vec<usize>,
        indices: Vec<usize>,
    },
}

/// The sparse layout of a constant (TFLite `SparsityParameters`, the TACO format).
#[derive(Debug, Clone, PartialEq)]
pub struct Sparsity {
    pub traversal_order: Vec<usize>,
    pub block_map: Vec<usize>,
    pub dims: Vec<SparseDim>,
}

/// One tensor of the graph.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorInfo {
    pub name: String,
    /// Logical shape (TFLite's NHWC for images).
    pub shape: Vec<usize>,
    pub dtype: ElementType,
    /// Constant contents (little-endian elements), for weights.
    pub data: Option<Vec<u8>>,
    /// Sparse layout of `data`, for DENSIFY inputs.
    pub sparsity: Option<Sparsity>,
}

/// Padding of a convolution or pooling (TFLite `Padding`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Padding {
    Same,
    Valid,
}

/// A fused activation (TFLite `ActivationFunctionType`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activation {
    None,
    Relu,
    ReluN1To1,
    Relu6,
    Tanh,
}

/// Window options of a convolution or a pooling.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub padding: Padding,
    pub stride: [usize; 2],
    pub dilation: [usize; 2],
    pub activation: Activation,
}

/// The operators the interpreter runs, with their options and tensor indices.
#[derive(Debug, Clone, PartialEq)]
pub enum Op {
    Conv2d {
        input: usize,
        filter: usize,
        bias: Option<usize>,
        window: Window,
    },
    DepthwiseConv2d {
        input: usize,
        filter: usize,
        bias: Option<usize>,
        window: Window,
        multiplier: usize,
    },
    MaxPool2d {
        input: usize,
        window: Window,
        filter: [usize; 2],
    },
    Add {
        a: usize,
        b: usize,
        activation: Activation,
    },
    Pad {
        input: usize,
        paddings: usize,
    },
    ResizeBilinear {
        input: usize,
        size: usize,
        align_corners: bool,
        half_pixel_centers: bool,
    },
    Reshape {
        input: usize,
    },
    Logistic {
        input: usize,
    },
    Dequantize {
        input: usize,
    },
    Densify {
        input: usize,
    },
    Concatenation {
        inputs: Vec<usize>,
        axis: i32,
        activation: Activation,
    },
    DepthToSpace {
        input: usize,
        block: usize,
    },
}

impl Op {
    /// The TFLite name of the operator.
    pub fn name(&self) -> &'static str {
        match self {
            Op::Conv2d { .. } => "CONV_2D",
            Op::DepthwiseConv2d { .. } => "DEPTHWISE_CONV_2D",
            Op::MaxPool2d { .. } => "MAX_POOL_2D",
            Op::Add { .. } => "ADD",
            Op::Pad { .. } => "PAD",
            Op::ResizeBilinear { .. } => "RESIZE_BILINEAR",
            Op::Reshape { .. } => "RESHAPE",
            Op::Logistic { .. } => "LOGISTIC",
            Op::Dequantize { .. } => "DEQUANTIZE",
            Op::Densify { .. } => "DENSIFY",
            Op::Concatenation { .. } => "CONCATENATION",
            Op::DepthToSpace { .. } => "DEPTH_TO_SPACE",
        }
    }

    /// The tensors the operator reads.
    pub fn inputs(&self) -> Vec<usize> {
        match self {
            Op::Conv2d {
                input,
                filter,
                bias,
                ..
            }
            | Op::DepthwiseConv2d {
                input,
                filter,
                bias,
                ..
            } => [Some(*input), Some(*filter), *bias]
                .into_iter()
                .flatten()
                .collect(),
            Op::Add { a, b, .. } => vec![*a, *b],
            Op::Pad { input, paddings } => vec![*input, *paddings],
            Op::ResizeBilinear { input, size, .. } => vec![*input, *size],
            Op::Concatenation { inputs, .. } => inputs.clone(),
            Op::MaxPool2d { input, .. }
            | Op::Reshape { input }
            | Op::Logistic { input }
            | Op::Dequantize { input }
            | Op::Densify { input }
            | Op::DepthToSpace { input, .. } => vec![*input],
        }
    }
}

/// One node: an operator and its output tensor.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    pub op: Op,
    pub output: usize,
}

/// A decoded single-subgraph model.
#[derive(Debug, Clone, PartialEq)]
pub struct Graph {
    pub tensors: Vec<TensorInfo>,
    pub nodes: Vec<Node>,
    pub inputs: Vec<usize>,
    pub outputs: Vec<usize>,
}
