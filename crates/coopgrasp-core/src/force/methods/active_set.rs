//! `Method::ActiveSet`: the dual active-set QP ([`crate::qp`]) on the null-space-reduced
//! problem G = G₀ + Z x with the linear (pyramid) friction constraints. The reduced QP
//! ([`ReducedQp`]) is shared with the exact-cone method, which appends cutting planes to it.
//!
//! Set-up and solve are split: the constraint list, the reduced Hessian H = Zᵀ Q Z and the
//! reduced rows −a·Z depend on the geometry and the robot state only, so they are built once
//! per robot state ([`ReducedQp::prepared`]); per wrench only the gradient Zᵀ(Q G₀ + p), the
//! bounds −(b − a·G₀) and the QP itself are computed. Both paths do the same arithmetic in the
//! same order, so a prepared solve is bit-identical to a fresh one. A new robot state
//! refreshes the torque rows; H, and the QP's factor of it, only where the objective follows
//! the robot state ([`GraspOf::objective_follows_robot_state`]; with Q = I they are kept).
use arrayvec::ArrayVec;

use super::{ForceMethod, Outcome, Problem, Workspace};
use crate::error::Error;
use crate::force::problem::{DistributionOf, NotApplicable, SolverFailure, Status};
use crate::force::terms::ContactTerms;
use crate::force::verify::most_violated;
use crate::grasp::{ConstraintId, FrictionModel, GraspOf, LocalConstraint};
use crate::options::Method;
use crate::qp::{QpStatus, QpWorkspaceOf};
use crate::scalar::Real;

/// The QP in the null-space coordinates x and the constraints it was built from.
#[derive(Clone)]
pub(crate) struct ReducedQp<const U: usize, const R: usize, T: Real> {
    qp: QpWorkspaceOf<U, R, T>,
    /// Q Z (m × nz).
    qz: [[T; U]; U],
    /// The reduced Hessian's lower triangle (the QP's Cholesky reads no other entry, and
    /// factorises its copy in place); the entries above the diagonal are zero.
    h_saved: [[T; U]; U],
    /// The grasp's constraints, in the order of the QP's rows.
    pub(crate) constraints: ArrayVec<LocalConstraint<T>, R>,
    /// The method whose constraints, Hessian and rows (the first `prepared_len` of them) are
    /// built for the current robot state; `None` when they must be rebuilt.
    pub(crate) prepared: Option<Method>,
    /// Constraints that belong to the prepared problem (later ones are a solve's cutting planes).
    pub(crate) prepared_len: usize,
    /// Whether the robot state changed since the prepared problem was built: its torque rows
    /// must be refreshed, and its Hessian where the objective follows the robot state (the
    /// friction, unilateral and torsion rows stay).
    pub(crate) robot_rows_stale: bool,
    /// The reduced gradient of the last wrench (`qp.g` is overwritten by a curved solve).
    g_saved: [T; U],
    /// The regularisation added to Q's diagonal when H was built.
    reg: T,
    /// The QP's factor of H (`h_saved`), while H is unchanged ([`QpWorkspaceOf::factor`]).
    factor: Option<u64>,
    /// The exact cone's cutting planes active at the last solution, `(contact, [ux, uy])`:
    /// with warm start the next solve begins with them (a tangent plane of a cone is valid for
    /// every wrench, so the outer approximation stays outer); cleared with the warm start.
    pub(crate) warm_cuts: ArrayVec<(usize, [T; 2]), MAX_WARM_CUTS>,
}

/// Most cutting planes carried from one exact-cone solve to the next.
pub(crate) const MAX_WARM_CUTS: usize = 16;

