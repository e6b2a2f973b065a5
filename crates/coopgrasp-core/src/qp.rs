//! A dense, allocation-free dual active-set QP solver (Goldfarb–Idnani, as in quadprog and
//! eiquadprog) for strictly convex problems with inequality constraints only:
//!
//! ```text
//! minimise ½ xᵀ H x + gᵀ x   subject to   cᵢ · x ≥ bᵢ,  i = 0..m
//! ```
//!
//! Equalities are eliminated before (see [`crate::force`]: the null-space reduction of the seed's
//! eqs. 22–26, generalised), so only inequalities reach this solver.
//!
//! Written here rather than taken from a crate because it must run in `no_std` without an
//! allocator, reuse its workspace across calls (warm start from the previous active set), and
//! report *which* constraints conflict when the problem is infeasible — none of the Rust QP
//! crates (clarabel, osqp) does all three, and the interior-point ones are ~20× slower on these
//! sizes (docs/benchmarks.md).
use crate::linalg;
use crate::math;
use crate::scalar::Real;

/// Most variables of a reduced problem.
pub const QP_MAX_VARS: usize = 48;
/// Most inequality constraints.
pub const QP_MAX_CONSTRAINTS: usize = 384;

/// The workspace at the default capacity ([`QP_MAX_VARS`] variables, [`QP_MAX_CONSTRAINTS`]
/// constraints).
pub type QpWorkspace<T = f64> = QpWorkspaceOf<QP_MAX_VARS, QP_MAX_CONSTRAINTS, T>;

/// The outcome of [`QpWorkspaceOf::solve`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    /// Optimal to working precision.
    Optimal,
    /// No feasible point: the constraints listed by [`QpWorkspaceOf::conflict`] are incompatible.
    Infeasible,
    /// The Hessian is not positive definite.
    NotConvex,
    /// The iteration limit was reached.
    MaxIterations,
}

/// Problem data and solver state for at most `N` variables and `M` constraints; allocate once
/// and reuse. [`QpWorkspace`] is the default capacity (large: box it); a small one, e.g.
/// `QpWorkspaceOf<9, 64>` (≈ 7 kB), fits a microcontroller's static memory
/// ([`QpWorkspaceOf::empty`] is a `const fn`).
///
/// The lists that hold the active set with one pending constraint (`u`, `active`, `conflict`)
/// have `M` entries: a pending constraint is never active, so at most `min(N, M − 1) + 1 ≤ M`
/// distinct constraints are listed (stable Rust has no `N + 1` array length for a generic `N`).
#[derive(Clone)]
pub struct QpWorkspaceOf<const N: usize, const M: usize, T: Real = f64> {
    n: usize,
    m: usize,
    /// Hessian (row-major, leading dimension N); overwritten by its Cholesky factor.
    pub h: [[T; N]; N],
    /// Linear term.
    pub g: [T; N],
    /// Constraint normals by column: `normals[k][i]` is entry k of `cᵢ`. The scan for the
    /// most violated constraint, most of a solve, then runs down columns in vector lanes with no
    /// per-row horizontal sum. Written by [`QpWorkspaceOf::set_normal`].
    normals: [[T; M]; N],
    /// Constraint bounds `bᵢ`.
    pub b: [T; M],
    /// Solution.
    pub x: [T; N],
    /// Lagrange multipliers (≥ 0), by constraint index.
    pub lambda: [T; M],
    /// J (L⁻ᵀ rotated by the active constraints' Givens rotations) by column: `jt[c][r]` is
    /// J's entry (r, c). Every use of J — d = Jᵀn, z = J₂d₂, the rotations of two columns — then
    /// runs along contiguous memory (by rows each was a stride of N per step), with the same
    /// operations in the same order.
    jt: [[T; N]; N],
    /// J = L⁻ᵀ of the last factorisation, before any constraint changed it (by column, as `jt`).
    jt0: [[T; N]; N],
    /// Counts factorisations (and size changes): names the factor in `jt0`.
    generation: u64,
    /// Whether `jt0` holds the factor of `generation` (false after a failed factorisation).
    factor_valid: bool,
    r: [[T; N]; N],
    d: [T; N],
    z: [T; N],
    rr: [T; N],
    u: [T; M],
    active: [usize; M],
    is_active: [bool; M],
    excluded: [bool; M],
    /// The scan's products `cᵢ · x`.
    cx: [T; M],
    n_active: usize,
    /// Warm start: active set of the previous solve.
    previous: [usize; N],
    n_previous: usize,
    conflict: [usize; M],
    n_conflict: usize,
    r_norm: T,
    /// Iterations of the last solve (constraint additions + deletions).
    pub iterations: usize,
    /// Iteration limit.
    pub max_iterations: usize,
}

