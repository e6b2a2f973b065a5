//! The seed's own method: on its three-contact setting its forces satisfy eqs. 10, 12 and
//! A·G = W and its objective is compared with the exact optimum (the table of
//! docs/force-distribution.md, asserted); against an independent brute-force reference of the
//! seed's reduced problem it is the minimum on [b₁, b₂] (with torque limits, total-torque
//! limits, f_min and the weighted-torque objective), and with two and four contacts it returns
//! the unique balancing forces and a point no feasible one beats.
mod common;
use common::{vertical_force, Rng};
use coopgrasp_core::{
    self as cg, Contact, ContactModel, ForceSolver, FrictionModel, Grasp, Method, NotApplicable,
    Status,
};
use nalgebra::{Matrix3, Vector3, Vector6};

/// Asserts that `status` is the paper method's refusal `reason`.
macro_rules! assert_not_applicable {
    ($status:expr, $reason:pat) => {
        assert!(
            matches!($status, Status::NotApplicable($reason)),
            "{}",
            $status
        )
    };
}

/// Point supports under the object at `positions` (normals +z), exact cones.
fn point_supports(positions: &[Vector3<f64>], mu: f64) -> Grasp {
    let contacts: Vec<Contact> = positions
        .iter()
        .map(|&p| Contact {
            position: p,
            rotation: Matrix3::identity(),
            model: ContactModel::Point,
            mu,
        })
        .collect();
    let mut g = Grasp::new(&contacts).unwrap();
    g.friction = FrictionModel::Cone;
    g
}

/// A wrench three supports can usually hold: F_Z in [5, fz_max] N, |F_X| < 0.9 μ F_Z,
/// |F_Y| < 0.5 μ F_Z, moments up to 2 N·m (yaw up to 0.3 μ F_Z).
fn support_wrench(rng: &mut Rng, mu: f64, fz_max: f64) -> Vector6<f64> {
    let fz = rng.uniform(5.0, fz_max);
    Vector6::new(
        rng.uniform(-0.9, 0.9) * mu * fz,
        rng.uniform(-0.5, 0.5) * mu * fz,
        fz,
        rng.uniform(-2.0, 2.0),
        rng.uniform(-2.0, 2.0),
        rng.uniform(-0.3, 0.3) * mu * fz,
    )
}

/// Three supports under the object, as the seed's hexapod-inspired setting.
fn paper_positions() -> [Vector3<f64>; 3] {
    [
        Vector3::new(0.3, 0.0, -0.1),
        Vector3::new(-0.15, 0.26, -0.1),
        Vector3::new(-0.15, -0.26, -0.1),
    ]
}

fn paper_grasp(mu: f64) -> Grasp {
    point_supports(&paper_positions(), mu)
}

