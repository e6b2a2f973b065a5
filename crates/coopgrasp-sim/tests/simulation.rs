//! The cooperative simulation on the model plant: tracking, planned vs actual forces, the
//! literal paper setting rejected, slip flagged, determinism, and every scenario error message.
mod common;
use common::scenario;
use coopgrasp_sim::output::write_outputs;
use coopgrasp_sim::run::{check, run};
use coopgrasp_sim::scenario::{Positive, Scenario};
use std::path::{Path, PathBuf};

#[test]
fn three_supports_track_exactly_and_forces_agree() {
    let s = scenario("paper_three_supports.toml");
    let r = run(&s, Some(3.0)).unwrap();
    let settled: Vec<_> = r.samples.iter().filter(|x| x.t >= 1.0).collect();
    let max_p = settled.iter().map(|x| x.position_error).fold(0.0, f64::max);
    let max_r = settled
        .iter()
        .map(|x| x.orientation_error)
        .fold(0.0, f64::max);
    // docs/paper-reproduction.md: ~2e-8 m / ~1e-8 rad, forces agreeing to ~3e-5 N.
    eprintln!("three supports, model plant: {max_p:.2e} m, {max_r:.2e} rad after 1 s");
    assert!(max_p < 3e-8, "position error {max_p}");
    assert!(max_r < 1.5e-8, "orientation error {max_r}");
    assert_eq!(r.summary.non_optimal_steps, 0);
    // Σf = F at every step (a consistency check of the solver's own equality).
    let imbalance = common::max_planned_force_imbalance(&r.samples);
    assert!(imbalance < 1e-9, "{imbalance}");
    let worst_force = settled
        .iter()
        .flat_map(|x| x.planned.iter().zip(&x.contacts))
        .map(|(p, c)| (p - c.force).fixed_rows::<3>(0).norm())
        .fold(0.0, f64::max);
    eprintln!("planned vs actual force after 1 s: {worst_force:.2e} N");
    for x in &settled {
        for (p, c) in x.planned.iter().zip(&x.contacts) {
            let a = &c.force;
            assert!(
                (p - a).fixed_rows::<3>(0).norm() < 4.5e-5,
                "t = {}: planned {p} vs actual {a}",
                x.t
            );
        }
    }
    assert!(!r.summary.would_slip);
    assert!(r.summary.min_normal_force > 0.0);
}

#[test]
fn two_rigid_grasps_track() {
    let s = scenario("paper_two_robots.toml");
    let r = run(&s, Some(3.0)).unwrap();
    assert_eq!(r.summary.non_optimal_steps, 0);
    // docs/paper-reproduction.md: ~4e-8 m / ~4e-8 rad.
    eprintln!(
        "two rigid grasps, model plant: {:.2e} m, {:.2e} rad, planned vs actual {:.2e} N",
        r.summary.max_position_error,
        r.summary.max_orientation_error,
        r.summary.max_planned_actual_difference
    );
    assert!(r.summary.max_position_error < 6e-8, "{:?}", r.summary);
    // All six rows of a rigid grasp: measured 4.3e-6 N·m (docs/reliability.md), at 1.5×.
    let moment = common::max_planned_actual_moment_difference(&r.samples, 1.0);
    eprintln!("two rigid grasps, model plant: planned vs actual grasp moment {moment:.2e} N·m");
    assert!(moment < 6.5e-6, "{moment}");
    assert!(r.summary.max_orientation_error < 6e-8, "{:?}", r.summary);
    // Two rigid grasps leave an internal wrench the plant settles by its own dynamics: planned
    // and actual agree to 3.4e-5 N of ~5 N.
    assert!(
        r.summary.max_planned_actual_difference < 5e-5,
        "{:?}",
        r.summary
    );
}

