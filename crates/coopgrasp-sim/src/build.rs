//! Scenario → the physical description of the system: arms (models with their base and
//! gravity), where each one holds the object, the object's mass, inertia and size.
//!
//! Both the controller and the plants are built from a [`SystemDescription`]: the controller
//! from [`describe`] (the scenario's nominal values, what it believes), a plant from
//! [`describe_plant`] (the same with the scenario's `[plant]` truth applied: object mass,
//! inertia and centre of mass, friction, link masses). Neither knows about the other.
use arrayvec::ArrayVec;
use coopgrasp_core::{self as core_, rpy, ContactModel, Joint, Model, Pose, RigidObject};
use nalgebra::{Matrix3, Rotation3, Translation3, Vector3};

use crate::geometry::{self, ArmGeometry};
use crate::scenario::{self, RobotModel, Scenario};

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
    /// Where the IK at t = 0 starts (the scenario's `q0`; the middle of the limits without it).
    pub ik_seed: Vec<f64>,
    /// The sequence of IK restarts (the scenario's `ik_seed`).
    pub ik_sequence: u64,
    /// What a viewer draws of the arm (a URDF's link geometry; empty for the paper arm and
    /// MDH tables).
    pub geometry: ArmGeometry,
}

impl ArmDescription {
    /// Constraint dimension at the grasp in the model plant: 3 for a point contact (and a soft
    /// finger without torsional friction), 4 for a soft finger (the force and the moment
    /// about the normal), 6 for a rigid grasp.
    pub fn constraint_dim(&self) -> usize {
        match self.contact_model {
            ContactModel::Rigid => 6,
            _ if self.torsion() > 0.0 => 4,
            _ => 3,
        }
    }

    /// Torsional friction γ (m) of either soft finger; 0 otherwise.
    pub fn torsion(&self) -> f64 {
        self.contact_model.torsion().unwrap_or(0.0)
    }

    /// Whether the contact is a coupled soft finger (tangential and torsional friction share
    /// one limit surface, (|f_t|/μ)² + (m_n/γ)² ≤ f_n²).
    pub fn coupled(&self) -> bool {
        matches!(self.contact_model, ContactModel::SoftFingerCoupled { .. })
    }
}

/// The arms, the object and gravity.
#[derive(Debug, Clone)]
pub struct SystemDescription {
    /// The arms, in scenario order.
    pub arms: Vec<ArmDescription>,
    /// Mass and inertia of the object (about its centre of mass, object frame).
    pub object: RigidObject,
    /// The centre of mass in the object frame (zero in the controller's belief: the object frame
    /// sits at the centre of mass it assumes).
    pub object_com: Vector3<f64>,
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
    ContactModel::from_kind(spec.model, spec.torsion.0)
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
        let mut arm_geometry = ArmGeometry::default();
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
            } => {
                let (model, shapes) = core_::urdf::from_urdf_with_shapes(path, base_link, tip_link)
                    .map_err(|e| fail(e.to_string()))?;
                arm_geometry = geometry::from_link_shapes(path, &shapes);
                model.with_base(base)
            }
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
        let ik_seed = match &r.q0 {
            None => middle_of_limits(&model),
            Some(q0) => {
                if q0.len() != model.nq() {
                    return Err(fail(format!(
                        "q0: expected {} entries (one per joint), got {}",
                        model.nq(),
                        q0.len()
                    )));
                }
                for (k, (x, joint)) in q0.iter().zip(model.joints()).enumerate() {
                    if x.0 < joint.limits.lower || x.0 > joint.limits.upper {
                        return Err(fail(format!(
                            "q0[{k}] = {} is outside joint {k}'s limits [{}, {}]",
                            x.0, joint.limits.lower, joint.limits.upper
                        )));
                    }
                }
                q0.iter().map(|x| x.0).collect()
            }
        };
        arms.push(ArmDescription {
            name: r.name.clone(),
            model: model.with_gravity(gravity),
            object_from_tool: pose_from(&r.contact.position, &r.contact.rpy),
            contact_model: contact_model(&r.contact),
            mu: r.contact.mu.0,
            ik_seed,
            ik_sequence: r.ik_seed,
            geometry: arm_geometry,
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
        object_com: Vector3::zeros(),
        object_size: Vector3::new(s[0].0, s[1].0, s[2].0),
        gravity,
    })
}

/// A configuration in the middle of the limits, each clipped to ±1 (the IK seed without `q0`).
fn middle_of_limits(model: &Model) -> Vec<f64> {
    model
        .joints()
        .iter()
        .map(|j| 0.5 * (j.limits.lower.max(-1.0) + j.limits.upper.min(1.0)))
        .collect()
}

/// The description of the simulated world: [`describe`] with the scenario's `[plant]` truth
/// applied (see `docs/scenario.md`).
pub fn describe_plant(scenario: &Scenario) -> Result<SystemDescription, BuildError> {
    let mut d = describe(scenario)?;
    let truth = &scenario.plant;
    d.object.mass *= truth.object_mass_scale.0;
    d.object.inertia *= truth.object_inertia_scale.0;
    let c = truth.object_com_offset;
    d.object_com = Vector3::new(c[0].0, c[1].0, c[2].0);
    let link_scale = truth.link_mass_scale.0;
    for arm in &mut d.arms {
        arm.mu *= truth.mu_scale.0;
        if link_scale != 1.0 {
            arm.model = scale_link_masses(&arm.model, link_scale).map_err(|e| BuildError {
                robot: arm.name.clone(),
                message: format!("plant.link_mass_scale: {e}"),
            })?;
        }
    }
    Ok(d)
}

/// `model` with every link's mass, first moment and rotational inertia multiplied by `scale`
/// (the same shape, denser). The copy keeps the placements (base included), tool and gravity.
fn scale_link_masses(model: &Model, scale: f64) -> Result<Model, core_::Error> {
    let joints: ArrayVec<Joint, { core_::MAX_DOF }> = model
        .joints()
        .iter()
        .map(|j| {
            let mut j = j.clone();
            j.inertia.mass *= scale;
            j.inertia.first_moment *= scale;
            j.inertia.rotational *= scale;
            j
        })
        .collect();
    let mut scaled = Model::from_joints(
        model.name.as_str(),
        joints,
        model.tool,
        model.tool_name.as_str(),
    )?;
    scaled.base = model.base;
    scaled.gravity = model.gravity;
    Ok(scaled)
}