impl<const U: usize, const R: usize, T: Real> ReducedQp<U, R, T> {
    pub(crate) const fn new() -> Self {
        ReducedQp {
            qp: QpWorkspaceOf::empty(),
            qz: [[T::ZERO; U]; U],
            h_saved: [[T::ZERO; U]; U],
            g_saved: [T::ZERO; U],
            constraints: ArrayVec::new_const(),
            prepared: None,
            prepared_len: 0,
            robot_rows_stale: false,
            reg: T::ZERO,
            factor: None,
            warm_cuts: ArrayVec::new_const(),
        }
    }

    /// Marks the prepared problem stale (another grasp, other settings): rebuilt whole.
    pub(crate) fn invalidate(&mut self) {
        self.prepared = None;
    }

    /// Marks the prepared problem's torque rows and Hessian stale (a new robot state).
    pub(crate) fn invalidate_robot_state(&mut self) {
        self.robot_rows_stale = true;
    }

    /// Recomputes the listed torque-limit constraints from the current torque maps.
    pub(crate) fn refresh_torque_constraints<const C: usize, const D: usize>(
        &mut self,
        grasp: &GraspOf<C, D, T>,
        terms: &ContactTerms<C, D, T>,
    ) {
        for c in self.constraints.iter_mut() {
            if let ConstraintId::Torque {
                contact,
                joint,
                upper,
            } = c.id
            {
                if let Some(robot) = grasp.robots[contact].as_ref() {
                    *c = GraspOf::<C, D, T>::torque_constraint(
                        contact,
                        robot,
                        joint,
                        upper,
                        &terms.maps[contact],
                    );
                }
            }
        }
    }

    /// Marks the constraints loaded so far, with the Hessian and rows built from them, as the
    /// prepared problem of `method`.
    pub(crate) fn mark_prepared(&mut self, method: Method) {
        self.warm_cuts.clear();
        self.prepared = Some(method);
        self.prepared_len = self.constraints.len();
        self.robot_rows_stale = false;
    }

    /// Whether `method`'s problem is prepared; if so, drops a previous solve's cutting planes.
    pub(crate) fn take_prepared(&mut self, method: Method) -> bool {
        if self.prepared == Some(method) {
            self.constraints.truncate(self.prepared_len);
            true
        } else {
            false
        }
    }

    /// Forgets the warm-start active set (and the exact cone's carried cuts).
    pub(crate) fn clear_warm_start(&mut self) {
        self.qp.clear_warm_start();
        self.warm_cuts.clear();
    }

    /// A cutting plane of `contact` from constraint `first_cut` on that is inactive at the last
    /// QP solution, if any (its slot can take a new cut before a solve from scratch).
    pub(crate) fn inactive_cut(&self, contact: usize, first_cut: usize) -> Option<usize> {
        let active = self.qp.active_set();
        (first_cut..self.constraints.len()).find(|&i| {
            matches!(self.constraints[i].id, ConstraintId::Friction { contact: c, .. } if c == contact)
                && !active.contains(&i)
        })
    }

    /// The active cutting plane of `contact` with the smallest multiplier at the last QP
    /// solution, if any.
    pub(crate) fn weakest_active_cut(&self, contact: usize) -> Option<usize> {
        let mut best: Option<(usize, T)> = None;
        for &i in self.qp.active_set() {
            let Some(con) = self.constraints.get(i) else {
                continue;
            };
            if matches!(con.id, ConstraintId::Friction { contact: c, .. } if c == contact) {
                let l = self.qp.lambda[i];
                if best.map_or(true, |(_, b)| l < b) {
                    best = Some((i, l));
                }
            }
        }
        best.map(|(i, _)| i)
    }

    /// The warm start tries constraint `new` in the place of `old`.
    pub(crate) fn substitute_warm_start(&mut self, old: usize, new: usize) {
        self.qp.substitute_warm_start(old, new);
    }

