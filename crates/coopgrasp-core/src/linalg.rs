//! Small fixed-capacity dense linear algebra, the one home of the factorisations the algorithms
//! share: the Cholesky factorisation (forward dynamics' mass matrix, the QP's Hessian, the
//! normal equations of the null-space reduction) and the column-pivoted Householder QR that
//! eliminates linear equalities ([`null_space_qr`]). For the model plant's step, which
//! factorises a mass matrix per arm and a constraint system four times a millisecond, a
//! row-major Cholesky that keeps its pivots' reciprocals ([`cholesky_rows_in_place`]) and the
//! inverse of its factor ([`invert_lower_triangular`]): products instead of substitutions,
//! whose dependent divisions were a quarter of that step (measured, `docs/benchmarks.md`).
//! They are written here rather than taken from nalgebra because they work in place on
//! fixed-capacity blocks and must not allocate (no_std, the hot path).
//!
//! The matrices live in fixed-capacity storage (a leading `n × n` block of a larger array), so
//! nothing here allocates. [`Square`] abstracts over the two layouts in use: row-major
//! `[[T; C]; R]` arrays and nalgebra's column-major `SMatrix`.
use nalgebra::SMatrix;

use crate::math;
use crate::scalar::Real;

/// Element access to the leading block of a fixed-capacity square matrix.
pub trait Square<T: Real> {
    /// Entry (i, j).
    fn at(&self, i: usize, j: usize) -> T;
    /// Sets entry (i, j).
    fn set(&mut self, i: usize, j: usize, value: T);
}

impl<const R: usize, const C: usize, T: Real> Square<T> for [[T; C]; R] {
    #[inline(always)]
    fn at(&self, i: usize, j: usize) -> T {
        self[i][j]
    }
    #[inline(always)]
    fn set(&mut self, i: usize, j: usize, value: T) {
        self[i][j] = value;
    }
}

impl<const N: usize, T: Real> Square<T> for SMatrix<T, N, N> {
    #[inline(always)]
    fn at(&self, i: usize, j: usize) -> T {
        self[(i, j)]
    }
    #[inline(always)]
    fn set(&mut self, i: usize, j: usize, value: T) {
        self[(i, j)] = value;
    }
}

/// The factorisation broke down: pivot `index` (the diagonal entry before its square root) was
/// not above the threshold given to [`cholesky_in_place`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NotPositiveDefinite {
    /// The row/column where it broke down.
    pub index: usize,
    /// The pivot found there (as `f64` whatever the scalar, for the report).
    pub pivot: f64,
}

impl NotPositiveDefinite {
    /// As a crate error naming the matrix.
    pub fn into_error(self, what: &'static str) -> crate::Error {
        crate::Error::NotPositiveDefinite {
            what,
            index: self.index,
            pivot: self.pivot,
        }
    }
}

/// Cholesky `A = L Lᵀ` of the leading `n × n` block, in place: reads the lower triangle of `a`,
/// leaves `L` there (the strict upper triangle is not touched). Fails when a pivot is not
/// greater than `min_pivot` (0 for "positive definite"; a positive value also refuses nearly
/// singular matrices). A NaN pivot fails too.
#[inline]
pub fn cholesky_in_place<M: Square<T>, T: Real>(
    a: &mut M,
    n: usize,
    min_pivot: T,
) -> Result<(), NotPositiveDefinite> {
    for k in 0..n {
        let mut d = a.at(k, k);
        for p in 0..k {
            d -= a.at(k, p) * a.at(k, p);
        }
        if !(d > min_pivot) {
            return Err(NotPositiveDefinite {
                index: k,
                pivot: d.to_f64(),
            });
        }
        let l = math::sqrt(d);
        a.set(k, k, l);
        for i in (k + 1)..n {
            let mut s = a.at(i, k);
            for p in 0..k {
                s -= a.at(i, p) * a.at(k, p);
            }
            a.set(i, k, s / l);
        }
    }
    Ok(())
}

/// Solves `L Lᵀ x = b` in place (`x` holds `b` on entry), with `L` from [`cholesky_in_place`].
#[inline]
pub fn cholesky_solve_in_place<M: Square<T>, T: Real>(l: &M, n: usize, x: &mut [T]) {
    for i in 0..n {
        let mut s = x[i];
        for k in 0..i {
            s -= l.at(i, k) * x[k];
        }
        x[i] = s / l.at(i, i);
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in (i + 1)..n {
            s -= l.at(k, i) * x[k];
        }
        x[i] = s / l.at(i, i);
    }
}

