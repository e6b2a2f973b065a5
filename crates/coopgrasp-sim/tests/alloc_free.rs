//! Proves the controller tick and the plant seam allocate nothing after set-up: a counting
//! global allocator.
mod common;
#[path = "../../coopgrasp-core/tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::ALLOCATIONS;
use std::sync::atomic::Ordering;

#[test]
fn controller_tick_does_not_allocate() {
    use coopgrasp_sim::plant::{Actuation, ModelPlant, Plant, Scene};
    for name in ["paper_three_supports.toml", "paper_two_robots.toml"] {
        let scenario = common::scenario(name);
        let (description, mut controller, mut state) = common::set_up(&scenario);
        let dt = scenario.simulation.dt.0;
        let mut plant = ModelPlant::new(
            &description,
            scenario.simulation.constraint_stabilisation.0,
            Actuation::ideal(
                &description
                    .arms
                    .iter()
                    .map(|a| a.model.nq())
                    .collect::<Vec<_>>(),
            ),
            &state,
            Scene::WithObject,
        )
        .unwrap();
        controller.tick(&state); // the first tick sizes the mid-step buffer
        let mut counted = 0;
        for _ in 0..20 {
            let before = ALLOCATIONS.load(Ordering::SeqCst);
            controller.tick(&state);
            counted += ALLOCATIONS.load(Ordering::SeqCst) - before;
            // The model plant's step (heap algebra) is not counted here.
            plant.step(&controller.command().torques, dt).unwrap();
            state.copy_from(plant.state());
        }
        let cmd = controller.command();
        assert_eq!(counted, 0, "{name}: {counted} allocations in 20 ticks");
        assert!(
            cmd.distribution.status.is_optimal(),
            "{name}: {}",
            cmd.distribution.status
        );
    }
}

/// The measured path of the run loop — the sensor (delay ring, noise, a motion-capture rate)
/// and the robust controller's tick from a measurement (estimate with the joint observer and the
/// pose filter, integral action, force loop, mass and centre-of-mass estimates) — allocates nothing after the first tick (the model plant's step, heap
/// algebra, is not counted).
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
        plant.step(&controller.command().torques, dt).unwrap();
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        let step = plant.last();
        sensor.measure(&step.state, &step.contacts);
        controller.tick_measured(sensor.last());
        counted += ALLOCATIONS.load(Ordering::SeqCst) - before;
    }
    assert_eq!(counted, 0, "{counted} allocations in 50 measured ticks");
}
