//! The other ops in f32 with TFLite's semantics: fused-activation ranges, FLOAT16 → FLOAT32
//! (DEQUANTIZE), ADD and PRELU with numpy-style broadcasting, RELU/RELU6/RELU_N1_TO_1, PAD,
//! CONCATENATION, RESHAPE's shape rule and MAX_POOL_2D. Convolutions are in [`super::conv`].

use super::conv::{nhwc, Window};
use super::schema::Activation;
use rayon::prelude::*;

/// Elements per parallel chunk of an elementwise op.
const CHUNK: usize = 1 << 14;

/// The clamp a fused activation applies (TFLite's `CalculateActivationRange`).
pub fn activation_range(a: Activation) -> Result<(f32, f32), String> {
    match a {
        Activation::None => Ok((f32::NEG_INFINITY, f32::INFINITY)),
        Activation::Relu => Ok((0.0, f32::INFINITY)),
        Activation::ReluN1To1 => Ok((-1.0, 1.0)),
        Activation::Relu6 => Ok((0.0, 6.0)),
        other => Err(format!("unsupported fused activation {other:?}")),
    }
}

/// An IEEE 754 half-precision value as f32 (exact: every f16 is an f32).
pub fn f16_to_f32(h: u16) -> f32 {
    let sign = (h as u32 & 0x8000) << 16;
    let exp = (h >> 10) & 0x1f;
    let mant = (h & 0x3ff) as u32;
    let bits = match (exp, mant) {
        (0, 0) => sign,
        (0, _) => {
            // Subnormal: mant · 2^-24, normalised for f32.
            let shift = mant.leading_zeros() - 21; // bring the top set bit to bit 10
            let m = (mant << shift) & 0x3ff;
            let e = 127 - 15 + 1 - shift;
            sign | (e << 23) | (m << 13)
        }
        (0x1f, 0) => sign | 0x7f80_0000,
        (0x1f, _) => sign | 0x7fc0_0000 | (mant << 13),
        (e, m) => sign | ((e as u32 + 127 - 15) << 23) | (m << 13),
    };
    f32::from_bits(bits)
}

/// Elements of a shape, refusing more than `limit` (and overflow).
pub fn elements(shape: &[usize], limit: usize) -> Result<usize, String> {
    shape
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .filter(|&n| n <= limit)
        .ok_or_else(|| format!("shape {shape:?} is too large"))
}

/// The numpy broadcast of two shapes (aligned at their last axis; sizes equal or 1).
pub fn broadcast_shape(a: &[usize], b: &[usize]) -> Result<Vec<usize>, String> {
    let r = a.len().max(b.len());
    let dim = |s: &[usize], i: usize| {
        if i + s.len() >= r {
            s[i + s.len() - r]
        } else {
            1
        }
    };
    (0..r)
        .map(|i| match (dim(a, i), dim(b, i)) {
            (x, y) if x == y => Ok(x),
            (1, y) => Ok(y),
            (x, 1) => Ok(x),
            _ => Err(format!("shapes {a:?} and {b:?} do not broadcast")),
        })
        .collect()
}

/// Strides of `s` read as shape `out` (right-aligned; 0 along broadcast axes).
fn strides(s: &[usize], out: &[usize]) -> Vec<usize> {
    let mut st = vec![0; out.len()];
    let mut acc = 1;
    for i in (0..s.len()).rev() {
        let o = i + out.len() - s.len();
        st[o] = if s[i] == 1 { 0 } else { acc };
        acc *= s[i];
    }
    st
}

/// Whether `small` is `big`'s trailing axes (after leading 1s): then it repeats every
/// `small.len()` elements of `big`.
fn is_suffix(small: &[usize], big: &[usize]) -> bool {
    let s: Vec<usize> = small.iter().copied().skip_while(|&d| d == 1).collect();
    s.len() <= big.len() && big[big.len() - s.len()..] == s[..]
}

