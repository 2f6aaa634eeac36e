//! Bad input through the `tessera-sim` binary. Every refusal names the flag or field and
//! the bad value, exits with 1 (a refused input: a file, a number outside its range) or
//! 2 (a malformed command line, clap's usage errors) — never 101 (a panic) or a signal
//! (an abort) — and writes nothing. Property tests sweep scenario files mutated from the
//! presets (every number, walls, focal boxes and AP sectors included) and flag values
//! from the whole f64/u64 range.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::leaves::{numeric_leaves, preset_value};
use common::refused_by_every_command;
use proptest::prelude::*;
use tessera_shared::{Preset, Scenario};

/// What a command did: its exit code (never a signal), stdout and stderr.
struct Outcome {
    code: i32,
    stdout: String,
    stderr: String,
}

/// Runs `tessera-sim args` and checks that it neither panicked nor aborted.
fn tessera_sim(args: &[&str]) -> Outcome {
    let out = Command::new(env!("CARGO_BIN_EXE_tessera-sim")).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let code = out.status.code().unwrap_or_else(|| panic!("{args:?} killed by a signal: {stderr}"));
    assert!(matches!(code, 0..=2), "{args:?} exited {code}: {stderr}");
    Outcome { code, stdout: String::from_utf8_lossy(&out.stdout).into_owned(), stderr }
}

/// A refused input: exit code 1 and one line.
fn refused_in_one_line(args: &[&str], names: &[&str]) {
    let out = tessera_sim(args);
    assert_eq!(out.code, 1, "{args:?} should be refused with exit code 1: {}", out.stderr);
    for n in names {
        assert!(out.stderr.contains(n), "{args:?}: `{n}` not in {}", out.stderr);
    }
    assert_eq!(out.stderr.trim_end().lines().count(), 1, "{args:?}: not one line: {}", out.stderr);
}

/// A malformed command line: exit code 2 with clap's message naming `name`.
fn malformed(args: &[&str], name: &str) {
    let out = tessera_sim(args);
    assert_eq!(out.code, 2, "{args:?} should be a usage error: {}", out.stderr);
    assert!(out.stderr.contains(name), "{args:?}: `{name}` not in {}", out.stderr);
}

fn scratch(name: &str) -> PathBuf {
    common::scratch("bad-input", name)
}

/// Every line is JSON whose numbers are all finite: serde_json writes NaN and ±∞ as
/// `null`, so the only `null` allowed is `boot_slot` ("no policy booted").
fn assert_finite_json(args: &[&str], text: &str) {
    fn walk(key: &str, v: &serde_json::Value, args: &[&str]) {
        match v {
            serde_json::Value::Null => assert_eq!(key, "boot_slot", "{args:?}: `{key}` is null"),
            serde_json::Value::Number(n) => {
                assert!(n.as_f64().is_some_and(f64::is_finite), "{args:?}: `{key}` = {n}")
            }
            serde_json::Value::Array(a) => a.iter().for_each(|x| walk(key, x, args)),
            serde_json::Value::Object(o) => o.iter().for_each(|(k, x)| walk(k, x, args)),
            _ => {}
        }
    }
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line)
            .unwrap_or_else(|e| panic!("{args:?}: not JSON ({e}): {line}"));
        walk("", &v, args);
    }
}

fn write_table(dir: &Path, name: &str, t: &toml::Table) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, toml::to_string(t).unwrap()).unwrap();
    path
}

#[test]
fn run_flag_values_outside_their_range_are_refused_by_name_and_nothing_is_written() {
    let d = scratch("run-flags");
    let out = d.join("out");
    let out_s = out.to_str().unwrap();
    let cases = [
        ("--loc-sigma", "-1"),
        ("--loc-sigma", "nan"),
        ("--loc-sigma", "inf"),
        ("--dropout", "1.5"),
        ("--dropout", "-0.5"),
        ("--dropout", "nan"),
        ("--dropout", "inf"),
        ("--slew-deg-per-s", "-600"),
        ("--slew-deg-per-s", "nan"),
        ("--steps", "0"),
        ("--steps", "4294967295"),
        ("--steps", "100001"),
        ("--seed", "-1"),
        ("--stuck-tile", "-1"),
    ];
    for (flag, value) in cases {
        let args = ["run", "--method", "heuristic", "--out", out_s, flag, value];
        refused_in_one_line(&args, &[&format!("{flag} {value}: must be within")]);
        assert!(!out.exists(), "{flag} {value} wrote {}", out.display());
    }
    for (flag, tile) in [("--stuck-tile", "126"), ("--dead-tile", "99999")] {
        let args = ["run", "--method", "heuristic", "--out", out_s, flag, tile];
        refused_in_one_line(&args, &[flag, tile, "0–125"]);
        assert!(!out.exists(), "{flag} {tile} wrote {}", out.display());
    }
}

