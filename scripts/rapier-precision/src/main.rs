// Run: cargo run --release --manifest-path scripts/rapier-precision/Cargo.toml
//! f32 vs f64 Rapier on the paper arm: free swing vs the core's forward dynamics, static hold vs
//! RNEA, and step time.
#[path = "../../../crates/coopgrasp-core/tests/support/rk4.rs"]
mod rk4;
use coopgrasp_core::{self as core_, Data, JointKind, Model, Pose};
use nalgebra::{Matrix3, Vector3};
use rk4::rk4_step;

macro_rules! experiment {
    ($m:ident, $krate:ident, $real:ty) => {
        mod $m {
            use super::*;
            use $krate::prelude::*;
            fn v(x: &Vector3<f64>) -> Vec3 { Vec3::new(x.x as $real, x.y as $real, x.z as $real) }
            fn pose(p: &Pose) -> Pose3 {
                let q = nalgebra::UnitQuaternion::from_rotation_matrix(&p.rotation);
                Pose3::from_parts(v(&p.translation.vector), Rot3::from_xyzw(q.i as $real, q.j as $real, q.k as $real, q.w as $real).normalize())
            }
            fn m3(m: &Matrix3<f64>) -> Mat3 {
                Mat3::from_cols(v(&m.column(0).into_owned()), v(&m.column(1).into_owned()), v(&m.column(2).into_owned()))
            }
            /// Returns (q after `steps`, v after 1 step, seconds per step).
            pub fn run(model: &Model, q0: &[f64], torques: &[f64], steps: usize, substeps: usize) -> (Vec<f64>, Vec<f64>, f64) {
                let mut w = PhysicsWorld::new();
                w.gravity = Vec3::new(0.0, 0.0, -9.81);
                w.integration_parameters.dt = 0.001;
                w.integration_parameters.num_solver_iterations = substeps;
                let x_to_z = Pose::from_parts(nalgebra::Translation3::identity(), nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2));
                let root = w.insert_body(RigidBodyBuilder::fixed());
                let mut parent = root;
                let mut links = vec![];
                let mut handles = vec![];
                for j in model.joints() {
                    let b = w.insert_body(RigidBodyBuilder::dynamic().additional_mass_properties(MassProperties::with_inertia_matrix(v(&j.inertia.com()), j.inertia.mass as $real, m3(&j.inertia.inertia_about_com()))).can_sleep(false));
                    let locked = if j.kind == JointKind::Revolute { JointAxesMask::LOCKED_REVOLUTE_AXES } else { JointAxesMask::LOCKED_PRISMATIC_AXES };
                    let g = GenericJointBuilder::new(locked).local_frame1(pose(&(j.placement * x_to_z))).local_frame2(pose(&x_to_z)).build();
                    handles.push(w.insert_multibody_joint(parent, b, g).unwrap());
                    links.push(b);
                    parent = b;
                }
                let ids: Vec<usize> = handles.iter().map(|h| w.multibody_joints.get(*h).unwrap().1).collect();
                {
                    let PhysicsWorld { bodies, multibody_joints, .. } = &mut w;
                    let (mb, _) = multibody_joints.get_mut(handles[0]).unwrap();
                    mb.forward_kinematics(bodies, true);
                    mb.damping_mut().fill(0.0);
                    for (k, &id) in ids.iter().enumerate() {
                        mb.link_mut(id).unwrap().joint.apply_displacement(&[q0[k] as $real]);
                    }
                    mb.forward_kinematics(bodies, true);
                    mb.update_rigid_bodies(bodies, true);
                }
                let read = |w: &PhysicsWorld, vel: bool| -> Vec<f64> {
                    let (mb, _) = w.multibody_joints.get(handles[0]).unwrap();
                    ids.iter().enumerate().map(|(k, &id)| {
                        let l = mb.link(id).unwrap();
                        if vel { mb.joint_velocity(l)[0] as f64 } else if model.joints()[k].kind == JointKind::Revolute { l.joint.coords()[3] as f64 } else { l.joint.coords()[0] as f64 }
                    }).collect()
                };
                let mut v1 = vec![];
                let start = std::time::Instant::now();
                for s in 0..steps {
                    for (k, &h) in links.iter().enumerate() {
                        let p = *w.bodies[h].position();
                        let axis = p.rotation * Vec3::Z;
                        let par = if k == 0 { root } else { links[k - 1] };
                        let u = torques[k] as $real;
                        w.bodies[h].reset_forces(false); w.bodies[h].reset_torques(false);
                        if model.joints()[k].kind == JointKind::Revolute {
                            w.bodies[h].add_torque(axis * u, true);
                            w.bodies[par].add_torque(-axis * u, true);
                        } else {
                            w.bodies[h].add_force_at_point(axis * u, p.translation, true);
                            w.bodies[par].add_force_at_point(-axis * u, p.translation, true);
                        }
                    }
                    w.step();
                    if s == 0 { v1 = read(&w, true); }
                }
                let secs = start.elapsed().as_secs_f64() / steps as f64;
                (read(&w, false), v1, secs)
            }
        }
    };
}
experiment!(f32run, rapier3d, f32);
experiment!(f64run, rapier3d_f64, f64);

fn reference(model: &Model, q0: &[f64]) -> Vec<f64> {
    let n = model.nq();
    let mut d = Data::new(model);
    let tau = vec![0.0; n];
    let mut f = |q: &[f64], v: &[f64]| core_::forward_dynamics(model, &mut d, q, v, &tau).unwrap().to_vec();
    let (mut q, mut v) = (q0.to_vec(), vec![0.0; n]);
    let h = 1e-4;
    for _ in 0..10_000 {
        rk4_step(&mut q, &mut v, h, &mut f);
    }
    q
}

fn main() {
    let model = core_::paper_arm();
    let n = model.nq();
    let q0: Vec<f64> = (0..n).map(|k| 0.4 + 0.1 * k as f64).collect();
    let zero = vec![0.0; n];
    let qref = reference(&model, &q0);
    let mut d = Data::new(&model);
    let g = core_::gravity_torques(&model, &mut d, &q0).unwrap().to_vec();
    core_::crba(&model, &mut d, &q0).unwrap();
    let mm = d.mass_matrix;
    let gmax = g.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for substeps in [1, 4] {
        for (name, run) in [("f32", f32run::run as fn(&Model, &[f64], &[f64], usize, usize) -> (Vec<f64>, Vec<f64>, f64)), ("f64", f64run::run)] {
            let (q, _, secs) = run(&model, &q0, &zero, 1000, substeps);
            let swing = q.iter().zip(&qref).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            let (_, v1, _) = run(&model, &q0, &g, 1, substeps);
            let hold = (0..n).map(|a| (0..n).map(|b| mm[(a, b)] * v1[b] / 0.001).sum::<f64>().abs()).fold(0.0, f64::max);
            println!("{name} substeps={substeps}: free swing |Δq| = {swing:.2e} rad; static hold residual {:.2e} of {gmax:.1} N·m ({:.1e}); step {:.1} µs", hold, hold / gmax, secs * 1e6);
        }
    }
}
