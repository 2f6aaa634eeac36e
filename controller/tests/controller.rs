//! The controller end to end on the conference room: boot outcomes, the fallback rule,
//! fix handling, allocation timing, the step order, and invariants under any input.

use std::sync::OnceLock;

use proptest::prelude::*;
use tessera_controller::{
    BootOutcome, ControlState, Controller, Fix, Networks, Scratch, StateView, policy_action,
};
use tessera_shared::compat::{CompatMatrix, VisibilityMask};
use tessera_shared::focus::tile_angles;
use tessera_shared::image::{
    ImageError, ImageOptions, NetworkWeights, Quantization, SigningKey, write_image,
};
use tessera_shared::limits::MAX_SEGMENTS;
use tessera_shared::obs::low_level_observation;
use tessera_shared::steering::aim_point;
use tessera_shared::{Preset, Scenario, Vec3};

fn scenario() -> &'static Scenario {
    static S: OnceLock<Scenario> = OnceLock::new();
    S.get_or_init(|| Scenario::preset(Preset::Conference2Ue))
}

fn leak(v: Vec<u8>) -> &'static [u8] {
    Box::leak(v.into_boxed_slice())
}

fn weights(scale: f32) -> NetworkWeights {
    let mut w = NetworkWeights::random(4, 11);
    let scale_dense = |d: &mut tessera_shared::image::DenseWeights| {
        d.weight.iter_mut().chain(d.bias.iter_mut()).for_each(|x| *x *= scale)
    };
    let a = &mut w.allocator;
    for d in [&mut a.embed, &mut a.q, &mut a.k, &mut a.v, &mut a.o, &mut a.ps, &mut a.pu] {
        scale_dense(d);
    }
    for d in [&mut a.qs, &mut a.qu, &mut a.pair, &mut a.v0] {
        scale_dense(d);
    }
    for p in &mut w.policies {
        for d in [&mut p.l1, &mut p.l2, &mut p.l3] {
            scale_dense(d);
        }
    }
    w
}

/// Valid images whose weights are scaled by 1, 1e3, 1e12 and 1e30 (activations
/// overflow to ±∞ and NaN), f32 and int8.
fn images() -> &'static [&'static [u8]] {
    static I: OnceLock<Vec<&'static [u8]>> = OnceLock::new();
    I.get_or_init(|| {
        let mut out = Vec::new();
        for scale in [1.0, 1e3, 1e12, 1e30] {
            for quantization in [Quantization::F32, Quantization::Int8] {
                let opts = ImageOptions { quantization, ..ImageOptions::default() };
                out.push(leak(write_image(scenario(), &weights(scale), &opts).unwrap()));
            }
        }
        out
    })
}

fn key() -> SigningKey {
    SigningKey::from_bytes(&[9; 32])
}

fn user(x: f32, y: f32) -> Vec3 {
    Vec3::new(x, y, 1.5)
}

/// Every angle inside its tile's limits, every focal point inside its box, every
/// allocation entry a user.
fn assert_invariants(c: &Controller<'_>) {
    let s = scenario();
    let frame = c.frame();
    assert_eq!(frame.len(), s.tile_count());
    for (i, a) in frame.angles().iter().enumerate() {
        let t = s.tile(i).unwrap();
        assert!(t.limits.contains(*a), "tile {i}: {a:?} outside {:?}", t.limits);
        let cmd = frame.command(i).unwrap();
        for us in [cmd.pulses.theta_us, cmd.pulses.phi_us] {
            assert!((1000..=2000).contains(&us), "pulse {us}");
        }
    }
    for (l, f) in frame.focal_points().iter().enumerate() {
        assert!(s.segment(l).unwrap().focal_box.contains(f), "segment {l}: {f:?}");
    }
    assert!(frame.allocation().iter().all(|&k| usize::from(k) < s.user_count()));
}