impl<const N: usize, const M: usize, T: Real> QpWorkspaceOf<N, M, T> {
    /// A workspace for `n` variables and `m` constraints (both within the capacities).
    pub fn new(n: usize, m: usize) -> Result<Self, crate::Error> {
        let mut w = Self::empty();
        w.resize(n, m)?;
        Ok(w)
    }

    /// An empty workspace (0 variables, 0 constraints), built at compile time where it is a
    /// `static`: no stack temporary of the workspace's size.
    pub const fn empty() -> Self {
        QpWorkspaceOf {
            n: 0,
            m: 0,
            h: [[T::ZERO; N]; N],
            g: [T::ZERO; N],
            normals: [[T::ZERO; M]; N],
            b: [T::ZERO; M],
            x: [T::ZERO; N],
            lambda: [T::ZERO; M],
            jt: [[T::ZERO; N]; N],
            jt0: [[T::ZERO; N]; N],
            generation: 0,
            factor_valid: false,
            r: [[T::ZERO; N]; N],
            d: [T::ZERO; N],
            z: [T::ZERO; N],
            rr: [T::ZERO; N],
            u: [T::ZERO; M],
            active: [0; M],
            is_active: [false; M],
            excluded: [false; M],
            cx: [T::ZERO; M],
            n_active: 0,
            previous: [0; N],
            n_previous: 0,
            conflict: [0; M],
            n_conflict: 0,
            r_norm: T::ONE,
            iterations: 0,
            max_iterations: 1000,
        }
    }

    /// Sets the normal `cᵢ` of constraint `i` to `normal` (its first `normal.len()` entries;
    /// the rest keep their values). Panics, as indexing does, where `i ≥ M` or
    /// `normal.len() > N`.
    #[inline]
    pub fn set_normal(&mut self, i: usize, normal: &[T]) {
        for (column, &value) in self.normals[..normal.len()].iter_mut().zip(normal) {
            column[i] = value;
        }
    }

    /// Changes the problem size (keeps the arrays; clears the warm start if the size changes).
    pub fn resize(&mut self, n: usize, m: usize) -> Result<(), crate::Error> {
        if n > N {
            return Err(crate::Error::CapacityExceeded {
                what: "QP variables",
                limit: N,
            });
        }
        if m > M {
            return Err(crate::Error::CapacityExceeded {
                what: "QP constraints",
                limit: M,
            });
        }
        // A changed number of variables invalidates the previous active set; appended
        // constraints (cutting planes) keep it meaningful.
        if n != self.n || m < self.m {
            self.n_previous = 0;
        }
        if n != self.n {
            // The kept factor is of another size.
            self.generation += 1;
        }
        self.n = n;
        self.m = m;
        Ok(())
    }

    /// Variables.
    pub fn n(&self) -> usize {
        self.n
    }
    /// Constraints.
    pub fn m(&self) -> usize {
        self.m
    }
    /// Forgets the previous active set.
    pub fn clear_warm_start(&mut self) {
        self.n_previous = 0;
    }
    /// Renumbers the warm start's active set for a constraint list that will have `new_m` rows:
    /// `renumber` gives each listed constraint's new index, or `None` to drop it (as do indices
    /// from `new_m` on). For a caller that rebuilds its rows in another order.
    pub fn renumber_warm_start(&mut self, new_m: usize, renumber: impl Fn(usize) -> Option<usize>) {
        let mut kept = 0;
        for k in 0..self.n_previous {
            if let Some(i) = renumber(self.previous[k]).filter(|&i| i < new_m.min(M)) {
                self.previous[kept] = i;
                kept += 1;
            }
        }
        self.n_previous = kept;
        self.m = new_m.min(M);
    }

