//! Tests of the central agent: its observation frames, the heuristic's move as the
//! expert, its environment (actions, bootstrapping, the system reward, episode returns)
//! and an exact resume from a checkpoint.

use super::*;
use crate::envs::reflector::{EnvConfig, REWARD_CENTRE_DBM, REWARD_SCALE_DB, write_state};
use crate::nets::tensor_to_vec;
use tessera_firmware_sim::rt::{TileModel, TracerOptions, World};
use tessera_shared::compat::VisibilityMask;
use tessera_shared::geometry::Vec3;
use tessera_shared::obs::{GlobalState, OFFSET_BOUND};
use tessera_shared::scenario::Preset;

fn env(num_envs: usize) -> CentralEnv {
    env_with(num_envs, CentralArgs::default())
}

fn env_with(num_envs: usize, central: CentralArgs) -> CentralEnv {
    env_on(&Scenario::preset(Preset::Conference2Ue), num_envs, central)
}

/// `num_envs` worlds of scenario `s` (GO tracer) read through `central`.
fn env_on(s: &Scenario, num_envs: usize, central: CentralArgs) -> CentralEnv {
    let world = World::new(s, TracerOptions::with_tile_model(TileModel::GeometricOptics)).unwrap();
    let cfg = EnvConfig {
        num_envs,
        reward_exponent: 2.0,
        loc_sigma_m: 0.0,
        low_level: Default::default(),
        installation: None,
    };
    CentralEnv::new(ReflectorEnv::new(world, cfg, SystemRewardTap::default()), central)
}

#[test]
fn the_relative_frame_reads_every_user_from_every_focal_point_in_steps() {
    let _rng = crate::nets::burn_rng_lock();
    let s = Scenario::preset(Preset::Conference2Ue);
    let central = CentralArgs {
        central_frame: CentralFrame::Relative,
        central_step_m: 0.5,
        ..Default::default()
    };
    assert_eq!(central.step_m(&s), 0.5);
    assert_eq!(CentralArgs::default().step_m(&s), s.control.max_focal_step_m);
    let n = &s.normalization;
    let segments = crate::envs::reflector::segments(&s);
    let centroids: Vec<Vec3> = segments.iter().map(|g| g.centroid).collect();
    let users = [Vec3::new(1.0, -6.0, 1.5), Vec3::new(-2.0, -5.0, 1.5)];
    let mut focal = vec![Vec3::new(0.0, -6.0, 1.5); 4];
    focal[3] = Vec3::new(-50.0, -5.0, 1.5);
    let state = GlobalState::encode(n, &users, &centroids, &focal);
    let mut global = vec![0.0; 6 * ENTITY_FEATURES];
    write_state(&state, &mut global);
    let mut input = vec![f32::NAN; central.input_dim(&s)];
    assert_eq!(input.len(), 4 * (3 * 2 + 6) + 3 * 2);
    let compat = CompatMatrix::compute(&s, &users, &VisibilityMask::all_visible());
    let mut order = UserOrder::default();
    central.update_order(&s, &global, &mut order);
    central.write_input(&s, &global, &compat, &order, &mut input);
    // Segment 0: user 0 is 1 m away in x (2 steps), user 1 −2 m in x and 1 m in y.
    let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-4);
    assert!(close(&input[0..6], &[2.0, 0.0, 0.0, -4.0, 2.0, 0.0]), "{:?}", &input[0..6]);
    assert_eq!(&input[6..9], &n.apply(&centroids[0]));
    assert_eq!(&input[9..12], &n.apply(&focal[0]));
    // A focal point beyond the room: the offsets saturate at the bound.
    assert_eq!(input[36], OFFSET_BOUND);
    // The users, normalized, close the input; every value is finite.
    assert_eq!(&input[48..51], &n.apply(&users[0]));
    assert!(input.iter().all(|v| v.is_finite()));
    // The paper's frame is the global state itself.
    let mut paper = vec![0.0; CentralArgs::default().input_dim(&s)];
    CentralArgs::default().write_input(&s, &global, &compat, &order, &mut paper);
    assert_eq!(paper, global);
    // With the compatibility: C[k, l] follows each user's offset.
    let with_c = CentralArgs { central_frame: CentralFrame::RelativeCompat, ..central };
    let mut input = vec![f32::NAN; with_c.input_dim(&s)];
    assert_eq!(input.len(), 4 * (4 * 2 + 6) + 3 * 2);
    with_c.write_input(&s, &global, &compat, &order, &mut input);
    assert!(close(&input[0..3], &[2.0, 0.0, 0.0]) && close(&input[4..7], &[-4.0, 2.0, 0.0]));
    assert_eq!([input[3], input[7]], [compat.values[0][0], compat.values[1][0]]);
    assert_eq!(input[14 + 3], compat.values[0][1], "segment 1's first user");
    assert!(compat.values[0][0] != compat.values[1][0], "the check tells users apart");
    // Sorted: user 1 (x = −2 m) comes before user 0 (x = 1 m), in the offsets and in
    // the user rows; the input is otherwise the relative one.
    let sorted = CentralArgs { central_frame: CentralFrame::RelativeSorted, ..central };
    let mut by_x = vec![f32::NAN; sorted.input_dim(&s)];
    sorted.write_input(&s, &global, &compat, &order, &mut by_x);
    let mut plain = vec![f32::NAN; central.input_dim(&s)];
    central.write_input(&s, &global, &compat, &order, &mut plain);
    assert_eq!((&by_x[0..3], &by_x[3..6]), (&plain[3..6], &plain[0..3]));
    assert_eq!(&by_x[6..12], &plain[6..12]);
    assert_eq!((&by_x[48..51], &by_x[51..54]), (&plain[51..54], &plain[48..51]));
}

