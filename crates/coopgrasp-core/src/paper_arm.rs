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
use core::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Matrix3, Translation3, Vector3};

use crate::mdh::{MdhBuilder, MdhJoint, Sigma};
use crate::model::{ClosedFormIk, JointLimits, Model};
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
pub fn paper_arm_at(world_from_base: Pose) -> Model {
    let [l1, l2, _l3, l4, l5, l6] = LENGTHS;
    let l3 = LENGTHS[2];
    let diag = |i: usize| Matrix3::from_diagonal(&Vector3::from(INERTIAS[i]));
    let rev = |lower: f64, upper: f64| JointLimits {
        lower,
        upper,
        ..JointLimits::UNLIMITED
    };
    let builder = MdhBuilder::new("paper_arm")
        .base(world_from_base)
        .joint(
            MdhJoint::new("joint1", Sigma::Revolute)
                .geometry(0.0, 0.0, 0.0, 0.0, 0.0, l1)
                .body(MASSES[0], Vector3::new(0.0, 0.0, -l1 / 2.0), diag(0))
                .limits(rev(-PI, PI)),
        )
        .joint(
            // Frame 2: z₂ horizontal; the π/2 offset makes θ₂ = 0 a horizontal boom.
            MdhJoint::new("joint2", Sigma::Revolute)
                .geometry(0.0, 0.0, FRAC_PI_2, 0.0, FRAC_PI_2, 0.0)
                // The boom direction z₃ is −y₂ in frame 2.
                .body(MASSES[1], Vector3::new(0.0, -l2 / 2.0, 0.0), diag(1))
                .limits(rev(-FRAC_PI_2, FRAC_PI_2)),
        )
        .joint(
            MdhJoint::new("joint3", Sigma::Prismatic)
                .geometry(0.0, 0.0, FRAC_PI_2, 0.0, 0.0, l2)
                .body(MASSES[2], Vector3::new(0.0, 0.0, -l3 / 2.0), diag(2))
                .limits(rev(0.0, 1.0)),
        )
        .joint(
            MdhJoint::new("joint4", Sigma::Revolute)
                .geometry(0.0, 0.0, 0.0, 0.0, 0.0, l4)
                .body(MASSES[3], Vector3::new(0.0, 0.0, -l4 / 2.0), diag(3))
                .limits(rev(-PI, PI)),
        )
        .joint(
            MdhJoint::new("joint5", Sigma::Revolute)
                .geometry(0.0, 0.0, -FRAC_PI_2, 0.0, 0.0, 0.0)
                // The tool direction z₆ is −y₅ in frame 5.
                .body(MASSES[4], Vector3::new(0.0, -l5 / 2.0, 0.0), diag(4))
                .limits(rev(-PI, PI)),
        )
        .joint(
            MdhJoint::new("joint6", Sigma::Revolute)
                .geometry(0.0, 0.0, FRAC_PI_2, 0.0, 0.0, 0.0)
                .body(MASSES[5], Vector3::new(0.0, 0.0, l5 + l6 / 2.0), diag(5))
                .limits(rev(-PI, PI)),
        )
        .tool(Pose::from_parts(
            Translation3::new(0.0, 0.0, l5 + l6),
            Default::default(),
        ));
    let mut model = builder.build().expect("the paper arm's table is valid");
    model.closed_form_ik = Some(ClosedFormIk::PaperArm(PaperArmGeometry {
        shoulder_height: l1,
        boom_offset: l2,
        forearm: l4,
        tool_length: l5 + l6,
        world_from_base,
    }));
    model
}
