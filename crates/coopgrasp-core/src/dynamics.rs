//! Newton–Euler dynamics: RNEA (seed eq. 30), CRBA, nonlinear effects, gravity torques, forward
//! dynamics and energies.
//!
//! The equation of motion is `τ = M(q)·q̈ + C(q, q̇)·q̇ + g(q) + Jᵀ·f`, where `f` is the wrench
//! `[force; moment]` that the tool applies **to the environment** (e.g. to the grasped object),
//! in world axes at the tool origin — the seed's convention in eq. 30.
use nalgebra::Vector6;

use crate::error::{check_vector, Error};
use crate::kinematics::{fk_unchecked, joint_motion};
use crate::linalg;
use crate::model::{DataOf, JointKind, Model};
use crate::scalar::Real;
use crate::spatial::{act_force, act_inv_motion, Force, Inertia, Motion};

#[inline(always)]
fn s_dot_force<T: Real>(kind: JointKind, f: &Force<T>) -> T {
    match kind {
        JointKind::Revolute => f.angular.z,
        JointKind::Prismatic => f.linear.z,
    }
}

/// Forward pass of RNEA: velocities, accelerations (with gravity as a base acceleration) and
/// body forces. `a = None` means q̈ = 0.
#[inline(always)]
/// Checks the state `q`, `v` (and the accelerations `a`, where given) against the model's `n`,
/// in that order.
fn check_state<T: Real>(q: &[T], v: &[T], a: Option<&[T]>, n: usize) -> Result<(), Error> {
    check_vector("q", q, n)?;
    check_vector("v", v, n)?;
    if let Some(a) = a {
        check_vector("a", a, n)?;
    }
    Ok(())
}

fn rnea_forward<const D: usize, T: Real>(
    model: &Model<T>,
    data: &mut DataOf<D, T>,
    q: &[T],
    v: &[T],
    a: Option<&[T]>,
    gravity: bool,
) {
    fk_unchecked(model, data, q);
    rnea_forward_placed(model, data, v, a, gravity);
}

/// [`rnea_forward`] from the placements of the last forward-kinematics pass.
#[inline(always)]
fn rnea_forward_placed<const D: usize, T: Real>(
    model: &Model<T>,
    data: &mut DataOf<D, T>,
    v: &[T],
    a: Option<&[T]>,
    gravity: bool,
) {
    let base_acc = Motion {
        linear: if gravity {
            -model.gravity
        } else {
            nalgebra::Vector3::zeros()
        },
        angular: nalgebra::Vector3::zeros(),
    };
    for (i, joint) in model.joints.iter().enumerate() {
        let local = &data.parent_from_joint[i];
        let s_v = joint_motion(joint.kind, v[i]);
        let s_a = joint_motion(joint.kind, a.map_or(T::ZERO, |a| a[i]));
        let (vel, acc) = match joint.parent {
            Some(p) => {
                let vel = act_inv_motion(local, &data.velocity[p]) + s_v;
                let acc = act_inv_motion(local, &data.acceleration[p]) + s_a + vel.cross(&s_v);
                (vel, acc)
            }
            None => (s_v, act_inv_motion(local, &base_acc) + s_a),
        };
        data.velocity[i] = vel;
        data.acceleration[i] = acc;
        let inertia = &joint.inertia;
        data.force[i] = inertia.mul_motion(&acc) + vel.cross_force(&inertia.mul_motion(&vel));
    }
}

#[inline(always)]
fn rnea_backward<const D: usize, T: Real>(model: &Model<T>, data: &mut DataOf<D, T>) {
    for i in (0..model.nq()).rev() {
        let joint = &model.joints[i];
        data.tau[i] = s_dot_force(joint.kind, &data.force[i]);
        if let Some(p) = joint.parent {
            let f = act_force(&data.parent_from_joint[i], &data.force[i]);
            data.force[p] += f;
        }
    }
}

/// The checked RNEA behind [`rnea`], [`rnea_with_tool_wrench`] and [`nonlinear_effects`]:
/// checks `q`, `v`, `a` (q̈ = 0 if `None`) and the tool wrench, then leaves the torques in
/// `data.tau`; returns `nq`.
fn inverse_dynamics<const D: usize, T: Real>(
    model: &Model<T>,
    data: &mut DataOf<D, T>,
    q: &[T],
    v: &[T],
    a: Option<&[T]>,
    tool_wrench: Option<&Vector6<T>>,
) -> Result<usize, Error> {
    check_state(q, v, a, model.nq())?;
    if let Some(tool_wrench) = tool_wrench {
        check_vector("tool_wrench", tool_wrench.as_slice(), 6)?;
    }
    fk_unchecked(model, data, q);
    inverse_dynamics_placed(model, data, v, a, tool_wrench);
    Ok(model.nq())
}