/// `f(a, b)` elementwise over the broadcast of the two shapes.
pub fn binary(
    a: &[f32],
    ash: &[usize],
    b: &[f32],
    bsh: &[usize],
    f: impl Fn(f32, f32) -> f32 + Sync,
) -> Vec<f32> {
    let out = broadcast_shape(ash, bsh).expect("checked at load");
    let n: usize = out.iter().product();
    let mut y = vec![0.0f32; n];
    if n == 0 {
        return y;
    }
    if a.len() == n && b.len() == n {
        y.par_chunks_mut(CHUNK)
            .zip(a.par_chunks(CHUNK).zip(b.par_chunks(CHUNK)))
            .for_each(|(y, (a, b))| {
                for ((y, &a), &b) in y.iter_mut().zip(a).zip(b) {
                    *y = f(a, b);
                }
            });
    } else if a.len() == n && is_suffix(bsh, &out) {
        // `b` repeats every `b.len()` elements: whole periods at a time.
        let p = b.len();
        let chunk = CHUNK.div_ceil(p) * p;
        y.par_chunks_mut(chunk)
            .zip(a.par_chunks(chunk))
            .for_each(|(y, a)| {
                for (y, a) in y.chunks_exact_mut(p).zip(a.chunks_exact(p)) {
                    for ((y, &a), &b) in y.iter_mut().zip(a).zip(b) {
                        *y = f(a, b);
                    }
                }
            });
    } else if b.len() == n && is_suffix(ash, &out) {
        let p = a.len();
        let chunk = CHUNK.div_ceil(p) * p;
        y.par_chunks_mut(chunk)
            .zip(b.par_chunks(chunk))
            .for_each(|(y, b)| {
                for (y, b) in y.chunks_exact_mut(p).zip(b.chunks_exact(p)) {
                    for ((y, &a), &b) in y.iter_mut().zip(a).zip(b) {
                        *y = f(a, b);
                    }
                }
            });
    } else {
        let (sa, sb) = (strides(ash, &out), strides(bsh, &out));
        let mut idx = vec![0usize; out.len()];
        for v in y.iter_mut() {
            let ia: usize = idx.iter().zip(&sa).map(|(i, s)| i * s).sum();
            let ib: usize = idx.iter().zip(&sb).map(|(i, s)| i * s).sum();
            *v = f(a[ia], b[ib]);
            for ax in (0..out.len()).rev() {
                idx[ax] += 1;
                if idx[ax] < out[ax] {
                    break;
                }
                idx[ax] = 0;
            }
        }
    }
    y
}

/// ADD with its fused clamp.
pub fn add(a: &[f32], ash: &[usize], b: &[f32], bsh: &[usize], (lo, hi): (f32, f32)) -> Vec<f32> {
    binary(a, ash, b, bsh, |x, y| (x + y).max(lo).min(hi))
}

/// PRELU: `x ≥ 0 ? x : x·alpha`, alpha broadcast against x.
pub fn prelu(x: &[f32], xsh: &[usize], alpha: &[f32], ash: &[usize]) -> Vec<f32> {
    binary(x, xsh, alpha, ash, |x, a| if x >= 0.0 { x } else { x * a })
}

/// Clamps every element (RELU is `(0, ∞)`, RELU6 `(0, 6)`, RELU_N1_TO_1 `(−1, 1)`).
pub fn clamp(x: &[f32], lo: f32, hi: f32) -> Vec<f32> {
    let mut y = x.to_vec();
    y.par_chunks_mut(CHUNK).for_each(|c| {
        for v in c {
            *v = v.max(lo).min(hi);
        }
    });
    y
}

