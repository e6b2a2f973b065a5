//! Setting up real arms: two UR5s (±2π joints) pinching a box and two Pandas holding a tray by
//! its sides (`tests/data/scenarios/`) are found by the multi-start IK at t = 0 and followed
//! along the trajectory; `q0` picks the branch; a bad `q0` is a build error naming it.
mod common;
use common::repo_path;
use coopgrasp_sim::build::describe;
use coopgrasp_sim::controller::Controller;
use coopgrasp_sim::run::{check, run, RunError};
use coopgrasp_sim::scenario::{Finite, Scenario};
use std::f64::consts::PI;

fn load(name: &str) -> Scenario {
    Scenario::load(repo_path("tests/data/scenarios").join(name)).unwrap()
}

fn initial_q(s: &Scenario) -> Vec<Vec<f64>> {
    let d = describe(s).unwrap();
    Controller::new(&d, s).unwrap().initial_state().unwrap().q
}

#[test]
fn two_ur5s_are_set_up_on_the_turn_nearest_the_seed_and_followed() {
    let s = load("ur5_pinch.toml");
    let report = check(&s).unwrap();
    assert!(report.ok(), "{report:?}");
    assert_eq!(report.samples, 601);
    // ±2π joints, seed 0: every angle within half a turn of it (not 6.24 rad on wrist 1).
    for q in initial_q(&s) {
        for x in q {
            assert!(x.abs() <= PI + 1e-9, "{x}");
        }
    }
    let r = run(&s, Some(1.5)).unwrap();
    assert!(
        r.summary.max_position_error < 1e-6,
        "{}",
        r.summary.max_position_error
    );
}

#[test]
fn q0_picks_the_branch_and_a_bad_q0_names_itself() {
    let mut s = load("ur5_pinch.toml");
    let default = initial_q(&s)[0].clone();
    // The other elbow: shoulder and wrist 1 absorb the flipped elbow angle.
    let (a, b, c) = (default[1], default[2], default[3]);
    let other = [default[0], a + b, -b, c + b, default[4], default[5]];
    s.robots[0].q0 = Some(other.iter().map(|x| Finite(*x)).collect());
    let flipped = initial_q(&s)[0].clone();
    let near: f64 = flipped
        .iter()
        .zip(&other)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(near < 0.2, "{flipped:?} vs q0 {other:?}");
    assert!(
        (flipped[2] + default[2]).abs() < 1e-6 && default[2].abs() > 1.0,
        "elbow flipped"
    );
    assert!(check(&s).unwrap().ok());

    s.robots[0].q0 = Some(vec![Finite(0.0); 5]);
    let e = describe(&s).unwrap_err().to_string();
    assert!(
        e.contains("right") && e.contains("q0: expected 6 entries (one per joint), got 5"),
        "{e}"
    );
    let mut q0 = vec![Finite(0.0); 6];
    q0[3] = Finite(7.0);
    s.robots[0].q0 = Some(q0);
    let e = describe(&s).unwrap_err().to_string();
    assert!(e.contains("q0[3] = 7 is outside joint 3's limits"), "{e}");
    assert!(matches!(run(&s, Some(0.1)), Err(RunError::Build(_))));
}

#[test]
fn two_pandas_are_set_up_on_a_side_grasp_and_followed() {
    let s = load("panda_tray.toml");
    let report = check(&s).unwrap();
    assert!(report.ok(), "{report:?}");
    let r = run(&s, Some(1.5)).unwrap();
    assert!(
        r.summary.max_position_error < 1e-6 && r.summary.non_optimal_steps == 0,
        "{:?}",
        r.summary
    );
}
