//! The seed paper's 6-DOF arm (Tables 2 and 3), reconstructed as a consistent Stanford-type arm:
//! revolute waist, revolute shoulder, prismatic boom, spherical wrist. Every choice and deviation
//! from the printed tables is listed in `docs/paper-arm.md`; in short:
//!
//! | joint | σ | α | d | θ | r |
//! |---|---|---|---|---|---|
//! | 1 | R | 0 | 0 | θ₁ | l₁ |
//! | 2 | R | **π/2** (printed 0) | 0 | θ₂ + π/2 | 0 |
//! | 3 | P | π/2 | 0 | 0 | l₂ + r₃ |
//! | 4 | R | 0 | 0 | θ₄ | l₄ |
//! | 5 | R | −π/2 | 0 | θ₅ | 0 |
//! | 6 | R | π/2 | 0 | θ₆ | 0 |
//!
//! with the tool (contact point "6") at `l₅ + l₆` along z₆. The printed joint-1 parameters
//! `d = a_j, γ = φ_j` are the base placement (see [`paper_arm_at`]).
//!
//! The arm's closed-form inverse kinematics (all branches, nearest to a seed) is [`PaperArmIk`],
//! an [`InverseKinematics`] solver built from the arm's geometry: the [`Model`] itself knows
//! nothing of it. [`PaperArmIk::for_model`] recognises a model with the paper arm's kinematics.
use core::f64::consts::{FRAC_PI_2, PI};

use arrayvec::ArrayVec;
use nalgebra::{Matrix3, Translation3, Vector3};

use crate::error::check_vector;
use crate::ik::{
    check_target, clamp_to_limits, ik_dls, nearest_turn, pose_error, residuals, within_limits,
    IkError, IkRequest, IkResult, IkSettings, IkSolution, InverseKinematics,
};
use crate::kinematics::fk_unchecked;
use crate::math;
use crate::mdh::{self, MdhJoint, Sigma};
use crate::model::{Data, JointLimits, Model};
use crate::scalar::Real;
use crate::spatial::Pose;

/// Link lengths of Table 3 (m).
pub const LENGTHS: [f64; 6] = [1.0, 0.75, 0.50, 0.25, 0.10, 0.1];
/// Link masses of Table 3 (kg).
pub const MASSES: [f64; 6] = [25.0, 30.0, 15.0, 4.0, 4.0, 2.0];
/// Principal inertias (Ix, Iy, Iz) as printed in Table 3 (kg·m²). Links 4–6 violate the
/// triangle inequality (no rigid body has them); see [`INERTIAS`].
pub const INERTIAS_PRINTED: [[f64; 3]; 6] = [
    [0.01, 0.05, 0.06],
    [0.1, 0.2, 0.3],
    [0.4, 0.4, 0.2],
    [0.3, 0.5, 0.01],
    [0.01, 0.6, 0.03],
    [0.2, 0.2, 0.6],
];
/// Principal inertias used: as printed, except that for links 4–6 the largest moment is reduced
/// to the sum of the other two (the smallest change that makes them physical).
pub const INERTIAS: [[f64; 3]; 6] = [
    [0.01, 0.05, 0.06],
    [0.1, 0.2, 0.3],
    [0.4, 0.4, 0.2],
    [0.3, 0.31, 0.01],
    [0.01, 0.04, 0.03],
    [0.2, 0.2, 0.4],
];

/// The geometric constants the closed-form inverse kinematics needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperArmGeometry {
    /// Shoulder height above the base (l₁).
    pub shoulder_height: f64,
    /// Boom offset: shoulder to frame 3 at r₃ = 0 (l₂).
    pub boom_offset: f64,
    /// Frame 3 to the wrist centre (l₄).
    pub forearm: f64,
    /// Wrist centre to the tool point (l₅ + l₆).
    pub tool_length: f64,
    /// `world_from_base`.
    pub world_from_base: Pose,
}

/// The paper arm with its base at the world origin.
pub fn paper_arm() -> Model {
    paper_arm_at(Pose::identity())
}

/// The paper arm with its base at `world_from_base` (Table 2's `d = a_j, γ = φ_j` is
/// `Pose::from_parts(Translation3::new(a_j, 0, 0), Rz(φ_j))` in the paper's Figure 2).
pub fn paper_arm_at<T: Real>(world_from_base: Pose<T>) -> Model<T> {
    let mut model = Model::empty();
    paper_arm_into(world_from_base, &mut model);
    model
}