/// PAD with zeros: `pads[axis] = (before, after)`.
pub fn pad(x: &[f32], shape: &[usize], pads: &[(usize, usize)]) -> Vec<f32> {
    let out: Vec<usize> = shape
        .iter()
        .zip(pads)
        .map(|(d, (a, b))| d + a + b)
        .collect();
    let mut y = vec![0.0f32; out.iter().product()];
    let r = shape.len();
    if r == 0 {
        return x.to_vec();
    }
    if x.is_empty() {
        return y;
    }
    // Copy the input's innermost rows one at a time.
    let run = shape[r - 1];
    let ostrides = strides(&out, &out);
    let mut idx = vec![0usize; r - 1];
    for row in x.chunks_exact(run) {
        let mut o = pads[r - 1].0 * ostrides[r - 1];
        for ax in 0..r - 1 {
            o += (idx[ax] + pads[ax].0) * ostrides[ax];
        }
        y[o..o + run].copy_from_slice(row);
        for ax in (0..r - 1).rev() {
            idx[ax] += 1;
            if idx[ax] < shape[ax] {
                break;
            }
            idx[ax] = 0;
        }
    }
    y
}

/// CONCATENATION along `axis` (already non-negative) of inputs that agree elsewhere.
pub fn concat(parts: &[(&[f32], &[usize])], axis: usize) -> Vec<f32> {
    let outer: usize = parts[0].1[..axis].iter().product();
    let total: usize = parts.iter().map(|(d, _)| d.len()).sum();
    let mut y = Vec::with_capacity(total);
    for o in 0..outer {
        for (d, s) in parts {
            let inner: usize = s[axis..].iter().product();
            y.extend_from_slice(&d[o * inner..(o + 1) * inner]);
        }
    }
    y
}

/// The output shape of CONCATENATION, or why the inputs do not fit.
pub fn concat_shape(shapes: &[&[usize]], axis: i32) -> Result<(usize, Vec<usize>), String> {
    let first = shapes.first().ok_or("no inputs")?;
    let r = first.len() as i32;
    let a = if axis < 0 { axis + r } else { axis };
    if a < 0 || a >= r {
        return Err(format!("axis {axis} out of range for rank {r}"));
    }
    let a = a as usize;
    let mut out = first.to_vec();
    out[a] = 0;
    for s in shapes {
        if s.len() != first.len()
            || s.iter()
                .zip(first.iter())
                .enumerate()
                .any(|(i, (x, y))| i != a && x != y)
        {
            return Err(format!(
                "shapes {first:?} and {s:?} do not concatenate on axis {a}"
            ));
        }
        out[a] += s[a];
    }
    Ok((a, out))
}

/// RESHAPE's target: `new` with at most one −1 inferred, holding as many elements as `input`.
pub fn reshape_shape(input: &[usize], new: &[i64]) -> Result<Vec<usize>, String> {
    let n: usize = input.iter().product();
    let unknown = new.iter().filter(|&&d| d == -1).count();
    let known = new
        .iter()
        .filter(|&&d| d != -1)
        .try_fold(1i64, |p, &d| p.checked_mul(d));
    let Some(known) = known.filter(|_| new.iter().all(|&d| d >= -1) && unknown <= 1) else {
        return Err(format!("bad new shape {new:?}"));
    };
    let out: Vec<usize> = new
        .iter()
        .map(|&d| {
            if d == -1 && known > 0 {
                n / known as usize
            } else {
                d.max(0) as usize
            }
        })
        .collect();
    if out.iter().product::<usize>() != n {
        return Err(format!(
            "cannot reshape {input:?} ({n} elements) to {new:?}"
        ));
    }
    Ok(out)
}

/// The taps `k < len` of a window starting at `origin` that land inside `0..size`.
fn clip(origin: isize, len: usize, size: usize) -> std::ops::Range<usize> {
    let start = (-origin).clamp(0, len as isize) as usize;
    let end = (size as isize - origin).clamp(0, len as isize) as usize;
    start..end.max(start)
}

