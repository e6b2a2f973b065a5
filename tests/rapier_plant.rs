//! The Rapier plant against the core: two independent dynamics (static torques vs RNEA, a free
//! swing vs the core's forward dynamics), then the paper scenarios under frictional contact.
mod common;
use common::scenario;
use coopgrasp::core::{self as core_, Data};
use coopgrasp::sim::rapier::RapierPlant;
use coopgrasp::sim::scenario::Scenario;
use coopgrasp::sim::system::{State, System};

fn system_and_state(name: &str) -> (System, State) {
    let s = scenario(name);
    let mut system = System::new(&s).unwrap();
    let state = system.initial_state().unwrap();
    (system, state)
}

/// Link poses built by Rapier from the joint coordinates equal the core's joint frames.
#[test]
fn link_frames_match_core_kinematics() {
    let (system, mut state) = system_and_state("paper_three_supports.toml");
    for (j, q) in state.q.iter_mut().enumerate() {
        for (k, x) in q.iter_mut().enumerate() {
            *x += 0.1 * (k as f64 + 1.0) * if j % 2 == 0 { 1.0 } else { -1.0 };
        }
    }
    let plant = RapierPlant::arms_only(&system, &state).unwrap();
    let mut back = state.clone();
    plant.read_state(&mut back);
    for j in 0..system.arms.len() {
        let model = &system.arms[j].model;
        let mut data = Data::new(model);
        core_::forward_kinematics(model, &mut data, &state.q[j]).unwrap();
        for k in 0..model.nq() {
            let core_pose = data.world_from_joint[k];
            let rapier_pose = plant.link_pose(j, k);
            let d = (core_pose.to_homogeneous() - rapier_pose.to_homogeneous()).norm();
            assert!(d < 1e-12, "arm {j} joint {k}: {d}");
            assert!((back.q[j][k] - state.q[j][k]).abs() < 1e-12);
            assert!((back.v[j][k] - state.v[j][k]).abs() < 1e-12);
        }
    }
}

/// Holding a pose under gravity: the torques that keep Rapier's arm still are the core's
/// RNEA gravity torques. The residual acceleration after one step, mapped through the mass
/// matrix, is the torque error; it must stay within 1 % of the largest gravity torque.
#[test]
fn static_torques_match_rnea() {
    let (system, mut state) = system_and_state("paper_three_supports.toml");
    for v in state.v.iter_mut() {
        v.iter_mut().for_each(|x| *x = 0.0);
    }
    // A pose that loads every joint (the wrist included).
    for q in state.q.iter_mut() {
        for (k, x) in q.iter_mut().enumerate() {
            *x += 0.4 + 0.1 * k as f64;
        }
    }
    let mut plant = RapierPlant::arms_only(&system, &state).unwrap();
    let mut torques = Vec::new();
    for (j, arm) in system.arms.iter().enumerate() {
        let mut data = Data::new(&arm.model);
        torques.push(
            core_::gravity_torques(&arm.model, &mut data, &state.q[j])
                .unwrap()
                .to_vec(),
        );
    }
    let dt = system.scenario.simulation.dt.0;
    plant.step(&torques).unwrap();
    let mut after = state.clone();
    plant.read_state(&mut after);
    for (j, arm) in system.arms.iter().enumerate() {
        let n = arm.model.nq();
        let mut data = Data::new(&arm.model);
        core_::crba(&arm.model, &mut data, &state.q[j]).unwrap();
        let qdd: Vec<f64> = (0..n).map(|k| after.v[j][k] / dt).collect();
        let g_max = torques[j].iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(g_max > 1.0, "the pose must load the joints");
        for a in 0..n {
            let err: f64 = (0..n).map(|b| data.mass_matrix[(a, b)] * qdd[b]).sum();
            assert!(
                err.abs() <= 0.01 * g_max,
                "arm {j} joint {a}: torque error {err} vs gravity torque {}",
                torques[j][a]
            );
        }
        // And the same pose without those torques does move (the check can fail).
    }
    let mut plant = RapierPlant::arms_only(&system, &state).unwrap();
    let zero: Vec<Vec<f64>> = torques.iter().map(|t| vec![0.0; t.len()]).collect();
    plant.step(&zero).unwrap();
    plant.read_state(&mut after);
    assert!(after.v.iter().flatten().any(|v| v.abs() > 1e-3));
}

