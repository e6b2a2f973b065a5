//! Any bytes as an MCAP log: the messages and metadata, or a typed error — never an abort
//! allocating what a corrupt length claims.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = coopgrasp_sim::output::read_log_bytes(data);
});
