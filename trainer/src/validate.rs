//! Range checks of the trainer's settings, run before any work: a value that is not
//! finite or not in the range the trainer supports is refused with the flag's name, the
//! value and the range, instead of panicking, allocating without bound or training on
//! NaN. The same checks apply whether the value came from a flag, `--config` or a run's
//! `args.toml`.

use core::fmt::Display;

use anyhow::bail;
use tessera_shared::scenario::MAX_LENGTH_M;

use crate::algos::ppo::PpoArgs;
use crate::args::{BenchArgs, EvalArgs, TrainArgs};

/// Most samples one rollout may hold (`num_envs · num_steps`).
pub const MAX_BATCH_SAMPLES: usize = 1_000_000;

/// Refuses `value` of `--flag` outside `min..=max` (NaN is never inside).
fn within<T: PartialOrd + Display>(flag: &str, value: T, min: T, max: T) -> anyhow::Result<()> {
    if value >= min && value <= max {
        Ok(())
    } else {
        bail!("--{flag} {value}: must be within {min} to {max}")
    }
}

/// Checks every numeric setting of `train`.
pub fn check_train_args(args: &TrainArgs) -> anyhow::Result<()> {
    within("episodes", args.episodes, 1, 100_000_000)?;
    within("reward-exponent", args.reward_exponent, 0.0, 4.0)?;
    if let Some(s) = args.loc_sigma {
        within("loc-sigma", s, 0.0, MAX_LENGTH_M)?;
    }
    within("critic-hidden", args.critic_hidden, 1, 4096)?;
    within("init-log-std", args.init_log_std, -20.0, 2.0)?;
    within("checkpoint-every", args.checkpoint_every, 1, u64::from(u32::MAX))?;
    check_ppo_args(&args.ppo)?;
    let a = &args.allocator;
    within("allocator-lr", a.allocator_lr, f64::MIN_POSITIVE, 1.0)?;
    within("allocator-epochs", a.allocator_epochs, 1, 1000)?;
    within("proposal-coef", a.proposal_coef, 0.0, 100.0)?;
    within("epsilon-start", a.epsilon_start, 0.0, 1.0)?;
    within("epsilon-end", a.epsilon_end, 0.0, 1.0)?;
    within("proposal-samples", a.proposal_samples, 1, 100_000)?;
    within("tracking-step-m", args.low_level.tracking_step_m, 0.0, MAX_LENGTH_M)?;
    within("central-step-m", args.central.central_step_m, 0.0, MAX_LENGTH_M)?;
    within("central-sort-margin-m", args.central.central_sort_margin_m, 0.0, MAX_LENGTH_M)?;
    if args.ppo.fused_update && args.method == crate::args::TrainMethod::NoAllocator {
        anyhow::bail!(
            "--fused-update needs the entity critic of allocator, no-compat and random; \
             no-allocator's critic is an MLP with no fused update"
        );
    }
    Ok(())
}

/// Checks PPO's settings.
pub fn check_ppo_args(p: &PpoArgs) -> anyhow::Result<()> {
    within("learning-rate", p.learning_rate, f64::MIN_POSITIVE, 1.0)?;
    within("num-envs", p.num_envs, 1, 1024)?;
    within("num-steps", p.num_steps, 1, MAX_BATCH_SAMPLES)?;
    within("num-envs × --num-steps", p.batch_size_checked(), 1, MAX_BATCH_SAMPLES)?;
    within("num-minibatches", p.num_minibatches, 1, p.batch_size())?;
    within("update-epochs", p.update_epochs, 1, 10_000)?;
    within("gamma", p.gamma, 0.0, 1.0)?;
    within("gae-lambda", p.gae_lambda, 0.0, 1.0)?;
    within("clip-coef", p.clip_coef, f32::MIN_POSITIVE, 10.0)?;
    within("ent-coef", p.ent_coef, 0.0, 100.0)?;
    within("vf-coef", p.vf_coef, 0.0, 100.0)?;
    within("max-grad-norm", p.max_grad_norm, f32::MIN_POSITIVE, 1e6)?;
    if let Some(kl) = p.target_kl {
        within("target-kl", kl, f32::MIN_POSITIVE, 100.0)?;
    }
    within("reward-scale", p.reward_scale, f32::MIN_POSITIVE, 1e6)?;
    within("imitation-coef", p.imitation_coef, 0.0, 1e6)
}

/// Checks `bench`'s settings.
pub fn check_bench_args(args: &BenchArgs) -> anyhow::Result<()> {
    within("steps", args.steps, 1, 100_000)?;
    within("critic-hidden", args.critic_hidden, 1, 4096)?;
    within("iterations", args.iterations, 1, 1000)?;
    check_ppo_args(&args.ppo)
}

