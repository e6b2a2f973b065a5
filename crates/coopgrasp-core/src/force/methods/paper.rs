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
use crate::grasp::{ContactModel, GraspOf};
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
    lines: Lines<T>,
}

impl<const U: usize, T: Real> Scratch<U, T> {
    pub(crate) const fn new() -> Self {
        Scratch {
            et: [[T::ZERO; 6]; U],
            z: [[T::ZERO; U]; U],
            u0: [T::ZERO; U],
            lines: Lines::new(),
        }
    }
}

impl<const U: usize, T: Real> Scratch<U, T> {
    /// Notes the geometry of a solve of `grasp` (three point contacts, checked by the caller);
    /// true when the closed-form table is built for it.
    fn note<const C: usize, const D: usize>(&mut self, grasp: &GraspOf<C, D, T>) -> bool {
        if grasp.contacts.len() != 3 {
            return false;
        }
        let mut positions = [[T::ZERO; 3]; 3];
        for (p, c) in positions.iter_mut().zip(grasp.contacts.iter()) {
            *p = [c.position.x, c.position.y, c.position.z];
        }
        let mu = grasp.contacts.iter().fold(T::INFINITY, |m, c| m.min(c.mu));
        self.lines.ready(&positions, mu)
    }

    /// Builds the closed-form table for `grasp` now if it has three point contacts with
    /// normals along z (a problem prepared for the paper's method: its first solve is then as
    /// fast as the others, and a twin prepared later gives the same bits).
    pub(crate) fn tabulate<const C: usize, const D: usize>(&mut self, grasp: &GraspOf<C, D, T>) {
        let applies = grasp.contacts.iter().all(|c| {
            c.model == ContactModel::Point
                && (c.rotation.column(2) - nalgebra::Vector3::z()).norm() <= T::tol(1e-9, 1e-4)
        });
        if applies {
            self.note(grasp);
            self.note(grasp);
        }
    }
}

/// The three-contact line of solutions (eqs. 16–26) in closed form for one contact geometry.
///
/// k = F_X/F_Z enters two of the five equations (the x and z moments), linearly, so every
/// determinant that Cramer's rule and the null vector need is a polynomial of degree ≤ 2 in
/// k. They are interpolated once per geometry from k = −1, 0, 1 and evaluated per solve: the
/// unknowns as closed-form expressions of the wrench, as the paper derives them by hand,
/// instead of an elimination per solve (the elimination was a third of a solve).
///
/// One unknown f is held at zero for the particular solution: the one whose determinant
/// det(A₋f) stays farthest from zero over |k| < μ (A₋f: the equations without unknown f).
/// The table is built by `prepare` for the paper's method, and otherwise when a geometry is
/// seen a second time in a row (a one-off solve keeps the elimination's cost, not the
/// table's ≈ 5 kflop). Per solve it is used only if
/// det(A₋f) is far from singular at that k, and its line only if it solves the equations
/// (residuals checked). Otherwise the elimination decides, so it alone judges the rank.
#[derive(Clone)]
struct Lines<T: Real> {
    /// The contact positions last seen (valid when `seen`), and whether the table is built
    /// for them.
    positions: [[T; 3]; 3],
    seen: bool,
    built: bool,
    /// det(A₋i) for each unknown i, as quadratic coefficients [c₀, c₁, c₂] in k: the null
    /// vector is N_i = (−1)^i det(A₋i).
    det: [[T; 3]; 6],
    /// The unknown held at zero.
    free: usize,
    /// `cofactor[c][r]`: the cofactor of row r and column c of A₋free (c counts the other
    /// unknowns), quadratic in k: u_c = Σ_r b_r cofactor[c][r] / det(A₋free).
    cofactor: [[[T; 3]; 5]; 5],
}

impl<T: Real> Lines<T> {
    const fn new() -> Self {
        Lines {
            positions: [[T::ZERO; 3]; 3],
            seen: false,
            built: false,
            det: [[T::ZERO; 3]; 6],
            free: 0,
            cofactor: [[[T::ZERO; 3]; 5]; 5],
        }
    }

    /// The five equations (F_Y, F_Z, M) in the six unknowns (f_y, f_z) of three contacts at
    /// `positions` for the ratio `k`, as the solve writes them.
    fn equations(positions: &[[T; 3]; 3], k: T) -> [[T; 6]; 5] {
        let mut a = [[T::ZERO; 6]; 5];
        for (j, p) in positions.iter().enumerate() {
            let (col_y, col_z) = equation_columns(p, k);
            for r in 0..5 {
                a[r][2 * j] = col_y[r];
                a[r][2 * j + 1] = col_z[r];
            }
        }
        a
    }

