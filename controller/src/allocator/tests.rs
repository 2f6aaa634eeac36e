use std::vec::Vec;

use tessera_shared::image::{
    AllocatorWeights, Image, ImageOptions, NetworkWeights, PolicyWeights, Quantization, write_image,
};
use tessera_shared::reference;
use tessera_shared::rng::SplitMix64;
use tessera_shared::scenario::{Preset, Scenario};

use super::*;
use crate::policy::{policy_action, policy_mean};

fn random_state(r: &mut SplitMix64, users: usize, segments: usize) -> GlobalState {
    let s = Scenario::preset(Preset::Conference4Ue);
    let n = &s.normalization;
    let u: Vec<_> = (0..users)
        .map(|_| {
            tessera_shared::Vec3::new(4.0 * r.next_signed_f32(), 5.0 * r.next_signed_f32(), 1.5)
        })
        .collect();
    let c: Vec<_> = (0..segments)
        .map(|_| tessera_shared::Vec3::new(7.0 * r.next_signed_f32(), 9.5, 2.9))
        .collect();
    let f: Vec<_> = (0..segments)
        .map(|_| {
            tessera_shared::Vec3::new(3.0 * r.next_signed_f32(), 3.0 * r.next_signed_f32(), 1.0)
        })
        .collect();
    GlobalState::encode(n, &u, &c, &f)
}

fn image(preset: Preset, quantization: Quantization, seed: u64) -> Vec<u8> {
    let s = Scenario::preset(preset);
    let w = NetworkWeights::random(s.segment_count(), seed);
    write_image(&s, &w, &ImageOptions { quantization, ..ImageOptions::default() }).unwrap()
}

#[test]
fn allocator_matches_the_f64_reference() {
    let s = Scenario::preset(Preset::Conference4Ue);
    let mut r = SplitMix64::new(21);
    for q in [Quantization::F32, Quantization::Int8] {
        let bytes = image(Preset::Conference4Ue, q, 5);
        let img = Image::new_checked(&bytes[..], &s).unwrap();
        let net = img.allocator();
        for (users, segments) in [(4, 4), (2, 4), (8, 8), (1, 1)] {
            let state = random_state(&mut r, users, segments);
            let out = allocator_forward(&net, &state, &mut Scratch::new());
            let rows: Vec<&[f32]> = state.rows().iter().map(|r| &r[..]).collect();
            let want = reference::allocator(&AllocatorWeights::from_view(&net), &rows, users);
            let (logits, pairs, value) = (want.logits, want.pair, want.value);
            assert!((f64::from(out.value) - value).abs() < 1e-5, "{} vs {value}", out.value);
            for l in 0..segments {
                for k in 0..users {
                    let (g, w) = (f64::from(out.logits[l][k]), logits[l][k]);
                    assert!((g - w).abs() < 1e-5, "{q:?} logit {l},{k}: {g} vs {w}");
                    let (g, w) = (f64::from(out.pair_scores[l][k]), pairs[l][k]);
                    assert!((g - w).abs() < 1e-5, "{q:?} pair {l},{k}: {g} vs {w}");
                }
            }
            assert_eq!((out.users, out.segments), (users, segments));
        }
    }
}

#[test]
fn policy_matches_the_f64_reference() {
    let s = Scenario::preset(Preset::Conference2Ue);
    let mut r = SplitMix64::new(22);
    for q in [Quantization::F32, Quantization::Int8] {
        let bytes = image(Preset::Conference2Ue, q, 6);
        let img = Image::new_checked(&bytes[..], &s).unwrap();
        for l in 0..4 {
            let net = img.policy(l).unwrap();
            let obs: [f32; 9] = core::array::from_fn(|_| r.next_signed_f32() * 2.0);
            let mu = policy_mean(&net, &obs, &mut Scratch::new());
            let want = reference::mlp(&PolicyWeights::from_view(&net), &obs);
            for (g, w) in mu.iter().zip(&want) {
                assert!((f64::from(*g) - w).abs() < 1e-5, "{g} vs {w}");
            }
            let a = policy_action(&net, &obs, 0.3, &mut Scratch::new());
            for (g, w) in a.iter().zip(&want) {
                assert!((f64::from(*g) - w.tanh() * 0.3).abs() < 1e-5);
            }
        }
    }
}

fn output(users: usize, segments: usize, r: &mut SplitMix64) -> AllocatorOutput {
    AllocatorOutput {
        logits: core::array::from_fn(|_| core::array::from_fn(|_| r.next_signed_f32())),
        pair_scores: core::array::from_fn(|_| core::array::from_fn(|_| r.next_signed_f32())),
        value: r.next_signed_f32(),
        count_table: core::array::from_fn(|_| r.next_signed_f32()),
        users,
        segments,
    }
}

