//! A `.tflite` model ready to run: [`Model::read`] decodes and plans the file (`plan.rs`),
//! and [`Model::run`] only computes. Ops run in the file's order (TFLite
//! stores them in execution order), each intermediate tensor is freed after its last use.
//! Only the first subgraph runs, on f32 inputs.

use super::ops;
use super::plan::{self, Graph, Kernel};
use super::Tensor;
use crate::error::{Error, ErrorKind};
use crate::Result;
use std::path::{Path, PathBuf};

/// A model input or output: its tensor's name and shape.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Port {
    pub name: String,
    pub shape: Vec<usize>,
}

/// A TFLite model ready to run on the CPU.
#[derive(Debug)]
pub struct Model {
    path: PathBuf,
    g: Graph,
}

impl Model {
    /// Reads and prepares `path`.
    pub fn read(path: &Path) -> Result<Model> {
        let bytes = std::fs::read(path).map_err(|e| Error::file(path, e))?;
        Model::from_bytes(&bytes, path)
    }

    /// Prepares a model from the bytes of a `.tflite` file; `path` names it in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Model> {
        let g = plan::prepare(bytes).map_err(|m| Error::file(path, m))?;
        Ok(Model {
            path: path.to_path_buf(),
            g,
        })
    }

    /// The file this model was read from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The model's description string (e.g. the converter that wrote it).
    pub fn description(&self) -> &str {
        &self.g.description
    }

    /// The op of every operator in the file, in execution order (DEQUANTIZE included, though it
    /// runs once at load).
    pub fn ops(&self) -> &[String] {
        &self.g.ops
    }

    pub fn inputs(&self) -> &[Port] {
        &self.g.inputs
    }

    pub fn outputs(&self) -> &[Port] {
        &self.g.outputs
    }

    fn bad_input(&self, m: String) -> Error {
        Error::new(ErrorKind::Input, m).in_file(&self.path)
    }

    /// Runs the model on one tensor per input (shapes exactly as [`Model::inputs`] lists
    /// them); returns one tensor per output, in [`Model::outputs`] order.
    pub fn run(&self, inputs: &[Tensor]) -> Result<Vec<Tensor>> {
        if inputs.len() != self.g.inputs.len() {
            return Err(self.bad_input(format!(
                "{} input tensors given, the model takes {}",
                inputs.len(),
                self.g.inputs.len()
            )));
        }
        let mut values: Vec<Option<Vec<f32>>> = vec![None; self.g.shapes.len()];
        for (k, ((port, &id), t)) in self
            .g
            .inputs
            .iter()
            .zip(&self.g.input_ids)
            .zip(inputs)
            .enumerate()
        {
            if t.shape != port.shape {
                return Err(self.bad_input(format!(
                    "input {k} ('{}') has shape {:?}, the model wants {:?}",
                    port.name, t.shape, port.shape
                )));
            }
            if t.data.len() != t.shape.iter().product::<usize>() {
                return Err(self.bad_input(format!(
                    "input {k} ('{}') holds {} values for shape {:?}",
                    port.name,
                    t.data.len(),
                    t.shape
                )));
            }
            values[id] = Some(t.data.clone());
        }
        for step in &self.g.steps {
            let y = {
                let get = |t: usize| -> &[f32] {
                    values[t]
                        .as_deref()
                        .or(self.g.consts[t].as_deref())
                        .expect("planned: every input exists before its reader")
                };
                let x = get(step.inputs[0]);
                let xs = &self.g.shapes[step.inputs[0]];
                match &step.kernel {
                    Kernel::Conv(c) => c.run(x, xs),
                    Kernel::Depthwise(d) => d.run(x, xs),
                    Kernel::MaxPool(w, r) => ops::max_pool(x, xs, *w, *r),
                    Kernel::Add(r) => {
                        let y = step.inputs[1];
                        ops::add(x, xs, get(y), &self.g.shapes[y], *r)
                    }
                    Kernel::Prelu => {
                        let a = step.inputs[1];
                        ops::prelu(x, xs, get(a), &self.g.shapes[a])
                    }
                    Kernel::Clamp(lo, hi) => ops::clamp(x, *lo, *hi),
                    Kernel::Pad(p) => ops::pad(x, xs, p),
                    Kernel::Reshape => x.to_vec(),
                    Kernel::Concat(axis) => {
                        let parts: Vec<(&[f32], &[usize])> = step
                            .inputs
                            .iter()
                            .map(|&t| (get(t), self.g.shapes[t].as_slice()))
                            .collect();
                        ops::concat(&parts, *axis)
                    }
                }
            };
            values[step.output] = Some(y);
            for &t in &step.free {
                values[t] = None;
            }
        }
        Ok(self
            .g
            .output_ids
            .iter()
            .map(|&t| Tensor {
                shape: self.g.shapes[t].clone(),
                data: values[t]
                    .clone()
                    .or_else(|| self.g.consts[t].clone())
                    .expect("planned: every output is computed"),
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tflite::flatbuffer::tests::{Builder, Field};

    /// Which tiny model to build.
    struct Spec {
        /// The second operator's code (CONV_2D in the good model).
        conv_code: u8,
        /// The declared shape of the final output.
        out_shape: Vec<i32>,
    }

    const GOOD: Spec = Spec {
        conv_code: 3,
        out_shape: Vec::new(),
    };

    /// input [1,2,2,2] → CONV_2D 1×1 VALID with a FLOAT16 filter behind DEQUANTIZE → PRELU with
    /// alpha [1,1,3] → RESHAPE to [4,3] (by a shape tensor).
    fn tiny(spec: &Spec) -> Vec<u8> {
        use Field::*;
        let mut b = Builder::start(b"TFL3");
        // Model: version, operator_codes, subgraphs, description, buffers.
        let (root, s) = b.table(&[U32(3), Offset, Offset, Offset, Offset]);
        b.set_root(root);
        let (v, slots) = b.offsets(4);
        b.patch(s[0], v);
        for (i, slot) in slots.into_iter().enumerate() {
            // OperatorCode: deprecated_builtin_code, custom_code, version, builtin_code.
            let t = match i {
                0 => b.table(&[U8(6)]).0,
                1 => b.table(&[U8(spec.conv_code), Absent, I32(1)]).0,
                // PRELU by the new builtin_code field only.
                2 => b.table(&[Absent, Absent, I32(1), I32(54)]).0,
                _ => b.table(&[U8(22)]).0,
            };
            b.patch(slot, t);
        }
        let (v, sg_slots) = b.offsets(1);
        b.patch(s[1], v);
        let d = b.string("tiny test model");
        b.patch(s[2], d);
        // Buffers: empty, filter (f16), alpha (f32), shape (i32).
        let f16: [u16; 6] = [0x3c00, 0x3800, 0xbc00, 0x4000, 0x3400, 0xba00];
        let alpha: Vec<u8> = [0.1f32, 0.2, 0.3]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let shape: Vec<u8> = [4i32, 3].iter().flat_map(|x| x.to_le_bytes()).collect();
        let datas: [Vec<u8>; 4] = [
            Vec::new(),
            f16.iter().flat_map(|x| x.to_le_bytes()).collect(),
            alpha,
            shape,
        ];
        let (v, buf_slots) = b.offsets(4);
        b.patch(s[3], v);
        for (data, slot) in datas.iter().zip(buf_slots) {
            if data.is_empty() {
                let t = b.table(&[]).0;
                b.patch(slot, t);
            } else {
                let (t, p) = b.table(&[Offset]);
                b.patch(slot, t);
                let dv = b.vector(data.len(), data);
                b.patch(p[0], dv);
            }
        }
        // SubGraph: tensors, inputs, outputs, operators, name.
        let (sg, ss) = b.table(&[Offset, Offset, Offset, Offset, Offset]);
        b.patch(sg_slots[0], sg);
        let out_shape = if spec.out_shape.is_empty() {
            vec![4, 3]
        } else {
            spec.out_shape.clone()
        };
        let tensors: [(&str, Vec<i32>, u8, u32); 8] = [
            ("input", vec![1, 2, 2, 2], 0, 0),
            ("w16", vec![3, 1, 1, 2], 1, 1),
            ("w", vec![3, 1, 1, 2], 0, 0),
            ("conv", vec![1, 2, 2, 3], 0, 0),
            ("alpha", vec![1, 1, 3], 0, 2),
            ("prelu", vec![1, 2, 2, 3], 0, 0),
            ("shape", vec![2], 2, 3),
            ("out", out_shape, 0, 0),
        ];
        let (v, t_slots) = b.offsets(tensors.len());
        b.patch(ss[0], v);
        for ((name, shape, ty, buf), slot) in tensors.iter().zip(t_slots) {
            // Tensor: shape, type, buffer, name.
            let (t, p) = b.table(&[Offset, U8(*ty), U32(*buf), Offset]);
            b.patch(slot, t);
            let sv = b.i32s(shape);
            b.patch(p[0], sv);
            let nv = b.string(name);
            b.patch(p[1], nv);
        }
        let iv = b.i32s(&[0]);
        b.patch(ss[1], iv);
        let ov = b.i32s(&[7]);
        b.patch(ss[2], ov);
        let ops: [(u32, Vec<i32>, i32); 4] = [
            (0, vec![1], 2),
            (1, vec![0, 2, -1], 3),
            (2, vec![3, 4], 5),
            (3, vec![5, 6], 7),
        ];
        let (v, o_slots) = b.offsets(ops.len());
        b.patch(ss[3], v);
        for ((code, ins, out), slot) in ops.iter().zip(o_slots) {
            // Operator: opcode_index, inputs, outputs, builtin_options_type, builtin_options.
            let conv = *code == 1;
            let (t, p) = b.table(&[
                U32(*code),
                Offset,
                Offset,
                if conv { U8(1) } else { Absent },
                if conv { Offset } else { Absent },
            ]);
            b.patch(slot, t);
            let iv = b.i32s(ins);
            b.patch(p[0], iv);
            let ov = b.i32s(&[*out]);
            b.patch(p[1], ov);
            if conv {
                // Conv2DOptions: padding VALID, stride_w 1, stride_h 1.
                let (o, _) = b.table(&[U8(1), I32(1), I32(1)]);
                b.patch(p[2], o);
            }
        }
        let nv = b.string("main");
        b.patch(ss[4], nv);
        b.buf
    }

    fn path() -> &'static Path {
        Path::new("tiny.tflite")
    }

    const X: [f32; 8] = [1.0, -2.0, 3.0, 4.0, -5.0, 6.0, 0.5, -1.0];

    #[test]
    fn runs_a_hand_built_model() {
        let m = Model::from_bytes(&tiny(&GOOD), path()).unwrap();
        assert_eq!(m.ops(), ["DEQUANTIZE", "CONV_2D", "PRELU", "RESHAPE"]);
        assert_eq!(m.description(), "tiny test model");
        assert_eq!(
            m.inputs(),
            [Port {
                name: "input".into(),
                shape: vec![1, 2, 2, 2]
            }]
        );
        assert_eq!(m.outputs()[0].shape, vec![4, 3]);
        let out = m
            .run(&[Tensor::new(vec![1, 2, 2, 2], X.to_vec()).unwrap()])
            .unwrap();
        let w = [[1.0, 0.5], [-1.0, 2.0], [0.25, -0.75]];
        let alpha = [0.1f32, 0.2, 0.3];
        let mut want = Vec::new();
        for p in 0..4 {
            for o in 0..3 {
                let y: f32 = X[2 * p] * w[o][0] + X[2 * p + 1] * w[o][1];
                want.push(if y >= 0.0 { y } else { y * alpha[o] });
            }
        }
        assert_eq!(out, vec![Tensor::new(vec![4, 3], want).unwrap()]);
    }

    #[test]
    fn wrong_inputs_are_one_line_errors_naming_the_file() {
        let m = Model::from_bytes(&tiny(&GOOD), path()).unwrap();
        let e = m.run(&[Tensor::zeros(vec![1, 2, 2, 3])]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Input);
        assert_eq!(
            e.to_string(),
            "tiny.tflite: input 0 ('input') has shape [1, 2, 2, 3], the model wants [1, 2, 2, 2]"
        );
        let bad = Tensor {
            shape: vec![1, 2, 2, 2],
            data: vec![0.0; 3],
        };
        assert!(m
            .run(&[bad])
            .unwrap_err()
            .to_string()
            .contains("holds 3 values"));
        assert!(m
            .run(&[])
            .unwrap_err()
            .to_string()
            .contains("0 input tensors"));
    }

    #[test]
    fn unsupported_ops_and_wrong_shapes_are_named() {
        let softmax = Spec {
            conv_code: 25,
            ..GOOD
        };
        let e = Model::from_bytes(&tiny(&softmax), path()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "tiny.tflite: operator 1 (SOFTMAX): unsupported op SOFTMAX"
        );
        let shape = Spec {
            out_shape: vec![4, 4],
            ..GOOD
        };
        let e = Model::from_bytes(&tiny(&shape), path()).unwrap_err();
        assert!(
            e.to_string()
                .contains("declared [4, 4], its inputs give [4, 3]"),
            "{e}"
        );
        let e = Model::from_bytes(b"this is no model, just some text", path()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "tiny.tflite: not a TFLite file (no \"TFL3\" identifier at byte 4)"
        );
        let e = Model::read(Path::new("/nonexistent/x.tflite")).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Io);
    }

    #[test]
    fn every_truncation_is_an_error() {
        let good = tiny(&GOOD);
        for n in 0..good.len() {
            let e = Model::from_bytes(&good[..n], path()).unwrap_err();
            let s = e.to_string();
            assert!(s.starts_with("tiny.tflite: ") && !s.contains('\n'), "{s}");
        }
    }

    #[test]
    fn random_corruption_never_panics() {
        let good = tiny(&GOOD);
        let mut s = 0x2545_F491_4F6C_DD1Du64;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let mut ran = 0;
        for round in 0..3000 {
            let mut buf = good.clone();
            let flips = 1 + next() % 4;
            for _ in 0..flips {
                let i = (next() as usize) % buf.len();
                buf[i] = if round % 3 == 0 {
                    next() as u8
                } else {
                    buf[i] ^ 1 << (next() % 8)
                };
            }
            let Ok(m) = Model::from_bytes(&buf, path()) else {
                continue;
            };
            // A model that still plans must run without panicking on inputs of its shapes.
            let small =
                m.g.shapes
                    .iter()
                    .all(|s| s.iter().product::<usize>() <= 1 << 16);
            if small {
                let inputs: Vec<Tensor> = m
                    .inputs()
                    .iter()
                    .map(|p| Tensor::zeros(p.shape.clone()))
                    .collect();
                let _ = m.run(&inputs);
                ran += 1;
            }
        }
        assert!(
            ran > 0,
            "some corruptions (e.g. in names or weights) still run"
        );
        // Pure noise.
        for len in [0, 4, 8, 64, 1000] {
            let noise: Vec<u8> = (0..len).map(|_| next() as u8).collect();
            assert!(Model::from_bytes(&noise, path()).is_err());
        }
    }
}
