//! The sweep's run list, shards, resume logic and (on the tiny `smoke` preset) the whole
//! sweep → report path with the real binary.

use std::fs;
use std::path::{Path, PathBuf};

use clap::ValueEnum;
use tessera_firmware_sim::control_loop::Method;
use tessera_trainer::args::TrainMethod;
use tessera_trainer::run_dir::TRAINED_MARKER;
use tessera_trainer::study::plan::{
    Experiment, Job, Plan, PlanOptions, SweepPreset, canonical_scenario,
};
use tessera_trainer::study::runner::{Shard, SweepArgs, sweep};
use tessera_trainer::study::state::{FINISHED, JobState, job_state, load_plan, session_wall_times};

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tessera-sweep-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn args(preset: SweepPreset, out: &Path) -> SweepArgs {
    SweepArgs {
        preset,
        jobs: 1,
        shard: None,
        episodes: None,
        ablation_episodes: None,
        training_seeds: None,
        ablation_seeds: None,
        base_config: None,
        dry_run: false,
        out: out.to_path_buf(),
    }
}

#[test]
fn r7_is_conference_2ue_and_other_apertures_are_their_own() {
    assert_eq!(canonical_scenario("r7").unwrap(), "conference-2ue");
    for s in ["conference-2ue", "conference-4ue", "r5", "r9", "r11"] {
        assert_eq!(canonical_scenario(s).unwrap(), s);
    }
    assert!(canonical_scenario("nowhere").is_err());
}

#[test]
fn paper_plan_has_every_row_and_each_run_once() {
    let plan = Plan::new(SweepPreset::Paper, &PlanOptions::default()).unwrap();
    let methods = TrainMethod::value_variants().len();
    let count = |e: Experiment| plan.rows.iter().filter(|r| r.experiment == e).count();
    // Learned methods + heuristic/heuristic-step/oracle/static/none, on 2 and 4 users.
    assert_eq!(count(Experiment::Methods), 2 * (methods + 5));
    // r5, r7, r9, r11: allocator + the four references each.
    assert_eq!(count(Experiment::Aperture), 4 * 5);
    assert_eq!(count(Experiment::RewardExponent), 5);
    // Seven σ: allocator + heuristic each; the six σ > 0 again with fix tracking.
    assert_eq!(count(Experiment::Localization), 7 * 2 + 6 * 2);
    let tracked = plan.rows.iter().filter(|r| r.track_fixes).count();
    assert_eq!(tracked, 6 * 2);
    assert!(plan.rows.iter().all(|r| !r.track_fixes || r.loc_sigma_m > 0.0));
    let train = plan.jobs.iter().filter(|j| matches!(j, Job::Train { .. })).count();
    // methods × 2 scenarios × 3 training seeds, r5/r9/r11, n ∈ {0,1,3,4}, σ ≠ 0 (held,
    // tracked) at one seed: the rest are shared.
    assert_eq!(train, 2 * methods * 3 + 3 + 4 + 6 + 6);
    // 2ue, 4ue, r5, r9, r11 at σ = 0, and 2ue at the six σ > 0 (held, tracked).
    assert_eq!(plan.jobs.len() - train, 5 + 6 + 6);
    let mut ids: Vec<String> = plan.jobs.iter().map(Job::id).collect();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), plan.jobs.len(), "job ids are unique");

    // The default allocator run serves four experiments.
    let default = plan
        .jobs
        .iter()
        .position(|j| j.id() == "conference-2ue__allocator__n2__sigma0__seed1")
        .expect("default run");
    let users: Vec<(Experiment, &str)> = plan
        .rows
        .iter()
        .filter(|r| r.jobs.contains(&default))
        .map(|r| (r.experiment, r.scenario.as_str()))
        .collect();
    assert_eq!(
        users,
        [
            (Experiment::Methods, "conference-2ue"),
            (Experiment::Aperture, "r7"),
            (Experiment::RewardExponent, "r7"),
            (Experiment::Localization, "conference-2ue")
        ]
    );
    // The shared reference job evaluates the union of what its experiments need.
    let refs = plan
        .jobs
        .iter()
        .find(|j| j.id() == "conference-2ue__references__sigma0")
        .expect("reference job");
    assert_eq!(
        refs,
        &Job::Reference {
            scenario: "conference-2ue".into(),
            loc_sigma_m: 0.0,
            track_fixes: false,
            methods: vec![
                Method::Heuristic,
                Method::HeuristicStep,
                Method::Oracle,
                Method::Static,
                Method::None
            ]
        }
    );
    let loc = plan.jobs.iter().find(|j| j.id() == "conference-2ue__references__sigma0.5").unwrap();
    assert!(matches!(loc, Job::Reference { methods, .. } if methods == &[Method::Heuristic]));
    let tracked =
        plan.jobs.iter().find(|j| j.id() == "conference-2ue__references__sigma0.5__tracked");
    assert!(tracked.is_some_and(|j| {
        plan.eval_argv(j, Path::new("/x")).contains(&"--track-fixes=true".into())
    }));
    let tracked = plan
        .jobs
        .iter()
        .find(|j| j.id() == "conference-2ue__allocator__n2__sigma0.5__tracked__seed1");
    assert!(tracked.is_some_and(|j| {
        plan.train_argv(j, Path::new("/x"), None).contains(&"--track-fixes=true".into())
    }));
    // Rows carry the geometry of the scenario they name.
    let r11 = plan.rows.iter().find(|r| r.scenario == "r11").unwrap();
    assert_eq!((r11.users, r11.aperture_rows, r11.tiles_per_array), (2, 11, 99));
    let four = plan.rows.iter().find(|r| r.scenario == "conference-4ue").unwrap();
    assert_eq!(four.users, 4);
}

