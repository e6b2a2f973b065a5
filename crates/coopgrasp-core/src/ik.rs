//! Inverse kinematics: the closed form of the paper arm (all branches, nearest to a seed) and a
//! general damped-least-squares (Levenberg–Marquardt) solver with joint limits.
//!
//! An unreachable target is an [`IkError::Unreachable`] carrying the residual of the best
//! configuration found — never a silently wrong answer.
use arrayvec::ArrayVec;
use nalgebra::{Matrix6, Vector3, Vector6};

use crate::error::{check_finite, check_vector, Error};
use crate::kinematics::{fk_unchecked, jacobian};
use crate::math;
use crate::model::{ClosedFormIk, Data, JointKind, Model, MAX_DOF};
use crate::paper_arm::PaperArmGeometry;
use crate::spatial::{log_rotation, Pose};

/// Tolerances and iteration limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSettings {
    /// Accepted position error (m).
    pub position_tolerance: f64,
    /// Accepted orientation error (rad).
    pub orientation_tolerance: f64,
    /// Iteration limit of the numerical solver.
    pub max_iterations: usize,
    /// Initial Levenberg–Marquardt damping λ.
    pub initial_damping: f64,
}

impl Default for IkSettings {
    fn default() -> Self {
        IkSettings {
            position_tolerance: 1e-10,
            orientation_tolerance: 1e-10,
            max_iterations: 500,
            initial_damping: 1e-3,
        }
    }
}

/// A configuration reaching the target.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Joint positions.
    pub q: ArrayVec<f64, MAX_DOF>,
    /// Remaining position error (m).
    pub position_residual: f64,
    /// Remaining orientation error (rad).
    pub orientation_residual: f64,
    /// Iterations used (0 for the closed form).
    pub iterations: usize,
}

/// Why no configuration was returned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// Bad input.
    #[error(transparent)]
    Input(#[from] Error),
    /// No configuration within the joint limits reaches the target; `best` is the closest found.
    #[error("target unreachable: best configuration leaves {position_residual:.3e} m and {orientation_residual:.3e} rad of error")]
    Unreachable {
        /// Position error of `best` (m).
        position_residual: f64,
        /// Orientation error of `best` (rad).
        orientation_residual: f64,
        /// The closest configuration found (within the limits).
        best: ArrayVec<f64, MAX_DOF>,
    },
}

/// World-aligned 6-D pose error `[p_target − p; log(R_target Rᵀ)]`.
fn pose_error(target: &Pose, current: &Pose) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = log_rotation(&(target.rotation.matrix() * current.rotation.matrix().transpose()));
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

fn residuals(e: &Vector6<f64>) -> (f64, f64) {
    (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm())
}

fn check_target(target: &Pose) -> Result<(), Error> {
    check_finite("target", target.translation.vector.as_slice())?;
    check_finite("target", target.rotation.matrix().as_slice())?;
    let r = target.rotation.matrix();
    let ortho = (r.transpose() * r - nalgebra::Matrix3::identity())
        .abs()
        .max();
    if ortho > 1e-6 || r.determinant() < 0.0 {
        return Err(Error::InvalidParameter {
            joint: 0,
            name: crate::model::name("target"),
            message: "target rotation is not a rotation matrix",
        });
    }
    Ok(())
}

/// Inverse kinematics of the tool frame: the model's closed form when it has one (then polished
/// by the numerical solver), otherwise [`ik_dls`] from `seed`.
pub fn ik(
    model: &Model,
    data: &mut Data,
    target: &Pose,
    seed: &[f64],
    settings: &IkSettings,
) -> Result<IkSolution, IkError> {
    match &model.closed_form_ik {
        Some(ClosedFormIk::PaperArm(geometry)) => {
            paper_arm_ik(model, data, geometry, target, seed, settings)
        }
        None => ik_dls(model, data, target, seed, settings),
    }
}