#[test]
fn malformed_command_lines_exit_2_with_clap_usage() {
    let d = scratch("usage");
    let out = d.join("out");
    let out_s = out.to_str().unwrap();
    for (args, name) in [
        (&["run", "--out", out_s, "--steps", "ten"][..], "--steps"),
        (&["run", "--out", out_s, "--steps", "1.5"], "--steps"),
        (&["run", "--out", out_s, "--dropout", "half"], "--dropout"),
        (&["run", "--out", out_s, "--tile-model", "xx"], "po, go"),
        (&["run", "--out", out_s, "--bogus"], "--bogus"),
        (&["run", "--out", out_s, "--dropout"], "--dropout"),
        (
            &["deploy", "--image", "x.tsrf", "--flash", out_s, "--sector-size", "4k"],
            "--sector-size",
        ),
        (&["no-such-command"], "no-such-command"),
    ] {
        malformed(args, name);
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
}

#[test]
fn bad_scenario_files_are_refused_naming_the_field() {
    let d = scratch("scenarios");
    type Edit = fn(&mut toml::Value);
    let cases: [(&str, Edit); 8] = [
        ("users.region.x", |t| {
            t["users"]["region"]["x"] = toml::Value::try_from([-3e38, 3e38]).unwrap()
        }),
        ("power_dbm", |t| t["access_point"]["sectors"][0]["power_dbm"] = 1e30.into()),
        ("servo.theta_max_deg", |t| t["servo"]["theta_max_deg"] = 200.0.into()),
        ("servo.phi_offset_max_deg", |t| t["servo"]["phi_offset_max_deg"] = 400.0.into()),
        ("exactly 3 numbers", |t| {
            t["access_point"]["position"] = toml::Value::try_from([0.0, 8.0, 3.8, 1.0]).unwrap()
        }),
        ("unknown field `centre`", |t| {
            let b = t["arrays"][0]["focal_box"].as_table_mut().unwrap();
            b.insert("centre".into(), toml::Value::try_from([0.0, 0.0, 0.0]).unwrap());
        }),
        ("arrays[0]", |t| t["tiles"]["pitch_vertical_m"] = 1.0.into()),
        ("inside wall", |t| {
            t["access_point"]["position"] = toml::Value::try_from([0.0, 7.5, 2.0]).unwrap()
        }),
    ];
    for (i, (needle, edit)) in cases.into_iter().enumerate() {
        let mut t = preset_value(Preset::Conference2Ue);
        edit(&mut t);
        let file = write_table(&d, &format!("case{i}.toml"), t.as_table().unwrap());
        let file = file.to_str().unwrap();
        refused_in_one_line(&["summary", "--scenario", file], &[needle]);
        refused_in_one_line(&["run", "--scenario", file, "--out", file], &[needle]);
    }
}

#[test]
fn non_finite_points_and_empty_user_lists_are_refused() {
    let d = scratch("points");
    let scene = d.join("scene");
    let scene_s = scene.to_str().unwrap();
    let map = d.join("map.png");
    for focus in ["nan,0", "0,inf", "1e39,0"] {
        let value = focus.split(',').find(|c| c.parse::<f32>().is_ok_and(|v| !v.is_finite()));
        let value = value.unwrap_or("1e39");
        refused_in_one_line(&["power", "--users", "0,-2", "--focus", focus], &[value]);
        refused_in_one_line(
            &["radiomap", "--focus", focus, "--out", map.to_str().unwrap()],
            &[value],
        );
        refused_in_one_line(&["export-scene", "--focus", focus, "--out", scene_s], &[value]);
    }
    assert!(!map.exists() && !scene.exists(), "a refused command wrote files");
    refused_in_one_line(&["power", "--users", ""], &["--users"]);
    let txt = d.join("map.txt");
    refused_in_one_line(
        &["radiomap", "--out", txt.to_str().unwrap()],
        &["map.txt", ".png or .svg"],
    );
    let nowhere = d.join("missing").join("map.png");
    refused_in_one_line(&["radiomap", "--out", nowhere.to_str().unwrap()], &["does not exist"]);
    refused_in_one_line(&["power", "--users", "0,nan"], &["nan"]);
}

#[test]
fn summary_toml_loads_back_to_the_same_scenario_and_fingerprint() {
    let d = scratch("summary-toml");
    for p in Preset::ALL {
        let text = tessera_sim(&["summary", "--scenario", p.name(), "--toml"]);
        assert_eq!(text.code, 0, "{}: {}", p.name(), text.stderr);
        let file = d.join(format!("{}.toml", p.name()));
        std::fs::write(&file, &text.stdout).unwrap();
        let back = Scenario::load(&file).unwrap();
        assert_eq!(back, Scenario::preset(p), "{}", p.name());
        let fingerprint = |s: &str| {
            let t = tessera_sim(&["summary", "--scenario", s]).stdout;
            t.lines().find(|l| l.starts_with("fingerprint")).map(str::to_owned)
        };
        let from_file = fingerprint(file.to_str().unwrap());
        assert!(from_file.is_some(), "summary prints a fingerprint");
        assert_eq!(from_file, fingerprint(p.name()), "{}", p.name());
    }
}

/// Numbers from the whole f64 range, with the edges a user reaches by mistake.
fn any_number() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>(),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-1.0),
        Just(1e30),
        Just(-3e38),
        -20.0..20.0f64,
    ]
}

