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
    /// Not a number.
    const NAN: Self;
    /// Machine epsilon (the gap between 1 and the next representable number).
    const EPSILON: Self;
    /// The largest finite value.
    const MAX: Self;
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
    const NAN: Self = f64::NAN;
    const EPSILON: Self = f64::EPSILON;
    const MAX: Self = f64::MAX;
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
    const NAN: Self = f32::NAN;
    const EPSILON: Self = f32::EPSILON;
    const MAX: Self = f32::MAX;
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
        libm::sincosf(self)
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f32::is_nan(self)
    }
}