/// Damped least squares with adaptive (Levenberg–Marquardt) damping, clamping to the joint
/// position limits after every step.
pub fn ik_dls(
    model: &Model,
    data: &mut Data,
    target: &Pose,
    seed: &[f64],
    settings: &IkSettings,
) -> Result<IkSolution, IkError> {
    let n = model.nq();
    check_vector("seed", seed, n)?;
    check_target(target)?;
    let mut q: ArrayVec<f64, MAX_DOF> = seed.iter().copied().collect();
    clamp_to_limits(model, &mut q);
    let mut trial = q.clone();
    fk_unchecked(model, data, &q);
    let mut err = pose_error(target, &data.world_from_tool);
    let mut cost = err.norm_squared();
    let mut lambda = settings.initial_damping;
    for iteration in 0..settings.max_iterations {
        let (ep, eo) = residuals(&err);
        if ep <= settings.position_tolerance && eo <= settings.orientation_tolerance {
            return Ok(IkSolution {
                q,
                position_residual: ep,
                orientation_residual: eo,
                iterations: iteration,
            });
        }
        jacobian(model, data, &q)?;
        // The full fixed-size Jacobian: its columns beyond nq are zero, and fixed sizes keep
        // this allocation-free without an allocator. Joints at a limit whose step would push
        // them further out are frozen (their column removed) and the step recomputed, so the
        // remaining joints do the work instead of the step being clipped away.
        let mut j = data.jacobian;
        let mut dq = nalgebra::SVector::<f64, MAX_DOF>::zeros();
        for _ in 0..=n {
            let jjt: Matrix6<f64> = j * j.transpose() + Matrix6::identity() * (lambda * lambda);
            let Some(chol) = jjt.cholesky() else { break };
            dq = j.transpose() * chol.solve(&err);
            let mut frozen_any = false;
            for i in 0..n {
                let limits = model.joints()[i].limits;
                let pushes_out =
                    (q[i] <= limits.lower && dq[i] < 0.0) || (q[i] >= limits.upper && dq[i] > 0.0);
                if pushes_out && j.column(i).iter().any(|x| *x != 0.0) {
                    j.column_mut(i).fill(0.0);
                    frozen_any = true;
                }
            }
            if !frozen_any {
                break;
            }
        }
        for i in 0..n {
            trial[i] = q[i] + dq[i];
        }
        clamp_to_limits(model, &mut trial);
        fk_unchecked(model, data, &trial);
        let trial_err = pose_error(target, &data.world_from_tool);
        let trial_cost = trial_err.norm_squared();
        if trial_cost < cost {
            q.clone_from(&trial);
            err = trial_err;
            cost = trial_cost;
            lambda = (lambda * 0.3).max(1e-12);
        } else {
            lambda *= 5.0;
            if lambda > 1e6 {
                break; // stuck at a local minimum of the error (out of reach or at a limit)
            }
        }
    }
    let (ep, eo) = residuals(&err);
    if ep <= settings.position_tolerance && eo <= settings.orientation_tolerance {
        return Ok(IkSolution {
            q,
            position_residual: ep,
            orientation_residual: eo,
            iterations: settings.max_iterations,
        });
    }
    Err(IkError::Unreachable {
        position_residual: ep,
        orientation_residual: eo,
        best: q,
    })
}

fn clamp_to_limits(model: &Model, q: &mut [f64]) {
    for (x, j) in q.iter_mut().zip(model.joints()) {
        *x = x.clamp(j.limits.lower, j.limits.upper);
    }
}

fn within_limits(model: &Model, q: &[f64]) -> bool {
    q.iter()
        .zip(model.joints())
        .all(|(x, j)| *x >= j.limits.lower - 1e-12 && *x <= j.limits.upper + 1e-12)
}

/// Moves revolute angles by multiples of 2π towards the seed, when the limits allow.
fn nearest_turn(model: &Model, q: &mut [f64], seed: &[f64]) {
    for i in 0..q.len() {
        if model.joints()[i].kind != JointKind::Revolute {
            continue;
        }
        let limits = model.joints()[i].limits;
        let two_pi = 2.0 * core::f64::consts::PI;
        let k = math::floor((seed[i] - q[i]) / two_pi + 0.5);
        let shifted = q[i] + k * two_pi;
        if shifted >= limits.lower && shifted <= limits.upper {
            q[i] = shifted;
        }
    }
}