    /// Puts constraint `new` in the place of `old` in the warm start's active set (the next
    /// warm [`QpWorkspaceOf::solve`] tries `new` where it would have tried `old`); nothing if
    /// `old` is not in it.
    pub fn substitute_warm_start(&mut self, old: usize, new: usize) {
        if let Some(k) = self.previous[..self.n_previous]
            .iter()
            .position(|&i| i == old)
        {
            self.previous[k] = new;
        }
    }
    /// The constraints of the last infeasibility certificate: `c_p` and the active constraints
    /// whose combination with it proves that no point satisfies all of them.
    pub fn conflict(&self) -> &[usize] {
        &self.conflict[..self.n_conflict]
    }
    /// The active set at the solution.
    pub fn active_set(&self) -> &[usize] {
        &self.active[..self.n_active]
    }

    /// Solves the problem in `h`, `g`, `c`, `b`. `h` is destroyed (factorised). With
    /// `warm = true` the constraints active at the previous solution are tried first.
    pub fn solve(&mut self, warm: bool) -> QpStatus {
        let n = self.n;
        self.reset_state();
        // A new factor, valid once it is complete.
        self.generation += 1;
        self.factor_valid = false;
        // Cholesky H = L Lᵀ (lower triangle of h holds L).
        let mut trace_h = T::ZERO;
        for i in 0..n {
            trace_h += self.h[i][i];
        }
        if linalg::cholesky_in_place(&mut self.h, n, T::tol(1e-14, 6e-7) * (T::ONE + trace_h))
            .is_err()
        {
            return QpStatus::NotConvex;
        }
        // J = L⁻ᵀ (upper triangular): solve Lᵀ J = I column by column. Column `col` is zero
        // below its diagonal, so its back substitution starts there; the pivots' reciprocals
        // are taken once (n divisions, not a chain of n² dependent ones).
        let mut inverse_pivot = [T::ZERO; N];
        for (row, inv) in inverse_pivot[..n].iter_mut().enumerate() {
            *inv = T::ONE / self.h[row][row];
        }
        for row in 0..n {
            self.jt[row][..n].fill(T::ZERO);
        }
        for col in 0..n {
            // Solve Lᵀ y = e_col (back substitution).
            self.jt[col][col] = inverse_pivot[col];
            for row in (0..col).rev() {
                let mut s = T::ZERO;
                for p in (row + 1)..=col {
                    s -= self.h[p][row] * self.jt[col][p];
                }
                self.jt[col][row] = s * inverse_pivot[row];
            }
        }
        for row in 0..n {
            self.jt0[row][..n].copy_from_slice(&self.jt[row][..n]);
        }
        self.factor_valid = true;
        self.start(warm)
    }

    /// The factor of the last [`QpWorkspaceOf::solve`] (its Hessian): pass it to
    /// [`QpWorkspaceOf::solve_with_factor`] while the Hessian is unchanged (it refuses a factor
    /// that failed or was replaced).
    pub fn factor(&self) -> u64 {
        self.generation
    }

    /// [`QpWorkspaceOf::solve`] with the Hessian factorised by an earlier solve, named by
    /// `factor` ([`QpWorkspaceOf::factor`]): `h` is not read, only `g`, `c`, `b` are new. `None`
    /// (nothing done) when that factor is no longer the workspace's (another Hessian was
    /// factorised since, or the size changed).
    pub fn solve_with_factor(&mut self, factor: u64, warm: bool) -> Option<QpStatus> {
        if factor != self.generation || !self.factor_valid {
            return None;
        }
        let n = self.n;
        self.reset_state();
        for row in 0..n {
            self.jt[row][..n].copy_from_slice(&self.jt0[row][..n]);
        }
        Some(self.start(warm))
    }

    /// Clears the multipliers and flags of a new solve.
    fn reset_state(&mut self) {
        self.iterations = 0;
        self.n_conflict = 0;
        for i in 0..self.m {
            self.lambda[i] = T::ZERO;
            self.is_active[i] = false;
            self.excluded[i] = false;
        }
    }