    /// Keeps the cutting planes (constraints from `first_cut` on) active at the last QP
    /// solution as the next warm solve's `warm_cuts` (at most [`MAX_WARM_CUTS`]).
    pub(crate) fn keep_active_cuts(&mut self, first_cut: usize) {
        self.warm_cuts.clear();
        let mut kept: ArrayVec<usize, MAX_WARM_CUTS> = ArrayVec::new();
        for &i in self.qp.active_set() {
            let Some(c) = self.constraints.get(i).filter(|_| i >= first_cut) else {
                continue;
            };
            if self
                .warm_cuts
                .try_push((c.contact, [c.coeffs[0], c.coeffs[1]]))
                .is_err()
            {
                break;
            }
            kept.push(i);
        }
        // The next solve appends the kept cuts after the prepared rows, in this order: the QP's
        // warm start follows them there (and drops the cuts not kept), so that it begins from
        // this solution's active set instead of from scratch.
        self.qp.renumber_warm_start(first_cut + kept.len(), |i| {
            if i < first_cut {
                Some(i)
            } else {
                kept.iter().position(|&k| k == i).map(|k| first_cut + k)
            }
        });
    }

    /// The QP workspace, for another method's reduced QP (the paper's with more than one
    /// design variable); its warm start is then cleared.
    pub(crate) fn qp_mut(&mut self) -> &mut QpWorkspaceOf<U, R, T> {
        &mut self.qp
    }

    /// Loads the grasp's linear constraints.
    pub(crate) fn load_constraints<const C: usize, const D: usize>(
        &mut self,
        p: &Problem<'_, C, D, T>,
    ) -> Result<(), Error> {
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
                limit: R,
            });
        }
        Ok(())
    }

    /// Appends a constraint (a cutting plane).
    pub(crate) fn push_constraint(&mut self, c: LocalConstraint<T>) -> Result<(), Error> {
        self.constraints
            .try_push(c)
            .map_err(|_| Error::CapacityExceeded {
                what: "force-distribution constraints",
                limit: R,
            })
    }
}

/// The wrench-independent part of the reduced QP: H = Zᵀ (Q + reg I) Z and the rows −a·Z of
/// every loaded constraint (for `nz > 0`).
pub(crate) fn prepare_reduced<
    const C: usize,
    const D: usize,
    const U: usize,
    const R: usize,
    T: Real,
>(
    p: &Problem<'_, C, D, T>,
    ws: &mut Workspace<C, D, U, R, T>,
) -> Result<(), Error> {
    prepare_hessian(p, ws)?;
    reduce_row_coefficients(p, ws, 0, usize::MAX, |_| true);
    Ok(())
}

/// Whether `method`'s reduced problem is prepared, after bringing it to the current robot
/// state if that changed (torque constraints, their rows and H recomputed; the other rows
/// kept); false when it must be built.
pub(crate) fn reuse_prepared<
    const C: usize,
    const D: usize,
    const U: usize,
    const R: usize,
    T: Real,
>(
    p: &Problem<'_, C, D, T>,
    ws: &mut Workspace<C, D, U, R, T>,
    method: Method,
) -> Result<bool, Error> {
    if !ws.reduced_qp.take_prepared(method) {
        return Ok(false);
    }
    if ws.reduced_qp.robot_rows_stale {
        ws.reduced_qp.refresh_torque_constraints(p.grasp, &ws.terms);
        if ws.reduction.nz > 0 {
            // With a state-independent objective, H = Zᵀ(Q + reg I)Z is the prepared one, bit
            // for bit, and so is the QP's factor of it: both are kept.
            if p.grasp.objective_follows_robot_state() {
                prepare_hessian(p, ws)?;
            }
            reduce_row_coefficients(p, ws, 0, usize::MAX, |c| {
                matches!(c.id, ConstraintId::Torque { .. })
            });
        }
        ws.reduced_qp.robot_rows_stale = false;
    }
    Ok(true)
}

