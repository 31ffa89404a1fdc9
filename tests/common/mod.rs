//! Shared by the end-to-end tests that run the built `sharpy` binary.

use std::process::{Command, Output};

/// Runs `sharpy ARGS` from the repository root; a failure stops the test with its output.
pub fn sharpy_ok(args: &[&str]) -> Output {
    let o = Command::new(env!("CARGO_BIN_EXE_sharpy"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the sharpy binary runs");
    assert!(
        o.status.success(),
        "sharpy {args:?}: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}
