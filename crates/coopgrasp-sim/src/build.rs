//! Scenario → the physical description of the system: arms (models with their base and
//! gravity), where each one holds the object, the object's mass, inertia and size.
//!
//! Both the controller and the plants are built from a [`SystemDescription`]; today both get the
//! one built from the scenario's values, so a plant can be handed a description that differs
//! from the controller's (the truth) without either knowing about the other.
use coopgrasp_core::{self as core_, rpy, ContactModel, Model, Pose, RigidObject};
use nalgebra::{Matrix3, Rotation3, Translation3, Vector3};

use crate::scenario::{self, ContactKind, RobotModel, Scenario};

/// Why a scenario's robots, grasp or object cannot be built (bad input: the scenario is at fault).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("robot '{robot}': {message}")]
pub struct BuildError {
    /// The robot (or "grasp") at fault.
    pub robot: String,
    /// What is wrong.
    pub message: String,
}

/// One arm and where it holds the object.
#[derive(Debug, Clone)]
pub struct ArmDescription {
    /// Name.
    pub name: String,
    /// Kinematics and dynamics (base placement and gravity applied).
    pub model: Model,
    /// The tool (contact) frame in the object frame: position relative to the centre of mass,
    /// rotation = contact frame (z = inward normal).
    pub object_from_tool: Pose,
    /// Contact model.
    pub contact_model: ContactModel,
    /// Friction coefficient μ of the contact.
    pub mu: f64,
}

impl ArmDescription {
    /// Constraint dimension at the grasp (3 for point/soft contacts in the plant, 6 for rigid).
    pub fn constraint_dim(&self) -> usize {
        if self.contact_model == ContactModel::Rigid {
            6
        } else {
            3
        }
    }
}

/// The arms, the object and gravity.
#[derive(Debug, Clone)]
pub struct SystemDescription {
    /// The arms, in scenario order.
    pub arms: Vec<ArmDescription>,
    /// Mass and inertia of the object (about its centre of mass, object frame).
    pub object: RigidObject,
    /// Box size (m).
    pub object_size: Vector3<f64>,
    /// Gravity, world frame (m/s²).
    pub gravity: Vector3<f64>,
}

/// A pose from a position and [yaw, pitch, roll] (seed eq. 5).
pub fn pose_from(xyz: &[scenario::Finite; 3], ypr: &[scenario::Finite; 3]) -> Pose {
    Pose::from_parts(
        Translation3::new(xyz[0].0, xyz[1].0, xyz[2].0),
        Rotation3::from_matrix_unchecked(rpy::rotation_from_rpy(Vector3::new(
            ypr[0].0, ypr[1].0, ypr[2].0,
        ))),
    )
}

/// The core contact model of a scenario contact.
pub fn contact_model(spec: &scenario::ContactSpec) -> ContactModel {
    match spec.model {
        ContactKind::Point => ContactModel::Point,
        ContactKind::Soft => ContactModel::SoftFinger {
            torsion: spec.torsion.0,
        },
        ContactKind::Rigid => ContactModel::Rigid,
    }
}

/// Builds the description of `scenario` (loads URDFs, builds MDH tables).
pub fn describe(scenario: &Scenario) -> Result<SystemDescription, BuildError> {
    let g = &scenario.simulation.gravity;
    let gravity = Vector3::new(g[0].0, g[1].0, g[2].0);
    let mut arms = Vec::with_capacity(scenario.robots.len());
    for r in &scenario.robots {
        let base = pose_from(&r.base_xyz, &r.base_rpy);
        let fail = |message: String| BuildError {
            robot: r.name.clone(),
            message,
        };
        let model = match &r.model {
            RobotModel::PaperArm => core_::paper_arm_at(base),
            RobotModel::Mdh { joints, tool } => {
                let mut b = core_::mdh::MdhBuilder::new(&r.name).base(base);
                for row in joints {
                    b = b.row(&row.map(|x| x.0));
                }
                b.tool(Pose::from_parts(
                    Translation3::new(tool[0].0, tool[1].0, tool[2].0),
                    Rotation3::identity(),
                ))
                .build()
                .map_err(|e| fail(e.to_string()))?
            }
            RobotModel::Urdf {
                path,
                base_link,
                tip_link,
            } => core_::urdf::from_urdf(path, base_link, tip_link)
                .map_err(|e| fail(e.to_string()))?
                .with_base(base),
        };
        if let Some(w) = &r.weights {
            if w.len() != model.nq() {
                return Err(fail(format!(
                    "weights: expected {} entries (one per joint), got {}",
                    model.nq(),
                    w.len()
                )));
            }
        }
        arms.push(ArmDescription {
            name: r.name.clone(),
            model: model.with_gravity(gravity),
            object_from_tool: pose_from(&r.contact.position, &r.contact.rpy),
            contact_model: contact_model(&r.contact),
            mu: r.contact.mu.0,
        });
    }
    let i = scenario.object.inertia;
    let s = scenario.object.size;
    Ok(SystemDescription {
        arms,
        object: RigidObject {
            mass: scenario.object.mass.0,
            inertia: Matrix3::from_diagonal(&Vector3::new(i[0].0, i[1].0, i[2].0)),
        },
        object_size: Vector3::new(s[0].0, s[1].0, s[2].0),
        gravity,
    })
}