/// RNEA's passes from the placements of the last forward-kinematics pass (inputs checked).
fn inverse_dynamics_placed<const D: usize, T: Real>(
    model: &Model<T>,
    data: &mut DataOf<D, T>,
    v: &[T],
    a: Option<&[T]>,
    tool_wrench: Option<&Vector6<T>>,
) {
    let n = model.nq();
    rnea_forward_placed(model, data, v, a, true);
    if let Some(tool_wrench) = tool_wrench.filter(|_| n > 0) {
        // Express the wrench in the last joint's frame, moment about its origin.
        let frame = &data.world_from_joint[n - 1];
        let r = frame.rotation.matrix();
        let f_world = tool_wrench.fixed_rows::<3>(0).into_owned();
        let arm = data.world_from_tool.translation.vector - frame.translation.vector;
        let m_world = tool_wrench.fixed_rows::<3>(3).into_owned() + arm.cross(&f_world);
        data.force[n - 1] += Force {
            linear: r.tr_mul(&f_world),
            angular: r.tr_mul(&m_world),
        };
    }
    rnea_backward(model, data);
}

/// Inverse dynamics `τ = M(q)q̈ + C(q,q̇)q̇ + g(q)`; the torques are left in `data.tau` and
/// returned as a slice.
pub fn rnea<'d, const D: usize, T: Real>(
    model: &Model<T>,
    data: &'d mut DataOf<D, T>,
    q: &[T],
    v: &[T],
    a: &[T],
) -> Result<&'d [T], Error> {
    data.check_capacity(model)?;
    let n = inverse_dynamics(model, data, q, v, Some(a), None)?;
    Ok(&data.tau[..n])
}

/// Inverse dynamics with the tool applying the wrench `tool_wrench = [f; n]` (world axes, moment
/// about the tool origin) to its environment: `τ = M q̈ + H + Jᵀ f` (seed eq. 30).
pub fn rnea_with_tool_wrench<'d, const D: usize, T: Real>(
    model: &Model<T>,
    data: &'d mut DataOf<D, T>,
    q: &[T],
    v: &[T],
    a: &[T],
    tool_wrench: &Vector6<T>,
) -> Result<&'d [T], Error> {
    data.check_capacity(model)?;
    let n = inverse_dynamics(model, data, q, v, Some(a), Some(tool_wrench))?;
    Ok(&data.tau[..n])
}

/// [`rnea_with_tool_wrench`] from the placements of the last forward-kinematics pass (as
/// [`crate::point_jacobian`] uses them), for a caller that has just run
/// [`crate::forward_kinematics`] or [`crate::jacobian`] at the same `q` (the controller, once
/// per arm and tick): the same torques, bit for bit, without a second pass. `v`, `a`: `nq`.
pub fn rnea_with_tool_wrench_from_placements<'d, const D: usize, T: Real>(
    model: &Model<T>,
    data: &'d mut DataOf<D, T>,
    v: &[T],
    a: &[T],
    tool_wrench: &Vector6<T>,
) -> Result<&'d [T], Error> {
    data.check_capacity(model)?;
    let n = model.nq();
    check_vector("v", v, n)?;
    check_vector("a", a, n)?;
    check_vector("tool_wrench", tool_wrench.as_slice(), 6)?;
    inverse_dynamics_placed(model, data, v, Some(a), Some(tool_wrench));
    Ok(&data.tau[..n])
}

/// Nonlinear effects `H(q, q̇) = C(q, q̇)q̇ + g(q)` (RNEA with q̈ = 0), in `data.nle`.
pub fn nonlinear_effects<'d, const D: usize, T: Real>(
    model: &Model<T>,
    data: &'d mut DataOf<D, T>,
    q: &[T],
    v: &[T],
) -> Result<&'d [T], Error> {
    data.check_capacity(model)?;
    let n = inverse_dynamics(model, data, q, v, None, None)?;
    data.nle[..n].copy_from_slice(&data.tau[..n]);
    Ok(&data.nle[..n])
}

