//! Making a `.tflite` file ready to run: decode the constant tensors (FLOAT16 widened to f32),
//! fold DEQUANTIZE of constant weights away, give each op its kernel (convolution weights
//! packed once) and its output shape, checked against the shape the file declares, fold a
//! standalone RELU into the op before it, and note after which op each intermediate tensor is
//! no longer needed. Whatever the file holds, the result is a plan or a message, never a panic.

use super::conv::{Conv2d, Depthwise, Window};
use super::model::Port;
use super::ops;
use super::schema::{self, dtype, op, ModelDef, Options, Padding, TensorDef};

/// The most elements one tensor may have (1 GiB of f32): a corrupt shape is an error, not an
/// allocation that takes the machine down.
const MAX_ELEMENTS: usize = 1 << 28;

/// What one op computes, its weights and options baked in.
#[derive(Debug)]
pub(super) enum Kernel {
    Conv(Conv2d),
    Depthwise(Depthwise),
    MaxPool(Window, (f32, f32)),
    Add((f32, f32)),
    Prelu,
    Clamp(f32, f32),
    Pad(Vec<(usize, usize)>),
    Reshape,
    Concat(usize),
}

/// One op to run: its kernel, its runtime input tensors, its output, and the tensors whose
/// last use it is.
#[derive(Debug)]
pub(super) struct Step {
    pub(super) kernel: Kernel,
    pub(super) inputs: Vec<usize>,
    pub(super) output: usize,
    pub(super) free: Vec<usize>,
}

/// A graph ready to run: what [`super::Model`] holds besides its path.
#[derive(Debug)]
pub(super) struct Graph {
    pub(super) description: String,
    /// The op of every operator of the file, in order.
    pub(super) ops: Vec<String>,
    pub(super) inputs: Vec<Port>,
    pub(super) outputs: Vec<Port>,
    pub(super) input_ids: Vec<usize>,
    pub(super) output_ids: Vec<usize>,
    /// Shape of every tensor the graph computes or reads (empty for unused ones).
    pub(super) shapes: Vec<Vec<usize>>,
    /// f32 constants (FLOAT32 buffers, FLOAT16 buffers widened).
    pub(super) consts: Vec<Option<Vec<f32>>>,
    pub(super) steps: Vec<Step>,
}

/// Everything known about the tensors while the graph is planned.
struct Plan<'a> {
    tensors: &'a [TensorDef],
    shapes: Vec<Option<Vec<usize>>>,
    consts: Vec<Option<Vec<f32>>>,
    ints: Vec<Option<Vec<i64>>>,
}

impl Plan<'_> {
    fn name(&self, t: usize) -> &str {
        &self.tensors[t].name
    }

    /// The declared shape of tensor `t`.
    fn declared(&self, t: usize) -> std::result::Result<Vec<usize>, String> {
        let d = &self.tensors[t];
        let shape: Vec<usize> = d
            .shape
            .iter()
            .map(|&x| {
                usize::try_from(x)
                    .map_err(|_| format!("tensor '{}' has shape {:?}", d.name, d.shape))
            })
            .collect::<std::result::Result<_, _>>()?;
        ops::elements(&shape, MAX_ELEMENTS).map_err(|e| format!("tensor '{}': {e}", d.name))?;
        Ok(shape)
    }

    /// The shape of a tensor the graph has at this point (input, constant or computed).
    fn shape(&self, t: usize) -> std::result::Result<&[usize], String> {
        self.shapes[t].as_deref().ok_or_else(|| {
            format!(
                "tensor '{}' is used before any op computes it",
                self.name(t)
            )
        })
    }

    fn f32_const(&self, t: usize, what: &str) -> std::result::Result<&[f32], String> {
        self.consts[t].as_deref().ok_or_else(|| {
            format!(
                "{what} '{}' must be a constant float tensor (it is {}{})",
                self.name(t),
                schema::dtype_name(self.tensors[t].dtype),
                if self.shapes[t].is_some() {
                    ", computed"
                } else {
                    ""
                }
            )
        })
    }

    fn int_const(&self, t: usize, what: &str) -> std::result::Result<&[i64], String> {
        self.ints[t].as_deref().ok_or_else(|| {
            format!(
                "{what} '{}' must be a constant integer tensor",
                self.name(t)
            )
        })
    }
}

