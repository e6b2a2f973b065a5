//! Builder for modified Denavit–Hartenberg (Khalil–Kleinfinger) tables, seed eq. 1:
//! `parent_from_joint = R(z,γ)·T(z,b)·R(x,α)·T(x,d)·R(z,θ)·T(z,r)`, where the joint variable adds
//! to θ (revolute, σ = 0) or to r (prismatic, σ = 1). Fixed frames (σ = 2) are folded into the
//! next placement and their bodies merged into the previous moving body.
use arrayvec::ArrayVec;
use nalgebra::{Matrix3, Rotation3, Translation3, Vector3};

use crate::error::Error;
use crate::model::{name, Joint, JointKind, JointLimits, Model, Name, MAX_DOF};
use crate::scalar::Real;
use crate::spatial::{Inertia, Pose};

/// Khalil's σ: the kind of a row in the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sigma {
    /// σ = 0, the variable is θ.
    Revolute,
    /// σ = 1, the variable is r.
    Prismatic,
    /// σ = 2, no variable.
    Fixed,
}

/// One row of a modified-DH table, plus the body carried by this frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MdhJoint<T: Real = f64> {
    /// Name.
    pub name: Name,
    /// σ.
    pub sigma: Sigma,
    /// γ: rotation about the previous z (rad).
    pub gamma: T,
    /// b: translation along the previous z (m).
    pub b: T,
    /// α: rotation about x (rad).
    pub alpha: T,
    /// d: translation along x (m).
    pub d: T,
    /// θ: rotation about the new z (rad; the offset for a revolute joint).
    pub theta: T,
    /// r: translation along the new z (m; the offset for a prismatic joint).
    pub r: T,
    /// Body mass (kg).
    pub mass: T,
    /// Centre of mass in this frame (m).
    pub com: Vector3<T>,
    /// Inertia about the centre of mass, in this frame's axes (kg·m²).
    pub inertia: Matrix3<T>,
    /// Limits.
    pub limits: JointLimits<T>,
}

impl<T: Real> MdhJoint<T> {
    /// A massless, unlimited row with all parameters zero.
    pub fn new(joint_name: &str, sigma: Sigma) -> Self {
        MdhJoint {
            name: name(joint_name),
            sigma,
            gamma: T::ZERO,
            b: T::ZERO,
            alpha: T::ZERO,
            d: T::ZERO,
            theta: T::ZERO,
            r: T::ZERO,
            mass: T::ZERO,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
            limits: JointLimits::UNLIMITED,
        }
    }
    /// Sets (γ, b, α, d, θ, r).
    pub fn geometry(mut self, gamma: T, b: T, alpha: T, d: T, theta: T, r: T) -> Self {
        self.gamma = gamma;
        self.b = b;
        self.alpha = alpha;
        self.d = d;
        self.theta = theta;
        self.r = r;
        self
    }
    /// Sets the body (mass, centre of mass, inertia about the centre of mass).
    pub fn body(mut self, mass: T, com: Vector3<T>, inertia: Matrix3<T>) -> Self {
        self.mass = mass;
        self.com = com;
        self.inertia = inertia;
        self
    }
    /// Sets the limits.
    pub fn limits(mut self, limits: JointLimits<T>) -> Self {
        self.limits = limits;
        self
    }

    /// This row in another scalar (each number converted once, e.g. an `f64` table to `f32`);
    /// a finite number the scalar cannot hold is [`Error::OutOfRange`].
    pub fn cast<U: Real>(&self) -> Result<MdhJoint<U>, Error> {
        use crate::error::convert;
        let mut com = Vector3::zeros();
        for (o, x) in com.iter_mut().zip(self.com.iter()) {
            *o = convert("centre of mass", *x)?;
        }
        let mut inertia = Matrix3::zeros();
        for (o, x) in inertia.iter_mut().zip(self.inertia.iter()) {
            *o = convert("inertia", *x)?;
        }
        Ok(MdhJoint {
            name: self.name,
            sigma: self.sigma,
            gamma: convert("gamma", self.gamma)?,
            b: convert("b", self.b)?,
            alpha: convert("alpha", self.alpha)?,
            d: convert("d", self.d)?,
            theta: convert("theta", self.theta)?,
            r: convert("r", self.r)?,
            mass: convert("mass", self.mass)?,
            com,
            inertia,
            limits: self.limits.cast()?,
        })
    }

    /// The constant part of eq. 1 (joint variable zero).
    pub fn placement(&self) -> Pose<T> {
        let rz = |a: T| {
            Pose::from_parts(
                Translation3::identity(),
                Rotation3::from_axis_angle(&Vector3::z_axis(), a),
            )
        };
        let rx = |a: T| {
            Pose::from_parts(
                Translation3::identity(),
                Rotation3::from_axis_angle(&Vector3::x_axis(), a),
            )
        };
        let tz = |t: T| {
            Pose::from_parts(
                Translation3::new(T::ZERO, T::ZERO, t),
                Rotation3::identity(),
            )
        };
        let tx = |t: T| {
            Pose::from_parts(
                Translation3::new(t, T::ZERO, T::ZERO),
                Rotation3::identity(),
            )
        };
        rz(self.gamma) * tz(self.b) * rx(self.alpha) * tx(self.d) * rz(self.theta) * tz(self.r)
    }

