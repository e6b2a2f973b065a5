//! The immutable robot [`Model`] and its preallocated workspace [`Data`].
//!
//! A model is a chain of movable joints (revolute or prismatic). Fixed joints of a description
//! are folded into the neighbouring placements by the builders ([`crate::mdh`],
//! `crate::urdf`), so every joint of a `Model` has exactly one degree of freedom and
//! `nq == nv == number of joints`.
//!
//! Every joint moves about (or along) the **z axis of its own frame**: the builders rotate the
//! joint frames so that this holds (URDF axes are arbitrary), which keeps the joint transform a
//! plain `Rz(q)` or `Tz(q)`. Joint `i`'s frame is placed in its parent's frame by the constant
//! `placement` and then moved by the joint. The parent of joint `i` has a smaller index, and the
//! frame of "no parent" is the model's base (world) frame, in which gravity is given.
use arrayvec::{ArrayString, ArrayVec};
use nalgebra::{ArrayStorage, SMatrix, Vector3};

use crate::scalar::Real;
use crate::spatial::{Force, Inertia, Motion, Pose};

/// The most movable joints a model can have. Fixed-capacity storage keeps `Data` free of heap
/// allocation and the crate usable without an allocator.
pub const MAX_DOF: usize = 16;

/// A short name (joint, link, frame), stored inline.
pub type Name = ArrayString<64>;

/// Makes a [`Name`], truncating at a character boundary if longer than its capacity.
pub fn name(s: &str) -> Name {
    let mut out = Name::new();
    for c in s.chars() {
        if out.try_push(c).is_err() {
            break;
        }
    }
    out
}

/// How a joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the joint frame's z axis, q in radians.
    Revolute,
    /// Translation along the joint frame's z axis, q in metres.
    Prismatic,
}

/// Position, velocity and effort limits of one joint (SI; ±∞ when unlimited).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits<T: Real = f64> {
    /// Lowest position (rad or m).
    pub lower: T,
    /// Highest position (rad or m).
    pub upper: T,
    /// Largest |velocity| (rad/s or m/s).
    pub velocity: T,
    /// Largest |effort| (N·m or N).
    pub effort: T,
}

impl<T: Real> JointLimits<T> {
    /// No limits.
    pub const UNLIMITED: JointLimits<T> = JointLimits {
        lower: T::NEG_INFINITY,
        upper: T::INFINITY,
        velocity: T::INFINITY,
        effort: T::INFINITY,
    };
}

impl<T: Real> JointLimits<T> {
    /// These limits in another scalar (±∞ stays ±∞); a finite limit the scalar cannot hold is
    /// [`crate::Error::OutOfRange`].
    pub fn cast<U: Real>(&self) -> Result<JointLimits<U>, crate::Error> {
        use crate::error::convert;
        Ok(JointLimits {
            lower: convert("lower limit", self.lower)?,
            upper: convert("upper limit", self.upper)?,
            velocity: convert("velocity limit", self.velocity)?,
            effort: convert("effort limit", self.effort)?,
        })
    }
}

impl<T: Real> Default for JointLimits<T> {
    fn default() -> Self {
        Self::UNLIMITED
    }
}

/// One movable joint and the rigid body it carries.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint<T: Real = f64> {
    /// Name (from the description).
    pub name: Name,
    /// Revolute or prismatic, about/along local z.
    pub kind: JointKind,
    /// Index of the parent joint, `None` for a joint attached to the base.
    pub parent: Option<usize>,
    /// `parent_from_joint` at q = 0.
    pub placement: Pose<T>,
    /// The carried body's inertia in this joint's frame (all rigidly attached bodies merged).
    pub inertia: Inertia<T>,
    /// Limits.
    pub limits: JointLimits<T>,
    /// Viscous joint damping d (N·m·s/rad, or N·s/m for a prismatic joint): the joint feels
    /// −d·q̇. From a URDF's `<dynamics damping>`; 0 for MDH tables and the paper arm unless set
    /// with [`Model::with_joint_damping`]. The dynamics algorithms (RNEA, CRBA, forward
    /// dynamics) are those of the rigid bodies and leave it out, as Pinocchio's do; the plants
    /// apply it and the controller compensates it.
    pub damping: T,
}