/// Decodes the constant tensors: f32 from FLOAT32 and FLOAT16 buffers, integers from INT32
/// and INT64 ones; other types stay undecoded (an op that needs one says so).
fn constants(
    def: &ModelDef,
    tensors: &[TensorDef],
    plan: &mut Plan,
) -> std::result::Result<(), String> {
    for (i, t) in tensors.iter().enumerate() {
        if t.buffer == 0 {
            continue;
        }
        let data = *def.buffers.get(t.buffer as usize).ok_or_else(|| {
            format!(
                "tensor '{}' names buffer {} of {}",
                t.name,
                t.buffer,
                def.buffers.len()
            )
        })?;
        if data.is_empty() {
            continue;
        }
        let shape = plan.declared(i)?;
        let n: usize = shape.iter().product();
        let size = match t.dtype {
            dtype::FLOAT32 | dtype::INT32 => 4,
            dtype::FLOAT16 => 2,
            dtype::INT64 => 8,
            _ => continue,
        };
        if t.quantized {
            continue;
        }
        if data.len() != n * size {
            return Err(format!(
                "tensor '{}' of shape {shape:?} {} needs {} bytes, its buffer holds {}",
                t.name,
                schema::dtype_name(t.dtype),
                n * size,
                data.len()
            ));
        }
        match t.dtype {
            dtype::FLOAT32 => {
                plan.consts[i] = Some(
                    data.chunks_exact(4)
                        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                        .collect(),
                )
            }
            dtype::FLOAT16 => {
                plan.consts[i] = Some(
                    data.chunks_exact(2)
                        .map(|b| ops::f16_to_f32(u16::from_le_bytes([b[0], b[1]])))
                        .collect(),
                )
            }
            dtype::INT32 => {
                plan.ints[i] = Some(
                    data.chunks_exact(4)
                        .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as i64)
                        .collect(),
                )
            }
            _ => {
                plan.ints[i] = Some(
                    data.chunks_exact(8)
                        .map(|b| i64::from_le_bytes(b.try_into().unwrap()))
                        .collect(),
                )
            }
        }
        plan.shapes[i] = Some(shape);
    }
    Ok(())
}

fn window(
    padding: Padding,
    (kh, kw): (i32, i32),
    (sh, sw): (i32, i32),
    (dh, dw): (i32, i32),
) -> std::result::Result<Window, String> {
    let pos = |v: i32, what: &str| {
        usize::try_from(v)
            .ok()
            .filter(|&v| v > 0)
            .ok_or_else(|| format!("{what} {v} must be positive"))
    };
    Ok(Window {
        kh: pos(kh, "filter height")?,
        kw: pos(kw, "filter width")?,
        stride_h: pos(sh, "stride")?,
        stride_w: pos(sw, "stride")?,
        dilation_h: pos(dh, "dilation")?,
        dilation_w: pos(dw, "dilation")?,
        padding,
    })
}

