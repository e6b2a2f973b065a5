//! Robot-model benchmarks. Ids: `kinematics/fk/<robot>`, `kinematics/jacobian/<robot>`,
//! `dynamics/rnea/<robot>`, `dynamics/crba/<robot>`, `dynamics/forward/<robot>` for the paper
//! arm, the UR5 and the Panda. Results: docs/benchmarks.md.
use coopgrasp::core::{self as cg, Data, Model};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn robots() -> Vec<(&'static str, Model)> {
    let data = |f: &str| {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data")
            .join(f)
    };
    vec![
        ("paper_arm", cg::paper_arm()),
        (
            "ur5",
            cg::urdf::from_urdf(data("ur5_robot.urdf"), "base_link", "tool0").unwrap(),
        ),
        (
            "panda",
            cg::urdf::from_urdf(data("panda.urdf"), "panda_link0", "panda_hand_tcp").unwrap(),
        ),
    ]
}

/// A fixed configuration inside the limits, so every run measures the same work.
fn state(model: &Model) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let q = model
        .joints()
        .iter()
        .enumerate()
        .map(|(i, j)| {
            0.5 * (j.limits.lower.max(-3.0) + j.limits.upper.min(3.0))
                + 0.1 * (i as f64 + 1.0).sin()
        })
        .collect();
    let v = (0..model.nq())
        .map(|i| 0.3 * (i as f64 * 1.7).cos())
        .collect();
    let a = (0..model.nq())
        .map(|i| -0.2 * (i as f64 * 0.9).sin())
        .collect();
    (q, v, a)
}

/// Benchmarks `map(model, data, q, v, x)` (inverse or forward dynamics: a state and a third
/// vector in, the first output read back) under the id `dynamics/<what>/<robot>`.
fn bench_dynamics(
    c: &mut Criterion,
    what: &str,
    robot: &str,
    model: &Model,
    data: &mut Data,
    (q, v, x): (&[f64], &[f64], &[f64]),
    map: impl for<'d> Fn(&Model, &'d mut Data, &[f64], &[f64], &[f64]) -> Result<&'d [f64], cg::Error>,
) {
    c.bench_function(&format!("dynamics/{what}/{robot}"), |b| {
        b.iter(|| map(model, data, black_box(q), black_box(v), black_box(x)).unwrap()[0])
    });
}

fn bench(c: &mut Criterion) {
    for (name, model) in robots() {
        let mut data = Data::new(&model);
        let (q, v, a) = state(&model);
        c.bench_function(&format!("kinematics/fk/{name}"), |b| {
            b.iter(|| {
                cg::forward_kinematics(&model, &mut data, black_box(&q))
                    .unwrap()
                    .translation
                    .vector
                    .x
            })
        });
        c.bench_function(&format!("kinematics/jacobian/{name}"), |b| {
            b.iter(|| {
                cg::jacobian(&model, &mut data, black_box(&q)).unwrap();
                data.jacobian[(0, 0)]
            })
        });
        bench_dynamics(c, "rnea", name, &model, &mut data, (&q, &v, &a), cg::rnea);
        c.bench_function(&format!("dynamics/crba/{name}"), |b| {
            b.iter(|| {
                cg::crba(&model, &mut data, black_box(&q)).unwrap();
                data.mass_matrix[(0, 0)]
            })
        });
        bench_dynamics(
            c,
            "forward",
            name,
            &model,
            &mut data,
            (&q, &v, &a),
            cg::forward_dynamics,
        );
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