#[test]
fn paper_method_is_feasible_and_close_to_the_exact_optimum() {
    let mut rng = Rng::new(77);
    let mut solver = Box::new(ForceSolver::new());
    for &mu in &[0.05, 0.3, 0.8] {
        let grasp = paper_grasp(mu);
        let (mut solved, mut sum_ratio, mut worst_ratio, mut not_applicable, mut missed) =
            (0, 0.0, 1.0f64, 0, 0);
        for _ in 0..500 {
            let w = support_wrench(&mut rng, mu, 50.0);
            let paper = solver.solve(&grasp, &w, Method::Paper).unwrap();
            let exact = solver.solve(&grasp, &w, Method::ExactCone).unwrap();
            match paper.status {
                Status::Optimal => {
                    assert!(exact.status.is_optimal(), "paper feasible ⇒ exact feasible");
                    // Eq. 10 (exact cone), eq. 12 (f_min = 0) and A·G = W, checked from the
                    // returned forces.
                    assert_eq!(grasp.f_min, 0.0);
                    common::assert_normal_forces(&grasp, &paper, 1e-9);
                    common::assert_within_cones(&grasp, &paper, 1e-9);
                    common::assert_forces_balance(&grasp, &paper, &w, 1e-9 * (1.0 + w.norm()));
                    // Point contacts: no moments.
                    for j in 0..grasp.contacts.len() {
                        assert_eq!(paper.forces[j].fixed_rows::<3>(3).norm(), 0.0);
                    }
                    // The paper's feasible set is inside the cones: it cannot beat the optimum.
                    assert!(
                        paper.objective >= exact.objective * (1.0 - 1e-7),
                        "{} < {}",
                        paper.objective,
                        exact.objective
                    );
                    let ratio = paper.objective / exact.objective;
                    solved += 1;
                    sum_ratio += ratio;
                    worst_ratio = worst_ratio.max(ratio);
                }
                Status::NotApplicable(_) => {
                    not_applicable += 1;
                    if exact.status.is_optimal() {
                        missed += 1;
                    }
                }
                ref s => panic!("unexpected {s}"),
            }
        }
        eprintln!(
            "mu={mu}: paper method solved {solved}/500 (not applicable {not_applicable}, of which feasible for the exact cone {missed}); objective / exact optimum: mean {:.6}, worst {:.6}",
            sum_ratio / solved.max(1) as f64,
            worst_ratio
        );
        // The table of docs/force-distribution.md, asserted at its printed digits.
        let (count, na, missed_doc, mean_doc, worst_doc) = match mu {
            0.05 => (153, 347, 132, 1.00016, 1.00096),
            0.3 => (159, 341, 118, 1.0051, 1.038),
            _ => (151, 349, 124, 1.038, 1.197),
        };
        assert_eq!(
            (solved, not_applicable, missed),
            (count, na, missed_doc),
            "mu = {mu}"
        );
        let mean = sum_ratio / solved as f64;
        let digits = |x: f64, reference: f64| {
            let decimals = format!("{reference}").split('.').nth(1).map_or(0, str::len) as i32;
            (x - reference).abs() <= 0.5 * 10f64.powi(-decimals)
        };
        assert!(
            digits(mean, mean_doc) && digits(worst_ratio, worst_doc),
            "mu = {mu}: mean {mean}, worst {worst_ratio}"
        );
    }
}

/// The paper method's verdict on `wrench` for `grasp`.
fn paper_status(solver: &mut ForceSolver, grasp: &Grasp, wrench: &Vector6<f64>) -> Status {
    solver.solve(grasp, wrench, Method::Paper).unwrap().status
}

#[test]
fn paper_method_reports_its_failed_premises() {
    let mut solver = Box::new(ForceSolver::new());
    let grasp = paper_grasp(0.05);
    let down = paper_status(&mut solver, &grasp, &vertical_force(-5.0));
    assert_not_applicable!(down, NotApplicable::NonPositiveVerticalForce { .. });
    assert!(
        down.to_string().contains("F_Z = -5.000000 N <= 0"),
        "{}",
        down
    );
    let sideways = paper_status(
        &mut solver,
        &grasp,
        &Vector6::new(1.0, 0.0, 10.0, 0.0, 0.0, 0.0),
    );
    assert_eq!(sideways.to_string(), "not applicable: |k_xz| = 0.100000 >= mu = 0.05: mu* = sqrt(mu^2 - k_xz^2) (eq. 15) is not real");
    let mut tilted = paper_grasp(0.5);
    tilted.contacts[1].rotation = cg::rpy::rotation_from_rpy(Vector3::new(0.0, 0.3, 0.0));
    let d = paper_status(&mut solver, &tilted, &vertical_force(10.0));
    assert_not_applicable!(d, NotApplicable::NormalNotVertical { contact: 1 });
    let mut soft = paper_grasp(0.5);
    soft.contacts[0].model = ContactModel::SoftFinger { torsion: 0.01 };
    let d = paper_status(&mut solver, &soft, &vertical_force(10.0));
    assert_not_applicable!(d, NotApplicable::ContactModel { contact: 0 });
    // A moment the supports cannot hold without tipping: the interval [b1, b2] is empty.
    let tip = paper_status(
        &mut solver,
        &grasp,
        &Vector6::new(0.0, 0.0, 10.0, 0.0, 20.0, 0.0),
    );
    assert_not_applicable!(tip, NotApplicable::EmptyInterval { .. });
    assert!(solver
        .solve(
            &grasp,
            &Vector6::new(0.0, 0.0, 10.0, 0.0, 20.0, 0.0),
            Method::ExactCone
        )
        .unwrap()
        .status
        .is_infeasible());
}

