//! `--installation` through the `tessera-sim` binary: the ideal room is the default bit for
//! bit, a drawn room is named in the summary and costs power, its file form reproduces
//! it exactly, and a bad file is refused in one line with nothing written.

mod common;

use common::{ok, tessera_sim};
use serde_json::Value;

fn run_json(out: &std::path::Path, extra: &[&str]) -> (String, Value) {
    let mut args = vec!["run", "--method", "heuristic", "--steps", "20", "--json", "--out"];
    args.push(out.to_str().unwrap());
    args.extend_from_slice(extra);
    let line = ok(&args);
    let summary = serde_json::from_str(line.trim()).unwrap();
    (line, summary)
}

#[test]
fn the_room_as_built_is_named_costs_power_and_round_trips_through_its_file() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let (today, ideal) = run_json(&out, &[]);
    let (explicit, _) = run_json(&out, &["--installation", "ideal"]);
    assert_eq!(explicit, today, "`--installation ideal` is the default");
    assert_eq!(ideal["installation"], serde_json::json!({ "preset": "ideal" }));

    let hobby = ["--installation", "hobby", "--installation-seed", "1"];
    let (_, drawn) = run_json(&out, &hobby);
    assert_eq!(drawn["installation"], serde_json::json!({ "preset": "hobby", "seed": 1 }));
    let loss = ideal["mean_rssi_dbm"].as_f64().unwrap() - drawn["mean_rssi_dbm"].as_f64().unwrap();
    assert!(loss > 3.0, "the hobby room costs {loss} dB");
    assert_eq!(drawn["angle_violations"], 0, "commands stay inside the limits");

    let file = d.path().join("as-built.toml");
    let mut write = vec!["installation"];
    write.extend_from_slice(&hobby);
    write.extend_from_slice(&["--out", file.to_str().unwrap()]);
    ok(&write);
    let again = tessera_sim(&write);
    assert!(!again.status.success(), "an existing installation file is not overwritten");
    let (_, from_file) = run_json(&out, &["--installation", file.to_str().unwrap()]);
    assert_eq!(from_file["mean_rssi_dbm"], drawn["mean_rssi_dbm"], "the file is the same room");
    assert_eq!(from_file["installation"]["file"], file.to_str().unwrap());
    assert_eq!(from_file["installation"]["sha256"].as_str().map(str::len), Some(16));

    let probe =
        ok(&["power", "--users", "1,-2", "--focus", "1,-2", "--json", "--installation", "hobby"]);
    let probe: Value = serde_json::from_str(probe.trim()).unwrap();
    assert_eq!(probe["installation"], serde_json::json!({ "preset": "hobby", "seed": 1 }));
}

#[test]
fn a_bad_installation_is_refused_in_one_line_and_nothing_is_written() {
    let d = tempfile::tempdir().unwrap();
    let file = d.path().join("bad.toml");
    let text = ok(&["installation", "--installation", "hobby"]);
    let bad = text.replacen("offset_deg = ", "offset_deg = 40.0 #", 1);
    std::fs::write(&file, bad).unwrap();
    let other_room = d.path().join("r9.toml");
    std::fs::write(&other_room, &text).unwrap();
    let missing = d.path().join("missing.toml");
    let cases = [
        (
            &file,
            "",
            "invalid installation: tiles[0].theta.offset_deg: must be within -10–10 (got 40)",
        ),
        (
            &other_room,
            "r9",
            "invalid installation: scenario: the file is for `conference-2ue`, not `r9`",
        ),
        (&missing, "", "not a tolerance model either: ideal, machined, hobby"),
    ];
    for (path, scenario, want) in cases {
        let out = d.path().join("out");
        let mut args =
            vec!["run", "--method", "heuristic", "--installation", path.to_str().unwrap()];
        args.extend_from_slice(&["--out", out.to_str().unwrap()]);
        if !scenario.is_empty() {
            args.extend_from_slice(&["--scenario", scenario]);
        }
        let result = tessera_sim(&args);
        assert_eq!(result.status.code(), Some(1), "{want}");
        let err = String::from_utf8(result.stderr).unwrap();
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(want), "{err}");
        assert!(!out.exists(), "nothing is written for a refused installation");
    }
}
