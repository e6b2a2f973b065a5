//! Controller and plant benchmarks: `control/tick/<scenario>` (one full controller tick:
//! object wrench, force distribution, computed torque for every arm) and
//! `sim/model_plant/<scenario>` (one 1 ms step: tick + closed-chain RK4 step; its real-time
//! factor is 1 ms divided by the time per iteration), `sim/model_step/<scenario>` (the model
//! plant's step alone, torques held, restarted every 200 steps; `model_step_semi_implicit` and
//! `model_plant_semi_implicit` the same with `integrator = "semi_implicit_euler"`, one
//! closed-chain evaluation a step instead of four); `sim/rapier_plant/<scenario>` (one 1 ms
//! step on the Rapier plant: tick + Rapier step + state read-back) and
//! `sim/rapier_step/<scenario>` (the Rapier step alone, torques held).
//! Every plant is driven through the `Plant` trait, as the run loop drives it.
use coopgrasp::sim::build::describe;
use coopgrasp::sim::controller::Controller;
use coopgrasp::sim::plant::{Actuation, ModelPlant, Plant, RapierPlant, Scene};
use coopgrasp::sim::scenario::{Integrator, Scenario};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for name in ["paper_two_robots", "paper_three_supports"] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(format!("{name}.toml"));
        let scenario = Scenario::load(path).unwrap();
        let description = describe(&scenario).unwrap();
        let mut controller = Controller::new(&description, &scenario).unwrap();
        let state = controller.initial_state().unwrap();
        c.bench_function(&format!("control/tick/{name}"), |b| {
            b.iter(|| controller.tick(black_box(&state)).torques[0][0])
        });
        let joints: Vec<usize> = description.arms.iter().map(|a| a.model.nq()).collect();
        let ideal = || Actuation::ideal(&joints);
        let dt = scenario.simulation.dt.0;
        let stabilisation = scenario.simulation.constraint_stabilisation.0;
        let mut model = ModelPlant::new(
            &description,
            stabilisation,
            ideal(),
            &state,
            Scene::WithObject,
        )
        .unwrap();
        let mut s = state.clone();
        c.bench_function(&format!("sim/model_plant/{name}"), |b| {
            b.iter(|| {
                let torques = &controller.tick(&s).torques;
                model.step(torques, dt).unwrap();
                if model.state().t > 5.0 {
                    model.reset(&state).unwrap();
                }
                s.copy_from(model.state());
                s.t
            })
        });
        // The plant's step alone under the first tick's torques, held (the object is carried
        // for a while); back to the initial state every 200 steps.
        let held = controller.tick(&state).torques.clone();
        model.reset(&state).unwrap();
        let mut k = 0;
        c.bench_function(&format!("sim/model_step/{name}"), |b| {
            b.iter(|| {
                model.step(&held, dt).unwrap();
                k += 1;
                if k % 200 == 0 {
                    model.reset(&state).unwrap();
                }
                model.state().t
            })
        });
        let mut euler = ModelPlant::new(
            &description,
            stabilisation,
            ideal(),
            &state,
            Scene::WithObject,
        )
        .unwrap()
        .with_integrator(Integrator::SemiImplicitEuler);
        let mut k = 0;
        c.bench_function(&format!("sim/model_step_semi_implicit/{name}"), |b| {
            b.iter(|| {
                euler.step(&held, dt).unwrap();
                k += 1;
                if k % 200 == 0 {
                    euler.reset(&state).unwrap();
                }
                euler.state().t
            })
        });
        euler.reset(&state).unwrap();
        let mut s = state.clone();
        c.bench_function(&format!("sim/model_plant_semi_implicit/{name}"), |b| {
            b.iter(|| {
                let torques = &controller.tick(&s).torques;
                euler.step(torques, dt).unwrap();
                if euler.state().t > 5.0 {
                    euler.reset(&state).unwrap();
                }
                s.copy_from(euler.state());
                s.t
            })
        });
        // A fresh Rapier scene at the initial state (the benchmarks restart it now and then).
        let new_rapier = || {
            RapierPlant::new(
                &description,
                &scenario.rapier,
                dt,
                ideal(),
                &state,
                Scene::WithObject,
            )
            .unwrap()
        };
        let mut rapier = new_rapier();
        let mut s = state.clone();
        c.bench_function(&format!("sim/rapier_plant/{name}"), |b| {
            b.iter(|| {
                let torques = &controller.tick(&s).torques;
                rapier.step(torques, dt).unwrap();
                s.copy_from(rapier.state());
                if s.t > 5.0 {
                    s = state.clone();
                    rapier = new_rapier();
                }
                s.t
            })
        });
        // Torques of the first tick, held: the arms carry the object for a while; restart
        // every 200 steps so the scene stays the same.
        let torques = controller.tick(&state).torques.clone();
        let mut rapier = new_rapier();
        let mut k = 0;
        c.bench_function(&format!("sim/rapier_step/{name}"), |b| {
            b.iter(|| {
                rapier.step(&torques, dt).unwrap();
                k += 1;
                if k % 200 == 0 {
                    rapier = new_rapier();
                }
                rapier.state().t
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
