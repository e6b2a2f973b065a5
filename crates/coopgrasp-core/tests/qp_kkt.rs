//! Property tests: the active-set QP's result satisfies the KKT conditions, an `Infeasible`
//! verdict is confirmed by Clarabel on the whole problem and its conflict list is a certificate
//! (those constraints alone are infeasible, by Clarabel), and warm starts give the same answer
//! as cold starts.
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use coopgrasp_core::qp::{QpStatus, QpWorkspace};
use proptest::prelude::*;

/// Clarabel's verdict on {x : c_r·x ≥ b_r for r in `rows`} (an LP with a zero objective, in
/// Clarabel's own form −C x + s = −b, s ≥ 0): `true` when it finds a feasible point, `false`
/// when it proves infeasibility.
fn clarabel_feasible(rows: &[usize], n: usize, c: &[f64], b: &[f64]) -> bool {
    let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
    for (i, &r) in rows.iter().enumerate() {
        for k in 0..n {
            if c[r * n + k] != 0.0 {
                ai.push(i);
                aj.push(k);
                av.push(-c[r * n + k]);
            }
        }
    }
    let a = CscMatrix::new_from_triplets(rows.len(), n, ai, aj, av);
    let p = CscMatrix::new_from_triplets(n, n, vec![], vec![], vec![]);
    let rhs: Vec<f64> = rows.iter().map(|&r| -b[r]).collect();
    let cones = [SupportedConeT::NonnegativeConeT(rows.len())];
    // (a nearly degenerate LP can need more than the default 200 iterations for its verdict)
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(5000)
        .build()
        .unwrap();
    let mut lp = DefaultSolver::new(&p, &vec![0.0; n], &a, &rhs, &cones, settings).unwrap();
    lp.solve();
    match lp.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => true,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => false,
        other => panic!("Clarabel gave no verdict: {other:?}"),
    }
}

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
        w.set_normal(r, &c[r * n..(r + 1) * n]);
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
        // b ≤ 1 and c·0 = 0 ≥ b is not guaranteed, so some problems are infeasible.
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
            QpStatus::Infeasible => {
                let all: Vec<usize> = (0..m).collect();
                prop_assert!(!clarabel_feasible(&all, n, &c, &b), "Clarabel finds the problem feasible");
                let conflict = w.conflict().to_vec();
                prop_assert!(!conflict.is_empty());
                prop_assert!(
                    !clarabel_feasible(&conflict, n, &c, &b),
                    "the conflict {conflict:?} is not a certificate: Clarabel finds those rows feasible"
                );
            }
            other => prop_assert!(false, "unexpected {other:?}"),
        }
    }

    #[test]
    fn warm_start_gives_the_cold_answer((n, m, l, g, c, b) in problem(), shift in proptest::collection::vec(-0.05..0.05f64, 10)) {
        let mut w = Box::new(QpWorkspace::new(n, m).unwrap());
        load(&mut w, n, m, &l, &g, &c, &b);
        // Only problems with an optimum have a warm start to give: the others are rejected and
        // replaced, so that 400 warm starts are tested (proptest fails past 1024 rejections).
        prop_assume!(w.solve(false) == QpStatus::Optimal);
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

    /// A kept factor gives, bit for bit, what factorising the same Hessian again gives, for new
    /// g and b; a factor that was replaced (another Hessian factorised since) is refused.
    #[test]
    fn a_kept_factor_gives_the_fresh_answer((n, m, l, g, c, b) in problem(), shift in proptest::collection::vec(-0.5..0.5f64, 10)) {
        let mut w = Box::new(QpWorkspace::new(n, m).unwrap());
        load(&mut w, n, m, &l, &g, &c, &b);
        let first = w.solve(false);
        prop_assume!(first != QpStatus::NotConvex);
        let factor = w.factor();
        let g2: Vec<f64> = g.iter().zip(shift.iter().cycle()).map(|(a, s)| a + s).collect();
        let b2: Vec<f64> = b.iter().zip(shift.iter().cycle()).map(|(a, s)| a - s).collect();
        load(&mut w, n, m, &l, &g2, &c, &b2);
        let kept = w.solve_with_factor(factor, false).expect("the factor is still the workspace's");
        let (xk, lk) = (w.x[..n].to_vec(), w.lambda[..m].to_vec());
        load(&mut w, n, m, &l, &g2, &c, &b2);
        let fresh = w.solve(false);
        prop_assert_eq!(kept, fresh);
        prop_assert_eq!(&xk[..], &w.x[..n]);
        prop_assert_eq!(&lk[..], &w.lambda[..m]);
        prop_assert!(w.solve_with_factor(factor, false).is_none(), "a replaced factor is refused");
    }
}