/// Largest joint-position difference between Rapier (with `substeps`) and the core's forward
/// dynamics (RK4 at 0.1 ms) after a 1 s free swing under zero torque, over all arms.
fn free_swing_error(substeps: usize) -> f64 {
    let mut s = scenario("paper_three_supports.toml");
    s.rapier.substeps = substeps;
    let mut system = System::new(&s).unwrap();
    let state = system.initial_state().unwrap();
    let mut worst = 0.0f64;
    let mut plant = RapierPlant::arms_only(&system, &state).unwrap();
    let zero: Vec<Vec<f64>> = state.q.iter().map(|q| vec![0.0; q.len()]).collect();
    let dt = system.scenario.simulation.dt.0;
    let steps = (1.0 / dt).round() as usize;
    for _ in 0..steps {
        plant.step(&zero).unwrap();
    }
    let mut rapier = state.clone();
    plant.read_state(&mut rapier);
    for (j, arm) in system.arms.iter().enumerate() {
        let model = &arm.model;
        let n = model.nq();
        let mut data = Data::new(model);
        let tau = vec![0.0; n];
        let mut f = |q: &[f64], v: &[f64]| -> Vec<f64> {
            core_::forward_dynamics(model, &mut data, q, v, &tau)
                .unwrap()
                .to_vec()
        };
        let (mut q, mut v) = (state.q[j].clone(), state.v[j].clone());
        let h = 1e-4;
        for _ in 0..10_000 {
            let add = |x: &[f64], d: &[f64], s: f64| -> Vec<f64> {
                x.iter().zip(d).map(|(a, b)| a + s * b).collect()
            };
            let a1 = f(&q, &v);
            let (q2, v2) = (add(&q, &v, h / 2.0), add(&v, &a1, h / 2.0));
            let a2 = f(&q2, &v2);
            let (q3, v3) = (add(&q, &v2, h / 2.0), add(&v, &a2, h / 2.0));
            let a3 = f(&q3, &v3);
            let (q4, v4) = (add(&q, &v3, h), add(&v, &a3, h));
            let a4 = f(&q4, &v4);
            for k in 0..n {
                q[k] += h / 6.0 * (v[k] + 2.0 * v2[k] + 2.0 * v3[k] + v4[k]);
                v[k] += h / 6.0 * (a1[k] + 2.0 * a2[k] + 2.0 * a3[k] + a4[k]);
            }
        }
        let dq = (0..n)
            .map(|k| (q[k] - rapier.q[j][k]).abs())
            .fold(0.0, f64::max);
        let travel = (0..n)
            .map(|k| (q[k] - state.q[j][k]).abs())
            .fold(0.0, f64::max);
        eprintln!("{substeps} substeps, arm {j}: free swing travel {travel:.3}, |q_rapier − q_core| = {dq:.2e}");
        assert!(travel > 0.1, "the arm must actually swing");
        worst = worst.max(dq);
    }
    worst
}

/// The free swing matches the core's forward dynamics, and Rapier's (semi-implicit, first
/// order) error shrinks with the substep: measured 2.1e-4 rad at 4 substeps and 8.3e-4 at 1,
/// after 4.7 rad of travel.
#[test]
fn free_swing_matches_forward_dynamics() {
    let e4 = free_swing_error(4);
    let e1 = free_swing_error(1);
    assert!(e4 < 5e-4, "{e4}");
    assert!(e1 < 2e-3, "{e1}");
    let order = e1 / e4;
    assert!(
        (2.5..6.0).contains(&order),
        "error ratio {order} for 4× smaller substeps"
    );
}

fn on_rapier(name: &str) -> Scenario {
    let mut s = scenario(name);
    s.simulation.plant = coopgrasp::sim::scenario::PlantKind::Rapier;
    s
}

/// The feasible paper scenario (b) under real frictional contact for its whole trajectory:
/// the object is carried without slipping, lost contact or drop, and tracks the trajectory.
#[test]
fn feasible_paper_scenario_is_carried_on_rapier() {
    let s = on_rapier("paper_three_supports.toml");
    let r = coopgrasp::sim::run::run(&s, None).unwrap();
    let sum = &r.summary;
    eprintln!("{}", coopgrasp::sim::run::summary_table(sum));
    assert_eq!(sum.plant, "rapier");
    assert!((sum.simulated_time - 10.0).abs() < 1e-9 && sum.steps == 10_000);
    assert_eq!(sum.dropped_at, None);
    assert_eq!(sum.contact_losses, 0);
    assert!(sum.max_slip < 1e-3, "slip {}", sum.max_slip);
    assert!(sum.max_position_error <= 5e-3, "{}", sum.max_position_error);
    assert!(
        sum.max_orientation_error <= 0.02,
        "{}",
        sum.max_orientation_error
    );
    assert!(!sum.would_slip);
    for x in &r.samples {
        for (j, m) in x.measured.as_ref().unwrap().iter().enumerate() {
            assert!(m.in_contact, "t = {} contact {j}", x.t);
            // Rapier's Coulomb cone: |f_t| ≤ μ f_n.
            assert!(
                m.tangential_force <= s.robots[j].contact.mu.0 * m.normal_force * (1.0 + 1e-6),
                "t = {} contact {j}: {} > μ·{}",
                x.t,
                m.tangential_force,
                m.normal_force
            );
        }
    }
}

