//! Inverse kinematics of the tool frame: the solver contract [`InverseKinematics`], its
//! settings and outcome types, and the general damped-least-squares (Levenberg–Marquardt)
//! solver with joint limits ([`DampedLeastSquares`]: [`ik_dls`] from one start, restarted by
//! [`ik_multi_start`] from deterministic starts spread over the limits when the seed's local
//! minimum is not the target). Closed forms for particular
//! geometries implement the same trait beside their robot (the paper arm's:
//! [`crate::paper_arm::PaperArmIk`]); [`crate::ik_method`] picks one for a model.
//!
//! An unreachable target is an [`IkError::Unreachable`] carrying the residual of the best
//! configuration found — never a silently wrong answer.
use arrayvec::ArrayVec;
use nalgebra::{Matrix6, Vector6};

use crate::error::{check_finite, check_vector, Error};
use crate::kinematics::{fk_unchecked, jacobian};
use crate::math;
use crate::model::{Data, JointKind, Model, MAX_DOF};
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
    /// Starts of the numerical solver ([`ik_multi_start`]): the seed, then `starts − 1`
    /// deterministic configurations spread over the limits; 1 solves from the seed alone.
    pub starts: usize,
    /// Which deterministic sequence of starts (the same value gives the same starts).
    pub start_sequence: u64,
}

