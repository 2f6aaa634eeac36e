//! `report` from synthetic run folders of the paper plan: exact table rows, JSON keys and
//! values, missing runs, the flatness verdict and the seed pooling.

use std::fs;
use std::path::{Path, PathBuf};

use clap::ValueEnum;
use serde_json::{Value, json};
use tessera_firmware_sim::report::readme::check_blocks;
use tessera_trainer::args::TrainMethod;
use tessera_trainer::study::plan::{Plan, PlanOptions, SweepPreset};
use tessera_trainer::study::report::results::{
    Flatness, Results, entries_from_results, flatness, pooled, sample_std,
};
use tessera_trainer::study::report::tables::readme_blocks;
use tessera_trainer::study::report::{ReportArgs, report};
use tessera_trainer::study::state::FINISHED;

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tessera-report-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

/// A finished job folder: `eval.json` with `(method, mean, std)` per seed, a ticks CSV
/// for seed 0, and for training runs `args.toml` + `metrics.csv` with `returns`.
fn finished(dir: &Path, evals: &[(&str, f64, f64)], training: Option<(&str, u64, &[f64])>) {
    let eval = dir.join("eval");
    fs::create_dir_all(&eval).unwrap();
    let seeds: Vec<Value> = evals
        .iter()
        .enumerate()
        .map(|(i, (m, mean, std))| json!({"method": m, "seed": i, "mean_rssi_dbm": mean, "std_rssi_dbm": std}))
        .collect();
    fs::write(eval.join("eval.json"), serde_json::to_string(&seeds).unwrap()).unwrap();
    for (m, mean, _) in evals {
        let mut csv =
            String::from("tick,x_0,y_0,rssi_0_dbm,x_1,y_1,rssi_1_dbm,mean_rssi_dbm,allocation\n");
        for t in 0..10 {
            csv.push_str(&format!("{t},0,0,{},1,1,{},{mean},0 1 0 1\n", mean - 1.0, mean + 1.0));
        }
        fs::write(eval.join(format!("ticks_{m}_0.csv")), csv).unwrap();
    }
    if let Some((method, episodes, returns)) = training {
        fs::write(
            dir.join("args.toml"),
            format!(
                "scenario = \"conference-2ue\"\nmethod = \"{method}\"\nepisodes = {episodes}\n"
            ),
        )
        .unwrap();
        let mut csv = String::from("global_step,episodic_return,mean_rssi_dbm\n");
        for (i, r) in returns.iter().enumerate() {
            csv.push_str(&format!("{},{r},-70\n", (i + 1) * 1600));
        }
        fs::write(dir.join("metrics.csv"), csv).unwrap();
        fs::write(
            dir.join("wall_time.csv"),
            "phase,seconds,ok\ntrain,100.0,true\neval,10.0,true\n",
        )
        .unwrap();
    }
    fs::write(dir.join(FINISHED), "").unwrap();
}

/// Panics unless every one of `rows` is a whole line of `text`.
fn assert_lines(text: &str, rows: &[&str]) {
    for row in rows {
        assert!(text.lines().any(|l| l == *row), "no row\n{row}\nin\n{text}");
    }
}