/// [`paper_arm_at`] into `model` (e.g. a `static` [`Model::empty`]), without a model-sized
/// temporary on the stack. In `f32` the table's entries are its `f64` values rounded once.
pub fn paper_arm_into<T: Real>(world_from_base: Pose<T>, model: &mut Model<T>) {
    let [l1, l2, _l3, l4, l5, l6] = LENGTHS;
    let l3 = LENGTHS[2];
    let diag = |i: usize| Matrix3::from_diagonal(&Vector3::from(INERTIAS[i]));
    let rev = |lower: f64, upper: f64| JointLimits {
        lower,
        upper,
        ..JointLimits::UNLIMITED
    };
    // From the table's rows, without a builder: a chain of by-value builder calls moved the
    // 8.5 kB builder once per row (58 kB of stack on a Cortex-M4, docs/embedded.md).
    let rows = [
        MdhJoint::new("joint1", Sigma::Revolute)
            .geometry(0.0, 0.0, 0.0, 0.0, 0.0, l1)
            .body(MASSES[0], Vector3::new(0.0, 0.0, -l1 / 2.0), diag(0))
            .limits(rev(-PI, PI)),
        // Frame 2: z₂ horizontal; the π/2 offset makes θ₂ = 0 a horizontal boom.
        MdhJoint::new("joint2", Sigma::Revolute)
            .geometry(0.0, 0.0, FRAC_PI_2, 0.0, FRAC_PI_2, 0.0)
            // The boom direction z₃ is −y₂ in frame 2.
            .body(MASSES[1], Vector3::new(0.0, -l2 / 2.0, 0.0), diag(1))
            .limits(rev(-FRAC_PI_2, FRAC_PI_2)),
        MdhJoint::new("joint3", Sigma::Prismatic)
            .geometry(0.0, 0.0, FRAC_PI_2, 0.0, 0.0, l2)
            .body(MASSES[2], Vector3::new(0.0, 0.0, -l3 / 2.0), diag(2))
            .limits(rev(0.0, 1.0)),
        MdhJoint::new("joint4", Sigma::Revolute)
            .geometry(0.0, 0.0, 0.0, 0.0, 0.0, l4)
            .body(MASSES[3], Vector3::new(0.0, 0.0, -l4 / 2.0), diag(3))
            .limits(rev(-PI, PI)),
        MdhJoint::new("joint5", Sigma::Revolute)
            .geometry(0.0, 0.0, -FRAC_PI_2, 0.0, 0.0, 0.0)
            // The tool direction z₆ is −y₅ in frame 5.
            .body(MASSES[4], Vector3::new(0.0, -l5 / 2.0, 0.0), diag(4))
            .limits(rev(-PI, PI)),
        MdhJoint::new("joint6", Sigma::Revolute)
            .geometry(0.0, 0.0, FRAC_PI_2, 0.0, 0.0, 0.0)
            .body(MASSES[5], Vector3::new(0.0, 0.0, l5 + l6 / 2.0), diag(5))
            .limits(rev(-PI, PI)),
    ];
    // The table's numbers are small: they fit either scalar.
    let rows = rows.map(|row| {
        row.cast::<T>()
            .expect("the paper arm's table fits the scalar")
    });
    let tool = Pose::from_parts(
        Translation3::new(T::ZERO, T::ZERO, T::lit(l5 + l6)),
        Default::default(),
    );
    mdh::model_from_rows_into(
        "paper_arm",
        world_from_base,
        &rows,
        tool,
        Model::DEFAULT_GRAVITY,
        model,
    )
    .expect("the paper arm's table is valid");
}

impl PaperArmGeometry {
    /// The geometry of [`paper_arm_at`]`(world_from_base)`.
    pub fn at(world_from_base: Pose) -> Self {
        let [l1, l2, _l3, l4, l5, l6] = LENGTHS;
        PaperArmGeometry {
            shoulder_height: l1,
            boom_offset: l2,
            forearm: l4,
            tool_length: l5 + l6,
            world_from_base,
        }
    }
}

/// How close (max-abs entry of the homogeneous matrices) a model's joint placements and tool
/// must be to the paper arm's for [`PaperArmIk::for_model`] to accept it.
pub const RECOGNITION_TOLERANCE: f64 = 1e-12;

/// The paper arm's closed-form inverse kinematics (then polished by [`ik_dls`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperArmIk {
    /// The arm's geometry.
    pub geometry: PaperArmGeometry,
}

impl PaperArmIk {
    /// The closed form of [`paper_arm_at`]`(world_from_base)`.
    pub fn at(world_from_base: Pose) -> Self {
        PaperArmIk {
            geometry: PaperArmGeometry::at(world_from_base),
        }
    }

    /// The closed form for `model` if its kinematics (joint kinds, parents, placements and
    /// tool, within [`RECOGNITION_TOLERANCE`]) are the paper arm's at `model.base`, e.g. a model
    /// from [`paper_arm_at`] (also after [`Model::with_base`]) or the same MDH table written
    /// out; `None` otherwise. Inertias, limits and gravity do not matter.
    pub fn for_model(model: &Model) -> Option<Self> {
        let reference = paper_arm_at(model.base);
        let close = |a: &Pose, b: &Pose| {
            (a.to_homogeneous() - b.to_homogeneous()).abs().max() <= RECOGNITION_TOLERANCE
        };
        let same = model.nq() == reference.nq()
            && model.joints().iter().zip(reference.joints()).all(|(a, b)| {
                a.kind == b.kind && a.parent == b.parent && close(&a.placement, &b.placement)
            })
            && close(&model.tool, &reference.tool);
        same.then(|| PaperArmIk::at(model.base))
    }

    /// All closed-form solutions for a tool target (up to 4 = 2 arm × 2 wrist branches),
    /// before limits are applied.
    pub fn branches(
        &self,
        model: &Model,
        data: &mut Data,
        target: &Pose,
        seed: &[f64],
    ) -> ArrayVec<[f64; 6], 4> {
        branches(model, data, &self.geometry, target, seed)
    }
}

impl InverseKinematics for PaperArmIk {
    fn solve(&self, model: &Model, data: &mut Data, r: IkRequest<'_>) -> IkResult {
        closed_form(model, data, &self.geometry, r.target, r.seed, r.settings)
    }
}

fn branches(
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

fn closed_form(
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
    for mut q in branches(model, data, geometry, target, seed) {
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
            let request = IkRequest {
                target,
                seed: &q,
                settings,
            };
            let mut solution = ik_dls(model, data, request)?;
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
