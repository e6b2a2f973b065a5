//! `Method::Clarabel`: Clarabel (interior point, exact second-order cones) as a reference solver
//! for the force distribution (feature `clarabel`, needs std). Same problem, same result type as
//! the active-set methods; used to cross-check them. Allocates (Clarabel's sparse matrices).
//! Clarabel computes in `f64` whatever the problem's scalar: an `f32` problem's numbers are
//! converted exactly on the way in and its solution rounded once on the way out.
use std::vec::Vec;

use super::{ForceMethod, Outcome, Problem, Workspace};
use crate::force::problem::{DistributionOf, SolverFailure, Status};
use crate::grasp::{ConstraintId, ContactModel, FrictionModel};
use crate::scalar::Real;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// Clarabel's interior-point method.
pub(crate) struct Clarabel;

impl<const C: usize, const D: usize, const U: usize, const R: usize> ForceMethod<C, D, U, R>
    for Clarabel
{
    fn solve<T: Real>(
        &mut self,
        p: &Problem<'_, C, D, T>,
        ws: &mut Workspace<C, D, U, R, T>,
        out: &mut DistributionOf<C, D, T>,
    ) -> Outcome {
        // Clarabel allocates anyway: its result is built by value and moved in.
        *out = solve(p, ws);
        Ok(())
    }
}

