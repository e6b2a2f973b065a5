//! The controller when the world differs from its model: the steady-state error a mass error
//! leaves (predicted from the gains and the closed-chain dynamics, docs/control.md §2) and
//! removed by integral action; reproducible noise; `check`'s margins against runs.
mod common;
use coopgrasp_core::{crba, jacobian, Data};
use coopgrasp_sim::run::{check, run, run_with, RunOptions};
use coopgrasp_sim::scenario::{Finite, NonNegative, PlantKind, Positive, Scenario};
use nalgebra::{DMatrix, Matrix3};

/// The three-support scenario holding the object still at its start pose.
fn hold(s: &mut Scenario) {
    let t = &mut s.trajectory;
    let angles = [&mut t.yaw, &mut t.pitch, &mut t.roll]
        .into_iter()
        .flatten();
    for c in [&mut t.x, &mut t.y, &mut t.z].into_iter().chain(angles) {
        c.b = Finite(0.0);
        c.c = Finite(0.0);
    }
}

/// docs/control.md §2: under a static hold with a true mass m = m̂ + Δm, each arm's computed
/// torque leaves its tool accelerating by Λⱼ⁻¹Δfⱼ (Δfⱼ planned − actual force, Λⱼ⁻¹ = JⱼMⱼ⁻¹Jⱼᵀ
/// the arm's inverse task-space inertia); at rest k_p·e = −Cⱼ·Δfⱼ with Cⱼ its linear block,
/// and Σⱼ Δfⱼ = m̂·k_p·e + Δm·g, so the object settles at
/// e = −(m̂·I + Σⱼ Cⱼ⁻¹)⁻¹·Δm·g / k_p (e = desired − actual). Measured on the model plant:
/// 0.446 mm of sag for +50 % against 0.437 mm predicted (2.0 %: the prediction leaves out the
/// object's small tilt). With integral action (object and arm loops) at +10 % — +50 % needs
/// more than the arms' τ_max allows (`check`: 1.15× at most) — the error goes to 4.4e-9 m.
#[test]
fn mass_error_leaves_the_predicted_offset_and_integral_action_removes_it() {
    let mut s = common::scenario("paper_three_supports.toml");
    hold(&mut s);
    s.plant.object_mass_scale = Positive(1.5);
    let (description, _, state) = common::set_up(&s);
    let (kp, _) = s.controller.gains();
    let m_hat = description.object.mass;
    let dm = 0.5 * m_hat;
    // Σ Cⱼ⁻¹ at the hold configuration.
    let mut stiffness = Matrix3::zeros();
    for (j, arm) in description.arms.iter().enumerate() {
        let n = arm.model.nq();
        let mut data = Data::new(&arm.model);
        crba(&arm.model, &mut data, &state.q[j]).unwrap();
        jacobian(&arm.model, &mut data, &state.q[j]).unwrap();
        let m = DMatrix::from_fn(n, n, |r, c| data.mass_matrix[(r, c)]);
        let jl = DMatrix::from_fn(3, n, |r, c| data.jacobian[(r, c)]);
        let c = &jl * m.try_inverse().unwrap() * jl.transpose();
        let c = Matrix3::from_fn(|r, k| c[(r, k)]);
        stiffness += c.try_inverse().unwrap();
    }
    let g = description.gravity;
    let predicted = -(Matrix3::identity() * m_hat + stiffness)
        .try_inverse()
        .unwrap()
        * g
        * dm
        / kp;
    let r = run(&s, Some(5.0)).unwrap();
    let last = r.samples.last().unwrap();
    // e = desired − actual, as the controller's PD sees it.
    let measured = last.position_desired - last.position;
    eprintln!("mass +50 %: predicted offset {predicted:?}, measured {measured:?}");
    assert!(predicted.norm() > 1e-4, "the effect must be visible");
    assert!(
        (measured - predicted).norm() < 0.03 * predicted.norm(),
        "{measured:?} vs {predicted:?}"
    );
    // Integral action removes it.
    s.plant.object_mass_scale = Positive(1.1);
    s.controller.ki = Some(Positive(kp * kp.sqrt() / 3.0));
    let r = run(&s, Some(5.0)).unwrap();
    let last = r.samples.last().unwrap();
    let e = (last.position - last.position_desired).norm();
    eprintln!("with integral action: {e:.2e} m");
    assert!(e < 1e-8, "{e}");
}