/// The kernel of one operator and its output shape, or why it cannot run.
fn plan_op(
    code: i32,
    options: &Options,
    inputs: &[Option<usize>],
    plan: &Plan,
) -> std::result::Result<(Kernel, Vec<usize>, Vec<usize>), String> {
    let input = |i: usize| -> std::result::Result<usize, String> {
        inputs
            .get(i)
            .copied()
            .flatten()
            .ok_or_else(|| format!("input {i} is missing"))
    };
    let x = input(0)?;
    let xs = plan.shape(x)?;
    let wrong = || format!("has no {} options", schema::op_name(code));
    Ok(match code {
        op::CONV_2D | op::DEPTHWISE_CONV_2D => {
            let f = input(1)?;
            let filter = plan.f32_const(f, "filter")?;
            let fshape = plan.shape(f)?;
            let bias = match inputs.get(2).copied().flatten() {
                Some(b) => Some(plan.f32_const(b, "bias")?),
                None => None,
            };
            if fshape.len() != 4 {
                return Err(format!("filter shape {fshape:?} is not 4-D"));
            }
            let (kh, kw) = (fshape[1] as i32, fshape[2] as i32);
            if code == op::CONV_2D {
                let Options::Conv2D(o) = options else {
                    return Err(wrong());
                };
                let win = window(
                    o.padding,
                    (kh, kw),
                    (o.stride_h, o.stride_w),
                    (o.dilation_h, o.dilation_w),
                )?;
                let range = ops::activation_range(o.activation)?;
                let conv = Conv2d::new(filter, fshape, bias, win, range)?;
                let out = conv.output_shape(xs)?;
                (Kernel::Conv(conv), vec![x], out)
            } else {
                let Options::DepthwiseConv2D(o) = options else {
                    return Err(wrong());
                };
                let win = window(
                    o.padding,
                    (kh, kw),
                    (o.stride_h, o.stride_w),
                    (o.dilation_h, o.dilation_w),
                )?;
                let range = ops::activation_range(o.activation)?;
                let cin = *xs.last().ok_or("scalar input")?;
                let dw = Depthwise::new(filter, fshape, bias, cin, win, range)?;
                let out = dw.output_shape(xs)?;
                (Kernel::Depthwise(dw), vec![x], out)
            }
        }
        op::MAX_POOL_2D => {
            let Options::Pool2D(o) = options else {
                return Err(wrong());
            };
            let win = window(
                o.padding,
                (o.filter_h, o.filter_w),
                (o.stride_h, o.stride_w),
                (1, 1),
            )?;
            let range = ops::activation_range(o.activation)?;
            let [n, h, w, c] = super::conv::nhwc(xs)?;
            let (ay, ax) = win.axes(h, w)?;
            (
                Kernel::MaxPool(win, range),
                vec![x],
                vec![n, ay.out, ax.out, c],
            )
        }
        op::ADD | op::PRELU => {
            let y = input(1)?;
            let out = ops::broadcast_shape(xs, plan.shape(y)?)?;
            let kernel = if code == op::ADD {
                let activation = match options {
                    Options::Add { activation } => *activation,
                    Options::None => schema::Activation::None,
                    _ => return Err(wrong()),
                };
                Kernel::Add(ops::activation_range(activation)?)
            } else {
                Kernel::Prelu
            };
            (kernel, vec![x, y], out)
        }
        op::RELU => (Kernel::Clamp(0.0, f32::INFINITY), vec![x], xs.to_vec()),
        op::RELU6 => (Kernel::Clamp(0.0, 6.0), vec![x], xs.to_vec()),
        op::RELU_N1_TO_1 => (Kernel::Clamp(-1.0, 1.0), vec![x], xs.to_vec()),
        op::PAD => {
            let p = input(1)?;
            let pads = plan.int_const(p, "paddings")?;
            if pads.len() != 2 * xs.len() {
                return Err(format!(
                    "paddings of {} values for a rank-{} input",
                    pads.len(),
                    xs.len()
                ));
            }
            let pads: Vec<(usize, usize)> = pads
                .chunks_exact(2)
                .map(|c| match (usize::try_from(c[0]), usize::try_from(c[1])) {
                    (Ok(a), Ok(b)) if a < MAX_ELEMENTS && b < MAX_ELEMENTS => Ok((a, b)),
                    _ => Err(format!("bad paddings {pads:?}")),
                })
                .collect::<std::result::Result<_, _>>()?;
            let out: Vec<usize> = xs.iter().zip(&pads).map(|(d, (a, b))| d + a + b).collect();
            ops::elements(&out, MAX_ELEMENTS)?;
            (Kernel::Pad(pads), vec![x], out)
        }
        op::RESHAPE => {
            let new: Vec<i64> = match (inputs.get(1).copied().flatten(), options) {
                (Some(s), _) => plan.int_const(s, "shape")?.to_vec(),
                (None, Options::Reshape { new_shape: Some(s) }) => {
                    s.iter().map(|&d| d as i64).collect()
                }
                _ => return Err("has no new shape".into()),
            };
            let out = ops::reshape_shape(xs, &new)?;
            (Kernel::Reshape, vec![x], out)
        }
        op::CONCATENATION => {
            let Options::Concatenation { axis, activation } = options else {
                return Err(wrong());
            };
            if ops::activation_range(*activation)? != (f32::NEG_INFINITY, f32::INFINITY) {
                return Err("a fused activation on CONCATENATION is not supported".into());
            }
            let ids: Vec<usize> = (0..inputs.len())
                .map(input)
                .collect::<std::result::Result<_, _>>()?;
            let shapes: Vec<&[usize]> = ids
                .iter()
                .map(|&t| plan.shape(t))
                .collect::<std::result::Result<_, _>>()?;
            let (axis, out) = ops::concat_shape(&shapes, *axis)?;
            (Kernel::Concat(axis), ids, out)
        }
        _ => return Err(format!("unsupported op {}", schema::op_name(code))),
    })
}

