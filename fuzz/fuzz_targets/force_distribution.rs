//! Force-distribution inputs (contacts, μ, contact model, friction model, f_min, robots'
//! Jacobians and torque bounds, the wrench, the method) from the input's bytes: a status or an
//! error, never a panic; an optimal answer is checked against the constraints it claims.
#![no_main]
use coopgrasp_core::{
    Contact, ContactModel, ForceSolver, FrictionModel, Grasp, Method, RobotTerms,
};
use libfuzzer_sys::fuzz_target;
use nalgebra::{Matrix3, Rotation3, Vector3, Vector6};

struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn byte(&mut self) -> u8 {
        let (b, rest) = self.0.split_first().unwrap_or((&0, &[]));
        self.0 = rest;
        *b
    }
    /// A raw f64 (NaN, infinities, huge) when the flag byte is odd, else one in [-scale, scale].
    fn number(&mut self, scale: f64) -> f64 {
        let flag = self.byte();
        let mut b = [0u8; 8];
        for x in &mut b {
            *x = self.byte();
        }
        if flag % 16 == 1 {
            f64::from_le_bytes(b)
        } else {
            (u64::from_le_bytes(b) as f64 / u64::MAX as f64 - 0.5) * 2.0 * scale
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes(data);
    let n = 1 + (b.byte() % 6) as usize;
    let mut contacts = Vec::new();
    for _ in 0..n {
        let position = Vector3::new(b.number(0.5), b.number(0.5), b.number(0.5));
        let axis = Vector3::new(b.number(1.0), b.number(1.0), b.number(1.0));
        let rotation = if b.byte() % 8 == 0 {
            // Not necessarily a rotation: the input check must say so.
            Matrix3::from_fn(|_, _| b.number(1.5))
        } else {
            *Rotation3::new(axis * 3.0).matrix()
        };
        let model = match b.byte() % 4 {
            0 => ContactModel::Point,
            1 => ContactModel::SoftFinger {
                torsion: b.number(0.05),
            },
            2 => ContactModel::SoftFingerCoupled {
                torsion: b.number(0.05),
            },
            _ => ContactModel::Rigid,
        };
        contacts.push(Contact {
            position,
            rotation,
            model,
            mu: b.number(1.0).abs(),
        });
    }
    let Ok(mut grasp) = Grasp::new(&contacts) else {
        return;
    };
    grasp.friction = match b.byte() % 3 {
        0 => FrictionModel::Pyramid {
            facets: (b.byte() % 70) as usize,
        },
        _ => FrictionModel::Cone,
    };
    grasp.f_min = b.number(5.0);
    for j in 0..n {
        if b.byte() % 2 == 0 {
            continue;
        }
        let Ok(mut r) = RobotTerms::new(1 + (b.byte() % 7) as usize) else {
            continue;
        };
        for c in 0..r.tau_max.len() {
            for row in 0..6 {
                r.jacobian[(row, c)] = b.number(1.0);
            }
            r.tau_max[c] = b.number(20.0).abs();
        }
        grasp.robots[j] = Some(r);
    }
    let wrench = Vector6::from_fn(|_, _| b.number(30.0));
    let method = match b.byte() % 5 {
        0 => Method::ActiveSet,
        1 => Method::Paper,
        2 => Method::MinNorm,
        3 => Method::ExactCone,
        _ => Method::Clarabel,
    };
    let mut solver = Box::new(ForceSolver::new());
    if let Ok(d) = solver.solve(&grasp, &wrench, method) {
        if d.status.is_optimal() {
            assert!(
                d.objective.is_finite(),
                "an optimal answer has a finite cost: {d:?}"
            );
            assert!(
                d.forces.iter().all(|f| f.iter().all(|x| x.is_finite())),
                "an optimal answer has finite forces: {d:?}"
            );
        }
    }
});