/// H = Zᵀ (Q + reg I) Z (and Q Z), for `nz > 0`.
fn prepare_hessian<const C: usize, const D: usize, const U: usize, const R: usize, T: Real>(
    p: &Problem<'_, C, D, T>,
    ws: &mut Workspace<C, D, U, R, T>,
) -> Result<(), Error> {
    let grasp = p.grasp;
    let m = grasp.unknowns();
    let nz = ws.reduction.nz;
    let Workspace {
        reduction,
        reduced_qp: rq,
        terms,
        ..
    } = ws;
    let nc = rq.constraints.len();
    rq.qp.resize(nz, nc)?;
    let qz = &mut rq.qz; // Q Z, m × nz
    for row in qz.iter_mut().take(m) {
        row[..nz].fill(T::ZERO);
    }
    let mut trace = T::ZERO;
    for j in 0..grasp.contacts.len() {
        trace += (0..grasp.contacts[j].model.dim())
            .map(|k| terms.blocks[j].0[(k, k)])
            .sum::<T>();
    }
    let reg = p.settings.regularization() * (T::ONE + trace / T::lit(m as f64));
    rq.reg = reg;
    rq.factor = None;
    for j in 0..grasp.contacts.len() {
        let q = &terms.blocks[j].0;
        let off = grasp.offset(j);
        let d = grasp.contacts[j].model.dim();
        for a in 0..d {
            for b in 0..d {
                let qab = q[(a, b)] + if a == b { reg } else { T::ZERO };
                for col in 0..nz {
                    qz[off + a][col] += qab * reduction.z[off + b][col];
                }
            }
        }
    }
    for r in 0..nz {
        rq.h_saved[r][..nz].fill(T::ZERO);
    }
    // The lower triangle only: the QP's Cholesky reads nothing above the diagonal (the
    // entries it reads have the same bits as the full product's).
    for i in 0..m {
        let zi = &reduction.z[i];
        let qzi = &qz[i];
        for r in 0..nz {
            let zir = zi[r];
            let hr = &mut rq.h_saved[r];
            for c in 0..=r {
                hr[c] += zir * qzi[c];
            }
        }
    }
    Ok(())
}

/// Solves the reduced QP prepared by [`prepare_reduced`] for the current G₀ (the gradient and
/// the bounds are the only wrench-dependent parts).
pub(crate) fn solve_prepared<
    const C: usize,
    const D: usize,
    const U: usize,
    const R: usize,
    T: Real,
>(
    p: &Problem<'_, C, D, T>,
    ws: &mut Workspace<C, D, U, R, T>,
    warm: bool,
    out: &mut DistributionOf<C, D, T>,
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
        terms,
        ..
    } = ws;
    // Gradient g = Zᵀ (Q G₀ + p), Q with the Hessian's regularisation.
    let reg = rq.reg;
    let mut qg0p = [T::ZERO; U];
    for j in 0..grasp.contacts.len() {
        let (q, pj) = &terms.blocks[j];
        let off = grasp.offset(j);
        let d = grasp.contacts[j].model.dim();
        for a in 0..d {
            let mut s = pj[a];
            for b in 0..d {
                let qab = q[(a, b)] + if a == b { reg } else { T::ZERO };
                s += qab * reduction.g0[off + b];
            }
            qg0p[off + a] = s;
        }
    }
    rq.qp.g[..nz].fill(T::ZERO);
    for i in 0..m {
        let zi = &reduction.z[i];
        for r in 0..nz {
            rq.qp.g[r] += zi[r] * qg0p[i];
        }
    }
    rq.g_saved[..nz].copy_from_slice(&rq.qp.g[..nz]);
    reduce_bounds(p, ws, 0, usize::MAX);
    run_qp(p, ws, warm, out)
}

/// Reduces constraints `from..to` (`to` capped at their number) into QP rows:
/// `a·g_j ≤ b` → `(−a Z_j) x ≥ −(b − a·G₀_j)`.
pub(crate) fn reduce_rows<
    const C: usize,
    const D: usize,
    const U: usize,
    const R: usize,
    T: Real,