    fn validate(&self, index: usize) -> Result<(), Error> {
        let bad = |message| Error::InvalidParameter {
            joint: index,
            name: self.name,
            message,
        };
        let numbers = [
            self.gamma, self.b, self.alpha, self.d, self.theta, self.r, self.mass,
        ];
        if numbers.iter().any(|x| !x.is_finite())
            || self.com.iter().any(|x| !x.is_finite())
            || self.inertia.iter().any(|x| !x.is_finite())
        {
            return Err(bad("geometry and inertia must be finite"));
        }
        validate_body(self.mass, &self.inertia).map_err(bad)?;
        if self.limits.lower.is_nan()
            || self.limits.upper.is_nan()
            || self.limits.lower > self.limits.upper
        {
            return Err(bad("lower limit must not exceed upper limit"));
        }
        if !(self.limits.velocity >= T::ZERO) || !(self.limits.effort >= T::ZERO) {
            return Err(bad("velocity and effort limits must be non-negative"));
        }
        Ok(())
    }
}

/// Checks a body's mass and inertia tensor (symmetric, non-negative principal moments obeying
/// the triangle inequality).
pub(crate) fn validate_body<T: Real>(mass: T, inertia: &Matrix3<T>) -> Result<(), &'static str> {
    if mass < T::ZERO {
        return Err("mass must be non-negative");
    }
    let asym = (inertia - inertia.transpose()).abs().max();
    if asym > T::tol(1e-9, 1e-4) * (T::ONE + inertia.abs().max()) {
        return Err("inertia tensor must be symmetric");
    }
    let eig = inertia.symmetric_eigenvalues();
    let tol = T::tol(1e-9, 1e-4) * (T::ONE + inertia.abs().max());
    if eig.iter().any(|&e| e < -tol) {
        return Err("inertia tensor must be positive semi-definite");
    }
    if eig[0] + eig[1] < eig[2] - tol
        || eig[1] + eig[2] < eig[0] - tol
        || eig[0] + eig[2] < eig[1] - tol
    {
        return Err("principal moments of inertia violate the triangle inequality");
    }
    Ok(())
}

/// Builds a [`Model`] from a modified-DH table.
#[derive(Debug, Clone)]
pub struct MdhBuilder<T: Real = f64> {
    name: Name,
    base: Pose<T>,
    rows: ArrayVec<MdhJoint<T>, { 2 * MAX_DOF }>,
    tool: Pose<T>,
    gravity: Vector3<T>,
    overflow: bool,
    /// The first [`MdhBuilder::row`] whose σ is not 0, 1 or 2.
    bad_sigma: Option<usize>,
}

impl<T: Real> MdhBuilder<T> {
    /// An empty table for a robot called `robot_name`.
    #[inline]
    pub fn new(robot_name: &str) -> Self {
        MdhBuilder {
            name: name(robot_name),
            base: Pose::identity(),
            rows: ArrayVec::new(),
            tool: Pose::identity(),
            gravity: Model::DEFAULT_GRAVITY,
            overflow: false,
            bad_sigma: None,
        }
    }
    /// `world_from_base`: where frame 0 sits.
    #[inline]
    pub fn base(mut self, world_from_base: Pose<T>) -> Self {
        self.base = world_from_base;
        self
    }
    /// Appends a row.
    #[inline]
    pub fn joint(mut self, row: MdhJoint<T>) -> Self {
        self.push_joint(row);
        self
    }
    /// [`MdhBuilder::joint`] in place: the builder is 8.5 kB, and a chain of by-value calls
    /// moves it once per row (on a microcontroller's stack, one copy each).
    pub fn push_joint(&mut self, row: MdhJoint<T>) -> &mut Self {
        if self.rows.try_push(row).is_err() {
            self.overflow = true;
        }
        self
    }
    /// Appends a row in the flat table form used by scenario files and Python:
    /// `[σ, γ, b, α, d, θ, r, mass, c_x, c_y, c_z, I_xx, I_yy, I_zz]` (principal inertia about
    /// the centre of mass in this frame's axes), named `joint<k>` (1-based). A σ other than
    /// 0, 1 or 2 makes [`MdhBuilder::build`] fail.
    pub fn row(mut self, row: &[T; 14]) -> Self {
        let index = self.rows.len();
        let mut joint_name = arrayvec::ArrayString::<32>::new();
        let _ = core::fmt::Write::write_fmt(&mut joint_name, format_args!("joint{}", index + 1));
        let sigma = match row[0] {
            x if x == T::ZERO => Sigma::Revolute,
            x if x == T::ONE => Sigma::Prismatic,
            x if x == T::lit(2.0) => Sigma::Fixed,
            _ => {
                self.bad_sigma.get_or_insert(index);
                // A placeholder keeps later rows' names and indices right.
                Sigma::Fixed
            }
        };
        self.joint(
            MdhJoint::new(&joint_name, sigma)
                .geometry(row[1], row[2], row[3], row[4], row[5], row[6])
                .body(
                    row[7],
                    Vector3::new(row[8], row[9], row[10]),
                    Matrix3::from_diagonal(&Vector3::new(row[11], row[12], row[13])),
                ),
        )
    }