/// `a[..n] · b[..n]` in four interleaved partial sums (vectorised; the summation order
/// differs from a left-to-right sum in the last bits).
#[inline(always)]
pub fn dot_interleaved<T: Real>(a: &[T], b: &[T], n: usize) -> T {
    let (a, b) = (&a[..n], &b[..n]);
    let mut partial = [T::ZERO; 4];
    let (a4, b4) = (a.chunks_exact(4), b.chunks_exact(4));
    let (a_rest, b_rest) = (a4.remainder(), b4.remainder());
    for (x, y) in a4.zip(b4) {
        for k in 0..4 {
            partial[k] += x[k] * y[k];
        }
    }
    let mut tail = T::ZERO;
    for (x, y) in a_rest.iter().zip(b_rest) {
        tail += *x * *y;
    }
    (partial[0] + partial[1]) + (partial[2] + partial[3]) + tail
}

/// Cholesky `A = L Lᵀ` of the leading `n × n` block of row-major rows, in place, as
/// [`cholesky_in_place`] (lower triangle read, `L` left there, same failure rule) but with the
/// pivots' reciprocals kept in `reciprocal[..n]` for [`cholesky_rows_solve_in_place`], and
/// row-by-row dot products over contiguous slices ([`dot_interleaved`]). For the repeated
/// factorisations of a simulation step, where [`cholesky_in_place`]'s element access and
/// dependent divisions are what the time goes to.
#[inline]
pub fn cholesky_rows_in_place<const C: usize, T: Real>(
    a: &mut [[T; C]],
    n: usize,
    min_pivot: T,
    reciprocal: &mut [T],
) -> Result<(), NotPositiveDefinite> {
    for i in 0..n {
        let (done, rest) = a.split_at_mut(i);
        let row = &mut rest[0];
        for k in 0..i {
            let s = row[k] - dot_interleaved(&row[..k], &done[k][..k], k);
            row[k] = s * reciprocal[k];
        }
        let d = row[i] - dot_interleaved(&row[..i], &row[..i], i);
        if !(d > min_pivot) {
            return Err(NotPositiveDefinite {
                index: i,
                pivot: d.to_f64(),
            });
        }
        let l = math::sqrt(d);
        row[i] = l;
        reciprocal[i] = T::ONE / l;
    }
    Ok(())
}

/// Solves `L Lᵀ x = b` in place with `L` and the reciprocal pivots from
/// [`cholesky_rows_in_place`] (multiplications instead of a chain of dependent divisions).
#[inline]
pub fn cholesky_rows_solve_in_place<const C: usize, T: Real>(
    l: &[[T; C]],
    n: usize,
    reciprocal: &[T],
    x: &mut [T],
) {
    for i in 0..n {
        x[i] = (x[i] - dot_interleaved(&l[i][..i], &x[..i], i)) * reciprocal[i];
    }
    // Lᵀx = y by columns of Lᵀ (rows of L): contiguous updates, no dependent sum.
    for i in (0..n).rev() {
        let xi = x[i] * reciprocal[i];
        x[i] = xi;
        for (xk, lik) in x[..i].iter_mut().zip(&l[i][..i]) {
            *xk -= *lik * xi;
        }
    }
}

/// The inverse of the lower-triangular `L` (the leading `n × n` block) into the lower triangle
/// of `inverse` (its strict upper triangle is not touched), given the diagonal's reciprocals
/// (as [`cholesky_rows_in_place`] leaves them). Row by row, each entry of a row independent of
/// the others: products with `L⁻¹` then replace substitutions, whose chains of dependent
/// divisions are latency-bound.
#[inline]
pub fn invert_lower_triangular<M: Square<T>, T: Real>(
    l: &M,
    n: usize,
    reciprocal: &[T],
    inverse: &mut M,
) {
    for i in 0..n {
        let reciprocal = reciprocal[i];
        for j in 0..i {
            let mut s = T::ZERO;
            for k in j..i {
                s += l.at(i, k) * inverse.at(k, j);
            }
            inverse.set(i, j, -(s * reciprocal));
        }
        inverse.set(i, i, reciprocal);
    }
}