/// Decodes a `.tflite` file and plans its first subgraph.
pub(super) fn prepare(bytes: &[u8]) -> std::result::Result<Graph, String> {
    let def = ModelDef::parse(bytes).map_err(|e| e.0)?;
    let g = def.subgraphs.first().ok_or("the model has no subgraph")?;
    let nt = g.tensors.len();
    let tensor = |i: i32| -> std::result::Result<usize, String> {
        usize::try_from(i)
            .ok()
            .filter(|&i| i < nt)
            .ok_or_else(|| format!("tensor index {i} out of range ({nt} tensors)"))
    };
    let mut plan = Plan {
        tensors: &g.tensors,
        shapes: vec![None; nt],
        consts: vec![None; nt],
        ints: vec![None; nt],
    };
    constants(&def, &g.tensors, &mut plan)?;

    let mut inputs = Vec::new();
    let mut input_ids = Vec::new();
    for &i in &g.inputs {
        let t = tensor(i)?;
        let d = &g.tensors[t];
        if d.dtype != dtype::FLOAT32 {
            return Err(format!(
                "input '{}' is {}; only FLOAT32 inputs are supported",
                d.name,
                schema::dtype_name(d.dtype)
            ));
        }
        let shape = plan.declared(t)?;
        plan.shapes[t] = Some(shape.clone());
        inputs.push(Port {
            name: d.name.clone(),
            shape,
        });
        input_ids.push(t);
    }

    let mut steps = Vec::new();
    let mut op_names = Vec::new();
    for (k, o) in g.operators.iter().enumerate() {
        let code = def
            .operator_codes
            .get(o.opcode_index as usize)
            .ok_or_else(|| {
                format!(
                    "operator {k}: opcode index {} out of range ({} codes)",
                    o.opcode_index,
                    def.operator_codes.len()
                )
            })?;
        if code.builtin == op::CUSTOM {
            return Err(format!(
                "operator {k}: unsupported custom op '{}'",
                code.custom.as_deref().unwrap_or("")
            ));
        }
        let name = schema::op_name(code.builtin);
        let at = |m: String| format!("operator {k} ({name}): {m}");
        let ins: Vec<Option<usize>> = o
            .inputs
            .iter()
            .map(|&i| if i < 0 { Ok(None) } else { tensor(i).map(Some) })
            .collect::<std::result::Result<_, _>>()
            .map_err(at)?;
        let out = match o.outputs[..] {
            [y] => tensor(y).map_err(at)?,
            _ => return Err(at(format!("has {} outputs, not 1", o.outputs.len()))),
        };
        if plan.shapes[out].is_some() {
            return Err(at(format!("output '{}' is computed twice", plan.name(out))));
        }
        op_names.push(name.clone());
        if code.builtin == op::DEQUANTIZE {
            // FLOAT16 weights widened once, here: the output is a constant.
            let x = ins
                .first()
                .copied()
                .flatten()
                .ok_or_else(|| at("input 0 is missing".into()))?;
            let d = &g.tensors[x];
            if d.dtype != dtype::FLOAT16 || plan.consts[x].is_none() {
                return Err(at(format!(
                    "only constant FLOAT16 inputs are supported, '{}' is {}{}",
                    d.name,
                    schema::dtype_name(d.dtype),
                    if plan.consts[x].is_none() {
                        " (not constant)"
                    } else {
                        ""
                    }
                )));
            }
            plan.consts[out] = plan.consts[x].clone();
            plan.shapes[out] = plan.shapes[x].clone();
            check_declared(&plan, out, plan.shapes[out].as_deref().unwrap_or(&[])).map_err(at)?;
            continue;
        }
        let (kernel, runtime_inputs, shape) =
            plan_op(code.builtin, &o.options, &ins, &plan).map_err(at)?;
        ops::elements(&shape, MAX_ELEMENTS).map_err(at)?;
        check_declared(&plan, out, &shape).map_err(at)?;
        if g.tensors[out].dtype != dtype::FLOAT32 {
            return Err(at(format!(
                "output '{}' is {}, not FLOAT32",
                plan.name(out),
                schema::dtype_name(g.tensors[out].dtype)
            )));
        }
        plan.shapes[out] = Some(shape);
        steps.push(Step {
            kernel,
            inputs: runtime_inputs,
            output: out,
            free: Vec::new(),
        });
    }

    let mut outputs = Vec::new();
    let mut output_ids = Vec::new();
    for &i in &g.outputs {
        let t = tensor(i)?;
        let shape = plan.shapes[t]
            .clone()
            .ok_or_else(|| format!("output '{}' is never computed", plan.name(t)))?;
        if plan.consts[t].is_none()
            && !steps.iter().any(|s| s.output == t)
            && !input_ids.contains(&t)
        {
            return Err(format!("output '{}' is not a float tensor", plan.name(t)));
        }
        outputs.push(Port {
            name: g.tensors[t].name.clone(),
            shape,
        });
        output_ids.push(t);
    }

    fuse_clamps(&mut steps, &output_ids);

    // Free each computed tensor after its last reader (never an output).
    let mut last = vec![None; nt];
    for (s, step) in steps.iter().enumerate() {
        for &i in &step.inputs {
            last[i] = Some(s);
        }
    }
    for (t, l) in last.iter().enumerate() {
        if let Some(s) = *l {
            if plan.consts[t].is_none() && !output_ids.contains(&t) {
                steps[s].free.push(t);
            }
        }
    }

    // Keep only the constants a step or an output reads (the weights are packed in kernels).
    let mut consts = plan.consts;
    for (t, c) in consts.iter_mut().enumerate() {
        let read = steps.iter().any(|s| s.inputs.contains(&t)) || output_ids.contains(&t);
        if !read {
            *c = None;
        }
    }
    Ok(Graph {
        description: def.description.clone(),
        ops: op_names,
        inputs,
        outputs,
        input_ids,
        output_ids,
        shapes: plan
            .shapes
            .into_iter()
            .map(Option::unwrap_or_default)
            .collect(),
        consts,
        steps,
    })
}