#[test]
fn ablations_train_their_own_runs_at_the_ablation_length() {
    let lengths = |episodes, ablation_episodes| PlanOptions {
        episodes: Some(episodes),
        ablation_episodes: Some(ablation_episodes),
        ..PlanOptions::default()
    };
    let plan = Plan::new(SweepPreset::Paper, &lengths(3200, 1000)).unwrap();
    let episodes = |id: &str| {
        let job = plan.jobs.iter().find(|j| j.id() == id).unwrap_or_else(|| panic!("{id}"));
        let argv = plan.train_argv(job, Path::new("/x"), None);
        argv.iter().find_map(|a| a.strip_prefix("--episodes=").map(str::to_string)).unwrap()
    };
    assert_eq!(episodes("conference-2ue__allocator__n2__sigma0__seed1"), "3200");
    assert_eq!(episodes("conference-4ue__random__n2__sigma0__seed1"), "3200");
    // The ablations' shared baseline is a run of their length, not the methods' run.
    assert_eq!(episodes("conference-2ue__allocator__n2__sigma0__e1000__seed1"), "1000");
    assert_eq!(episodes("r5__allocator__n2__sigma0__e1000__seed1"), "1000");
    assert_eq!(episodes("conference-2ue__allocator__n0__sigma0__e1000__seed1"), "1000");
    assert_eq!(episodes("conference-2ue__allocator__n2__sigma0.5__tracked__e1000__seed1"), "1000");
    let baseline = plan
        .jobs
        .iter()
        .position(|j| j.id() == "conference-2ue__allocator__n2__sigma0__e1000__seed1")
        .unwrap();
    let users: Vec<Experiment> =
        plan.rows.iter().filter(|r| r.jobs.contains(&baseline)).map(|r| r.experiment).collect();
    assert_eq!(users, [Experiment::Aperture, Experiment::RewardExponent, Experiment::Localization]);
    // Without a separate ablation length the ids and the sharing stay as they were.
    let same = Plan::new(SweepPreset::Paper, &lengths(1000, 1000)).unwrap();
    assert!(same.jobs.iter().all(|j| !j.id().contains("__e")));
}

