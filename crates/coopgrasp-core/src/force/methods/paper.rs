//! `Method::Paper`: the seed paper's force-distribution method (§3.2–4), implemented as published where it is
//! valid:
//!
//! 1. global ratio `k_xz = F_X / F_Z` and `f_x,j = k_xz f_z,j` for every contact (eq. 14);
//! 2. the y friction bound `|f_y,j| ≤ μ* f_z,j` with `μ* = √(μ² − k_xz²)` (eq. 15, read as an
//!    absolute value like eq. 13) — together with (1) this implies the exact cone (eq. 10);
//! 3. Gauss elimination of the equalities (eqs. 16–26): with (1) substituted, the unknowns are
//!    (f_y, f_z) per contact and the equilibrium leaves 5 independent equations (the x-force
//!    equation is implied), so three contacts leave one design variable x (eq. 26);
//! 4. the closed-form minimum of `a₀x² + a₁x + a₂` on `[b₁, b₂]` (eqs. 27–29), where the
//!    interval comes from eq. 28 (friction, unilateral contact, torque limits).
//!
//! Generalised: other contact counts leave 0 or more design variables; 0 is checked for
//! consistency, more than one is solved by the dual active-set QP on the same reduced problem.
//! Premises (F_Z > 0, |k_xz| < μ, point contacts with normals along the object z axis, a
//! non-empty interval) are checked and a failed one is reported as `NotApplicable`; forces
//! breaking a constraint are never returned.
use super::active_set::ReducedQp;
use super::{ForceMethod, Outcome, Problem, Workspace};
use crate::error::Error;
use crate::force::problem::{DistributionOf, NotApplicable, SolverFailure, Status};
use crate::force::terms::ContactTerms;
use crate::force::verify::{most_violated, most_violated_among};
use crate::grasp::ContactModel;
use crate::linalg;
use crate::math;
use crate::options::Method;
use crate::qp::QpStatus;
use crate::scalar::Real;

/// The paper's method.
pub(crate) struct Paper;

impl<const C: usize, const D: usize, const U: usize, const R: usize> ForceMethod<C, D, U, R>
    for Paper
{
    fn solve<T: Real>(
        &mut self,
        p: &Problem<'_, C, D, T>,
        ws: &mut Workspace<C, D, U, R, T>,
        out: &mut DistributionOf<C, D, T>,
    ) -> Outcome {
        let n = p.grasp.contacts.len();
        let Workspace {
            paper,
            reduced_qp,
            terms,
            g,
            ..
        } = ws;
        match solve(p, paper, reduced_qp, terms, g)? {
            Ok(iterations) => ws.distribution(p, Status::Optimal, iterations, false, out),
            Err(r) => out.reset(n, r),
        }
        Ok(())
    }
}

/// The reduction's buffers, kept between calls (zeroing them each call cost a seventh of a
/// 3-contact solve; the QR writes every entry it reads).
#[derive(Clone)]
pub(crate) struct Scratch<const U: usize, T: Real> {
    et: [[T; 6]; U],
    z: [[T; U]; U],
    u0: [T; U],
}

impl<const U: usize, T: Real> Scratch<U, T> {
    pub(crate) const fn new() -> Self {
        Scratch {
            et: [[T::ZERO; 6]; U],
            z: [[T::ZERO; U]; U],
            u0: [T::ZERO; U],
        }
    }
}