#[test]
fn a_valid_image_runs_the_policy() {
    let (c, outcome) = Controller::boot(images()[0], scenario(), None);
    assert_eq!(
        outcome,
        BootOutcome::Policy { quantization: Quantization::F32, signature_verified: false }
    );
    assert_eq!(c.outcome(), outcome);
    assert!(c.image().is_some());
    let (_, outcome) = Controller::boot(images()[1], scenario(), None);
    assert!(matches!(outcome, BootOutcome::Policy { quantization: Quantization::Int8, .. }));
}

#[test]
fn with_a_key_only_a_correctly_signed_image_runs() {
    let s = scenario();
    let k = key();
    let vk = k.verifying_key();
    let signed = leak(
        write_image(
            s,
            &weights(1.0),
            &ImageOptions { signing_key: Some(&k), ..ImageOptions::default() },
        )
        .unwrap(),
    );
    let (_, o) = Controller::boot(signed, s, Some(&vk));
    assert_eq!(
        o,
        BootOutcome::Policy { quantization: Quantization::F32, signature_verified: true }
    );
    let (c, o) = Controller::boot(images()[0], s, Some(&vk));
    assert_eq!(o, BootOutcome::Fallback(ImageError::Unsigned));
    assert!(c.image().is_none());
    let other = SigningKey::from_bytes(&[10; 32]).verifying_key();
    let (_, o) = Controller::boot(signed, s, Some(&other));
    assert_eq!(o, BootOutcome::Fallback(ImageError::BadSignature));
    // Without a key the signature is not required.
    let (_, o) = Controller::boot(signed, s, None);
    assert!(matches!(o, BootOutcome::Policy { signature_verified: false, .. }));
}

#[test]
fn refused_images_report_the_failed_check() {
    let s = scenario();
    let (_, o) = Controller::boot(&[], s, None);
    assert_eq!(o, BootOutcome::Fallback(ImageError::BadMagic));
    let mut corrupt = images()[0].to_vec();
    corrupt[1000] ^= 0x40;
    let (_, o) = Controller::boot(leak(corrupt), s, None);
    assert_eq!(o, BootOutcome::Fallback(ImageError::DigestMismatch));
    let four = Scenario::preset(Preset::Conference4Ue);
    let (_, o) = Controller::boot(images()[0], &four, None);
    assert!(matches!(o, BootOutcome::Fallback(ImageError::FingerprintMismatch { .. })));
}

#[test]
fn fallback_is_the_heuristic_rule() {
    let s = scenario();
    let (mut c, _) = Controller::boot(&[0xff; 64], s, None);
    let mut mask = VisibilityMask::all_visible();
    mask.set(1, 0, false);
    c.set_visibility(mask);
    let users = [user(-3.0, 2.5), user(3.5, -4.0)];
    let frame = c.step(0, &Fix::from_positions(&users)).clone();
    let want = CompatMatrix::compute(s, &users, &mask).greedy_allocation();
    assert_eq!(frame.allocation(), &want[..4]);
    let ap = s.access_point();
    for l in 0..4 {
        let seg = s.segment(l).unwrap();
        let f = seg.focal_box.clamp_point(&users[usize::from(want[l])]);
        assert_eq!(frame.focal_points()[l], f);
        for i in seg.tiles.clone() {
            let t = s.tile(i).unwrap();
            assert_eq!(frame.angles()[i], tile_angles(&t.centre, &ap, &f, &t.limits));
        }
    }
    assert_invariants(&c);
}

#[test]
fn allocation_happens_every_t_ticks() {
    let s = scenario();
    let (mut c, _) = Controller::boot(&[], s, None);
    let a = [user(-4.0, 4.0), user(4.0, -5.0)];
    let b = [a[1], a[0]];
    let first = c.step(0, &Fix::from_positions(&a)).allocation().to_vec();
    // The users swap at tick 3; the segments follow at tick T = 10, not before.
    for t in 1..10 {
        let fix = Fix::from_positions(if t >= 3 { &b } else { &a });
        assert_eq!(c.step(t, &fix).allocation(), &first[..], "tick {t}");
    }
    let swapped = c.step(10, &Fix::from_positions(&b)).allocation().to_vec();
    assert_ne!(swapped, first);
    let want = CompatMatrix::compute(s, &b, &VisibilityMask::all_visible()).greedy_allocation();
    assert_eq!(&swapped[..], &want[..4]);
}

