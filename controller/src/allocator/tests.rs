use std::vec::Vec;

use tessera_shared::image::{
    DenseView, Image, ImageOptions, NetworkWeights, Quantization, write_image,
};
use tessera_shared::nets::{HEAD_DIM, HEADS};
use tessera_shared::rng::SplitMix64;
use tessera_shared::scenario::{Preset, Scenario};

use super::*;
use crate::kernels::dense::tests::reference;
use crate::policy::{policy_action, policy_mean};

fn lin(d: &DenseView<'_>, x: &[f64]) -> Vec<f64> {
    (0..d.outputs())
        .map(|r| {
            (0..d.inputs()).map(|c| f64::from(d.weight_at(r, c).unwrap()) * x[c]).sum::<f64>()
                + f64::from(d.bias().get(r).unwrap())
        })
        .collect()
}

fn relu64(v: Vec<f64>) -> Vec<f64> {
    v.into_iter().map(|x| x.max(0.0)).collect()
}

/// The allocator written out in f64 exactly as `docs/NETWORKS.md` states it, with
/// materialized keys and values: (logits, pair scores, value).
fn allocator_f64(
    net: &AllocatorView<'_>,
    state: &GlobalState,
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>, f64) {
    let rows: Vec<Vec<f64>> =
        state.rows().iter().map(|r| r.iter().map(|&x| f64::from(x)).collect()).collect();
    let e: Vec<Vec<f64>> = rows.iter().map(|x| relu64(lin(&net.embed, x))).collect();
    let (q, k, v): (Vec<_>, Vec<_>, Vec<_>) = (
        e.iter().map(|x| lin(&net.q, x)).collect(),
        e.iter().map(|x| lin(&net.k, x)).collect(),
        e.iter().map(|x| lin(&net.v, x)).collect(),
    );
    let n = e.len();
    let h: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            let mut heads = std::vec![0.0; MODEL_DIM];
            for hd in 0..HEADS {
                let c = hd * HEAD_DIM..(hd + 1) * HEAD_DIM;
                let s: Vec<f64> = (0..n)
                    .map(|j| {
                        c.clone().map(|x| q[i][x] * k[j][x]).sum::<f64>() / (HEAD_DIM as f64).sqrt()
                    })
                    .collect();
                let m = s.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                let total: f64 = s.iter().map(|x| (x - m).exp()).sum();
                for x in c {
                    heads[x] = (0..n).map(|j| (s[j] - m).exp() / total * v[j][x]).sum();
                }
            }
            let z: Vec<f64> = lin(&net.o, &heads).iter().zip(&e[i]).map(|(a, b)| a + b).collect();
            let mean = z.iter().sum::<f64>() / MODEL_DIM as f64;
            let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / MODEL_DIM as f64;
            z.iter()
                .enumerate()
                .map(|(c, x)| {
                    (x - mean) / (var + 1e-5).sqrt() * f64::from(net.ln_gamma.get(c).unwrap())
                        + f64::from(net.ln_beta.get(c).unwrap())
                })
                .collect()
        })
        .collect();
    let (ku, ls) = (state.users, state.segments);
    let logits = (0..ls)
        .map(|l| {
            let ps = lin(&net.ps, &h[ku + l]);
            (0..ku)
                .map(|kk| {
                    let pu = lin(&net.pu, &h[kk]);
                    ps.iter().zip(&pu).map(|(a, b)| a * b).sum::<f64>() / (MODEL_DIM as f64).sqrt()
                })
                .collect()
        })
        .collect();
    let pairs = (0..ls)
        .map(|l| {
            let qs = lin(&net.qs, &h[ku + l]);
            (0..ku)
                .map(|kk| {
                    let qu = lin(&net.qu, &h[kk]);
                    let hidden: Vec<f64> =
                        qs.iter().zip(&qu).map(|(a, b)| (a + b).max(0.0)).collect();
                    lin(&net.pair, &hidden)[0]
                })
                .collect()
        })
        .collect();
    let mean: Vec<f64> =
        (0..MODEL_DIM).map(|c| h.iter().map(|r| r[c]).sum::<f64>() / n as f64).collect();
    (logits, pairs, lin(&net.v0, &mean)[0])
}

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
            let (logits, pairs, value) = allocator_f64(&net, &state);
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
            let x: Vec<f64> = obs.iter().map(|&v| f64::from(v)).collect();
            let want = lin(&net.l3, &relu64(lin(&net.l2, &relu64(lin(&net.l1, &x)))));
            for (g, w) in mu.iter().zip(&want) {
                assert!((f64::from(*g) - w).abs() < 1e-5, "{g} vs {w}");
            }
            let a = policy_action(&net, &obs, 0.3, &mut Scratch::new());
            for (g, w) in a.iter().zip(&want) {
                assert!((f64::from(*g) - w.tanh() * 0.3).abs() < 1e-5);
            }
        }
        // `reference` of the kernel tests agrees with this file's `lin`.
        let l1 = img.policy(0).unwrap().l1;
        assert_eq!(reference(&l1, &[0.5; 9]), lin(&l1, &[0.5; 9]));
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
