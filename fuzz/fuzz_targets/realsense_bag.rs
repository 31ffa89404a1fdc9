#![no_main]
//! Fuzz target `realsense_bag`: see tests/fuzz_targets/mod.rs.

#[path = "../../tests/fuzz_targets/mod.rs"]
mod targets;

libfuzzer_sys::fuzz_target!(|data: &[u8]| targets::realsense_bag(data));
