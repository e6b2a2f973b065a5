//! Controller and plant benchmarks: `control/tick/<scenario>` (one full controller tick:
//! object wrench, force distribution, computed torque for every arm) and
//! `sim/model_plant/<scenario>` (one 1 ms step: tick + closed-chain RK4 step; its real-time
//! factor is 1 ms divided by the time per iteration); `sim/rapier_plant/<scenario>` (one 1 ms
//! step on the Rapier plant: tick + Rapier step + state read-back) and
//! `sim/rapier_step/<scenario>` (the Rapier step alone, torques held).
use coopgrasp::sim::{rapier::RapierPlant, scenario::Scenario, system::System};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    for name in ["paper_two_robots", "paper_three_supports"] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(format!("{name}.toml"));
        let scenario = Scenario::load(path).unwrap();
        let mut system = System::new(&scenario).unwrap();
        let state = system.initial_state().unwrap();
        let mut cmd = system.new_command();
        c.bench_function(&format!("control/tick/{name}"), |b| {
            b.iter(|| {
                system.control_into(black_box(&state), &mut cmd);
                cmd.torques[0][0]
            })
        });
        let dt = scenario.simulation.dt.0;
        let mut s = state.clone();
        c.bench_function(&format!("sim/model_plant/{name}"), |b| {
            b.iter(|| {
                system.control_into(&s, &mut cmd);
                let (next, _) = system.step_model_plant(&s, &cmd.torques, dt);
                s = if next.t > 5.0 { state.clone() } else { next };
                s.t
            })
        });
        let mut plant = RapierPlant::new(&system, &state).unwrap();
        let mut s = state.clone();
        c.bench_function(&format!("sim/rapier_plant/{name}"), |b| {
            b.iter(|| {
                system.control_into(&s, &mut cmd);
                plant.step(&cmd.torques).unwrap();
                plant.read_state(&mut s);
                if s.t > 5.0 {
                    s = state.clone();
                    plant = RapierPlant::new(&system, &state).unwrap();
                }
                s.t
            })
        });
        // Torques of the first tick, held: the arms carry the object for a while; restart
        // every 200 steps so the scene stays the same.
        system.control_into(&state, &mut cmd);
        let mut plant = RapierPlant::new(&system, &state).unwrap();
        let mut k = 0;
        c.bench_function(&format!("sim/rapier_step/{name}"), |b| {
            b.iter(|| {
                plant.step(&cmd.torques).unwrap();
                k += 1;
                if k % 200 == 0 {
                    plant = RapierPlant::new(&system, &state).unwrap();
                }
                plant.time()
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