/// Gravity torques `g(q)` (RNEA with q̇ = q̈ = 0), in `data.tau`.
pub fn gravity_torques<'d, const D: usize, T: Real>(
    model: &Model<T>,
    data: &'d mut DataOf<D, T>,
    q: &[T],
) -> Result<&'d [T], Error> {
    data.check_capacity(model)?;
    let n = model.nq();
    check_vector("q", q, n)?;
    let zeros = [T::ZERO; D];
    rnea_forward(model, data, q, &zeros[..n], None, true);
    rnea_backward(model, data);
    Ok(&data.tau[..n])
}

/// What a constrained-dynamics step needs at (q, v) — the tool placement (returned), the tool
/// Jacobian (`data.jacobian`), its drift J̇q̇ (returned), the mass matrix (`data.mass_matrix`)
/// and the nonlinear effects H(q, q̇) (`data.nle`) — from one forward-kinematics pass instead
/// of one per algorithm (the model plant evaluates all five for every arm at every RK4
/// stage). The placement, Jacobian, mass matrix and nonlinear effects equal, bit for bit, what
/// [`crate::forward_kinematics`], [`crate::jacobian`], [`crba`] and [`nonlinear_effects`]
/// give; the drift comes from RNEA's velocity pass (gravity taken out) and equals
/// [`crate::jacobian_drift`]'s to rounding (≤ 2e-15·(1 + |J̇q̇| + |g|), tested).
/// `q`, `v`: `nq` each.
pub fn dynamics_terms<const D: usize, T: Real>(
    model: &Model<T>,
    data: &mut DataOf<D, T>,
    q: &[T],
    v: &[T],
) -> Result<(crate::Pose<T>, Vector6<T>), Error> {
    data.check_capacity(model)?;
    let n = model.nq();
    check_state(q, v, None, n)?;
    fk_unchecked(model, data, q);
    let tool = data.world_from_tool;
    crate::kinematics::jacobian_placed(model, data);
    crba_unchecked(model, data);
    rnea_forward_placed(model, data, v, None, true);
    // The drift from RNEA's own forward pass (q̈ = 0): its accelerations carry the uniform
    // field −g on top of J̇q̇, which a rigid motion transports unchanged (no angular part), so
    // it is taken out in world axes — one velocity pass fewer.
    let drift = if n == 0 {
        Vector6::zeros()
    } else {
        let with_gravity = crate::kinematics::tool_drift(
            model,
            data,
            &data.velocity[n - 1],
            &data.acceleration[n - 1],
        );
        let linear = with_gravity.fixed_rows::<3>(0) + model.gravity;
        Vector6::new(
            linear.x,
            linear.y,
            linear.z,
            with_gravity[3],
            with_gravity[4],
            with_gravity[5],
        )
    };
    rnea_backward(model, data);
    data.nle[..n].copy_from_slice(&data.tau[..n]);
    Ok((tool, drift))
}

/// Joint-space mass matrix `M(q)` by the composite-rigid-body algorithm, into
/// `data.mass_matrix` (both triangles filled).
pub fn crba<const D: usize, T: Real>(
    model: &Model<T>,
    data: &mut DataOf<D, T>,
    q: &[T],
) -> Result<(), Error> {
    data.check_capacity(model)?;
    let n = model.nq();
    check_vector("q", q, n)?;
    fk_unchecked(model, data, q);
    crba_unchecked(model, data);
    Ok(())
}

/// The joint's motion subspace in world axes, referred to the world origin: `[p × a; a]` for a
/// revolute joint with axis `a` through `p`, `[a; 0]` for a prismatic joint.
#[inline(always)]
fn world_motion_subspace<T: Real>(kind: JointKind, world_from_joint: &crate::Pose<T>) -> Motion<T> {
    let axis = world_from_joint.rotation.matrix().column(2).into_owned();
    match kind {
        JointKind::Revolute => Motion {
            linear: world_from_joint.translation.vector.cross(&axis),
            angular: axis,
        },
        JointKind::Prismatic => Motion {
            linear: axis,
            angular: nalgebra::Vector3::zeros(),
        },
    }
}