    /// `cx[..m] = C x`, in blocks of 8 rows held in registers. Where the capacity `M` is a
    /// multiple of 8 (every capacity this crate uses) the last block runs whole, over unused
    /// rows whose products are never read: one loop of fixed length, no remainder code (the
    /// soft-float targets' flash).
    fn products(&mut self) {
        const BLOCK: usize = 8;
        let (n, m) = (self.n, self.m);
        let mut i = 0;
        while i < m {
            let end = if M % BLOCK == 0 {
                i + BLOCK
            } else {
                (i + BLOCK).min(M)
            };
            let mut sum = [T::ZERO; BLOCK];
            for (column, &xk) in self.normals[..n].iter().zip(&self.x[..n]) {
                for (s, &c) in sum.iter_mut().zip(&column[i..end]) {
                    *s += c * xk;
                }
            }
            self.cx[i..end].copy_from_slice(&sum[..end - i]);
            i = end;
        }
    }

    /// From J = L⁻ᵀ: the unconstrained minimum, then the active-set iterations.
    fn start(&mut self, warm: bool) -> QpStatus {
        let n = self.n;
        // Unconstrained minimum x = −H⁻¹ g = −J Jᵀ g.
        for (di, column) in self.d[..n].iter_mut().zip(&self.jt[..n]) {
            let mut s = T::ZERO;
            for (&jk, &gk) in column[..n].iter().zip(&self.g[..n]) {
                s += jk * gk;
            }
            *di = s;
        }
        let mut sum = [T::ZERO; N];
        for (column, &dk) in self.jt[..n].iter().zip(&self.d[..n]) {
            for (s, &jk) in sum[..n].iter_mut().zip(&column[..n]) {
                *s += jk * dk;
            }
        }
        for (xi, &s) in self.x[..n].iter_mut().zip(&sum[..n]) {
            *xi = -s;
        }
        self.n_active = 0;
        self.r_norm = T::ONE;
        self.iterate(if warm { self.n_previous } else { 0 })
    }

    /// Continues from the current optimum after constraints were appended (rows `m..new_m`
    /// filled in `c`, `b`): the dual active-set method keeps its factorisation and active set and
    /// only adds the newly violated constraints — the cheap re-solve cutting planes need.
    pub fn resume(&mut self, new_m: usize) -> QpStatus {
        if new_m > M || new_m < self.m {
            return QpStatus::MaxIterations;
        }
        for i in self.m..new_m {
            self.lambda[i] = T::ZERO;
            self.is_active[i] = false;
            self.excluded[i] = false;
        }
        self.m = new_m;
        self.iterations = 0;
        self.n_conflict = 0;
        self.iterate(0)
    }