/// Most rows of the matrices [`null_space_qr`] works on (the force distribution's unknowns).
pub const QR_MAX_ROWS: usize = crate::grasp::MAX_UNKNOWNS;

/// The result of eliminating `E g = rhs` by [`null_space_qr`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Elimination {
    /// rank(E).
    pub rank: usize,
    /// Dimension of the null space, m − rank.
    pub nullity: usize,
}

/// Eliminates `k ≤ 6` linear equations `E g = rhs` on `m ≤ U` unknowns, given `Eᵀ` in `et`
/// (m × k, destroyed): fills an orthonormal null-space basis `z` (m × nullity), the
/// minimum-norm least-squares solution `g0` and, when given, the pseudo-inverse `pinv` = E⁺
/// (m × k, so that later right-hand sides cost one product). Column-pivoted Householder QR of Eᵀ; the rank is
/// where the pivot falls below 1e-10 of the first. The normal equations of the range part are
/// positive definite by that rank decision; a breakdown of their Cholesky is an `Err`.
pub fn null_space_qr<const U: usize, T: Real>(
    et: &mut [[T; 6]; U],
    m: usize,
    k_eq: usize,
    rhs: &[T; 6],
    z: &mut [[T; U]; U],
    g0: &mut [T; U],
    pinv: Option<&mut [[T; 6]; U]>,
) -> Result<Elimination, NotPositiveDefinite> {
    let mut perm = [0usize, 1, 2, 3, 4, 5];
    let mut vs = [[T::ZERO; U]; 6];
    let mut betas = [T::ZERO; 6];
    let mut rank = 0;
    let mut r00 = T::ZERO;
    for k in 0..m.min(k_eq) {
        let mut best = k;
        let mut best_norm = -T::ONE;
        for c in k..k_eq {
            let nrm: T = (k..m).map(|i| et[i][c] * et[i][c]).sum::<T>();
            if nrm > best_norm {
                best_norm = nrm;
                best = c;
            }
        }
        if best != k {
            perm.swap(k, best);
            for row in et.iter_mut().take(m) {
                row.swap(k, best);
            }
        }
        let norm = math::sqrt(best_norm.max(T::ZERO));
        if k == 0 {
            r00 = norm;
        }
        if norm <= T::tol(1e-10, 4e-5) * r00 || norm == T::ZERO {
            break;
        }
        rank += 1;
        let alpha = if et[k][k] > T::ZERO { -norm } else { norm };
        let v = &mut vs[k];
        for i in 0..m {
            v[i] = if i < k { T::ZERO } else { et[i][k] };
        }
        v[k] -= alpha;
        let vnorm2: T = (k..m).map(|i| v[i] * v[i]).sum::<T>();
        betas[k] = if vnorm2 > T::ZERO {
            T::lit(2.0) / vnorm2
        } else {
            T::ZERO
        };
        // w = vᵀ E (rows k..m), E −= β v wᵀ: loops ordered so the inner one runs over
        // independent columns (vectorised, no floating-point dependency chain).
        let mut w = [T::ZERO; 6];
        for i in k..m {
            for c in k..k_eq {
                w[c] += v[i] * et[i][c];
            }
        }
        for i in k..m {
            let s = betas[k] * v[i];
            for c in k..k_eq {
                et[i][c] -= s * w[c];
            }
        }
    }
    // Q = H₀ H₁ … H_{r−1}: accumulate backwards on the identity, Q ← H_k Q.
    let q = &mut *z; // reuse z as the m × m work matrix, then shift the null-space columns left
    for (i, row) in q.iter_mut().enumerate().take(m) {
        row[..m].fill(T::ZERO);
        row[i] = T::ONE;
    }
    for k in (0..rank).rev() {
        let v = &vs[k];
        let mut w = [T::ZERO; U];
        let w = &mut w[..m];
        for i in k..m {
            let vi = v[i];
            for (wc, &e) in w.iter_mut().zip(&q[i][..m]) {
                *wc += vi * e;
            }
        }
        for i in k..m {
            let s = betas[k] * v[i];
            for (e, &wc) in q[i][..m].iter_mut().zip(w.iter()) {
                *e -= s * wc;
            }
        }
    }
    // First `rank` columns span range(Eᵀ); the rest, null(E).
    let mut q1 = [[T::ZERO; 6]; U];
    for i in 0..m {
        for c in 0..rank {
            q1[i][c] = q[i][c];
        }
        q[i].copy_within(rank..m, 0);
    }
    // Least squares (R₁R₁ᵀ) y = R₁ Πᵀ rhs, G₀ = Q₁ y.
    let mut wp = [T::ZERO; 6];
    for (k, &p) in perm.iter().enumerate().take(k_eq) {
        wp[k] = rhs[p];
    }
    let mut normal = [[T::ZERO; 6]; 6];
    let mut y = [T::ZERO; 6];
    for a in 0..rank {
        for bb in 0..rank {
            normal[a][bb] = (a.max(bb)..k_eq).map(|c| et[a][c] * et[bb][c]).sum::<T>();
        }
        y[a] = (a..k_eq).map(|c| et[a][c] * wp[c]).sum::<T>();
    }
    cholesky_in_place(&mut normal, rank, T::ZERO)?;
    cholesky_solve_in_place(&normal, rank, &mut y);
    for i in 0..m {
        g0[i] = (0..rank).map(|k| q1[i][k] * y[k]).sum::<T>();
    }
    // The pseudo-inverse E⁺ = Q₁ (R₁R₁ᵀ)⁻¹ R₁ Πᵀ, column by column (when asked for).
    let Some(pinv) = pinv else {
        return Ok(Elimination {
            rank,
            nullity: m - rank,
        });
    };
    for (c, &p) in perm.iter().enumerate().take(k_eq) {
        let mut yc = [T::ZERO; 6];
        for a in 0..rank {
            yc[a] = et[a][c];
        }
        cholesky_solve_in_place(&normal, rank, &mut yc);
        for i in 0..m {
            pinv[i][p] = (0..rank).map(|k| q1[i][k] * yc[k]).sum::<T>();
        }
    }
    Ok(Elimination {
        rank,
        nullity: m - rank,
    })
}