// --- The paper's method against an independent brute-force reference ------------------------
//
// Written here from the seed's equations alone (nothing of the crate's reduction is used):
// f_x,j = k f_z,j with k = F_X/F_Z (eq. 14); |f_y,j| ≤ μ* f_z,j, μ* = √(μ² − k²) (eq. 15);
// f_z,j ≥ f_min (eq. 12); |J_jᵀ f_j + τ̂_j| ≤ τ_max (eq. 11, τ̂ only when the total torque is
// limited); A·G = W. The unknowns y = (f_y, f_z) per contact; the equalities are solved by an
// SVD (particular solution and null space), every constraint is a linear inequality in the
// design variables, and the minimum of the objective is found by brute force: for one design
// variable a grid over its exact interval refined by ternary search on the convex cost; for
// three (four contacts), the best of 20,000 random feasible points, which the method's answer
// must not lose to.

/// [`point_supports`], each with a random 6-joint
/// robot (translational Jacobian entries in ±0.8, τ_max in [lo, hi], τ̂ in ±3 and the total
/// torque limited when `total`).
fn supports(
    positions: &[Vector3<f64>],
    mu: f64,
    rng: &mut Rng,
    tau: (f64, f64),
    total: bool,
) -> Grasp {
    let mut g = point_supports(positions, mu);
    for j in 0..positions.len() {
        let mut r = cg::RobotTerms::new(6).unwrap();
        for k in 0..6 {
            for row in 0..3 {
                r.jacobian[(row, k)] = rng.uniform(-0.8, 0.8);
            }
            r.tau_max[k] = rng.uniform(tau.0, tau.1);
            r.tau_hat[k] = if total { rng.uniform(-3.0, 3.0) } else { 0.0 };
            r.weights[k] = rng.uniform(0.5, 2.0);
        }
        r.limit_total_torque = total;
        g.robots[j] = Some(r);
    }
    g
}

/// The seed's reduced problem, built independently: forces G(x) = G0 + N x (3 per contact),
/// the inequalities a·x ≤ b, and the cost pᵀG + ½GᵀQG as a function of the forces.
struct Reference {
    g0: nalgebra::DVector<f64>,
    null: nalgebra::DMatrix<f64>,
    rows: Vec<(nalgebra::DVector<f64>, f64)>,
}

