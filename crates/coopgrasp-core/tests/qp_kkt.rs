//! Property tests: the active-set QP's result satisfies the KKT conditions, and warm starts give
//! the same answer as cold starts.
use coopgrasp_core::qp::{QpStatus, QpWorkspace};
use proptest::prelude::*;

fn problem() -> impl Strategy<Value = (usize, usize, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>)> {
    (1usize..10, 0usize..25).prop_flat_map(|(n, m)| {
        (
            Just(n),
            Just(m),
            proptest::collection::vec(-1.0..1.0f64, n * n),
            proptest::collection::vec(-5.0..5.0f64, n),
            proptest::collection::vec(-1.0..1.0f64, m * n),
            proptest::collection::vec(-3.0..1.0f64, m),
        )
    })
}

fn load(w: &mut QpWorkspace, n: usize, m: usize, l: &[f64], g: &[f64], c: &[f64], b: &[f64]) {
    w.resize(n, m).unwrap();
    // H = L Lᵀ + 0.1 I (strictly convex).
    for i in 0..n {
        for j in 0..n {
            let s: f64 = (0..n).map(|k| l[i * n + k] * l[j * n + k]).sum();
            w.h[i][j] = s + if i == j { 0.1 } else { 0.0 };
        }
        w.g[i] = g[i];
    }
    for r in 0..m {
        for k in 0..n {
            w.c[r][k] = c[r * n + k];
        }
        w.b[r] = b[r];
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]
    #[test]
    fn kkt_conditions_hold((n, m, l, g, c, b) in problem()) {
        let mut w = Box::new(QpWorkspace::new(n, m).unwrap());
        load(&mut w, n, m, &l, &g, &c, &b);
        // Keep H before it is factorised.
        let h: Vec<Vec<f64>> = (0..n).map(|i| w.h[i][..n].to_vec()).collect();
        let status = w.solve(false);
        // b ≤ 1 and c·0 = 0 ≥ b is not guaranteed, so some problems are infeasible; those must
        // come with a certificate, checked by a small LP-free argument: Clarabel is the judge
        // in tests/force_distribution.rs; here we only require a non-empty conflict.
        match status {
            QpStatus::Optimal => {
                let x = &w.x[..n];
                let scale = 1.0 + g.iter().map(|v| v.abs()).fold(0.0, f64::max);
                for r in 0..m {
                    let s: f64 = (0..n).map(|k| c[r * n + k] * x[k]).sum::<f64>() - b[r];
                    prop_assert!(s >= -1e-8 * scale, "primal feasibility, row {r}: {s}");
                    prop_assert!(w.lambda[r] >= -1e-12, "dual feasibility");
                    prop_assert!((w.lambda[r] * s).abs() <= 1e-7 * scale * (1.0 + w.lambda[r]), "complementarity row {r}: λ={} s={s}", w.lambda[r]);
                }
                for i in 0..n {
                    let hx: f64 = (0..n).map(|k| h[i][k] * x[k]).sum();
                    let ctl: f64 = (0..m).map(|r| c[r * n + i] * w.lambda[r]).sum();
                    prop_assert!((hx + g[i] - ctl).abs() <= 1e-7 * scale, "stationarity {i}: {}", hx + g[i] - ctl);
                }
            }
            QpStatus::Infeasible => prop_assert!(!w.conflict().is_empty()),
            other => prop_assert!(false, "unexpected {other:?}"),
        }
    }

    #[test]
    fn warm_start_gives_the_cold_answer((n, m, l, g, c, b) in problem(), shift in proptest::collection::vec(-0.05..0.05f64, 10)) {
        let mut w = Box::new(QpWorkspace::new(n, m).unwrap());
        load(&mut w, n, m, &l, &g, &c, &b);
        if w.solve(false) != QpStatus::Optimal {
            return Ok(());
        }
        // A slightly different problem, as along a trajectory.
        let g2: Vec<f64> = g.iter().zip(shift.iter().cycle()).map(|(a, s)| a + s).collect();
        load(&mut w, n, m, &l, &g2, &c, &b);
        let warm = w.solve(true);
        let xw = w.x[..n].to_vec();
        load(&mut w, n, m, &l, &g2, &c, &b);
        let cold = w.solve(false);
        prop_assert_eq!(warm, cold);
        if cold == QpStatus::Optimal {
            for i in 0..n {
                prop_assert!((xw[i] - w.x[i]).abs() < 1e-7 * (1.0 + w.x[i].abs()));
            }
        }
    }
}