/// MAX_POOL_2D: the largest element under each window, taps in the padding left out (as
/// TFLite's float kernel does), then the fused clamp.
pub fn max_pool(x: &[f32], shape: &[usize], win: Window, (lo, hi): (f32, f32)) -> Vec<f32> {
    let [n, h, w, c] = nhwc(shape).expect("checked at load");
    let (ay, ax) = win.axes(h, w).expect("checked at load");
    let (oh, ow) = (ay.out, ax.out);
    let mut y = vec![0.0f32; n * oh * ow * c];
    y.par_chunks_mut(ow * c).enumerate().for_each(|(row, o)| {
        let (b, oy) = (row / oh, row % oh);
        let iy0 = (oy * win.stride_h) as isize - ay.pad_before as isize;
        for (ox, acc) in o.chunks_exact_mut(c).enumerate() {
            acc.fill(f32::MIN);
            let ix0 = (ox * win.stride_w) as isize - ax.pad_before as isize;
            // Only the taps inside the input (a window may be far wider than the input).
            let (ys, xs) = (clip(iy0, win.kh, h), clip(ix0, win.kw, w));
            for ky in ys {
                let iy = (iy0 + ky as isize) as usize;
                for kx in xs.clone() {
                    let ix = (ix0 + kx as isize) as usize;
                    let src = ((b * h + iy) * w + ix) * c;
                    for (a, &v) in acc.iter_mut().zip(&x[src..src + c]) {
                        *a = a.max(v);
                    }
                }
            }
            for a in acc.iter_mut() {
                *a = a.max(lo).min(hi);
            }
        }
    });
    y
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tflite::schema::Padding;

    #[test]
    fn half_floats_convert_exactly() {
        assert_eq!(f16_to_f32(0x0000), 0.0);
        assert_eq!(f16_to_f32(0x8000).to_bits(), (-0.0f32).to_bits());
        assert_eq!(f16_to_f32(0x3c00), 1.0);
        assert_eq!(f16_to_f32(0xc000), -2.0);
        assert_eq!(f16_to_f32(0x3555), 0.333_251_95);
        assert_eq!(f16_to_f32(0x7bff), 65504.0);
        assert_eq!(f16_to_f32(0x0001), 2f32.powi(-24), "smallest subnormal");
        assert_eq!(
            f16_to_f32(0x03ff),
            1023.0 * 2f32.powi(-24),
            "largest subnormal"
        );
        assert_eq!(f16_to_f32(0x0400), 2f32.powi(-14), "smallest normal");
        assert_eq!(f16_to_f32(0x7c00), f32::INFINITY);
        assert_eq!(f16_to_f32(0xfc00), f32::NEG_INFINITY);
        assert!(f16_to_f32(0x7e00).is_nan());
        // Every finite half round-trips through the closed form.
        for h in 0u16..0x7c00 {
            let (e, m) = ((h >> 10) as i32, (h & 0x3ff) as f32);
            let want = if e == 0 {
                m * 2f32.powi(-24)
            } else {
                (1.0 + m / 1024.0) * 2f32.powi(e - 15)
            };
            assert_eq!(f16_to_f32(h), want, "{h:#06x}");
        }
    }

    #[test]
    fn broadcasting_follows_numpy() {
        assert_eq!(
            broadcast_shape(&[1, 4, 4, 3], &[1, 1, 3]).unwrap(),
            vec![1, 4, 4, 3]
        );
        assert_eq!(broadcast_shape(&[2, 1], &[3]).unwrap(), vec![2, 3]);
        assert!(broadcast_shape(&[2, 3], &[2]).is_err());
        // Suffix path: alpha per channel.
        let x: Vec<f32> = (0..12).map(|i| i as f32 - 6.0).collect();
        let y = prelu(&x, &[1, 2, 2, 3], &[0.5, 0.25, 2.0], &[1, 1, 3]);
        for i in 0..12 {
            let a = [0.5, 0.25, 2.0][i % 3];
            assert_eq!(y[i], if x[i] >= 0.0 { x[i] } else { x[i] * a });
        }
        // General path: [2, 1] + [3] → [2, 3].
        let y = add(
            &[10.0, 20.0],
            &[2, 1],
            &[1.0, 2.0, 3.0],
            &[3],
            (f32::MIN, f32::MAX),
        );
        assert_eq!(y, vec![11.0, 12.0, 13.0, 21.0, 22.0, 23.0]);
        // Broadcast on the left operand, with a fused RELU6.
        let y = add(&[5.0], &[1], &[-9.0, 0.0, 3.0], &[3], (0.0, 6.0));
        assert_eq!(y, vec![0.0, 5.0, 6.0]);
    }

    #[test]
    fn pad_places_the_input_inside_zeros() {
        // [1, 2, 2, 2] padded by (0,0), (1,0), (0,1), (1,2) channels → [1, 3, 3, 5].
        let x: Vec<f32> = (1..=8).map(|i| i as f32).collect();
        let y = pad(&x, &[1, 2, 2, 2], &[(0, 0), (1, 0), (0, 1), (1, 2)]);
        assert_eq!(y.len(), 45);
        for yy in 0..3 {
            for xx in 0..3 {
                for c in 0..5 {
                    let v = y[(yy * 3 + xx) * 5 + c];
                    let inside = yy >= 1 && xx < 2 && (1..3).contains(&c);
                    let want = if inside {
                        x[((yy - 1) * 2 + xx) * 2 + c - 1]
                    } else {
                        0.0
                    };
                    assert_eq!(v, want, "at {yy},{xx},{c}");
                }
            }
        }
    }

    #[test]
    fn concat_and_reshape() {
        let a = [1.0, 2.0, 3.0, 4.0]; // [2, 2]
        let b = [5.0, 6.0]; // [2, 1]
        let (axis, shape) = concat_shape(&[&[2, 2], &[2, 1]], -1).unwrap();
        assert_eq!((axis, shape), (1, vec![2, 3]));
        let y = concat(&[(&a, &[2, 2]), (&b, &[2, 1])], 1);
        assert_eq!(y, vec![1.0, 2.0, 5.0, 3.0, 4.0, 6.0]);
        assert!(concat_shape(&[&[2, 2], &[3, 1]], 1).is_err());
        assert!(concat_shape(&[&[2, 2]], 2).is_err());
        assert_eq!(
            reshape_shape(&[1, 16, 16, 6], &[1, -1, 16]).unwrap(),
            vec![1, 96, 16]
        );
        assert!(reshape_shape(&[1, 16, 16, 6], &[1, -1, 7]).is_err());
        assert!(reshape_shape(&[4], &[-1, -1]).is_err());
        assert!(reshape_shape(&[4], &[1 << 40, 1 << 40]).is_err());
    }

    #[test]
    fn max_pool_ignores_the_padding() {
        // All-negative input: SAME padding must not contribute zeros.
        let x: Vec<f32> = (0..25).map(|i| -(i as f32) - 1.0).collect();
        let win = Window {
            kh: 2,
            kw: 2,
            stride_h: 2,
            stride_w: 2,
            dilation_h: 1,
            dilation_w: 1,
            padding: Padding::Same,
        };
        let y = max_pool(&x, &[1, 5, 5, 1], win, (f32::NEG_INFINITY, f32::INFINITY));
        assert_eq!(y.len(), 9);
        // Window (0,0) covers x[0], x[1], x[5], x[6]; the last row/col windows are clipped.
        assert_eq!(y[0], -1.0);
        assert_eq!(y[2], -5.0);
        assert_eq!(y[8], -25.0);
    }

    #[test]
    fn clamps_and_ranges() {
        assert_eq!(clamp(&[-2.0, 0.5, 7.0], 0.0, 6.0), vec![0.0, 0.5, 6.0]);
        assert_eq!(
            activation_range(Activation::ReluN1To1).unwrap(),
            (-1.0, 1.0)
        );
        assert!(activation_range(Activation::Tanh).is_err());
        assert_eq!(elements(&[2, 3], 10).unwrap(), 6);
        assert!(elements(&[usize::MAX, 2], usize::MAX).is_err());
        assert!(elements(&[4, 4], 10).is_err());
    }
}
