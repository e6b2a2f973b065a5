//! # coopgrasp-core
//!
//! The `no_std` core of coopgrasp: serial robot models (modified Denavit–Hartenberg, URDF, the
//! paper arm), forward kinematics and Jacobians, inverse kinematics, Newton–Euler dynamics, and
//! the rigid-object dynamics that the force distribution needs.
//!
//! ## Conventions (stated once, used everywhere)
//! - SI units: metres, radians, kilograms, seconds, newtons, newton-metres.
//! - Frames are right-handed; the world/base frame has z up; gravity defaults to
//!   `(0, 0, -9.81)` m/s² in the model's base frame.
//! - Spatial vectors are ordered **[linear; angular]**: a twist is `[v; ω]`, a wrench `[f; n]`.
//! - Poses are named `a_from_b`: `world_from_tool` maps tool coordinates to world coordinates.
//! - The geometric Jacobian is Pinocchio's `LOCAL_WORLD_ALIGNED`: the velocity of the tool origin
//!   and the angular velocity, both in world axes.
//!
//! ## Example
//! ```
//! use coopgrasp_core::{paper_arm, rnea, Data};
//! let model = paper_arm();
//! let mut data = Data::new(&model);
//! // Joint torques holding the arm still at q = 0 (its gravity torques).
//! let tau = rnea(&model, &mut data, &[0.0; 6], &[0.0; 6], &[0.0; 6])?;
//! assert_eq!(tau.len(), 6);
//! # Ok::<(), coopgrasp_core::Error>(())
//! ```
//!
//! ## Architecture (Pinocchio style)
//! An immutable [`Model`] and a preallocated [`Data`] workspace; algorithms are free functions,
//! e.g. [`rnea`]`(&model, &mut data, q, v, a)`. Every joint's parent has a smaller index, so every
//! pass is a plain loop. Nothing in the algorithms allocates: `Data` holds fixed-capacity arrays,
//! which is also what makes the crate usable without an allocator.
//!
//! ## Capacities
//! Every workspace's capacity is a const parameter, so that its size follows the problem:
//! [`DataOf`]`<D>` (joints), [`GraspOf`]`<C, D>` and [`DistributionOf`]`<C, D>` (contacts,
//! joints per robot), [`ForceSolverOf`]`<C, D, U, R>` and [`ForceProblemOf`]`<C, D, U, R>`
//! (also unknowns and constraint rows), [`qp::QpWorkspaceOf`]`<N, M>`. The names without `Of`
//! are the host defaults ([`MAX_DOF`] = 16 joints, [`MAX_CONTACTS`] = 8 contacts, 48
//! unknowns, 384 rows: a [`ForceSolver`] is ≈ 360 kB, box it); a problem beyond a capacity is
//! an [`Error`] naming it, never a panic. For a microcontroller, e.g. three point contacts on
//! 6-joint arms: `ForceProblemOf<3, 6, 9, 64>` (24.0 kB on a 32-bit target; 13.0 kB as
//! `ForceProblemOf<3, 6, 9, 64, f32>`), `GraspOf<3, 6>`,
//! `DataOf<6>`; their `const fn` constructors ([`ForceProblemOf::unprepared`],
//! [`ForceSolverOf::new_const`], [`DataOf::empty`], [`GraspOf::empty`], [`Model::empty`]) build
//! them in `static`s with no stack temporary, and the `*_into` builders
//! ([`paper_arm_into`], [`mdh::model_from_rows_into`]) fill them in place
//! (`examples/embedded`, `docs/embedded.md`). The arithmetic does not depend on the capacity:
//! a small one gives the default's results bit for bit (`tests/capacity.rs`).
//!
//! ## Scalar
//! Every model, workspace and algorithm is generic over its scalar `T: `[`Real`] — `f64` (the
//! default type argument: `Model` is `Model<f64>`) or `f32` (a microcontroller's
//! single-precision FPU): `Model<f32>`, `DataOf<6, f32>`, `ForceProblemOf<3, 6, 9, 64, f32>`.
//! Tolerances follow the scalar ([`scalar`]); the `f64` results are bit for bit those of the
//! core before it was generic, and `tests/scalar.rs` bounds how far `f32` strays from them. URDF
//! loading, inverse kinematics and the Clarabel reference stay `f64` (Clarabel converts).
//!
//! ## Where things live
//! - Robots: [`model`] (the immutable [`Model`], [`Data`]), the builders [`mdh`] and `urdf`,
//!   the paper arm [`mod@paper_arm`] (model and its closed-form IK, [`PaperArmIk`]).
//! - Algorithms: [`kinematics`], [`dynamics`], [`mod@ik`] (the [`InverseKinematics`] contract
//!   and damped least squares), [`ik_method`] (which solver a model gets, [`ik()`]).
//! - Grasp and forces: [`grasp`] (contacts, the grasp matrix, the constraints), [`object`],
//!   [`force`] (the force distribution: [`ForceSolver`] and one module per method), [`qp`]
//!   (the dual active-set QP).
//! - Shared foundations: [`spatial`] (spatial algebra, the one rotation check), [`linalg`]
//!   (the one Cholesky, the null-space QR), [`math`] (float functions with and without std),
//!   [`scalar`] (the scalar trait [`Real`] and its tolerances),
//!   [`options`] (the named options [`Method`], [`FrictionKind`], [`ContactKind`]), [`error`].
//!
//! ## Features
//! - `std` (default): implies `alloc`; enables `std::error::Error` on the error types.
//! - `alloc`: nalgebra's heap-allocated types (not needed by the algorithms).
//! - `libm`: floating-point functions when there is no `std` (e.g. `thumbv7em-none-eabihf`).
//! - `urdf`: `urdf::from_urdf` (needs `std`).
//! - `clarabel`: the Clarabel interior-point reference method (needs `std`).
//! - `serde`: `Serialize`/`Deserialize` for the typed options ([`Method`], [`FrictionKind`],
//!   [`ContactKind`]); no_std-compatible.
#![no_std]
#![deny(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

