//! The sweep's plan: the paper's rows, ablations, seeds, commands and shards.

use std::path::Path;

use clap::ValueEnum;
use tessera_firmware_sim::control_loop::Method;
use tessera_trainer::args::TrainMethod;
use tessera_trainer::study::plan::{
    Experiment, Job, Plan, PlanOptions, SweepPreset, canonical_scenario,
};
use tessera_trainer::study::runner::Shard;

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
