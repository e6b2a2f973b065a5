//! Scenario text → parse, validate, build the system description: an error or a value, never
//! a panic, an abort or a hang; a scenario that parses writes back as TOML that parses again.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(s) = coopgrasp_sim::scenario::Scenario::from_toml_str(text, Path::new("fuzz.toml")) {
        let written = toml::to_string(&s).expect("a scenario serialises");
        let back =
            coopgrasp_sim::scenario::Scenario::from_toml_str(&written, Path::new("back.toml"));
        assert!(back.is_ok(), "{written}\n{back:?}");
        let _ = coopgrasp_sim::build::describe(&s);
    }
});
