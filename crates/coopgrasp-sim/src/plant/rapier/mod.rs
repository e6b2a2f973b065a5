//! The Rapier plant: the same arms and object in an independent physics engine
//! (`rapier3d-f64`), where the grasp holds only if the contact forces stay inside the friction
//! cones. A wrong force distribution makes the object slip, tilt or fall here, while the model
//! plant (bilateral grasp constraints) would carry it regardless.
//!
//! What is built from the core [`Model`](coopgrasp_core::Model) of each arm:
//! - one Rapier multibody (reduced coordinates) per arm with a fixed root at the world origin;
//!   each link body's frame *is* the core's joint frame, so the link's mass, centre of mass and
//!   inertia tensor are the core's, passed as explicit mass properties (colliders have zero
//!   density). Rapier frees a joint's local X, so both joint frames are rotated to map X onto
//!   the core's z axis. Default joint damping (0.1) is set to zero, self-contacts are off.
//! - joint torques as equal and opposite torques on the child and parent link (a force pair at
//!   one point for a prismatic joint): Rapier maps link wrenches through Jᵀ, so this is exactly
//!   the generalised force on that joint and nothing on the others (tested against RNEA).
//! - point and soft-finger contacts: a sphere on the tool link whose surface touches the object
//!   at the contact point; the object a dynamic box. μ is combined with `Max` from the tip's μ
//!   and the object's 0, so every contact gets exactly its scenario μ; Coulomb friction per
//!   point, contact recycling and clustering off; collision groups let only tips touch the
//!   object.
//! - a soft finger's torsional friction (Rapier has none): beside the sphere, an impulse joint
//!   between the tool link and the object that locks nothing and carries one motor about the
//!   contact normal — target velocity 0, stiffness and damping 0, so a hard constraint on the
//!   relative spin — whose force is capped at γ·f_n, f_n the contact's normal force of the
//!   previous step: Coulomb friction about the normal, up to γ·f_n, as the force distribution's
//!   decoupled soft-finger model plans it. For a coupled soft finger the cap is what the step
//!   before's tangential load leaves of the limit surface, γ·√(f_n² − (f_t/μ)²) (the tangential
//!   friction itself stays Rapier's circular cone μ·f_n: the coupling is one-way).
//! - rigid grasps: a fixed impulse joint between the tool link and the object.
//!
//! Measured contact forces come from the narrow phase (impulse / dt, the impulses being totals
//! over the step's substeps) in the tangent basis Rapier's solver uses (`-n`, its Pixar
//! orthonormal vector, and their cross product).
use coopgrasp_core::{JointKind, Pose};
use nalgebra::{Matrix3, Vector3, Vector6};
use rapier3d_f64::prelude::*;

use super::actuation::Actuation;
use super::{ContactMeasurement, Plant, PlantError, PlantStep, Scene};
use crate::build::SystemDescription;
use crate::scenario::{PlantKind, RapierSettings};
use crate::state::State;

pub mod convert;
use convert::{
    matrix_to_glam, pose_from_glam, pose_to_glam, rotation_from_glam, vec_from_glam, vec_to_glam,
};

const TIPS: Group = Group::GROUP_1;
const OBJECT: Group = Group::GROUP_2;

struct RapierArm {
    /// Link bodies, one per joint (the root is not listed).
    links: Vec<RigidBodyHandle>,
    root: RigidBodyHandle,
    /// Multibody link id of each joint's body.
    link_ids: Vec<usize>,
    /// The multibody (reached through its first joint).
    first_joint: MultibodyJointHandle,
    kinds: Vec<JointKind>,
    tip: Option<ColliderHandle>,
    grasp_joint: Option<ImpulseJointHandle>,
    /// A soft finger's torsional friction: the joint whose motor about the normal carries it.
    torsion_joint: Option<ImpulseJointHandle>,
    /// γ (m): the cap on the moment about the normal is γ·f_n (decoupled), or
    /// γ·√(f_n² − (f_t/μ)²) (coupled).
    torsion: f64,
    coupled: bool,
    mu: f64,
    /// The model's viscous damping per joint (`Joint::damping`).
    damping: Vec<f64>,
}

/// Arms and object in Rapier; see the module documentation.
pub struct RapierPlant {
    world: PhysicsWorld,
    arms: Vec<RapierArm>,
    object: RigidBodyHandle,
    object_collider: ColliderHandle,
    /// The object's centre of mass in its frame (Rapier's linear velocity is the centre of
    /// mass's; the state's is the frame origin's).
    com: Vector3<f64>,
    substeps: f64,
    actuation: Actuation,
    last: PlantStep,
}

