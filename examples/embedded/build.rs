//! Picks the linker memory map (`COOPGRASP_MEMORY`: `stm32f405`, the default — 1 MiB flash at
//! 0x0800_0000 and 128 KiB RAM, QEMU's `netduinoplus2` — or `mps2`, the same sizes where the
//! MPS2 boards (`mps2-an386`, `mps2-an500`) have memory: flash at 0) for cortex-m-rt's `link.x`.
use std::{env, fs, path::PathBuf};

fn main() {
    println!("cargo:rerun-if-env-changed=COOPGRASP_MEMORY");
    println!("cargo:rerun-if-changed=build.rs");
    if env::var("CARGO_CFG_TARGET_OS").as_deref() != Ok("none") {
        return;
    }
    let flash_origin = match env::var("COOPGRASP_MEMORY").as_deref() {
        Ok("mps2") => "0x00000000",
        Ok("stm32f405") | Err(_) => "0x08000000",
        Ok(other) => panic!("COOPGRASP_MEMORY={other}: expected stm32f405 or mps2"),
    };
    let memory = format!(
        "MEMORY\n{{\n  FLASH : ORIGIN = {flash_origin}, LENGTH = 1024K\n  RAM : ORIGIN = 0x20000000, LENGTH = 128K\n}}\n"
    );
    let out = PathBuf::from(env::var("OUT_DIR").unwrap());
    fs::write(out.join("memory.x"), memory).unwrap();
    println!("cargo:rustc-link-search={}", out.display());
}