#[test]
fn commands_carry_the_job_settings_and_the_episode_override() {
    let options = PlanOptions { episodes: Some(48), ..PlanOptions::default() };
    let plan = Plan::new(SweepPreset::Paper, &options).unwrap();
    let job = plan
        .jobs
        .iter()
        .find(|j| j.id() == "conference-2ue__allocator__n2__sigma0.3__seed1")
        .unwrap();
    let dir = Path::new("/x/run");
    let train = plan.train_argv(job, dir, Some(Path::new("base.toml")));
    let expected = [
        "train",
        "--config",
        "base.toml",
        "--tile-model=po",
        "--scenario=conference-2ue",
        "--method=allocator",
        "--reward-exponent=2",
        "--loc-sigma=0.3",
        "--seed=1",
        "--out=/x/run",
        "--quiet",
        "--episodes=48",
    ];
    assert_eq!(train, expected);
    let eval = plan.eval_argv(job, dir);
    assert_eq!(
        eval,
        [
            "eval",
            "--run=/x/run",
            "--compare=",
            "--seeds=0,1,2",
            "--loc-sigma=0.3",
            "--tile-model=po",
            "--out=/x/run/eval"
        ]
    );
    let refs = plan.jobs.iter().find(|j| j.id() == "r9__references__sigma0").unwrap();
    assert_eq!(
        plan.eval_argv(refs, dir)[1..3],
        ["--scenario=r9", "--compare=heuristic,oracle,static,none"]
    );
    assert!(
        Plan::new(SweepPreset::Paper, &PlanOptions::default())
            .unwrap()
            .train_argv(job, dir, None)
            .iter()
            .all(|a| !a.starts_with("--episodes"))
    );
}

