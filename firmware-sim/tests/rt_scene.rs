//! Scene-level checks of the ray tracer on the conference room (DESIGN.md §2, §4).

use tessera_firmware_sim::rt::world::mw_to_dbm;
use tessera_firmware_sim::rt::{PowerReport, TileModel, TracerOptions, UserLink, World};
use tessera_shared::compat::CompatMatrix;
use tessera_shared::geometry::Vec3;
use tessera_shared::{Preset, Scenario};

const MODELS: [TileModel; 2] = [TileModel::PhysicalOptics, TileModel::GeometricOptics];

fn world(model: TileModel) -> World {
    World::new(&Scenario::preset(Preset::Conference2Ue), TracerOptions::with_tile_model(model))
        .unwrap()
}

fn power_dbm(w: &World, users: &[Vec3], angles: &[tessera_shared::TileAngles]) -> PowerReport {
    let links: Vec<UserLink> = users.iter().map(|u| w.link(u).unwrap()).collect();
    let mut r = PowerReport::default();
    w.received_power(&links, angles, &mut r).unwrap();
    r
}

/// Grid over the user region at user height, `step_m` apart.
fn region_grid(s: &Scenario, step_m: f32) -> Vec<Vec3> {
    let r = &s.users.region;
    let nx = ((r.x[1] - r.x[0]) / step_m).round() as usize;
    let ny = ((r.y[1] - r.y[0]) / step_m).round() as usize;
    (0..=nx)
        .flat_map(|i| (0..=ny).map(move |j| (i, j)))
        .map(|(i, j)| {
            Vec3::new(r.x[0] + i as f32 * step_m, r.y[0] + j as f32 * step_m, s.users.height_m)
        })
        .collect()
}

#[test]
fn the_access_point_sees_no_point_of_the_user_region() {
    let w = world(TileModel::GeometricOptics);
    let s = w.scenario().clone();
    let ap = s.access_point();
    let mut checked = 0;
    for z in [0.3, 1.5, 2.7, 3.7] {
        for mut p in region_grid(&s, 0.1) {
            p.z = z;
            assert!(!w.line_of_sight(&ap, &p), "AP sees {p:?}");
            checked += 1;
        }
    }
    assert!(checked > 30_000);
    // The arrays, by contrast, are in plain view of the AP.
    assert!((0..w.tile_count()).all(|t| w.access_point_sees_tile(t)));
}

#[test]
fn focusing_both_arrays_on_a_user_raises_it_10_db_over_rest() {
    let users = [
        Vec3::new(0.0, 0.0, 1.5),
        Vec3::new(2.0, -2.0, 1.5),
        Vec3::new(-2.0, 2.0, 1.5),
        Vec3::new(1.0, 3.0, 1.5),
        Vec3::new(-3.0, -4.0, 1.5),
        Vec3::new(3.0, -4.5, 1.5),
    ];
    for model in MODELS {
        let w = world(model);
        let rest = w.rest_angles();
        for u in users {
            let at_rest = power_dbm(&w, &[u], &rest).power_dbm[0];
            let focused = power_dbm(&w, &[u], &w.focus_angles(&[u])).power_dbm[0];
            assert!(focused >= at_rest + 10.0, "{model:?} {u:?}: {focused} vs rest {at_rest}");
        }
    }
}

#[test]
fn arrays_at_rest_beat_no_arrays_over_the_user_region() {
    for model in MODELS {
        let w = world(model);
        let grid = region_grid(w.scenario(), 1.0);
        let rest = w.rest_angles();
        let (mut with, mut without) = (0.0, 0.0);
        for u in &grid {
            let r = power_dbm(&w, &[*u], &rest);
            with += r.power_dbm[0];
            without += r.empty_room_power_dbm(0);
        }
        let n = grid.len() as f64;
        let (with, without) = (with / n, without / n);
        assert!(with > without + 1.0, "{model:?}: rest {with} dBm vs none {without} dBm");
    }
}

