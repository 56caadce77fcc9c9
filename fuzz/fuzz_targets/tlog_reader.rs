//! Fuzz target: see `checks::tlog_reader` in fuzz/checks.rs.
#![no_main]
#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::tlog_reader(data));