fn solve<const C: usize, const D: usize, const U: usize, const R: usize, T: Real>(
    problem: &Problem<'_, C, D, T>,
    ws: &mut Workspace<C, D, U, R, T>,
) -> DistributionOf<C, D, T> {
    let (grasp, wrench) = (problem.grasp, problem.wrench);
    let m = grasp.unknowns();
    let n = grasp.contacts.len();
    // P (upper triangle) and q.
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    let mut q = vec_zeros(m);
    let mut trace = 0.0;
    for j in 0..n {
        let (qb, _) = grasp.objective_block(j);
        trace += (0..grasp.contacts[j].model.dim())
            .map(|k| qb[(k, k)].to_f64())
            .sum::<f64>();
    }
    let reg = problem.settings.regularization().to_f64() * (1.0 + trace / m as f64);
    for j in 0..n {
        let (qb, pb) = grasp.objective_block(j);
        let off = grasp.offset(j);
        let d = grasp.contacts[j].model.dim();
        for a in 0..d {
            q[off + a] = pb[a].to_f64();
            for b in a..d {
                let v = qb[(a, b)].to_f64() + if a == b { reg } else { 0.0 };
                if v != 0.0 {
                    pi.push(off + a);
                    pj.push(off + b);
                    pv.push(v);
                }
            }
        }
    }
    let p = CscMatrix::new_from_triplets(m, m, pi, pj, pv);
    // Rows: A G = W (zero cone), linear constraints (nonnegative cone), cones (SOC 3 each).
    let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
    let mut b = Vec::new();
    let mut row = 0;
    for j in 0..n {
        let a = grasp.grasp_block(j);
        let off = grasp.offset(j);
        for k in 0..grasp.contacts[j].model.dim() {
            for r in 0..6 {
                if a[(r, k)] != T::ZERO {
                    ai.push(r);
                    aj.push(off + k);
                    av.push(a[(r, k)].to_f64());
                }
            }
        }
    }
    b.extend(wrench.iter().map(|w| w.to_f64()));
    row += 6;
    let mut ids: Vec<ConstraintId> = Vec::new();
    grasp.for_each_linear_constraint(|c| {
        let off = grasp.offset(c.contact);
        for k in 0..grasp.contacts[c.contact].model.dim() {
            if c.coeffs[k] != T::ZERO {
                ai.push(row);
                aj.push(off + k);
                av.push(c.coeffs[k].to_f64());
            }
        }
        b.push(c.bound.to_f64());
        ids.push(c.id);
        row += 1;
    });
    let n_linear = ids.len();
    let mut cones = std::vec![
        SupportedConeT::ZeroConeT(6),
        SupportedConeT::NonnegativeConeT(n_linear)
    ];
    let mut cone_contacts = Vec::new();
    if grasp.friction == FrictionModel::Cone {
        for (j, c) in grasp.contacts.iter().enumerate() {
            if !c.model.is_frictional() {
                continue;
            }
            let off = grasp.offset(j);
            let mu = c.mu.to_f64();
            if let ContactModel::SoftFingerCoupled { torsion } = c.model {
                let torsion = torsion.to_f64();
                // The coupled limit surface: s = (μ f_z, f_x, f_y, (μ/γ) m_z) in a 4-D cone.
                for (r, (col, coef)) in [
                    (off + 2, -mu),
                    (off, -1.0),
                    (off + 1, -1.0),
                    (off + 3, -mu / torsion),
                ]
                .into_iter()
                .enumerate()
                {
                    ai.push(row + r);
                    aj.push(col);
                    av.push(coef);
                }
                b.extend_from_slice(&[0.0; 4]);
                row += 4;
                cones.push(SupportedConeT::SecondOrderConeT(4));
                cone_contacts.push(j);
                continue;
            }
            // s = (μ f_z, f_x, f_y) = −A x  ⇒  A rows −μ e_z, −e_x, −e_y; b = 0.
            for (r, (col, coef)) in [(off + 2, -mu), (off, -1.0), (off + 1, -1.0)]
                .into_iter()
                .enumerate()
            {
                ai.push(row + r);
                aj.push(col);
                av.push(coef);
            }
            b.extend_from_slice(&[0.0, 0.0, 0.0]);
            row += 3;
            cones.push(SupportedConeT::SecondOrderConeT(3));
            cone_contacts.push(j);
        }
    }
    let a = CscMatrix::new_from_triplets(row, m, ai, aj, av);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .tol_infeas_abs(1e-10)
        .tol_infeas_rel(1e-10)
        .max_iter(200)
        .build()
        .expect("valid settings");
    let mut ipm = match DefaultSolver::new(&p, &q, &a, &b, &cones, settings) {
        Ok(s) => s,
        Err(_) => {
            return DistributionOf::unsolved(
                n,
                Status::SolverFailed {
                    reason: SolverFailure::ClarabelSetup,
                },
            )
        }
    };
    ipm.solve();
    let sol = &ipm.solution;
    match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            for (g, x) in ws.g[..m].iter_mut().zip(&sol.x[..m]) {
                *g = T::lit(*x);
            }
            let mut d = DistributionOf::unsolved(n, Status::Optimal);
            ws.distribution(
                problem,
                Status::Optimal,
                sol.iterations as usize,
                false,
                &mut d,
            );
            d
        }
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            // The certificate z: constraints with a non-zero multiplier conflict.
            let z = &sol.z;
            let zmax = z[6..]
                .iter()
                .fold(0.0f64, |a, &v| a.max(v.abs()))
                .max(1e-300);
            let mut conflict = arrayvec::ArrayVec::new();
            for (i, id) in ids.iter().enumerate() {
                if z[6 + i].abs() > 1e-6 * zmax {
                    let _ = conflict.try_push(*id);
                }
            }
            for (k, &j) in cone_contacts.iter().enumerate() {
                let base = 6 + n_linear + 3 * k;
                if z[base].abs() > 1e-6 * zmax {
                    let _ = conflict.try_push(ConstraintId::FrictionCone { contact: j });
                }
            }
            DistributionOf::unsolved(n, Status::Infeasible { conflict })
        }
        SolverStatus::MaxIterations => DistributionOf::unsolved(n, Status::MaxIterations),
        other => DistributionOf::unsolved(
            n,
            Status::SolverFailed {
                reason: SolverFailure::Clarabel(clarabel_status_name(other)),
            },
        ),
    }
}

/// Clarabel's name of a status (its variant name).
fn clarabel_status_name(status: SolverStatus) -> &'static str {
    match status {
        SolverStatus::Unsolved => "Unsolved",
        SolverStatus::Solved => "Solved",
        SolverStatus::PrimalInfeasible => "PrimalInfeasible",
        SolverStatus::DualInfeasible => "DualInfeasible",
        SolverStatus::AlmostSolved => "AlmostSolved",
        SolverStatus::AlmostPrimalInfeasible => "AlmostPrimalInfeasible",
        SolverStatus::AlmostDualInfeasible => "AlmostDualInfeasible",
        SolverStatus::MaxIterations => "MaxIterations",
        SolverStatus::MaxTime => "MaxTime",
        SolverStatus::NumericalError => "NumericalError",
        SolverStatus::InsufficientProgress => "InsufficientProgress",
        SolverStatus::CallbackTerminated => "CallbackTerminated",
    }
}

fn vec_zeros(m: usize) -> Vec<f64> {
    std::vec![0.0; m]
}