>(
    p: &Problem<'_, C, D, T>,
    ws: &mut Workspace<C, D, U, R, T>,
    from: usize,
    to: usize,
) {
    reduce_row_coefficients(p, ws, from, to, |_| true);
    reduce_bounds(p, ws, from, to);
}

/// The rows `−a Z_j` of constraints `from..to` (`to` capped at their number) that `which`
/// selects (independent of the wrench).
fn reduce_row_coefficients<
    const C: usize,
    const D: usize,
    const U: usize,
    const R: usize,
    T: Real,
>(
    p: &Problem<'_, C, D, T>,
    ws: &mut Workspace<C, D, U, R, T>,
    from: usize,
    to: usize,
    which: impl Fn(&LocalConstraint<T>) -> bool,
) {
    let (offsets, dims) = p.grasp.offsets_and_dims();
    let Workspace {
        reduction,
        reduced_qp: rq,
        ..
    } = ws;
    let nz = reduction.nz;
    let len = rq.constraints.len();
    let constraints = &rq.constraints[from.min(len)..to.min(len)];
    // The row last written, for its negated twin.
    let mut row = [T::ZERO; U];
    for i in 0..constraints.len() {
        let con = &constraints[i];
        if !which(con) {
            continue;
        }
        if i > 0 && negates(&constraints[i - 1], con) && which(&constraints[i - 1]) {
            // A torque limit's lower row is its upper row negated: the same bits as the sum
            // with the negated coefficients (rounding is symmetric), for half the work.
            let mut negated = [T::ZERO; U];
            for (r, &u) in negated[..nz].iter_mut().zip(&row[..nz]) {
                *r = -u;
            }
            rq.qp.set_normal(from + i, &negated[..nz]);
            continue;
        }
        let (off, d) = (offsets[con.contact], dims[con.contact]);
        row[..nz].fill(T::ZERO);
        for (k, &a) in con.coeffs[..d].iter().enumerate() {
            if a != T::ZERO {
                for (r, &z) in row[..nz].iter_mut().zip(&reduction.z[off + k][..nz]) {
                    *r -= a * z;
                }
            }
        }
        rq.qp.set_normal(from + i, &row[..nz]);
    }
}

/// Whether `lower` is the lower torque limit of the joint whose upper limit is `upper` (its
/// coefficients are the upper's negated, as [`GraspOf::torque_constraint`] builds them).
fn negates<T: Real>(upper: &LocalConstraint<T>, lower: &LocalConstraint<T>) -> bool {
    match (upper.id, lower.id) {
        (
            ConstraintId::Torque {
                contact: a,
                joint: ja,
                upper: true,
            },
            ConstraintId::Torque {
                contact: b,
                joint: jb,
                upper: false,
            },
        ) => a == b && ja == jb,
        _ => false,
    }
}

/// The bounds `−(b − a·G₀_j)` of constraints `from..to` (`to` capped at their number; they
/// follow the wrench through G₀).
fn reduce_bounds<const C: usize, const D: usize, const U: usize, const R: usize, T: Real>(
    p: &Problem<'_, C, D, T>,
    ws: &mut Workspace<C, D, U, R, T>,
    from: usize,
    to: usize,
) {
    let (offsets, dims) = p.grasp.offsets_and_dims();
    let Workspace {
        reduction,
        reduced_qp: rq,
        ..
    } = ws;
    let len = rq.constraints.len();
    let constraints = &rq.constraints[from.min(len)..to.min(len)];
    let bounds = &mut rq.qp.b[from..from + constraints.len()];
    for (con, bound) in constraints.iter().zip(bounds) {
        let (off, d) = (offsets[con.contact], dims[con.contact]);
        // Every term, zeros included, without a branch per coefficient (the zero pattern is
        // unpredictable): bit-identical to summing only the non-zero ones, since G₀ is finite
        // and adding ±0 to a sum that starts at +0 changes nothing.
        let ag0 = con.coeffs[..d]
            .iter()
            .zip(&reduction.g0[off..off + d])
            .fold(T::ZERO, |sum, (a, g0)| sum + *a * *g0);
        *bound = -(con.bound - ag0);
    }
}