#[test]
fn shards_partition_the_jobs_stably() {
    let jobs = Plan::new(SweepPreset::Paper, &PlanOptions::default()).unwrap().jobs.len();
    for count in 1..=7 {
        let mut seen = vec![0; jobs];
        for index in 0..count {
            let shard: Shard = format!("{index}/{count}").parse().unwrap();
            let mine = shard.select(jobs);
            assert_eq!(mine, shard.select(jobs), "stable");
            let sizes = (jobs / count, jobs.div_ceil(count));
            assert!(mine.len() == sizes.0 || mine.len() == sizes.1, "balanced");
            for j in mine {
                seen[j] += 1;
            }
        }
        assert!(seen.iter().all(|&n| n == 1), "{count} shards: {seen:?}");
    }
    for bad in ["4/4", "0/0", "1", "a/2", "-1/2"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
}

/// A stand-in for the binary: logs its arguments, and for `eval` writes `OUT/eval.json`.
fn fake_exe(dir: &Path) -> (PathBuf, PathBuf) {
    fake_exe_with(dir, "")
}

/// [`fake_exe`] running the shell line `prelude` first on every call.
fn fake_exe_with(dir: &Path, prelude: &str) -> (PathBuf, PathBuf) {
    use std::os::unix::fs::PermissionsExt as _;
    let log = dir.join("calls.log");
    let exe = dir.join("fake-train.sh");
    let script = format!(
        "#!/bin/sh\n{prelude}\necho \"$*\" >> {log}\nif [ \"$1\" = eval ]; then\n  for a in \"$@\"; do\n    \
         case \"$a\" in --out=*) mkdir -p \"${{a#--out=}}\" && echo '[]' > \"${{a#--out=}}/eval.json\";; esac\n  \
         done\nfi\n",
        log = log.display()
    );
    fs::write(&exe, script).unwrap();
    fs::set_permissions(&exe, fs::Permissions::from_mode(0o755)).unwrap();
    (exe, log)
}

/// Writes the `args.toml` that a fresh run of `job` in `dir` writes.
fn write_job_args(plan: &Plan, job: &Job, dir: &Path) {
    fs::create_dir_all(dir).unwrap();
    fs::write(dir.join("args.toml"), plan.job_args_toml(job, dir, None).unwrap()).unwrap();
}

/// Sets (or, with `None`, removes) one setting of `dir/args.toml`.
fn set_arg(dir: &Path, key: &str, value: Option<toml::Value>) {
    let path = dir.join("args.toml");
    let mut t: toml::Table = fs::read_to_string(&path).unwrap().parse().unwrap();
    match value {
        Some(v) => t.insert(key.into(), v),
        None => t.remove(key),
    };
    fs::write(&path, toml::to_string(&t).unwrap()).unwrap();
}

#[test]
fn resume_skips_finished_jobs_and_continues_the_others() {
    let root = temp("resume");
    let out = root.join("runs");
    let (exe, log) = fake_exe(&root);
    let plan = Plan::new(SweepPreset::Smoke, &PlanOptions::default()).unwrap();
    let ids: Vec<String> = plan.jobs.iter().map(Job::id).collect();
    assert_eq!(
        ids,
        [
            "conference-2ue__allocator__n2__sigma0__seed1",
            "conference-2ue__random__n2__sigma0__seed1",
            "conference-2ue__references__sigma0"
        ]
    );
    // allocator: finished; random: a checkpoint; references: nothing yet.
    let alloc = out.join(&ids[0]);
    write_job_args(&plan, &plan.jobs[0], &alloc);
    fs::write(alloc.join(FINISHED), "").unwrap();
    let random = out.join(&ids[1]);
    write_job_args(&plan, &plan.jobs[1], &random);
    fs::create_dir_all(random.join("checkpoint")).unwrap();
    assert_eq!(job_state(&plan.jobs[0], &alloc), JobState::Finished);
    assert_eq!(job_state(&plan.jobs[1], &random), JobState::Resume);
    assert_eq!(job_state(&plan.jobs[2], &out.join(&ids[2])), JobState::Fresh);
    fs::write(random.join(TRAINED_MARKER), "1.0\n").unwrap();
    assert_eq!(job_state(&plan.jobs[1], &random), JobState::Trained);
    fs::remove_file(random.join(TRAINED_MARKER)).unwrap();

    let summary = sweep(&args(SweepPreset::Smoke, &out), &exe).unwrap();
    assert!(summary.contains("1 already finished, 2 to run"), "{summary}");
    let calls = fs::read_to_string(&log).unwrap();
    let mut calls: Vec<&str> = calls.lines().collect();
    calls.sort();
    let r = random.display();
    let refs = out.join(&ids[2]);
    assert_eq!(
        calls,
        [
            format!(
                "eval --run={r} --compare= --seeds=0 --loc-sigma=0 --tile-model=go --out={r}/eval"
            ),
            format!(
                "eval --scenario=conference-2ue --compare=static,none --seeds=0 --loc-sigma=0 \
                 --tile-model=go --out={}/eval",
                refs.display()
            ),
            format!("train --config {r}/args.toml --resume --quiet"),
        ]
    );
    assert!(plan.jobs.iter().all(|j| job_state(j, &out.join(j.id())) == JobState::Finished));
    let wall = fs::read_to_string(random.join("wall_time.csv")).unwrap();
    assert!(wall.starts_with("phase,seconds,ok\ntrain,") && wall.contains("\neval,"), "{wall}");

    // A second invocation runs nothing.
    fs::remove_file(&log).unwrap();
    let again = sweep(&args(SweepPreset::Smoke, &out), &exe).unwrap();
    assert!(again.contains("3 already finished, 0 to run"), "{again}");
    assert!(!log.exists());
    assert_eq!(session_wall_times(&out).len(), 2, "one record per invocation");

    // A folder trained with other settings is an error, not silently reused.
    fs::remove_file(random.join(FINISHED)).unwrap();
    set_arg(&random, "episodes", Some(999.into()));
    let err = sweep(&args(SweepPreset::Smoke, &out), &exe).unwrap_err();
    assert!(format!("{err:#}").contains("other settings"), "{err:#}");
    // So is a folder holding another training seed's run.
    write_job_args(&plan, &plan.jobs[1], &random);
    sweep(&args(SweepPreset::Smoke, &out), &exe).unwrap();
    fs::remove_file(random.join(FINISHED)).unwrap();
    set_arg(&random, "seed", Some(2.into()));
    let err = sweep(&args(SweepPreset::Smoke, &out), &exe).unwrap_err();
    assert!(format!("{err:#}").contains("seed = 2 (the sweep's: 1)"), "{err:#}");
    // A run trained without `--loc-sigma` trained at the scenario's σ (0 here): the same
    // run as the sweep's `--loc-sigma=0`; another σ is not.
    write_job_args(&plan, &plan.jobs[1], &random);
    set_arg(&random, "loc_sigma", None);
    sweep(&args(SweepPreset::Smoke, &out), &exe).unwrap();
    fs::remove_file(random.join(FINISHED)).unwrap();
    set_arg(&random, "loc_sigma", Some(0.5.into()));
    let err = sweep(&args(SweepPreset::Smoke, &out), &exe).unwrap_err();
    assert!(format!("{err:#}").contains("other settings"), "{err:#}");
    // Any training setting counts, not only the job's id, and the error names it; where
    // the run is and how often it checkpoints do not.
    write_job_args(&plan, &plan.jobs[1], &random);
    set_arg(&random, "learning_rate", Some(0.125.into()));
    let err = format!("{:#}", sweep(&args(SweepPreset::Smoke, &out), &exe).unwrap_err());
    assert!(err.contains("learning_rate = 0.125 (the sweep's: 0.0002)"), "{err}");
    write_job_args(&plan, &plan.jobs[1], &random);
    set_arg(&random, "checkpoint_every", Some(7.into()));
    set_arg(&random, "out", Some("/elsewhere".into()));
    sweep(&args(SweepPreset::Smoke, &out), &exe).unwrap();
    let _ = fs::remove_dir_all(&root);
}

/// The one file of `out/sessions/` (panics unless there is exactly one).
fn only_session_file(out: &Path) -> String {
    let files: Vec<PathBuf> =
        fs::read_dir(out.join("sessions")).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(files.len(), 1, "{files:?}");
    fs::read_to_string(&files[0]).unwrap()
}

#[test]
fn a_sweep_records_its_wall_time_while_it_runs() {
    // Each job's subprocess copies the invocation's session row as it stands, so the rows
    // seen show what a sweep killed at that moment would have left behind.
    let root = temp("sessions");
    let out = root.join("runs");
    let seen = root.join("seen.log");
    let prelude = format!("tail -q -n 1 {}/sessions/*.csv >> {}", out.display(), seen.display());
    let (exe, _log) = fake_exe_with(&root, &prelude);
    sweep(&args(SweepPreset::Smoke, &out), &exe).unwrap();
    let ran_when_seen: Vec<usize> = fs::read_to_string(&seen)
        .unwrap()
        .lines()
        .map(|row| row.split(',').nth(4).unwrap().parse().unwrap())
        .collect();
    // Smoke: two training runs (train + eval) and one references eval, one job at a time.
    assert_eq!(ran_when_seen.len(), 5, "{ran_when_seen:?}");
    assert_eq!(ran_when_seen.first(), Some(&0));
    assert_eq!(ran_when_seen.last(), Some(&2), "the last job sees the first two recorded");
    let sessions = only_session_file(&out);
    let rows: Vec<&str> = sessions.lines().collect();
    assert_eq!(rows.len(), 2, "{sessions}");
    assert_eq!(rows[0], "started_unix_s,elapsed_s,shard,jobs,ran,failed");
    let fields: Vec<&str> = rows[1].split(',').collect();
    assert_eq!(&fields[2..], ["0/1", "1", "3", "0"], "{sessions}");
    assert_eq!(session_wall_times(&out), [fields[1].parse::<f64>().unwrap()]);
    let _ = fs::remove_dir_all(&root);
}

#[test]
fn shards_running_at_once_keep_separate_records() {
    let root = temp("shards-at-once");
    let out = root.join("runs");
    // Each subprocess marks that it started, then waits until subprocesses of both shards
    // have: the two sweeps are running at the same time however fast or loaded the machine
    // is (no sleep that hopes for an overlap). The wait gives up after 60 s, which only a
    // shard that never starts a job can cause, and fails that job, so the test fails
    // instead of hanging.
    let started = root.join("started");
    fs::create_dir_all(&started).unwrap();
    let rendezvous = format!(
        "touch {d}/$$; n=0; while [ \"$(ls {d} | wc -l)\" -lt 2 ]; do \
         n=$((n + 1)); [ $n -gt 6000 ] && exit 1; sleep 0.01; done",
        d = started.display()
    );
    let (exe, _log) = fake_exe_with(&root, &rendezvous);
    std::thread::scope(|s| {
        for shard in ["0/2", "1/2"] {
            let mut a = args(SweepPreset::Smoke, &out);
            a.shard = Some(shard.parse().unwrap());
            let exe = &exe;
            s.spawn(move || sweep(&a, exe).unwrap());
        }
    });
    let mut rows: Vec<String> = fs::read_dir(out.join("sessions"))
        .unwrap()
        .map(|e| fs::read_to_string(e.unwrap().path()).unwrap().lines().nth(1).unwrap().into())
        .collect();
    rows.sort_by_key(|r| r.split(',').nth(2).map(String::from));
    let shards_and_ran: Vec<(String, String)> = rows
        .iter()
        .map(|r| {
            let c: Vec<&str> = r.split(',').collect();
            (c[2].to_string(), c[4].to_string())
        })
        .collect();
    // Smoke has 3 jobs: shard 0/2 runs jobs 0 and 2, shard 1/2 job 1.
    assert_eq!(
        shards_and_ran,
        [("0/2".to_string(), "2".to_string()), ("1/2".to_string(), "1".to_string())],
        "{rows:?}"
    );
    assert_eq!(session_wall_times(&out).len(), 2);
    let _ = fs::remove_dir_all(&root);
}

#[test]
fn dry_run_lists_states_and_runs_nothing() {
    let root = temp("dry");
    let out = root.join("runs");
    let mut a = args(SweepPreset::Paper, &out);
    a.dry_run = true;
    a.shard = Some("1/3".parse().unwrap());
    let text = sweep(&a, Path::new("/nonexistent")).unwrap();
    let plan = Plan::new(SweepPreset::Paper, &PlanOptions::default()).unwrap();
    let listed: Vec<(usize, &str)> = text
        .lines()
        .filter_map(|l| {
            let mut w = l.split_whitespace();
            Some((w.next()?.parse().ok()?, w.next()?))
        })
        .collect();
    let expected: Vec<(usize, String)> = plan
        .jobs
        .iter()
        .enumerate()
        .filter(|(j, _)| j % 3 == 1)
        .map(|(j, job)| (j, job.id()))
        .collect();
    assert_eq!(listed.len(), expected.len());
    for ((j, id), (k, want)) in listed.iter().zip(&expected) {
        assert_eq!((j, *id), (k, want.as_str()));
    }
    assert!(text.contains("Fresh"));
    assert!(!out.exists(), "a dry run writes nothing");
    let _ = fs::remove_dir_all(&root);
}

/// The real binary on the `smoke` preset (GO tracer, 2 episodes of 1 environment), then
/// the report over it.
#[test]
fn smoke_sweep_and_report_end_to_end() {
    let root = temp("smoke");
    let out = root.join("runs");
    let exe = Path::new(env!("CARGO_BIN_EXE_tessera-train"));
    let mut a = args(SweepPreset::Smoke, &out);
    a.jobs = 2;
    sweep(&a, exe).unwrap();
    let plan = Plan::new(SweepPreset::Smoke, &PlanOptions::default()).unwrap();
    for job in &plan.jobs {
        let dir = out.join(job.id());
        assert_eq!(job_state(job, &dir), JobState::Finished, "{}", job.id());
        assert!(dir.join("eval/eval.json").is_file());
    }
    let args_toml = fs::read_to_string(out.join(plan.jobs[0].id()).join("args.toml")).unwrap();
    assert!(args_toml.contains("episodes = 2\n"), "{args_toml}");
    let docs = root.join("docs");
    let text =
        tessera_trainer::study::report::report(&tessera_trainer::study::report::ReportArgs {
            runs: out.clone(),
            out: docs.clone(),
            notes: None,
            readme: None,
            from_json: None,
        })
        .unwrap();
    assert!(text.contains("0 missing"), "{text}");
    let json: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(docs.join("results.json")).unwrap()).unwrap();
    let entries = json["entries"].as_array().unwrap();
    assert_eq!(entries.len(), 4);
    for e in entries {
        assert_eq!(e["status"], "ok", "{e}");
        assert!(e["mean_rssi_dbm"].as_f64().unwrap() < 0.0, "{e}");
    }
    assert_eq!(entries[0]["episodes"], 2);
    for f in ["training_2ue.png", "eval_methods_2ue.png"] {
        let bytes = fs::read(docs.join("figures").join(f)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{f}");
    }
    let _ = fs::remove_dir_all(&root);
}

/// The methods experiment's rows of `plan` for learned methods, with their jobs' seeds.
fn learned_rows(plan: &Plan) -> Vec<(&str, usize, Vec<u64>)> {
    plan.rows
        .iter()
        .filter(|r| r.experiment == Experiment::Methods && r.reward_exponent.is_some())
        .map(|r| {
            let seeds = r.jobs.iter().map(|&j| plan.jobs[j].seed().unwrap()).collect();
            (r.method.as_str(), r.users, seeds)
        })
        .collect()
}

#[test]
fn methods_are_trained_once_per_training_seed_and_references_once() {
    let plan = Plan::new(SweepPreset::Paper, &PlanOptions::default()).unwrap();
    assert_eq!(
        (plan.training_seeds.as_slice(), plan.ablation_seeds.as_slice()),
        (&[1, 2, 3][..], &[1][..])
    );
    let learned = learned_rows(&plan);
    assert_eq!(learned.len(), 2 * TrainMethod::value_variants().len());
    for (method, users, seeds) in &learned {
        assert_eq!(seeds, &[1, 2, 3], "{method}, {users} users");
    }
    for r in plan.rows.iter().filter(|r| r.experiment == Experiment::Methods) {
        let ids: Vec<String> = r.jobs.iter().map(|&j| plan.jobs[j].id()).collect();
        if r.reward_exponent.is_some() {
            let scenario = if r.users == 2 { "conference-2ue" } else { "conference-4ue" };
            let stem = format!("{scenario}__{}__n2__sigma0", r.method);
            assert_eq!(ids, [1, 2, 3].map(|s| format!("{stem}__seed{s}")));
            for &j in &r.jobs {
                let argv = plan.train_argv(&plan.jobs[j], Path::new("/x"), None);
                let seed = plan.jobs[j].seed().unwrap();
                assert_eq!(argv.iter().filter(|a| a.starts_with("--seed=")).count(), 1);
                assert!(argv.contains(&format!("--seed={seed}")), "{argv:?}");
            }
        } else {
            assert_eq!(r.jobs.len(), 1, "a reference row has its one job: {r:?}");
            assert!(ids[0].ends_with("__references__sigma0"), "{ids:?}");
        }
    }
    // One reference job per scenario and σ, and every id once.
    let refs: Vec<String> = plan
        .jobs
        .iter()
        .filter(|j| matches!(j, Job::Reference { loc_sigma_m, .. } if *loc_sigma_m == 0.0))
        .map(Job::id)
        .collect();
    assert_eq!(refs.len(), 5, "2ue, 4ue, r5, r9, r11: {refs:?}");
    let mut ids: Vec<String> = plan.jobs.iter().map(Job::id).collect();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), plan.jobs.len(), "job ids are unique");
    // Stable: the same options give the same jobs in the same order.
    let again = Plan::new(SweepPreset::Paper, &PlanOptions::default()).unwrap();
    assert_eq!(again.jobs, plan.jobs);
    // The ablations train at the first seed only, and share that run with the methods.
    for r in plan.rows.iter().filter(|r| r.experiment != Experiment::Methods) {
        let seeds: Vec<Option<u64>> = r.jobs.iter().map(|&j| plan.jobs[j].seed()).collect();
        assert!(seeds == [Some(1)] || seeds == [None], "{r:?}: {seeds:?}");
    }
    // Other seeds, and more ablation seeds.
    let options = PlanOptions {
        training_seeds: Some(vec![7, 3]),
        ablation_seeds: Some(vec![3, 9]),
        ..PlanOptions::default()
    };
    let other = Plan::new(SweepPreset::Paper, &options).unwrap();
    assert!(learned_rows(&other).iter().all(|(_, _, s)| s == &[7, 3]));
    let aperture = other.rows.iter().find(|r| r.experiment == Experiment::Aperture).unwrap();
    let seeds: Vec<u64> = aperture.jobs.iter().map(|&j| other.jobs[j].seed().unwrap()).collect();
    assert_eq!(seeds, [3, 9]);
    let methods = other.jobs.iter().filter(|j| matches!(j, Job::Train { .. })).count();
    // methods × 2 × 2 seeds; the ablations' runs × 2 seeds, of which the seed-3 default
    // allocator on 2 users is the methods' run.
    assert_eq!(methods, 2 * TrainMethod::value_variants().len() * 2 + (1 + 3 + 4 + 12) * 2 - 1);
}