#[test]
fn pooling_and_flatness() {
    let s = pooled(&[(-64.0, 1.0), (-66.0, 1.0)]).unwrap();
    assert_eq!((s.mean, s.seeds), (-65.0, 2));
    assert!((s.std - 2f64.sqrt()).abs() < 1e-12);
    assert_eq!(pooled(&[]), None);
    let flat: Vec<(f64, f64)> =
        (0..100).map(|i| (f64::from(i), (f64::from(i) / 10.0).min(5.0))).collect();
    assert!(matches!(flatness(&flat), Flatness::Flat { .. }), "{:?}", flatness(&flat));
    let rising: Vec<(f64, f64)> = (0..100).map(|i| (f64::from(i), f64::from(i))).collect();
    match flatness(&rising) {
        Flatness::Moving { change, range } => {
            assert!((change - 19.0).abs() < 1e-9 && range == 99.0, "{change} {range}")
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(flatness(&rising[..10]), Flatness::TooShort);
    assert_eq!(flatness(&[]), Flatness::TooShort);
}

#[test]
fn report_tables_json_and_missing_runs() {
    let root = temp("synthetic");
    let runs = root.join("runs");
    fs::create_dir_all(&runs).unwrap();
    fs::write(
        runs.join("sweep.json"),
        r#"{"preset": "paper", "episodes": null, "training_seeds": [1]}"#,
    )
    .unwrap();
    fs::create_dir_all(runs.join("sessions")).unwrap();
    fs::write(
        runs.join("sessions/0.000000000-shard0of1-1.csv"),
        "started_unix_s,elapsed_s,shard,jobs,ran,failed\n0,123.0,0/1,1,3,0\n",
    )
    .unwrap();
    let flat: Vec<f64> = (0..200).map(|i| f64::from(i.min(100)) + f64::from(i % 2)).collect();
    let rising: Vec<f64> = (0..50).map(f64::from).collect();
    finished(
        &runs.join("conference-2ue__allocator__n2__sigma0__seed1"),
        &[("allocator", -64.0, 1.0), ("allocator", -66.0, 1.0)],
        Some(("allocator", 3200, &flat)),
    );
    finished(
        &runs.join("conference-4ue__allocator__n2__sigma0__seed1"),
        &[("allocator", -67.0, 2.0)],
        Some(("allocator", 800, &rising)),
    );
    finished(
        &runs.join("conference-2ue__references__sigma0"),
        &[
            ("heuristic", -70.0, 3.0),
            ("oracle", -60.0, 1.0),
            ("static", -80.0, 2.0),
            ("none", -100.0, 0.5),
        ],
        None,
    );
    finished(
        &runs.join("conference-2ue__allocator__n2__sigma0.5__tracked__seed1"),
        &[("allocator", -69.0, 0.0)],
        Some(("allocator", 1000, &flat)),
    );
    finished(
        &runs.join("conference-2ue__references__sigma0.5__tracked"),
        &[("heuristic", -73.0, 0.0)],
        None,
    );
    let notes = root.join("notes.md");
    fs::write(&notes, "## Discussion\n\nWhy the numbers differ.\n").unwrap();
    let docs = root.join("docs");
    let empty_readme = "# Results\n\n<!-- results-methods:begin -->\n<!-- results-methods:end -->\n\n\
                        text\n\n<!-- results-ablations:begin -->\n<!-- results-ablations:end -->\n";
    let readme = root.join("README.md");
    fs::write(&readme, empty_readme).unwrap();
    let args = ReportArgs {
        runs: runs.clone(),
        out: docs.clone(),
        notes: Some(notes),
        readme: Some(readme.clone()),
        from_json: None,
    };
    let summary = report(&args).unwrap();
    let one_seed = PlanOptions { training_seeds: Some(vec![1]), ..PlanOptions::default() };
    let plan = Plan::new(SweepPreset::Paper, &one_seed).unwrap();
    let md = fs::read_to_string(docs.join("RESULTS.md")).unwrap();
    let has_no_allocator = TrainMethod::value_variants().iter().any(|m| m.name() == "no-allocator");
    let no_allocator = if has_no_allocator {
        "| no-allocator | 2 | — | 1 (all missing) | missing | missing | -68.04 | — |"
    } else {
        "| no-allocator | 2 | — | — | not in this sweep | — | -68.04 | — |"
    };
    assert_lines(
        &md,
        &[
            "| allocator | 2 | 3200 | 1 | -65.00 | -65.00 | -65.23 | +0.23 |",
            "| no-compat | 2 | — | 1 (all missing) | missing | missing | -66.63 | — |",
            "| heuristic | 2 | — | — | -70.00 | — | — | — |",
            "| heuristic-step | 2 | — | — | missing | — | — | — |",
            "| none | 2 | — | — | -100.00 | — | — | — |",
            no_allocator,
            "| allocator | 4 | 800 | 1 | -67.00 | -67.00 | -66.62 | -0.38 |",
            "| oracle | 4 | — | — | missing | — | — | — |",
            "| per-user loss from 2 to 4 users (allocator) | 2.00 | — | — | 1.39 | yes |",
            "| allocator − no-compat, 2 users | — | — | — | 1.40 | — |",
            "| reward exponents n = 0…4: max − min of the means | — | — | — | 0.81 | — |",
            "| aperture 99 − 45 tiles per array (allocator, r11 − r5) | — | — | — | 1.67 | — |",
            "| loss at σ = 0.5 m against σ = 0, held (allocator) | — | — | — | 12.74 | — |",
            "| loss at σ = 0.5 m against σ = 0, tracked (allocator) | 4.00 | — | — | — | — |",
            "| allocator − heuristic at σ = 0.5 m, both tracked | 4.00 | — | — | — | — |",
            "| r5 | 45 | — | missing | -66.43 | missing | missing | missing | missing |",
            "| r7 | 63 | 3200 | -65.00 | -65.22 | -70.00 | -60.00 | -80.00 | -100.00 |",
            "| 0 | — | 1 (all missing) | missing | missing |",
            "| 2 | 3200 | 1 | -65.00 | -65.00 |",
            "| 0 | 3200 | -65.00 | 0.00 | 0.00 | -65.00 | 0.00 | -70.00 | 0.00 | -70.00 | 0.00 |",
            "| 0.5 | — | missing | — | 12.74 | -69.00 | 4.00 | missing | — | -73.00 | 3.00 |",
            "| conference-4ue__allocator__n2__sigma0__seed1 | 800 | **no: below 3200** | still moving (trend +9.00 of range 49.00) | 100 | 10 |",
            "| conference-2ue__no-compat__n2__sigma0__seed1 | Fresh | methods/no-compat |",
            "| r11__references__sigma0 | Fresh | aperture/heuristic, aperture/oracle, aperture/static, aperture/none |",
        ],
    );
    let flat_row = md
        .lines()
        .find(|l| l.starts_with("| conference-2ue__allocator__n2__sigma0__seed1 |"))
        .unwrap();
    assert!(
        flat_row.starts_with(
            "| conference-2ue__allocator__n2__sigma0__seed1 | 3200 | yes | flat (trend"
        ),
        "{flat_row}"
    );
    assert!(md.trim_end().ends_with("## Discussion\n\nWhy the numbers differ."), "notes appended");
    let missing_jobs = plan.jobs.len() - 5;
    assert!(
        md.contains(&format!("{missing_jobs} of {} jobs have no results yet", plan.jobs.len())),
        "{md}"
    );
    assert!(
        md.contains("train + eval, every attempt): 330 s")
            && md.contains("Sweep invocations: 1, 123 s"),
        "{md}"
    );
    for f in [
        "training_2ue.png",
        "training_4ue.png",
        "eval_methods_2ue.png",
        "methods_2ue.png",
        "methods_4ue.png",
        "aperture.png",
        "reward_exponent.png",
        "eval_aperture.png",
        "localization_loss.png",
        "eval_localization_tracked.png",
    ] {
        let bytes = fs::read(docs.join("figures").join(f)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{f}");
    }
    assert!(md.contains("figures/eval_reward_exponent.png"), "{md}");

    let json: Value =
        serde_json::from_str(&fs::read_to_string(docs.join("results.json")).unwrap()).unwrap();
    let entries = json["entries"].as_array().unwrap();
    assert_eq!(entries.len(), plan.rows.len());
    let first = &entries[0];
    let keys = [
        "experiment",
        "method",
        "users",
        "aperture",
        "reward_exponent",
        "loc_sigma_m",
        "episodes",
        "mean_rssi_dbm",
        "std_rssi_dbm",
    ];
    for k in keys {
        assert!(first.get(k).is_some(), "{k} in {first}");
    }
    assert_eq!(
        (&first["experiment"], &first["method"], &first["users"], &first["aperture"]),
        (&json!("methods"), &json!("allocator"), &json!(2), &json!("r7"))
    );
    assert_eq!(
        (&first["reward_exponent"], &first["loc_sigma_m"], &first["episodes"]),
        (&json!(2.0), &json!(0.0), &json!(3200))
    );
    assert_eq!(first["mean_rssi_dbm"], -65.0);
    assert!((first["std_rssi_dbm"].as_f64().unwrap() - 2f64.sqrt()).abs() < 1e-12);
    assert_eq!(first["status"], "ok");
    assert_eq!(
        (&first["training_seeds"], &first["per_seed_mean_rssi_dbm"], &first["seed_std_db"]),
        (&json!([1]), &json!([-65.0]), &json!(0.0))
    );
    assert_eq!(first["jobs"], json!(["conference-2ue__allocator__n2__sigma0__seed1"]));
    assert!(md.contains("--training-seeds 1 --ablation-seeds 1`"), "{md}");
    assert!(!md.contains("not part of this sweep"), "{md}");
    let loc = entries
        .iter()
        .find(|e| {
            e["experiment"] == "localization"
                && e["method"] == "allocator"
                && e["loc_sigma_m"] == 0.1
        })
        .expect("σ = 0.1 listed exactly");
    assert_eq!((&loc["status"], &loc["mean_rssi_dbm"]), (&json!("missing"), &Value::Null));
    let oks = entries.iter().filter(|e| e["status"] == "ok").count();
    // allocator-2ue rows: methods, aperture, reward, localization; allocator-4ue: 1;
    // 2ue σ=0 references: 4 in methods + 4 in aperture (r7) + heuristic in localization;
    // σ = 0.5 tracked: allocator + heuristic.
    assert_eq!(oks, 4 + 1 + 4 + 4 + 1 + 2);
    let tracked = entries.iter().filter(|e| e["fix_tracking"] == true).count();
    assert_eq!(tracked, 12);
    assert_eq!(json["missing_jobs"].as_array().unwrap().len(), missing_jobs);
    assert!(summary.contains(&format!("{} missing", plan.rows.len() - oks)), "{summary}");

    // The README's blocks, in README typography, and the same from `results.json` alone.
    let written = fs::read_to_string(&readme).unwrap();
    assert_lines(
        &written,
        &[
            "| method | 2 users (dBm) | 4 users (dBm) | paper, 2 / 4 users (dBm) |",
            "| allocator | −65.00 (1 seed) | −67.00 (1 seed) | −65.23 / −66.62 |",
            "| no-compat | missing | missing | −66.63 / −70.16 |",
            "| random | missing | missing | — |",
            "| heuristic | −70.00 | missing | — |",
            "| ablation (allocator, 2 users, 3200 episodes) | ours | paper |",
            "| aperture r5 / r7 / r9 / r11 (dBm) | — / −65.00 / — / — | −66.43 / −65.22 / −64.85 / −64.76 |",
            "| heuristic on the same apertures (dBm) | — / −70.00 / — / — | — |",
            "| reward exponents: band of the means (dB) | — | 0.81 |",
            "| localization loss, tracked (dB) | — / — / 4.00 / — / — / — | — |",
        ],
    );
    assert!(
        written.contains("Learned methods: 3200 / 800 episodes, training seeds 1."),
        "{written}"
    );
    assert!(
        written.contains(
            "sweep's invocations: 0.03 h; by the jobs' train and eval subprocesses, summed: 0.09 h."
        ),
        "{written}"
    );
    assert!(written.contains("\ntext\n"), "the prose between the blocks stays");
    let again = root.join("README-again.md");
    fs::write(&again, empty_readme).unwrap();
    let from_json = ReportArgs {
        runs: root.join("nonexistent"),
        out: root.join("unused"),
        notes: None,
        readme: Some(again.clone()),
        from_json: Some(docs.join("results.json")),
    };
    report(&from_json).unwrap();
    assert_eq!(fs::read_to_string(&again).unwrap(), written);
    assert!(!root.join("unused").exists(), "--from-json writes the README only");
    let _ = fs::remove_dir_all(&root);
}

/// README.md's results tables are what `report --from-json docs/results.json --readme
/// README.md` writes: no figure in them is typed by hand or left stale.
#[test]
fn the_readme_results_tables_match_docs_results_json() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let results: Results =
        serde_json::from_str(&fs::read_to_string(root.join("docs/results.json")).unwrap()).unwrap();
    let blocks = readme_blocks(&results).unwrap();
    let readme = fs::read_to_string(root.join("README.md")).unwrap();
    if let Err(stale) = check_blocks(&readme, &blocks) {
        panic!("README.md against docs/results.json: {stale}");
    }
}

#[test]
fn sample_std_is_the_n_minus_one_std() {
    assert_eq!(sample_std(&[-62.0, -63.0, -64.0]), Some(1.0));
    assert_eq!(sample_std(&[-66.0]), Some(0.0));
    assert_eq!(sample_std(&[]), None);
    assert!((sample_std(&[-66.0, -68.0]).unwrap() - 2f64.sqrt()).abs() < 1e-12);
}

/// A `methods` sweep at training seeds 1, 2, 3: each row aggregates its seeds' runs, a
/// missing seed is listed, and there are no ablations.
#[test]
fn report_aggregates_over_training_seeds() {
    let root = temp("seeds");
    let runs = root.join("runs");
    fs::create_dir_all(&runs).unwrap();
    fs::write(runs.join("sweep.json"), r#"{"preset": "methods", "training_seeds": [1, 2, 3]}"#)
        .unwrap();
    let curve: Vec<f64> = (0..200).map(f64::from).collect();
    let training = Some(("allocator", 3200, curve.as_slice()));
    // 2 users: every seed, each pooled over two evaluation seeds (−61/−63 → −62, …).
    for (seed, mean) in [(1, -62.0), (2, -63.0), (3, -64.0)] {
        let evals = [("allocator", mean + 1.0, 1.0), ("allocator", mean - 1.0, 1.0)];
        let dir = runs.join(format!("conference-2ue__allocator__n2__sigma0__seed{seed}"));
        finished(&dir, &evals, training);
    }
    // 4 users: seed 3 has not run.
    for (seed, mean) in [(1, -66.0), (2, -68.0)] {
        let dir = runs.join(format!("conference-4ue__allocator__n2__sigma0__seed{seed}"));
        finished(&dir, &[("allocator", mean, 0.5)], training);
    }
    // 4 users, no-compat: seed 2 alone, so no spread between seeds to show.
    let dir = runs.join("conference-4ue__no-compat__n2__sigma0__seed2");
    finished(&dir, &[("no-compat", -70.0, 1.0)], Some(("no-compat", 3200, curve.as_slice())));
    finished(
        &runs.join("conference-2ue__references__sigma0"),
        &[
            ("heuristic", -70.0, 3.0),
            ("heuristic-step", -71.0, 2.0),
            ("oracle", -60.0, 1.0),
            ("static", -80.0, 2.0),
            ("none", -100.0, 0.5),
        ],
        None,
    );
    let docs = root.join("docs");
    let readme = root.join("README.md");
    let empty_readme = "<!-- results-methods:begin -->\n<!-- results-methods:end -->\n\
                        <!-- results-ablations:begin -->\n<!-- results-ablations:end -->\n";
    fs::write(&readme, empty_readme).unwrap();
    let args = ReportArgs {
        runs: runs.clone(),
        out: docs.clone(),
        notes: None,
        readme: Some(readme.clone()),
        from_json: None,
    };
    report(&args).unwrap();
    let md = fs::read_to_string(docs.join("RESULTS.md")).unwrap();
    assert_lines(
        &md,
        &[
            "| method | users | episodes | training seeds | RSSI mean ± between-seed std (dBm) | per seed | paper (dBm) | ours − paper (dB) |",
            "| allocator | 2 | 3200 | 1, 2, 3 | -63.00 ± 1.00 | -62.00 / -63.00 / -64.00 | -65.23 | +2.23 |",
            "| allocator | 4 | 3200 | 1, 2, 3 (3 missing) | -67.00 ± 1.41 | -66.00 / -68.00 / missing | -66.62 | -0.38 |",
            "| no-compat | 2 | — | 1, 2, 3 (all missing) | missing | missing / missing / missing | -66.63 | — |",
            "| heuristic-step | 2 | — | — | -71.00 | — | — | — |",
            "| no-compat | 4 | 3200 | 1, 2, 3 (1, 3 missing) | -70.00 | missing / -70.00 / missing | -70.16 | +0.16 |",
            // 4 dB against √(1² + 2) = 1.73 dB between seeds; no-compat at 4 users has one
            // seed, so no spread to compare with.
            "| per-user loss from 2 to 4 users (allocator) | 4.00 | 1.73 | yes | 1.39 | yes |",
            "| allocator − no-compat, 4 users | 3.00 | — | — | 3.54 | yes |",
            "| conference-4ue__allocator__n2__sigma0__seed3 | Fresh | methods/allocator |",
        ],
    );
    assert!(md.contains("`tessera-train sweep --preset methods --training-seeds 1,2,3`"), "{md}");
    assert!(md.contains("not part of this sweep (`--preset methods`)"), "{md}");
    assert!(!md.contains("## Aperture") && !md.contains("reward exponents n = 0…4"), "{md}");
    assert!(!md.contains("aperture 99") && !md.contains("loss at σ"), "{md}");

    let text = fs::read_to_string(docs.join("results.json")).unwrap();
    let json: Value = serde_json::from_str(&text).unwrap();
    let entries = json["entries"].as_array().unwrap();
    let find = |method: &str, users: usize| {
        entries.iter().find(|e| e["method"] == method && e["users"] == users).unwrap()
    };
    let two = find("allocator", 2);
    assert_eq!(two["mean_rssi_dbm"], -63.0);
    assert_eq!(two["seed_std_db"], 1.0);
    assert_eq!(two["per_seed_mean_rssi_dbm"], json!([-62.0, -63.0, -64.0]));
    assert_eq!(two["training_seeds"], json!([1, 2, 3]));
    assert_eq!((&two["status"], &two["missing_training_seeds"]), (&json!("ok"), &json!([])));
    // Pooled over every sample: per-seed variance 2 (±1 around each evaluation seed's
    // mean 1 dB off), plus the spread of the seed means (2/3).
    let pooled_std = two["std_rssi_dbm"].as_f64().unwrap();
    assert!((pooled_std - (2.0f64 + 2.0 / 3.0).sqrt()).abs() < 1e-12, "{pooled_std}");
    let four = find("allocator", 4);
    assert_eq!(
        (&four["status"], &four["missing_training_seeds"]),
        (&json!("partial"), &json!([3]))
    );
    assert_eq!(four["per_seed_mean_rssi_dbm"], json!([-66.0, -68.0, null]));
    assert_eq!(four["mean_rssi_dbm"], -67.0);
    assert!((four["seed_std_db"].as_f64().unwrap() - 2f64.sqrt()).abs() < 1e-12);
    let ids: Vec<String> =
        (1..=3).map(|s| format!("conference-4ue__allocator__n2__sigma0__seed{s}")).collect();
    assert_eq!(four["jobs"], json!(ids));
    let none = find("no-compat", 2);
    assert_eq!(
        (&none["status"], &none["missing_training_seeds"]),
        (&json!("missing"), &json!([1, 2, 3]))
    );
    let one = find("no-compat", 4);
    assert_eq!((&one["status"], &one["seed_std_db"]), (&json!("partial"), &json!(0.0)));
    let reference = find("heuristic-step", 2);
    assert_eq!(
        (&reference["training_seeds"], &reference["seed_std_db"], &reference["status"]),
        (&json!([]), &Value::Null, &json!("ok"))
    );

    // Read back, every entry writes the same JSON again.
    let typed: Results = serde_json::from_value(json.clone()).unwrap();
    let back = entries_from_results(&typed).unwrap();
    assert_eq!(back.len(), entries.len());
    for (e, v) in back.iter().zip(entries) {
        assert_eq!(&serde_json::to_value(e.record()).unwrap(), v);
    }

    let written = fs::read_to_string(&readme).unwrap();
    assert_lines(
        &written,
        &[
            "| allocator | −63.00 ± 1.00 (3 seeds) | −67.00 ± 1.41 (2 of 3 seeds) | −65.23 / −66.62 |",
            "| heuristic-step | −71.00 | missing | — |",
            "| no-compat | missing | −70.00 (1 of 3 seeds) | −66.63 / −70.16 |",
        ],
    );
    assert!(written.contains("training seeds 1, 2, 3."), "{written}");
    assert!(written.contains("not part of this sweep (`--preset methods`)"), "{written}");
    let blocks = readme_blocks(&typed).unwrap();
    assert!(check_blocks(&written, &blocks).is_ok(), "the README is a function of results.json");
    let _ = fs::remove_dir_all(&root);
}

/// A `results.json` entry from before training seeds were an axis reads as one run.
#[test]
fn an_old_results_entry_reads_as_one_training_seed() {
    let old = json!({"preset": "paper", "eval_seeds": [0, 1, 2], "entries": [
        {"experiment": "methods", "method": "allocator", "scenario": "conference-2ue",
         "users": 2, "aperture": "r7", "reward_exponent": 2.0, "loc_sigma_m": 0.0,
         "fix_tracking": false, "episodes": 3200, "mean_rssi_dbm": -65.5,
         "std_rssi_dbm": 2.5, "eval_seeds": 3, "status": "ok",
         "job": "conference-2ue__allocator__n2__sigma0"},
        {"experiment": "methods", "method": "heuristic", "scenario": "conference-2ue",
         "users": 2, "aperture": "r7", "reward_exponent": null, "loc_sigma_m": 0.0,
         "fix_tracking": false, "episodes": null, "mean_rssi_dbm": -70.0,
         "std_rssi_dbm": 3.0, "eval_seeds": 3, "status": "ok",
         "job": "conference-2ue__references__sigma0"},
    ]});
    let old: Results = serde_json::from_value(old).unwrap();
    let entries = entries_from_results(&old).unwrap();
    let (learned, reference) = (&entries[0], &entries[1]);
    assert_eq!(learned.training_seeds, [1]);
    assert_eq!(learned.per_seed_mean_dbm, [Some(-65.5)]);
    assert_eq!(learned.seed_std_db, Some(0.0));
    assert_eq!(learned.jobs, ["conference-2ue__allocator__n2__sigma0"]);
    assert_eq!((learned.status(), learned.stats.map(|s| s.std)), ("ok", Some(2.5)));
    assert!(reference.training_seeds.is_empty() && reference.seed_std_db.is_none());
    assert_eq!((learned.row.jobs.as_slice(), reference.row.jobs.as_slice()), (&[0][..], &[1][..]));
    let blocks = readme_blocks(&old).unwrap();
    assert!(
        blocks[0].body.contains("| allocator | −65.50 (1 seed) | −65.23 |"),
        "{}",
        blocks[0].body
    );
    assert!(blocks[0].body.contains("| heuristic | −70.00 | — |"), "{}", blocks[0].body);
}
