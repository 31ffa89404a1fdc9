#![no_main]
//! Fuzz target `graph_structured`: see tests/fuzz_targets/mod.rs.

#[path = "../../tests/fuzz_targets/mod.rs"]
mod targets;

libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::graph_structured(data));