/// `A y = b` for a small dense `A` (row-major, by value) by Gaussian elimination with partial
/// pivoting; `None` at an exactly zero pivot (a near-singular `A` passes: check the residual
/// where that matters). The controller's q̈ = J⁻¹ẍ, where nalgebra's generic LU was a tenth
/// of a tick.
pub fn solve_square<const N: usize, T: Real>(mut a: [[T; N]; N], mut b: [T; N]) -> Option<[T; N]> {
    for k in 0..N {
        let p = pivot_row(&a, k);
        if a[p][k] == T::ZERO {
            return None;
        }
        a.swap(k, p);
        b.swap(k, p);
        let inv = T::ONE / a[k][k];
        let pivot = a[k];
        for i in k + 1..N {
            let l = a[i][k] * inv;
            for c in k + 1..N {
                a[i][c] -= l * pivot[c];
            }
            b[i] -= l * b[k];
        }
    }
    let mut y = [T::ZERO; N];
    for i in (0..N).rev() {
        let mut s = b[i];
        for c in i + 1..N {
            s -= a[i][c] * y[c];
        }
        y[i] = s / a[i][i];
    }
    Some(y)
}

/// The determinant of a small dense matrix by Gaussian elimination with partial pivoting (0
/// for a singular one).
pub fn determinant<const N: usize, T: Real>(mut a: [[T; N]; N]) -> T {
    let mut det = T::ONE;
    for k in 0..N {
        let p = pivot_row(&a, k);
        if a[p][k] == T::ZERO {
            return T::ZERO;
        }
        if p != k {
            a.swap(p, k);
            det = -det;
        }
        det *= a[k][k];
        let pivot = a[k];
        for row in a.iter_mut().skip(k + 1) {
            let l = row[k] / pivot[k];
            for c in k + 1..N {
                row[c] -= l * pivot[c];
            }
        }
    }
    det
}

/// The row at or below `k` with the largest |entry| in column `k` (the first such).
#[inline]
fn pivot_row<const N: usize, T: Real>(a: &[[T; N]; N], k: usize) -> usize {
    let mut p = k;
    for i in k + 1..N {
        if math::abs(a[i][k]) > math::abs(a[p][k]) {
            p = i;
        }
    }
    p
}