/// Checks `eval`'s settings.
pub fn check_eval_args(args: &EvalArgs) -> anyhow::Result<()> {
    if let Some(s) = args.loc_sigma {
        within("loc-sigma", s, 0.0, MAX_LENGTH_M)?;
    }
    if let Some(a) = args.compat_alpha {
        within("compat-alpha", a, 0.0, 1.0)?;
    }
    if args.seeds.is_empty() {
        bail!("--seeds: give at least one seed");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::{Cli, Command, parse};
    use proptest::prelude::*;

    fn train_args(flags: &[&str]) -> TrainArgs {
        let argv = ["tessera-train", "train"].iter().chain(flags).map(|s| s.to_string());
        match parse(argv.collect()).expect("flags parse") {
            Cli { command: Command::Train(a) } => *a,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_defaults_and_the_shipped_configs_pass() {
        check_train_args(&train_args(&[])).unwrap();
        for users in [2, 4] {
            let config =
                format!("{}/policies/conference-{users}ue.toml", env!("CARGO_MANIFEST_DIR"));
            for method in ["allocator", "no-allocator"] {
                check_train_args(&train_args(&["--config", &config, "--method", method])).unwrap();
            }
        }
    }

    #[test]
    fn values_that_would_panic_overflow_or_train_on_nan_are_refused_by_flag() {
        for (flag, value, want) in [
            ("--num-envs", "0", "--num-envs 0"),
            ("--num-minibatches", "0", "--num-minibatches 0"),
            ("--num-minibatches", "5000", "--num-minibatches 5000"),
            ("--num-steps", "18446744073709551615", "--num-steps"),
            ("--learning-rate", "NaN", "--learning-rate NaN"),
            ("--gamma", "1.5", "--gamma 1.5"),
            ("--reward-exponent", "inf", "--reward-exponent inf"),
            ("--episodes", "0", "--episodes 0"),
            ("--loc-sigma", "1e9", "--loc-sigma 1000000000"),
            ("--init-log-std", "1e30", "--init-log-std"),
            ("--epsilon-start", "2", "--epsilon-start 2"),
            ("--target-kl", "0", "--target-kl 0"),
        ] {
            let e = check_train_args(&train_args(&[flag, value])).unwrap_err().to_string();
            assert!(e.contains(want) && e.contains("within"), "{flag} {value}: {e}");
        }
        // A batch too large to hold is refused before anything is allocated.
        let e = check_train_args(&train_args(&["--num-envs", "1024", "--num-steps", "100000"]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("--num-envs × --num-steps"), "{e}");
    }

    #[test]
    fn the_fused_update_is_refused_where_there_is_no_entity_critic() {
        let fused = ["--fused-update", "true"];
        check_train_args(&train_args(&fused)).unwrap();
        let e = check_train_args(&train_args(&[fused[0], fused[1], "--method", "no-allocator"]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("--fused-update") && e.contains("no-allocator"), "{e}");
    }

    #[test]
    fn bench_refuses_no_steps_and_a_run_that_would_not_end() {
        let bench = |steps: &str| {
            let argv = ["tessera-train", "bench", "--steps", steps].map(String::from).to_vec();
            match parse(argv).expect("flags parse") {
                Cli { command: Command::Bench(a) } => check_bench_args(&a),
                other => panic!("{other:?}"),
            }
        };
        bench("200").unwrap();
        for steps in ["0", "99999999999"] {
            let e = bench(steps).unwrap_err().to_string();
            assert!(e.contains(&format!("--steps {steps}")) && e.contains("1 to 100000"), "{e}");
        }
    }

    /// Every numeric flag of `train`.
    const NUMERIC_FLAGS: [&str; 34] = [
        "--episodes",
        "--reward-exponent",
        "--loc-sigma",
        "--critic-hidden",
        "--init-log-std",
        "--checkpoint-every",
        "--seed",
        "--learning-rate",
        "--num-envs",
        "--num-steps",
        "--gamma",
        "--gae-lambda",
        "--num-minibatches",
        "--update-epochs",
        "--clip-coef",
        "--ent-coef",
        "--vf-coef",
        "--max-grad-norm",
        "--target-kl",
        "--reward-scale",
        "--imitation-iterations",
        "--imitation-coef",
        "--allocator-lr",
        "--allocator-epochs",
        "--proposal-coef",
        "--epsilon-start",
        "--epsilon-end",
        "--epsilon-decay-episodes",
        "--compat-threshold-episodes",
        "--proposal-samples",
        "--tracking-step-m",
        "--central-step-m",
        "--central-sort-margin-m",
        "--critic-hidden",
    ];

    proptest! {
        #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

        /// Any value of any numeric flag, from the whole f64/u64 range: the command line is
        /// refused (parse or range) or gives settings that train without overflow.
        #[test]
        fn any_value_of_any_flag_is_refused_or_gives_bounded_settings(
            flag in prop::sample::select(NUMERIC_FLAGS.to_vec()),
            value in prop_oneof![
                any::<f64>().prop_map(|v| v.to_string()),
                any::<u64>().prop_map(|v| v.to_string()),
                (0u64..64).prop_map(|v| v.to_string()),
                Just("-1".to_owned()),
            ],
        ) {
            let argv = ["tessera-train", "train", flag, value.as_str()];
            let Ok(Cli { command: Command::Train(args) }) = parse(argv.iter().map(|s| s.to_string()).collect()) else {
                return Ok(());
            };
            if check_train_args(&args).is_ok() {
                let p = &args.ppo;
                prop_assert!(p.batch_size() <= MAX_BATCH_SAMPLES);
                prop_assert!(p.minibatch_size() >= 1);
                prop_assert!(args.episodes.checked_mul(u64::from(u16::MAX)).is_some());
                prop_assert!(p.learning_rate.is_finite() && p.gamma.is_finite());
            }
        }
    }
}