#[test]
fn q_value_follows_the_formula() {
    let mut r = SplitMix64::new(3);
    let out = output(2, 4, &mut r);
    let b = [1u8, 0, 1, 1, 0, 0, 0, 0];
    let want = out.value
        + (out.pair_scores[0][1]
            + out.pair_scores[1][0]
            + out.pair_scores[2][1]
            + out.pair_scores[3][1])
            / 4.0
        + out.count_table[1]
        + out.count_table[3];
    assert!((out.q_value(&b) - want).abs() < 1e-6);
}

/// Brute force of the documented decision: the best `Q + α C` among the allocations
/// that serve as many users as the greedy allocation does.
#[test]
fn enumeration_finds_the_brute_force_argmax_with_the_prior() {
    let mut r = SplitMix64::new(4);
    let s = Scenario::preset(Preset::Conference4Ue);
    let users = [
        tessera_shared::Vec3::new(-3.0, 2.0, 1.5),
        tessera_shared::Vec3::new(3.0, -4.0, 1.5),
        tessera_shared::Vec3::new(0.0, 0.0, 1.5),
        tessera_shared::Vec3::new(2.0, 4.0, 1.5),
    ];
    let c =
        CompatMatrix::compute(&s, &users, &tessera_shared::compat::VisibilityMask::all_visible());
    for _ in 0..20 {
        let out = output(4, 4, &mut r);
        let prior = CompatPrior { matrix: &c, alpha: 1.0 };
        let got = decide(&out, Some(prior));
        let score = |b: &[u8]| out.q_value(b) + c.allocation_score(b);
        let floor = c.coverage_floor();
        assert_eq!(floor.seen, 4, "every user of this room can be served");
        let mut best = (f32::NEG_INFINITY, [0u8; 4]);
        for i in 0..256usize {
            let b = [(i % 4) as u8, (i / 4 % 4) as u8, (i / 16 % 4) as u8, (i / 64) as u8];
            if c.coverage(&b).meets(&floor) && score(&b) > best.0 {
                best = (score(&b), b);
            }
        }
        assert_eq!(&got[..4], &best.1);
        assert_eq!(&got[4..], &[0; 4]);
        // Served users: the prior never starves one (here: every segment on its own user).
        assert_eq!(c.coverage(&got[..4]).seen, 4);
        // Without the prior the same scores may pick a starving allocation; the
        // unconstrained argmax of Q is what `decide(.., None)` returns.
        let free = decide(&out, None);
        let q_best = (0..256usize)
            .map(|i| [(i % 4) as u8, (i / 4 % 4) as u8, (i / 16 % 4) as u8, (i / 64) as u8])
            .fold((f32::NEG_INFINITY, [0u8; 4]), |best, b| {
                if out.q_value(&b) > best.0 { (out.q_value(&b), b) } else { best }
            });
        assert_eq!(&free[..4], &q_best.1);
    }
}

#[test]
fn large_problems_score_the_proposal_neighbourhood() {
    // K^L = 8^4 > 256: the mode and its single-segment changes are scored.
    let mut r = SplitMix64::new(5);
    let mut out = output(8, 4, &mut r);
    out.pair_scores = [[0.0; MAX_USERS]; MAX_SEGMENTS];
    out.count_table = [0.0; COUNT_TABLE_LEN];
    out.logits = [[0.0; MAX_USERS]; MAX_SEGMENTS];
    for l in 0..4 {
        out.logits[l][l] = 5.0;
    }
    assert_eq!(&out.proposal_mode()[..4], &[0, 1, 2, 3]);
    // One change of the mode scores best: segment 2 to user 7.
    out.pair_scores[2][7] = 4.0;
    assert_eq!(&decide(&out, None)[..4], &[0, 1, 7, 3]);
    // Two changes are out of reach; the best single change wins.
    out.pair_scores[2][7] = 0.0;
    out.pair_scores[0][5] = 3.0;
    out.pair_scores[1][6] = 4.0;
    assert_eq!(&decide(&out, None)[..4], &[0, 6, 2, 3]);
    let p = out.proposal(0);
    assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-6 && p[0] > p[1]);
}

#[test]
fn non_finite_scores_never_panic_and_stay_in_range() {
    let mut r = SplitMix64::new(6);
    let mut out = output(3, 5, &mut r);
    out.value = f32::NAN;
    out.logits[0][0] = f32::INFINITY;
    let b = decide(&out, None);
    assert!(b[..5].iter().all(|&k| k < 3));
    assert!(b[5..].iter().all(|&k| k == 0));
}
