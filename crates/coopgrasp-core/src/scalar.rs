//! The scalar the core computes in: [`f64`] (the default, the host's) or [`f32`] (a
//! microcontroller's single-precision FPU, e.g. a Cortex-M4F's).
//!
//! Every model, workspace and algorithm of the core is generic over `T: `[`Real`], with `f64` as
//! the default type argument, so `Model`, `Data`, `ForceSolver`, … mean the `f64` ones and an
//! `f32` build names it: `Model<f32>`, `DataOf<6, f32>`, `ForceProblemOf<3, 6, 9, 64, f32>`.
//! The `f64` arithmetic is the same operations in the same order as before the core was generic,
//! so its results are bit-for-bit today's (`tests/scalar.rs` and the `--reproducible` runs).
//!
//! ## Tolerances
//! A tolerance written `T::tol(τ₆₄, τ₃₂)` is `τ₆₄` in `f64` and `τ₃₂` in `f32`. The `f32` value
//! keeps the same share of the significand's digits as the `f64` one:
//! `τ₃₂ ≈ τ₆₄^(ln ε₃₂ / ln ε₆₄) = τ₆₄^0.442` (ε the machine epsilon), rounded to one significant
//! digit — e.g. 1e-9 → 1e-4, 1e-10 → 4e-5, 1e-12 → 5e-6, 1e-14 → 6e-7. Both values are written at
//! the use, so that each is a compile-time constant on either scalar (no `powf` in a hot path).
use nalgebra::RealField;

/// A floating-point scalar the core can compute in: implemented for [`f32`] and [`f64`].
pub trait Real:
    RealField
    + Copy
    + Default
    + PartialOrd
    + core::fmt::Debug
    + core::fmt::Display
    + core::fmt::LowerExp
    + core::iter::Sum
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// +∞.
    const INFINITY: Self;
    /// −∞.
    const NEG_INFINITY: Self;
    /// −9.81 m/s², the z component of standard gravity, z up (for the `const` default of a
    /// model's gravity).
    const NEG_STANDARD_GRAVITY: Self;
    /// `"f64"` or `"f32"`.
    const NAME: &'static str;
    /// The force distribution's default feasibility tolerance, relative to the wrench scale
    /// (`Settings::tolerance`): 1e-9 in `f64`, 1e-4 in `f32` (the module doc's rule).
    const DEFAULT_TOLERANCE: Self;
    /// The force distribution's default relative regularisation of the objective
    /// (`Settings::regularization`): 1e-9 in `f64`, 1e-5 in `f32` (about a hundred epsilons, so
    /// that it still makes a positive semidefinite Hessian definite after rounding).
    const DEFAULT_REGULARIZATION: Self;

    /// The literal `x` in this scalar: exact in `f64`, rounded to nearest in `f32`.
    fn lit(x: f64) -> Self;
    /// This value as an `f64` (exact for both scalars), e.g. for an error's report.
    fn to_f64(self) -> f64;
    /// A tolerance: `f64_value` in `f64`, `f32_value` in `f32` (see the module doc for the rule).
    fn tol(f64_value: f64, f32_value: f64) -> Self;
    /// (sin x, cos x) with one shared argument reduction (libm's `sincos`/`sincosf`).
    fn sin_and_cos(self) -> (Self, Self);
    /// Whether this is NaN.
    fn is_nan(self) -> bool;
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const INFINITY: Self = f64::INFINITY;
    const NEG_INFINITY: Self = f64::NEG_INFINITY;
    const NEG_STANDARD_GRAVITY: Self = -9.81;
    const NAME: &'static str = "f64";
    const DEFAULT_TOLERANCE: Self = 1e-9;
    const DEFAULT_REGULARIZATION: Self = 1e-9;
    #[inline(always)]
    fn lit(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn tol(f64_value: f64, _f32_value: f64) -> Self {
        f64_value
    }
    #[inline(always)]
    fn sin_and_cos(self) -> (Self, Self) {
        libm::sincos(self)
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const INFINITY: Self = f32::INFINITY;
    const NEG_INFINITY: Self = f32::NEG_INFINITY;
    const NEG_STANDARD_GRAVITY: Self = -9.81;
    const NAME: &'static str = "f32";
    const DEFAULT_TOLERANCE: Self = 1e-4;
    const DEFAULT_REGULARIZATION: Self = 1e-5;
    #[inline(always)]
    fn lit(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn tol(_f64_value: f64, f32_value: f64) -> Self {
        f32_value as f32
    }
    #[inline(always)]
    fn sin_and_cos(self) -> (Self, Self) {
        sin_cos_f32(self)
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f32::is_nan(self)
    }
}

/// (sin x, cos x) in `f32` arithmetic only: Cephes' `sinf`/`cosf` (three-part Cody–Waite
/// reduction by π/4, degree-7 and degree-8 polynomials), for |x| < 8192; beyond (and for NaN and
/// ±∞) libm's `sincosf`.
///
/// Written here because libm's `sincosf` (musl's) evaluates its kernels in `f64`, which a
/// Cortex-M4F does in software: ≈ 1,700 instructions per call, 6 per joint pass, half of a
/// two-arm `f32` controller tick (docs/embedded.md). This one is ≈ 50 instructions on the FPU;
/// `tests/scalar.rs` bounds its error against `f64`: ≤ 1 ulp of 1 (`f32::EPSILON`) on
/// [−100, 100] and at the octant boundaries (measured 7.7e-8).
fn sin_cos_f32(x: f32) -> (f32, f32) {
    const FOUR_OVER_PI: f32 = 1.273_239_5;
    const DP1: f32 = 0.785_156_25;
    const DP2: f32 = 2.418_756_5e-4;
    const DP3: f32 = 3.774_895e-8;
    let ax = if x < 0.0 { -x } else { x };
    if !(ax < 8192.0) {
        return libm::sincosf(x);
    }
    // The octant, made even: ax = j·π/4 + z with |z| ≤ π/4.
    let mut j = (ax * FOUR_OVER_PI) as u32;
    let mut y = j as f32;
    if j & 1 == 1 {
        j += 1;
        y += 1.0;
    }
    let z = ((ax - y * DP1) - y * DP2) - y * DP3;
    let zz = z * z;
    let sin_z = ((-1.951_529_6e-4 * zz + 8.332_161e-3) * zz - 1.666_665_5e-1) * zz * z + z;
    let cos_z =
        ((2.443_315_7e-5 * zz - 1.388_731_6e-3) * zz + 4.166_664_6e-2) * zz * zz - 0.5 * zz + 1.0;
    let (sin, cos) = match j & 7 {
        0 => (sin_z, cos_z),
        2 => (cos_z, -sin_z),
        4 => (-sin_z, -cos_z),
        _ => (-cos_z, sin_z),
    };
    (if x < 0.0 { -sin } else { sin }, cos)
}