#[test]
fn the_expert_moves_each_focal_point_toward_its_greedy_user_within_the_step() {
    let _rng = crate::nets::burn_rng_lock();
    let s = Scenario::preset(Preset::Conference2Ue);
    let segments = crate::envs::reflector::segments(&s);
    let centroids: Vec<Vec3> = segments.iter().map(|g| g.centroid).collect();
    let users = [Vec3::new(1.0, -6.0, 1.5), Vec3::new(-2.0, -4.0, 1.2)];
    let focal = vec![Vec3::new(0.5, -5.0, 1.5); 4];
    let mut global = vec![0.0; 6 * ENTITY_FEATURES];
    write_state(&GlobalState::encode(&s.normalization, &users, &centroids, &focal), &mut global);
    let compat = CompatMatrix::compute(&s, &users, &VisibilityMask::all_visible());
    let b = compat.greedy_allocation();
    assert!(b[..4].contains(&0) && b[..4].contains(&1), "greedy serves both users");
    let mut moves = vec![f32::NAN; 12];
    heuristic_move(&s, &global, &compat, 1.0, &mut moves);
    for l in 0..4 {
        let to_user = users[usize::from(b[l])] - focal[l];
        for a in 0..3 {
            let want = to_user[a].clamp(-1.0, 1.0);
            assert!((moves[3 * l + a] - want).abs() < 1e-4, "segment {l} axis {a}");
        }
    }
    // A user 2.5 m away in x is reached at the bound, the others exactly.
    assert!(moves.iter().any(|m| (m.abs() - 1.0).abs() < 1e-6));
    // In the environment, the expert's move is the same rule on the current state.
    let central = CentralArgs {
        central_frame: CentralFrame::RelativeSorted,
        central_step_m: 1.5,
        ..Default::default()
    };
    let mut env = env_with(2, central);
    let spec = env.spec();
    let (mut obs, mut states) = (vec![0.0; 2 * spec.obs_dim], vec![0.0; 2 * spec.state_dim]);
    env.reset(5, &mut obs, &mut states);
    let mut out = VecStep::new(&spec);
    let mut demo = vec![0.0; 24];
    let size = |d: &[f32]| d.iter().map(|m| m.abs()).sum::<f32>();
    assert!(env.demonstration(&mut demo));
    let first = size(&demo);
    for _ in 0..3 {
        assert!(env.demonstration(&mut demo));
        let scenario = env.inner.world().scenario().clone();
        let g = env.inner.spec().state_dim;
        for e in 0..2 {
            let mut want = vec![0.0; 12];
            let global = &env.inner_states[e * g..(e + 1) * g];
            heuristic_move(&scenario, global, &env.inner.high_level.compat[e], 1.5, &mut want);
            assert_eq!(&demo[e * 12..(e + 1) * 12], &want[..]);
        }
        assert!(demo.iter().all(|m| m.abs() <= 1.5) && demo.iter().any(|m| *m != 0.0));
        let actions = demo.clone();
        env.step(&actions, &mut out);
    }
    // Following the expert brings the focal points to the users: the moves shrink.
    assert!(env.demonstration(&mut demo));
    assert!(size(&demo) < 0.5 * first, "{first} → {demo:?}");
}

