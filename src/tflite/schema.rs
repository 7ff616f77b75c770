//! The subset of TensorFlow Lite's FlatBuffers schema (`tensorflow/lite/schema/schema.fbs`)
//! this interpreter reads, decoded into plain structs: Model, SubGraph, Tensor, Operator,
//! OperatorCode, Buffer, and the builtin options of the ops it runs. Field numbers are the
//! schema's declaration order (a union takes two: its type tag, then its table).

use super::flatbuffer::{bytes_at, FbError, FbResult, Table};

/// The file identifier at bytes 4..8 of every TFLite file.
pub const FILE_IDENTIFIER: &[u8; 4] = b"TFL3";

/// Builtin operator codes (schema.fbs `enum BuiltinOperator`) this crate names in code.
pub mod op {
    pub const ADD: i32 = 0;
    pub const CONCATENATION: i32 = 2;
    pub const CONV_2D: i32 = 3;
    pub const DEPTHWISE_CONV_2D: i32 = 4;
    pub const DEQUANTIZE: i32 = 6;
    pub const MAX_POOL_2D: i32 = 17;
    pub const RELU: i32 = 19;
    pub const RELU_N1_TO_1: i32 = 20;
    pub const RELU6: i32 = 21;
    pub const RESHAPE: i32 = 22;
    pub const CUSTOM: i32 = 32;
    pub const PAD: i32 = 34;
    pub const PRELU: i32 = 54;
}

/// The schema's name of builtin operator `code`, for messages.
pub fn op_name(code: i32) -> String {
    const NAMES: [&str; 100] = [
        "ADD",
        "AVERAGE_POOL_2D",
        "CONCATENATION",
        "CONV_2D",
        "DEPTHWISE_CONV_2D",
        "DEPTH_TO_SPACE",
        "DEQUANTIZE",
        "EMBEDDING_LOOKUP",
        "FLOOR",
        "FULLY_CONNECTED",
        "HASHTABLE_LOOKUP",
        "L2_NORMALIZATION",
        "L2_POOL_2D",
        "LOCAL_RESPONSE_NORMALIZATION",
        "LOGISTIC",
        "LSH_PROJECTION",
        "LSTM",
        "MAX_POOL_2D",
        "MUL",
        "RELU",
        "RELU_N1_TO_1",
        "RELU6",
        "RESHAPE",
        "RESIZE_BILINEAR",
        "RNN",
        "SOFTMAX",
        "SPACE_TO_DEPTH",
        "SVDF",
        "TANH",
        "CONCAT_EMBEDDINGS",
        "SKIP_GRAM",
        "CALL",
        "CUSTOM",
        "EMBEDDING_LOOKUP_SPARSE",
        "PAD",
        "UNIDIRECTIONAL_SEQUENCE_RNN",
        "GATHER",
        "BATCH_TO_SPACE_ND",
        "SPACE_TO_BATCH_ND",
        "TRANSPOSE",
        "MEAN",
        "SUB",
        "DIV",
        "SQUEEZE",
        "UNIDIRECTIONAL_SEQUENCE_LSTM",
        "STRIDED_SLICE",
        "BIDIRECTIONAL_SEQUENCE_RNN",
        "EXP",
        "TOPK_V2",
        "SPLIT",
        "LOG_SOFTMAX",
        "DELEGATE",
        "BIDIRECTIONAL_SEQUENCE_LSTM",
        "CAST",
        "PRELU",
        "MAXIMUM",
        "ARG_MAX",
        "MINIMUM",
        "LESS",
        "NEG",
        "PADV2",
        "GREATER",
        "GREATER_EQUAL",
        "LESS_EQUAL",
        "SELECT",
        "SLICE",
        "SIN",
        "TRANSPOSE_CONV",
        "SPARSE_TO_DENSE",
        "TILE",
        "EXPAND_DIMS",
        "EQUAL",
        "NOT_EQUAL",
        "LOG",
        "SUM",
        "SQRT",
        "RSQRT",
        "SHAPE",
        "POW",
        "ARG_MIN",
        "FAKE_QUANT",
        "REDUCE_PROD",
        "REDUCE_MAX",
        "PACK",
        "LOGICAL_OR",
        "ONE_HOT",
        "LOGICAL_AND",
        "LOGICAL_NOT",
        "UNPACK",
        "REDUCE_MIN",
        "FLOOR_DIV",
        "REDUCE_ANY",
        "SQUARE",
        "ZEROS_LIKE",
        "FILL",
        "FLOOR_MOD",
        "RANGE",
        "RESIZE_NEAREST_NEIGHBOR",
        "LEAKY_RELU",
        "SQUARED_DIFFERENCE",
    ];
    usize::try_from(code)
        .ok()
        .and_then(|i| NAMES.get(i))
        .map_or_else(|| format!("builtin operator {code}"), |s| s.to_string())
}