/// Fills `g_out` and returns the iterations, or the status of a method that does not apply.
/// `reduced` holds the grasp's constraint list (for the verification) and the QP workspace (the
/// workspace's, not one on the stack) used when more than one design variable is left; `terms`
/// the torque maps and objective blocks.
fn solve<const C: usize, const D: usize, const U: usize, const R: usize, T: Real>(
    problem: &Problem<'_, C, D, T>,
    scratch: &mut Scratch<U, T>,
    reduced: &mut ReducedQp<U, R, T>,
    terms: &ContactTerms<C, D, T>,
    g_out: &mut [T; U],
) -> Result<Result<usize, Status<T>>, Error> {
    let (grasp, wrench) = (problem.grasp, problem.wrench);
    let not_applicable = |r: NotApplicable<T>| Ok(Err(Status::NotApplicable(r)));
    let n = grasp.contacts.len();
    if n < 2 {
        return not_applicable(NotApplicable::ContactCount {
            expected: 3,
            got: n,
        });
    }
    for (j, c) in grasp.contacts.iter().enumerate() {
        if c.model != ContactModel::Point {
            return not_applicable(NotApplicable::ContactModel { contact: j });
        }
        if (c.rotation.column(2) - nalgebra::Vector3::z()).norm() > T::tol(1e-9, 1e-4) {
            return not_applicable(NotApplicable::NormalNotVertical { contact: j });
        }
    }
    let (fx, fy, fz) = (wrench[0], wrench[1], wrench[2]);
    if !(fz > T::ZERO) {
        return not_applicable(NotApplicable::NonPositiveVerticalForce { fz });
    }
    let k = fx / fz;
    let mut mu_star = [T::ZERO; C];
    for (j, c) in grasp.contacts.iter().enumerate() {
        if math::abs(k) >= c.mu {
            return not_applicable(NotApplicable::RatioExceedsFriction { ratio: k, mu: c.mu });
        }
        mu_star[j] = math::sqrt(c.mu * c.mu - k * k);
    }
    // Unknowns u = (f_y,1, f_z,1, …) in the common frame; f = T u with f_x = k f_z.
    // Contact frames may be rotated about z: the common-frame force maps to the contact frame by Rᵀ.
    let m = 2 * n;
    // Equations (rows): Σf_y = F_Y, Σf_z = F_Z, Σ p × f = M.
    let Scratch { et, z, u0 } = scratch;
    for (j, c) in grasp.contacts.iter().enumerate() {
        let p = c.position;
        // f = (k f_z, f_y, f_z); columns for f_y and f_z of [F_y; F_z; M]:
        // p × e_y = (−p_z, 0, p_x), p × (k e_x + e_z) = k (0, p_z, −p_y) + (p_y, −p_x, 0)
        let col_y = [T::ONE, T::ZERO, -p.z, T::ZERO, p.x];
        let col_z = [T::ZERO, T::ONE, p.y, k * p.z - p.x, -k * p.y];
        for r in 0..5 {
            et[2 * j][r] = col_y[r];
            et[2 * j + 1][r] = col_z[r];
        }
        et[2 * j][5] = T::ZERO;
        et[2 * j + 1][5] = T::ZERO;
    }
    let rhs = [fy, fz, wrench[3], wrench[4], wrench[5], T::ZERO];
    // The wrench changes k, so nothing of this reduction is reused. Three contacts (the
    // paper's case: 5 equations, 6 unknowns) by Gauss–Jordan elimination, a few hundred flops;
    // other counts, or a rank below 5, by the orthonormal QR reduction (no pseudo-inverse).
    let line = if m == 6 {
        line_of_solutions(et, &rhs)
    } else {
        None
    };
    let nz = match line {
        Some((particular, direction)) => {
            u0[..6].copy_from_slice(&particular);
            for (i, row) in z.iter_mut().take(6).enumerate() {
                row[0] = direction[i];
            }
            1
        }
        None => match linalg::null_space_qr(et, m, 5, &rhs, z, u0, None) {
            Ok(e) => e.nullity,
            Err(f) => {
                return Ok(Err(Status::SolverFailed {
                    reason: SolverFailure::ReductionNotPositiveDefinite { index: f.index },
                }))
            }
        },
    };
    let to_g = |u: &[T], g: &mut [T; U]| {
        for (j, c) in grasp.contacts.iter().enumerate() {
            let f = nalgebra::Vector3::new(k * u[2 * j + 1], u[2 * j], u[2 * j + 1]);
            let fc = c.rotation.transpose() * f;
            g[3 * j..3 * j + 3].copy_from_slice(fc.as_slice());
        }
    };
    let mut g = [T::ZERO; U];
    to_g(&u0[..], &mut g);
    let (scale, tolerance) = (problem.scale, problem.settings.tolerance());
    let missing = wrench - grasp.wrench_of(&g[..3 * n]);
    if missing.norm() > tolerance * scale {
        // The substitution f_x = k f_z removed the freedom this wrench needs (or the grasp
        // cannot produce it at all).
        return not_applicable(NotApplicable::SingularReduction);
    }
    // Constraints on u, "c·u ≤ d" (eq. 21/28): |f_y| ≤ μ* f_z, f_z ≥ f_min, torque limits.
    // Each as (contact, coefficients on (f_y, f_z), bound).
    let mut rows: arrayvec::ArrayVec<(usize, [T; 2], T), R> = arrayvec::ArrayVec::new();
    for j in 0..n {
        for row in [
            (j, [T::ONE, -mu_star[j]], T::ZERO),
            (j, [-T::ONE, -mu_star[j]], T::ZERO),
            (j, [T::ZERO, -T::ONE], -grasp.f_min),
        ] {
            rows.try_push(row).map_err(|_| Error::CapacityExceeded {
                what: "paper method constraints",
                limit: R,
            })?;
        }
        if let (Some(robot), Some(map)) = (&grasp.robots[j], terms.map(j)) {
            let r = grasp.contacts[j].rotation;
            for joint in 0..robot.nq {
                if !robot.tau_max[joint].is_finite() {
                    continue;
                }
                // τ = map · (Rᵀ f) with f = (k f_z, f_y, f_z).
                let row = nalgebra::Vector3::new(map[(joint, 0)], map[(joint, 1)], map[(joint, 2)]);
                let w = r * row; // τ = wᵀ f
                let cy = w.y;
                let cz = k * w.x + w.z;
                let hat = if robot.limit_total_torque {
                    robot.tau_hat[joint]
                } else {
                    T::ZERO
                };
                if rows
                    .try_push((j, [cy, cz], robot.tau_max[joint] - hat))
                    .is_err()
                    || rows
                        .try_push((j, [-cy, -cz], robot.tau_max[joint] + hat))
                        .is_err()
                {
                    return Err(Error::CapacityExceeded {
                        what: "paper method constraints",
                        limit: R,
                    });
                }
            }
        }
    }
    // Objective in u: G = T u (contact frame), Q_u = Tᵀ Q T, p_u = Tᵀ p (block per contact).
    let mut qu = [[[T::ZERO; 2]; 2]; C];
    let mut pu = [[T::ZERO; 2]; C];
    for j in 0..n {
        let (q, p) = &terms.blocks[j];
        let rt = grasp.contacts[j].rotation.transpose();
        // Columns of T_j (contact frame): ∂g/∂f_y = Rᵀ e_y, ∂g/∂f_z = Rᵀ (k e_x + e_z).
        let ty = rt * nalgebra::Vector3::y();
        let tz = rt * nalgebra::Vector3::new(k, T::ZERO, T::ONE);
        let cols = [ty, tz];
        for a in 0..2 {
            pu[j][a] = (0..3).map(|i| cols[a][i] * p[i]).sum::<T>();
            for b in 0..2 {
                let mut s = T::ZERO;
                for i in 0..3 {
                    for l in 0..3 {
                        s += cols[a][i] * q[(i, l)] * cols[b][l];
                    }
                }
                qu[j][a][b] = s;
            }
        }
    }
    let mut u = *u0;
    let mut iterations = 0;
    if nz == 1 {
        // Eqs. 27–29: u = u₀ + N x, minimise a₀x² + a₁x on [b₁, b₂].
        let mut nvec = [T::ZERO; U];
        for (v, row) in nvec.iter_mut().zip(z.iter()).take(m) {
            *v = row[0];
        }
        let (mut a0, mut a1) = (T::ZERO, T::ZERO);
        for j in 0..n {
            let (nj, uj) = ([nvec[2 * j], nvec[2 * j + 1]], [u0[2 * j], u0[2 * j + 1]]);
            for a in 0..2 {
                a1 += pu[j][a] * nj[a];
                for b in 0..2 {
                    a0 += T::lit(0.5) * nj[a] * qu[j][a][b] * nj[b];
                    a1 += nj[a] * qu[j][a][b] * uj[b];
                }
            }
        }
        let (mut b1, mut b2) = (T::NEG_INFINITY, T::INFINITY);
        for &(j, c, d) in &rows {
            let cn = c[0] * nvec[2 * j] + c[1] * nvec[2 * j + 1];
            let rest = d - (c[0] * u0[2 * j] + c[1] * u0[2 * j + 1]);
            if math::abs(cn) < T::tol(1e-14, 6e-7) {
                if rest < -tolerance * scale {
                    // Violated whatever x is: the constraint's own interval is the empty set.
                    return not_applicable(NotApplicable::EmptyInterval {
                        lower: T::INFINITY,
                        upper: T::NEG_INFINITY,
                    });
                }
            } else if cn > T::ZERO {
                b2 = b2.min(rest / cn);
            } else {
                b1 = b1.max(rest / cn);
            }
        }
        if b1 > b2 {
            return not_applicable(NotApplicable::EmptyInterval {
                lower: b1,
                upper: b2,
            });
        }
        let x = if a0 > T::tol(1e-14, 6e-7) {
            (-a1 / (T::lit(2.0) * a0)).clamp(b1, b2)
        } else if a1 > T::ZERO {
            b1
        } else {
            b2
        };
        if !x.is_finite() {
            return not_applicable(NotApplicable::EmptyInterval {
                lower: b1,
                upper: b2,
            });
        }
        for i in 0..m {
            u[i] = u0[i] + nvec[i] * x;
        }
        iterations = 1;
    } else if nz > 1 {
        // More design variables than the paper's one: the same reduced QP, by the active set.
        let qp = reduced.qp_mut();
        qp.resize(nz, rows.len())?;
        // The active-set method's warm start does not survive this problem.
        qp.clear_warm_start();
        for r in 0..nz {
            for c in 0..nz {
                let mut s = T::ZERO;
                for j in 0..n {
                    for a in 0..2 {
                        for b in 0..2 {
                            s += z[2 * j + a][r] * qu[j][a][b] * z[2 * j + b][c];
                        }
                    }
                }
                qp.h[r][c] = s + if r == c { T::tol(1e-12, 5e-6) } else { T::ZERO };
            }
            let mut s = T::ZERO;
            for j in 0..n {
                for a in 0..2 {
                    let mut qa = pu[j][a];
                    for b in 0..2 {
                        qa += qu[j][a][b] * u0[2 * j + b];
                    }
                    s += z[2 * j + a][r] * qa;
                }
            }
            qp.g[r] = s;
        }
        for (ci, &(j, c, d)) in rows.iter().enumerate() {
            for col in 0..nz {
                qp.c[ci][col] = -(c[0] * z[2 * j][col] + c[1] * z[2 * j + 1][col]);
            }
            qp.b[ci] = -(d - c[0] * u0[2 * j] - c[1] * u0[2 * j + 1]);
        }
        match qp.solve(false) {
            QpStatus::Optimal => {}
            QpStatus::Infeasible => return not_applicable(NotApplicable::ReducedInfeasible),
            status => {
                return Ok(Err(Status::SolverFailed {
                    reason: SolverFailure::PaperReducedQp(status),
                }))
            }
        }
        for i in 0..m {
            u[i] = u0[i] + (0..nz).map(|c| z[i][c] * qp.x[c]).sum::<T>();
        }
        iterations = qp.iterations;
    }
    to_g(&u, &mut g);
    // Never return forces that break a constraint of the grasp as given.
    // The grasp's constraint list, kept while the robot state is unchanged, is the prepared
    // problem (one beyond the QP's capacity is checked constraint by constraint instead).
    let reused = reduced.take_prepared(Method::Paper);
    if reused && reduced.robot_rows_stale {
        reduced.refresh_torque_constraints(grasp, terms);
        reduced.robot_rows_stale = false;
    }
    let listed = reused
        || (reduced.load_constraints(problem).is_ok() && {
            reduced.mark_prepared(Method::Paper);
            true
        });
    let violated = if listed {
        most_violated_among(grasp, &reduced.constraints, &g[..3 * n], tolerance, scale)
    } else {
        most_violated(grasp, &g[..3 * n], tolerance, scale)
    };
    if let Some((constraint, violation)) = violated {
        return not_applicable(NotApplicable::ConstraintViolated {
            constraint,
            violation,
        });
    }
    g_out[..3 * n].copy_from_slice(&g[..3 * n]);
    Ok(Ok(iterations))
}

