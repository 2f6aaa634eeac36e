//! User placement and mobility (DESIGN.md §2, §5 evaluation protocol).

use rand::{Rng, RngExt};
use tessera_shared::Vec3;
use tessera_shared::scenario::{MobilityConfig, UserConfig};

/// Tries per user before the separation rule is given up.
const PLACEMENT_TRIES: usize = 1000;
/// Random directions tried per move before a user stays put.
const MOVE_TRIES: usize = 16;

fn uniform_in_region(rng: &mut impl Rng, cfg: &UserConfig) -> Vec3 {
    let r = &cfg.region;
    Vec3::new(rng.random_range(r.x[0]..=r.x[1]), rng.random_range(r.y[0]..=r.y[1]), cfg.height_m)
}

/// Samples `cfg.count` users uniformly in the region at the user height, at least
/// `min_separation_m` apart, each position accepted by `is_free` (e.g. not inside a
/// wall). When the rule cannot be met in [`PLACEMENT_TRIES`] tries, the last candidate
/// accepted by `is_free` is used.
pub fn sample_users(
    rng: &mut impl Rng,
    cfg: &UserConfig,
    is_free: impl Fn(&Vec3) -> bool,
) -> Vec<Vec3> {
    let mut users: Vec<Vec3> = Vec::with_capacity(cfg.count as usize);
    for _ in 0..cfg.count {
        let mut chosen = None;
        for _ in 0..PLACEMENT_TRIES {
            let p = uniform_in_region(rng, cfg);
            if !is_free(&p) {
                continue;
            }
            chosen = Some(p);
            if users.iter().all(|u| (u - p).norm() >= cfg.min_separation_m) {
                break;
            }
        }
        users.push(chosen.unwrap_or_else(|| cfg_centre(cfg)));
    }
    users
}

fn cfg_centre(cfg: &UserConfig) -> Vec3 {
    let r = &cfg.region;
    Vec3::new(0.5 * (r.x[0] + r.x[1]), 0.5 * (r.y[0] + r.y[1]), cfg.height_m)
}

/// Moves every user `step_m` in a uniformly random horizontal direction when `tick` is
/// a multiple of `every_ticks` (tick 0 excluded). A move that would leave the region or
/// fail `is_free` is redrawn; after [`MOVE_TRIES`] failures the user stays.
pub fn move_users(
    rng: &mut impl Rng,
    tick: u32,
    mobility: &MobilityConfig,
    cfg: &UserConfig,
    users: &mut [Vec3],
    is_free: impl Fn(&Vec3) -> bool,
) {
    let every = u32::from(mobility.every_ticks.max(1));
    if tick == 0 || !tick.is_multiple_of(every) {
        return;
    }
    for u in users.iter_mut() {
        for _ in 0..MOVE_TRIES {
            let a = rng.random_range(0.0..core::f32::consts::TAU);
            let p = *u + Vec3::new(a.cos(), a.sin(), 0.0) * mobility.step_m;
            if cfg.region.contains_xy(&p) && is_free(&p) {
                *u = p;
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::StdRng;
    use tessera_shared::{Preset, Scenario};

    #[test]
    fn sampled_users_are_in_the_region_apart_and_reproducible() {
        let s = Scenario::preset(Preset::Conference4Ue);
        for seed in 0..50 {
            let users = sample_users(&mut StdRng::seed_from_u64(seed), &s.users, |_| true);
            assert_eq!(users.len(), 4);
            for (i, u) in users.iter().enumerate() {
                assert!(s.users.region.contains_xy(u) && u.z == 1.5);
                for v in &users[..i] {
                    assert!((u - v).norm() >= 1.0);
                }
            }
            let again = sample_users(&mut StdRng::seed_from_u64(seed), &s.users, |_| true);
            assert_eq!(users, again);
        }
    }

    #[test]
    fn is_free_is_respected() {
        let s = Scenario::preset(Preset::Conference2Ue);
        let users = sample_users(&mut StdRng::seed_from_u64(1), &s.users, |p| p.x > 2.0);
        assert!(users.iter().all(|u| u.x > 2.0));
    }

    #[test]
    fn users_move_the_step_every_second_tick_and_stay_inside() {
        let s = Scenario::preset(Preset::Conference2Ue);
        let mut rng = StdRng::seed_from_u64(7);
        let mut users = vec![Vec3::new(4.4, 4.4, 1.5), Vec3::new(0.0, 0.0, 1.5)];
        for tick in 0..300 {
            let before = users.clone();
            move_users(&mut rng, tick, &s.mobility, &s.users, &mut users, |_| true);
            for (b, a) in before.iter().zip(&users) {
                let d = (a - b).norm();
                if tick > 0 && tick % 2 == 0 {
                    assert!((d - 0.3).abs() < 1e-4 || d == 0.0, "tick {tick}: moved {d}");
                } else {
                    assert_eq!(d, 0.0);
                }
                assert!(s.users.region.contains_xy(a));
            }
        }
    }
}
