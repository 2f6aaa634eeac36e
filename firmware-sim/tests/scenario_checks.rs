//! Every number of a scenario file against its stated range, through the library and the
//! `tessera-sim` binary: each preset number outside its range is refused naming the
//! field; the walls, focal boxes and AP sectors that once slipped through (or panicked,
//! or hung `run`) are refused by every command; the largest building the ranges allow
//! runs; and walls stay out of the fingerprint, so an image trained in one room deploys
//! and boots in a room whose wall moved.

mod common;

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use common::leaves::{numeric_leaves, preset_value};
use common::{SHIPPED_2UE, ok, refused_by_every_command};
use tessera_firmware_sim::bench::room_size::largest_room;
use tessera_firmware_sim::summary::FINGERPRINT_SCOPE;
use tessera_shared::scenario::FIELD_RANGES;
use tessera_shared::{Preset, Scenario};

fn scratch(name: &str) -> PathBuf {
    common::scratch("scenario-checks", name)
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn every_number_of_every_preset_has_a_stated_range_and_is_refused_outside_it() {
    let mut matched = HashSet::new();
    for p in Preset::ALL {
        let base = preset_value(p);
        for leaf in numeric_leaves(&base) {
            let r = leaf.range().unwrap_or_else(|| panic!("{} has no stated range", leaf.field));
            matched.insert(r.field);
            let below = if r.min_excluded { r.min } else { r.min - 1.0 };
            let mut bad = vec![f64::from(below), f64::from(r.max) + 1.0];
            if !leaf.is_integer {
                bad.extend([f64::NAN, 1e30, -1e30]);
            }
            for v in bad {
                let value = match leaf.is_integer {
                    true => toml::Value::Integer(v as i64),
                    false => toml::Value::Float(v),
                };
                assert!(leaf.is_outside_its_range(&value), "{} = {v}", leaf.display());
                let mut t = base.clone();
                leaf.set(&mut t, value);
                let e = Scenario::from_toml(&toml::to_string(&t).unwrap()).unwrap_err();
                let e = e.to_string();
                assert!(leaf.is_named_in(&e), "{}: {} = {v}: {e}", p.name(), leaf.display());
            }
        }
    }
    for r in FIELD_RANGES {
        assert!(matched.contains(r.field), "{} names no number of any preset", r.field);
    }
}

/// The cases that slipped through: accepted with ordinary figures, a panic in `run` and
/// `radiomap` (-1e30), a `run` that hung (-2000).
#[test]
fn out_of_range_walls_focal_boxes_and_sectors_are_refused_by_every_command() {
    let d = scratch("reported");
    type Edit = fn(&mut toml::Value);
    let cases: [(&str, Edit); 5] = [
        ("walls[0].min: must be within -1000 to 1000 m", |t| {
            t["walls"][0]["min"][0] = (-1e30).into()
        }),
        ("walls[0].min: must be within -1000 to 1000 m", |t| {
            t["walls"][0]["min"][0] = (-2000.0).into()
        }),
        ("walls[1].max: must be within -1000 to 1000 m", |t| t["walls"][1]["max"][2] = 1e30.into()),
        ("arrays[0].focal_box.min: must be within -1000 to 1000 m", |t| {
            t["arrays"][0]["focal_box"]["min"][0] = (-1e30).into()
        }),
        ("access_point.sectors[0].look_at: must be within -1000 to 1000 m", |t| {
            t["access_point"]["sectors"][0]["look_at"][0] = 1e30.into()
        }),
    ];
    for (i, (expected, edit)) in cases.into_iter().enumerate() {
        let mut t = preset_value(Preset::Conference2Ue);
        edit(&mut t);
        let file = write(&d, &format!("case{i}.toml"), &toml::to_string(&t).unwrap());
        let err = refused_by_every_command(&file, &d);
        assert!(err.contains(expected), "case {i}: {err}");
    }
}

#[test]
fn the_largest_building_the_ranges_allow_runs_without_a_panic() {
    let d = scratch("largest");
    let file = write(&d, "largest.toml", &largest_room().to_toml());
    let file = file.to_str().unwrap();
    assert!(ok(&["summary", "--scenario", file]).contains("largest-room"));
    let power = ok(&["power", "--scenario", file, "--users", "0,-2;900,-900", "--json"]);
    assert!(!power.contains("null"), "{power}");
    let scene = d.join("scene");
    ok(&["export-scene", "--scenario", file, "--out", scene.to_str().unwrap()]);
    let out = d.join("out");
    let args = ["run", "--method", "heuristic", "--steps", "2", "--json", "--scenario", file];
    let summary = ok(&[&args[..], &["--out", out.to_str().unwrap()]].concat());
    let summary: serde_json::Value = serde_json::from_str(summary.trim()).unwrap();
    assert!(summary["mean_rssi_dbm"].as_f64().is_some_and(f64::is_finite), "{summary}");
    assert!(out.join("heuristic_radiomap.png").exists());
}

/// The decision: walls are physics the device never sees, so they stay out of the
/// fingerprint and the shipped image runs in a room whose partition moved.
#[test]
fn an_image_trained_for_one_room_deploys_and_boots_in_a_room_with_a_moved_wall() {
    let d = scratch("moved-wall");
    let mut moved = Scenario::preset(Preset::Conference2Ue);
    // The partition between the AP's hall and the room, 1 m towards the users.
    moved.walls[6].min[1] -= 1.0;
    moved.walls[6].max[1] -= 1.0;
    assert_ne!(moved, Scenario::preset(Preset::Conference2Ue));
    let file = write(&d, "moved.toml", &moved.to_toml());
    let file = file.to_str().unwrap();
    let fingerprint = |scenario: &str| {
        let text = ok(&["summary", "--scenario", scenario]);
        text.lines().find(|l| l.starts_with("fingerprint")).map(str::to_owned).unwrap()
    };
    let line = fingerprint(file);
    assert_eq!(line, fingerprint("conference-2ue"));
    assert!(line.contains(FINGERPRINT_SCOPE) && FINGERPRINT_SCOPE.contains("walls"), "{line}");
    let flash = d.join("flash.bin");
    let flash = flash.to_str().unwrap();
    let deployed = ok(&["deploy", "--image", SHIPPED_2UE, "--flash", flash, "--scenario", file]);
    assert!(deployed.contains("boot: slot 0"), "{deployed}");
    let out = d.join("out");
    let run = ok(&[
        "run",
        "--method",
        "policy",
        "--flash",
        flash,
        "--scenario",
        file,
        "--steps",
        "2",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let summary: serde_json::Value = serde_json::from_str(run.trim()).unwrap();
    assert_eq!(summary["boot_slot"], 0, "{summary}");
    let boot = summary["boot"].as_str().unwrap();
    assert!(boot.contains("controller runs the learned policy"), "{boot}");
}
