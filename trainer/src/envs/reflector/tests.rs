use super::*;
use tessera_firmware_sim::rt::{TileModel, TracerOptions};
use tessera_shared::scenario::Preset;

fn world() -> World {
    let s = Scenario::preset(Preset::Conference2Ue);
    World::new(&s, TracerOptions::with_tile_model(TileModel::GeometricOptics)).expect("world")
}

#[test]
fn reward_is_normalized_and_compensates_path_loss() {
    assert!((reward(-70.0, REWARD_REF_DISTANCE_M, 2.0)).abs() < 1e-6);
    assert!((reward(-60.0, REWARD_REF_DISTANCE_M, 0.0) - 1.0).abs() < 1e-6);
    // 10 m instead of 5 m with n = 2: +6.02 dB of compensation.
    assert!((reward(-70.0, 10.0, 2.0) - 0.60206).abs() < 1e-4);
    assert_eq!(reward(-70.0, 10.0, 0.0), reward(-70.0, 1.0, 0.0));
}

#[test]
fn episodes_truncate_reset_and_are_reproducible() {
    let cfg = EnvConfig {
        num_envs: 2,
        reward_exponent: 2.0,
        loc_sigma_m: 0.1,
        low_level: LowLevelArgs::default(),
        installation: None,
    };
    let run = || {
        let mut env = ReflectorEnv::new(world(), cfg, RandomAllocation::new(3));
        let spec = env.spec();
        assert_eq!((spec.num_agents, spec.obs_dim, spec.state_dim), (4, 9, 6 * 8));
        let mut obs = vec![0.0; 2 * 4 * 9];
        let mut states = vec![0.0; 2 * 48];
        env.reset(5, &mut obs, &mut states);
        let mut out = VecStep::new(&spec);
        let actions = vec![0.1f32; 2 * 4 * 3];
        let mut returns = Vec::new();
        for t in 0..100 {
            env.step(&actions, &mut out);
            assert!(out.rewards.iter().all(|r| r.is_finite()));
            assert_eq!(out.truncated, vec![t == 99; 2]);
            returns.extend(out.episodes.iter().map(|e| e.episodic_return));
        }
        assert_eq!(returns.len(), 2);
        // Focal points stay in their boxes; the new episode restarted at tick 0.
        for slot in &env.slots {
            assert_eq!(slot.tick, 0);
            for (f, seg) in slot.device.frame().focal_points().iter().zip(&env.inner.segments) {
                assert!(seg.focal_box.contains(f));
            }
        }
        (returns, obs, out.obs.clone())
    };
    assert_eq!(run(), run());
}

#[test]
fn the_env_step_matches_the_device_heuristic_geometry() {
    // With the focal points on the users (the heuristic's rule) the reward must be far
    // above the rest pose's: checks that actions move the tiles the device's way.
    let cfg = EnvConfig {
        num_envs: 1,
        reward_exponent: 0.0,
        loc_sigma_m: 0.0,
        low_level: LowLevelArgs::default(),
        installation: None,
    };
    let mut env = ReflectorEnv::new(physical_optics_world(), cfg, GreedyAllocation);
    let spec = env.spec();
    let (mut obs, mut states) = (vec![0.0; 36], vec![0.0; 48]);
    env.reset(2, &mut obs, &mut states);
    let mut out = VecStep::new(&spec);
    let rest_angles = env.world().rest_angles();
    let mut rest_report = [PowerReport::default()];
    let (mut focused, mut rest) = (0.0, 0.0);
    let mut actions = vec![0.0f32; 12];
    for _ in 0..20 {
        // Δf toward the assigned user, as far as δmax allows: the demonstration.
        assert!(env.demonstration(&mut actions));
        let slot = &env.slots[0];
        let segments = &env.inner.segments;
        let frame = slot.device.frame();
        // The rest pose, scored on what this step scores: the same true positions and
        // allocation, each segment rewarded with its user's RSSI.
        let at_rest = Environment { links: slot.room.links(), angles: &rest_angles };
        env.world().received_power_batch(&[at_rest], &mut rest_report).expect("rest pose");
        rest = (0..4)
            .map(|l| {
                let k = usize::from(frame.allocation()[l]);
                let d = f64::from((slot.room.users()[k] - segments[l].centroid).norm());
                reward(rest_report[0].power_dbm[k], d, 0.0)
            })
            .sum::<f32>()
            / 4.0;
        env.step(&actions, &mut out);
        focused = out.rewards.iter().sum::<f32>() / 4.0;
    }
    // n = 0: a unit of reward is REWARD_SCALE_DB of RSSI.
    let gain_db = f64::from(focused - rest) * REWARD_SCALE_DB;
    assert!(gain_db > FOCUS_GAIN_DB, "focused {focused}, rest {rest}: {gain_db:.1} dB");
}