/// The solutions of the paper's five equations (eqs. 16–26: F_Y, F_Z and the moment, in the six
/// unknowns (f_y, f_z) of three contacts, `et` holding the equations as columns) as a line
/// u = u₀ + x N: Gauss–Jordan elimination with complete pivoting; N has unit norm. `None` when
/// the system's rank is below 5 (the QR reduction then finds the larger null space).
fn line_of_solutions<const U: usize, T: Real>(
    et: &[[T; 6]; U],
    rhs: &[T; 6],
) -> Option<([T; 6], [T; 6])> {
    // a[r] = equation r: coefficients of the six unknowns, then the right-hand side.
    let mut a = [[T::ZERO; 7]; 5];
    let mut largest: T = T::ZERO;
    for (r, row) in a.iter_mut().enumerate() {
        for c in 0..6 {
            row[c] = et[c][r];
            largest = largest.max(math::abs(row[c]));
        }
        row[6] = rhs[r];
    }
    let mut pivot_column = [0usize; 5];
    let mut used = [false; 6];
    for r in 0..5 {
        let (mut best, mut bi, mut bc) = (T::ZERO, r, 0);
        for (i, row) in a.iter().enumerate().skip(r) {
            for c in (0..6).filter(|&c| !used[c]) {
                if math::abs(row[c]) > best {
                    (best, bi, bc) = (math::abs(row[c]), i, c);
                }
            }
        }
        if !(best > T::tol(1e-12, 5e-6) * largest) {
            return None;
        }
        a.swap(r, bi);
        used[bc] = true;
        pivot_column[r] = bc;
        let inv = T::ONE / a[r][bc];
        for v in a[r].iter_mut() {
            *v *= inv;
        }
        let pivot_row = a[r];
        for (i, row) in a.iter_mut().enumerate() {
            if i != r {
                let f = row[bc];
                if f != T::ZERO {
                    for (v, &p) in row.iter_mut().zip(&pivot_row) {
                        *v -= f * p;
                    }
                }
            }
        }
    }
    let free = used.iter().position(|&u| !u)?;
    let (mut particular, mut direction) = ([T::ZERO; 6], [T::ZERO; 6]);
    direction[free] = T::ONE;
    for (r, &c) in pivot_column.iter().enumerate() {
        particular[c] = a[r][6];
        direction[c] = -a[r][free];
    }
    let norm = math::sqrt(direction.iter().map(|d| *d * *d).sum::<T>());
    for d in direction.iter_mut() {
        *d /= norm;
    }
    Some((particular, direction))
}