/// Continues the last QP with the constraints appended since.
pub(crate) fn resume_qp<const C: usize, const D: usize, const U: usize, const R: usize, T: Real>(
    p: &Problem<'_, C, D, T>,
    ws: &mut Workspace<C, D, U, R, T>,
    out: &mut DistributionOf<C, D, T>,
) -> Result<(), Error> {
    let rq = &mut ws.reduced_qp;
    let status = rq.qp.resume(rq.constraints.len());
    qp_outcome(p, ws, status, out);
    Ok(())
}

/// The curvature of one exact friction cone at the current solution, for
/// [`solve_curved`]: the Lagrangian Hessian of `|f_t| − μ f_z ≤ 0` is `ν v vᵀ / |f_t|` in the
/// contact's tangential components, `v` the unit tangent normal to `f_t` and `ν` the cone's
/// multiplier.
#[derive(Clone, Copy)]
pub(crate) struct ConeCurvature<T> {
    pub(crate) contact: usize,
    /// `ν / |f_t|`.
    pub(crate) weight: T,
    /// `v`, the unit tangential direction normal to `f_t`.
    pub(crate) normal: [T; 2],
}

/// The sum of the multipliers of the active cutting planes (friction constraints) of each
/// contact at the last QP solution, into `nu[contact]` (zero for contacts with none).
pub(crate) fn cone_multipliers<
    const C: usize,
    const D: usize,
    const U: usize,
    const R: usize,
    T: Real,
>(
    ws: &Workspace<C, D, U, R, T>,
    nu: &mut [T],
) {
    nu.fill(T::ZERO);
    let rq = &ws.reduced_qp;
    for &i in rq.qp.active_set() {
        if let Some(ConstraintId::Friction { contact, .. }) = rq.constraints.get(i).map(|c| c.id) {
            nu[contact] += rq.qp.lambda[i];
        }
    }
}

/// One sequential-QP step of the exact cone: the reduced QP with its rows as they are and the
/// objective's Hessian augmented by the cones' curvature `K = Σ w wᵀ ν/|f_t|`
/// (`w = Z_jᵀ v`), expanded at the current solution x_k (`g − K x_k`), warm started from the
/// current active set. At a fixed point (x = x_k) its optimality conditions are the exact
/// problem's; near one it converges quadratically where the cutting planes halve an angle per
/// round. The kept factor of H is replaced (the next plain solve factorises H again).
pub(crate) fn solve_curved<
    const C: usize,
    const D: usize,
    const U: usize,
    const R: usize,
    T: Real,
>(
    p: &Problem<'_, C, D, T>,
    ws: &mut Workspace<C, D, U, R, T>,
    cones: &[ConeCurvature<T>],
    out: &mut DistributionOf<C, D, T>,
) -> Result<(), Error> {
    let nz = ws.reduction.nz;
    let Workspace {
        reduction,
        reduced_qp: rq,
        ..
    } = ws;
    rq.qp.resize(nz, rq.constraints.len())?;
    for r in 0..nz {
        rq.qp.h[r][..=r].copy_from_slice(&rq.h_saved[r][..=r]);
    }
    let mut g = [T::ZERO; U];
    g[..nz].copy_from_slice(&rq.g_saved[..nz]);
    for cone in cones {
        let off = p.grasp.offset(cone.contact);
        let [vx, vy] = cone.normal;
        let mut w = [T::ZERO; U];
        for (r, wr) in w[..nz].iter_mut().enumerate() {
            *wr = vx * reduction.z[off][r] + vy * reduction.z[off + 1][r];
        }
        let wx = w[..nz]
            .iter()
            .zip(&rq.qp.x[..nz])
            .map(|(a, b)| *a * *b)
            .sum::<T>();
        for r in 0..nz {
            let wr = w[r] * cone.weight;
            g[r] -= wr * wx;
            let hr = &mut rq.qp.h[r];
            for c in 0..=r {
                hr[c] += wr * w[c];
            }
        }
    }
    rq.qp.g[..nz].copy_from_slice(&g[..nz]);
    rq.factor = None;
    let status = rq.qp.solve(true);
    qp_outcome(p, ws, status, out);
    Ok(())
}

