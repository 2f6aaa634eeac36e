//! The sweep's runs: resume logic, wall-time records, concurrent shards, dry runs, and
//! (on the tiny `smoke` preset) the whole sweep → report path with the real binary.

use std::fs;
use std::path::{Path, PathBuf};

use tessera_trainer::run_dir::TRAINED_MARKER;
use tessera_trainer::study::plan::{Job, Plan, PlanOptions, SweepPreset};
use tessera_trainer::study::runner::sweep;
use tessera_trainer::study::state::{FINISHED, JobState, job_state, load_plan, session_wall_times};

mod sweep_common;
use sweep_common::{args, temp};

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