/// A failure inside Rapier that is not the scenario's fault.
fn internal(message: impl Into<String>) -> PlantError {
    PlantError::Internal {
        plant: PlantKind::Rapier,
        message: message.into(),
    }
}

/// Something in the scenario that the Rapier plant cannot build.
fn unsupported(message: impl Into<String>) -> PlantError {
    PlantError::Unsupported {
        plant: PlantKind::Rapier,
        message: message.into(),
    }
}

/// Rotation taking Rapier's free joint axis (local X) onto the core's joint axis (local z).
fn x_to_z() -> Pose {
    Pose::from_parts(
        nalgebra::Translation3::identity(),
        nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), -core::f64::consts::FRAC_PI_2),
    )
}

impl RapierPlant {
    /// Builds the Rapier scene for `system` (with the `[rapier]` settings and the control step
    /// `dt`) and puts it in `state` (joint positions and velocities, object pose and twist).
    /// With [`Scene::ArmsOnly`] the object is a fixed body that touches nothing and no grasp
    /// joint is made.
    pub fn new(
        system: &SystemDescription,
        settings: &RapierSettings,
        dt: f64,
        actuation: Actuation,
        state: &State,
        scene: Scene,
    ) -> Result<Self, PlantError> {
        let with_object = scene == Scene::WithObject;
        if settings.substeps == 0 {
            return Err(unsupported("rapier.substeps must be at least 1"));
        }
        let mut world = PhysicsWorld::new();
        world.gravity = vec_to_glam(&system.gravity);
        let p = &mut world.integration_parameters;
        p.dt = dt;
        p.num_solver_iterations = settings.substeps;
        p.contact_recycling = false;
        p.contact_clustering = false;
        p.friction_model = FrictionModel::Coulomb;
        p.contact_softness = SpringCoefficients::new(
            settings.contact_frequency.0,
            settings.contact_damping_ratio.0,
        );
        p.static_contact_softness = p.contact_softness;

        // The object: a dynamic box at its centre of mass.
        let object_pose = Pose::from_parts(
            nalgebra::Translation3::from(state.position),
            nalgebra::Rotation3::from_matrix_unchecked(state.rotation),
        );
        let i = system.object.inertia;
        let object_body = if with_object {
            RigidBodyBuilder::dynamic()
        } else {
            RigidBodyBuilder::fixed()
        };
        let object = world.insert_body(
            object_body
                .pose(pose_to_glam(&object_pose))
                .linvel(vec_to_glam(&state.velocity))
                .angvel(vec_to_glam(&state.omega))
                .additional_mass_properties(MassProperties::with_inertia_matrix(
                    vec_to_glam(&system.object_com),
                    system.object.mass,
                    matrix_to_glam(&i),
                ))
                .can_sleep(false),
        );
        let half = system.object_size * 0.5;
        let object_collider = world.insert_collider(
            ColliderBuilder::cuboid(half.x, half.y, half.z)
                .density(0.0)
                .friction(0.0)
                .friction_combine_rule(CoefficientCombineRule::Max)
                .collision_groups(InteractionGroups::new(
                    OBJECT,
                    if with_object { TIPS } else { Group::NONE },
                    InteractionTestMode::And,
                )),
            Some(object),
        );

        let r_tip = settings.tip_radius.0;
        let mut arms = Vec::new();
        for arm in &system.arms {
            let model = &arm.model;
            let n = model.nq();
            let root = world.insert_body(RigidBodyBuilder::fixed());
            let mut links = Vec::with_capacity(n);
            let mut handles = Vec::with_capacity(n);
            let mut parent = root;
            for (k, joint) in model.joints().iter().enumerate() {
                if joint.parent != k.checked_sub(1) {
                    return Err(unsupported(format!(
                        "robot '{}': the Rapier plant needs a serial chain",
                        arm.name
                    )));
                }
                let inertia = &joint.inertia;
                let mass = inertia.mass;
                let (com, i_com) = if mass > 0.0 {
                    (inertia.com(), inertia.inertia_about_com())
                } else {
                    (Vector3::zeros(), Matrix3::zeros())
                };
                let body = world.insert_body(
                    RigidBodyBuilder::dynamic()
                        .additional_mass_properties(MassProperties::with_inertia_matrix(
                            vec_to_glam(&com),
                            mass,
                            matrix_to_glam(&i_com),
                        ))
                        .can_sleep(false),
                );
                let frame1 = joint.placement * x_to_z();
                let frame2 = x_to_z();
                let locked = match joint.kind {
                    JointKind::Revolute => JointAxesMask::LOCKED_REVOLUTE_AXES,
                    JointKind::Prismatic => JointAxesMask::LOCKED_PRISMATIC_AXES,
                };
                let mut generic = GenericJointBuilder::new(locked)
                    .local_frame1(pose_to_glam(&frame1))
                    .local_frame2(pose_to_glam(&frame2))
                    .contacts_enabled(false)
                    .build();
                let coulomb = actuation.friction.coulomb;
                if coulomb > 0.0 {
                    // Coulomb friction, exactly: a motor holding zero joint velocity whose force
                    // is capped at c (stiffness = damping = 0 makes it a hard velocity
                    // constraint within the cap).
                    let axis = match joint.kind {
                        JointKind::Revolute => JointAxis::AngX,
                        JointKind::Prismatic => JointAxis::LinX,
                    };
                    generic.set_motor(axis, 0.0, 0.0, 0.0, 0.0);
                    generic.set_motor_max_force(axis, coulomb);
                }
                let handle = world
                    .insert_multibody_joint(parent, body, generic)
                    .ok_or_else(|| {
                        internal(format!("robot '{}': joint {k} not inserted", arm.name))
                    })?;
                links.push(body);
                handles.push(handle);
                parent = body;
            }
            let tool_link = *links
                .last()
                .ok_or_else(|| unsupported(format!("robot '{}' has no joints", arm.name)))?;
            let (tip, grasp_joint) = if arm.constraint_dim() == 6 && !with_object {
                (None, None)
            } else if arm.constraint_dim() == 6 {
                let joint = FixedJointBuilder::new()
                    .local_frame1(pose_to_glam(&model.tool))
                    .local_frame2(pose_to_glam(&arm.object_from_tool))
                    .contacts_enabled(false)
                    .build();
                (
                    None,
                    Some(world.insert_impulse_joint(tool_link, object, joint)),
                )
            } else {
                // The sphere's surface touches the object at the tool point: its centre lies
                // r behind it along the inward normal (the tool's z).
                let centre = model.tool * nalgebra::Point3::new(0.0, 0.0, -r_tip);
                let c = world.insert_collider(
                    ColliderBuilder::ball(r_tip)
                        .translation(vec_to_glam(&centre.coords))
                        .density(0.0)
                        .friction(arm.mu)
                        .friction_combine_rule(CoefficientCombineRule::Max)
                        .collision_groups(InteractionGroups::new(
                            TIPS,
                            OBJECT,
                            InteractionTestMode::And,
                        )),
                    Some(tool_link),
                );
                (Some(c), None)
            };
            let torsion_joint = (with_object && arm.torsion() > 0.0 && tip.is_some()).then(|| {
                let mut spin = GenericJointBuilder::new(JointAxesMask::empty())
                    .local_frame1(pose_to_glam(&(model.tool * x_to_z())))
                    .local_frame2(pose_to_glam(&(arm.object_from_tool * x_to_z())))
                    // The tip must still touch the object (a joint disables that by default
                    // when told so; here it carries only the spin).
                    .contacts_enabled(true)
                    .build();
                spin.set_motor(JointAxis::AngX, 0.0, 0.0, 0.0, 0.0);
                spin.set_motor_max_force(JointAxis::AngX, 0.0);
                world.insert_impulse_joint(tool_link, object, spin)
            });
            let first_joint = handles[0];
            let link_ids = handles
                .iter()
                .map(|h| world.multibody_joints.get(*h).map(|(_, id)| id))
                .collect::<Option<Vec<_>>>()
                .ok_or_else(|| internal("multibody link lookup"))?;
            arms.push(RapierArm {
                links,
                root,
                link_ids,
                first_joint,
                kinds: model.joints().iter().map(|jt| jt.kind).collect(),
                tip,
                grasp_joint,
                torsion_joint,
                torsion: arm.torsion(),
                coupled: arm.coupled(),
                mu: arm.mu,
                damping: model.joints().iter().map(|jt| jt.damping).collect(),
            });
        }
        let contacts = vec![ContactMeasurement::default(); arms.len()];
        world.integration_parameters.dt = dt;
        let mut plant = RapierPlant {
            world,
            arms,
            object,
            object_collider,
            com: system.object_com,
            substeps: settings.substeps as f64,
            actuation,
            last: PlantStep {
                state: state.clone(),
                contacts,
                saturated: 0,
            },
        };
        plant.reset(state)?;
        Ok(plant)
    }