    /// `a` without column `f` (5 × 5).
    fn without(a: &[[T; 6]; 5], f: usize) -> [[T; 5]; 5] {
        let mut b = [[T::ZERO; 5]; 5];
        for r in 0..5 {
            for (cp, c) in (0..6).filter(|&c| c != f).enumerate() {
                b[r][cp] = a[r][c];
            }
        }
        b
    }

    /// Notes the geometry of this solve (`mu`: the smallest friction coefficient, which
    /// bounds |k|); true when the table is built for it.
    fn ready(&mut self, positions: &[[T; 3]; 3], mu: T) -> bool {
        if self.seen && self.positions == *positions {
            if !self.built {
                self.build(mu);
            }
            true
        } else {
            self.positions = *positions;
            self.seen = true;
            self.built = false;
            false
        }
    }

    fn build(&mut self, mu: T) {
        let samples = [-T::ONE, T::ZERO, T::ONE];
        // The quadratic through (−1, v₋), (0, v₀), (1, v₊).
        let half = T::lit(0.5);
        let fit = |v: [T; 3]| [v[1], (v[2] - v[0]) * half, (v[2] + v[0]) * half - v[1]];
        let at = |c: &[T; 3], k: T| c[0] + k * (c[1] + k * c[2]);
        let equations = samples.map(|k| Self::equations(&self.positions, k));
        for f in 0..6 {
            self.det[f] = fit(equations.map(|a| linalg::determinant(Self::without(&a, f))));
        }
        // The unknown whose determinant's smallest |value| over nine ratios in [−μ, μ] is
        // largest.
        let smallest = |f: usize| {
            (0..9)
                .map(|i| math::abs(at(&self.det[f], mu * T::lit(i as f64 / 4.0 - 1.0))))
                .fold(T::INFINITY, |m, v| m.min(v))
        };
        self.free = (1..6).fold(0, |best, f| {
            if smallest(f) > smallest(best) {
                f
            } else {
                best
            }
        });
        let mut cofactor_at = [[[T::ZERO; 3]; 5]; 5];
        for (s, a) in equations.iter().enumerate() {
            let b = Self::without(a, self.free);
            for cp in 0..5 {
                for r in 0..5 {
                    let mut minor = [[T::ZERO; 4]; 4];
                    for (mi, rr) in (0..5).filter(|&rr| rr != r).enumerate() {
                        for (mj, cc) in (0..5).filter(|&cc| cc != cp).enumerate() {
                            minor[mi][mj] = b[rr][cc];
                        }
                    }
                    let sign = if (r + cp) % 2 == 0 { T::ONE } else { -T::ONE };
                    cofactor_at[cp][r][s] = sign * linalg::determinant(minor);
                }
            }
        }
        for cp in 0..5 {
            for r in 0..5 {
                self.cofactor[cp][r] = fit(cofactor_at[cp][r]);
            }
        }
        self.built = true;
    }

    /// The line u = u₀ + x N (N of unit norm) at ratio `k` from the table, or `None` when
    /// det(A₋free) is within a factor 10⁶ of singular (relative to the equations' largest
    /// entry, `largest`): the elimination decides then.
    fn evaluate(&self, k: T, rhs: &[T; 6], largest: T) -> Option<([T; 6], [T; 6])> {
        let at = |c: &[T; 3]| c[0] + k * (c[1] + k * c[2]);
        let det = self.det.map(|c| at(&c));
        let free = self.free;
        let l2 = largest * largest;
        if !(math::abs(det[free]) > T::tol(1e-6, 1e-2) * l2 * l2 * largest) {
            return None;
        }
        // The null vector N_i = (−1)^i det(A₋i): each row of A dotted with it is the
        // determinant of a matrix with that row twice.
        let mut direction = [T::ZERO; 6];
        let mut norm = T::ZERO;
        for (i, d) in direction.iter_mut().enumerate() {
            *d = if i % 2 == 0 { det[i] } else { -det[i] };
            norm += *d * *d;
        }
        let norm = math::sqrt(norm);
        for d in direction.iter_mut() {
            *d /= norm;
        }
        let inv = T::ONE / det[free];
        let mut particular = [T::ZERO; 6];
        for (cp, c) in (0..6).filter(|&c| c != free).enumerate() {
            let mut s = T::ZERO;
            for r in 0..5 {
                s += rhs[r] * at(&self.cofactor[cp][r]);
            }
            particular[c] = s * inv;
        }
        Some((particular, direction))
    }
}