#[test]
fn the_methods_preset_is_the_methods_experiment_alone() {
    let plan = Plan::new(SweepPreset::Methods, &PlanOptions::default()).unwrap();
    assert!(!plan.has_ablations());
    assert!(plan.rows.iter().all(|r| r.experiment == Experiment::Methods));
    let mut learned: Vec<(&str, usize)> = learned_rows(&plan)
        .iter()
        .map(|(m, u, s)| {
            assert_eq!(s, &[1, 2, 3]);
            (*m, *u)
        })
        .collect();
    learned.sort();
    let mut expected: Vec<(&str, usize)> = ["allocator", "no-allocator", "no-compat", "random"]
        .into_iter()
        .flat_map(|m| [(m, 2), (m, 4)])
        .collect();
    expected.sort();
    assert_eq!(learned, expected);
    let refs: Vec<&Job> = plan.jobs.iter().filter(|j| j.seed().is_none()).collect();
    assert_eq!(refs.len(), 2);
    for r in refs {
        assert!(
            matches!(r, Job::Reference { methods, .. } if methods == &[
                Method::Heuristic,
                Method::HeuristicStep,
                Method::Oracle,
                Method::Static,
                Method::None
            ]),
            "{r:?}"
        );
        let argv = plan.eval_argv(r, Path::new("/x"));
        assert!(argv.contains(&"--compare=heuristic,heuristic-step,oracle,static,none".into()));
    }
    assert_eq!(plan.jobs.len(), 4 * 2 * 3 + 2);
    assert!(Plan::new(SweepPreset::Paper, &PlanOptions::default()).unwrap().has_ablations());
    // The smoke preset stays at one seed.
    let smoke = Plan::new(SweepPreset::Smoke, &PlanOptions::default()).unwrap();
    assert!(learned_rows(&smoke).iter().all(|(_, _, s)| s == &[1]));
}