impl Reference {
    /// `None` when a premise fails (F_Z ≤ 0, |k| ≥ μ) or A·G = W has no solution of the form.
    fn new(grasp: &Grasp, w: &Vector6<f64>) -> Option<Self> {
        let n = grasp.contacts.len();
        let mu = grasp.contacts[0].mu;
        if w[2] <= 0.0 {
            return None;
        }
        let k = w[0] / w[2];
        if k.abs() >= mu {
            return None;
        }
        let mu_star = (mu * mu - k * k).sqrt();
        // y = (f_y,1, f_z,1, f_y,2, f_z,2, ...); force j = (k f_z, f_y, f_z).
        let force_of = nalgebra::DMatrix::from_fn(3 * n, 2 * n, |r, c| {
            let (j, axis) = (r / 3, r % 3);
            match (axis, c == 2 * j, c == 2 * j + 1) {
                (0, _, true) => k,
                (1, true, _) => 1.0,
                (2, _, true) => 1.0,
                _ => 0.0,
            }
        });
        // Equilibrium: Σ f = F, Σ p × f = M (all six rows; the x-force row is implied by k).
        let mut a = nalgebra::DMatrix::zeros(6, 3 * n);
        for j in 0..n {
            let p = grasp.contacts[j].position;
            for axis in 0..3 {
                let mut e = Vector3::zeros();
                e[axis] = 1.0;
                let m = p.cross(&e);
                a[(axis, 3 * j + axis)] = 1.0;
                for r in 0..3 {
                    a[(3 + r, 3 * j + axis)] = m[r];
                }
            }
        }
        let e = &a * &force_of;
        let rhs = nalgebra::DVector::from_column_slice(w.as_slice());
        // Padded square so that the SVD's V spans the whole unknown space (thin SVDs of wide
        // matrices drop the null space).
        let size = e.nrows().max(e.ncols());
        let mut square = nalgebra::DMatrix::zeros(size, e.ncols());
        square.rows_mut(0, e.nrows()).copy_from(&e);
        let svd = square.svd(true, true);
        let mut rhs_sq = nalgebra::DVector::zeros(size);
        rhs_sq.rows_mut(0, 6).copy_from(&rhs);
        let y0 = svd.solve(&rhs_sq, 1e-12).ok()?;
        if (&e * &y0 - &rhs).norm() > 1e-9 * (1.0 + rhs.norm()) {
            return None; // no force of the paper's form balances W
        }
        let mut order: Vec<usize> = (0..2 * n).collect();
        order.sort_by(|&i, &j| svd.singular_values[j].total_cmp(&svd.singular_values[i]));
        let rank = svd.singular_values.iter().filter(|&&s| s > 1e-10).count();
        let v_t = svd.v_t.unwrap();
        let null_y =
            nalgebra::DMatrix::from_fn(2 * n, 2 * n - rank, |r, c| v_t[(order[rank + c], r)]);
        let g0 = &force_of * &y0;
        let null = &force_of * &null_y;
        let mut rows = Vec::new();
        let mut push = |coeffs: nalgebra::DVector<f64>, bound: f64| {
            // coeffs·G ≤ bound with G = g0 + N x  ⇒  (coeffsᵀN) x ≤ bound − coeffs·g0.
            rows.push(((null.transpose() * &coeffs), bound - coeffs.dot(&g0)));
        };
        for j in 0..n {
            let unit = |entries: &[(usize, f64)]| {
                let mut c = nalgebra::DVector::zeros(3 * n);
                for &(i, v) in entries {
                    c[3 * j + i] = v;
                }
                c
            };
            push(unit(&[(1, 1.0), (2, -mu_star)]), 0.0);
            push(unit(&[(1, -1.0), (2, -mu_star)]), 0.0);
            push(unit(&[(2, -1.0)]), -grasp.f_min);
            if let Some(r) = &grasp.robots[j] {
                for q in 0..r.nq {
                    let hat = if r.limit_total_torque {
                        r.tau_hat[q]
                    } else {
                        0.0
                    };
                    let jt: Vec<(usize, f64)> =
                        (0..3).map(|row| (row, r.jacobian[(row, q)])).collect();
                    let neg: Vec<(usize, f64)> = jt.iter().map(|&(i, v)| (i, -v)).collect();
                    push(unit(&jt), r.tau_max[q] - hat);
                    push(unit(&neg), r.tau_max[q] + hat);
                }
            }
        }
        Some(Reference { g0, null, rows })
    }

    fn forces(&self, x: &nalgebra::DVector<f64>) -> nalgebra::DVector<f64> {
        &self.g0 + &self.null * x
    }

    fn feasible(&self, x: &nalgebra::DVector<f64>, tol: f64) -> bool {
        self.rows
            .iter()
            .all(|(a, b)| a.dot(x) <= b + tol * (1.0 + b.abs()))
    }