/// Same seed, same run, byte for byte (MCAP); another seed, another run.
#[test]
fn noise_follows_the_seed() {
    let mut s = common::scenario("paper_three_supports.toml");
    s.sensing.position_noise = NonNegative(1e-4);
    s.sensing.velocity_noise = NonNegative(1e-3);
    s.sensing.object_rate = Some(Positive(250.0));
    s.sensing.object_position_noise = NonNegative(1e-4);
    s.plant.torque_noise = NonNegative(0.05);
    let dir = tempfile::tempdir().unwrap();
    let log = |s: &Scenario, name: &str| -> Vec<u8> {
        let path = dir.path().join(name);
        run_with(
            s,
            &RunOptions {
                duration: Some(0.5),
                mcap: Some(path.clone()),
                reproducible: true,
                ..Default::default()
            },
        )
        .unwrap();
        std::fs::read(path).unwrap()
    };
    let (a, b) = (log(&s, "a.mcap"), log(&s, "b.mcap"));
    assert!(a == b, "same seed, different logs");
    s.sensing.seed = 1;
    assert!(log(&s, "c.mcap") != a, "another seed, the same log");
}

/// `check`'s μ margin against the Rapier plant: at 1.2× the μ it reports the object is carried,
/// at 0.5× it slips.
#[test]
fn check_mu_margin_agrees_with_rapier() {
    let s = common::on_rapier("paper_three_supports.toml");
    let report = check(&s).unwrap();
    let (scale, t) = report.required_mu_scale.unwrap();
    eprintln!(
        "check: needs {scale:.4}× μ (at t = {t:.2} s); mass scale {:?}",
        report.max_mass_scale
    );
    assert!(scale > 0.05 && scale < 1.0, "{scale}");
    let (mass, _) = report.max_mass_scale.unwrap();
    assert!(mass > 1.0, "the nominal plan is feasible: {mass}");
    for (factor, slips) in [(1.2, false), (0.5, true)] {
        let mut s = s.clone();
        s.plant.mu_scale = Positive(scale * factor);
        let r = run(&s, Some(6.0)).unwrap().summary;
        eprintln!(
            "μ × {:.4}: slip {:.2e} m, dropped {:?}",
            scale * factor,
            r.max_slip,
            r.dropped_at
        );
        assert_eq!(r.would_slip, slips, "{factor}× the reported μ: {r:?}");
    }
    assert_eq!(s.simulation.plant, PlantKind::Rapier);
}

