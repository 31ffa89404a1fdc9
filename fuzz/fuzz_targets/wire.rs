#![no_main]
//! Fuzz target `wire`: see tests/fuzz_targets/mod.rs.

#[path = "../../tests/fuzz_targets/mod.rs"]
mod targets;

libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::wire(data));
