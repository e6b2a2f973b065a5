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
use nalgebra::{SMatrix, Vector3};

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
pub struct JointLimits {
    /// Lowest position (rad or m).
    pub lower: f64,
    /// Highest position (rad or m).
    pub upper: f64,
    /// Largest |velocity| (rad/s or m/s).
    pub velocity: f64,
    /// Largest |effort| (N·m or N).
    pub effort: f64,
}

impl JointLimits {
    /// No limits.
    pub const UNLIMITED: JointLimits = JointLimits {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        velocity: f64::INFINITY,
        effort: f64::INFINITY,
    };
}

impl Default for JointLimits {
    fn default() -> Self {
        Self::UNLIMITED
    }
}

/// One movable joint and the rigid body it carries.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Name (from the description).
    pub name: Name,
    /// Revolute or prismatic, about/along local z.
    pub kind: JointKind,
    /// Index of the parent joint, `None` for a joint attached to the base.
    pub parent: Option<usize>,
    /// `parent_from_joint` at q = 0.
    pub placement: Pose,
    /// The carried body's inertia in this joint's frame (all rigidly attached bodies merged).
    pub inertia: Inertia,
    /// Limits.
    pub limits: JointLimits,
    /// Viscous joint damping d (N·m·s/rad, or N·s/m for a prismatic joint): the joint feels
    /// −d·q̇. From a URDF's `<dynamics damping>`; 0 for MDH tables and the paper arm unless set
    /// with [`Model::with_joint_damping`]. The dynamics algorithms (RNEA, CRBA, forward
    /// dynamics) are those of the rigid bodies and leave it out, as Pinocchio's do; the plants
    /// apply it and the controller compensates it.
    pub damping: f64,
}

/// An immutable robot model; see the module documentation.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Name of the robot.
    pub name: Name,
    pub(crate) joints: ArrayVec<Joint, MAX_DOF>,
    /// `last_joint_from_tool`: the tool (tip) frame in the last joint's frame.
    pub tool: Pose,
    /// Name of the tool frame.
    pub tool_name: Name,
    /// Gravity in the base frame (m/s²).
    pub gravity: Vector3<f64>,
    /// `world_from_base` that the builder folded into the first placement (for reference).
    pub base: Pose,
}

impl Model {
    /// Standard gravity, z up.
    pub const DEFAULT_GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