impl Default for IkSettings {
    fn default() -> Self {
        IkSettings {
            position_tolerance: 1e-10,
            orientation_tolerance: 1e-10,
            max_iterations: 500,
            initial_damping: 1e-3,
            starts: 32,
            start_sequence: 0,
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
pub(crate) fn pose_error(target: &Pose, current: &Pose) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = log_rotation(&(target.rotation.matrix() * current.rotation.matrix().transpose()));
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

pub(crate) fn residuals(e: &Vector6<f64>) -> (f64, f64) {
    (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm())
}

pub(crate) fn check_target(target: &Pose) -> Result<(), Error> {
    check_finite("target", target.translation.vector.as_slice())?;
    crate::spatial::check_rotation(target.rotation.matrix(), "target rotation")?;
    Ok(())
}

/// What an inverse-kinematics solve is asked for: the tool frame's `target` (world frame),
/// the configuration to start from and prefer (`seed`, one entry per joint), the settings.
#[derive(Debug, Clone, Copy)]
pub struct IkRequest<'a> {
    /// The tool frame's target pose, world frame.
    pub target: &'a Pose,
    /// The starting (and preferred) configuration.
    pub seed: &'a [f64],
    /// Tolerances and limits.
    pub settings: &'a IkSettings,
}

/// The outcome of an inverse-kinematics solve.
pub type IkResult = Result<IkSolution, IkError>;

/// An inverse-kinematics solver for the tool frame of a model.
pub trait InverseKinematics {
    /// A configuration of `model` that puts its tool frame on `request.target`, preferring the
    /// one nearest to `request.seed`; `data` is the model's workspace.
    fn solve(&self, model: &Model, data: &mut Data, request: IkRequest<'_>) -> IkResult;
}

/// The general solver: any model, from the seed and then from `settings.starts − 1` further
/// starts ([`ik_multi_start`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DampedLeastSquares;

impl InverseKinematics for DampedLeastSquares {
    fn solve(&self, model: &Model, data: &mut Data, r: IkRequest<'_>) -> IkResult {
        ik_multi_start(model, data, r)
    }
}

/// The first 16 primes: one Halton base per joint.
const HALTON_BASES: [u64; MAX_DOF] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53];

/// The radical inverse of `index` in `base` (the Halton sequence's coordinate), in [0, 1).
fn radical_inverse(mut index: u64, base: u64) -> f64 {
    let mut inverse = 0.0;
    let mut scale = 1.0 / base as f64;
    while index > 0 {
        inverse += (index % base) as f64 * scale;
        index /= base;
        scale /= base as f64;
    }
    inverse
}

/// Start `k` (k ≥ 1) of `sequence`: a Halton point over each joint's range — over one turn
/// centred on the seed where a revolute range is wider than a turn (±2π, continuous joints)
/// or unbounded, since angles a turn apart are the same pose.
fn start(model: &Model, seed: &[f64], sequence: u64, k: usize, q: &mut [f64]) {
    let index = (k as u64).wrapping_add(sequence.wrapping_mul(0x9E37_79B9)) % (1 << 40) + 1;
    for (i, joint) in model.joints().iter().enumerate() {
        let u = radical_inverse(index, HALTON_BASES[i % MAX_DOF]);
        let (lo, hi) = (joint.limits.lower, joint.limits.upper);
        let two_pi = 2.0 * core::f64::consts::PI;
        let revolute = joint.kind == JointKind::Revolute;
        q[i] = if revolute && !(hi - lo <= two_pi) {
            let centre = seed[i] - core::f64::consts::PI + u * two_pi;
            centre.clamp(lo, hi)
        } else if lo.is_finite() && hi.is_finite() {
            lo + u * (hi - lo)
        } else {
            // An unbounded prismatic joint: within a metre of the seed.
            seed[i] - 1.0 + 2.0 * u
        };
    }
}

/// [`ik_dls`] from `request.seed`, then, while the target is not reached, from
/// `request.settings.starts − 1` deterministic starts (a Halton sequence over the joint limits,
/// [`IkSettings::start_sequence`] choosing which). The first start that reaches the target wins,
/// with every revolute angle moved by whole turns to the seed's branch where the limits allow;
/// when none does, [`IkError::Unreachable`] carries the best configuration of all starts.
/// [`IkSolution::iterations`] counts the winning start's iterations.
pub fn ik_multi_start(model: &Model, data: &mut Data, request: IkRequest<'_>) -> IkResult {
    let first = ik_dls(model, data, request);
    let mut best = match first {
        Ok(mut solution) => {
            nearest_turn(model, &mut solution.q, request.seed);
            return Ok(solution);
        }
        Err(IkError::Input(e)) => return Err(IkError::Input(e)),
        Err(unreachable) => unreachable,
    };
    let n = model.nq();
    let mut q = [0.0; MAX_DOF];
    for k in 1..request.settings.starts {
        start(
            model,
            request.seed,
            request.settings.start_sequence,
            k,
            &mut q[..n],
        );
        let attempt = ik_dls(
            model,
            data,
            IkRequest {
                seed: &q[..n],
                ..request
            },
        );
        match attempt {
            Ok(mut solution) => {
                nearest_turn(model, &mut solution.q, request.seed);
                return Ok(solution);
            }
            Err(IkError::Input(e)) => return Err(IkError::Input(e)),
            Err(e) => {
                if residual_of(&e) < residual_of(&best) {
                    best = e;
                }
            }
        }
    }
    Err(best)
}

/// Position plus orientation residual of an unreachable outcome (m + rad; the comparison of two
/// failed starts).
fn residual_of(e: &IkError) -> f64 {
    match e {
        IkError::Unreachable {
            position_residual,
            orientation_residual,
            ..
        } => position_residual + orientation_residual,
        IkError::Input(_) => f64::INFINITY,
    }
}

/// Damped least squares with adaptive (Levenberg–Marquardt) damping, clamping to the joint
/// position limits after every step.
pub fn ik_dls(model: &Model, data: &mut Data, request: IkRequest<'_>) -> IkResult {
    let IkRequest {
        target,
        seed,
        settings,
    } = request;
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

pub(crate) fn clamp_to_limits(model: &Model, q: &mut [f64]) {
    for (x, j) in q.iter_mut().zip(model.joints()) {
        *x = x.clamp(j.limits.lower, j.limits.upper);
    }
}

pub(crate) fn within_limits(model: &Model, q: &[f64]) -> bool {
    q.iter()
        .zip(model.joints())
        .all(|(x, j)| *x >= j.limits.lower - 1e-12 && *x <= j.limits.upper + 1e-12)
}

/// Moves revolute angles by multiples of 2π towards the seed, when the limits allow.
pub(crate) fn nearest_turn(model: &Model, q: &mut [f64], seed: &[f64]) {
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