#[test]
fn training_seeds_come_from_the_command_line_and_are_checked() {
    let cli = |line: &str| {
        let argv = line.split_whitespace().map(String::from).collect();
        match tessera_trainer::cli::parse(argv).unwrap().command {
            tessera_trainer::cli::Command::Sweep(a) => a,
            other => panic!("{other:?}"),
        }
    };
    let a = cli("tessera-train sweep --preset methods --training-seeds 4,5,6");
    assert_eq!(
        (a.preset, a.training_seeds.as_deref()),
        (SweepPreset::Methods, Some(&[4, 5, 6][..]))
    );
    assert_eq!(a.ablation_seeds, None);
    let a = cli("tessera-train sweep --preset paper --ablation-seeds 2,3");
    assert_eq!(a.plan_options().ablation_seeds, Some(vec![2, 3]));
    for bad in [vec![1, 2, 1], vec![]] {
        let options = PlanOptions { training_seeds: Some(bad.clone()), ..PlanOptions::default() };
        let err = Plan::new(SweepPreset::Paper, &options).unwrap_err();
        assert!(format!("{err}").contains("--training-seeds"), "{bad:?}: {err}");
    }
    let options = PlanOptions { ablation_seeds: Some(vec![5, 5]), ..PlanOptions::default() };
    assert!(format!("{}", Plan::new(SweepPreset::Paper, &options).unwrap_err()).contains("twice"));
}