    /// `last_frame_from_tool`.
    #[inline]
    pub fn tool(mut self, last_from_tool: Pose<T>) -> Self {
        self.set_tool(last_from_tool);
        self
    }
    /// [`MdhBuilder::tool`] in place.
    pub fn set_tool(&mut self, last_from_tool: Pose<T>) -> &mut Self {
        self.tool = last_from_tool;
        self
    }
    /// Gravity in the base (world) frame.
    #[inline]
    pub fn gravity(mut self, gravity: Vector3<T>) -> Self {
        self.gravity = gravity;
        self
    }

    /// Validates the table and builds the model (the builder is kept: it can build again).
    pub fn build(&self) -> Result<Model<T>, Error> {
        if self.overflow {
            return Err(Error::TooManyJoints { max: MAX_DOF });
        }
        if let Some(joint) = self.bad_sigma {
            return Err(Error::InvalidParameter {
                joint,
                name: self.rows[joint].name,
                message: "sigma must be 0 (revolute), 1 (prismatic) or 2 (fixed)",
            });
        }
        model_from_rows(
            self.name.as_str(),
            self.base,
            &self.rows,
            self.tool,
            self.gravity,
        )
    }
}

/// The model of a validated table's `rows` (what [`MdhBuilder::build`] does after its own
/// checks): `world_from_base` = `base`, `last_frame_from_tool` = `tool`. Takes the rows by
/// reference, so a fixed table (the paper arm's) builds without a builder on the stack.
pub fn model_from_rows<T: Real>(
    robot_name: &str,
    base: Pose<T>,
    rows: &[MdhJoint<T>],
    tool: Pose<T>,
    gravity: Vector3<T>,
) -> Result<Model<T>, Error> {
    let mut model = Model::empty();
    model_from_rows_into(robot_name, base, rows, tool, gravity, &mut model)?;
    Ok(model)
}

/// [`model_from_rows`] into `model` (e.g. a `static` [`Model::empty`]): no model-sized
/// temporary on the stack. On `Err` `model` is left with the rows read so far.
pub fn model_from_rows_into<T: Real>(
    robot_name: &str,
    base: Pose<T>,
    rows: &[MdhJoint<T>],
    tool: Pose<T>,
    gravity: Vector3<T>,
    model: &mut Model<T>,
) -> Result<(), Error> {
    if rows.len() > 2 * MAX_DOF {
        return Err(Error::TooManyJoints { max: MAX_DOF });
    }
    // The joints go straight into the model (no 5 kB joint list moved into it, no model moved
    // out of a `Result` and back: each copy is stack on a microcontroller). Every parent is
    // the joint before, so the parent order `Model::from_joints` checks holds by construction.
    model.name = name(robot_name);
    model.joints.clear();
    model.tool = Pose::identity();
    model.tool_name = name("tool");
    model.gravity = gravity;
    model.base = base;
    let joints = &mut model.joints;
    // Placement accumulated through fixed rows since the last moving joint.
    let mut pending = base;
    for (index, row) in rows.iter().enumerate() {
        row.validate(index)?;
        let frame_placement = pending * row.placement();
        let body = Inertia::from_com(row.mass, row.com, row.inertia);
        match row.sigma {
            Sigma::Fixed => {
                // The fixed frame moves with the previous joint: merge its body there.
                if let Some(last) = joints.last_mut() {
                    last.inertia = last.inertia.add(&body.transformed(&frame_placement));
                }
                pending = frame_placement;
            }
            Sigma::Revolute | Sigma::Prismatic => {
                let parent = joints.len().checked_sub(1);
                let joint = Joint {
                    name: row.name,
                    kind: if row.sigma == Sigma::Revolute {
                        JointKind::Revolute
                    } else {
                        JointKind::Prismatic
                    },
                    parent,
                    placement: frame_placement,
                    inertia: body,
                    limits: row.limits,
                    damping: T::ZERO,
                };
                joints
                    .try_push(joint)
                    .map_err(|_| Error::TooManyJoints { max: MAX_DOF })?;
                pending = Pose::identity();
            }
        }
    }
    model.tool = pending * tool;
    Ok(())
}
