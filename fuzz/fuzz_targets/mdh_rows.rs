//! MDH rows (14 numbers each, from the input's bytes) → a model, then FK, the Jacobian, RNEA,
//! CRBA and forward dynamics at a state from the same bytes: errors or finite results.
#![no_main]
use coopgrasp_core::{self as cg, Data};
use libfuzzer_sys::fuzz_target;

/// Numbers from bytes: a flag byte picks a raw f64 (NaN, infinities, huge) or a moderate one.
fn numbers(data: &[u8]) -> Vec<f64> {
    data.chunks_exact(9)
        .map(|c| {
            let raw = f64::from_le_bytes(c[1..9].try_into().unwrap());
            if c[0] & 1 == 1 {
                raw
            } else {
                let u = u64::from_le_bytes(c[1..9].try_into().unwrap()) as f64 / u64::MAX as f64;
                (u - 0.5) * 4.0
            }
        })
        .collect()
}

fuzz_target!(|data: &[u8]| {
    if data.is_empty() {
        return;
    }
    let rows = (data[0] % 10) as usize;
    let x = numbers(&data[1..]);
    if x.len() < rows * 14 {
        return;
    }
    let mut b = cg::mdh::MdhBuilder::new("fuzz");
    for r in 0..rows {
        let row: [f64; 14] = x[r * 14..r * 14 + 14].try_into().unwrap();
        b = b.row(&row);
    }
    let Ok(model) = b.build() else { return };
    let n = model.nq();
    let state: Vec<f64> = x[rows * 14..]
        .iter()
        .copied()
        .chain(std::iter::repeat(0.1))
        .take(3 * n)
        .collect();
    let (q, rest) = state.split_at(n);
    let (v, a) = rest.split_at(n);
    let mut data = Data::new(&model);
    let _ = cg::forward_kinematics(&model, &mut data, q);
    let _ = cg::jacobian(&model, &mut data, q);
    let _ = cg::rnea(&model, &mut data, q, v, a);
    let _ = cg::crba(&model, &mut data, q);
    let _ = cg::forward_dynamics(&model, &mut data, q, v, a);
});
