//! CONV_2D and DEPTHWISE_CONV_2D in f32, NHWC, with TFLite's semantics: filters `[out, kh, kw,
//! in]` (CONV_2D) and `[1, kh, kw, out]` (DEPTHWISE_CONV_2D, output channel `c·m + j` reads
//! input channel `c`), SAME/VALID windows from [`super::padding`], strides, dilation, an
//! optional bias and a fused clamp. Taps that fall in the padding read zero. Both run in
//! parallel over output rows; CONV_2D gathers each row's patches (im2col; a 1×1 stride-1
//! convolution reads the input row as it is) and multiplies them with [`super::gemm`].

use super::gemm::{self, Packed};
use super::padding::{self, Axis};
use super::schema::Padding;
use super::simd::{simd_fn, Madd};
use rayon::prelude::*;

/// The window of a convolution or pool: kernel size, strides, dilation, padding mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Window {
    pub kh: usize,
    pub kw: usize,
    pub stride_h: usize,
    pub stride_w: usize,
    pub dilation_h: usize,
    pub dilation_w: usize,
    pub padding: Padding,
}

impl Window {
    /// Both axes for an input of `h × w`.
    pub fn axes(&self, h: usize, w: usize) -> Result<(Axis, Axis), String> {
        Ok((
            padding::axis(self.padding, h, self.kh, self.stride_h, self.dilation_h)?,
            padding::axis(self.padding, w, self.kw, self.stride_w, self.dilation_w)?,
        ))
    }
}

/// `[n, h, w, c]` of a 4-D shape.
pub fn nhwc(shape: &[usize]) -> Result<[usize; 4], String> {
    <[usize; 4]>::try_from(shape).map_err(|_| format!("wants a 4-D NHWC input, got {shape:?}"))
}

/// A CONV_2D with its weights packed for [`gemm::matmul`].
#[derive(Clone, Debug)]
pub struct Conv2d {
    pub window: Window,
    pub cin: usize,
    pub cout: usize,
    pub lo: f32,
    pub hi: f32,
    weights: Packed,
}

impl Conv2d {
    /// From a `[cout, kh, kw, cin]` filter and an optional `[cout]` bias.
    pub fn new(
        filter: &[f32],
        shape: &[usize],
        bias: Option<&[f32]>,
        window: Window,
        (lo, hi): (f32, f32),
    ) -> Result<Self, String> {
        let &[cout, kh, kw, cin] = shape else {
            return Err(format!("filter shape {shape:?} is not [out, h, w, in]"));
        };
        if (kh, kw) != (window.kh, window.kw) || filter.len() != cout * kh * kw * cin {
            return Err(format!("filter shape {shape:?} does not fit its data"));
        }
        if bias.is_some_and(|b| b.len() != cout) {
            return Err(format!("bias length does not match {cout} output channels"));
        }
        // Row kk of the product is tap (ky, kx, ci) in the im2col patch order.
        let k = kh * kw * cin;
        let weights = Packed::new(k, cout, |kk, o| filter[o * k + kk], bias);
        Ok(Conv2d {
            window,
            cin,
            cout,
            lo,
            hi,
            weights,
        })
    }

    pub fn output_shape(&self, input: &[usize]) -> Result<Vec<usize>, String> {
        let [n, h, w, c] = nhwc(input)?;
        if c != self.cin {
            return Err(format!(
                "input has {c} channels, the filter wants {}",
                self.cin
            ));
        }
        let (ay, ax) = self.window.axes(h, w)?;
        Ok(vec![n, ay.out, ax.out, self.cout])
    }