/// Two arms with rigid grasps (scenario a) on Rapier: tracking, and the fixed joints carry the
/// planned wrenches.
#[test]
fn two_robot_rigid_grasps_on_rapier() {
    let s = on_rapier("paper_two_robots.toml");
    let r = coopgrasp::sim::run::run(&s, Some(3.0)).unwrap();
    let sum = &r.summary;
    assert!(sum.max_position_error <= 5e-3, "{}", sum.max_position_error);
    assert!(sum.max_orientation_error <= 0.02);
    assert!(
        sum.max_planned_actual_difference < 0.02,
        "{}",
        sum.max_planned_actual_difference
    );
    assert_eq!(sum.dropped_at, None);
}

/// μ too low for the trajectory: `check` flags it before the run, and in Rapier the object
/// slides on the tips and is dropped.
#[test]
fn too_little_friction_is_flagged_and_slips_on_rapier() {
    let mut s = on_rapier("paper_three_supports.toml");
    for r in &mut s.robots {
        r.contact.mu = coopgrasp::sim::scenario::Positive(0.002);
    }
    let report = coopgrasp::sim::run::check(&s).unwrap();
    let (t, reason) = report.first_infeasible.clone().expect("check must flag it");
    assert!(t < 1.0, "{t}: {reason}");
    let r = coopgrasp::sim::run::run(&s, None).unwrap();
    assert!(r.summary.would_slip);
    assert!(r.summary.max_slip > 1e-3, "{}", r.summary.max_slip);
    assert!(r.summary.dropped_at.is_some());
    // Sliding contacts sit on the cone's surface, never outside it.
    for x in &r.samples {
        for m in x.measured.as_ref().unwrap() {
            assert!(m.friction_utilisation <= 1.0 + 1e-6);
        }
    }
}

/// The measured contact forces are the forces that move the object in Rapier: their sum plus
/// gravity equals m Δv/dt at every step, and their moments about the centre of mass match
/// the change of angular momentum.
#[test]
fn measured_forces_balance_the_object() {
    let s = on_rapier("paper_three_supports.toml");
    let mut system = System::new(&s).unwrap();
    let mut state = system.initial_state().unwrap();
    let mut plant = RapierPlant::new(&system, &state).unwrap();
    let mut cmd = system.new_command();
    let dt = s.simulation.dt.0;
    let m = system.object.mass;
    let (mut worst_f, mut worst_m, mut scale) = (0.0f64, 0.0f64, 0.0f64);
    for step in 0..1000 {
        system.control_into(&state, &mut cmd);
        let measured = plant.step(&cmd.torques).unwrap().to_vec();
        let mut next = state.clone();
        plant.read_state(&mut next);
        let sum: nalgebra::Vector3<f64> = measured
            .iter()
            .map(|c| c.force.fixed_rows::<3>(0).into_owned())
            .sum();
        let inertia_change = m * (next.velocity - state.velocity) / dt - m * system.gravity;
        worst_f = worst_f.max((sum - inertia_change).norm());
        scale = scale.max(sum.norm());
        // Moments: contact points from the object pose (tips touch the box at the contacts).
        let i_body = system.object.inertia;
        let l = |st: &State| st.rotation * i_body * st.rotation.transpose() * st.omega;
        let moment: nalgebra::Vector3<f64> = measured
            .iter()
            .enumerate()
            .map(|(j, c)| {
                let r = next.rotation * system.arms[j].object_from_tool.translation.vector;
                r.cross(&c.force.fixed_rows::<3>(0).into_owned())
            })
            .sum();
        if step > 10 {
            worst_m = worst_m.max((moment - (l(&next) - l(&state)) / dt).norm());
        }
        state = next;
    }
    eprintln!("force balance {worst_f:.2e} N of {scale:.2} N; moment balance {worst_m:.2e} N·m");
    assert!(worst_f < 1e-6 * scale, "{worst_f}");
    // Angular: the contact point moves with the tip's penetration and Rapier's gyroscopic
    // term is semi-implicit, so this is looser.
    assert!(worst_m < 2e-3, "{worst_m}");
}
