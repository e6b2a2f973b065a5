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

fn soft_pinch(plant: PlantKind) -> Scenario {
    let mut s = Scenario::load(repo_path("tests/data/scenarios/ur5_pinch.toml")).unwrap();
    s.simulation.plant = plant;
    s
}

fn max_orientation_error(r: &coopgrasp_sim::run::RunResult) -> f64 {
    r.samples
        .iter()
        .map(|x| x.orientation_error)
        .fold(0.0, f64::max)
}

#[test]
fn soft_fingers_hold_the_roll_about_the_contact_line_on_both_plants() {
    // Two UR5s, soft fingers (μ 0.6, γ 0.01 m), 0.15 rad of yaw along the path.
    for plant in [PlantKind::Model, PlantKind::Rapier] {
        let r = run(&soft_pinch(plant), None).unwrap();
        let s = &r.summary;
        assert_eq!(s.non_optimal_steps, 0, "{plant:?}");
        assert!(s.dropped_at.is_none() && !s.would_slip, "{plant:?}");
        let roll = max_orientation_error(&r);
        assert!(roll <= 2e-3, "{plant:?}: {roll}");
        assert!(s.max_slip <= 0.5e-3, "{plant:?}: {}", s.max_slip);
    }
    // Without torsional friction (γ = 0) nothing holds that roll on Rapier.
    let mut s = soft_pinch(PlantKind::Rapier);
    for r in &mut s.robots {
        r.contact.torsion = coopgrasp_sim::scenario::NonNegative(0.0);
    }
    let roll = max_orientation_error(&run(&s, None).unwrap());
    assert!(roll > 0.1, "{roll}");
}

#[test]
fn soft_fingers_carry_a_planned_torsion_off_the_contact_line() {
    // The contacts 3 cm beside the centre of mass: the weight's moment about the line through
    // them (≈ 0.29 N·m) must be carried by torsion, γ·f_n at most per finger.
    let offset = |plant| {
        let mut s = soft_pinch(plant);
        for r in &mut s.robots {
            r.contact.position[1] = coopgrasp_sim::scenario::Finite(0.03);
        }
        s
    };
    let torsion_about_normal = |sample: &coopgrasp_sim::record::Sample, j: usize, planned: bool| {
        let f = if planned {
            sample.planned[j]
        } else {
            sample.contacts[j].force
        };
        // The contact normal is ±x in the object frame; the object barely turns.
        f[3]
    };
    let r = run(&offset(PlantKind::Model), Some(3.0)).unwrap();
    let mut largest: f64 = 0.0;
    for x in r.samples.iter().filter(|x| x.t >= 1.0) {
        for j in 0..2 {
            let (p, a) = (
                torsion_about_normal(x, j, true),
                torsion_about_normal(x, j, false),
            );
            largest = largest.max(p.abs());
            assert!(
                (p - a).abs() < 1e-6,
                "t = {}: planned {p} vs actual {a}",
                x.t
            );
        }
    }
    assert!(largest > 0.1, "{largest}");
    assert!(max_orientation_error(&r) < 1e-6);
    // Rapier: the motor caps the spin at γ·f_n of the step before.
    let r = run(&offset(PlantKind::Rapier), Some(3.0)).unwrap();
    assert!(r.summary.dropped_at.is_none());
    for x in &r.samples {
        for c in &x.contacts {
            let spin = c.force.fixed_rows::<3>(3).norm();
            assert!(
                spin <= 1.05 * 0.01 * c.normal_force + 1e-9,
                "t = {}: {spin} vs {}",
                x.t,
                c.normal_force
            );
        }
    }
    assert!(
        max_orientation_error(&r) < 0.015,
        "{}",
        max_orientation_error(&r)
    );
}

#[test]
fn urdf_joint_damping_is_simulated_and_compensated() {
    // The UR5 with <dynamics damping="2.0"> on every joint (the vendored file has 0).
    let dir = std::env::temp_dir().join(format!("coopgrasp-damped-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let urdf = std::fs::read_to_string(repo_path("tests/data/ur5_robot.urdf")).unwrap();
    assert_eq!(urdf.matches("damping=\"0.0\"").count(), 6);
    std::fs::write(
        dir.join("ur5_robot.urdf"),
        urdf.replace("damping=\"0.0\"", "damping=\"2.0\""),
    )
    .unwrap();
    let mut s = pinch(PlantKind::Model);
    for r in &mut s.robots {
        if let coopgrasp_sim::scenario::RobotModel::Urdf { path, .. } = &mut r.model {
            *path = dir.join("ur5_robot.urdf");
        }
    }
    let d = coopgrasp_sim::build::describe(&s).unwrap();
    assert!(d
        .arms
        .iter()
        .all(|a| a.model.joints().iter().all(|j| j.damping == 2.0)));
    // Tracking as without damping (4.3e-9 m RMS); uncompensated it was 3.0e-4 m.
    let r = run(&s, None).unwrap();
    assert!(
        r.summary.rms_position_error < 1e-7,
        "{}",
        r.summary.rms_position_error
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn coupled_soft_fingers_hold_the_roll_and_stay_inside_their_limit_surface() {
    let coupled = |plant, beside: f64| {
        let mut s = soft_pinch(plant);
        for r in &mut s.robots {
            r.contact.model = coopgrasp_core::ContactKind::SoftCoupled;
            r.contact.position[1] = coopgrasp_sim::scenario::Finite(beside);
        }
        s
    };
    for plant in [PlantKind::Model, PlantKind::Rapier] {
        let r = run(&coupled(plant, 0.0), None).unwrap();
        assert_eq!(r.summary.non_optimal_steps, 0, "{plant:?}");
        assert!(
            max_orientation_error(&r) <= 2e-3,
            "{plant:?}: {}",
            max_orientation_error(&r)
        );
        assert!(r.summary.max_slip <= 0.5e-3, "{plant:?}");
    }
    // 3 cm beside the contact line: on the model plant the measured forces use at most the
    // whole limit surface (the plan's inscribed pyramid lies inside it; measured 0.64).
    let r = run(&coupled(PlantKind::Model, 0.03), Some(3.0)).unwrap();
    let most = r
        .samples
        .iter()
        .flat_map(|x| x.contacts.iter().map(|c| c.friction_utilisation))
        .fold(0.0, f64::max);
    assert!(most > 0.5 && most <= 1.0 + 1e-6, "{most}");
    let r = run(&coupled(PlantKind::Rapier, 0.03), Some(3.0)).unwrap();
    assert!(r.summary.dropped_at.is_none() && max_orientation_error(&r) < 0.015);
}