    pub fn run(&self, input: &[f32], shape: &[usize]) -> Vec<f32> {
        let [n, h, w, cin] = nhwc(shape).expect("checked at load");
        let (ay, ax) = self.window.axes(h, w).expect("checked at load");
        let (oh, ow, cout) = (ay.out, ax.out, self.cout);
        let win = self.window;
        let k = win.kh * win.kw * cin;
        let direct = win.kh == 1 && win.kw == 1 && win.stride_w == 1 && ax.pad_before == 0;
        let mut out = vec![0.0f32; n * oh * ow * cout];
        if direct && win.stride_h == 1 {
            // 1×1, stride 1: one product of all pixels, in a few blocks of rows per thread.
            let pixels = n * h * w;
            let per = pixels
                .div_ceil(4 * rayon::current_num_threads())
                .next_multiple_of(8)
                .max(32);
            out.par_chunks_mut(per * cout)
                .zip(input.par_chunks(per * cin))
                .for_each(|(o, a)| {
                    gemm::matmul(a, cin, a.len() / cin, &self.weights, o, self.lo, self.hi);
                });
            return out;
        }
        out.par_chunks_mut(ow * cout).enumerate().for_each_init(
            Vec::new,
            |patches: &mut Vec<f32>, (row, o)| {
                let (b, oy) = (row / oh, row % oh);
                let image = &input[b * h * w * cin..(b + 1) * h * w * cin];
                let iy0 = (oy * win.stride_h) as isize - ay.pad_before as isize;
                if direct {
                    // 1×1, stride 1 along the row: the input row is the patch matrix.
                    let iy = iy0 as usize; // a 1×1 window never reads the padding
                    let a = &image[iy * w * cin..(iy + 1) * w * cin];
                    gemm::matmul(a, cin, ow, &self.weights, o, self.lo, self.hi);
                    return;
                }
                patches.clear();
                patches.resize(ow * k, 0.0);
                for ox in 0..ow {
                    let ix0 = (ox * win.stride_w) as isize - ax.pad_before as isize;
                    let p = &mut patches[ox * k..(ox + 1) * k];
                    for ky in 0..win.kh {
                        let iy = iy0 + (ky * win.dilation_h) as isize;
                        if iy < 0 || iy >= h as isize {
                            continue;
                        }
                        for kx in 0..win.kw {
                            let ix = ix0 + (kx * win.dilation_w) as isize;
                            if ix < 0 || ix >= w as isize {
                                continue;
                            }
                            let src = (iy as usize * w + ix as usize) * cin;
                            let dst = (ky * win.kw + kx) * cin;
                            p[dst..dst + cin].copy_from_slice(&image[src..src + cin]);
                        }
                    }
                }
                gemm::matmul(patches, k, ow, &self.weights, o, self.lo, self.hi);
            },
        );
        out
    }
}

/// A DEPTHWISE_CONV_2D: `out[.., c·m + j] = Σ in[.., c]·filter[ky, kx, c·m + j] + bias`.
#[derive(Clone, Debug)]
pub struct Depthwise {
    pub window: Window,
    pub cin: usize,
    pub multiplier: usize,
    pub lo: f32,
    pub hi: f32,
    /// `[kh][kw][cout]`.
    filter: Vec<f32>,
    bias: Vec<f32>,
}

impl Depthwise {
    /// From a `[1, kh, kw, cout]` filter for inputs of `cin` channels (`cout = cin·m`).
    pub fn new(
        filter: &[f32],
        shape: &[usize],
        bias: Option<&[f32]>,
        cin: usize,
        window: Window,
        (lo, hi): (f32, f32),
    ) -> Result<Self, String> {
        let &[1, kh, kw, cout] = shape else {
            return Err(format!(
                "depthwise filter shape {shape:?} is not [1, h, w, out]"
            ));
        };
        if (kh, kw) != (window.kh, window.kw) || filter.len() != kh * kw * cout {
            return Err(format!("filter shape {shape:?} does not fit its data"));
        }
        if cin == 0 || cout % cin != 0 {
            return Err(format!(
                "{cout} output channels are no multiple of {cin} input channels"
            ));
        }
        if bias.is_some_and(|b| b.len() != cout) {
            return Err(format!("bias length does not match {cout} output channels"));
        }
        Ok(Depthwise {
            window,
            cin,
            multiplier: cout / cin,
            lo,
            hi,
            filter: filter.to_vec(),
            bias: bias.map_or_else(|| vec![0.0; cout], <[f32]>::to_vec),
        })
    }