#[test]
fn bad_or_missing_fixes_hold_the_last_valid_position() {
    let (mut c, _) = Controller::boot(&[], scenario(), None);
    let good = [user(1.0, 1.0), user(-2.0, -3.0)];
    c.step(0, &Fix::from_positions(&good));
    assert_eq!(c.users(), &good);
    let bad = [
        Fix::NONE,
        Fix::from_positions(&[Vec3::new(f32::NAN, 0.0, 1.5), Vec3::new(0.0, f32::INFINITY, 1.5)]),
        Fix::from_positions(&[user(30.0, 0.0), user(0.0, -9.0)]),
        Fix::from_positions(&[Vec3::new(0.0, 0.0, f32::NEG_INFINITY)]),
    ];
    for (t, fix) in bad.iter().enumerate() {
        c.step(t as u32 + 1, fix);
        assert_eq!(c.users(), &good, "fix {t}");
    }
    let mut partial = Fix::NONE;
    partial.users[1] = Some(user(2.0, 2.0));
    c.step(9, &partial);
    assert_eq!(c.users(), &[good[0], user(2.0, 2.0)]);
}

#[test]
fn policy_step_follows_the_documented_order() {
    let s = scenario();
    // The paper's action (g = 0, one of `images()`) and a residual image (g = 2 m).
    let tracking = ImageOptions { tracking_step_m: 2.0, ..ImageOptions::default() };
    let residual = leak(write_image(s, &weights(1.0), &tracking).unwrap());
    for (image, g) in [(images()[0], 0.0), (residual, 2.0)] {
        let (mut c, _) = Controller::boot(image, s, None);
        let users = [user(-1.0, 3.0), user(2.0, -2.0)];
        let fix = Fix::from_positions(&users);
        let mut previous = c.frame().focal_points().to_vec();
        let img = *c.image().unwrap();
        assert_eq!(img.header().tracking_step_m, g);
        let mut scratch = Scratch::new();
        for t in 0..25 {
            let frame = c.step(t, &fix).clone();
            for l in 0..4 {
                let seg = s.segment(l).unwrap();
                let u = users[usize::from(frame.allocation()[l])];
                // The policy sees f̃ = f + clip(u − f, ±g) and adds Δ; written out per axis.
                let mut aim = previous[l];
                for a in 0..3 {
                    aim[a] += (u[a] - previous[l][a]).clamp(-g, g);
                }
                let aim = seg.focal_box.clamp_point(&aim);
                let obs = low_level_observation(&s.normalization, &u, &seg.centroid, &aim, 0.3);
                let d = policy_action(&img.policy(l).unwrap(), &obs, 0.3, &mut scratch);
                let want = seg.focal_box.clamp_point(&(aim + Vec3::new(d[0], d[1], d[2])));
                assert_eq!(frame.focal_points()[l], want, "g {g} tick {t} segment {l}");
                assert!((want - previous[l]).iter().all(|d| d.abs() <= g + 0.3 + 1e-6));
            }
            previous = frame.focal_points().to_vec();
            assert_invariants(&c);
        }
    }
}

#[test]
fn an_invalid_scenario_commands_nothing() {
    static BAD: OnceLock<Scenario> = OnceLock::new();
    let bad = BAD.get_or_init(|| {
        let mut s = Scenario::preset(Preset::Conference2Ue);
        s.servo.theta_min_deg = 130.0;
        s
    });
    let (mut c, o) = Controller::boot(images()[0], bad, None);
    assert!(matches!(o, BootOutcome::InvalidScenario(_)));
    assert!(c.step(0, &Fix::from_positions(&[user(0.0, 0.0)])).is_empty());
}

fn coordinate() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -12.0f32..12.0,
        1 => proptest::num::f32::ANY,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(-f32::MAX),
    ]
}

