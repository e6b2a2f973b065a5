//! `Method::ActiveSet`: the dual active-set QP ([`crate::qp`]) on the null-space-reduced
//! problem G = G₀ + Z x with the linear (pyramid) friction constraints. The reduced QP
//! ([`ReducedQp`]) is shared with the exact-cone method, which appends cutting planes to it.
use arrayvec::ArrayVec;

use super::{ForceMethod, Outcome, Problem, Workspace};
use crate::error::Error;
use crate::force::problem::{Distribution, NotApplicable, SolverFailure, Status};
use crate::force::verify::most_violated;
use crate::grasp::{FrictionModel, LocalConstraint, MAX_CONTACTS, MAX_UNKNOWNS};
use crate::qp::{QpStatus, QpWorkspace, QP_MAX_CONSTRAINTS};

/// The QP in the null-space coordinates x and the constraints it was built from.
#[derive(Clone)]
pub(crate) struct ReducedQp {
    qp: QpWorkspace,
    /// Q Z (m × nz).
    qz: [[f64; MAX_UNKNOWNS]; MAX_UNKNOWNS],
    /// The reduced Hessian (the QP factorises its copy in place).
    h_saved: [[f64; MAX_UNKNOWNS]; MAX_UNKNOWNS],
    /// The grasp's constraints, in the order of the QP's rows.
    pub(crate) constraints: ArrayVec<LocalConstraint, QP_MAX_CONSTRAINTS>,
}

impl ReducedQp {
    pub(crate) fn new() -> Self {
        ReducedQp {
            qp: QpWorkspace::new(0, 0).expect("an empty problem fits"),
            qz: [[0.0; MAX_UNKNOWNS]; MAX_UNKNOWNS],
            h_saved: [[0.0; MAX_UNKNOWNS]; MAX_UNKNOWNS],
            constraints: ArrayVec::new(),
        }
    }

    /// Forgets the warm-start active set.
    pub(crate) fn clear_warm_start(&mut self) {
        self.qp.clear_warm_start();
    }

    /// The QP workspace, for another method's reduced QP (the paper's with more than one
    /// design variable); its warm start is then cleared.
    pub(crate) fn qp_mut(&mut self) -> &mut QpWorkspace {
        &mut self.qp
    }

    /// Loads the grasp's linear constraints.
    pub(crate) fn load_constraints(&mut self, p: &Problem<'_>) -> Result<(), Error> {
        self.constraints.clear();
        let mut overflow = false;
        p.grasp.for_each_linear_constraint(|c| {
            if self.constraints.try_push(c).is_err() {
                overflow = true;
            }
        });
        if overflow {
            return Err(Error::CapacityExceeded {
                what: "force-distribution constraints",
                limit: QP_MAX_CONSTRAINTS,
            });
        }
        Ok(())
    }

    /// Appends a constraint (a cutting plane).
    pub(crate) fn push_constraint(&mut self, c: LocalConstraint) -> Result<(), Error> {
        self.constraints
            .try_push(c)
            .map_err(|_| Error::CapacityExceeded {
                what: "force-distribution constraints",
                limit: QP_MAX_CONSTRAINTS,
            })
    }
}

/// Builds the reduced QP (Hessian, gradient, all rows) for the loaded constraints and solves it.
pub(crate) fn solve_reduced(
    p: &Problem<'_>,
    ws: &mut Workspace,
    warm: bool,
    out: &mut Distribution,
) -> Result<(), Error> {
    let grasp = p.grasp;
    let m = grasp.unknowns();
    let nz = ws.reduction.nz;
    if nz == 0 {
        ws.g[..m].copy_from_slice(&ws.reduction.g0[..m]);
        let status = match most_violated(grasp, &ws.g[..m], p.settings.tolerance(), p.scale) {
            None => Status::Optimal,
            Some((id, _)) => Status::Infeasible {
                conflict: core::iter::once(id).collect(),
            },
        };
        ws.distribution(p, status, 0, true, out);
        return Ok(());
    }
    let Workspace {
        reduction,
        reduced_qp: rq,
        ..
    } = ws;
    let nc = rq.constraints.len();
    rq.qp.resize(nz, nc)?;
    // Reduced Hessian and gradient: H = Zᵀ Q Z, g = Zᵀ (Q G₀ + p).
    let mut qg0p = [0.0; MAX_UNKNOWNS];
    let qz = &mut rq.qz; // Q Z, m × nz
    for row in qz.iter_mut().take(m) {
        row[..nz].fill(0.0);
    }
    // Each contact's objective block once (it costs Bᵀ J diag(w) Jᵀ B).
    let mut blocks = [(nalgebra::Matrix6::zeros(), nalgebra::Vector6::zeros()); MAX_CONTACTS];
    let mut trace = 0.0;
    for j in 0..grasp.contacts.len() {
        blocks[j] = grasp.objective_block(j);
        trace += (0..grasp.contacts[j].model.dim())
            .map(|k| blocks[j].0[(k, k)])
            .sum::<f64>();
    }
    let reg = p.settings.regularization() * (1.0 + trace / m as f64);
    for j in 0..grasp.contacts.len() {
        let (q, pj) = &blocks[j];
        let off = grasp.offset(j);
        let d = grasp.contacts[j].model.dim();
        for a in 0..d {
            let mut s = pj[a];
            for b in 0..d {
                let qab = q[(a, b)] + if a == b { reg } else { 0.0 };
                s += qab * reduction.g0[off + b];
                for col in 0..nz {
                    qz[off + a][col] += qab * reduction.z[off + b][col];
                }
            }
            qg0p[off + a] = s;
        }
    }
    for r in 0..nz {
        rq.qp.h[r][..nz].fill(0.0);
        rq.qp.g[r] = 0.0;
    }
    for i in 0..m {
        let zi = &reduction.z[i];
        let qzi = &qz[i];
        for r in 0..nz {
            let zir = zi[r];
            let hr = &mut rq.qp.h[r];
            for c in 0..nz {
                hr[c] += zir * qzi[c];
            }
            rq.qp.g[r] += zir * qg0p[i];
        }
    }
    for r in 0..nz {
        rq.h_saved[r][..nz].copy_from_slice(&rq.qp.h[r][..nz]);
    }
    reduce_rows(p, ws, 0);
    run_qp(p, ws, warm, out)
}

