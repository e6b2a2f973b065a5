//! URDF text → the chain between two of its links (the first line names them: `base tip`),
//! its link geometry, and the URDF written back.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let (names, urdf) = text.split_once('\n').unwrap_or(("base_link tool0", text));
    let mut names = names.split_whitespace();
    let base = names.next().unwrap_or("base_link");
    let tip = names.next().unwrap_or("tool0");
    if let Ok(model) = coopgrasp_core::urdf::from_urdf_str(urdf, Path::new("fuzz.urdf"), base, tip)
    {
        let text = coopgrasp_core::urdf::to_string(&model);
        let back = coopgrasp_core::urdf::from_urdf_str(
            &text,
            Path::new("back.urdf"),
            coopgrasp_core::urdf::ROOT_LINK,
            &coopgrasp_core::urdf::tool_link_name(&model),
        );
        assert!(back.is_ok(), "a written URDF loads back: {back:?}");
    }
});
