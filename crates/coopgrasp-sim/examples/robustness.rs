//! The robustness table of `docs/robustness.md`: the paper's controller and the robust one in
//! the uncertainty cases U1–U3 on either plant, 10 s, errors after 1 s.
//!
//! `cargo run --release -p coopgrasp-sim --example robustness -- [rapier|model] [duration]`
use coopgrasp_sim::run::run;
use coopgrasp_sim::scenario::{PlantKind, Scenario};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let plant = match args.get(1).map(String::as_str) {
        Some("model") => PlantKind::Model,
        _ => PlantKind::Rapier,
    };
    let duration: f64 = args.get(2).and_then(|d| d.parse().ok()).unwrap_or(10.0);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    println!("| scenario | case | controller | RMS position (m) | RMS orientation (rad) | max slip, all / after 1 s (m) | dropped | held / margin-relaxed ticks | estimated mass (kg) |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for name in ["paper_two_robots", "paper_three_supports"] {
        for case in 0..=3 {
            for robust in [false, true] {
                let mut s = Scenario::load(root.join(format!("{name}.toml"))).unwrap();
                s.simulation.plant = plant;
                s.apply_uncertainty(case);
                s.controller.robust = robust;
                let row = match run(&s, Some(duration)) {
                    Ok(r) => {
                        let m = &r.summary;
                        format!(
                            "{:.2e} | {:.2e} | {:.2e} / {:.2e} | {} | {} / {} | {}",
                            m.rms_position_error,
                            m.rms_orientation_error,
                            m.max_slip,
                            m.max_slip_settled,
                            m.dropped_at.map_or("no".into(), |t| format!("at {t:.2} s")),
                            m.held_ticks,
                            m.margin_relaxed_ticks,
                            m.estimated_mass.map_or("—".into(), |x| format!("{x:.3}"))
                        )
                    }
                    Err(e) => format!("error: {e} | | | | |"),
                };
                let label = if case == 0 {
                    "nominal".to_string()
                } else {
                    format!("U{case}")
                };
                let ctl = if robust { "robust" } else { "paper" };
                println!("| {name} | {label} | {ctl} | {row} |");
            }
        }
    }
}
