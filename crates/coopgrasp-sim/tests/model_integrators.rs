//! The model plant's two integrators against a reference that could disagree with both: the
//! same closed loop (controller at 1 ms, torques held over the step) on a plant that runs RK4
//! at a tenth of the step. RK4 and semi-implicit Euler at the full step are measured against
//! it on the object's pose, the joint angles and the contact forces; the figures are those
//! `docs/benchmarks.md` publishes ("The model plant: semi-implicit Euler beside RK4").
//! A last test checks that a run's summary names the integrator.
mod common;
use coopgrasp_core::spatial::log_rotation;
use coopgrasp_sim::plant::{Actuation, ModelPlant, Plant, Scene};
use coopgrasp_sim::scenario::{Integrator, Scenario};
use coopgrasp_sim::state::State;
use nalgebra::Vector3;

/// One closed-loop run's trajectory: per control step, the object's position and rotation,
/// the joint angles, and the contact forces reported for the step.
struct Run {
    position: Vec<Vector3<f64>>,
    rotation: Vec<nalgebra::Matrix3<f64>>,
    q: Vec<Vec<Vec<f64>>>,
    forces: Vec<Vec<Vector3<f64>>>,
    /// Largest distance of the object from its planned position (m): the tracking error the
    /// integration error is to be read against.
    tracking: f64,
}

/// `steps` control steps of `scenario` on a model plant integrating with `integrator` in
/// `substeps` equal parts of each step, the torques held over the step.
fn closed_loop(scenario: &Scenario, integrator: Integrator, substeps: usize, steps: usize) -> Run {
    let (description, mut controller, mut state) = common::set_up(scenario);
    let joints: Vec<usize> = description.arms.iter().map(|a| a.model.nq()).collect();
    let dt = scenario.simulation.dt.0;
    let mut plant = ModelPlant::new(
        &description,
        scenario.simulation.constraint_stabilisation.0,
        Actuation::ideal(&joints),
        &state,
        Scene::WithObject,
    )
    .unwrap()
    .with_integrator(integrator);
    let mut run = Run {
        position: vec![],
        rotation: vec![],
        q: vec![],
        forces: vec![],
        tracking: 0.0,
    };
    for _ in 0..steps {
        let torques = controller.tick(&state).torques.clone();
        let mut forces = vec![Vector3::zeros(); joints.len()];
        for _ in 0..substeps {
            let step = plant.step(&torques, dt / substeps as f64).unwrap();
            // The step's mean force (over its substeps for the reference).
            for (f, c) in forces.iter_mut().zip(&step.contacts) {
                *f += c.force.fixed_rows::<3>(0) / substeps as f64;
            }
        }
        state = State::clone(plant.state());
        let planned = controller.trajectory().at(state.t).position;
        run.tracking = run.tracking.max((state.position - planned).norm());
        run.position.push(state.position);
        run.rotation.push(state.rotation);
        run.q.push(state.q.clone());
        run.forces.push(forces);
    }
    run
}

/// Largest deviations of `run` from `reference`: object position (m), orientation (rad),
/// joint angle (rad), and contact force relative to the reference's largest force.
fn deviation(run: &Run, reference: &Run) -> [f64; 4] {
    let mut out = [0.0_f64; 4];
    let largest_force = reference
        .forces
        .iter()
        .flatten()
        .map(|f| f.norm())
        .fold(0.0, f64::max);
    for k in 0..reference.position.len() {
        out[0] = out[0].max((run.position[k] - reference.position[k]).norm());
        let relative = log_rotation(&(run.rotation[k] * reference.rotation[k].transpose()));
        out[1] = out[1].max(relative.norm());
        for (a, b) in run.q[k]
            .iter()
            .flatten()
            .zip(reference.q[k].iter().flatten())
        {
            out[2] = out[2].max((a - b).abs());
        }
        for (a, b) in run.forces[k].iter().zip(&reference.forces[k]) {
            out[3] = out[3].max((a - b).norm() / largest_force);
        }
    }
    out
}

/// The published bounds of the deviations from the reference, [position (m), orientation
/// (rad), joint angle (rad), relative force], for RK4 and semi-implicit Euler at 1 ms.
const RK4_BOUNDS: [f64; 4] = [1e-12, 1e-11, 1e-11, 1e-5];
const EULER_BOUNDS: [f64; 4] = [3e-5, 2e-5, 4e-5, 1.5e-3];
const WHAT: [&str; 4] = ["position", "orientation", "joint angle", "relative force"];

/// 2 s of the paper's scenarios (the carry's start, where the accelerations are largest).
/// RK4 at 1 ms stays at rounding level; semi-implicit Euler is first order, and its error is
/// larger than the tracking error the controller reaches on the exact model (the test fails
/// if either stops being true).
#[test]
fn semi_implicit_euler_and_rk4_against_rk4_at_a_tenth_of_the_step() {
    for name in ["paper_three_supports.toml", "paper_two_robots.toml"] {
        let scenario = common::scenario(name);
        let steps = 2000;
        let reference = closed_loop(&scenario, Integrator::Rk4, 10, steps);
        let rk4 = deviation(
            &closed_loop(&scenario, Integrator::Rk4, 1, steps),
            &reference,
        );
        let euler = deviation(
            &closed_loop(&scenario, Integrator::SemiImplicitEuler, 1, steps),
            &reference,
        );
        println!(
            "{name}: tracking {:.3e}; rk4 {rk4:?}; semi-implicit euler {euler:?}",
            reference.tracking
        );
        for k in 0..4 {
            assert!(
                rk4[k] <= RK4_BOUNDS[k],
                "{name}: RK4's {} deviation {:e} > {:e}",
                WHAT[k],
                rk4[k],
                RK4_BOUNDS[k]
            );
            assert!(
                euler[k] <= EULER_BOUNDS[k],
                "{name}: semi-implicit Euler's {} deviation {:e} > {:e}",
                WHAT[k],
                euler[k],
                EULER_BOUNDS[k]
            );
        }
        assert!(
            euler[0] > 100.0 * reference.tracking,
            "{name}: semi-implicit Euler's position deviation {:e} is within 100× the tracking \
             error {:e}: the docs say it dominates",
            euler[0],
            reference.tracking
        );
    }
}

/// A run's summary says which integrator the model plant used (they differ in accuracy), and
/// none on the Rapier plant.
#[test]
fn the_summary_names_the_model_plants_integrator() {
    let mut scenario = common::scenario("paper_two_robots.toml");
    let integrator = |s: &Scenario| {
        coopgrasp_sim::run::run(s, Some(0.01))
            .unwrap()
            .summary
            .integrator
    };
    assert_eq!(integrator(&scenario).as_deref(), Some("rk4"));
    scenario.simulation.integrator = Integrator::SemiImplicitEuler;
    assert_eq!(
        integrator(&scenario).as_deref(),
        Some("semi_implicit_euler")
    );
    assert_eq!(
        integrator(&common::on_rapier("paper_two_robots.toml")),
        None
    );
}
