//! Helpers shared by the `tessera-sim` command-line tests: run the binary, expect
//! success, make a fresh scratch folder. Each test file uses some of them.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// Runs `tessera-sim args`.
pub fn tessera_sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tessera-sim")).args(args).output().unwrap()
}

/// Stdout of a command that must succeed.
pub fn ok(args: &[&str]) -> String {
    let out = tessera_sim(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// A fresh, empty folder `tessera-{suite}-{pid}-{name}` under the system's temp dir.
pub fn scratch(suite: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tessera-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
