#![no_main]
//! Fuzz target `mcap_structured`: see tests/fuzz_targets/mod.rs.

#[path = "../../tests/fuzz_targets/mod.rs"]
mod targets;

libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::mcap_structured(data));