#[test]
fn sweep_json_keeps_the_seeds() {
    let root = temp("sweep-json");
    let out = root.join("runs");
    let (exe, _log) = fake_exe(&root);
    let mut a = args(SweepPreset::Smoke, &out);
    a.training_seeds = Some(vec![4, 7]);
    a.ablation_seeds = Some(vec![5]);
    sweep(&a, &exe).unwrap();
    let written: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(written["training_seeds"], serde_json::json!([4, 7]));
    assert_eq!(written["ablation_seeds"], serde_json::json!([5]));
    let loaded = load_plan(&out).unwrap();
    let planned = Plan::new(SweepPreset::Smoke, &a.plan_options()).unwrap();
    assert_eq!(
        (loaded.training_seeds.as_slice(), loaded.ablation_seeds.as_slice()),
        (&[4, 7][..], &[5][..])
    );
    assert_eq!(loaded.jobs, planned.jobs);
    assert_eq!(loaded.rows, planned.rows);
    let ids: Vec<String> = loaded.jobs.iter().map(Job::id).collect();
    assert_eq!(
        ids,
        [
            "conference-2ue__allocator__n2__sigma0__seed4",
            "conference-2ue__allocator__n2__sigma0__seed7",
            "conference-2ue__random__n2__sigma0__seed4",
            "conference-2ue__random__n2__sigma0__seed7",
            "conference-2ue__references__sigma0"
        ]
    );
    assert!(loaded.jobs.iter().all(|j| job_state(j, &out.join(j.id())) == JobState::Finished));
    // A sweep.json from before the seeds were recorded gets the preset's.
    fs::write(out.join("sweep.json"), r#"{"preset": "paper", "episodes": null}"#).unwrap();
    assert_eq!(load_plan(&out).unwrap().training_seeds, [1, 2, 3]);
    let _ = fs::remove_dir_all(&root);
}
