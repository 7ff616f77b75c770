//! Window arithmetic of convolutions and pools, exactly as TFLite computes it
//! (`tensorflow/lite/kernels/padding.h`: `ComputeOutSize`, `ComputePaddingWithOffset`):
//! the output size from the padding mode, and the padding before the first input element. SAME
//! pads `total = max((out - 1)·stride + effective_filter - in, 0)` with `total / 2` before and
//! the odd element after, where `effective_filter = (filter - 1)·dilation + 1`.

use super::schema::Padding;

/// One spatial axis of a window: how many outputs, and how many padding elements come before
/// the input (the rest of the padding is implied by the output size).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Axis {
    pub out: usize,
    pub pad_before: usize,
}

/// The output size and leading padding of one axis.
pub fn axis(
    padding: Padding,
    input: usize,
    filter: usize,
    stride: usize,
    dilation: usize,
) -> Result<Axis, String> {
    if stride == 0 || dilation == 0 || filter == 0 {
        return Err(format!(
            "bad window: filter {filter}, stride {stride}, dilation {dilation}"
        ));
    }
    let effective = (filter - 1)
        .checked_mul(dilation)
        .and_then(|x| x.checked_add(1))
        .ok_or("window too large")?;
    let out = match padding {
        Padding::Same => input.div_ceil(stride),
        Padding::Valid => (input + stride).saturating_sub(effective) / stride,
    };
    if out == 0 {
        return Err(format!(
            "an input of {input} is smaller than the {effective}-wide window (VALID padding)"
        ));
    }
    let total = ((out - 1) as u128 * stride as u128 + effective as u128)
        .saturating_sub(input as u128) as usize;
    let pad_before = match padding {
        Padding::Same => total / 2,
        Padding::Valid => 0,
    };
    Ok(Axis { out, pad_before })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_with_stride_two_on_odd_and_even_sizes() {
        // Even input: 128 → 64, total padding (63·2 + 5) − 128 = 3 → 1 before, 2 after.
        assert_eq!(
            axis(Padding::Same, 128, 5, 2, 1).unwrap(),
            Axis {
                out: 64,
                pad_before: 1
            }
        );
        // 3×3 stride 2 on an even size: total (95·2 + 3) − 192 = 1 → 0 before, 1 after.
        assert_eq!(
            axis(Padding::Same, 192, 3, 2, 1).unwrap(),
            Axis {
                out: 96,
                pad_before: 0
            }
        );
        // Odd input: 7 → 4, total (3·2 + 3) − 7 = 2 → 1 before, 1 after.
        assert_eq!(
            axis(Padding::Same, 7, 3, 2, 1).unwrap(),
            Axis {
                out: 4,
                pad_before: 1
            }
        );
        // 2×2 stride 2 pool on an even size needs no padding.
        assert_eq!(
            axis(Padding::Same, 64, 2, 2, 1).unwrap(),
            Axis {
                out: 32,
                pad_before: 0
            }
        );
        // ... on an odd size it pads one after.
        assert_eq!(
            axis(Padding::Same, 5, 2, 2, 1).unwrap(),
            Axis {
                out: 3,
                pad_before: 0
            }
        );
        // Stride 1 keeps the size; a 5-wide window pads 2 before.
        assert_eq!(
            axis(Padding::Same, 16, 5, 1, 1).unwrap(),
            Axis {
                out: 16,
                pad_before: 2
            }
        );
        // Dilation widens the window: effective 5 → pad 2 before.
        assert_eq!(
            axis(Padding::Same, 10, 3, 1, 2).unwrap(),
            Axis {
                out: 10,
                pad_before: 2
            }
        );
    }

    #[test]
    fn valid_drops_the_partial_windows() {
        assert_eq!(
            axis(Padding::Valid, 7, 3, 2, 1).unwrap(),
            Axis {
                out: 3,
                pad_before: 0
            }
        );
        assert_eq!(
            axis(Padding::Valid, 8, 3, 2, 1).unwrap(),
            Axis {
                out: 3,
                pad_before: 0
            }
        );
        assert_eq!(axis(Padding::Valid, 3, 3, 1, 1).unwrap().out, 1);
        assert!(axis(Padding::Valid, 2, 3, 1, 1).is_err());
        assert!(axis(Padding::Same, 4, 3, 0, 1).is_err());
    }

    #[test]
    #[allow(clippy::manual_div_ceil)] // TFLite's formula as it is written there
    fn matches_the_formula_for_many_sizes() {
        for input in 1..40 {
            for filter in 1..6 {
                for stride in 1..4 {
                    for dilation in 1..3 {
                        let eff = (filter - 1) * dilation + 1;
                        let a = axis(Padding::Same, input, filter, stride, dilation).unwrap();
                        assert_eq!(a.out, (input + stride - 1) / stride);
                        let total = ((a.out - 1) * stride + eff) as i64 - input as i64;
                        assert_eq!(a.pad_before as i64, total.max(0) / 2);
                        if input >= eff {
                            let v = axis(Padding::Valid, input, filter, stride, dilation).unwrap();
                            assert_eq!(v.out, (input - eff) / stride + 1);
                        }
                    }
                }
            }
        }
    }
}