    pub fn output_shape(&self, input: &[usize]) -> Result<Vec<usize>, String> {
        let [n, h, w, c] = nhwc(input)?;
        if c != self.cin {
            return Err(format!(
                "input has {c} channels, the filter wants {}",
                self.cin
            ));
        }
        let (ay, ax) = self.window.axes(h, w)?;
        Ok(vec![n, ay.out, ax.out, self.cin * self.multiplier])
    }

    pub fn run(&self, input: &[f32], shape: &[usize]) -> Vec<f32> {
        let [n, h, w, cin] = nhwc(shape).expect("checked at load");
        let (ay, ax) = self.window.axes(h, w).expect("checked at load");
        let (oh, ow) = (ay.out, ax.out);
        let cout = cin * self.multiplier;
        let mut out = vec![0.0f32; n * oh * ow * cout];
        out.par_chunks_mut(ow * cout)
            .enumerate()
            .for_each(|(row, o)| {
                let (b, oy) = (row / oh, row % oh);
                let image = &input[b * h * w * cin..(b + 1) * h * w * cin];
                depthwise_row(self, image, h, w, oy, ay.pad_before, ax.pad_before, o);
            });
        out
    }
}

simd_fn!(
    /// One output row `o` (`ow × cout`) of a depthwise convolution.
    fn depthwise_row => depthwise_row_with(
        d: &Depthwise,
        image: &[f32],
        h: usize,
        w: usize,
        oy: usize,
        pad_y: usize,
        pad_x: usize,
        o: &mut [f32],
    )
);

