//! The shipped real-robot scenarios (`scenarios/dual_ur5_box.toml`: two UR5s, soft fingers;
//! `scenarios/dual_panda_tray.toml`: two 7-joint Pandas, rigid grasps): each passes `check`
//! off singularities, moves the object ≥ 20 cm and ≥ 30° from where it starts, and is carried
//! on both plants with the figures of docs/scenarios.md (asserted with a 1.5× margin; the
//! acceptance bounds are 2 mm / 0.01 rad after 1 s and 1 mm of slip); a redundant arm stays
//! inside its joint limits; the URDF's link geometry is drawn in the log's scene.
mod common;
use common::repo_path;
use coopgrasp_sim::build::describe;
use coopgrasp_sim::geometry::Primitive;
use coopgrasp_sim::run::{check, run, RunResult};
use coopgrasp_sim::scenario::{PlantKind, Scenario};
use nalgebra::Rotation3;

fn load(name: &str, plant: PlantKind) -> Scenario {
    let mut s = Scenario::load(repo_path(&format!("scenarios/{name}.toml"))).unwrap();
    s.simulation.plant = plant;
    s
}

/// The largest distance (m) and rotation angle (rad) of the carried object from its first pose.
fn excursion(r: &RunResult) -> (f64, f64) {
    let first = &r.samples[0];
    let r0 = Rotation3::from_matrix_unchecked(first.rotation);
    r.samples.iter().fold((0.0_f64, 0.0_f64), |(d, a), s| {
        let turn = Rotation3::from_matrix_unchecked(s.rotation) * r0.inverse();
        (
            d.max((s.position - first.position).norm()),
            a.max(turn.angle()),
        )
    })
}

/// The smallest distance of any joint of any arm to its limits over the run (rad).
fn joint_limit_margin(s: &Scenario, r: &RunResult) -> f64 {
    let d = describe(s).unwrap();
    let mut margin = f64::INFINITY;
    for sample in &r.samples {
        for (arm, q) in d.arms.iter().zip(&sample.q) {
            for (joint, x) in arm.model.joints().iter().zip(q) {
                margin = margin.min((x - joint.limits.lower).min(joint.limits.upper - x));
            }
        }
    }
    margin
}

struct Published {
    min_singular_value: f64,
    /// (position m, orientation rad) RMS after 1 s, model plant then Rapier.
    rms: [(f64, f64); 2],
    /// Max slip on Rapier (m); `None` for rigid grasps (fixed joints: nothing can slide).
    slip: Option<f64>,
}

fn carried(name: &str, published: Published) {
    let report = check(&load(name, PlantKind::Model)).unwrap();
    assert!(report.ok(), "{name}: {report:?}");
    let (sigma, _, _) = report.min_singular_value.clone().unwrap();
    assert!(
        sigma >= published.min_singular_value / 1.01,
        "{name}: smallest Jacobian singular value {sigma}"
    );
    for (k, plant) in [PlantKind::Model, PlantKind::Rapier]
        .into_iter()
        .enumerate()
    {
        let s = load(name, plant);
        let r = run(&s, None).unwrap();
        let m = &r.summary;
        assert!(
            m.dropped_at.is_none() && m.contact_losses == 0,
            "{name} {plant:?}"
        );
        assert_eq!(m.non_optimal_steps, 0, "{name} {plant:?}");
        assert_eq!(m.saturated_torques, 0, "{name} {plant:?}");
        let (rms_p, rms_r) = published.rms[k];
        assert!(
            m.rms_position_error <= 1.5 * rms_p && m.rms_orientation_error <= 1.5 * rms_r,
            "{name} {plant:?}: RMS {} m / {} rad",
            m.rms_position_error,
            m.rms_orientation_error
        );
        let (distance, angle) = excursion(&r);
        assert!(
            distance >= 0.2 && angle >= 30f64.to_radians(),
            "{name} {plant:?}: moved {distance} m, {angle} rad"
        );
        let margin = joint_limit_margin(&s, &r);
        assert!(
            margin >= 0.3,
            "{name} {plant:?}: joint limit margin {margin}"
        );
        if plant == PlantKind::Rapier {
            if let Some(slip) = published.slip {
                assert!(m.max_slip <= 1.5 * slip, "{name}: slip {}", m.max_slip);
            }
        }
    }
}

#[test]
fn two_ur5s_carry_a_box_between_soft_fingers() {
    carried(
        "dual_ur5_box",
        Published {
            min_singular_value: 0.1286,
            rms: [(3.3e-8, 2.5e-7), (1.19e-4, 5.1e-4)],
            slip: Some(4.1e-4),
        },
    );
}

#[test]
fn two_pandas_carry_a_tray_with_rigid_grasps() {
    carried(
        "dual_panda_tray",
        Published {
            min_singular_value: 0.0339,
            rms: [(1.0e-7, 3.8e-7), (1.36e-5, 7.4e-5)],
            slip: None,
        },
    );
}

#[test]
fn a_redundant_arm_is_held_in_its_null_space() {
    // Without the posture term the Pandas' self-motion ran their joints past the limits (joint
    // 6 at 4.7 rad, limit 3.75) and the controller failed at 3.6 s on a NaN.
    let s = load("dual_panda_tray", PlantKind::Model);
    let r = run(&s, None).unwrap();
    let margin = joint_limit_margin(&s, &r);
    assert!(margin >= 0.45, "{margin}");
}

#[test]
fn urdf_link_geometry_is_drawn_and_a_missing_mesh_is_named() {
    let d = describe(&load("dual_ur5_box", PlantKind::Model)).unwrap();
    let arm = &d.arms[0];
    assert!(arm.geometry.notes.is_empty(), "{:?}", arm.geometry.notes);
    // Seven collision meshes (base to wrist 3) as boxes, and tool0's 1 cm box.
    let cubes = arm
        .geometry
        .shapes
        .iter()
        .filter(|s| matches!(s.primitive, Primitive::Cube { .. }))
        .count();
    assert_eq!(cubes, 8, "{:?}", arm.geometry.shapes);
    // The same URDF in a folder without its meshes: every mesh is named, none is drawn.
    let dir = tempfile::tempdir().unwrap();
    let urdf = std::fs::read_to_string(repo_path("scenarios/robots/ur5_robot.urdf")).unwrap();
    std::fs::write(dir.path().join("ur5_robot.urdf"), urdf).unwrap();
    let mut s = load("dual_ur5_box", PlantKind::Model);
    for r in &mut s.robots {
        if let coopgrasp_sim::scenario::RobotModel::Urdf { path, .. } = &mut r.model {
            *path = dir.path().join("ur5_robot.urdf");
        }
    }
    let d = describe(&s).unwrap();
    let notes = &d.arms[0].geometry.notes;
    assert_eq!(notes.len(), 7, "{notes:?}");
    assert!(
        notes[0].contains("link 'base_link'")
            && notes[0].contains("base.stl")
            && notes[0].contains("not found"),
        "{notes:?}"
    );
    assert_eq!(d.arms[0].geometry.shapes.len(), 1);
}