impl Kernel {
    /// The clamp this kernel applies to its output, if it has one.
    fn range_mut(&mut self) -> Option<(&mut f32, &mut f32)> {
        match self {
            Kernel::Conv(c) => Some((&mut c.lo, &mut c.hi)),
            Kernel::Depthwise(d) => Some((&mut d.lo, &mut d.hi)),
            Kernel::MaxPool(_, (lo, hi)) | Kernel::Add((lo, hi)) => Some((lo, hi)),
            _ => None,
        }
    }
}

/// Folds a standalone RELU/RELU6/RELU_N1_TO_1 into the op just before it when that op has a
/// clamp of its own and its output goes nowhere else: clamping twice is clamping once to the
/// intersection of the ranges (when they overlap), and the tensor between is never written.
fn fuse_clamps(steps: &mut Vec<Step>, outputs: &[usize]) {
    let mut i = 1;
    while i < steps.len() {
        let (before, rest) = steps.split_at_mut(i);
        let (prev, cur) = (&mut before[i - 1], &rest[0]);
        let t = prev.output;
        let readers = rest.iter().filter(|s| s.inputs.contains(&t)).count();
        let fused = match (&cur.kernel, prev.kernel.range_mut()) {
            (Kernel::Clamp(lo2, hi2), Some((lo, hi)))
                if cur.inputs == [t] && readers == 1 && !outputs.contains(&t) =>
            {
                let (l, h) = (lo.max(*lo2), hi.min(*hi2));
                if l <= h {
                    (*lo, *hi) = (l, h);
                    prev.output = cur.output;
                    true
                } else {
                    false
                }
            }
            _ => false,
        };
        if fused {
            steps.remove(i);
        } else {
            i += 1;
        }
    }
}

/// The file's declared shape of `t` must be the one its op computes (an empty declaration
/// is accepted as unknown).
fn check_declared(plan: &Plan, t: usize, shape: &[usize]) -> std::result::Result<(), String> {
    let declared = plan.declared(t)?;
    if !declared.is_empty() && declared != shape {
        return Err(format!(
            "output '{}' is declared {declared:?}, its inputs give {shape:?}",
            plan.name(t)
        ));
    }
    Ok(())
}