/// Reduces constraints `from..` into QP rows: `a·g_j ≤ b` → `(−a Z_j) x ≥ −(b − a·G₀_j)`.
pub(crate) fn reduce_rows(p: &Problem<'_>, ws: &mut Workspace, from: usize) {
    let grasp = p.grasp;
    let Workspace {
        reduction,
        reduced_qp: rq,
        ..
    } = ws;
    let nz = reduction.nz;
    // Offsets and sizes once (offset() is a sum over the contacts before).
    let mut offsets = [0usize; MAX_CONTACTS];
    let mut dims = [0usize; MAX_CONTACTS];
    let mut off = 0;
    for (j, c) in grasp.contacts.iter().enumerate() {
        offsets[j] = off;
        dims[j] = c.model.dim();
        off += dims[j];
    }
    let constraints = &rq.constraints[from.min(rq.constraints.len())..];
    let rows = &mut rq.qp.c[from..from + constraints.len()];
    let bounds = &mut rq.qp.b[from..from + constraints.len()];
    for ((con, row), bound) in constraints.iter().zip(rows).zip(bounds) {
        let (off, d) = (offsets[con.contact], dims[con.contact]);
        let row = &mut row[..nz];
        row.fill(0.0);
        let mut ag0 = 0.0;
        for (k, &a) in con.coeffs[..d].iter().enumerate() {
            if a != 0.0 {
                for (r, &z) in row.iter_mut().zip(&reduction.z[off + k][..nz]) {
                    *r -= a * z;
                }
                ag0 += a * reduction.g0[off + k];
            }
        }
        *bound = -(con.bound - ag0);
    }
}

/// Continues the last QP with the constraints appended since.
pub(crate) fn resume_qp(
    p: &Problem<'_>,
    ws: &mut Workspace,
    out: &mut Distribution,
) -> Result<(), Error> {
    let rq = &mut ws.reduced_qp;
    let status = rq.qp.resume(rq.constraints.len());
    qp_outcome(p, ws, status, out);
    Ok(())
}

/// Solves the reduced QP whose Hessian is in `h_saved` and rows in `qp.c`, `qp.b`.
fn run_qp(
    p: &Problem<'_>,
    ws: &mut Workspace,
    warm: bool,
    out: &mut Distribution,
) -> Result<(), Error> {
    let nz = ws.reduction.nz;
    let rq = &mut ws.reduced_qp;
    rq.qp.resize(nz, rq.constraints.len())?;
    for r in 0..nz {
        rq.qp.h[r][..nz].copy_from_slice(&rq.h_saved[r][..nz]);
    }
    let status = rq.qp.solve(warm);
    qp_outcome(p, ws, status, out);
    Ok(())
}

fn qp_outcome(p: &Problem<'_>, ws: &mut Workspace, status: QpStatus, out: &mut Distribution) {
    let m = p.grasp.unknowns();
    let nz = ws.reduction.nz;
    let rq = &ws.reduced_qp;
    for i in 0..m {
        ws.g[i] = ws.reduction.g0[i]
            + (0..nz)
                .map(|k| ws.reduction.z[i][k] * rq.qp.x[k])
                .sum::<f64>();
    }
    let iterations = rq.qp.iterations;
    let status = match status {
        QpStatus::Optimal => Status::Optimal,
        QpStatus::Infeasible => Status::Infeasible {
            conflict: rq
                .qp
                .conflict()
                .iter()
                .take(16)
                .map(|&i| rq.constraints[i].id)
                .collect(),
        },
        QpStatus::MaxIterations => Status::MaxIterations,
        QpStatus::NotConvex => Status::SolverFailed {
            reason: SolverFailure::HessianNotPositiveDefinite,
        },
    };
    ws.distribution(p, status, iterations, true, out);
}

/// The active-set method on the pyramid.
pub(crate) struct ActiveSet;

impl ForceMethod for ActiveSet {
    fn solve(&mut self, p: &Problem<'_>, ws: &mut Workspace, out: &mut Distribution) -> Outcome {
        let n = p.grasp.contacts.len();
        if p.grasp.friction == FrictionModel::Cone {
            out.reset(
                n,
                Status::NotApplicable(NotApplicable::ConeNeedsConicSolver),
            );
            return Ok(());
        }
        if let Err(status) = ws.reduce(p) {
            out.reset(n, status);
            return Ok(());
        }
        ws.reduced_qp.load_constraints(p)?;
        solve_reduced(p, ws, p.settings.warm_start(), out)
    }
}