#[test]
fn the_literal_paper_setting_is_rejected_with_the_reasons() {
    let report = check(&scenario("paper_literal.toml")).unwrap();
    assert!(!report.ok());
    let (t, why) = report
        .first_unreachable
        .clone()
        .expect("y = -3 + 2t leaves the workspace");
    assert!(t > 0.0 && t < 5.0, "{t}");
    assert!(
        why.contains("cannot reach its grasp") && why.contains("target unreachable"),
        "{why}"
    );
    // At t = 0 the rotation about x needs no moment yet (θ̈ = −1.5 sin 0 = 0): eq. 11's
    // τ_max = 10 N·m is what fails first.
    let (t0, why) = report.first_infeasible.clone().expect("infeasible");
    assert!(
        t0 == 0.0 && why.contains("robot 1 joint 2 upper torque"),
        "{t0}: {why}"
    );
    // Then the moment about the line through the two contacts, which no forces produce.
    let r = run(&scenario("paper_literal.toml"), Some(0.3)).unwrap();
    let degenerate = r.summary.non_optimal_by_status.get("degenerate").copied();
    assert!(
        degenerate.unwrap_or(0) > 250,
        "{:?}",
        r.summary.non_optimal_by_status
    );
    let first = r
        .samples
        .iter()
        .find(|x| x.status.name() == "degenerate")
        .unwrap();
    match &first.status {
        coopgrasp_core::Status::DegenerateGrasp { unproducible: u } => {
            // Only M_x, and beyond the controller's tolerance 1e-4 · m g · 0.2 m = 1.96e-4 N·m.
            let others = u.norm() - u[3].abs();
            assert!(
                first.t < 0.03 && u[3].abs() > 1.96e-4 && others < 1e-12,
                "{}: {u}",
                first.t
            );
        }
        s => panic!("{s}"),
    }
    // The feasible versions pass.
    assert!(check(&scenario("paper_three_supports.toml")).unwrap().ok());
    assert!(check(&scenario("paper_two_robots.toml")).unwrap().ok());
}

#[test]
fn too_little_friction_is_flagged_before_and_during_the_run() {
    let mut s = scenario("paper_three_supports.toml");
    for r in &mut s.robots {
        r.contact.mu = Positive(0.002);
    }
    let report = check(&s).unwrap();
    let (_, why) = report.first_infeasible.expect("mu too small for the tilt");
    assert!(
        why.contains("not applicable") || why.contains("infeasible"),
        "{why}"
    );
    let r = run(&s, Some(1.0)).unwrap();
    assert!(r.summary.non_optimal_steps > 0);
    assert!(r.summary.would_slip, "{:?}", r.summary);
}