/// The new tables reject unknown keys, naming them.
#[test]
fn plant_and_sensing_tables_name_unknown_keys() {
    let text = coopgrasp_sim::scenario::DEFAULT_SCENARIO;
    for (table, key) in [("plant", "object_mass_scal"), ("sensing", "dely")] {
        let e = Scenario::from_toml_str(
            &format!("{text}\n[{table}]\n{key} = 1.0\n"),
            std::path::Path::new("t.toml"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains(key), "{e}");
    }
    let ok = Scenario::from_toml_str(
        &format!("{text}\n[plant]\nobject_mass_scale = 1.3\neffort_limit = [100, 200, 300]\n[sensing]\ndelay = 0.002\nseed = 4\n"),
        std::path::Path::new("t.toml"),
    )
    .unwrap();
    assert_eq!(ok.plant.object_mass_scale, Positive(1.3));
    let e = Scenario::from_toml_str(
        &format!("{text}\n[plant]\neffort_limit = [100, 200]\n"),
        std::path::Path::new("t.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("expected one number or 3"), "{e}");
}

/// The acceptance cases of docs/robustness.md on Rapier (10 s, errors after 1 s) with
/// `robust = true`: RMS ≤ 1 mm and ≤ 0.01 rad, no drop, and at most 1 mm of slip after the
/// first second, in U1–U3 for both scenarios. Over the whole run (the first second's transient
/// included) the three supports slide 0.36 / 0.63 / 1.05 mm in U1 / U2 / U3: ≤ 1 mm is asserted
/// for U1 and U2, and U3's 1.05 mm (not met from t = 0) is bounded at 1.1 mm. The paper's
/// controller in U1 is worse by an order of magnitude (the comparison can fail).
#[test]
fn robust_controller_holds_up_on_rapier() {
    for name in ["paper_two_robots.toml", "paper_three_supports.toml"] {
        for case in 1..=3 {
            let mut s = common::on_rapier(name);
            s.apply_uncertainty(case);
            let paper = run(&s, None).unwrap().summary;
            s.controller.robust = true;
            let r = run(&s, None).unwrap().summary;
            eprintln!(
                "{name} U{case}: robust {:.2e} m / {:.2e} rad / slip {:.2e} m ({:.2e} m after 1 s); paper {:.2e} m",
                r.rms_position_error,
                r.rms_orientation_error,
                r.max_slip,
                r.max_slip_settled,
                paper.rms_position_error
            );
            assert!(r.rms_position_error <= 1e-3, "{name} U{case}: {r:?}");
            assert!(r.rms_orientation_error <= 0.01, "{name} U{case}: {r:?}");
            assert_eq!(r.dropped_at, None, "{name} U{case}");
            assert!(r.max_slip_settled <= 1e-3, "{name} U{case}: {r:?}");
            let total = if case == 3 { 1.1e-3 } else { 1e-3 };
            assert!(r.max_slip <= total, "{name} U{case}: {r:?}");
            if case == 1 {
                assert!(
                    r.rms_position_error * 10.0 < paper.rms_position_error,
                    "{name}"
                );
            }
        }
    }
}

/// The joint observer (`joint_filter`) estimates the gap between the realised and the
/// commanded joint accelerations, so it leaves no lag: with exact sensing on the model plant
/// the robust controller (observer on) tracks to 1e-8 m, as without it. And it takes the joint
/// noise out of the arms' loops: in U2 on Rapier the three supports slide less with it than
/// without (0.63 against 1.30 mm over 10 s).
#[test]
fn joint_observer_leaves_no_lag_and_cuts_the_slip() {
    let mut s = common::scenario("paper_three_supports.toml");
    s.controller.robust = true;
    let r = run(&s, Some(3.0)).unwrap().summary;
    eprintln!("exact sensing, observer on: {:.2e} m", r.rms_position_error);
    assert!(r.rms_position_error < 1e-8, "{r:?}");
    let mut s = common::on_rapier("paper_three_supports.toml");
    s.apply_uncertainty(2);
    s.controller.robust = true;
    let with = run(&s, None).unwrap().summary;
    s.controller.joint_filter = Some(NonNegative(0.0));
    let without = run(&s, None).unwrap().summary;
    eprintln!(
        "U2 slip: observer {:.2e} m, without {:.2e} m",
        with.max_slip, without.max_slip
    );
    assert!(
        with.max_slip < 0.7 * without.max_slip,
        "{with:?} {without:?}"
    );
}

/// Online centre-of-mass estimation (`estimate_com`) from the measured contact wrenches finds a
/// 1 cm offset: on the model plant for point contacts and rigid grasps, and on Rapier for rigid
/// grasps (whose measured moments this checks: before the ½ of rapier's angular Jacobian was
/// accounted for it read 2.7 cm). With the paper's controller, the nominal mass and the offset
/// as the only error; measured 1.0000 cm (model, both), 0.9984 cm (Rapier, rigid). With it the
/// paper's controller holds the orientation (the offset's moment is planned).
#[test]
fn centre_of_mass_estimate_finds_the_offset() {
    for (name, plant, tolerance) in [
        ("paper_three_supports.toml", PlantKind::Model, 1e-5),
        ("paper_two_robots.toml", PlantKind::Model, 1e-5),
        ("paper_two_robots.toml", PlantKind::Rapier, 1e-4),
    ] {
        let mut s = common::scenario(name);
        s.simulation.plant = plant;
        s.plant.object_com_offset = [Finite(0.01), Finite(0.0), Finite(0.0)];
        let without = run(&s, None).unwrap().summary;
        s.controller.estimate_com = Some(true);
        let r = run(&s, None).unwrap().summary;
        let c = r.estimated_com.expect("estimated");
        eprintln!(
            "{name} on {plant:?}: estimated {c:?}; orientation RMS {:.2e} rad (without {:.2e})",
            r.rms_orientation_error, without.rms_orientation_error
        );
        assert!((c[0] - 0.01).abs() < tolerance, "{c:?}");
        assert!(c[1].abs() < tolerance, "{c:?}");
        assert!(
            r.rms_orientation_error < without.rms_orientation_error,
            "{r:?}"
        );
    }
}

/// A trajectory that accelerates the object down faster than gravity makes the supports pull on
/// the model plant (its grasp is bilateral): the run finishes, with its MCAP log, and reports
/// the pulling contacts and the held ticks instead of aborting on a non-finite utilisation.
#[test]
fn pulling_contacts_are_events_not_aborted_runs() {
    let mut s = common::scenario("paper_three_supports.toml");
    s.trajectory.z.omega = Finite(20.0); // 0.05 m × (20 rad/s)² = 20 m/s² > g
    let dir = tempfile::tempdir().unwrap();
    let r = run_with(
        &s,
        &RunOptions {
            duration: Some(1.0),
            mcap: Some(dir.path().join("run.mcap")),
            ..Default::default()
        },
    )
    .unwrap();
    let m = &r.summary;
    eprintln!(
        "pulling steps {}, held {}, min normal force {:.2} N",
        m.pulling_steps, m.held_ticks, m.min_normal_force
    );
    assert!(m.pulling_steps > 0 && m.held_ticks > 0, "{m:?}");
    assert!(m.min_normal_force < 0.0 && m.would_slip);
    assert_eq!(m.steps, 1000, "the run goes on to its end");
}

/// A run's work is bounded: a time step below 1 µs or more than 1e8 steps is a scenario error
/// naming the limit (it used to abort allocating terabytes), and so is a duration override
/// that asks for too many steps.
#[test]
fn run_size_is_bounded() {
    let text = coopgrasp_sim::scenario::DEFAULT_SCENARIO;
    let e = Scenario::from_toml_str(
        &text.replace("dt = 0.001", "dt = 1e-12"),
        std::path::Path::new("t.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("dt = 1e-12 s is below the smallest supported step, 1e-6 s"),
        "{e}"
    );
    let s = common::scenario("paper_three_supports.toml");
    let e = run(&s, Some(1e9)).err().expect("too long").to_string();
    assert!(e.contains("more than the 1e8 a run may take"), "{e}");
    // Shorter than one step: an empty run used to end with exit 0 and no samples.
    let e = run(&s, Some(1e-4)).err().expect("empty").to_string();
    assert!(
        e.contains("duration 0.0001 s is shorter than one step, dt = 0.001 s"),
        "{e}"
    );
    assert_eq!(
        run_with(
            &s,
            &RunOptions {
                duration: Some(1e9),
                ..Default::default()
            }
        )
        .err()
        .map(|e| e.kind()),
        Some(coopgrasp_sim::run::FailureKind::BadInput)
    );
}

/// `check`'s mass margin against runs: an object (mass and inertia, known to the controller
/// too) 5 % below the reported factor is planned feasibly on every tick of the run, 5 % above it
/// the plan is infeasible on some (measured: 1.150×; 0 and 7 913 of 10 000 non-optimal ticks on
/// the model plant).
#[test]
fn check_mass_margin_agrees_with_runs() {
    let s = common::scenario("paper_three_supports.toml");
    let (scale, t) = check(&s).unwrap().max_mass_scale.unwrap();
    eprintln!("check: tolerates {scale:.4}× the mass (at t = {t:.2} s)");
    assert!(scale > 1.0 && scale < 2.0, "{scale}");
    for (factor, infeasible) in [(0.95, false), (1.05, true)] {
        let mut s = s.clone();
        let k = scale * factor;
        s.object.mass = Positive(s.object.mass.0 * k);
        for i in &mut s.object.inertia {
            *i = Positive(i.0 * k);
        }
        let r = run(&s, None).unwrap().summary;
        eprintln!("mass × {k:.4}: {} non-optimal ticks", r.non_optimal_steps);
        assert_eq!(
            r.non_optimal_steps > 0,
            infeasible,
            "{factor}× the margin: {r:?}"
        );
    }
}

/// A run that drops the object within the first second reports the errors up to the drop (the
/// settled window after 1 s would be empty and read as zero error).
#[test]
fn an_early_drop_reports_the_errors_up_to_it() {
    let mut s = common::on_rapier("paper_three_supports.toml");
    s.plant.mu_scale = Positive(0.001);
    // A drop is declared once the object is 1 mm off (it slides off the supports slowly: the
    // default 5 cm takes 2 s).
    s.rapier.drop_distance = Positive(0.001);
    let r = run(&s, Some(3.0)).unwrap().summary;
    eprintln!(
        "dropped at {:?}: RMS {:.2e} m, max {:.2e} m",
        r.dropped_at, r.rms_position_error, r.max_position_error
    );
    let t = r.dropped_at.expect("μ × 0.001 cannot carry the object");
    assert!(t < 1.0, "{t}");
    assert!(
        r.rms_position_error > 1e-4 && r.max_position_error > r.rms_position_error,
        "{r:?}"
    );
}

/// A state whose dynamics overflow (finite joint velocities of 1e300) gives a command that
/// carries the core's error — the run loop stops on it — instead of a panic; the next tick from
/// a sane state is normal again.
#[test]
fn an_overflowing_state_is_an_error_in_the_command() {
    let s = common::scenario("paper_three_supports.toml");
    let (_, mut controller, state) = common::set_up(&s);
    let mut bad = state.clone();
    for v in &mut bad.v {
        v.fill(1e300);
    }
    let e = controller.tick(&bad).error.clone().expect("an error");
    assert!(e.to_string().contains("not finite"), "{e}");
    let cmd = controller.tick(&state);
    assert!(
        cmd.error.is_none() && cmd.distribution.status.is_optimal(),
        "{:?} {}",
        cmd.error,
        cmd.distribution.status
    );
}