#[cfg(feature = "alloc")]
extern crate alloc;

#[cfg(not(any(feature = "std", feature = "libm")))]
compile_error!("coopgrasp-core needs either the `std` or the `libm` feature for float math");

pub mod dynamics;
pub mod error;
pub mod force;
pub mod grasp;
pub mod ik;
pub mod ik_method;
pub mod kinematics;
pub mod linalg;
pub mod math;
pub mod mdh;
pub mod model;
pub mod object;
pub mod options;
pub mod paper_arm;
pub mod qp;
pub mod rpy;
pub mod scalar;
pub mod spatial;
#[cfg(feature = "urdf")]
pub mod urdf;

pub use dynamics::{
    crba, dynamics_terms, forward_dynamics, gravity_torques, kinetic_energy, nonlinear_effects,
    potential_energy, rnea, rnea_with_tool_wrench, rnea_with_tool_wrench_from_placements,
};
pub use error::Error;
pub use force::{
    Distribution, DistributionOf, ForceProblem, ForceProblemOf, ForceSolver, ForceSolverOf,
    NotApplicable, Settings, SettingsBuilder, SolverFailure, Status,
};
pub use grasp::{
    ConstraintId, Contact, ContactModel, FrictionModel, Grasp, GraspOf, RobotTerms, RobotTermsOf,
    MAX_CONTACTS, MAX_UNKNOWNS,
};
pub use ik::{
    ik_dls, ik_multi_start, DampedLeastSquares, IkError, IkRequest, IkResult, IkSettings,
    IkSolution, InverseKinematics,
};
pub use ik_method::{ik, IkMethod};
pub use kinematics::{
    analytic_jacobian_rpy, forward_kinematics, jacobian, jacobian_drift,
    jacobian_drift_from_placements, point_jacobian,
};
pub use mdh::{MdhBuilder, MdhJoint};
pub use model::{Data, DataOf, Joint, JointKind, JointLimits, Model, MAX_DOF};
pub use object::{object_wrench, RigidObject};
pub use options::{ContactKind, FrictionKind, Method, UnknownName};
pub use paper_arm::{paper_arm, paper_arm_at, paper_arm_into, PaperArmIk};
pub use scalar::Real;
pub use spatial::{Force, Inertia, Motion, Pose};
