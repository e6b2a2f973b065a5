//! `summary.json` and the CSV series of the seed's Figures 9–14 (object pose, forces, joints).
use std::fmt::Write as _;
use std::path::Path;

use nalgebra::Vector3;

use crate::record::{Sample, Summary};

/// Writes `summary.json` and the CSV series of the seed's Figures 9–14 into `dir`.
pub fn write_outputs(summary: &Summary, samples: &[Sample], dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    std::fs::write(
        dir.join("summary.json"),
        serde_json::to_string_pretty(summary).expect("summaries serialise"),
    )?;
    let n = samples.first().map_or(0, |s| s.planned.len());
    // Figure 9/11: object position and orientation, desired and actual.
    let mut object = String::from("t,x_d,y_d,z_d,x,y,z,yaw_d,pitch_d,roll_d,yaw,pitch,roll,position_error,orientation_error\n");
    // Figure 14: forces per robot, with Σf = F and f_x²+f_y² against μ²f_z².
    let mut forces = String::from("t,F_x,F_y,F_z");
    for j in 0..n {
        let _ = write!(forces, ",f{j}_x,f{j}_y,f{j}_z,f{j}_x_actual,f{j}_y_actual,f{j}_z_actual,f{j}_normal,f{j}_utilisation");
    }
    forces.push_str(",sum_fx,sum_fy,sum_fz\n");
    // Figures 12–13: joint coordinates.
    let mut joints = String::from("t");
    if let Some(s) = samples.first() {
        for (j, q) in s.q.iter().enumerate() {
            for k in 0..q.len() {
                let _ = write!(joints, ",r{j}_q{k}");
            }
        }
    }
    joints.push('\n');
    for s in samples {
        let _ = writeln!(
            object,
            "{:.6},{},{},{},{},{},{},{},{},{},{},{},{},{:e},{:e}",
            s.t,
            s.position_desired.x,
            s.position_desired.y,
            s.position_desired.z,
            s.position.x,
            s.position.y,
            s.position.z,
            s.rpy_desired[0],
            s.rpy_desired[1],
            s.rpy_desired[2],
            s.rpy[0],
            s.rpy[1],
            s.rpy[2],
            s.position_error,
            s.orientation_error
        );
        let _ = write!(
            forces,
            "{:.6},{},{},{}",
            s.t, s.wrench[0], s.wrench[1], s.wrench[2]
        );
        let mut sum = Vector3::zeros();
        for j in 0..n {
            let (p, c) = (&s.planned[j], &s.contacts[j]);
            let a = &c.force;
            sum += p.fixed_rows::<3>(0);
            let _ = write!(
                forces,
                ",{},{},{},{},{},{},{},{}",
                p[0], p[1], p[2], a[0], a[1], a[2], c.normal_force, c.friction_utilisation
            );
        }
        let _ = writeln!(forces, ",{},{},{}", sum.x, sum.y, sum.z);
        let _ = write!(joints, "{:.6}", s.t);
        for q in s.q.iter().flatten() {
            let _ = write!(joints, ",{q}");
        }
        joints.push('\n');
    }
    std::fs::write(dir.join("object.csv"), object)?;
    std::fs::write(dir.join("forces.csv"), forces)?;
    std::fs::write(dir.join("joints.csv"), joints)?;
    Ok(())
}