    /// Puts every arm at `state`'s joint positions and velocities, and the object at its pose
    /// and twist.
    fn put(&mut self, state: &State) -> Result<(), PlantError> {
        let PhysicsWorld {
            bodies,
            multibody_joints,
            ..
        } = &mut self.world;
        for (j, arm) in self.arms.iter().enumerate() {
            let (mb, _) = multibody_joints
                .get_mut(arm.first_joint)
                .ok_or_else(|| internal("multibody vanished"))?;
            // The fixed root collapses to 0 DoF on the first forward kinematics, which
            // re-indexes the generalised vectors: do it before touching them.
            mb.forward_kinematics(bodies, true);
            // Rapier's default joint damping (0.1) is replaced by the model's joint damping plus
            // the plant's viscous joint friction (0 unless `[plant] joint_viscous`), which
            // Rapier integrates implicitly (a force −d·q̇).
            for (dof, d) in mb.damping_mut().iter_mut().zip(&arm.damping) {
                *dof = d + self.actuation.friction.viscous;
            }
            if mb.ndofs() != arm.links.len() {
                return Err(internal(format!(
                    "arm {}: multibody has {} DoF, the model {}",
                    j + 1,
                    mb.ndofs(),
                    arm.links.len()
                )));
            }
            for (k, &id) in arm.link_ids.iter().enumerate() {
                let link = mb.link_mut(id).ok_or_else(|| internal("link id"))?;
                let current = joint_coordinate(&link.joint, arm.kinds[k]);
                link.joint.apply_displacement(&[state.q[j][k] - current]);
            }
            mb.forward_kinematics(bodies, true);
            mb.update_rigid_bodies(bodies, true);
            // Generalised velocities: one DoF per link, in link order.
            let mut v = mb.generalized_velocity_mut();
            for (k, &id) in arm.link_ids.iter().enumerate() {
                // Link 0 is the root; joint k's DoF sits at index id − 1.
                v[id - 1] = state.v[j][k];
            }
        }
        let object_pose = Pose::from_parts(
            nalgebra::Translation3::from(state.position),
            nalgebra::Rotation3::from_matrix_unchecked(state.rotation),
        );
        let body = &mut bodies[self.object];
        body.set_position(pose_to_glam(&object_pose), true);
        if body.is_dynamic() {
            let com_velocity = state.velocity + state.omega.cross(&(state.rotation * self.com));
            body.set_linvel(vec_to_glam(&com_velocity), true);
            body.set_angvel(vec_to_glam(&state.omega), true);
        }
        self.read_state();
        Ok(())
    }