    /// The cost pᵀG + ½GᵀQG of forces G: ½|G|² (identity objective) or the seed's weighted
    /// torques, Σⱼ ½ τⱼᵀ diag(w) τⱼ + τⱼᵀ diag(w) τ̂ⱼ with τⱼ = Jⱼᵀ fⱼ (eq. 18).
    fn cost(grasp: &Grasp, g: &nalgebra::DVector<f64>) -> f64 {
        if grasp.identity_objective {
            return 0.5 * g.norm_squared();
        }
        (0..grasp.contacts.len())
            .map(|j| {
                let r = grasp.robots[j].as_ref().unwrap();
                (0..r.nq)
                    .map(|q| {
                        let tau: f64 = (0..3)
                            .map(|row| r.jacobian[(row, q)] * g[3 * j + row])
                            .sum();
                        r.weights[q] * (0.5 * tau * tau + tau * r.tau_hat[q])
                    })
                    .sum::<f64>()
            })
            .sum()
    }
}

fn paper_forces(d: &cg::Distribution, n: usize) -> nalgebra::DVector<f64> {
    nalgebra::DVector::from_fn(3 * n, |r, _| d.forces[r / 3][r % 3])
}

#[test]
fn paper_method_equals_a_brute_force_minimum_on_its_interval() {
    let mut rng = Rng::new(2026_12_22);
    let mut solver = Box::new(ForceSolver::new());
    let positions = paper_positions();
    let (mut solved, mut torque_active, mut worst) = (0, 0, 0.0f64);
    for case in 0..1200 {
        let mu = [0.3, 0.8][case % 2];
        let identity = case % 3 == 0;
        let total = case % 4 == 1;
        let mut grasp = supports(&positions, mu, &mut rng, (4.0, 40.0), total);
        grasp.identity_objective = identity;
        grasp.f_min = if case % 5 == 0 { 1.0 } else { 0.0 };
        let w = support_wrench(&mut rng, mu, 40.0);
        let d = solver.solve(&grasp, &w, Method::Paper).unwrap();
        let reference = Reference::new(&grasp, &w).expect("premises hold by construction");
        assert_eq!(
            reference.null.ncols(),
            1,
            "three contacts leave one design variable"
        );
        // The exact interval of x from every inequality.
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for (a, b) in &reference.rows {
            let (a, b) = (a[0], *b);
            if a > 1e-14 {
                hi = hi.min(b / a);
            } else if a < -1e-14 {
                lo = lo.max(b / a);
            } else if b < -1e-9 * (1.0 + b.abs()) {
                lo = f64::INFINITY; // violated whatever x is
            }
        }
        if lo > hi {
            assert!(
                matches!(
                    d.status,
                    Status::NotApplicable(
                        NotApplicable::EmptyInterval { .. } | NotApplicable::ReducedInfeasible
                    )
                ),
                "case {case}: empty interval [{lo}, {hi}] but {}",
                d.status
            );
            continue;
        }
        assert!(
            d.status.is_optimal(),
            "case {case}: interval [{lo}, {hi}] but {}",
            d.status
        );
        let cost_at = |x: f64| {
            Reference::cost(
                &grasp,
                &reference.forces(&nalgebra::DVector::from_element(1, x)),
            )
        };
        // Brute force: a grid, then ternary search around its best point (the cost is convex).
        let steps = 2000;
        let mut best = (lo, cost_at(lo));
        for i in 0..=steps {
            let x = lo + (hi - lo) * i as f64 / steps as f64;
            let c = cost_at(x);
            if c < best.1 {
                best = (x, c);
            }
        }
        let h = (hi - lo) / steps as f64;
        let (mut a, mut b) = ((best.0 - h).max(lo), (best.0 + h).min(hi));
        for _ in 0..200 {
            let (m1, m2) = (a + (b - a) / 3.0, b - (b - a) / 3.0);
            if cost_at(m1) < cost_at(m2) {
                b = m2;
            } else {
                a = m1;
            }
        }
        let brute = cost_at(0.5 * (a + b));
        let g = paper_forces(&d, 3);
        // The method's forces: of the paper's form, inside every constraint, balancing W.
        let x = reference.null.transpose() * (&g - &reference.g0); // N has orthonormal columns in y, not in G
        let x = nalgebra::DVector::from_element(1, x[0] / reference.null.column(0).norm_squared());
        assert!(
            (reference.forces(&x) - &g).norm() <= 1e-9 * (1.0 + g.norm()),
            "case {case}: not of the paper's form"
        );
        assert!(
            reference.feasible(&x, 1e-9),
            "case {case}: outside its constraints"
        );
        let mine = Reference::cost(&grasp, &g);
        let scale = 1.0 + brute.abs();
        assert!(
            mine <= brute + 1e-7 * scale,
            "case {case}: {mine} > brute force {brute}"
        );
        worst = worst.max((mine - brute).abs() / scale);
        if reference
            .rows
            .iter()
            .skip(0)
            .any(|(a, bound)| (a.dot(&x) - bound).abs() <= 1e-7 * (1.0 + bound.abs()))
            && (lo - x[0]).abs().min((hi - x[0]).abs()) <= 1e-7 * (1.0 + x[0].abs())
        {
            // At an end of the interval: which constraint ends it.
            let active_torque = (0..3).any(|j| {
                let r = grasp.robots[j].as_ref().unwrap();
                (0..r.nq).any(|q| {
                    let hat = if r.limit_total_torque {
                        r.tau_hat[q]
                    } else {
                        0.0
                    };
                    let tau: f64 = (0..3)
                        .map(|row| r.jacobian[(row, q)] * g[3 * j + row])
                        .sum::<f64>()
                        + hat;
                    tau.abs() >= r.tau_max[q] * (1.0 - 1e-7)
                })
            });
            torque_active += usize::from(active_torque);
        }
        solved += 1;
    }
    eprintln!("paper method vs brute force: {solved} solved, {torque_active} ending on a torque limit, worst relative cost gap {worst:.2e}");
    // docs/force-distribution.md: the brute-force minimum to 1e-12 of the cost (measured 3e-15).
    assert!(worst <= 1e-12, "{worst:e}");
    assert!(
        solved >= 200 && torque_active >= 10,
        "{solved} solved, {torque_active} on a torque limit"
    );
}