/// The output pixels `ox < ow` whose tap at input offset `ox·stride + off` lands in `0..w`.
fn inside(off: isize, stride: usize, w: usize, ow: usize) -> std::ops::Range<usize> {
    let lo = if off >= 0 {
        0
    } else {
        (off.unsigned_abs()).div_ceil(stride)
    };
    let last = w as isize - 1 - off;
    let hi = if last < 0 {
        0
    } else {
        ow.min(last as usize / stride + 1)
    };
    lo..hi.max(lo)
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn depthwise_row_with<F: Madd>(
    d: &Depthwise,
    image: &[f32],
    h: usize,
    w: usize,
    oy: usize,
    pad_y: usize,
    pad_x: usize,
    o: &mut [f32],
) {
    let (win, cin, m) = (d.window, d.cin, d.multiplier);
    let cout = cin * m;
    let ow = o.len() / cout;
    for acc in o.chunks_exact_mut(cout) {
        acc.copy_from_slice(&d.bias);
    }
    let iy0 = (oy * win.stride_h) as isize - pad_y as isize;
    // Tap by tap over the whole row: the row's accumulators stay in L1.
    for ky in 0..win.kh {
        let iy = iy0 + (ky * win.dilation_h) as isize;
        if iy < 0 || iy >= h as isize {
            continue;
        }
        let in_row = &image[iy as usize * w * cin..(iy as usize + 1) * w * cin];
        for kx in 0..win.kw {
            let f = &d.filter[(ky * win.kw + kx) * cout..(ky * win.kw + kx + 1) * cout];
            let off = (kx * win.dilation_w) as isize - pad_x as isize;
            for ox in inside(off, win.stride_w, w, ow) {
                let ix = ((ox * win.stride_w) as isize + off) as usize;
                let x = &in_row[ix * cin..(ix + 1) * cin];
                let acc = &mut o[ox * cout..(ox + 1) * cout];
                if m == 1 {
                    for ((a, &x), &f) in acc.iter_mut().zip(x).zip(f) {
                        *a = F::madd(x, f, *a);
                    }
                } else {
                    for (oc, (a, &f)) in acc.iter_mut().zip(f).enumerate() {
                        *a = F::madd(x[oc / m], f, *a);
                    }
                }
            }
        }
    }
    for a in o.iter_mut() {
        *a = a.max(d.lo).min(d.hi);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn window(k: usize, stride: usize, dilation: usize, padding: Padding) -> Window {
        Window {
            kh: k,
            kw: k,
            stride_h: stride,
            stride_w: stride,
            dilation_h: dilation,
            dilation_w: dilation,
            padding,
        }
    }

    const NONE: (f32, f32) = (f32::NEG_INFINITY, f32::INFINITY);

    /// TFLite's reference convolution, written out loop by loop.
    #[allow(clippy::too_many_arguments)]
    fn brute_conv(
        x: &[f32],
        [n, h, w, cin]: [usize; 4],
        f: &[f32],
        [cout, kh, kw, _]: [usize; 4],
        bias: &[f32],
        win: Window,
    ) -> (Vec<f32>, [usize; 4]) {
        let (ay, ax) = win.axes(h, w).unwrap();
        let mut out = vec![0.0; n * ay.out * ax.out * cout];
        for b in 0..n {
            for oy in 0..ay.out {
                for ox in 0..ax.out {
                    for o in 0..cout {
                        let mut s = bias[o];
                        for ky in 0..kh {
                            for kx in 0..kw {
                                let iy = (oy * win.stride_h + ky * win.dilation_h) as isize
                                    - ay.pad_before as isize;
                                let ix = (ox * win.stride_w + kx * win.dilation_w) as isize
                                    - ax.pad_before as isize;
                                if iy < 0 || ix < 0 || iy >= h as isize || ix >= w as isize {
                                    continue;
                                }
                                for c in 0..cin {
                                    let xi = ((b * h + iy as usize) * w + ix as usize) * cin + c;
                                    s += x[xi] * f[((o * kh + ky) * kw + kx) * cin + c];
                                }
                            }
                        }
                        out[((b * ay.out + oy) * ax.out + ox) * cout + o] = s;
                    }
                }
            }
        }
        (out, [n, ay.out, ax.out, cout])
    }

    fn ramp(len: usize, seed: usize) -> Vec<f32> {
        (0..len)
            .map(|i| (((i + seed) * 37 % 23) as f32 - 11.0) / 8.0)
            .collect()
    }

    #[test]
    fn conv_of_a_delta_is_the_flipped_filter_with_bias() {
        // A unit impulse at (2, 2) of a 5×5 image; 3×3 filter, SAME, stride 1: out(y, x) =
        // f(2 − y + 1, 2 − x + 1) + bias around the impulse, bias elsewhere.
        let mut x = vec![0.0; 25];
        x[2 * 5 + 2] = 1.0;
        let f: Vec<f32> = (0..9).map(|i| i as f32 + 1.0).collect();
        let conv = Conv2d::new(
            &f,
            &[1, 3, 3, 1],
            Some(&[0.5]),
            window(3, 1, 1, Padding::Same),
            NONE,
        )
        .unwrap();
        assert_eq!(conv.output_shape(&[1, 5, 5, 1]).unwrap(), vec![1, 5, 5, 1]);
        let y = conv.run(&x, &[1, 5, 5, 1]);
        for oy in 0..5 {
            for ox in 0..5 {
                let (ky, kx) = (2 + 1 - oy as isize, 2 + 1 - ox as isize);
                let want = if (0..3).contains(&ky) && (0..3).contains(&kx) {
                    f[(ky * 3 + kx) as usize] + 0.5
                } else {
                    0.5
                };
                assert_eq!(y[oy * 5 + ox], want, "at {oy},{ox}");
            }
        }
    }

    #[test]
    fn conv_matches_brute_force_for_strides_paddings_dilations() {
        for &(k, stride, dil, pad, h, w) in &[
            (3, 2, 1, Padding::Same, 7, 8),
            (5, 2, 1, Padding::Same, 16, 16),
            (3, 1, 2, Padding::Same, 9, 6),
            (3, 2, 1, Padding::Valid, 9, 8),
            (1, 1, 1, Padding::Same, 5, 4),
            (1, 2, 1, Padding::Valid, 5, 5),
            (2, 2, 1, Padding::Same, 5, 5),
        ] {
            let (n, cin, cout) = (2, 3, 21);
            let x = ramp(n * h * w * cin, 1);
            let f = ramp(cout * k * k * cin, 2);
            let bias = ramp(cout, 3);
            let win = window(k, stride, dil, pad);
            let conv = Conv2d::new(&f, &[cout, k, k, cin], Some(&bias), win, NONE).unwrap();
            let (want, shape) = brute_conv(&x, [n, h, w, cin], &f, [cout, k, k, cin], &bias, win);
            assert_eq!(conv.output_shape(&[n, h, w, cin]).unwrap(), shape.to_vec());
            let got = conv.run(&x, &[n, h, w, cin]);
            for (i, (g, e)) in got.iter().zip(&want).enumerate() {
                assert!(
                    (g - e).abs() <= 1e-4 * (1.0 + e.abs()),
                    "{win:?} at {i}: {g} vs {e}"
                );
            }
        }
    }

    #[test]
    fn fused_relu6_clamps() {
        let conv = Conv2d::new(
            &[1.0],
            &[1, 1, 1, 1],
            None,
            window(1, 1, 1, Padding::Valid),
            (0.0, 6.0),
        )
        .unwrap();
        assert_eq!(
            conv.run(&[-3.0, 2.0, 9.0], &[1, 1, 3, 1]),
            vec![0.0, 2.0, 6.0]
        );
    }

    #[test]
    fn depthwise_matches_brute_force_with_multiplier() {
        for &(m, k, stride, pad) in &[
            (1, 3, 1, Padding::Same),
            (1, 5, 2, Padding::Same),
            (2, 3, 2, Padding::Valid),
            (3, 3, 1, Padding::Same),
        ] {
            let (n, h, w, cin) = (1, 7, 6, 4);
            let cout = cin * m;
            let x = ramp(n * h * w * cin, 5);
            let f = ramp(k * k * cout, 6);
            let bias = ramp(cout, 7);
            let win = window(k, stride, 1, pad);
            let dw = Depthwise::new(&f, &[1, k, k, cout], Some(&bias), cin, win, NONE).unwrap();
            let got = dw.run(&x, &[n, h, w, cin]);
            let (ay, ax) = win.axes(h, w).unwrap();
            assert_eq!(got.len(), ay.out * ax.out * cout);
            for oy in 0..ay.out {
                for ox in 0..ax.out {
                    for oc in 0..cout {
                        let mut s = bias[oc];
                        for ky in 0..k {
                            for kx in 0..k {
                                let iy = (oy * stride + ky) as isize - ay.pad_before as isize;
                                let ix = (ox * stride + kx) as isize - ax.pad_before as isize;
                                if iy >= 0 && ix >= 0 && iy < h as isize && ix < w as isize {
                                    let xi = (iy as usize * w + ix as usize) * cin + oc / m;
                                    s += x[xi] * f[(ky * k + kx) * cout + oc];
                                }
                            }
                        }
                        let g = got[(oy * ax.out + ox) * cout + oc];
                        assert!(
                            (g - s).abs() <= 1e-5 * (1.0 + s.abs()),
                            "m {m} k {k}: {g} vs {s}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn bad_filters_are_errors() {
        let win = window(3, 1, 1, Padding::Same);
        assert!(Conv2d::new(&[0.0; 8], &[1, 3, 3, 1], None, win, NONE).is_err());
        assert!(Conv2d::new(&[0.0; 9], &[1, 3, 3], None, win, NONE).is_err());
        assert!(Depthwise::new(&[0.0; 27], &[1, 3, 3, 3], None, 2, win, NONE).is_err());
        let conv = Conv2d::new(&[0.0; 9], &[1, 3, 3, 1], None, win, NONE).unwrap();
        assert!(conv.output_shape(&[1, 4, 4, 2]).is_err());
        assert!(conv.output_shape(&[4, 4, 1]).is_err());
    }
}