    /// Reads the engine's state into `self.last.state`.
    fn read_state(&mut self) {
        let state = &mut self.last.state;
        for (j, arm) in self.arms.iter().enumerate() {
            let Some((mb, _)) = self.world.multibody_joints.get(arm.first_joint) else {
                continue;
            };
            for (k, &id) in arm.link_ids.iter().enumerate() {
                if let Some(link) = mb.link(id) {
                    state.q[j][k] = joint_coordinate(&link.joint, arm.kinds[k]);
                    state.v[j][k] = mb.joint_velocity(link)[0];
                }
            }
        }
        let body = &self.world.bodies[self.object];
        state.position = vec_from_glam(body.translation());
        state.rotation = rotation_from_glam(*body.rotation());
        state.omega = vec_from_glam(body.angvel());
        state.velocity =
            vec_from_glam(body.linvel()) - state.omega.cross(&(state.rotation * self.com));
    }

    /// World pose of a link body of arm `j` (joint frame `k`), for checks.
    pub fn link_pose(&self, j: usize, k: usize) -> Pose {
        pose_from_glam(self.world.bodies[self.arms[j].links[k]].position())
    }

    fn measure(&mut self) {
        let dt = self.world.integration_parameters.dt;
        let body = &self.world.bodies[self.object];
        // Rapier's linear velocity is the centre of mass's.
        let (x_obj, v_obj, w_obj) = (
            vec_from_glam(body.center_of_mass()),
            vec_from_glam(body.linvel()),
            vec_from_glam(body.angvel()),
        );
        for (j, arm) in self.arms.iter().enumerate() {
            let previous = self.last.contacts[j];
            let mut m = ContactMeasurement {
                slip_distance: previous.slip_distance,
                losses: previous.losses,
                ..Default::default()
            };
            if let Some(handle) = arm.grasp_joint {
                if let Some(joint) = self.world.impulse_joints.get(handle) {
                    // The joint's impulses are those of the last substep, in the joint frame on
                    // body 1 (the tool link), about its anchor (the contact point); the object
                    // feels the opposite. × substeps / dt turns them into the step's force.
                    let tool = self.world.bodies[joint.body1()].position();
                    let frame = *tool * joint.data.local_frame1;
                    let imp = joint.impulses;
                    let f = vec_from_glam(frame.rotation * Vec3::new(imp[0], imp[1], imp[2]));
                    // The angular rows' Jacobian is the differential of the relative
                    // quaternion, ½·R(frame 1) for frames that coincide (rapier's
                    // `diff_conj1_2_tr`): the moment is half the frame-rotated impulses.
                    let tq =
                        vec_from_glam(frame.rotation * Vec3::new(imp[3], imp[4], imp[5])) * 0.5;
                    m.force = -Vector6::new(f.x, f.y, f.z, tq.x, tq.y, tq.z) * self.substeps / dt;
                    m.in_contact = true;
                }
            } else if let Some(tip) = arm.tip {
                // Normal and friction impulses summed over the pair's points, as the object
                // feels them, in the basis the solver used.
                let mut normal_impulse = 0.0;
                let mut normal_dir = Vector3::zeros();
                let mut friction = Vector3::zeros();
                let mut point_sum = Vector3::zeros();
                if let Some(pair) = self
                    .world
                    .narrow_phase
                    .contact_pair(tip, self.object_collider)
                {
                    let object_is_second = pair.collider2 == self.object_collider;
                    let sign = if object_is_second { -1.0 } else { 1.0 };
                    let object_pose = *self.world.colliders[self.object_collider].position();
                    for manifold in pair.manifolds() {
                        let n = vec_from_glam(manifold.data.normal);
                        let dir1 = -n;
                        let t1 = orthonormal_vector(&dir1);
                        let t2 = dir1.cross(&t1);
                        for pt in &manifold.points {
                            let d = &pt.data;
                            if d.impulse <= 0.0 {
                                continue;
                            }
                            // Impulse on collider 1: dir1·λn + t1·λt₁ + t2·λt₂.
                            normal_impulse += d.impulse;
                            normal_dir += dir1 * (sign * d.impulse);
                            friction +=
                                (t1 * d.tangent_impulse[0] + t2 * d.tangent_impulse[1]) * sign;
                            let local = if object_is_second {
                                pt.local_p2
                            } else {
                                pt.local_p1
                            };
                            point_sum += vec_from_glam(object_pose * local) * d.impulse;
                        }
                    }
                }
                if normal_impulse > 0.0 {
                    let f_n = normal_impulse / dt;
                    let f_t = friction / dt;
                    let f = normal_dir / dt + f_t;
                    let normal = normal_dir.normalize();
                    let point = point_sum / normal_impulse;
                    // Sliding: object material point minus tip material point, tangential part.
                    let tip_body = &self.world.bodies[*arm.links.last().expect("joints")];
                    let v_tip = vec_from_glam(tip_body.linvel())
                        + vec_from_glam(tip_body.angvel())
                            .cross(&(point - vec_from_glam(tip_body.center_of_mass())));
                    let v_o = v_obj + w_obj.cross(&(point - x_obj));
                    let rel = v_o - v_tip;
                    let slip = (rel - normal * rel.dot(&normal)).norm();
                    // The torsional motor's impulse (last substep, on the tool link about the
                    // normal — frame 1's X; a unit-axis row): the object feels the opposite.
                    let spin = arm
                        .torsion_joint
                        .and_then(|h| self.world.impulse_joints.get(h))
                        .map_or(Vector3::zeros(), |joint| {
                            let tool = self.world.bodies[joint.body1()].position();
                            let axis = (*tool * joint.data.local_frame1).rotation * Vec3::X;
                            let impulse = joint.data.motors[JointAxis::AngX as usize].impulse;
                            -vec_from_glam(axis) * impulse * self.substeps / dt
                        });
                    m.force = Vector6::new(f.x, f.y, f.z, spin.x, spin.y, spin.z);
                    m.normal_force = f_n;
                    m.tangential_force = f_t.norm();
                    let torsional = if arm.torsion > 0.0 {
                        spin.norm() / (arm.torsion * f_n)
                    } else {
                        0.0
                    };
                    let tangential = f_t.norm() / (arm.mu * f_n);
                    m.friction_utilisation = if arm.coupled {
                        tangential.hypot(torsional)
                    } else {
                        tangential.max(torsional)
                    };
                    m.in_contact = true;
                    m.slip_speed = slip;
                    m.slip_distance += slip * dt;
                }
                if previous.in_contact && !m.in_contact {
                    m.losses += 1;
                }
            }
            self.last.contacts[j] = m;
        }
    }
}