#[test]
fn paper_method_with_four_contacts_is_no_worse_than_any_feasible_point_of_its_set() {
    // Four supports leave three design variables (solved by the QP on the same reduction).
    let mut rng = Rng::new(4);
    let mut solver = Box::new(ForceSolver::new());
    let positions = [
        Vector3::new(0.3, 0.2, -0.1),
        Vector3::new(-0.3, 0.2, -0.1),
        Vector3::new(-0.3, -0.2, -0.1),
        Vector3::new(0.3, -0.2, -0.1),
    ];
    let mut checked = 0;
    for case in 0..40 {
        let mut grasp = supports(&positions, 0.6, &mut rng, (3.0, 15.0), case % 2 == 1);
        grasp.identity_objective = case % 3 == 0;
        let w = Vector6::new(
            rng.uniform(-2.0, 2.0),
            rng.uniform(-2.0, 2.0),
            rng.uniform(10.0, 40.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-0.5, 0.5),
        );
        let d = solver.solve(&grasp, &w, Method::Paper).unwrap();
        let reference = Reference::new(&grasp, &w).unwrap();
        assert_eq!(reference.null.ncols(), 3);
        if !d.status.is_optimal() {
            continue;
        }
        let g = paper_forces(&d, 4);
        let gram = reference.null.transpose() * &reference.null;
        let x = gram
            .lu()
            .solve(&(reference.null.transpose() * (&g - &reference.g0)))
            .unwrap();
        assert!(
            (reference.forces(&x) - &g).norm() <= 1e-9 * (1.0 + g.norm()),
            "case {case}: not of the paper's form"
        );
        assert!(reference.feasible(&x, 1e-9), "case {case}");
        let mine = Reference::cost(&grasp, &g);
        // Random feasible points around the answer, at every scale down to 1e-6.
        let mut beaten = None;
        for i in 0..20_000 {
            let radius = 10f64.powf(-6.0 * (i % 7) as f64 / 6.0) * (1.0 + x.norm());
            let p = &x + nalgebra::DVector::from_fn(3, |_, _| rng.uniform(-radius, radius));
            if reference.feasible(&p, 0.0) {
                let c = Reference::cost(&grasp, &reference.forces(&p));
                if c < mine - 1e-7 * (1.0 + mine.abs()) {
                    beaten = Some((c, p));
                    break;
                }
            }
        }
        assert!(beaten.is_none(), "case {case}: {mine} beaten by {beaten:?}");
        checked += 1;
    }
    assert!(checked >= 20, "{checked}");
}