    fn iterate(&mut self, n_previous: usize) -> QpStatus {
        let n = self.n;
        let m = self.m;
        let tol = T::tol(1e-12, 5e-6);
        let mut warm_index = 0;
        let mut r_norm = self.r_norm;

        loop {
            if self.iterations >= self.max_iterations {
                self.finish_with(r_norm);
                return QpStatus::MaxIterations;
            }
            // Step 1: choose a violated constraint (previous active set first when warm).
            let mut ip = usize::MAX;
            while warm_index < n_previous && ip == usize::MAX {
                let cand = self.previous[warm_index];
                warm_index += 1;
                if cand < m && !self.is_active[cand] && !self.excluded[cand] {
                    if self.slack(cand) < -tol * (T::ONE + math::abs(self.b[cand])) {
                        ip = cand;
                    }
                }
            }
            if ip == usize::MAX {
                let mut worst = T::ZERO;
                self.products();
                for i in 0..m {
                    if self.is_active[i] | self.excluded[i] {
                        continue;
                    }
                    let s = self.cx[i] - self.b[i];
                    if s >= T::ZERO {
                        // Satisfied: its scaled slack is ≥ 0 and cannot be the worst (< 0),
                        // so no division for it.
                        continue;
                    }
                    // Scale-aware violation test.
                    let scaled = s / (T::ONE + math::abs(self.b[i]));
                    if scaled < worst {
                        worst = scaled;
                        ip = i;
                    }
                }
                if ip == usize::MAX || worst > -T::tol(1e-11, 1.4e-5) {
                    self.finish_with(r_norm);
                    return QpStatus::Optimal;
                }
            }
            // Step 2: add constraint ip.
            let mut np = [T::ZERO; N];
            for (npk, column) in np[..n].iter_mut().zip(&self.normals[..n]) {
                *npk = column[ip];
            }
            let q = self.n_active;
            self.u[q] = T::ZERO;
            self.active[q] = ip;
            loop {
                self.iterations += 1;
                if self.iterations >= self.max_iterations {
                    self.finish_with(r_norm);
                    return QpStatus::MaxIterations;
                }
                let q = self.n_active;
                // d = Jᵀ np
                for (di, column) in self.d[..n].iter_mut().zip(&self.jt[..n]) {
                    let mut s = T::ZERO;
                    for (&jk, &npk) in column[..n].iter().zip(&np[..n]) {
                        s += jk * npk;
                    }
                    *di = s;
                }
                // z = J₂ d₂ (primal direction), r = R⁻¹ d₁ (dual direction)
                self.z[..n].fill(T::ZERO);
                for (column, &dk) in self.jt[q..n].iter().zip(&self.d[q..n]) {
                    for (zi, &jk) in self.z[..n].iter_mut().zip(&column[..n]) {
                        *zi += jk * dk;
                    }
                }
                let mut zz = T::ZERO;
                for &zi in &self.z[..n] {
                    zz += zi * zi;
                }
                for i in (0..q).rev() {
                    let mut s = self.d[i];
                    for k in (i + 1)..q {
                        s -= self.r[i][k] * self.rr[k];
                    }
                    self.rr[i] = s / self.r[i][i];
                }
                // Partial (dual) step length.
                let mut t1 = T::INFINITY;
                let mut l = usize::MAX;
                for k in 0..q {
                    if self.rr[k] > T::tol(1e-14, 6e-7) {
                        let t = self.u[k] / self.rr[k];
                        if t < t1 {
                            t1 = t;
                            l = k;
                        }
                    }
                }
                // Full (primal) step length.
                let znp: T = (0..n).map(|i| self.z[i] * np[i]).sum::<T>();
                let t2 = if zz > T::tol(1e-20, 1e-9) && znp > T::tol(1e-20, 1e-9) {
                    -self.slack(ip) / znp
                } else {
                    T::INFINITY
                };
                if t1 == T::INFINITY && t2 == T::INFINITY {
                    // No primal or dual step: c_ip is a non-positive combination of the active
                    // normals — the problem is infeasible.
                    self.n_conflict = 0;
                    self.conflict[0] = ip;
                    self.n_conflict = 1;
                    for k in 0..q {
                        if self.rr[k] < -T::tol(1e-12, 5e-6) {
                            self.conflict[self.n_conflict] = self.active[k];
                            self.n_conflict += 1;
                        }
                    }
                    self.finish_with(r_norm);
                    return QpStatus::Infeasible;
                }
                if t2 == T::INFINITY {
                    // Dual step only: drop constraint l and retry.
                    for k in 0..q {
                        self.u[k] -= t1 * self.rr[k];
                    }
                    self.u[q] += t1;
                    self.delete_constraint(l);
                    continue;
                }
                let t = t1.min(t2);
                for i in 0..n {
                    self.x[i] += t * self.z[i];
                }
                for k in 0..q {
                    self.u[k] -= t * self.rr[k];
                }
                self.u[q] += t;
                if t2 <= t1 {
                    // Full step: ip becomes active.
                    if self.add_constraint(ip, &mut r_norm) {
                        break;
                    }
                    // Numerically dependent: exclude it and go on.
                    self.excluded[ip] = true;
                    break;
                }
                // Partial step: drop l, keep trying to add ip.
                self.delete_constraint(l);
            }
        }
    }

    /// `c_i·x − b_i` of one row (the scan computes all rows' at once, [`Self::products`]).
    #[inline]
    fn slack(&self, i: usize) -> T {
        let mut s = T::ZERO;
        for (column, &xk) in self.normals[..self.n].iter().zip(&self.x[..self.n]) {
            s += column[i] * xk;
        }
        s - self.b[i]
    }

