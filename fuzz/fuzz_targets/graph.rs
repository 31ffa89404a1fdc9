#![no_main]
//! Fuzz target `graph`: see tests/fuzz_targets/mod.rs.

#[path = "../../tests/fuzz_targets/mod.rs"]
mod targets;

libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::graph(data));