#[test]
fn paper_method_with_two_contacts_returns_the_unique_balancing_forces() {
    // Two supports: four unknowns, five equations: no design variable; a W made of forces of the
    // paper's form is met exactly, a W moved off it has an answer only where the reference finds
    // one.
    let mut rng = Rng::new(2);
    let mut solver = Box::new(ForceSolver::new());
    let positions = [
        Vector3::new(0.2, 0.05, -0.1),
        Vector3::new(-0.2, -0.05, -0.1),
    ];
    let mut grasp = supports(&positions, 0.7, &mut rng, (1e3, 1e3), false);
    grasp.identity_objective = true;
    let (mut inconsistent, mut outside) = (0, 0);
    for _ in 0..50 {
        let k = rng.uniform(-0.3, 0.3);
        let fz = [rng.uniform(2.0, 10.0), rng.uniform(2.0, 10.0)];
        let fy = [
            rng.uniform(-0.3, 0.3) * fz[0],
            rng.uniform(-0.3, 0.3) * fz[1],
        ];
        let mut w = Vector6::zeros();
        for j in 0..2 {
            let f = Vector3::new(k * fz[j], fy[j], fz[j]);
            let m = positions[j].cross(&f);
            for r in 0..3 {
                w[r] += f[r];
                w[3 + r] += m[r];
            }
        }
        let d = solver.solve(&grasp, &w, Method::Paper).unwrap();
        assert!(d.status.is_optimal(), "{} for {w:?}", d.status);
        for j in 0..2 {
            let expected = Vector3::new(k * fz[j], fy[j], fz[j]);
            assert!(
                (d.forces[j].fixed_rows::<3>(0) - expected).norm()
                    <= 1e-9 * (1.0 + expected.norm())
            );
        }
        // Each of W's six components moved: the verdict is the reference's (a solution of the
        // paper's form exists or not), and a solution is the reference's unique one.
        for axis in 0..6 {
            let mut off = w;
            off[axis] += 0.5;
            let d = solver.solve(&grasp, &off, Method::Paper).unwrap();
            match Reference::new(&grasp, &off) {
                Some(r) if r.feasible(&nalgebra::DVector::zeros(0), 1e-9) => {
                    assert_eq!(r.null.ncols(), 0);
                    assert!(d.status.is_optimal(), "axis {axis}: {}", d.status);
                    assert!((paper_forces(&d, 2) - &r.g0).norm() <= 1e-9 * (1.0 + r.g0.norm()));
                }
                Some(_) => {
                    // Balancing, but outside a cone or below f_min.
                    assert!(!d.status.is_optimal(), "axis {axis}: {}", d.status);
                    outside += 1;
                }
                None => {
                    assert!(!d.status.is_optimal(), "axis {axis}: {}", d.status);
                    inconsistent += 1;
                }
            }
        }
    }
    assert!(
        inconsistent >= 50 && outside >= 1,
        "{inconsistent} inconsistent, {outside} outside"
    );
}