#[test]
fn a_user_behind_the_inner_east_wall_is_hidden_from_the_east_array() {
    let s = Scenario::preset(Preset::Conference2Ue);
    let w = World::new(&s, TracerOptions { wall_tile_paths: true, ..TracerOptions::default() })
        .unwrap();
    let u = Vec3::new(4.5, 3.0, 1.5);
    let link = w.link(&u).unwrap();
    let mask = w.visibility(core::slice::from_ref(&link));
    assert!(!mask.get(0, 0) && !mask.get(0, 1), "east segments see the user");
    assert!(mask.get(0, 2), "the west array's first segment should see the user");
    let r = power_dbm(&w, &[u], &w.focus_angles(&[u]));
    // What the hidden segments still deliver comes over a wall.
    let hidden = r.segment_power_dbm(0, 0).max(r.segment_power_dbm(0, 1));
    assert!(r.segment_power_dbm(0, 2) > -80.0);
    assert!(hidden < r.segment_power_dbm(0, 2) - 30.0, "{hidden} dBm from hidden segments");
    let direct_only = TracerOptions { wall_tile_paths: false, ..TracerOptions::default() };
    let w = World::new(w.scenario(), direct_only).unwrap();
    let r = power_dbm(&w, &[u], &w.focus_angles(&[u]));
    assert_eq!(r.segment_power_mw[0][0] + r.segment_power_mw[0][1], 0.0);
}

#[test]
fn raising_n_past_the_rule_in_the_room_changes_less_than_a_tenth_of_a_db() {
    let s = Scenario::preset(Preset::Conference2Ue);
    let rule = World::new(&s, TracerOptions::default()).unwrap();
    // ψ_tol / 4 doubles n on every tile.
    let fine =
        World::new(&s, TracerOptions { phase_tolerance_rad: 0.025, ..TracerOptions::default() })
            .unwrap();
    let users = [Vec3::new(0.5, -1.0, 1.5), Vec3::new(-3.0, 2.5, 1.5)];
    for angles in [rule.rest_angles(), rule.focus_angles(&users[..1]), rule.focus_angles(&users)] {
        let a = power_dbm(&rule, &users, &angles);
        let b = power_dbm(&fine, &users, &angles);
        for k in 0..2 {
            let d = (a.power_dbm[k] - b.power_dbm[k]).abs();
            assert!(d < 0.1, "user {k}: {} vs {} dBm", a.power_dbm[k], b.power_dbm[k]);
        }
    }
}

/// Seeded user pairs in the user region, at least 1 m apart, all traceable.
fn user_pairs(w: &World, count: usize) -> Vec<[Vec3; 2]> {
    let r = w.scenario().users.region;
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = |lo: f32, hi: f32| {
        // xorshift64*, pinned: the README's reference levels are means over exactly this
        // sample, so moving it to `rand` (or to tessera-shared's splitmix64) would change them.
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        let x = (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * x as f32
    };
    let mut pairs = Vec::new();
    while pairs.len() < count {
        let mut p = || Vec3::new(uniform(r.x[0], r.x[1]), uniform(r.y[0], r.y[1]), 1.5);
        let pair = [p(), p()];
        if (pair[0] - pair[1]).norm() >= 1.0 && pair.iter().all(|u| w.is_free(u)) {
            pairs.push(pair);
        }
    }
    pairs
}

/// The README's reference levels: mean user power over seeded user pairs with the
/// arrays focused on their users (compatibility-greedy allocation), at rest, and without
/// reflectors. Run with `--nocapture` to print them.
#[test]
fn reference_levels() {
    for model in MODELS {
        let w = world(model);
        let s = w.scenario().clone();
        let rest = w.rest_angles();
        let (mut focused, mut at_rest, mut none, mut n) = (0.0, 0.0, 0.0, 0.0);
        for users in user_pairs(&w, 40) {
            let links: Vec<UserLink> = users.iter().map(|u| w.link(u).unwrap()).collect();
            let c = CompatMatrix::compute(&s, &users, &w.visibility(&links));
            let b = c.greedy_allocation();
            let points: Vec<Vec3> = (0..w.segment_count()).map(|l| users[b[l] as usize]).collect();
            let mut r = PowerReport::default();
            w.received_power(&links, &w.focus_angles(&points), &mut r).unwrap();
            focused += r.power_dbm[0] + r.power_dbm[1];
            w.received_power(&links, &rest, &mut r).unwrap();
            at_rest += r.power_dbm[0] + r.power_dbm[1];
            none += links.iter().map(|l| mw_to_dbm(l.empty_room_power_mw())).sum::<f64>();
            n += 2.0;
        }
        let (focused, at_rest, none) = (focused / n, at_rest / n, none / n);
        println!(
            "conference-2ue {}: focused {focused:.1} dBm, rest {at_rest:.1} dBm, no reflectors {none:.1} dBm",
            model
        );
        assert!(focused > at_rest + 10.0 && at_rest > none, "{model:?}");
    }
}
