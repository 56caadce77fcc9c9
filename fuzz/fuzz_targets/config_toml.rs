//! Fuzz target: see `checks::config_toml` in fuzz/checks.rs.
#![no_main]
#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::config_toml(data));
