//! Fuzz target: see `checks::frontend_protocol` in fuzz/checks.rs.
#![no_main]
#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::frontend_protocol(data));
