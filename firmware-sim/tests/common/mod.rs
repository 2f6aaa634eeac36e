//! Helpers shared by the `tessera-sim` command-line tests: run the binary, expect
//! success, make a fresh scratch folder, run every command that reads a scenario, and
//! walk the numbers of a scenario file (`leaves`). Each test file uses some of them.
#![allow(dead_code)]

pub mod leaves;

use std::path::{Path, PathBuf};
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

/// The shipped conference-2ue policy image.
pub const SHIPPED_2UE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/policies/conference-2ue.tsrf");

/// Runs every command that reads a scenario on `file`, each writing under `dir`
/// (`summary`, `power`, `radiomap`, `export-scene`, `deploy --scenario`, `run`): each
/// must refuse it with exit code 1, the same one line, and write nothing. Returns that
/// line.
pub fn refused_by_every_command(file: &Path, dir: &Path) -> String {
    let file = file.to_str().unwrap();
    let (map, scene, flash, out) =
        (dir.join("map.png"), dir.join("scene"), dir.join("flash.bin"), dir.join("out"));
    let path = |p: &PathBuf| p.to_str().unwrap().to_owned();
    let commands: [Vec<String>; 6] = [
        vec!["summary".into()],
        vec!["power".into(), "--users".into(), "0,-2".into(), "--json".into()],
        vec!["radiomap".into(), "--out".into(), path(&map)],
        vec!["export-scene".into(), "--out".into(), path(&scene)],
        vec!["deploy".into(), "--image".into(), SHIPPED_2UE.into(), "--flash".into(), path(&flash)],
        vec!["run".into(), "--method".into(), "heuristic".into(), "--out".into(), path(&out)],
    ];
    let mut first: Option<String> = None;
    for mut args in commands {
        args.extend(["--scenario".into(), file.into()]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = tessera_sim(&args);
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: not one line: {err}");
        match &first {
            Some(f) => assert_eq!(&err, f, "{args:?} refuses differently"),
            None => first = Some(err),
        }
    }
    for p in [&map, &scene, &flash, &out] {
        assert!(!p.exists(), "a refused command wrote {}", p.display());
    }
    first.unwrap_or_default()
}