#[test]
fn the_relative_central_env_acts_with_its_step_and_bootstraps_from_the_same_frame() {
    let _rng = crate::nets::burn_rng_lock();
    let central = CentralArgs {
        central_frame: CentralFrame::RelativeCompat,
        central_step_m: 1.5,
        ..Default::default()
    };
    let mut env = env_with(1, central);
    let spec = env.spec();
    assert_eq!((spec.obs_dim, spec.state_dim, spec.action_bound), (62, 62, 1.5));
    let (mut obs, mut states) = (vec![0.0; 62], vec![0.0; 62]);
    env.reset(2, &mut obs, &mut states);
    assert_eq!(obs, states);
    let s = env.inner.world().scenario().clone();
    let frame = |global: &[f32], compat: &CompatMatrix| {
        let mut o = vec![0.0; 62];
        central.write_input(&s, global, compat, &UserOrder::default(), &mut o);
        o
    };
    let mut out = VecStep::new(&spec);
    let mut actions = vec![0.0; 12];
    actions[0] = 1.5;
    let mut before = env.inner.high_level.compat[0];
    for t in 0..100 {
        before = env.inner.high_level.compat[0];
        env.step(&actions, &mut out);
        let now = env.inner.high_level.compat[0];
        assert_eq!(out.obs, frame(&env.inner_step.states, &now), "tick {t}");
        assert_eq!(out.obs, out.states);
    }
    assert!(out.truncated[0]);
    // The bootstrap state of the ended episode is in the agent's frame too, with the
    // compatibility it was acting on, and is not the next episode's first state.
    assert_eq!(out.final_states, frame(&env.inner_step.final_states, &before));
    assert_ne!(before, env.inner.high_level.compat[0], "a new episode, new users");
    assert_ne!(out.final_states, out.states);
}

#[test]
fn the_central_agent_sees_the_global_state_acts_on_every_segment_and_earns_the_system_reward() {
    let _rng = crate::nets::burn_rng_lock();
    let mut env = env(2);
    let spec = env.spec();
    assert_eq!((spec.num_agents, spec.obs_dim, spec.action_dim), (1, 6 * 8, 12));
    let mut obs = vec![0.0; 2 * spec.obs_dim];
    let mut states = vec![0.0; 2 * spec.state_dim];
    env.reset(5, &mut obs, &mut states);
    assert_eq!(obs, states);
    let focal = |states: &[f32], l: usize| states[(2 + l) * 8 + 5..(2 + l) * 8 + 8].to_vec();
    let before: Vec<Vec<f32>> = (0..4).map(|l| focal(&states, l)).collect();

    // Segment 2 moves +δmax in x, the others stay: only its focal row changes.
    let mut actions = vec![0.0; 2 * 12];
    actions[2 * 3] = spec.action_bound;
    let mut out = VecStep::new(&spec);
    env.step(&actions, &mut out);
    for l in 0..4 {
        let after = focal(&out.states[..spec.state_dim], l);
        assert_eq!(after != before[l], l == 2, "segment {l}: {before:?} → {after:?}");
    }
    assert_eq!(out.obs, out.states);
    // The reward is the system reward of that tick: mean over users of the plain RSSI.
    for (r, system) in out.rewards.iter().zip(&env.inner.high_level.last) {
        assert_eq!(r, system);
    }
}

#[test]
fn episodes_report_the_sum_of_system_rewards() {
    let _rng = crate::nets::burn_rng_lock();
    let mut env = env(1);
    let spec = env.spec();
    let (mut obs, mut states) = (vec![0.0; spec.obs_dim], vec![0.0; spec.state_dim]);
    env.reset(1, &mut obs, &mut states);
    let mut out = VecStep::new(&spec);
    let mut sum = 0.0;
    for t in 0..100 {
        env.step(&[0.0; 12], &mut out);
        sum += f64::from(out.rewards[0]);
        assert_eq!(out.episodes.len(), usize::from(t == 99));
    }
    assert!((out.episodes[0].episodic_return - sum).abs() < 1e-9);
    assert!(out.truncated[0] && !out.terminated[0]);
    // Each reward is the plain RSSI of its tick (no path-loss compensation, whatever
    // n): de-normalized, their mean is the episode's mean RSSI over ticks and users,
    // which the environment records from the tracer's powers.
    let rssi_dbm = out.episodes[0].mean_rssi_dbm.expect("reflector episodes record RSSI");
    let from_rewards = sum / 100.0 * REWARD_SCALE_DB + REWARD_CENTRE_DBM;
    assert!((from_rewards - rssi_dbm).abs() < 1e-3, "{from_rewards} vs {rssi_dbm} dBm");
}