/// The columns of unknowns f_y and f_z of a contact at `p` in the equations [F_Y; F_Z; M]
/// with f = (k f_z, f_y, f_z): p × e_y = (−p_z, 0, p_x) and
/// p × (k e_x + e_z) = k (0, p_z, −p_y) + (p_y, −p_x, 0).
#[inline(always)]
fn equation_columns<T: Real>(p: &[T; 3], k: T) -> ([T; 5], [T; 5]) {
    let (px, py, pz) = (p[0], p[1], p[2]);
    (
        [T::ONE, T::ZERO, -pz, T::ZERO, px],
        [T::ZERO, T::ONE, py, k * pz - px, -k * py],
    )
}

/// Whether `(particular, direction)` solves the five equations `et` (columns) with right-hand
/// side `rhs` to `T::tol(1e-11, 1e-4)` relative to the terms' sizes.
fn solves<const U: usize, T: Real>(
    et: &[[T; 6]; U],
    rhs: &[T; 6],
    (particular, direction): &([T; 6], [T; 6]),
) -> bool {
    let tol = T::tol(1e-11, 1e-4);
    (0..5).all(|r| {
        let (mut res, mut size, mut null, mut null_size) =
            (-rhs[r], math::abs(rhs[r]), T::ZERO, T::ZERO);
        for c in 0..6 {
            let a = et[c][r];
            res += a * particular[c];
            size += math::abs(a * particular[c]);
            null += a * direction[c];
            null_size += math::abs(a * direction[c]);
        }
        math::abs(res) <= tol * size && math::abs(null) <= tol * null_size
    })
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
    let tabulated = scratch.note(grasp);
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
    let Scratch { et, z, u0, lines } = scratch;
    for (j, c) in grasp.contacts.iter().enumerate() {
        let (col_y, col_z) = equation_columns(&[c.position.x, c.position.y, c.position.z], k);
        for r in 0..5 {
            et[2 * j][r] = col_y[r];
            et[2 * j + 1][r] = col_z[r];
        }
        et[2 * j][5] = T::ZERO;
        et[2 * j + 1][5] = T::ZERO;
    }
    let rhs = [fy, fz, wrench[3], wrench[4], wrench[5], T::ZERO];
    // The wrench changes k. Three contacts (the paper's case: 5 equations, 6 unknowns) by the
    // geometry's closed-form table ([`Lines`]) or Gauss–Jordan elimination; other counts, or
    // a rank below 5, by the orthonormal QR reduction (no pseudo-inverse).
    let line = if m == 6 {
        let mut largest = T::ZERO;
        for column in et.iter().take(6) {
            for v in &column[..5] {
                largest = largest.max(math::abs(*v));
            }
        }
        let from_table = if tabulated {
            lines
                .evaluate(k, &rhs, largest)
                .filter(|line| solves(et, &rhs, line))
        } else {
            None
        };
        from_table.or_else(|| line_of_solutions(et, &rhs))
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
    // The constraints on u, "c·u ≤ d" (eq. 21/28), are visited by `for_each_row`: the 1-D
    // interval takes them as they come, more design variables store them for the QP.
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
        let mut violated_for_every_x = false;
        let mut count = 0;
        for_each_row(grasp, terms, k, &mu_star, |j, c, d| {
            count += 1;
            let cn = c[0] * nvec[2 * j] + c[1] * nvec[2 * j + 1];
            let rest = d - (c[0] * u0[2 * j] + c[1] * u0[2 * j + 1]);
            if math::abs(cn) < T::tol(1e-14, 6e-7) {
                violated_for_every_x |= rest < -tolerance * scale;
            } else if cn > T::ZERO {
                b2 = b2.min(rest / cn);
            } else {
                b1 = b1.max(rest / cn);
            }
        });
        if count > R {
            // The same capacity as the stored rows of more design variables.
            return Err(Error::CapacityExceeded {
                what: "paper method constraints",
                limit: R,
            });
        }
        if violated_for_every_x {
            // The constraint's own interval is the empty set.
            return not_applicable(NotApplicable::EmptyInterval {
                lower: T::INFINITY,
                upper: T::NEG_INFINITY,
            });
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
        let mut rows: arrayvec::ArrayVec<(usize, [T; 2], T), R> = arrayvec::ArrayVec::new();
        let mut full = false;
        for_each_row(grasp, terms, k, &mu_star, |j, c, d| {
            full |= rows.try_push((j, c, d)).is_err()
        });
        if full {
            return Err(Error::CapacityExceeded {
                what: "paper method constraints",
                limit: R,
            });
        }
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
            let mut normal = [T::ZERO; U];
            for (col, value) in normal[..nz].iter_mut().enumerate() {
                *value = -(c[0] * z[2 * j][col] + c[1] * z[2 * j + 1][col]);
            }
            qp.set_normal(ci, &normal[..nz]);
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

/// Calls `each(contact, [c_y, c_z], d)` for every constraint `c_y f_y + c_z f_z ≤ d` of the
/// paper's reduced unknowns (eq. 21/28) at ratio `k`: the friction bound |f_y| ≤ μ* f_z, the
/// unilateral f_z ≥ f_min and each finite torque limit, in that order per contact.
#[inline(always)]
fn for_each_row<const C: usize, const D: usize, T: Real>(
    grasp: &GraspOf<C, D, T>,
    terms: &ContactTerms<C, D, T>,
    k: T,
    mu_star: &[T; C],
    mut each: impl FnMut(usize, [T; 2], T),
) {
    for j in 0..grasp.contacts.len() {
        each(j, [T::ONE, -mu_star[j]], T::ZERO);
        each(j, [-T::ONE, -mu_star[j]], T::ZERO);
        each(j, [T::ZERO, -T::ONE], -grasp.f_min);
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
                each(j, [cy, cz], robot.tau_max[joint] - hat);
                each(j, [-cy, -cz], robot.tau_max[joint] + hat);
            }
        }
    }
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

#[cfg(test)]
mod tests {
    //! The closed-form table against the elimination, two algorithms for the same line.
    extern crate std;
    use super::{line_of_solutions, solves, Lines};
    use std::{eprintln, vec::Vec};

    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    #[test]
    fn the_table_gives_the_eliminations_line() {
        let mut state = 3u64;
        let (mut worst_direction, mut worst_offset, mut used) = (0.0f64, 0.0f64, 0);
        for case in 0..400 {
            // Coplanar supports (the paper's setting, where the elimination's first choice
            // of free unknown is singular) and supports at different heights.
            let mut positions = [[0.0; 3]; 3];
            for p in positions.iter_mut() {
                *p = [0.4 * lcg(&mut state), 0.4 * lcg(&mut state), -0.1];
                if case % 2 == 1 {
                    p[2] += 0.1 * lcg(&mut state);
                }
            }
            let mut lines = Lines::<f64>::new();
            assert!(
                !lines.ready(&positions, 0.9),
                "a first sight builds nothing"
            );
            assert!(
                lines.ready(&positions, 0.9),
                "a second sight builds the table"
            );
            for _ in 0..5 {
                let k = 0.9 * lcg(&mut state);
                let rhs = [
                    lcg(&mut state),
                    5.0 + lcg(&mut state),
                    lcg(&mut state),
                    lcg(&mut state),
                    lcg(&mut state),
                    0.0,
                ];
                let a = Lines::equations(&positions, k);
                let mut et = [[0.0; 6]; 6];
                let mut largest: f64 = 0.0;
                for r in 0..5 {
                    for c in 0..6 {
                        et[c][r] = a[r][c];
                        largest = largest.max(a[r][c].abs());
                    }
                }
                let reference = line_of_solutions(&et, &rhs).unwrap();
                let Some(line) = lines.evaluate(k, &rhs, largest) else {
                    continue;
                };
                used += 1;
                assert!(solves(&et, &rhs, &line));
                let (p, d) = line;
                let (p_ref, d_ref) = reference;
                let dot: f64 = d.iter().zip(&d_ref).map(|(x, y)| x * y).sum();
                worst_direction = worst_direction.max(1.0 - dot.abs());
                // The table's point lies on the elimination's line.
                let diff: Vec<f64> = p.iter().zip(&p_ref).map(|(x, y)| x - y).collect();
                let along: f64 = diff.iter().zip(&d_ref).map(|(x, y)| x * y).sum();
                let off: f64 = diff
                    .iter()
                    .zip(&d_ref)
                    .map(|(x, y)| (x - along * y).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let size = p_ref.iter().map(|x| x * x).sum::<f64>().sqrt();
                worst_offset = worst_offset.max(off / (1.0 + size));
            }
        }
        eprintln!(
            "table used {used} of 2000; 1 − |cos| {worst_direction:.1e}, offset {worst_offset:.1e}"
        );
        assert!(
            used >= 1900,
            "the table is used for well-posed geometries ({used} of 2000)"
        );
        assert!(
            worst_direction < 2e-15,
            "directions differ: 1 − |cos| = {worst_direction:.1e}"
        );
        assert!(
            worst_offset < 2e-13,
            "lines are apart by {worst_offset:.1e}"
        );
    }
}