/// All closed-form solutions of the paper arm for a tool target (up to 4 = 2 arm × 2 wrist
/// branches), before limits are applied.
pub fn paper_arm_ik_branches(
    model: &Model,
    data: &mut Data,
    geometry: &PaperArmGeometry,
    target: &Pose,
    seed: &[f64],
) -> ArrayVec<[f64; 6], 4> {
    let mut out = ArrayVec::new();
    let local = geometry.world_from_base.inverse() * target;
    let r06 = local.rotation.matrix();
    let wrist = local.translation.vector - r06.column(2) * geometry.tool_length;
    let u = wrist - Vector3::new(0.0, 0.0, geometry.shoulder_height);
    let rho = math::sqrt(u.x * u.x + u.y * u.y);
    let reach = u.norm();
    let q3 = reach - geometry.boom_offset - geometry.forearm;
    let q1a = if rho > 1e-12 {
        math::atan2(u.y, u.x)
    } else {
        seed[0]
    };
    let arms = [
        (q1a, math::atan2(u.z, rho)),
        (
            math::wrap_angle(q1a + core::f64::consts::PI),
            math::atan2(u.z, -rho),
        ),
    ];
    for (q1, q2) in arms {
        let mut q = [q1, q2, q3, 0.0, 0.0, 0.0];
        fk_unchecked(model, data, &q);
        // Orientation of frame 3 in the base frame.
        let r03 = geometry.world_from_base.rotation.matrix().transpose()
            * data.world_from_joint[2].rotation.matrix();
        let r36 = r03.transpose() * r06;
        // R₃₆ = Rz(θ₄)·Ry(θ₅)·Rz(θ₆) (ZYZ Euler angles of the spherical wrist).
        let s5 = math::sqrt(r36[(0, 2)] * r36[(0, 2)] + r36[(1, 2)] * r36[(1, 2)]);
        if s5 < 1e-9 {
            // Wrist singular: θ₄ + θ₆ (or θ₄ − θ₆) is determined; keep θ₄ at the seed.
            let q5 = if r36[(2, 2)] > 0.0 {
                0.0
            } else {
                core::f64::consts::PI
            };
            let q4 = seed[3];
            let phi = math::atan2(r36[(1, 0)], r36[(0, 0)]);
            let q6 = if q5 == 0.0 { phi - q4 } else { q4 - phi };
            q[3] = q4;
            q[4] = q5;
            q[5] = math::wrap_angle(q6);
            let _ = out.try_push(q);
            continue;
        }
        for sign in [1.0, -1.0] {
            q[4] = math::atan2(sign * s5, r36[(2, 2)]);
            q[3] = math::atan2(sign * r36[(1, 2)], sign * r36[(0, 2)]);
            q[5] = math::atan2(sign * r36[(2, 1)], -sign * r36[(2, 0)]);
            let _ = out.try_push(q);
        }
    }
    out
}

fn paper_arm_ik(
    model: &Model,
    data: &mut Data,
    geometry: &PaperArmGeometry,
    target: &Pose,
    seed: &[f64],
    settings: &IkSettings,
) -> Result<IkSolution, IkError> {
    check_vector("seed", seed, model.nq())?;
    check_target(target)?;
    let mut best: Option<(f64, [f64; 6])> = None;
    let mut closest: Option<(f64, [f64; 6])> = None;
    for mut q in paper_arm_ik_branches(model, data, geometry, target, seed) {
        nearest_turn(model, &mut q, seed);
        let mut clamped = q;
        clamp_to_limits(model, &mut clamped);
        fk_unchecked(model, data, &clamped);
        let (ep, eo) = residuals(&pose_error(target, &data.world_from_tool));
        if closest.is_none_or(|(c, _)| ep + eo < c) {
            closest = Some((ep + eo, clamped));
        }
        if !within_limits(model, &q) {
            continue;
        }
        let distance: f64 = q.iter().zip(seed).map(|(a, b)| (a - b) * (a - b)).sum();
        if best.is_none_or(|(d, _)| distance < d) {
            best = Some((distance, q));
        }
    }
    match best {
        Some((_, q)) => {
            // Polish to full precision (the closed form is exact up to rounding).
            let mut solution = ik_dls(model, data, target, &q, settings)?;
            solution.iterations = 0;
            Ok(solution)
        }
        None => {
            let (_, q) = closest.unwrap_or((0.0, [0.0; 6]));
            fk_unchecked(model, data, &q);
            let (ep, eo) = residuals(&pose_error(target, &data.world_from_tool));
            Err(IkError::Unreachable {
                position_residual: ep,
                orientation_residual: eo,
                best: q.iter().copied().collect(),
            })
        }
    }
}
