//! One kernel source, two builds: each hot loop is written once, generic over [`Madd`], and
//! [`simd_fn!`] runs it compiled for AVX2 + FMA when the CPU has them (checked at run time;
//! the default x86-64 target is SSE2 only) and as plain multiply-adds otherwise.

/// How a product term is added: a separate multiply and add, or one fused instruction.
pub trait Madd {
    fn madd(a: f32, b: f32, c: f32) -> f32;
}

/// `a·b + c` as two operations (a fused `mul_add` without FMA hardware is a slow libm call).
pub struct Plain;
impl Madd for Plain {
    #[inline(always)]
    fn madd(a: f32, b: f32, c: f32) -> f32 {
        a * b + c
    }
}

/// `a·b + c` in one FMA instruction (only inside a function built with the `fma` feature).
pub struct Fused;
impl Madd for Fused {
    #[inline(always)]
    fn madd(a: f32, b: f32, c: f32) -> f32 {
        a.mul_add(b, c)
    }
}

/// Whether this CPU runs the AVX2 + FMA build.
#[inline]
pub fn has_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `simd_fn!(pub fn name => generic(a: A, b: B) -> R);` defines `name(a, b)`, which calls
/// `generic::<Fused>(a, b)` inside a function compiled with AVX2 and FMA when the CPU has them,
/// else `generic::<Plain>(a, b)`. `generic` must be `#[inline(always)]` so that it is compiled
/// into that function.
macro_rules! simd_fn {
    ($(#[$m:meta])* $vis:vis fn $name:ident => $generic:ident ( $($arg:ident : $ty:ty),* $(,)? ) $(-> $ret:ty)?) => {
        $(#[$m])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,fma")]
                #[allow(clippy::too_many_arguments)]
                fn fast($($arg: $ty),*) $(-> $ret)? {
                    $generic::<$crate::tflite::simd::Fused>($($arg),*)
                }
                if $crate::tflite::simd::has_avx2_fma() {
                    // SAFETY: the CPU was just checked to have AVX2 and FMA.
                    return unsafe { fast($($arg),*) };
                }
            }
            $generic::<$crate::tflite::simd::Plain>($($arg),*)
        }
    };
}
pub(crate) use simd_fn;
