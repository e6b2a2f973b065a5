//! Both plants honour every key of the scenario's `[plant]` table — each checked against an
//! independent computation of what the key must do (the core's dynamics of the true arms,
//! Newton's law on the true object, a reference integration with the friction law).
mod common;
use coopgrasp_core::{crba, Data};
use coopgrasp_sim::build::{describe_plant, SystemDescription};
use coopgrasp_sim::plant::{build, Scene};
use coopgrasp_sim::scenario::{EffortLimit, Finite, NonNegative, PlantKind, Positive, Scenario};
use coopgrasp_sim::state::State;
use nalgebra::Vector3;

const KINDS: [PlantKind; 2] = [PlantKind::Model, PlantKind::Rapier];

/// The three-support scenario and its nominal arms, at rest in [`common::loaded_pose`], with the
/// nominal gravity torques there.
fn loaded_at_rest() -> (Scenario, SystemDescription, State, Vec<Vec<f64>>) {
    let s = common::scenario("paper_three_supports.toml");
    let (nominal, _, state) = common::set_up(&s);
    let state = common::loaded_pose(&state);
    let torques = common::gravity(&nominal, &state);
    (s, nominal, state, torques)
}

/// Largest |v − v_ref| after one step from rest under `torques`, relative to the largest
/// |v_ref|, with v_ref the core's forward dynamics of the true arms (`reference`) integrated
/// finely (RK4 at 10 µs); and the plant's saturation count.
fn one_step_velocity_error(
    kind: PlantKind,
    s: &Scenario,
    state: &State,
    torques: &[Vec<f64>],
    reference: &[Vec<f64>],
) -> (f64, usize) {
    let truth = describe_plant(s).unwrap();
    let mut plant = build(kind, &truth, s, state, Scene::ArmsOnly).unwrap();
    let step = plant.step(torques, s.simulation.dt.0).unwrap();
    let scale = reference
        .iter()
        .flatten()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    let err = common::max_joint_difference(&step.state.v, reference);
    (err / scale, step.saturated)
}

/// `link_mass_scale`: the nominal gravity torques no longer hold the heavier arms; each plant's
/// joint velocities after one step from rest are the core's forward dynamics of the scaled arms.
/// Measured (relative to the largest velocity): model 1.3e-12, Rapier 2.1e-6 (its step is
/// semi-implicit).
#[test]
fn link_mass_scale_makes_the_arms_heavier() {
    let (mut s, _, state, torques) = loaded_at_rest();
    s.plant.link_mass_scale = Positive(1.2);
    let truth = describe_plant(&s).unwrap();
    let dt = s.simulation.dt.0;
    let (_, expected) =
        common::reference_motion(&truth, &state, dt, dt / 100.0, Some(&torques), |_| 0.0);
    assert!(expected.iter().flatten().any(|v| v.abs() > 1e-4));
    for (kind, bound) in [(PlantKind::Model, 1e-11), (PlantKind::Rapier, 5e-6)] {
        let (err, _) = one_step_velocity_error(kind, &s, &state, &torques, &expected);
        eprintln!("{kind}: link mass ×1.2, one-step velocity error {err:.2e}");
        assert!(err < bound, "{kind}: {err}");
    }
}

/// `effort_limit`: the plant clips the applied torques (counted) and the arms accelerate by the
/// clipped torques (the core's forward dynamics under clip(τ)). Measured: model 7.6e-13,
/// Rapier 2.2e-6.
#[test]
fn effort_limit_clips_the_applied_torques() {
    let (mut s, nominal, state, torques) = loaded_at_rest();
    let limit = 0.5 * torques.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    let clipped: Vec<Vec<f64>> = torques
        .iter()
        .map(|t| t.iter().map(|x| x.clamp(-limit, limit)).collect())
        .collect();
    let count = torques.iter().flatten().filter(|x| x.abs() > limit).count();
    assert!(count > 0);
    s.plant.effort_limit = Some(EffortLimit::All(Positive(limit)));
    let dt = s.simulation.dt.0;
    let (_, expected) =
        common::reference_motion(&nominal, &state, dt, dt / 100.0, Some(&clipped), |_| 0.0);
    for (kind, bound) in [(PlantKind::Model, 1e-11), (PlantKind::Rapier, 5e-6)] {
        let (err, saturated) = one_step_velocity_error(kind, &s, &state, &torques, &expected);
        eprintln!("{kind}: effort limit, one-step velocity error {err:.2e}");
        assert_eq!(saturated, count, "{kind}");
        assert!(err < bound, "{kind}: {err}");
    }
    // One limit per robot, of the right count.
    s.plant.effort_limit = Some(EffortLimit::PerRobot(vec![Positive(limit); 3]));
    let (err, saturated) =
        one_step_velocity_error(PlantKind::Model, &s, &state, &torques, &expected);
    assert!(err < 1e-11 && saturated == count);
}