/// An immutable robot model; see the module documentation.
#[derive(Debug, Clone, PartialEq)]
pub struct Model<T: Real = f64> {
    /// Name of the robot.
    pub name: Name,
    pub(crate) joints: ArrayVec<Joint<T>, MAX_DOF>,
    /// `last_joint_from_tool`: the tool (tip) frame in the last joint's frame.
    pub tool: Pose<T>,
    /// Name of the tool frame.
    pub tool_name: Name,
    /// Gravity in the base frame (m/s²).
    pub gravity: Vector3<T>,
    /// `world_from_base` that the builder folded into the first placement (for reference).
    pub base: Pose<T>,
}

impl<T: Real> Model<T> {
    /// Standard gravity, z up.
    pub const DEFAULT_GRAVITY: Vector3<T> = Vector3::new(T::ZERO, T::ZERO, T::NEG_STANDARD_GRAVITY);

    /// A model with no joints named "empty", built at compile time where it is a `static`:
    /// the target of [`crate::mdh::model_from_rows_into`] or [`crate::paper_arm_into`]
    /// (no model-sized stack temporary).
    pub const fn empty() -> Self {
        Model {
            name: ArrayString::new_const(),
            joints: ArrayVec::new_const(),
            tool: pose_identity(),
            tool_name: ArrayString::new_const(),
            gravity: Self::DEFAULT_GRAVITY,
            base: pose_identity(),
        }
    }

    /// Builds a model from joints already in the internal convention (z-axis joints, parents
    /// before children). Builders call this after folding fixed joints.
    pub fn from_joints(
        name: &str,
        joints: ArrayVec<Joint<T>, MAX_DOF>,
        tool: Pose<T>,
        tool_name: &str,
    ) -> Result<Self, crate::Error> {
        for (i, j) in joints.iter().enumerate() {
            if let Some(p) = j.parent {
                if p >= i {
                    return Err(crate::Error::InvalidParameter {
                        joint: i,
                        name: j.name,
                        message: "parent index must be smaller than the joint's index",
                    });
                }
            }
        }
        Ok(Model {
            name: crate::model::name(name),
            joints,
            tool,
            tool_name: crate::model::name(tool_name),
            gravity: Self::DEFAULT_GRAVITY,
            base: Pose::identity(),
        })
    }

    /// Number of position variables (= number of velocity variables = number of joints).
    #[inline]
    pub fn nq(&self) -> usize {
        self.joints.len()
    }

    /// The joints, parents first.
    #[inline]
    pub fn joints(&self) -> &[Joint<T>] {
        &self.joints
    }

    /// Whether joint i's parent is joint i − 1 for every i (a serial chain); the algorithms use
    /// simpler sweeps then.
    #[inline]
    pub fn is_serial(&self) -> bool {
        self.joints
            .iter()
            .enumerate()
            .all(|(i, j)| j.parent == i.checked_sub(1))
    }

    /// Returns a copy with another gravity vector (base frame).
    pub fn with_gravity(mut self, gravity: Vector3<T>) -> Self {
        self.gravity = gravity;
        self
    }

    /// Returns a copy with the viscous damping of every joint set (`damping`, one per joint, each
    /// finite and ≥ 0; see [`Joint::damping`]).
    pub fn with_joint_damping(mut self, damping: &[T]) -> Result<Self, crate::Error> {
        crate::error::check_vector("damping", damping, self.nq())?;
        if let Some(k) = damping.iter().position(|d| *d < T::ZERO) {
            return Err(crate::Error::InvalidParameter {
                joint: k,
                name: self.joints[k].name,
                message: "damping must be non-negative",
            });
        }
        for (j, d) in self.joints.iter_mut().zip(damping) {
            j.damping = *d;
        }
        Ok(self)
    }

    /// Returns a copy with the base moved: `world_from_base` is prepended to every root joint.
    pub fn with_base(mut self, world_from_base: Pose<T>) -> Self {
        for j in self.joints.iter_mut() {
            if j.parent.is_none() {
                j.placement = world_from_base * j.placement;
            }
        }
        self.base = world_from_base * self.base;
        self
    }

