//! `coopgrasp-demo`: prints the paper arm's kinematics and dynamics (see `coopgrasp_sim::demo`).
fn main() -> std::process::ExitCode {
    match coopgrasp_sim::demo::run() {
        Ok(report) => {
            print!("{report}");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::from(1)
        }
    }
}