/// A flag value: a number from the whole f64 or u64 range, as the user would type it.
fn any_flag_value() -> impl Strategy<Value = String> {
    prop_oneof![
        any_number().prop_map(|v| v.to_string()),
        any::<u64>().prop_map(|v| v.to_string()),
        (0u64..300).prop_map(|v| v.to_string()),
        Just("-1".to_owned()),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    /// A number out of its stated range is refused naming the field; whatever refuses a
    /// file, every command that reads a scenario refuses it alike.
    #[test]
    fn mutated_scenario_files_are_refused_by_every_command_alike_or_give_finite_results(
        preset in 0..Preset::ALL.len(),
        pick in any::<prop::sample::Index>(),
        value in any_number(),
        as_integer in any::<bool>(),
    ) {
        let d = scratch("mutated");
        let mut t = preset_value(Preset::ALL[preset]);
        let leaves = numeric_leaves(&t);
        let leaf = pick.get(&leaves);
        let value = if as_integer && value.is_finite() {
            toml::Value::Integer(value.clamp(i64::MIN as f64, i64::MAX as f64) as i64)
        } else {
            toml::Value::Float(value)
        };
        let outside = leaf.is_outside_its_range(&value);
        leaf.set(&mut t, value.clone());
        let file = write_table(&d, "room.toml", t.as_table().unwrap());
        let summary = tessera_sim(&["summary", "--scenario", file.to_str().unwrap()]);
        if outside {
            prop_assert!(
                summary.code == 1 && leaf.is_named_in(&summary.stderr),
                "{} = {value}: {}", leaf.display(), summary.stderr
            );
        }
        if summary.code == 0 {
            let file = file.to_str().unwrap();
            let args = ["power", "--scenario", file, "--users", "0,-2;1,-4", "--json"];
            let out = tessera_sim(&args);
            if out.code == 0 {
                assert_finite_json(&args, &out.stdout);
            }
        } else {
            prop_assert_eq!(refused_by_every_command(&file, &d), summary.stderr);
        }
    }

    #[test]
    fn deploy_layout_and_cut_flags_from_the_whole_range_are_refused_or_deploy(
        flag in prop::sample::select(vec!["--sector-size", "--slot-sectors", "--cut-after-bytes"]),
        value in any_flag_value(),
    ) {
        let d = scratch("deploy-flags");
        let flash = d.join("flash.bin");
        let image = concat!(env!("CARGO_MANIFEST_DIR"), "/policies/conference-2ue.tsrf");
        let args = ["deploy", "--image", image, "--flash", flash.to_str().unwrap(), flag, &value];
        let out = tessera_sim(&args);
        if out.code == 0 {
            prop_assert!(out.stdout.contains("boot:"), "{args:?}: {}", out.stdout);
        } else {
            prop_assert!(!flash.exists(), "{args:?} refused but wrote the flash");
        }
    }

    #[test]
    fn focal_points_from_the_whole_range_are_refused_or_give_finite_powers(
        x in any_number(),
        y in any_number(),
    ) {
        let focus = format!("{x},{y}");
        let args = ["power", "--users", "0,-2", "--focus", focus.as_str(), "--json"];
        let out = tessera_sim(&args);
        if out.code == 0 {
            assert_finite_json(&args, &out.stdout);
        }
    }

    #[test]
    fn run_flags_from_the_whole_range_are_refused_or_give_finite_results(
        flag in prop::sample::select(vec![
            "--loc-sigma", "--dropout", "--slew-deg-per-s", "--stuck-tile", "--dead-tile",
            "--seed", "--steps",
        ]),
        value in any_flag_value(),
    ) {
        let d = scratch("flags");
        let out_dir = d.join("out");
        // A valid --steps runs at most 3 ticks here; everything else runs 2.
        let value = match (flag, value.parse::<u64>()) {
            ("--steps", Ok(n @ 1..=100_000)) => (n % 3 + 1).to_string(),
            _ => value,
        };
        let mut args = vec!["run", "--method", "heuristic", "--json", "--out"];
        args.push(out_dir.to_str().unwrap());
        if flag != "--steps" {
            args.extend(["--steps", "2"]);
        }
        args.extend([flag, value.as_str()]);
        let out = tessera_sim(&args);
        if out.code == 0 {
            assert_finite_json(&args, &out.stdout);
        } else {
            assert!(out.stderr.contains(flag), "{args:?}: {}", out.stderr);
        }
    }
}