/// Tensor element types (schema.fbs `enum TensorType`) this interpreter can hold.
pub mod dtype {
    pub const FLOAT32: i8 = 0;
    pub const FLOAT16: i8 = 1;
    pub const INT32: i8 = 2;
    pub const INT64: i8 = 4;
}

/// The schema's name of tensor type `t`.
pub fn dtype_name(t: i8) -> String {
    const NAMES: [&str; 18] = [
        "FLOAT32",
        "FLOAT16",
        "INT32",
        "UINT8",
        "INT64",
        "STRING",
        "BOOL",
        "INT16",
        "COMPLEX64",
        "INT8",
        "FLOAT64",
        "COMPLEX128",
        "UINT64",
        "RESOURCE",
        "VARIANT",
        "UINT32",
        "UINT16",
        "INT4",
    ];
    usize::try_from(t)
        .ok()
        .and_then(|i| NAMES.get(i))
        .map_or_else(|| format!("tensor type {t}"), |s| s.to_string())
}

/// Padding of convolutions and pools (schema.fbs `enum Padding`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Padding {
    Same,
    Valid,
}

/// A fused activation (schema.fbs `enum ActivationFunctionType`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    None,
    Relu,
    ReluN1To1,
    Relu6,
    Tanh,
    SignBit,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvOptions {
    pub padding: Padding,
    pub stride_w: i32,
    pub stride_h: i32,
    pub activation: Activation,
    pub dilation_w: i32,
    pub dilation_h: i32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DepthwiseOptions {
    pub padding: Padding,
    pub stride_w: i32,
    pub stride_h: i32,
    pub depth_multiplier: i32,
    pub activation: Activation,
    pub dilation_w: i32,
    pub dilation_h: i32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PoolOptions {
    pub padding: Padding,
    pub stride_w: i32,
    pub stride_h: i32,
    pub filter_w: i32,
    pub filter_h: i32,
    pub activation: Activation,
}

/// An operator's builtin options, for the option tables this interpreter knows.
#[derive(Clone, Debug, PartialEq)]
pub enum Options {
    /// No options table.
    None,
    Conv2D(ConvOptions),
    DepthwiseConv2D(DepthwiseOptions),
    Pool2D(PoolOptions),
    Concatenation {
        axis: i32,
        activation: Activation,
    },
    Add {
        activation: Activation,
    },
    Reshape {
        new_shape: Option<Vec<i32>>,
    },
    /// An options table without fields this interpreter needs (PadOptions, DequantizeOptions)
    /// or one of a type it does not read; the number is the union's type tag.
    Other(u8),
}

/// `OperatorCode`: the builtin code (the larger of `deprecated_builtin_code` and
/// `builtin_code`, as TFLite's `GetBuiltinCode` reads it) and a custom op's name.
#[derive(Clone, Debug, PartialEq)]
pub struct OperatorCode {
    pub builtin: i32,
    pub custom: Option<String>,
    pub version: i32,
}

/// `Tensor`.
#[derive(Clone, Debug, PartialEq)]
pub struct TensorDef {
    pub shape: Vec<i32>,
    pub dtype: i8,
    pub buffer: u32,
    pub name: String,
    /// Whether it carries quantization scales (a quantized integer tensor).
    pub quantized: bool,
}

/// `Operator`.
#[derive(Clone, Debug, PartialEq)]
pub struct OperatorDef {
    pub opcode_index: u32,
    /// Tensor indices; -1 marks an omitted optional input.
    pub inputs: Vec<i32>,
    pub outputs: Vec<i32>,
    pub options: Options,
}

/// `SubGraph`.
#[derive(Clone, Debug, PartialEq)]
pub struct SubGraph {
    pub tensors: Vec<TensorDef>,
    pub inputs: Vec<i32>,
    pub outputs: Vec<i32>,
    pub operators: Vec<OperatorDef>,
    pub name: String,
}

/// `Model`, with each `Buffer` as the bytes of the file it holds.
#[derive(Clone, Debug)]
pub struct ModelDef<'a> {
    pub version: u32,
    pub description: String,
    pub operator_codes: Vec<OperatorCode>,
    pub subgraphs: Vec<SubGraph>,
    pub buffers: Vec<&'a [u8]>,
}

fn ctx<T>(r: FbResult<T>, what: impl FnOnce() -> String) -> FbResult<T> {
    r.map_err(|e| FbError(format!("{}: {}", what(), e.0)))
}

fn padding(v: i8) -> FbResult<Padding> {
    match v {
        0 => Ok(Padding::Same),
        1 => Ok(Padding::Valid),
        _ => Err(FbError(format!("unknown padding {v}"))),
    }
}

fn activation(v: i8) -> FbResult<Activation> {
    Ok(match v {
        0 => Activation::None,
        1 => Activation::Relu,
        2 => Activation::ReluN1To1,
        3 => Activation::Relu6,
        4 => Activation::Tanh,
        5 => Activation::SignBit,
        _ => return Err(FbError(format!("unknown fused activation {v}"))),
    })
}

/// BuiltinOptions union tags (schema.fbs `union BuiltinOptions`, 1-based).
mod tag {
    pub const CONV_2D: u8 = 1;
    pub const DEPTHWISE_CONV_2D: u8 = 2;
    pub const POOL_2D: u8 = 5;
    pub const CONCATENATION: u8 = 10;
    pub const ADD: u8 = 11;
    pub const RESHAPE: u8 = 17;
}

fn options(t: Table, tag: u8) -> FbResult<Options> {
    Ok(match tag {
        tag::CONV_2D => Options::Conv2D(ConvOptions {
            padding: padding(t.scalar(0, 0i8)?)?,
            stride_w: t.scalar(1, 0)?,
            stride_h: t.scalar(2, 0)?,
            activation: activation(t.scalar(3, 0i8)?)?,
            dilation_w: t.scalar(4, 1)?,
            dilation_h: t.scalar(5, 1)?,
        }),
        tag::DEPTHWISE_CONV_2D => Options::DepthwiseConv2D(DepthwiseOptions {
            padding: padding(t.scalar(0, 0i8)?)?,
            stride_w: t.scalar(1, 0)?,
            stride_h: t.scalar(2, 0)?,
            depth_multiplier: t.scalar(3, 0)?,
            activation: activation(t.scalar(4, 0i8)?)?,
            dilation_w: t.scalar(5, 1)?,
            dilation_h: t.scalar(6, 1)?,
        }),
        tag::POOL_2D => Options::Pool2D(PoolOptions {
            padding: padding(t.scalar(0, 0i8)?)?,
            stride_w: t.scalar(1, 0)?,
            stride_h: t.scalar(2, 0)?,
            filter_w: t.scalar(3, 0)?,
            filter_h: t.scalar(4, 0)?,
            activation: activation(t.scalar(5, 0i8)?)?,
        }),
        tag::CONCATENATION => Options::Concatenation {
            axis: t.scalar(0, 0)?,
            activation: activation(t.scalar(1, 0i8)?)?,
        },
        tag::ADD => Options::Add {
            activation: activation(t.scalar(0, 0i8)?)?,
        },
        tag::RESHAPE => Options::Reshape {
            new_shape: t.vector::<i32>(0)?.map(|v| v.to_vec()),
        },
        other => Options::Other(other),
    })
}

fn operator(t: Table) -> FbResult<OperatorDef> {
    let tag: u8 = t.scalar(3, 0)?;
    let options = match (tag, t.table(4)?) {
        (0, _) | (_, None) => Options::None,
        (tag, Some(o)) => ctx(options(o, tag), || "builtin options".into())?,
    };
    Ok(OperatorDef {
        opcode_index: t.scalar(0, 0)?,
        inputs: t.vec_or_empty(1)?,
        outputs: t.vec_or_empty(2)?,
        options,
    })
}

fn tensor(t: Table) -> FbResult<TensorDef> {
    let quantized = match t.table(4)? {
        Some(q) => q.vector::<f32>(2)?.is_some_and(|s| !s.is_empty()),
        None => false,
    };
    Ok(TensorDef {
        shape: t.vec_or_empty(0)?,
        dtype: t.scalar(1, 0)?,
        buffer: t.scalar(2, 0)?,
        name: t.string(3)?.unwrap_or_default(),
        quantized,
    })
}

fn subgraph(t: Table) -> FbResult<SubGraph> {
    let mut tensors = Vec::new();
    if let Some(ts) = t.tables(0)? {
        for i in 0..ts.len() {
            tensors.push(ctx(ts.get(i).and_then(tensor), || format!("tensor {i}"))?);
        }
    }
    let mut operators = Vec::new();
    if let Some(os) = t.tables(3)? {
        for i in 0..os.len() {
            operators.push(ctx(os.get(i).and_then(operator), || {
                format!("operator {i}")
            })?);
        }
    }
    Ok(SubGraph {
        tensors,
        inputs: t.vec_or_empty(1)?,
        outputs: t.vec_or_empty(2)?,
        operators,
        name: t.string(4)?.unwrap_or_default(),
    })
}

fn operator_code(t: Table) -> FbResult<OperatorCode> {
    let deprecated = t.scalar::<i8>(0, 0)? as i32;
    let builtin = t.scalar::<i32>(3, 0)?;
    Ok(OperatorCode {
        builtin: deprecated.max(builtin),
        custom: t.string(1)?,
        version: t.scalar(2, 1)?,
    })
}

/// The bytes `Buffer` `t` holds: its `data`, or for models over 2 GB the `offset`/`size` pair
/// that places them in the file (offset from the file's start; 0 or 1 means none).
fn buffer<'a>(t: Table<'a>, file: &'a [u8]) -> FbResult<&'a [u8]> {
    if let Some(d) = t.bytes(0)? {
        return Ok(d);
    }
    let offset: u64 = t.scalar(1, 0)?;
    let size: u64 = t.scalar(2, 0)?;
    if offset > 1 {
        let (o, s) = (usize::try_from(offset), usize::try_from(size));
        return match (o, s) {
            (Ok(o), Ok(s)) => bytes_at(file, o, s),
            _ => Err(FbError(format!("offset {offset} size {size} out of range"))),
        };
    }
    Ok(&[])
}

impl<'a> ModelDef<'a> {
    /// Decodes a whole `.tflite` file.
    pub fn parse(file: &'a [u8]) -> FbResult<ModelDef<'a>> {
        if file.len() < 8 {
            return Err(FbError(format!(
                "truncated: {} bytes is too short for a TFLite file",
                file.len()
            )));
        }
        if &file[4..8] != FILE_IDENTIFIER {
            return Err(FbError(
                "not a TFLite file (no \"TFL3\" identifier at byte 4)".into(),
            ));
        }
        let root = Table::root(file)?;
        let mut operator_codes = Vec::new();
        if let Some(cs) = root.tables(1)? {
            for i in 0..cs.len() {
                operator_codes.push(ctx(cs.get(i).and_then(operator_code), || {
                    format!("operator code {i}")
                })?);
            }
        }
        let mut subgraphs = Vec::new();
        if let Some(ss) = root.tables(2)? {
            for i in 0..ss.len() {
                subgraphs.push(ctx(ss.get(i).and_then(subgraph), || {
                    format!("subgraph {i}")
                })?);
            }
        }
        let mut buffers = Vec::new();
        if let Some(bs) = root.tables(4)? {
            for i in 0..bs.len() {
                buffers.push(ctx(bs.get(i).and_then(|b| buffer(b, file)), || {
                    format!("buffer {i}")
                })?);
            }
        }
        Ok(ModelDef {
            version: root.scalar(0, 0)?,
            description: root.string(3)?.unwrap_or_default(),
            operator_codes,
            subgraphs,
            buffers,
        })
    }
}
