//! A run whose force distribution fails on some ticks finishes: each failed tick holds the last
//! feasible forces and is logged with its status and reason, and the summary counts them by
//! status. The three supports at μ = 0.012 on Rapier: the paper's method (on the 4-facet
//! pyramid) finds no forces on 1022 of 10,000 ticks — its interval of eq. 29 is empty — and the
//! real (circular) cones carry the object anyway.
mod common;
use coopgrasp_sim::output::read_log;
use coopgrasp_sim::run::{run_with, RunOptions};
use coopgrasp_sim::scenario::Positive;

#[test]
fn failed_ticks_are_held_logged_and_counted_and_the_run_finishes() {
    let mut s = common::on_rapier("paper_three_supports.toml");
    for r in &mut s.robots {
        r.contact.mu = Positive(0.012);
    }
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let r = run_with(
        &s,
        &RunOptions {
            mcap: Some(log.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    let summary = &r.summary;
    assert_eq!(summary.steps, 10_000);
    assert!((summary.simulated_time - 10.0).abs() < 1e-9);
    assert!(
        summary.dropped_at.is_none() && !summary.would_slip,
        "{summary:?}"
    );
    let by: Vec<(&str, usize)> = summary
        .non_optimal_by_status
        .iter()
        .map(|(k, n)| (k.as_str(), *n))
        .collect();
    assert_eq!(by, [("not_applicable", 1022)]);
    assert_eq!(summary.held_ticks, 1022);
    // Every failed tick in the samples says why.
    let failed: Vec<_> = r
        .samples
        .iter()
        .filter(|x| !x.status.is_optimal())
        .collect();
    assert_eq!(failed.len(), 1022);
    assert!(failed
        .iter()
        .all(|x| x.held && x.status.to_string().contains("interval [b1, b2]")));
    // The log is complete, its summary says the same, and its /solver messages carry the
    // failed ticks' reasons (at the log rate).
    let contents = read_log(&log).unwrap();
    assert!(contents.complete);
    let logged: serde_json::Value =
        serde_json::from_str(contents.summary.as_deref().unwrap()).unwrap();
    assert_eq!(logged["non_optimal_by_status"]["not_applicable"], 1022);
    let reasons = contents
        .messages
        .iter()
        .filter(|m| m.topic == "/solver")
        .filter(|m| m.data.contains("\"status\":\"not_applicable\"") && m.data.contains("eq. 29"))
        .count();
    assert!(reasons > 50, "{reasons}");
}