#[test]
fn the_demonstration_puts_every_focal_point_on_its_held_user() {
    // With a geometric move that reaches the users the demonstration is no residual at
    // all; without one it steps δmax per axis toward the held user (the heuristic-step).
    for (g, at_user) in [(20.0, true), (0.0, false)] {
        let low_level = LowLevelArgs { tracking_step_m: g, ..LowLevelArgs::default() };
        let cfg = EnvConfig {
            num_envs: 2,
            reward_exponent: 2.0,
            loc_sigma_m: 0.5,
            low_level,
            installation: None,
        };
        let mut env = ReflectorEnv::new(world(), cfg, RandomAllocation::new(1));
        let spec = env.spec();
        let (mut obs, mut states) = (vec![0.0; 2 * 4 * 9], vec![0.0; 2 * spec.state_dim]);
        env.reset(4, &mut obs, &mut states);
        let (mut out, mut actions) = (VecStep::new(&spec), vec![f32::NAN; 2 * 4 * 3]);
        let s = env.world().scenario().clone();
        for _ in 0..30 {
            assert!(env.demonstration(&mut actions));
            assert!(actions.iter().all(|a| a.abs() <= spec.action_bound), "{actions:?}");
            if at_user {
                assert!(actions.iter().all(|a| a.abs() < 1e-5), "{actions:?}");
            }
            let before: Vec<(Vec<Vec3>, Vec<Vec3>, Vec<u8>)> = env
                .slots
                .iter()
                .map(|slot| {
                    let frame = slot.device.frame();
                    let held = slot.device.users(&s).to_vec();
                    (frame.focal_points().to_vec(), held, frame.allocation().to_vec())
                })
                .collect();
            env.step(&actions, &mut out);
            for (slot, (focal, held, allocation)) in env.slots.iter().zip(before) {
                if slot.tick == 0 {
                    continue; // a new episode re-drew the focal points
                }
                for (l, seg) in env.inner.segments.iter().enumerate() {
                    let user = held[usize::from(allocation[l])];
                    let want = if at_user {
                        seg.focal_box.clamp_point(&user)
                    } else {
                        tessera_shared::steering::aim_point(
                            &focal[l],
                            &user,
                            spec.action_bound,
                            &seg.focal_box,
                        )
                    };
                    let got = slot.device.frame().focal_points()[l];
                    assert!((got - want).norm() < 1e-5, "g = {g}: {got:?} vs {want:?}");
                }
            }
        }
    }
}

/// What aiming every segment at its user gains over the rest pose at least, dB. Tiles
/// focused on a user they can serve add tens of dB (compare `heuristic` and `static`
/// in docs/RESULTS.md); a step that ignored the actions, or aimed the tiles anywhere
/// else, gains a few dB or loses.
const FOCUS_GAIN_DB: f64 = 15.0;

/// The evaluation's tile model: GO tiles reflect all or nothing, so a focal point a
/// step behind a moving user can miss it entirely.
fn physical_optics_world() -> World {
    let s = Scenario::preset(Preset::Conference2Ue);
    World::new(&s, TracerOptions::with_tile_model(TileModel::PhysicalOptics)).expect("world")
}

/// The heuristic's allocation: compatibility-greedy, so every segment serves a user it
/// can see and reach.
struct GreedyAllocation;

impl HighLevel for GreedyAllocation {
    fn allocate(&mut self, requests: &[AllocationRequest], out: &mut [Vec<u8>]) {
        for (r, b) in requests.iter().zip(out) {
            *b = r.compat.greedy_allocation()[..r.state.segments].to_vec();
        }
    }

    fn record(&mut self, _system_rewards: &[f32]) {}

    fn reseed(&mut self, _seed: u64) {}
}

/// `installation`: every episode of every environment is traced in its own room as built,
/// drawn from the episode's seed (so runs stay reproducible), and the hobby rooms serve
/// the same aim worse than the nominal one.
#[test]
fn every_episode_draws_its_own_room_as_built() {
    use tessera_firmware_sim::world::InstallationPreset;
    let nominal = EnvConfig {
        num_envs: 2,
        reward_exponent: 0.0,
        loc_sigma_m: 0.0,
        low_level: LowLevelArgs { tracking_step_m: 20.0, ..LowLevelArgs::default() },
        installation: None,
    };
    let hobby = EnvConfig { installation: Some(InstallationPreset::Hobby.tolerances()), ..nominal };
    let run = |cfg: EnvConfig| {
        let mut env = ReflectorEnv::new(world(), cfg, RandomAllocation::new(3));
        let spec = env.spec();
        let mut obs = vec![0.0; spec.num_envs * spec.num_agents * spec.obs_dim];
        let mut states = vec![0.0; spec.num_envs * spec.state_dim];
        env.reset(5, &mut obs, &mut states);
        let mut out = VecStep::new(&spec);
        let actions = vec![0.0f32; spec.num_envs * spec.num_agents * 3];
        let mut rssi = Vec::new();
        let mut rooms = Vec::new();
        for _ in 0..2 {
            let pose = |slot: &Slot| slot.built.as_ref().map(|b| b.world.access_point_position());
            rooms.extend(env.slots.iter().map(pose));
            for _ in 0..100 {
                env.step(&actions, &mut out);
            }
            rssi.extend(out.episodes.iter().filter_map(|e| e.mean_rssi_dbm));
        }
        (rssi, rooms)
    };
    let (ideal, no_rooms) = run(nominal);
    assert!(no_rooms.iter().all(Option::is_none));
    let (built, rooms) = run(hobby);
    assert_eq!(run(hobby), (built.clone(), rooms.clone()), "reproducible");
    let rooms: Vec<_> = rooms.into_iter().map(Option::unwrap).collect();
    for (i, a) in rooms.iter().enumerate() {
        assert!(rooms[i + 1..].iter().all(|b| a != b), "every episode and env has its own room");
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(mean(&ideal) - mean(&built) > 3.0, "{ideal:?} vs {built:?}");
}