    /// Index of a joint by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name.as_str() == name)
    }

    /// This model in another scalar, every number rounded once (e.g. a URDF's `f64` model for
    /// an `f32` target); a finite number the scalar cannot hold is [`crate::Error::OutOfRange`].
    pub fn cast<U: Real>(&self) -> Result<Model<U>, crate::Error> {
        use crate::error::convert;
        let vector = |what, v: &Vector3<T>| -> Result<Vector3<U>, crate::Error> {
            Ok(Vector3::new(
                convert(what, v.x)?,
                convert(what, v.y)?,
                convert(what, v.z)?,
            ))
        };
        let matrix =
            |what, m: &nalgebra::Matrix3<T>| -> Result<nalgebra::Matrix3<U>, crate::Error> {
                let mut out = nalgebra::Matrix3::zeros();
                for (o, x) in out.iter_mut().zip(m.iter()) {
                    *o = convert(what, *x)?;
                }
                Ok(out)
            };
        let pose = |what, p: &Pose<T>| -> Result<Pose<U>, crate::Error> {
            Ok(crate::spatial::pose(
                matrix(what, p.rotation.matrix())?,
                vector(what, &p.translation.vector)?,
            ))
        };
        let mut joints = ArrayVec::new();
        for j in &self.joints {
            joints.push(Joint {
                name: j.name,
                kind: j.kind,
                parent: j.parent,
                placement: pose("joint placement", &j.placement)?,
                inertia: crate::spatial::Inertia {
                    mass: convert("joint mass", j.inertia.mass)?,
                    first_moment: vector("joint first moment of mass", &j.inertia.first_moment)?,
                    rotational: matrix("joint rotational inertia", &j.inertia.rotational)?,
                },
                limits: j.limits.cast()?,
                damping: convert("joint damping", j.damping)?,
            });
        }
        Ok(Model {
            name: self.name,
            joints,
            tool: pose("tool", &self.tool)?,
            tool_name: self.tool_name,
            gravity: vector("gravity", &self.gravity)?,
            base: pose("base", &self.base)?,
        })
    }

    /// Total mass of the moving bodies.
    pub fn total_mass(&self) -> T {
        self.joints.iter().map(|j| j.inertia.mass).sum::<T>()
    }
}

/// A `6 × nq` view of a Jacobian in the workspace ([`DataOf::jacobian`], [`DataOf::analytic_jacobian`]).
pub type JacobianView<'a, T = f64> = nalgebra::MatrixView<
    'a,
    T,
    nalgebra::Const<6>,
    nalgebra::Dyn,
    nalgebra::U1,
    nalgebra::Const<6>,
>;

/// The workspace at the default capacity ([`MAX_DOF`] joints).
pub type Data<T = f64> = DataOf<MAX_DOF, T>;

/// The identity placement as a constant (nalgebra's `identity()` is not `const`).
const fn pose_identity<T: Real>() -> Pose<T> {
    Pose::from_parts(
        nalgebra::Translation3 {
            vector: nalgebra::Vector3::from_array_storage(ArrayStorage([[T::ZERO; 3]; 1])),
        },
        nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_array_storage(
            ArrayStorage([
                [T::ONE, T::ZERO, T::ZERO],
                [T::ZERO, T::ONE, T::ZERO],
                [T::ZERO, T::ZERO, T::ONE],
            ]),
        )),
    )
}

/// Preallocated workspace for the algorithms on one [`Model`].
///
/// Results live here after a call: e.g. [`crate::rnea`] leaves the torques in `tau`. Only the
/// first `nq` entries/columns of each array are meaningful.
///
/// Sized for models of at most `D` joints; [`Data`] is the default ([`MAX_DOF`]), `DataOf<6>`
/// (≈ 5 kB) a six-joint arm's. Every algorithm refuses a model with more joints than `D`
/// ([`crate::Error::TooManyJoints`]). [`DataOf::empty`] builds one at compile time (a `static`).
#[derive(Debug, Clone)]
pub struct DataOf<const D: usize, T: Real = f64> {
    pub(crate) nq: usize,
    /// `parent_from_joint` at the current q.
    pub parent_from_joint: [Pose<T>; D],
    /// `world_from_joint` at the current q.
    pub world_from_joint: [Pose<T>; D],
    /// `world_from_tool` at the current q.
    pub world_from_tool: Pose<T>,
    /// Spatial velocity of each joint frame, in that frame.
    pub velocity: [Motion<T>; D],
    /// Spatial acceleration of each joint frame, in that frame (gravity included by RNEA).
    pub acceleration: [Motion<T>; D],
    /// Spatial force transmitted by each joint, in its frame.
    pub force: [Force<T>; D],
    /// Joint motion subspaces in world axes at the world origin (CRBA).
    pub motion_subspace: [Motion<T>; D],
    /// Composite inertias (CRBA), in world axes about the world origin.
    pub composite: [Inertia<T>; D],
    /// Joint torques/forces.
    pub tau: [T; D],
    /// Nonlinear effects / scratch vector.
    pub nle: [T; D],
    /// Joint accelerations from forward dynamics.
    pub ddq: [T; D],
    /// Joint-space mass matrix (full, symmetric).
    pub mass_matrix: SMatrix<T, D, D>,
    /// Cholesky factor scratch.
    pub(crate) cholesky: SMatrix<T, D, D>,
    /// Geometric Jacobian at the tool origin, world axes, `[linear; angular]` rows.
    pub jacobian: SMatrix<T, 6, D>,
    /// Roll–pitch–yaw analytic Jacobian (see [`crate::analytic_jacobian_rpy`]).
    pub analytic_jacobian: SMatrix<T, 6, D>,
}