    fn finish_with(&mut self, r_norm: T) {
        self.r_norm = r_norm;
        self.finish();
    }

    fn finish(&mut self) {
        for k in 0..self.n_active {
            self.lambda[self.active[k]] = self.u[k];
        }
        self.n_previous = self.n_active.min(N);
        self.previous[..self.n_previous].copy_from_slice(&self.active[..self.n_previous]);
    }

    /// Adds the constraint whose `d = Jᵀ n` is in `self.d` (Givens rotations on J).
    fn add_constraint(&mut self, ip: usize, r_norm: &mut T) -> bool {
        let n = self.n;
        let q = self.n_active;
        for jcol in ((q + 1)..n).rev() {
            let mut cc = self.d[jcol - 1];
            let mut ss = self.d[jcol];
            let h = math::sqrt(cc * cc + ss * ss);
            if h == T::ZERO {
                continue;
            }
            self.d[jcol] = T::ZERO;
            ss /= h;
            cc /= h;
            if cc < T::ZERO {
                cc = -cc;
                ss = -ss;
                self.d[jcol - 1] = -h;
            } else {
                self.d[jcol - 1] = h;
            }
            let xny = ss / (T::ONE + cc);
            let (left, right) = self.jt.split_at_mut(jcol);
            for (a, b) in left[jcol - 1][..n].iter_mut().zip(&mut right[0][..n]) {
                let (t1, t2) = (*a, *b);
                *a = t1 * cc + t2 * ss;
                *b = xny * (t1 + *a) - t2;
            }
        }
        let q1 = q + 1;
        for i in 0..q1 {
            self.r[i][q] = self.d[i];
        }
        if math::abs(self.d[q]) <= T::tol(1e-14, 6e-7) * *r_norm {
            // Linearly dependent on the active set.
            for i in 0..q1 {
                self.r[i][q] = T::ZERO;
            }
            return false;
        }
        *r_norm = r_norm.max(math::abs(self.d[q]));
        self.active[q] = ip;
        self.is_active[ip] = true;
        self.n_active = q1;
        true
    }

    /// Removes the active constraint at position `qq` of the active set.
    fn delete_constraint(&mut self, qq: usize) {
        let n = self.n;
        let q = self.n_active;
        let removed = self.active[qq];
        self.is_active[removed] = false;
        // Shift the active set, the multipliers (including the pending u[q]) and R's columns.
        for i in qq..q {
            self.active[i] = self.active[i + 1];
            self.u[i] = self.u[i + 1];
            if i + 1 < q {
                for row in 0..n {
                    self.r[row][i] = self.r[row][i + 1];
                }
            }
        }
        for row in 0..n {
            self.r[row][q - 1] = T::ZERO;
        }
        let q = q - 1;
        self.n_active = q;
        if q == 0 {
            return;
        }
        for jj in qq..q {
            let mut cc = self.r[jj][jj];
            let mut ss = self.r[jj + 1][jj];
            let h = math::sqrt(cc * cc + ss * ss);
            if h == T::ZERO {
                continue;
            }
            cc /= h;
            ss /= h;
            self.r[jj + 1][jj] = T::ZERO;
            if cc < T::ZERO {
                self.r[jj][jj] = -h;
                cc = -cc;
                ss = -ss;
            } else {
                self.r[jj][jj] = h;
            }
            let xny = ss / (T::ONE + cc);
            for k in (jj + 1)..q {
                let t1 = self.r[jj][k];
                let t2 = self.r[jj + 1][k];
                self.r[jj][k] = t1 * cc + t2 * ss;
                self.r[jj + 1][k] = xny * (t1 + self.r[jj][k]) - t2;
            }
            let (left, right) = self.jt.split_at_mut(jj + 1);
            for (a, b) in left[jj][..n].iter_mut().zip(&mut right[0][..n]) {
                let (t1, t2) = (*a, *b);
                *a = t1 * cc + t2 * ss;
                *b = xny * (*a + t1) - t2;
            }
        }
    }
}