fn fix() -> impl Strategy<Value = Fix> {
    proptest::collection::vec(
        proptest::option::weighted(0.8, (coordinate(), coordinate(), coordinate())),
        0..=8,
    )
    .prop_map(|v| {
        let mut f = Fix::NONE;
        for (slot, p) in f.users.iter_mut().zip(v) {
            *slot = p.map(|(x, y, z)| Vec3::new(x, y, z));
        }
        f
    })
}

/// Image contents: valid images with absurd weights, garbage, or a corrupted image.
fn image_bytes() -> impl Strategy<Value = &'static [u8]> {
    prop_oneof![
        (0..8usize).prop_map(|i| images()[i]),
        proptest::collection::vec(any::<u8>(), 0..200).prop_map(leak),
        (0..8usize, any::<usize>(), any::<u8>()).prop_map(|(i, at, x)| {
            let mut b = images()[i].to_vec();
            let n = b.len();
            b[at % n] ^= x | 1;
            leak(b)
        }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn any_fixes_and_image_keep_every_invariant(
        image in image_bytes(),
        fixes in proptest::collection::vec(fix(), 1..24),
        start in any::<u32>(),
    ) {
        let (mut c, _) = Controller::boot(image, scenario(), None);
        assert_invariants(&c);
        for (t, f) in fixes.iter().enumerate() {
            c.step(start.wrapping_add(t as u32), f);
            assert_invariants(&c);
        }
    }
}

/// The greedy allocation and, for every segment, [`StateView::on_user_action`] as its move.
struct OnUser;

impl Networks for OnUser {
    fn allocate(&mut self, _view: &StateView<'_>) -> Option<[u8; MAX_SEGMENTS]> {
        None
    }

    fn focal_moves(&mut self, view: &StateView<'_>, moves: &mut [Option<[f32; 3]>]) {
        for (l, m) in moves.iter_mut().enumerate() {
            *m = Some(view.on_user_action(l));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// The on-user action is the heuristic's aim: with no geometric move it is the
    /// heuristic-step (`δmax` toward the held user per axis), with a geometric move that
    /// reaches the user it is zero and the focal point lands on the user (in its box).
    #[test]
    fn the_on_user_action_is_the_heuristics_aim(
        fix in fix(),
        focal in proptest::collection::vec((-12.0f32..12.0, -12.0f32..12.0, -4.0f32..5.0), 4),
        reaching in any::<bool>(),
    ) {
        let s = scenario();
        let step = s.control.max_focal_step_m;
        let g = if reaching { 100.0 } else { 0.0 };
        let mut state = ControlState::new(s, g);
        let focal: Vec<Vec3> = focal.into_iter().map(|(x, y, z)| Vec3::new(x, y, z)).collect();
        state.set_focal_points(&focal);
        assert!(state.hold_fixes(s, 0, &fix), "tick 0 allocates");
        state.allocate(s, 0, &mut OnUser);
        let view = state.view(s);
        let before: Vec<Vec3> = state.frame().focal_points().to_vec();
        let mut expected = Vec::new();
        for (l, f) in before.iter().enumerate() {
            let action = view.on_user_action(l);
            assert!(action.iter().all(|d| d.is_finite() && d.abs() <= step), "{action:?}");
            let seg = s.segment(l).expect("segment");
            let user = view.users()[usize::from(state.frame().allocation()[l])];
            expected.push(if reaching {
                // f + (u − f) is u to rounding.
                assert!(action.iter().all(|d| d.abs() < 1e-5), "no residual: {action:?}");
                seg.focal_box.clamp_point(&user)
            } else {
                aim_point(f, &user, step, &seg.focal_box)
            });
        }
        state.move_focal_points(s, &mut OnUser);
        for (got, want) in state.frame().focal_points().iter().zip(&expected) {
            assert!((got - want).norm() < 1e-5, "{got:?} vs {want:?}");
        }
    }
}

#[test]
fn controller_fits_the_ram_budget() {
    // DESIGN target: ≤ 16 KiB of RAM without the image.
    assert!(core::mem::size_of::<Controller<'static>>() <= 16 * 1024);
}
