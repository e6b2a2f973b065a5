//! `summary.json` and the CSV series of the seed's Figures 9–14 (object pose, forces, joints),
//! written row by row as the run goes ([`CsvSeries`]): the memory they take does not grow with
//! the duration.
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use nalgebra::Vector3;

use super::decimal::Decimals;
use crate::record::{Sample, Summary};

/// The three CSV files of a run, open for writing; the header is written with the first row,
/// when the number of contacts and joints is known.
pub struct CsvSeries {
    /// Figures 9/11: object position and orientation, desired and actual.
    object: BufWriter<File>,
    /// Figure 14: forces per robot, with Σf = F and f_x²+f_y² against μ²f_z².
    forces: BufWriter<File>,
    /// Figures 12–13: joint coordinates.
    joints: BufWriter<File>,
    header_written: bool,
    /// The row being written.
    line: Vec<u8>,
    decimals: Decimals,
}

impl CsvSeries {
    /// Creates `object.csv`, `forces.csv` and `joints.csv` in `dir` (created if needed).
    pub fn create(dir: &Path) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let open = |name: &str| File::create(dir.join(name)).map(BufWriter::new);
        Ok(CsvSeries {
            object: open("object.csv")?,
            forces: open("forces.csv")?,
            joints: open("joints.csv")?,
            header_written: false,
            line: Vec::with_capacity(1024),
            decimals: Decimals::new(),
        })
    }

    fn header(&mut self, first: Option<&Sample>) -> std::io::Result<()> {
        self.header_written = true;
        writeln!(self.object, "t,x_d,y_d,z_d,x,y,z,yaw_d,pitch_d,roll_d,yaw,pitch,roll,position_error,orientation_error")?;
        write!(self.forces, "t,F_x,F_y,F_z")?;
        for j in 0..first.map_or(0, |s| s.planned.len()) {
            write!(self.forces, ",f{j}_x,f{j}_y,f{j}_z,f{j}_x_actual,f{j}_y_actual,f{j}_z_actual,f{j}_normal,f{j}_utilisation")?;
        }
        writeln!(self.forces, ",sum_fx,sum_fy,sum_fz")?;
        write!(self.joints, "t")?;
        for (j, q) in first.map_or(&[][..], |s| &s.q[..]).iter().enumerate() {
            for k in 0..q.len() {
                write!(self.joints, ",r{j}_q{k}")?;
            }
        }
        writeln!(self.joints)
    }

    /// Appends the row of `s` to each file (numbers as `{}` writes them; `output/decimal.rs`).
    pub fn write(&mut self, s: &Sample) -> std::io::Result<()> {
        if !self.header_written {
            self.header(Some(s))?;
        }
        let Self { line, decimals, .. } = self;
        // The time, as `{:.6}`, is the same in the three files.
        let mut time = [0u8; 32];
        let time = {
            let mut cursor = &mut time[..];
            write!(cursor, "{:.6}", s.t)?;
            let written = 32 - cursor.len();
            &time[..written]
        };
        let mut numbers = |line: &mut Vec<u8>, values: &[f64]| {
            for &x in values {
                line.push(b',');
                decimals.push(line, x);
            }
        };
        line.clear();
        line.extend_from_slice(time);
        numbers(
            line,
            &[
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
            ],
        );
        writeln!(line, ",{:e},{:e}", s.position_error, s.orientation_error)?;
        self.object.write_all(line)?;
        line.clear();
        line.extend_from_slice(time);
        numbers(line, &[s.wrench[0], s.wrench[1], s.wrench[2]]);
        let mut sum = Vector3::zeros();
        for (p, c) in s.planned.iter().zip(&s.contacts) {
            let a = &c.force;
            sum += p.fixed_rows::<3>(0);
            numbers(
                line,
                &[
                    p[0],
                    p[1],
                    p[2],
                    a[0],
                    a[1],
                    a[2],
                    c.normal_force,
                    c.friction_utilisation,
                ],
            );
        }
        numbers(line, &[sum.x, sum.y, sum.z]);
        line.push(b'\n');
        self.forces.write_all(line)?;
        line.clear();
        line.extend_from_slice(time);
        for q in &s.q {
            numbers(line, q);
        }
        line.push(b'\n');
        self.joints.write_all(line)
    }

    /// Writes what is buffered (and the header of a run without rows).
    pub fn finish(mut self) -> std::io::Result<()> {
        if !self.header_written {
            self.header(None)?;
        }
        for file in [&mut self.object, &mut self.forces, &mut self.joints] {
            file.flush()?;
        }
        Ok(())
    }
}

/// Writes `summary.json` into `dir` (created if needed).
pub fn write_summary(summary: &Summary, dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    std::fs::write(
        dir.join("summary.json"),
        serde_json::to_string_pretty(summary).expect("summaries serialise"),
    )
}

/// Writes `summary.json` and the CSV series of `samples` into `dir` at once (what a run
/// with [`crate::run::RunOptions::csv`] streams as it goes).
pub fn write_outputs(summary: &Summary, samples: &[Sample], dir: &Path) -> std::io::Result<()> {
    write_summary(summary, dir)?;
    let mut series = CsvSeries::create(dir)?;
    for s in samples {
        series.write(s)?;
    }
    series.finish()
}