/// The reduced QP with its unmodified Hessian and gradient (after [`solve_curved`]), warm
/// started from the current active set; H's factor is kept again for the next solve.
pub(crate) fn solve_plain_warm<
    const C: usize,
    const D: usize,
    const U: usize,
    const R: usize,
    T: Real,
>(
    p: &Problem<'_, C, D, T>,
    ws: &mut Workspace<C, D, U, R, T>,
    out: &mut DistributionOf<C, D, T>,
) -> Result<(), Error> {
    let nz = ws.reduction.nz;
    let rq = &mut ws.reduced_qp;
    rq.qp.g[..nz].copy_from_slice(&rq.g_saved[..nz]);
    run_qp(p, ws, true, out)
}

/// Solves the reduced QP whose Hessian is in `h_saved` and rows in `qp`'s normals and `qp.b`.
fn run_qp<const C: usize, const D: usize, const U: usize, const R: usize, T: Real>(
    p: &Problem<'_, C, D, T>,
    ws: &mut Workspace<C, D, U, R, T>,
    warm: bool,
    out: &mut DistributionOf<C, D, T>,
) -> Result<(), Error> {
    let nz = ws.reduction.nz;
    let rq = &mut ws.reduced_qp;
    rq.qp.resize(nz, rq.constraints.len())?;
    // H is factorised once per Hessian (the same bits as factorising it anew each solve).
    let reused = rq.factor.and_then(|f| rq.qp.solve_with_factor(f, warm));
    let status = match reused {
        Some(status) => status,
        None => {
            for r in 0..nz {
                rq.qp.h[r][..nz].copy_from_slice(&rq.h_saved[r][..nz]);
            }
            let status = rq.qp.solve(warm);
            rq.factor = (status != QpStatus::NotConvex).then(|| rq.qp.factor());
            status
        }
    };
    qp_outcome(p, ws, status, out);
    Ok(())
}

fn qp_outcome<const C: usize, const D: usize, const U: usize, const R: usize, T: Real>(
    p: &Problem<'_, C, D, T>,
    ws: &mut Workspace<C, D, U, R, T>,
    status: QpStatus,
    out: &mut DistributionOf<C, D, T>,
) {
    let m = p.grasp.unknowns();
    let nz = ws.reduction.nz;
    let rq = &ws.reduced_qp;
    for i in 0..m {
        ws.g[i] = ws.reduction.g0[i]
            + (0..nz)
                .map(|k| ws.reduction.z[i][k] * rq.qp.x[k])
                .sum::<T>();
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

impl<const C: usize, const D: usize, const U: usize, const R: usize> ForceMethod<C, D, U, R>
    for ActiveSet
{
    fn solve<T: Real>(
        &mut self,
        p: &Problem<'_, C, D, T>,
        ws: &mut Workspace<C, D, U, R, T>,
        out: &mut DistributionOf<C, D, T>,
    ) -> Outcome {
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
        if !reuse_prepared(p, ws, Method::ActiveSet)? {
            ws.reduced_qp.load_constraints(p)?;
            if ws.reduction.nz > 0 {
                prepare_reduced(p, ws)?;
            }
            ws.reduced_qp.mark_prepared(Method::ActiveSet);
        }
        solve_prepared(p, ws, p.settings.warm_start(), out)
    }
}