#[test]
fn two_runs_write_identical_files() {
    let s = scenario("paper_three_supports.toml");
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let (ra, rb) = (run(&s, Some(0.5)).unwrap(), run(&s, Some(0.5)).unwrap());
    write_outputs(&ra.summary, &ra.samples, &a).unwrap();
    write_outputs(&rb.summary, &rb.samples, &b).unwrap();
    for f in ["object.csv", "forces.csv", "joints.csv"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
}

fn error_of(text: &str) -> String {
    Scenario::from_toml_str(text, &PathBuf::from("test.toml"))
        .unwrap_err()
        .to_string()
}

#[test]
fn scenario_errors_name_file_line_column_and_expectation() {
    let good = coopgrasp_sim::scenario::DEFAULT_SCENARIO;
    assert!(Scenario::from_toml_str(good, Path::new("x.toml")).is_ok());
    // Unknown key.
    let e = error_of(&good.replace("dt = 0.001", "dt = 0.001\ntimestep = 2"));
    assert!(
        e.starts_with("test.toml:") && e.contains("unknown field `timestep`"),
        "{e}"
    );
    let line: usize = e.split(':').nth(1).unwrap().parse().unwrap();
    assert_eq!(
        good.replace("dt = 0.001", "dt = 0.001\ntimestep = 2")
            .lines()
            .nth(line - 1)
            .unwrap()
            .trim(),
        "timestep = 2",
        "{e}"
    );
    // Missing field.
    let e = error_of(&good.replace("mass = 2.0\n", ""));
    assert!(e.contains("missing field `mass`"), "{e}");
    // Out of range: the value's own line and column.
    let e = error_of(&good.replace("mass = 2.0", "mass = -2.0"));
    assert!(e.contains("expected a number > 0, got -2"), "{e}");
    let bad = good.replace("mass = 2.0", "mass = -2.0");
    let parts: Vec<&str> = e.splitn(4, ':').collect();
    let (line, col): (usize, usize) = (parts[1].parse().unwrap(), parts[2].parse().unwrap());
    assert!(
        bad.lines().nth(line - 1).unwrap()[col - 1..].starts_with("-2.0"),
        "{e}"
    );
    // Wrong type.
    let e = error_of(&good.replace("omega_n = 20.0", "omega_n = \"fast\""));
    assert!(
        e.contains("invalid type") && e.contains("expected f64"),
        "{e}"
    );
    // Unknown method, version, enum value.
    let e = error_of(&good.replace("method = \"paper\"", "method = \"magic\""));
    assert!(
        e.contains("unknown force-distribution method \"magic\""),
        "{e}"
    );
    let e = error_of(&good.replace("version = 1", "version = 7"));
    assert!(
        e.contains("unsupported scenario version 7; expected 1"),
        "{e}"
    );
    let e = error_of(&good.replace("model = \"point\"", "model = \"glue\""));
    assert!(
        e.contains("unknown variant `glue`") && e.contains("point"),
        "{e}"
    );
    // Unreadable file.
    let e = Scenario::load("/nonexistent/s.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("/nonexistent/s.toml: cannot read scenario"),
        "{e}"
    );
}

#[test]
fn trajectory_derivatives_match_finite_differences() {
    let text = coopgrasp_sim::scenario::DEFAULT_SCENARIO;
    let with_waypoints = text.replace(
        "[trajectory]\n",
        "[trajectory]\nwaypoints = [{ t = 0.0, position = [0.0, 0.0, 1.2] }, { t = 2.0, position = [0.05, -0.03, 1.25], rpy = [0.2, 0.01, 0.0] }, { t = 4.0, position = [0.0, 0.02, 1.2] }]\n",
    );
    for src in [text.to_string(), with_waypoints] {
        let s = Scenario::from_toml_str(&src, Path::new("t.toml")).unwrap();
        for k in 1..40 {
            let t = k as f64 * 0.1 + 0.013;
            let (a, b, c) = (
                s.trajectory.at(t - 1e-5),
                s.trajectory.at(t),
                s.trajectory.at(t + 1e-5),
            );
            assert!(((c.position - a.position) / 2e-5 - b.velocity).norm() < 1e-6);
            assert!(((c.velocity - a.velocity) / 2e-5 - b.acceleration).norm() < 1e-5);
            assert!(((c.omega - a.omega) / 2e-5 - b.omega_dot).norm() < 1e-5);
            let w = coopgrasp_core::spatial::log_rotation(&(c.rotation * a.rotation.transpose()))
                / 2e-5;
            assert!((w - b.omega).norm() < 1e-6, "ω at t = {t}");
        }
    }
    // A waypoint scenario runs and tracks.
    let src = text.replace("[trajectory]\n", "[trajectory]\nwaypoints = [{ t = 0.0, position = [0.0, 0.0, 1.2] }, { t = 1.5, position = [0.03, 0.0, 1.22] }]\n");
    let s = Scenario::from_toml_str(&src, Path::new("t.toml")).unwrap();
    let r = run(&s, Some(2.0)).unwrap();
    assert_eq!(r.summary.non_optimal_steps, 0);
    assert!(r.summary.max_position_error < 1e-5, "{:?}", r.summary);
}

#[test]
fn gains_weights_logging_and_mdh_robots_from_the_file() {
    let text = coopgrasp_sim::scenario::DEFAULT_SCENARIO;
    let s = Scenario::from_toml_str(
        &text.replace("omega_n = 20.0\nxi = 1.0", "kp = 400.0\nkv = 40.0"),
        Path::new("t.toml"),
    )
    .unwrap();
    assert_eq!(s.controller.gains(), (400.0, 40.0));
    assert_eq!(Scenario::default_paper().controller.gains(), (400.0, 40.0));
    let e = error_of(&text.replace("omega_n = 20.0", "omega_n = 20.0\nkp = 3.0\nkv = 1.0"));
    assert!(
        e.contains("give either omega_n (and xi) or both kp and kv"),
        "{e}"
    );
    let s = Scenario::from_toml_str(
        &text
            .replace(
                "dt = 0.001",
                "dt = 0.001\n\n[logging]\nrate = 50.0\nmcap = false\n\n[simulation2]",
            )
            .replace("[simulation2]\nduration", "[simulation2]\nduration"),
        Path::new("t.toml"),
    );
    assert!(s.is_err(), "a stray table is an unknown field");
    // The paper arm written as an MDH table in the scenario gives the same kinematics.
    let h = std::f64::consts::FRAC_PI_2;
    let rows = format!(
        "[[0,0,0,0,0,0,1.0, 25,0,0,-0.5, 0.01,0.05,0.06], [0,0,0,{h},0,{h},0, 30,0,-0.375,0, 0.1,0.2,0.3], [1,0,0,{h},0,0,0.75, 15,0,0,-0.25, 0.4,0.4,0.2], [0,0,0,0,0,0,0.25, 4,0,0,-0.125, 0.3,0.31,0.01], [0,0,0,{},0,0,0, 4,0,-0.05,0, 0.01,0.04,0.03], [0,0,0,{h},0,0,0, 2,0,0,0.15, 0.2,0.2,0.4]]",
        -h
    );
    let src = text.replacen("model = \"paper_arm\"", &format!("model = {{ mdh = {{ joints = {rows}, tool = [0, 0, 0.2] }} }}\nweights = [1, 2, 1, 1, 1, 1]"), 1);
    let s = Scenario::from_toml_str(&src, Path::new("t.toml")).unwrap();
    let (da, mut a, _) = common::set_up(&s);
    let (db, mut b, sb) = common::set_up(&Scenario::default_paper());
    // Same configuration (the paper arm's closed-form IK; the MDH rows carry no joint limits,
    // so their numerical IK may pick another branch): same tool pose, same torques.
    let ta = coopgrasp_core::forward_kinematics(
        &da.arms[0].model,
        &mut coopgrasp_core::Data::new(&da.arms[0].model),
        &sb.q[0],
    )
    .unwrap();
    let tb = coopgrasp_core::forward_kinematics(
        &db.arms[0].model,
        &mut coopgrasp_core::Data::new(&db.arms[0].model),
        &sb.q[0],
    )
    .unwrap();
    assert!((ta.to_homogeneous() - tb.to_homogeneous()).abs().max() < 1e-12);
    let (ca, cb) = (a.tick(&sb).clone(), b.tick(&sb).clone());
    for (x, y) in ca.torques[0].iter().zip(&cb.torques[0]) {
        assert!(
            (x - y).abs() < 1e-7,
            "{:?} vs {:?}",
            ca.torques[0],
            cb.torques[0]
        );
    }
    let e = error_of(&src.replace("weights = [1, 2, 1, 1, 1, 1]", "weights = [1, -2]"));
    assert!(e.contains("expected a number >= 0, got -2"), "{e}");
    let bad = Scenario::from_toml_str(
        &src.replace("weights = [1, 2, 1, 1, 1, 1]", "weights = [1, 2]"),
        Path::new("t.toml"),
    )
    .unwrap();
    let err = coopgrasp_sim::build::describe(&bad)
        .err()
        .expect("wrong weight count")
        .to_string();
    assert!(
        err.contains("weights: expected 6 entries (one per joint), got 2"),
        "{err}"
    );
}

#[test]
fn check_reports_how_close_the_arms_come_to_a_singularity() {
    let report = check(&scenario("paper_two_robots.toml")).unwrap();
    let (sigma, _, _) = report.min_singular_value.clone().unwrap();
    assert!(sigma > 0.1, "{sigma}");
    // Bases in line with the grasps put the tool axis along the boom: the spherical wrist's
    // singularity.
    let mut s = scenario("paper_two_robots.toml");
    s.robots[0].base_xyz = [
        coopgrasp_sim::scenario::Finite(1.6),
        coopgrasp_sim::scenario::Finite(0.0),
        coopgrasp_sim::scenario::Finite(0.0),
    ];
    let report = check(&s).unwrap();
    let (sigma, t, robot) = report.min_singular_value.unwrap();
    assert!(
        sigma < 1e-6 && robot == "robot1",
        "{sigma} at {t} for {robot}"
    );
}

/// What `scripts/cli_campaign.py` found: finite numbers whose arithmetic overflows are scenario
/// errors naming the key and the limit, not a controller failure reported as an internal error
/// (exit 3): gains a loop at dt cannot realise (ξ = 1e30), and a trajectory whose value, rate
/// or acceleration passes 1e6 (an amplitude of 1e308 m; a waypoint 1 ns after the last).
#[test]
fn gains_and_trajectories_beyond_computation_are_scenario_errors() {
    let good = coopgrasp_sim::scenario::DEFAULT_SCENARIO;
    let e = error_of(&good.replace("xi = 1.0", "xi = 1e30"));
    assert!(
        e.contains("controller gains: k_v·dt = 4e28 exceeds 2: a loop at dt = 0.001 s"),
        "{e}"
    );
    // The limit is where it says: ω_n = 900 (k_v·dt = 1.8, k_p·dt² = 0.81) is accepted, 1100
    // (k_v·dt = 2.2) is not.
    assert!(Scenario::from_toml_str(
        &good.replace("omega_n = 20.0", "omega_n = 900.0"),
        Path::new("t.toml")
    )
    .is_ok());
    let e = error_of(&good.replace("omega_n = 20.0", "omega_n = 1100.0"));
    assert!(e.contains("k_v·dt = 2.2"), "{e}");
    for (z, message) in [
        (
            "z = { a = 1.2, b = 1e308, omega = 2.0 }",
            "trajectory.z: the value reaches 1e308, beyond the 1e6 a trajectory may take",
        ),
        (
            "z = { a = 1.2, b = 0.05, omega = 1e4 }",
            "trajectory.z: the acceleration reaches 5e6",
        ),
    ] {
        let e = error_of(&good.replace("z = { a = 1.2, b = 0.05, omega = 2.0 }", z));
        assert!(e.contains(message), "{e}");
    }
    let waypoints = r#"
[[trajectory.waypoints]]
t = 0.0
position = [0.0, 0.0, 1.2]
[[trajectory.waypoints]]
t = 1e-9
position = [0.0, 0.0, 1.3]
"#;
    let text = good.replace("[controller]", &format!("{waypoints}\n[controller]"));
    let e = error_of(&text);
    assert!(
        e.contains("waypoint 2: trajectory.z: the rate reaches"),
        "{e}"
    );
}

/// A scenario file that is not UTF-8 is an error naming the line and column of its first bad
/// byte.
#[test]
fn a_file_that_is_not_utf8_names_its_first_bad_byte() {
    let dir = std::env::temp_dir().join(format!("coopgrasp-utf8-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.toml");
    std::fs::write(&path, b"version = 1\nname = \"\xff\"\n").unwrap();
    let e = Scenario::load(&path).unwrap_err().to_string();
    assert!(
        e.ends_with("bad.toml:2:9: byte 20 is not UTF-8 text (a TOML file is UTF-8)"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