impl Plant for RapierPlant {
    fn kind(&self) -> PlantKind {
        PlantKind::Rapier
    }

    fn state(&self) -> &State {
        &self.last.state
    }

    fn last(&self) -> &PlantStep {
        &self.last
    }

    fn set_state(&mut self, state: &State) -> Result<(), PlantError> {
        self.last.state.t = state.t;
        self.put(state)
    }

    /// Applies the joint torques (held over the step) and advances by `dt`. A body that Rapier
    /// quarantined (non-finite state) is a diverged plant.
    fn advance(&mut self, torques: &[Vec<f64>], dt: f64) -> Result<(), PlantError> {
        self.world.integration_parameters.dt = dt;
        let applied = self.actuation.apply(torques);
        apply_torques(&mut self.world.bodies, &self.arms, applied);
        self.last.saturated = self.actuation.saturated();
        // Torsional friction up to γ·f_n, f_n from the previous step's contact.
        for (arm, contact) in self.arms.iter().zip(&self.last.contacts) {
            if let Some(joint) = arm
                .torsion_joint
                .and_then(|h| self.world.impulse_joints.get_mut(h, false))
            {
                let f_n = contact.normal_force.max(0.0);
                let cap = if arm.coupled {
                    // What the tangential load of the step before leaves of the limit surface.
                    let used = contact.tangential_force / arm.mu;
                    arm.torsion * (f_n * f_n - used * used).max(0.0).sqrt()
                } else {
                    arm.torsion * f_n
                };
                joint.data.set_motor_max_force(JointAxis::AngX, cap);
            }
        }
        self.world.step();
        let t = self.last.state.t + dt;
        if !self.world.quarantine().is_empty() {
            return Err(PlantError::Diverged {
                t,
                what: "Rapier quarantined a body (non-finite state)".into(),
            });
        }
        self.measure();
        self.read_state();
        self.last.state.t = t;
        Ok(())
    }
}