/// CRBA in world axes (as Pinocchio does): composite inertias are sums of world-frame body
/// inertias, and `M[j,i] = S_jᵀ (I_i^c S_i)` is a 6-term dot product, instead of transforming a
/// force up the chain for every entry.
#[inline]
fn crba_unchecked<const D: usize, T: Real>(model: &Model<T>, data: &mut DataOf<D, T>) {
    let n = model.nq();
    if model.is_serial() {
        // One backward sweep with the running sum in registers.
        let mut subtree = Inertia::ZERO;
        for i in (0..n).rev() {
            subtree = subtree.add(
                &model.joints[i]
                    .inertia
                    .transformed(&data.world_from_joint[i]),
            );
            data.composite[i] = subtree;
        }
    } else {
        for i in 0..n {
            data.composite[i] = model.joints[i]
                .inertia
                .transformed(&data.world_from_joint[i]);
        }
        for i in (0..n).rev() {
            if let Some(p) = model.joints[i].parent {
                let child = data.composite[i];
                data.composite[p] = data.composite[p].add(&child);
            }
        }
    }
    for i in 0..n {
        let s_i = world_motion_subspace(model.joints[i].kind, &data.world_from_joint[i]);
        data.motion_subspace[i] = s_i;
        let f = data.composite[i].mul_motion(&s_i);
        data.mass_matrix[(i, i)] = s_i.dot(&f);
        let mut j = i;
        while let Some(p) = model.joints[j].parent {
            j = p;
            let m = data.motion_subspace[j].dot(&f);
            data.mass_matrix[(i, j)] = m;
            data.mass_matrix[(j, i)] = m;
        }
    }
}

/// Forward dynamics `q̈ = M(q)⁻¹ (τ − H(q, q̇))`, into `data.ddq`. Returns an error if `M` is
/// not positive definite (a massless chain).
pub fn forward_dynamics<'d, const D: usize, T: Real>(
    model: &Model<T>,
    data: &'d mut DataOf<D, T>,
    q: &[T],
    v: &[T],
    tau: &[T],
) -> Result<&'d [T], Error> {
    data.check_capacity(model)?;
    let n = model.nq();
    check_vector("tau", tau, n)?;
    nonlinear_effects(model, data, q, v)?;
    crba_unchecked(model, data);
    for i in 0..n {
        data.ddq[i] = tau[i] - data.nle[i];
    }
    // Cholesky of the leading n×n block in the workspace's scratch matrix (nalgebra's
    // decompositions need owned, exactly-sized matrices; this block lives in a fixed-capacity
    // array). Only the lower triangle is read.
    for j in 0..n {
        for i in j..n {
            data.cholesky[(i, j)] = data.mass_matrix[(i, j)];
        }
    }
    linalg::cholesky_in_place(&mut data.cholesky, n, T::ZERO)
        .map_err(|e| e.into_error("mass matrix (a massless subchain?)"))?;
    linalg::cholesky_solve_in_place(&data.cholesky, n, &mut data.ddq[..n]);
    Ok(&data.ddq[..n])
}

/// Kinetic energy `½ q̇ᵀ M q̇` (from body velocities).
pub fn kinetic_energy<const D: usize, T: Real>(
    model: &Model<T>,
    data: &mut DataOf<D, T>,
    q: &[T],
    v: &[T],
) -> Result<T, Error> {
    data.check_capacity(model)?;
    let n = model.nq();
    check_state(q, v, None, n)?;
    rnea_forward(model, data, q, v, None, false);
    let mut e = T::ZERO;
    for i in 0..n {
        let vel = &data.velocity[i];
        e += T::lit(0.5) * vel.dot(&model.joints[i].inertia.mul_motion(vel));
    }
    Ok(e)
}

/// Potential energy `−Σ mᵢ g·cᵢ` (zero at the base origin).
pub fn potential_energy<const D: usize, T: Real>(
    model: &Model<T>,
    data: &mut DataOf<D, T>,
    q: &[T],
) -> Result<T, Error> {
    data.check_capacity(model)?;
    check_vector("q", q, model.nq())?;
    fk_unchecked(model, data, q);
    let mut e = T::ZERO;
    for (i, joint) in model.joints.iter().enumerate() {
        let frame = &data.world_from_joint[i];
        let h_world = frame.rotation.matrix() * joint.inertia.first_moment
            + frame.translation.vector * joint.inertia.mass;
        e -= model.gravity.dot(&h_world);
    }
    Ok(e)
}