#[test]
fn central_training_resumes_exactly_from_a_checkpoint() {
    let _rng = crate::nets::burn_rng_lock();
    let device = Device::flex().autodiff();
    let s = Scenario::preset(Preset::Conference2Ue);
    let start = learner(&s, &CentralArgs::default(), 32, 0.0, &device, 3);
    let args = |iterations: u64| PpoArgs {
        total_timesteps: 200 * iterations,
        num_envs: 2,
        num_steps: 100,
        num_minibatches: 2,
        update_epochs: 1,
        ..PpoArgs::default()
    };
    let run = |l: Learner<MlpCritic>, iterations: u64| {
        let mut returns = Vec::new();
        let l = train(
            &args(iterations),
            &mut env(2),
            l,
            &device,
            1,
            |m, _| returns.push(m.episodic_return.expect("an episode per iteration")),
            |_, _| {},
        );
        (l, returns)
    };
    let (full, full_returns) = run(start.clone(), 2);
    let (first, mut returns) = run(start.clone(), 1);
    let dir = std::env::temp_dir().join(format!("tessera-central-resume-{}", std::process::id()));
    crate::checkpoint::save(&first, &dir).expect("save");
    let loaded = crate::checkpoint::load(start, &dir).expect("load");
    let (resumed, rest) = run(loaded, 2);
    returns.extend(rest);
    assert_eq!(full_returns, returns);
    let probe = || Tensor::<2>::from_data([[0.1f32; 48]], &device);
    assert_eq!(
        tensor_to_vec(full.actors[0].mean(probe())),
        tensor_to_vec(resumed.actors[0].mean(probe()))
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_slot_maps_are_the_maps_that_serve_as_many_users_as_there_can_be() {
    let maps = slot_maps(4, 4).unwrap();
    assert_eq!(maps.len(), 24, "the permutations of four");
    let distinct: std::collections::BTreeSet<&Vec<u8>> = maps.iter().collect();
    assert_eq!(distinct.len(), 24);
    assert!(maps.iter().all(|m| (0..4u8).all(|j| m.contains(&j))));
    // Two users on four segments: every map but the two that serve one user only.
    assert_eq!(slot_maps(2, 4).unwrap().len(), 14);
    // Three users on two segments: two distinct users.
    assert_eq!(slot_maps(3, 2).unwrap().len(), 6);
    assert_eq!(slot_maps(6, 6).unwrap().len(), MAX_SLOT_MAPS);
    assert_eq!(slot_maps(7, 7), None, "too many to try");
    assert_eq!(slot_maps(0, 4), None);
}

#[test]
fn the_slot_map_expert_is_one_linear_map_of_the_sorted_input() {
    let _rng = crate::nets::burn_rng_lock();
    let s = Scenario::preset(Preset::Conference2Ue);
    let step = 1.5;
    let central = CentralArgs {
        central_frame: CentralFrame::RelativeSorted,
        central_step_m: step,
        ..Default::default()
    };
    let segments = crate::envs::reflector::segments(&s);
    let centroids: Vec<Vec3> = segments.iter().map(|g| g.centroid).collect();
    // User 1 is west of user 0, so it holds slot 0.
    let users = [Vec3::new(1.0, -6.0, 1.5), Vec3::new(-2.0, -4.0, 1.2)];
    let focal = [
        Vec3::new(0.5, -5.0, 1.5),
        Vec3::new(1.2, -6.3, 1.5),
        Vec3::new(-1.0, -4.5, 1.0),
        Vec3::new(-40.0, -5.0, 1.5),
    ];
    let mut global = vec![0.0; 6 * ENTITY_FEATURES];
    write_state(&GlobalState::encode(&s.normalization, &users, &centroids, &focal), &mut global);
    assert_eq!(&users_by_position(2, &global)[..2], &[1, 0]);
    let mut order = UserOrder::default();
    central.update_order(&s, &global, &mut order);
    assert_eq!(&order.users()[..2], &[1, 0]);
    let compat = CompatMatrix::compute(&s, &users, &VisibilityMask::all_visible());
    let mut input = vec![f32::NAN; central.input_dim(&s)];
    central.write_input(&s, &global, &compat, &order, &mut input);
    let map = [1u8, 0, 0, 1];
    let mut moves = vec![f32::NAN; 12];
    slot_move(&s, &global, &order, &map, step, &mut moves);
    for (l, &slot) in map.iter().enumerate() {
        let user = users[[1, 0][usize::from(slot)]];
        let offset = &input[l * 12 + 3 * usize::from(slot)..][..3];
        for a in 0..3 {
            let want = (user[a] - focal[l][a]).clamp(-step, step);
            assert!((moves[3 * l + a] - want).abs() < 1e-4, "segment {l} axis {a}");
            // The input holds the move: the slot's offset in steps, times the step, clipped.
            let from_input = (offset[a] * step).clamp(-step, step);
            assert!((moves[3 * l + a] - from_input).abs() < 1e-4, "segment {l} axis {a}");
        }
    }
    assert!(moves[9] == step, "the far focal point moves at the bound");
}

#[test]
fn the_chosen_slot_map_is_the_best_of_its_trials_and_is_then_the_expert() {
    let _rng = crate::nets::burn_rng_lock();
    let central = CentralArgs {
        central_frame: CentralFrame::RelativeSorted,
        central_step_m: 1.5,
        central_expert: CentralExpert::SlotMap,
        ..Default::default()
    };
    let mut s = Scenario::preset(Preset::Conference2Ue);
    s.control.episode_ticks = 4;
    let mut env = env_on(&s, 2, central);
    let spec = env.spec();
    let mut demo = vec![0.0; 2 * spec.action_dim];
    assert!(!env.demonstration(&mut demo), "no expert before a map is chosen");
    let (map, reward) = env.choose_slot_map(7, 1).unwrap();
    assert_eq!(env.slot_map(), &map[..]);
    // Each map alone, from the same reset: none beats the chosen one, which scores what
    // was returned.
    let (mut obs, mut states) = (vec![0.0; 2 * spec.obs_dim], vec![0.0; 2 * spec.state_dim]);
    let mut out = VecStep::new(&spec);
    let mut trial = |env: &mut CentralEnv, m: &[u8]| {
        env.slot_map = m.to_vec();
        env.reset(7, &mut obs, &mut states);
        let mut total = 0.0;
        for _ in 0..4 {
            assert!(env.demonstration(&mut demo));
            env.step(&demo, &mut out);
            total += out.rewards.iter().map(|r| f64::from(*r)).sum::<f64>();
        }
        total / 8.0
    };
    let scores: Vec<(Vec<u8>, f64)> = slot_maps(2, 4)
        .unwrap()
        .into_iter()
        .map(|m| {
            let r = trial(&mut env, &m);
            (m, r)
        })
        .collect();
    assert!(scores.iter().all(|(_, r)| *r <= reward), "{scores:?} vs {map:?} {reward}");
    assert!((trial(&mut env, &map) - reward).abs() < 1e-12);
    assert!(scores.iter().any(|(_, r)| *r < reward - 0.01), "the maps differ: {scores:?}");
    // The expert is then the slot map's move on the current state.
    env.slot_map.clone_from(&map);
    assert!(env.demonstration(&mut demo));
    let g = env.inner.spec().state_dim;
    let scenario = env.inner.world().scenario().clone();
    for e in 0..2 {
        let mut want = vec![0.0; 12];
        let global = &env.inner_states[e * g..(e + 1) * g];
        slot_move(&scenario, global, &env.orders[e], &map, 1.5, &mut want);
        assert_eq!(&demo[e * 12..(e + 1) * 12], &want[..]);
    }
}

/// A flat global state of users only, at (x, y) in normalized units.
fn users_at(xy: &[(f32, f32)]) -> Vec<f32> {
    let mut global = vec![0.0; xy.len() * ENTITY_FEATURES];
    for (row, (x, y)) in global.chunks_exact_mut(ENTITY_FEATURES).zip(xy) {
        (row[2], row[3]) = (*x, *y);
    }
    global
}

#[test]
fn users_trade_slots_only_beyond_the_margin_and_an_episode_sorts_afresh() {
    // x normalized by 10 m: 0.05 is 0.5 m.
    let (scale, margin) = (10.0, 1.0);
    let mut order = UserOrder::default();
    order.update(3, &users_at(&[(0.3, 0.0), (0.0, 0.0), (0.1, 0.0)]), margin, scale);
    assert_eq!(&order.users()[..3], &[1, 2, 0], "the first update sorts by x");
    // User 1 walks 0.5 m east of user 2: within the margin, the slots stay.
    let beside = users_at(&[(0.3, 0.0), (0.15, 0.0), (0.1, 0.0)]);
    order.update(3, &beside, margin, scale);
    assert_eq!(&order.users()[..3], &[1, 2, 0]);
    assert_eq!(&users_by_position(3, &beside)[..3], &[2, 1, 0], "a plain sort swaps");
    let mut plain = order;
    plain.update(3, &beside, 0.0, scale);
    assert_eq!(plain.users(), &users_by_position(3, &beside), "no margin: a plain sort");
    // 1.5 m east of user 2 and 0.5 m past user 0: it passes user 2 only.
    let past = users_at(&[(0.3, 0.0), (0.35, 0.0), (0.2, 0.0)]);
    order.update(3, &past, margin, scale);
    assert_eq!(&order.users()[..3], &[2, 1, 0]);
    // Far past both: it reaches the last slot, in one update.
    order.update(3, &users_at(&[(0.3, 0.0), (0.9, 0.0), (0.2, 0.0)]), margin, scale);
    assert_eq!(&order.users()[..3], &[2, 0, 1]);
    // A new episode sorts afresh (x, then y); NaN positions trade nothing.
    order.restart();
    let fresh = users_at(&[(0.1, 0.2), (0.4, 0.0), (0.1, -0.3)]);
    order.update(3, &fresh, margin, scale);
    assert_eq!(&order.users()[..3], &[2, 0, 1]);
    let before = order;
    order.update(3, &users_at(&[(f32::NAN, 0.0), (0.0, 0.0), (0.1, 0.0)]), margin, scale);
    assert_eq!(order.users()[..3], before.users()[..3]);
    assert_eq!(&order.users()[3..], &before.users()[3..], "unused slots keep their index");
}

#[test]
fn the_sorted_env_keeps_each_episodes_order_and_reads_its_last_state_in_it() {
    let _rng = crate::nets::burn_rng_lock();
    let central = CentralArgs {
        central_frame: CentralFrame::RelativeSorted,
        central_step_m: 1.5,
        central_expert: CentralExpert::SlotMap,
        central_sort_margin_m: 3.0,
    };
    let s = Scenario::preset(Preset::Conference4Ue);
    let mut env = env_on(&s, 2, central);
    env.slot_map = vec![0, 1, 2, 3];
    let spec = env.spec();
    let (mut obs, mut states) = (vec![0.0; 2 * spec.obs_dim], vec![0.0; 2 * spec.state_dim]);
    env.reset(3, &mut obs, &mut states);
    let g = env.inner.spec().state_dim;
    let frame = |global: &[f32], compat: &CompatMatrix, order: &UserOrder| {
        let mut o = vec![0.0; spec.obs_dim];
        central.write_input(&s, global, compat, order, &mut o);
        o
    };
    // The test keeps its own orders, and counts the ticks they differ from a plain sort.
    let mut mine = [UserOrder::default(); 2];
    for (e, order) in mine.iter_mut().enumerate() {
        central.update_order(&s, &env.inner_states[e * g..(e + 1) * g], order);
        assert_eq!(order.users(), &users_by_position(4, &env.inner_states[e * g..]));
    }
    let (mut out, mut demo) = (VecStep::new(&spec), vec![0.0; 2 * spec.action_dim]);
    let mut held = 0;
    for t in 0..s.control.episode_ticks {
        let compat = env.inner.high_level.compat.clone();
        assert!(env.demonstration(&mut demo));
        env.step(&demo, &mut out);
        for (e, order) in mine.iter_mut().enumerate() {
            let rows = e * g..(e + 1) * g;
            let w = e * spec.obs_dim..(e + 1) * spec.obs_dim;
            let now = &env.inner.high_level.compat[e];
            if out.truncated[e] {
                let mut last = *order;
                central.update_order(&s, &env.inner_step.final_states[rows.clone()], &mut last);
                let want = frame(&env.inner_step.final_states[rows.clone()], &compat[e], &last);
                assert_eq!(out.final_states[w.clone()], want[..], "tick {t}");
                order.restart();
            }
            central.update_order(&s, &env.inner_step.states[rows.clone()], order);
            assert_eq!(out.states[w], frame(&env.inner_step.states[rows.clone()], now, order)[..]);
            held +=
                usize::from(order.users() != &users_by_position(4, &env.inner_step.states[rows]));
        }
    }
    assert!(out.truncated.iter().all(|t| *t), "one whole episode");
    assert!(held > 0, "the margin held an order a plain sort would have changed");
    for (e, order) in mine.iter().enumerate() {
        assert_eq!(order.users(), &users_by_position(4, &env.inner_states[e * g..]), "afresh");
        assert_eq!(&env.orders[e], order);
    }
}
