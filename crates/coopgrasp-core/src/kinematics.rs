//! Forward kinematics, geometric and analytic Jacobians, and the Jacobian drift `J̇·q̇`.
//!
//! All Jacobians here are 6 × nq with rows `[linear; angular]` in world axes, taken at the tool
//! origin (Pinocchio's `LOCAL_WORLD_ALIGNED`), unless a point is given.
use nalgebra::{Matrix3, Vector3, Vector6};

use crate::error::{check_vector, Error};
use crate::math;
use crate::model::{DataOf, Joint, JointKind, Model};
use crate::rpy;
use crate::scalar::Real;
use crate::spatial::{act_inv_motion, pose, Motion, Pose};

/// `parent_from_joint` at position `q`: the constant placement followed by `Rz(q)` or `Tz(q)`.
#[inline(always)]
pub(crate) fn joint_transform<T: Real>(joint: &Joint<T>, q: T) -> Pose<T> {
    let r = joint.placement.rotation.matrix();
    let t = joint.placement.translation.vector;
    match joint.kind {
        JointKind::Revolute => {
            let (s, c) = math::sin_cos(q);
            let c0 = r.column(0);
            let c1 = r.column(1);
            let mut m = *r;
            m.set_column(0, &(c0 * c + c1 * s));
            m.set_column(1, &(c1 * c - c0 * s));
            pose(m, t)
        }
        JointKind::Prismatic => pose(*r, t + r.column(2) * q),
    }
}

/// The joint's motion subspace applied to a rate: `S·q̇` in the joint's own frame.
#[inline(always)]
pub(crate) fn joint_motion<T: Real>(kind: JointKind, rate: T) -> Motion<T> {
    match kind {
        JointKind::Revolute => Motion {
            linear: Vector3::zeros(),
            angular: Vector3::new(T::ZERO, T::ZERO, rate),
        },
        JointKind::Prismatic => Motion {
            linear: Vector3::new(T::ZERO, T::ZERO, rate),
            angular: Vector3::zeros(),
        },
    }
}

/// Placements of every joint frame and of the tool frame: fills `data.parent_from_joint`,
/// `data.world_from_joint` and `data.world_from_tool`, and returns `world_from_tool`.
pub fn forward_kinematics<const D: usize, T: Real>(
    model: &Model<T>,
    data: &mut DataOf<D, T>,
    q: &[T],
) -> Result<Pose<T>, Error> {
    data.check_capacity(model)?;
    check_vector("q", q, model.nq())?;
    fk_unchecked(model, data, q);
    Ok(data.world_from_tool)
}

#[inline]
pub(crate) fn fk_unchecked<const D: usize, T: Real>(
    model: &Model<T>,
    data: &mut DataOf<D, T>,
    q: &[T],
) {
    for (i, joint) in model.joints.iter().enumerate() {
        let local = joint_transform(joint, q[i]);
        data.parent_from_joint[i] = local;
        data.world_from_joint[i] = match joint.parent {
            Some(p) => data.world_from_joint[p] * local,
            None => local,
        };
    }
    data.world_from_tool = match model.nq() {
        0 => model.tool,
        n => data.world_from_joint[n - 1] * model.tool,
    };
}

/// Whether joint `j` lies on the path from the base to joint `i` (serial chains: `j ≤ i`).
#[inline]
fn supports<T: Real>(model: &Model<T>, j: usize, mut i: usize) -> bool {
    loop {
        if i == j {
            return true;
        }
        match model.joints[i].parent {
            Some(p) => i = p,
            None => return false,
        }
    }
}

/// Fills column `j` of a point Jacobian for a point at `point` (world) moved by joint `i`.
#[inline(always)]
fn jacobian_column<const D: usize, T: Real>(
    model: &Model<T>,
    data: &DataOf<D, T>,
    j: usize,
    point: &Vector3<T>,
) -> Vector6<T> {
    let frame = &data.world_from_joint[j];
    let axis = frame.rotation.matrix().column(2).into_owned();
    match model.joints[j].kind {
        JointKind::Revolute => {
            let lin = axis.cross(&(point - frame.translation.vector));
            Vector6::new(lin.x, lin.y, lin.z, axis.x, axis.y, axis.z)
        }
        JointKind::Prismatic => Vector6::new(axis.x, axis.y, axis.z, T::ZERO, T::ZERO, T::ZERO),
    }
}

/// Geometric Jacobian at the tool origin (world axes, `[linear; angular]`) into `data.jacobian`.
/// Runs forward kinematics first.
pub fn jacobian<const D: usize, T: Real>(
    model: &Model<T>,
    data: &mut DataOf<D, T>,
    q: &[T],
) -> Result<(), Error> {
    data.check_capacity(model)?;
    check_vector("q", q, model.nq())?;
    fk_unchecked(model, data, q);
    jacobian_placed(model, data);
    Ok(())
}

/// The tool Jacobian from the placements of the last forward-kinematics pass.
#[inline]
pub(crate) fn jacobian_placed<const D: usize, T: Real>(model: &Model<T>, data: &mut DataOf<D, T>) {
    let point = data.world_from_tool.translation.vector;
    for j in 0..model.nq() {
        let col = jacobian_column(model, data, j, &point);
        data.jacobian.set_column(j, &col);
    }
}