    /// Builds a model from joints already in the internal convention (z-axis joints, parents
    /// before children). Builders call this after folding fixed joints.
    pub fn from_joints(
        name: &str,
        joints: ArrayVec<Joint, MAX_DOF>,
        tool: Pose,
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
    pub fn joints(&self) -> &[Joint] {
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
    pub fn with_gravity(mut self, gravity: Vector3<f64>) -> Self {
        self.gravity = gravity;
        self
    }

    /// Returns a copy with the viscous damping of every joint set (`damping`, one per joint, each
    /// finite and ≥ 0; see [`Joint::damping`]).
    pub fn with_joint_damping(mut self, damping: &[f64]) -> Result<Self, crate::Error> {
        crate::error::check_vector("damping", damping, self.nq())?;
        if let Some(k) = damping.iter().position(|d| *d < 0.0) {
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
    pub fn with_base(mut self, world_from_base: Pose) -> Self {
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

    /// Total mass of the moving bodies.
    pub fn total_mass(&self) -> f64 {
        self.joints.iter().map(|j| j.inertia.mass).sum()
    }
}

/// A `6 × nq` view of a Jacobian in the workspace ([`Data::jacobian`], [`Data::analytic_jacobian`]).
pub type JacobianView<'a> = nalgebra::MatrixView<
    'a,
    f64,
    nalgebra::Const<6>,
    nalgebra::Dyn,
    nalgebra::U1,
    nalgebra::Const<6>,
>;

/// Preallocated workspace for the algorithms on one [`Model`].
///
/// Results live here after a call: e.g. [`crate::rnea`] leaves the torques in `tau`. Only the
/// first `nq` entries/columns of each array are meaningful.
#[derive(Debug, Clone)]
pub struct Data {
    pub(crate) nq: usize,
    /// `parent_from_joint` at the current q.
    pub parent_from_joint: [Pose; MAX_DOF],
    /// `world_from_joint` at the current q.
    pub world_from_joint: [Pose; MAX_DOF],
    /// `world_from_tool` at the current q.
    pub world_from_tool: Pose,
    /// Spatial velocity of each joint frame, in that frame.
    pub velocity: [Motion; MAX_DOF],
    /// Spatial acceleration of each joint frame, in that frame (gravity included by RNEA).
    pub acceleration: [Motion; MAX_DOF],
    /// Spatial force transmitted by each joint, in its frame.
    pub force: [Force; MAX_DOF],
    /// Joint motion subspaces in world axes at the world origin (CRBA).
    pub motion_subspace: [Motion; MAX_DOF],
    /// Composite inertias (CRBA), in world axes about the world origin.
    pub composite: [Inertia; MAX_DOF],
    /// Joint torques/forces.
    pub tau: [f64; MAX_DOF],
    /// Nonlinear effects / scratch vector.
    pub nle: [f64; MAX_DOF],
    /// Joint accelerations from forward dynamics.
    pub ddq: [f64; MAX_DOF],
    /// Joint-space mass matrix (full, symmetric).
    pub mass_matrix: SMatrix<f64, MAX_DOF, MAX_DOF>,
    /// Cholesky factor scratch.
    pub(crate) cholesky: SMatrix<f64, MAX_DOF, MAX_DOF>,
    /// Geometric Jacobian at the tool origin, world axes, `[linear; angular]` rows.
    pub jacobian: SMatrix<f64, 6, MAX_DOF>,
    /// Roll–pitch–yaw analytic Jacobian (see [`crate::analytic_jacobian_rpy`]).
    pub analytic_jacobian: SMatrix<f64, 6, MAX_DOF>,
}

impl Data {
    /// Allocates (on the stack or wherever `Data` lives) the workspace for `model`.
    pub fn new(model: &Model) -> Self {
        Data {
            nq: model.nq(),
            parent_from_joint: [Pose::identity(); MAX_DOF],
            world_from_joint: [Pose::identity(); MAX_DOF],
            world_from_tool: Pose::identity(),
            velocity: [Motion::ZERO; MAX_DOF],
            acceleration: [Motion::ZERO; MAX_DOF],
            force: [Force::ZERO; MAX_DOF],
            motion_subspace: [Motion::ZERO; MAX_DOF],
            composite: [Inertia::ZERO; MAX_DOF],
            tau: [0.0; MAX_DOF],
            nle: [0.0; MAX_DOF],
            ddq: [0.0; MAX_DOF],
            mass_matrix: SMatrix::zeros(),
            cholesky: SMatrix::zeros(),
            jacobian: SMatrix::zeros(),
            analytic_jacobian: SMatrix::zeros(),
        }
    }

    /// The number of joints this workspace was made for.
    pub fn nq(&self) -> usize {
        self.nq
    }

    /// The joint torques of the last RNEA / gravity / nonlinear-effects call.
    pub fn tau(&self) -> &[f64] {
        &self.tau[..self.nq]
    }

    /// The joint accelerations of the last forward-dynamics call.
    pub fn ddq(&self) -> &[f64] {
        &self.ddq[..self.nq]
    }

    /// The `nq × nq` mass matrix of the last CRBA call.
    pub fn mass_matrix(
        &self,
    ) -> nalgebra::MatrixView<
        '_,
        f64,
        nalgebra::Dyn,
        nalgebra::Dyn,
        nalgebra::U1,
        nalgebra::Const<MAX_DOF>,
    > {
        self.mass_matrix.view((0, 0), (self.nq, self.nq))
    }

    /// The `6 × nq` geometric Jacobian of the last Jacobian call.
    pub fn jacobian(&self) -> JacobianView<'_> {
        self.jacobian.columns(0, self.nq)
    }

    /// The `6 × nq` analytic Jacobian of the last analytic-Jacobian call.
    pub fn analytic_jacobian(&self) -> JacobianView<'_> {
        self.analytic_jacobian.columns(0, self.nq)
    }
}
