//! Proves the controller tick and the model plant's step allocate nothing after set-up: a
//! counting global allocator.
mod common;
#[path = "../../coopgrasp-core/tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::ALLOCATIONS;
use std::sync::atomic::Ordering;

/// Point contacts, rigid grasps, soft fingers (the UR5s) and 7-joint arms (the Pandas).
#[test]
fn controller_tick_and_model_plant_step_do_not_allocate() {
    use coopgrasp_sim::plant::{Actuation, ModelPlant, Plant, Scene};
    use coopgrasp_sim::scenario::Integrator;
    for name in [
        "paper_three_supports.toml",
        "paper_two_robots.toml",
        "dual_ur5_box.toml",
        "dual_panda_tray.toml",
    ] {
        let scenario = common::scenario(name);
        let (description, mut controller, mut state) = common::set_up(&scenario);
        let dt = scenario.simulation.dt.0;
        let new_plant = |integrator, state: &_| {
            ModelPlant::new(
                &description,
                scenario.simulation.constraint_stabilisation.0,
                Actuation::ideal(
                    &description
                        .arms
                        .iter()
                        .map(|a| a.model.nq())
                        .collect::<Vec<_>>(),
                ),
                state,
                Scene::WithObject,
            )
            .unwrap()
            .with_integrator(integrator)
        };
        let mut plant = new_plant(Integrator::Rk4, &state);
        let mut euler = new_plant(Integrator::SemiImplicitEuler, &state);
        controller.tick(&state); // the first tick sizes the mid-step buffer
        let (mut ticks, mut steps) = (0, 0);
        for _ in 0..20 {
            let before = ALLOCATIONS.load(Ordering::SeqCst);
            controller.tick(&state);
            let between = ALLOCATIONS.load(Ordering::SeqCst);
            plant.step(&controller.command().torques, dt).unwrap();
            euler.step(&controller.command().torques, dt).unwrap();
            state.copy_from(plant.state());
            ticks += between - before;
            steps += ALLOCATIONS.load(Ordering::SeqCst) - between;
        }
        let cmd = controller.command();
        assert_eq!(ticks, 0, "{name}: {ticks} allocations in 20 ticks");
        assert_eq!(
            steps, 0,
            "{name}: {steps} allocations in 20 model-plant steps of each integrator"
        );
        assert!(
            cmd.distribution.status.is_optimal(),
            "{name}: {}",
            cmd.distribution.status
        );
    }
}

/// The measured path of the run loop — the sensor (delay ring, noise, a motion-capture rate)
/// and the robust controller's tick from a measurement (estimate with the joint observer and the
/// pose filter, integral action, force loop, mass and centre-of-mass estimates) and the model
/// plant's step with noisy actuation and joint friction allocate nothing after the first tick.
#[test]
fn measured_tick_and_sensor_do_not_allocate() {
    use coopgrasp_sim::plant::{build, Scene};
    use coopgrasp_sim::sensing::Sensor;
    let mut scenario = common::scenario("paper_three_supports.toml");
    scenario.apply_uncertainty(2);
    scenario.controller.robust = true;
    scenario.controller.estimate_mass = Some(true);
    scenario.controller.estimate_com = Some(true);
    let (description, mut controller, state) = common::set_up(&scenario);
    let dt = scenario.simulation.dt.0;
    let mut plant = build(
        coopgrasp_sim::scenario::PlantKind::Model,
        &description,
        &scenario,
        &state,
        Scene::WithObject,
    )
    .unwrap();
    let mut sensor = Sensor::new(&scenario.sensing, dt, &state);
    sensor.measure(plant.state(), &plant.last().contacts);
    controller.tick_measured(sensor.last()); // sizes the estimate and the mid-step buffer
    let mut counted = 0;
    for _ in 0..50 {
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        plant.step(&controller.command().torques, dt).unwrap();
        let step = plant.last();
        sensor.measure(&step.state, &step.contacts);
        controller.tick_measured(sensor.last());
        counted += ALLOCATIONS.load(Ordering::SeqCst) - before;
    }
    assert_eq!(
        counted, 0,
        "{counted} allocations in 50 measured ticks and plant steps"
    );
}

/// A recorded sample copied into a box of the same shape (what the output thread's boxes are
/// refilled with every step) allocates nothing and yields an equal sample; the derived
/// `clone_from` allocates every vector anew.
#[test]
fn a_sample_copied_into_a_used_one_does_not_allocate() {
    use coopgrasp_sim::plant::{Actuation, ModelPlant, Plant, Scene};
    use coopgrasp_sim::record::Sample;
    let scenario = common::scenario("paper_three_supports.toml");
    let (description, mut controller, state) = common::set_up(&scenario);
    let joints: Vec<usize> = description.arms.iter().map(|a| a.model.nq()).collect();
    let mut plant = ModelPlant::new(
        &description,
        scenario.simulation.constraint_stabilisation.0,
        Actuation::ideal(&joints),
        &state,
        Scene::WithObject,
    )
    .unwrap();
    let desired = controller.trajectory().at(state.t);
    let first = Sample::new(&state, &desired, controller.tick(&state), plant.last());
    plant
        .step(&controller.command().torques, scenario.simulation.dt.0)
        .unwrap();
    let next_state = plant.state().clone();
    let desired = controller.trajectory().at(next_state.t);
    let second = Sample::new(
        &next_state,
        &desired,
        controller.tick(&next_state),
        plant.last(),
    );
    assert_ne!(first, second);
    let mut reused = first.clone();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    reused.copy_from(&second);
    let counted = ALLOCATIONS.load(Ordering::SeqCst) - before;
    assert_eq!(counted, 0, "{counted} allocations copying a sample");
    assert_eq!(reused, second);
}