/// `torque_noise`: white noise of the given σ on every applied torque, reproducible by seed.
/// Estimated from the one-step accelerations of the arms at rest under gravity torques, σ̂ is
/// within 5 % of σ over 9 000 samples (its standard error is 0.75 %; measured 0.302 for 0.3).
#[test]
fn torque_noise_has_its_sigma_and_follows_the_seed() {
    let (mut s, _, state, torques) = loaded_at_rest();
    let sigma = 0.3;
    s.plant.torque_noise = NonNegative(sigma);
    let dt = s.simulation.dt.0;
    let run = |s: &Scenario| -> Vec<f64> {
        let truth = describe_plant(s).unwrap();
        let mut plant = build(PlantKind::Model, &truth, s, &state, Scene::ArmsOnly).unwrap();
        let mut noise = Vec::new();
        for _ in 0..500 {
            plant.reset(&state).unwrap();
            let v = plant.step(&torques, dt).unwrap().state.v.clone();
            // M q̈ is the applied torque's deviation from gravity: the noise itself.
            for (j, a) in truth.arms.iter().enumerate() {
                let n = a.model.nq();
                let mut data = Data::new(&a.model);
                crba(&a.model, &mut data, &state.q[j]).unwrap();
                for r in 0..n {
                    noise.push(
                        (0..n)
                            .map(|c| data.mass_matrix[(r, c)] * v[j][c] / dt)
                            .sum(),
                    );
                }
            }
        }
        noise
    };
    let a = run(&s);
    let estimate = (a.iter().map(|x| x * x).sum::<f64>() / a.len() as f64).sqrt();
    eprintln!(
        "torque noise σ = {sigma}: estimated {estimate:.4} from {} samples",
        a.len()
    );
    assert!((estimate / sigma - 1.0).abs() < 0.05, "{estimate}");
    assert_eq!(a, run(&s), "same seed, same noise");
    s.sensing.seed = 7;
    assert_ne!(a, run(&s), "another seed, other noise");
}

/// `joint_viscous` and `joint_coulomb`: a 1 s free swing of the true arms against the core's
/// forward dynamics with τ = −b·q̇ − c·tanh(q̇/0.01) (RK4 at 0.1 ms). The model plant integrates
/// that law; Rapier integrates the viscous part implicitly and solves the exact Coulomb law, so
/// it differs by its first-order integration error and by stiction near q̇ = 0. Measured:
/// viscous model 1.3e-11 rad / Rapier 1.0e-3 rad; Coulomb model 1.8e-6 rad (the smoothed law
/// is stiff for RK4 at 1 ms) / Rapier 1.1e-2 rad (6 % of the
/// 0.19 rad the friction changes the swing by).
#[test]
fn joint_friction_slows_the_free_swing_as_the_law_says() {
    let base = common::scenario("paper_three_supports.toml");
    let (nominal, _, state) = common::set_up(&base);
    let free = common::free_swing_reference(&nominal, &state, 1.0, 1e-4);
    for (b, c, bounds) in [(0.5, 0.0, [1e-10, 1.5e-3]), (0.0, 2.0, [5e-6, 1.5e-2])] {
        let mut s = base.clone();
        s.plant.joint_viscous = NonNegative(b);
        s.plant.joint_coulomb = NonNegative(c);
        let reference = common::free_swing_reference_with(&nominal, &state, 1.0, 1e-4, |v| {
            -b * v - c * (v / 0.01).tanh()
        });
        let slowed = common::max_joint_difference(&reference, &free);
        assert!(slowed > 1e-2, "friction must change the swing: {slowed}");
        for (kind, bound) in KINDS.into_iter().zip(bounds) {
            let truth = describe_plant(&s).unwrap();
            let err = common::free_swing_error(kind, &truth, &s, &state, &reference);
            eprintln!("{kind}: b = {b}, c = {c}: |q − q_ref| = {err:.2e} rad (friction changed the swing by {slowed:.2e})");
            assert!(err < bound, "{kind}: {err}");
        }
    }
}

