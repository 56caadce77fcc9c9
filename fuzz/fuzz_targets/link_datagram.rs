//! Fuzz target: see `checks::link_datagram` in fuzz/checks.rs.
#![no_main]
#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::link_datagram(data));