/// Puts the joint torques on the link bodies (held over the step).
fn apply_torques(bodies: &mut RigidBodySet, arms: &[RapierArm], torques: &[Vec<f64>]) {
    for (j, arm) in arms.iter().enumerate() {
        bodies[arm.root].reset_forces(false);
        bodies[arm.root].reset_torques(false);
        for &h in &arm.links {
            bodies[h].reset_forces(false);
            bodies[h].reset_torques(false);
        }
        for (k, &h) in arm.links.iter().enumerate() {
            let pose = *bodies[h].position();
            // The joint axis is the link frame's z (the link frame is the joint frame).
            let axis = pose.rotation * Vec3::Z;
            let parent = if k == 0 { arm.root } else { arm.links[k - 1] };
            let u = torques[j][k];
            match arm.kinds[k] {
                JointKind::Revolute => {
                    bodies[h].add_torque(axis * u, true);
                    bodies[parent].add_torque(-axis * u, true);
                }
                JointKind::Prismatic => {
                    let point = pose.translation;
                    bodies[h].add_force_at_point(axis * u, point, true);
                    bodies[parent].add_force_at_point(-axis * u, point, true);
                }
            }
        }
    }
}

fn joint_coordinate(joint: &MultibodyJoint, kind: JointKind) -> f64 {
    match kind {
        JointKind::Revolute => joint.coords()[3],
        JointKind::Prismatic => joint.coords()[0],
    }
}

/// The tangent Rapier's contact solver pairs with a normal (Pixar's branchless orthonormal
/// basis, as in `rapier3d::utils::OrthonormalBasis::orthonormal_vector`).
fn orthonormal_vector(v: &Vector3<f64>) -> Vector3<f64> {
    let sign = 1.0f64.copysign(v.z);
    let a = -1.0 / (sign + v.z);
    let b = v.x * v.y * a;
    Vector3::new(b, sign + v.y * v.y * a, -v.y)
}