/// The true object's mass, inertia and centre of mass: on both plants, the measured contact
/// forces move the *true* object as Newton says, Σf + m·g = m·a_c, with a_c from the velocity of
/// the true centre of mass (frame velocity + ω × R·c). A plant that kept the nominal mass or
/// the nominal centre of mass fails it by ΔM·g ≈ 6 N or by m·ω̇×(R·c).
#[test]
fn the_true_object_moves_by_the_measured_forces() {
    let mut s = common::scenario("paper_three_supports.toml");
    s.plant.object_mass_scale = Positive(1.3);
    s.plant.object_inertia_scale = Positive(1.2);
    s.plant.object_com_offset = [Finite(0.01), Finite(-0.005), Finite(0.0)];
    let dt = s.simulation.dt.0;
    for (kind, bound) in [(PlantKind::Model, 1e-6), (PlantKind::Rapier, 1e-9)] {
        let (_, mut controller, state) = common::set_up(&s);
        let truth = describe_plant(&s).unwrap();
        let mut plant = build(kind, &truth, &s, &state, Scene::WithObject).unwrap();
        let m = truth.object.mass;
        let com = truth.object_com;
        let com_velocity = |st: &State| st.velocity + st.omega.cross(&(st.rotation * com));
        let (mut worst, mut scale) = (0.0f64, 0.0f64);
        for _ in 0..1000 {
            let before = plant.state().clone();
            let torques = controller.tick(&before).torques.clone();
            let after = plant.step(&torques, dt).unwrap();
            let sum: Vector3<f64> = after
                .contacts
                .iter()
                .map(|c| c.force.fixed_rows::<3>(0).into_owned())
                .sum();
            let newton =
                m * (com_velocity(&after.state) - com_velocity(&before)) / dt - m * truth.gravity;
            worst = worst.max((sum - newton).norm());
            scale = scale.max(sum.norm());
        }
        eprintln!(
            "{kind}: true object, |Σf + mg − m a_c| ≤ {:.2e} of {scale:.2} N",
            worst / scale
        );
        assert!(scale > 20.0, "the true object is 30 % heavier");
        assert!(worst < bound * scale, "{kind}: {}", worst / scale);
    }
}

/// `mu_scale`: the model plant judges its (bilateral) forces against the true μ, so the
/// utilisation scales by exactly 1/scale; on Rapier the object slips off too-slippery tips.
#[test]
fn mu_scale_is_the_true_friction() {
    let s = common::scenario("paper_three_supports.toml");
    let nominal = coopgrasp_sim::run::run(&s, Some(1.5)).unwrap().summary;
    let mut slippery = s.clone();
    slippery.plant.mu_scale = Positive(0.5);
    let scaled = coopgrasp_sim::run::run(&slippery, Some(1.5))
        .unwrap()
        .summary;
    let ratio = scaled.max_friction_utilisation / nominal.max_friction_utilisation;
    assert!((ratio - 2.0).abs() < 1e-9, "{ratio}");
    let mut on_ice = common::on_rapier("paper_three_supports.toml");
    on_ice.plant.mu_scale = Positive(0.04);
    let r = coopgrasp_sim::run::run(&on_ice, Some(4.0)).unwrap().summary;
    assert!(r.would_slip && r.max_slip > 1e-3, "{r:?}");
    let mut nominal_rapier = common::on_rapier("paper_three_supports.toml");
    nominal_rapier.plant.mu_scale = Positive(1.0);
    let r = coopgrasp_sim::run::run(&nominal_rapier, Some(4.0))
        .unwrap()
        .summary;
    assert!(!r.would_slip, "{r:?}");
}
