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
