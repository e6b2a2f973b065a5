//! The README's main job until the cooperative simulation exists: the paper arm's kinematics,
//! inverse kinematics and dynamics along a short joint trajectory, printed as a table.
use std::fmt::Write;

use coopgrasp_core::{self as core_, Data, IkSettings};

/// Runs the demo and returns the report.
pub fn run() -> Result<String, Box<dyn std::error::Error>> {
    let model = core_::paper_arm();
    let mut data = Data::new(&model);
    let mut out = String::new();
    writeln!(
        out,
        "paper arm (seed Tables 2-3, see docs/paper-arm.md): {} joints, {:.1} kg moving",
        model.nq(),
        model.total_mass()
    )?;
    writeln!(
        out,
        "{:>5} | {:>28} | {:>10} | {:>52} | {:>9}",
        "t [s]", "tool position [m]", "IK err [m]", "gravity torques [N·m | N]", "KE [J]"
    )?;
    for k in 0..=10 {
        let t = k as f64 * 0.5;
        let q = [
            0.6 * t.sin(),
            0.3 * (0.7 * t).sin(),
            0.4 + 0.2 * t.cos(),
            0.5 * t.sin(),
            0.8 + 0.3 * t.cos(),
            -0.4 * t.sin(),
        ];
        let v = [
            0.6 * t.cos(),
            0.21 * (0.7 * t).cos(),
            -0.2 * t.sin(),
            0.5 * t.cos(),
            -0.3 * t.sin(),
            -0.4 * t.cos(),
        ];
        let tool = core_::forward_kinematics(&model, &mut data, &q)?;
        let seed = [q[0] + 0.1, q[1] - 0.1, q[2], q[3] + 0.1, q[4], q[5] - 0.1];
        let sol = core_::ik(&model, &mut data, &tool, &seed, &IkSettings::default())?;
        let back = core_::forward_kinematics(&model, &mut data, &sol.q)?;
        let ik_err = (back.translation.vector - tool.translation.vector).norm();
        let g: Vec<f64> = core_::gravity_torques(&model, &mut data, &q)?.to_vec();
        let ke = core_::kinetic_energy(&model, &mut data, &q, &v)?;
        let p = tool.translation.vector;
        let g_str: Vec<String> = g.iter().map(|x| format!("{x:7.2}")).collect();
        writeln!(
            out,
            "{t:5.2} | {:8.4} {:8.4} {:8.4}   | {ik_err:10.2e} | {} | {ke:9.4}",
            p.x,
            p.y,
            p.z,
            g_str.join(" ")
        )?;
    }
    Ok(out)
}