/// Jacobian of a point rigidly attached to joint `body`'s frame, at `point_world` (world
/// coordinates), written into `out` (6 × nq, world axes). Uses the placements of the last
/// forward-kinematics call. Columns of joints that do not move `body` are zero.
pub fn point_jacobian<const D: usize, T: Real>(
    model: &Model<T>,
    data: &DataOf<D, T>,
    body: usize,
    point_world: &Vector3<T>,
    out: &mut nalgebra::SMatrix<T, 6, D>,
) -> Result<(), Error> {
    data.check_capacity(model)?;
    if body >= model.nq() {
        return Err(Error::Dimension {
            what: "body index",
            expected: model.nq(),
            got: body,
        });
    }
    for j in 0..model.nq() {
        if supports(model, j, body) {
            out.set_column(j, &jacobian_column(model, data, j, point_world));
        } else {
            out.set_column(j, &Vector6::zeros());
        }
    }
    Ok(())
}

/// The drift `J̇(q, q̇)·q̇` of the tool-origin Jacobian: the tool's classical acceleration
/// `[p̈; ω̇]` (world axes) when `q̈ = 0`.
pub fn jacobian_drift<const D: usize, T: Real>(
    model: &Model<T>,
    data: &mut DataOf<D, T>,
    q: &[T],
    v: &[T],
) -> Result<Vector6<T>, Error> {
    data.check_capacity(model)?;
    check_vector("q", q, model.nq())?;
    check_vector("v", v, model.nq())?;
    fk_unchecked(model, data, q);
    Ok(drift_placed(model, data, v))
}

/// [`jacobian_drift`] from the placements of the last forward-kinematics pass (as
/// [`point_jacobian`] uses them), for a caller that has just run [`forward_kinematics`] or
/// [`jacobian`] at the same `q`: the same numbers, bit for bit, without a second pass. `v`:
/// `nq`.
pub fn jacobian_drift_from_placements<const D: usize, T: Real>(
    model: &Model<T>,
    data: &mut DataOf<D, T>,
    v: &[T],
) -> Result<Vector6<T>, Error> {
    data.check_capacity(model)?;
    check_vector("v", v, model.nq())?;
    Ok(drift_placed(model, data, v))
}

/// J̇q̇ at the tool from the placements of the last forward-kinematics pass (fills
/// `data.velocity` and `data.acceleration`).
#[inline]
pub(crate) fn drift_placed<const D: usize, T: Real>(
    model: &Model<T>,
    data: &mut DataOf<D, T>,
    v: &[T],
) -> Vector6<T> {
    for (i, joint) in model.joints.iter().enumerate() {
        let local = &data.parent_from_joint[i];
        let s_v = joint_motion(joint.kind, v[i]);
        let (vel, acc) = match joint.parent {
            Some(p) => {
                let vel = act_inv_motion(local, &data.velocity[p]) + s_v;
                let acc = act_inv_motion(local, &data.acceleration[p]) + vel.cross(&s_v);
                (vel, acc)
            }
            None => (s_v, Motion::ZERO),
        };
        data.velocity[i] = vel;
        data.acceleration[i] = acc;
    }
    let n = model.nq();
    if n == 0 {
        return Vector6::zeros();
    }
    tool_drift(
        model,
        data,
        &data.velocity[n - 1],
        &data.acceleration[n - 1],
    )
}

/// The tool's classical acceleration `[a; α]` in world axes from the last joint's spatial
/// velocity and acceleration (its own frame) — J̇q̇ when the joint accelerations are zero.
#[inline(always)]
pub(crate) fn tool_drift<const D: usize, T: Real>(
    model: &Model<T>,
    data: &DataOf<D, T>,
    last_velocity: &Motion<T>,
    last_acceleration: &Motion<T>,
) -> Vector6<T> {
    let vt = act_inv_motion(&model.tool, last_velocity);
    let at = act_inv_motion(&model.tool, last_acceleration);
    let r = data.world_from_tool.rotation.matrix();
    let lin = r * (at.linear + vt.angular.cross(&vt.linear));
    let ang = r * at.angular;
    Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
}

/// Analytic Jacobian for position + roll–pitch–yaw `[x, y, z, φ, θ, ψ]` (seed eqs. 5–7):
/// `J_a = diag(I₃, Ω_r(φ, θ, ψ)) · J` into `data.analytic_jacobian`, with `Ω_r` from
/// [`rpy::rpy_rates_from_angular_velocity`]. Refuses configurations within `tolerance` of the
/// θ = ±π/2 singularity.
pub fn analytic_jacobian_rpy<const D: usize, T: Real>(
    model: &Model<T>,
    data: &mut DataOf<D, T>,
    q: &[T],
    tolerance: T,
) -> Result<(), Error> {
    data.check_capacity(model)?;
    jacobian(model, data, q)?;
    let angles = rpy::rpy_from_rotation(data.world_from_tool.rotation.matrix());
    let omega: Matrix3<T> = rpy::rpy_rates_from_angular_velocity(angles, tolerance)?;
    for j in 0..model.nq() {
        let col = data.jacobian.column(j);
        let ang = omega * Vector3::new(col[3], col[4], col[5]);
        data.analytic_jacobian.set_column(
            j,
            &Vector6::new(col[0], col[1], col[2], ang.x, ang.y, ang.z),
        );
    }
    Ok(())
}
