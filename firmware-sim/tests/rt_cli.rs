//! The tracer's command-line questions, run through the `tessera-sim` binary.

use std::process::Command;

fn tessera_sim(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_tessera-sim")).args(args).output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

fn json(args: &[&str]) -> serde_json::Value {
    serde_json::from_str(&tessera_sim(args)).unwrap()
}

#[test]
fn power_reports_each_user_and_segment() {
    let focused = json(&["power", "--users", "1,-2;-2,1", "--focus", "1,-2", "--json"]);
    let users = focused["users"].as_array().unwrap();
    assert_eq!(users.len(), 2);
    assert_eq!(users[0]["segment_power_dbm"].as_array().unwrap().len(), 4);
    assert_eq!(users[0]["position"][2], 1.5);
    let rest = json(&["power", "--users", "1,-2;-2,1", "--rest", "--json"]);
    let p = |v: &serde_json::Value, k: usize| v["users"][k]["power_dbm"].as_f64().unwrap();
    assert!(p(&focused, 0) > p(&rest, 0) + 10.0, "{} vs {}", p(&focused, 0), p(&rest, 0));
    let none =
        json(&["power", "--users", "1,-2", "--no-reflectors", "--tile-model", "go", "--json"]);
    assert_eq!(none["users"][0]["power_dbm"], none["users"][0]["wall_power_dbm"]);
    assert_eq!(none["tile_model"], "go");
}

#[test]
fn a_user_inside_a_wall_is_a_clear_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_tessera-sim"))
        .args(["power", "--users", "0,7.5"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("inside wall") && err.contains("plasterboard"), "{err}");
}

#[test]
fn export_scene_writes_a_sionna_scene() {
    let dir = std::env::temp_dir().join(format!("tessera-cli-export-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    tessera_sim(&["export-scene", "--focus", "1,-2", "--out", d]);
    let xml = std::fs::read_to_string(dir.join("scene.xml")).unwrap();
    assert!(xml.contains("itu-radio-material") && xml.contains("meshes/tiles.ply"));
    assert!(dir.join("devices.json").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
