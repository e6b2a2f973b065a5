//! One classical Runge–Kutta step of q̈ = a(q, q̇): the reference integrator of the core's and
//! the sim's tests and of `scripts/rapier-precision`, each including this file by path.

/// `x + s d`, element-wise.
fn add(x: &[f64], d: &[f64], s: f64) -> Vec<f64> {
    x.iter().zip(d).map(|(a, b)| a + s * b).collect()
}

/// Advances `(q, v)` by `h` under the accelerations `a(q, v)` (RK4).
pub fn rk4_step(
    q: &mut [f64],
    v: &mut [f64],
    h: f64,
    mut a: impl FnMut(&[f64], &[f64]) -> Vec<f64>,
) {
    let a1 = a(q, v);
    let (q2, v2) = (add(q, v, h / 2.0), add(v, &a1, h / 2.0));
    let a2 = a(&q2, &v2);
    let (q3, v3) = (add(q, &v2, h / 2.0), add(v, &a2, h / 2.0));
    let a3 = a(&q3, &v3);
    let (q4, v4) = (add(q, &v3, h), add(v, &a3, h));
    let a4 = a(&q4, &v4);
    for k in 0..q.len() {
        q[k] += h / 6.0 * (v[k] + 2.0 * v2[k] + 2.0 * v3[k] + v4[k]);
        v[k] += h / 6.0 * (a1[k] + 2.0 * a2[k] + 2.0 * a3[k] + a4[k]);
    }
}