impl<const D: usize, T: Real> DataOf<D, T> {
    /// Allocates (on the stack or wherever `Data` lives) the workspace for `model`. A model
    /// with more than `D` joints gets a workspace that every algorithm refuses (with
    /// [`crate::Error::TooManyJoints`]); [`DataOf::for_model`] says so at once.
    pub fn new(model: &Model<T>) -> Self {
        let mut data = Self::empty();
        // At most `D`: the accessors (`tau()`, `jacobian()`, …) slice by it.
        data.nq = model.nq().min(D);
        data
    }

    /// [`DataOf::new`], or [`crate::Error::TooManyJoints`] when `model` has more than `D`
    /// joints.
    pub fn for_model(model: &Model<T>) -> Result<Self, crate::Error> {
        let data = Self::new(model);
        data.check_capacity(model)?;
        Ok(data)
    }

    /// A workspace for no model yet (`nq` = 0), as a `const fn`: a `static` needs no stack
    /// temporary of its size. [`DataOf::set_model`] readies it for a model.
    pub const fn empty() -> Self {
        DataOf {
            nq: 0,
            parent_from_joint: [pose_identity(); D],
            world_from_joint: [pose_identity(); D],
            world_from_tool: pose_identity(),
            velocity: [Motion::ZERO; D],
            acceleration: [Motion::ZERO; D],
            force: [Force::ZERO; D],
            motion_subspace: [Motion::ZERO; D],
            composite: [Inertia::ZERO; D],
            tau: [T::ZERO; D],
            nle: [T::ZERO; D],
            ddq: [T::ZERO; D],
            mass_matrix: SMatrix::from_array_storage(ArrayStorage([[T::ZERO; D]; D])),
            cholesky: SMatrix::from_array_storage(ArrayStorage([[T::ZERO; D]; D])),
            jacobian: SMatrix::from_array_storage(ArrayStorage([[T::ZERO; 6]; D])),
            analytic_jacobian: SMatrix::from_array_storage(ArrayStorage([[T::ZERO; 6]; D])),
        }
    }

    /// Readies the workspace for `model` (as [`DataOf::for_model`], in place).
    pub fn set_model(&mut self, model: &Model<T>) -> Result<(), crate::Error> {
        self.check_capacity(model)?;
        self.nq = model.nq();
        Ok(())
    }

    /// [`crate::Error::TooManyJoints`] when `model` has more joints than this workspace holds.
    #[inline]
    pub(crate) fn check_capacity(&self, model: &Model<T>) -> Result<(), crate::Error> {
        if model.nq() > D {
            return Err(crate::Error::TooManyJoints { max: D });
        }
        Ok(())
    }

    /// The number of joints this workspace was made for.
    pub fn nq(&self) -> usize {
        self.nq
    }

    /// The joint torques of the last RNEA / gravity / nonlinear-effects call.
    pub fn tau(&self) -> &[T] {
        &self.tau[..self.nq]
    }

    /// The joint accelerations of the last forward-dynamics call.
    pub fn ddq(&self) -> &[T] {
        &self.ddq[..self.nq]
    }

    /// The `nq × nq` mass matrix of the last CRBA call.
    pub fn mass_matrix(
        &self,
    ) -> nalgebra::MatrixView<'_, T, nalgebra::Dyn, nalgebra::Dyn, nalgebra::U1, nalgebra::Const<D>>
    {
        self.mass_matrix.view((0, 0), (self.nq, self.nq))
    }

    /// The `6 × nq` geometric Jacobian of the last Jacobian call.
    pub fn jacobian(&self) -> JacobianView<'_, T> {
        self.jacobian.columns(0, self.nq)
    }

    /// The `6 × nq` analytic Jacobian of the last analytic-Jacobian call.
    pub fn analytic_jacobian(&self) -> JacobianView<'_, T> {
        self.analytic_jacobian.columns(0, self.nq)
    }
}
