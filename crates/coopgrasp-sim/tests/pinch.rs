//! Two UR5s squeezing a box between two point contacts (`tests/data/scenarios/
//! ur5_pinch_point.toml`): no moment about the line through the contacts can be produced, so
//! the controller drops the feedback it cannot act on instead of making the grasp degenerate;
//! the box is carried on both plants and `check` agrees.
mod common;
use common::repo_path;
use coopgrasp_sim::run::{check, run};
use coopgrasp_sim::scenario::{PlantKind, Scenario};

fn pinch(plant: PlantKind) -> Scenario {
    let mut s = Scenario::load(repo_path("tests/data/scenarios/ur5_pinch_point.toml")).unwrap();
    s.simulation.plant = plant;
    s
}

#[test]
fn a_two_point_pinch_is_carried_on_both_plants_and_check_agrees() {
    assert!(check(&pinch(PlantKind::Model)).unwrap().ok());
    for plant in [PlantKind::Model, PlantKind::Rapier] {
        let r = run(&pinch(plant), None).unwrap();
        let s = &r.summary;
        // Before the feedback was projected, Rapier's free roll about the contact line made
        // 5939 of 6000 ticks degenerate (held forces).
        assert_eq!(
            s.non_optimal_steps, 0,
            "{plant:?}: {:?}",
            s.non_optimal_by_status
        );
        assert!(s.dropped_at.is_none() && !s.would_slip, "{plant:?}");
        assert!(s.max_slip <= 1e-3, "{plant:?}: slip {}", s.max_slip);
        assert!(
            s.rms_position_error <= 1e-4,
            "{plant:?}: {}",
            s.rms_position_error
        );
        // What it cannot produce is the feedback about the contact line, dropped before the
        // solve: the trajectory itself (translation only) asks for none of it.
        assert!(
            s.max_unproducible_moment < 1e-9,
            "{plant:?}: {}",
            s.max_unproducible_moment
        );
    }
}
