use std::format;
use std::vec::Vec;

use ed25519_dalek::SigningKey;
use proptest::prelude::*;

use super::write::{emit_prefix, header_for};
use super::*;
use crate::scenario::Preset;

fn scenario() -> Scenario {
    Scenario::preset(Preset::Conference2Ue)
}

fn options(quantization: Quantization) -> ImageOptions<'static> {
    ImageOptions { quantization, ..ImageOptions::default() }
}

fn image_bytes(quantization: Quantization, seed: u64) -> Vec<u8> {
    let s = scenario();
    let w = NetworkWeights::random(s.segment_count(), seed);
    write_image(&s, &w, &options(quantization)).unwrap()
}

/// A shared f32 image: writing one costs ~1 MB of work, so tests reuse it.
fn f32_image() -> &'static [u8] {
    static IMAGE: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    IMAGE.get_or_init(|| image_bytes(Quantization::F32, 7))
}

fn int8_image() -> &'static [u8] {
    static IMAGE: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    IMAGE.get_or_init(|| image_bytes(Quantization::Int8, 7))
}

/// Recomputes the digest after a deliberate edit behind it, so a later check fires.
fn redigest(bytes: &mut [u8]) {
    let h = usize::from(le_u16(bytes, field::HEADER_LEN));
    let w = le_u32(bytes, field::WEIGHTS_LEN) as usize;
    let d: [u8; DIGEST_LEN] = Sha256::digest(&bytes[..field::weights(h, w).end]).into();
    bytes[field::digest(h, w)].copy_from_slice(&d);
}

/// Replaces the postcard header with `header`'s encoding (lengths and digest updated).
fn with_header(bytes: &[u8], header: &ImageHeader) -> Vec<u8> {
    let old_h = usize::from(le_u16(bytes, field::HEADER_LEN));
    let w = le_u32(bytes, field::WEIGHTS_LEN) as usize;
    let mut buf = [0u8; MAX_HEADER_LEN];
    let enc = postcard::to_slice(header, &mut buf).unwrap();
    let mut out = bytes[..PREFIX_LEN].to_vec();
    out.extend_from_slice(enc);
    out.extend_from_slice(&bytes[field::weights(old_h, w)]);
    out.extend_from_slice(&[0; DIGEST_LEN]);
    let h = enc.len();
    out[field::HEADER_LEN].copy_from_slice(&(h as u16).to_le_bytes());
    redigest(&mut out);
    out
}

const WEIGHTS_LEN_2UE_F32: u32 = 170_028 + 4 * 276_492;
/// Bytes of the conference-2ue postcard header with security counter 0.
const HEADER_LEN_2UE: usize = 42;
/// Bytes of the header after the security counter (σ, mobility step, ticks per step).
const TRACKING_LEN_2UE: usize = 9;

/// Prefix and postcard header of the conference-2ue f32 image, unsigned: the byte
/// layout of shared/README.md written out by hand (a format pin, not copied from output).
const GOLDEN_HEAD: [u8; PREFIX_LEN + HEADER_LEN_2UE] = {
    let w = WEIGHTS_LEN_2UE_F32.to_le_bytes();
    [
        b'T', b'S', b'R', b'F', // magic
        0x04, 0x00, // version 4
        42, 0x00, // header length
        w[0], w[1], w[2], w[3], // weights length
        0x00, 0x00, // signature length
        // postcard header:
        0xaf, 0xfb, 0xa3, 0x9c, 0xd5, 0xb8, 0xfc, 0xc2, 0x74, // fingerprint (varint)
        0x02, 0x04, 0x0a, // K = 2, L = 4, T = 10
        0x9a, 0x99, 0x99, 0x3e, // δmax = 0.3 (f32 LE)
        0x00, 0x00, 0x00, 0x00, // g = 0 (f32 LE)
        0x01, 0x00, 0x00, 0x80, 0x3f, // compat_prior, α = 1.0
        0x00, // quantization F32
        0x40, 0x04, 0x80, 0x01, 0x80, 0x02, // D = 64, H = 4, P = 128, hidden 256
        0x00, // security counter 0 (varint)
        0x00, 0x00, 0x00, 0x00, // localization σ = 0 (f32 LE)
        0x9a, 0x99, 0x99, 0x3e, // mobility step 0.3 m (f32 LE)
        0x02, // every 2 ticks (varint)
    ]
};

#[test]
fn test_golden_head_bytes() {
    assert_eq!(&f32_image()[..GOLDEN_HEAD.len()], &GOLDEN_HEAD[..]);
    let total = GOLDEN_HEAD.len() + WEIGHTS_LEN_2UE_F32 as usize + DIGEST_LEN;
    assert_eq!(f32_image().len(), total);
}

#[test]
fn test_deconstruct() {
    let img = Image::new_checked(f32_image(), &scenario()).unwrap();
    let h = img.header();
    assert_eq!(h.fingerprint, scenario().fingerprint().0);
    assert_eq!((h.users, h.segments, h.allocation_period_ticks), (2, 4, 10));
    assert_eq!((h.quantization, h.compat_prior, h.compat_alpha), (Quantization::F32, true, 1.0));
    assert_eq!(img.len(), f32_image().len());
    assert_eq!(img.signature(), None);
    assert_eq!(&img.digest()[..], &f32_image()[img.len() - DIGEST_LEN..]);
    let a = img.allocator();
    assert_eq!((a.embed.inputs(), a.embed.outputs()), (8, 64));
    assert_eq!((a.qs.inputs(), a.qs.outputs(), a.pair.inputs()), (64, 128, 128));
    assert_eq!(a.count_table.len(), nets::COUNT_TABLE_LEN);
    assert!(img.policy(3).is_some() && img.policy(4).is_none());
}

#[test]
fn test_construct_prefix_into_a5_buffer() {
    let mut buf = [0xa5u8; PREFIX_LEN + 2];
    emit_prefix(&mut buf, HEADER_LEN_2UE, WEIGHTS_LEN_2UE_F32 as usize, 0).unwrap();
    assert_eq!(&buf[..PREFIX_LEN], &GOLDEN_HEAD[..PREFIX_LEN]);
    assert_eq!(&buf[PREFIX_LEN..], &[0xa5, 0xa5], "wrote past the prefix");
    let header = header_for(&scenario(), &ImageOptions::default()).unwrap();
    let mut hbuf = [0xa5u8; MAX_HEADER_LEN];
    let n = postcard::to_slice(&header, &mut hbuf).unwrap().len();
    assert_eq!(&hbuf[..n], &GOLDEN_HEAD[PREFIX_LEN..]);
    assert!(hbuf[n..].iter().all(|&b| b == 0xa5));
    assert_eq!(postcard::from_bytes::<ImageHeader>(&hbuf[..n]).unwrap(), header);
}

#[test]
fn test_round_trip_weights_f32_exact() {
    let s = scenario();
    let w = NetworkWeights::random(4, 7);
    let img = Image::new_checked(f32_image(), &s).unwrap();
    let a = img.allocator();
    for (i, want) in w.allocator.q.weight.iter().enumerate() {
        assert_eq!(a.q.weight_at(i / 64, i % 64), Some(*want));
    }
    assert!(a.ln_gamma.iter().eq(w.allocator.ln_gamma.iter().copied()));
    assert!(a.count_table.iter().eq(w.allocator.count_table.iter().copied()));
    assert!(a.pair.bias().iter().eq(w.allocator.pair.bias.iter().copied()));
    let p = img.policy(2).unwrap();
    for (i, want) in w.policies[2].l2.weight.iter().enumerate().step_by(97) {
        assert_eq!(p.l2.weight_at(i / 256, i % 256), Some(*want));
    }
    assert!(p.l3.bias().iter().eq(w.policies[2].l3.bias.iter().copied()));
    // Read back whole, an f32 image gives exactly the weights it was written from.
    assert_eq!(AllocatorWeights::from_view(&a), w.allocator);
    for (l, want) in w.policies.iter().enumerate() {
        assert_eq!(&PolicyWeights::from_view(&img.policy(l).unwrap()), want, "policy {l}");
    }
}

#[test]
fn test_round_trip_weights_int8_within_half_a_step() {
    let w = NetworkWeights::random(4, 7);
    let img = Image::new_checked(int8_image(), &scenario()).unwrap();
    assert_eq!(img.header().quantization, Quantization::Int8);
    let l1 = img.policy(1).unwrap().l1;
    let want = &w.policies[1].l1;
    for r in 0..256 {
        let row = &want.weight[r * 9..r * 9 + 9];
        let step = row.iter().fold(0.0f32, |m, x| m.max(x.abs())) / 127.0;
        for (c, x) in row.iter().enumerate() {
            let got = l1.weight_at(r, c).unwrap();
            assert!((got - x).abs() <= 0.5 * step * (1.0 + 1e-5), "{got} vs {x}");
        }
    }
    assert!(l1.bias().iter().eq(want.bias.iter().copied()), "biases stay f32");
    assert!(int8_image().len() * 3 < f32_image().len());
}

#[test]
fn test_parse_bad_magic() {
    let mut b = f32_image().to_vec();
    b[0] = b'X';
    assert_eq!(Image::new_checked(&b[..], &scenario()), Err(ImageError::BadMagic));
    assert_eq!(Image::new_checked(&b"TS"[..], &scenario()), Err(ImageError::BadMagic));
}

#[test]
fn test_parse_bad_version() {
    let mut b = f32_image().to_vec();
    b[field::VERSION].copy_from_slice(&5u16.to_le_bytes());
    assert_eq!(
        Image::new_checked(&b[..], &scenario()),
        Err(ImageError::UnsupportedVersion { found: 5 })
    );
    // A version-1 image (absolute observations, no tracking step) is refused with why.
    b[field::VERSION].copy_from_slice(&1u16.to_le_bytes());
    let e = Image::new_checked(&b[..], &scenario()).unwrap_err();
    assert_eq!(e, ImageError::UnsupportedVersion { found: 1 });
    let why = std::format!("{e}");
    assert!(why.contains("older") && why.contains("retrain"), "{why}");
}

#[test]
fn test_parse_v2_and_v3_images_refused_naming_the_version() {
    // Version-2 and -3 images (same networks, no tracking settings; v2 no security
    // counter either) are refused before their digest is read, and the reason names
    // both versions, what the header lacks and the fix.
    for (old, lacks) in [(2u16, "security counter"), (3, "user tracking settings")] {
        let mut b = f32_image().to_vec();
        b[field::VERSION].copy_from_slice(&old.to_le_bytes());
        redigest(&mut b);
        let e = Image::new_checked(&b[..], &scenario()).unwrap_err();
        assert_eq!(e, ImageError::UnsupportedVersion { found: old });
        let why = std::format!("{e}");
        assert!(why.contains(&format!("version {old}")) && why.contains("this build's 4"), "{why}");
        assert!(
            why.contains(lacks) && why.contains("re-export") && !why.contains("retrain"),
            "{why}"
        );
    }
}

#[test]
fn test_security_counter_is_in_the_signed_header_and_checked() {
    let s = scenario();
    let key = SigningKey::from_bytes(&[42; 32]);
    let w = NetworkWeights::random(4, 3);
    let opts = ImageOptions {
        security_counter: 300,
        signing_key: Some(&key),
        ..options(Quantization::Int8)
    };
    let signed = write_image(&s, &w, &opts).unwrap();
    // The counter comes before the tracking settings: varint 300 = ac 02, one byte longer.
    let h = usize::from(le_u16(&signed, field::HEADER_LEN));
    assert_eq!(h, HEADER_LEN_2UE + 1);
    let counter_end = h - TRACKING_LEN_2UE;
    assert_eq!(&signed[field::header(h)][counter_end - 2..counter_end], &[0xac, 0x02]);
    let img = Image::new_checked(&signed[..], &s).unwrap();
    assert_eq!(img.header().security_counter, 300);
    assert_eq!(img.check_security_counter(0), Ok(()));
    assert_eq!(img.check_security_counter(300), Ok(()));
    assert_eq!(
        img.check_security_counter(301),
        Err(ImageError::RolledBack { counter: 300, floor: 301 })
    );
    let why = std::format!("{}", ImageError::RolledBack { counter: 300, floor: 301 });
    assert!(why.contains("300") && why.contains("301") && why.contains("rollback"), "{why}");
    // Raising the counter (digest recomputed) breaks the signature: it is signed.
    let raised = ImageHeader { security_counter: 301, ..*img.header() };
    // (The copied prefix still declares the 64 signature bytes; append the old ones.)
    let mut forged = with_header(&signed, &raised);
    forged.extend_from_slice(&signed[signed.len() - SIGNATURE_LEN..]);
    let img = Image::new_checked(&forged[..], &s).unwrap();
    assert_eq!(img.header().security_counter, 301);
    assert_eq!(img.verify_signature(&key.verifying_key()), Err(ImageError::BadSignature));
}

#[test]
fn test_parse_refuses_non_finite_or_negative_header_numbers_naming_the_field() {
    let img = Image::new_checked(f32_image(), &scenario()).unwrap();
    for bad in [f32::NAN, f32::INFINITY, -1.0] {
        for (field, h) in [
            ("compat_alpha", ImageHeader { compat_alpha: bad, ..*img.header() }),
            ("tracking_step_m", ImageHeader { tracking_step_m: bad, ..*img.header() }),
            ("loc_sigma_m", ImageHeader { loc_sigma_m: bad, ..*img.header() }),
            ("mobility_step_m", ImageHeader { mobility_step_m: bad, ..*img.header() }),
        ] {
            let b = with_header(f32_image(), &h);
            let e = Image::new_checked(&b[..], &scenario()).unwrap_err();
            assert_eq!(e, ImageError::HeaderValue { field }, "{bad}");
            let why = std::format!("{e}");
            assert!(why.contains(field) && !why.contains("α or g"), "{why}");
        }
    }
    let h = ImageHeader { tracking_step_m: 12.5, ..*img.header() };
    let b = with_header(f32_image(), &h);
    assert_eq!(Image::new_checked(&b[..], &scenario()).unwrap().header().tracking_step_m, 12.5);
}

#[test]
fn test_parse_truncated() {
    let b = f32_image();
    let n = b.len();
    assert_eq!(
        Image::new_checked(&b[..n - 1], &scenario()),
        Err(ImageError::Truncated { needed: n, available: n - 1 })
    );
    assert_eq!(
        Image::new_checked(&b[..6], &scenario()),
        Err(ImageError::Truncated { needed: PREFIX_LEN, available: 6 })
    );
    let mut odd = b.to_vec();
    odd[field::SIGNATURE_LEN].copy_from_slice(&5u16.to_le_bytes());
    assert!(matches!(Image::new_checked(&odd[..], &scenario()), Err(ImageError::Truncated { .. })));
    let mut huge = b.to_vec();
    huge[field::WEIGHTS_LEN].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        Image::new_checked(&huge[..], &scenario()),
        Err(ImageError::Truncated { .. })
    ));
}

#[test]
fn test_parse_digest_mismatch() {
    let mut b = f32_image().to_vec();
    b[5000] ^= 1;
    assert_eq!(Image::new_checked(&b[..], &scenario()), Err(ImageError::DigestMismatch));
}

#[test]
fn test_parse_bad_header() {
    let mut b = f32_image().to_vec();
    // compat_prior is a bool: 2 does not decode.
    b[PREFIX_LEN + 20] = 2;
    redigest(&mut b);
    assert_eq!(Image::new_checked(&b[..], &scenario()), Err(ImageError::BadHeader));
}

#[test]
fn test_parse_fingerprint_mismatch() {
    let mut other = scenario();
    other.control.compat_distance_m = 4.0;
    let err = Image::new_checked(f32_image(), &other).unwrap_err();
    assert_eq!(
        err,
        ImageError::FingerprintMismatch {
            image: scenario().fingerprint().0,
            scenario: other.fingerprint().0
        }
    );
    // A header whose T or δmax disagrees with a matching fingerprint names the setting and
    // both values (not two equal fingerprints).
    let img = Image::new_checked(f32_image(), &scenario()).unwrap();
    let t = scenario().control.allocation_period_ticks;
    let h = ImageHeader { allocation_period_ticks: t + 5, ..*img.header() };
    let err = Image::new_checked(&with_header(f32_image(), &h)[..], &scenario()).unwrap_err();
    let want = ImageError::ControlMismatch {
        setting: ControlSetting::AllocationPeriod,
        image: u32::from(t + 5),
        scenario: u32::from(t),
    };
    assert_eq!(err, want);
    let text = format!("{err}");
    assert!(text.contains(&format!("T (allocation period) {} ticks", t + 5)), "{text}");
    let h = ImageHeader { max_focal_step_m: 0.5, ..*img.header() };
    let err = Image::new_checked(&with_header(f32_image(), &h)[..], &scenario()).unwrap_err();
    let text = format!("{err}");
    assert!(text.contains("δmax (max focal step) 0.5 m") && text.contains("0.3 m"), "{text}");
}

#[test]
fn test_tracking_settings_must_match_the_scenario() {
    // An image trained to track fixes with σ = 0.5 m is refused on a σ = 0 scenario (its
    // device would run gain 1 instead of the gain it learned with), naming σ.
    let mut tracked = scenario();
    tracked.localization.sigma_m = 0.5;
    let w = NetworkWeights::random(4, 5);
    let img = write_image(&tracked, &w, &options(Quantization::Int8)).unwrap();
    assert_eq!(Image::new_checked(&img[..], &tracked).unwrap().header().loc_sigma_m, 0.5);
    let err = Image::new_checked(&img[..], &scenario()).unwrap_err();
    let want = ImageError::ControlMismatch {
        setting: ControlSetting::LocalizationSigma,
        image: 0.5f32.to_bits(),
        scenario: 0.0f32.to_bits(),
    };
    assert_eq!(err, want);
    let text = format!("{err}");
    assert!(text.contains("localization σ (localization.sigma_m) 0.5 m"), "{text}");
    // With σ > 0 the mobility enters the gain, so it must match too …
    let mut faster = tracked.clone();
    faster.mobility.every_ticks = 1;
    let err = Image::new_checked(&img[..], &faster).unwrap_err();
    assert!(
        matches!(err, ImageError::ControlMismatch { setting: ControlSetting::MobilityEvery, .. }),
        "{err}"
    );
    let mut farther = tracked.clone();
    farther.mobility.step_m = 0.6;
    let text = format!("{}", Image::new_checked(&img[..], &farther).unwrap_err());
    assert!(text.contains("mobility.step_m) 0.3 m, this scenario has 0.6 m"), "{text}");
    // … while a σ = 0 image (gain 1 whatever the mobility) runs under any mobility.
    let mut moving = scenario();
    moving.mobility.step_m = 0.6;
    assert!(Image::new_checked(f32_image(), &moving).is_ok());
}

#[test]
fn test_parse_shape_mismatch() {
    let img = Image::new_checked(f32_image(), &scenario()).unwrap();
    let h = ImageHeader { model_dim: 32, ..*img.header() };
    let b = with_header(f32_image(), &h);
    assert_eq!(
        Image::new_checked(&b[..], &scenario()),
        Err(ImageError::ShapeMismatch(Shape::NetworkWidth))
    );
    let h = ImageHeader { quantization: Quantization::Int8, ..*img.header() };
    let b = with_header(f32_image(), &h);
    assert_eq!(
        Image::new_checked(&b[..], &scenario()),
        Err(ImageError::ShapeMismatch(Shape::WeightsLength))
    );
}

#[test]
fn test_parse_non_finite_weight() {
    let mut b = f32_image().to_vec();
    let at = PREFIX_LEN + HEADER_LEN_2UE + 4 * 1000;
    b[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    redigest(&mut b);
    assert_eq!(
        Image::new_checked(&b[..], &scenario()),
        Err(ImageError::NonFiniteWeight { offset: at })
    );
}

#[test]
fn test_parse_int8_out_of_range() {
    let mut b = int8_image().to_vec();
    // embed: scales 64·4 bytes, then the int8 values.
    let at = PREFIX_LEN + HEADER_LEN_2UE + 64 * 4 + 3;
    b[at] = 0x80;
    redigest(&mut b);
    assert_eq!(
        Image::new_checked(&b[..], &scenario()),
        Err(ImageError::Int8OutOfRange { offset: at })
    );
}

#[test]
fn test_signature_required_and_checked() {
    let s = scenario();
    let key = SigningKey::from_bytes(&[42; 32]);
    let other = SigningKey::from_bytes(&[43; 32]);
    let w = NetworkWeights::random(4, 3);
    let opts = ImageOptions { signing_key: Some(&key), ..options(Quantization::Int8) };
    let signed = write_image(&s, &w, &opts).unwrap();
    let img = Image::new_checked(&signed[..], &s).unwrap();
    assert!(img.signature().is_some());
    assert_eq!(img.verify_signature(&key.verifying_key()), Ok(()));
    assert_eq!(img.verify_signature(&other.verifying_key()), Err(ImageError::BadSignature));
    let unsigned = Image::new_checked(int8_image(), &s).unwrap();
    assert_eq!(unsigned.verify_signature(&key.verifying_key()), Err(ImageError::Unsigned));
    let mut forged = signed.clone();
    let n = forged.len();
    forged[n - 1] ^= 0x01;
    let img = Image::new_checked(&forged[..], &s).unwrap();
    assert_eq!(img.verify_signature(&key.verifying_key()), Err(ImageError::BadSignature));
}

#[test]
fn test_slot_tail_is_ignored() {
    let mut slot = f32_image().to_vec();
    slot.extend_from_slice(&[0xff; 100]);
    let img = Image::new_checked(&slot[..], &scenario()).unwrap();
    assert_eq!(img.as_bytes(), f32_image());
}

#[test]
fn test_writer_refuses_bad_input() {
    let s = scenario();
    let mut w = NetworkWeights::random(4, 1);
    w.policies.pop();
    assert_eq!(
        write_image(&s, &w, &ImageOptions::default()),
        Err(WriteError::PolicyCount { expected: 4, found: 3 })
    );
    let mut w = NetworkWeights::random(4, 1);
    w.allocator.v0.weight.push(0.0);
    assert_eq!(
        write_image(&s, &w, &ImageOptions::default()),
        Err(WriteError::Shape { param: "v0", expected: 64, found: 65 })
    );
    let mut w = NetworkWeights::random(4, 1);
    w.policies[1].l3.bias[0] = f32::INFINITY;
    assert_eq!(
        write_image(&s, &w, &ImageOptions::default()),
        Err(WriteError::NonFinite { param: "l3" })
    );
    let w = NetworkWeights::random(4, 1);
    let opts = ImageOptions { compat_alpha: f32::NAN, ..ImageOptions::default() };
    assert_eq!(write_image(&s, &w, &opts), Err(WriteError::OutOfRange { param: "compat_alpha" }));
    let opts = ImageOptions { tracking_step_m: -0.5, ..ImageOptions::default() };
    assert_eq!(
        write_image(&s, &w, &opts),
        Err(WriteError::OutOfRange { param: "tracking_step_m" })
    );
}

#[test]
fn test_errors_display_their_cause() {
    let e = ImageError::UnsupportedVersion { found: 9 };
    assert_eq!(std::format!("{e}"), "image format version 9 is not supported (this build reads 4)");
    let e: &dyn core::error::Error = &ImageError::DigestMismatch;
    assert!(std::format!("{e}").contains("digest"));
}

#[derive(Clone, Debug)]
enum Edit {
    Flip { at: usize, mask: u8 },
    Truncate { len: usize },
    Extend { tail: Vec<u8> },
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), 1u8..=255).prop_map(|(at, mask)| Edit::Flip { at, mask }),
        // Bias flips towards the prefix and header, where parsing decisions are made.
        (0usize..64, 1u8..=255).prop_map(|(at, mask)| Edit::Flip { at, mask }),
        any::<usize>().prop_map(|len| Edit::Truncate { len }),
        proptest::collection::vec(any::<u8>(), 1..80).prop_map(|tail| Edit::Extend { tail }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Any edit of a valid image gives an error or exactly the original image; with a
    /// verifying key, edits of the signature are caught too.
    #[test]
    fn edited_images_are_refused_or_identical(
        edits in proptest::collection::vec(edit(), 1..4),
        int8 in any::<bool>(),
    ) {
        let s = scenario();
        let key = SigningKey::from_bytes(&[7; 32]);
        let original = if int8 { int8_image() } else { f32_image() };
        let signed = write_image(
            &s,
            &NetworkWeights::random(4, 7),
            &ImageOptions { signing_key: Some(&key), ..options(if int8 { Quantization::Int8 } else { Quantization::F32 }) },
        ).unwrap();
        for base in [original, &signed[..]] {
            let mut b = base.to_vec();
            for e in &edits {
                match e {
                    Edit::Flip { at, mask } => {
                        let n = b.len().max(1);
                        if let Some(x) = b.get_mut(at % n) { *x ^= mask; }
                    }
                    Edit::Truncate { len } => b.truncate(len % (b.len() + 1)),
                    Edit::Extend { tail } => b.extend_from_slice(tail),
                }
            }
            let verdict = Image::new_checked(&b[..], &s).and_then(|img| {
                if img.signature().is_some() {
                    img.verify_signature(&key.verifying_key())?;
                }
                Ok(img)
            });
            if let Ok(img) = verdict {
                prop_assert_eq!(img.as_bytes(), base);
            }
        }
    }
}

#[test]
fn test_checks_run_in_the_documented_order() {
    let mut other = scenario();
    other.users.height_m = 1.2;
    // Version before digest: a bumped version with corrupt weights reports the version.
    let mut b = f32_image().to_vec();
    b[field::VERSION].copy_from_slice(&5u16.to_le_bytes());
    b[9000] ^= 0xff;
    assert_eq!(
        Image::new_checked(&b[..], &other),
        Err(ImageError::UnsupportedVersion { found: 5 })
    );
    // Digest before fingerprint: corruption on the wrong scenario reports the digest.
    let mut b = f32_image().to_vec();
    b[9000] ^= 0xff;
    assert_eq!(Image::new_checked(&b[..], &other), Err(ImageError::DigestMismatch));
    // Fingerprint before weights: a NaN weight on the wrong scenario reports the scenario.
    let at = PREFIX_LEN + HEADER_LEN_2UE + 4 * 77;
    let mut b = f32_image().to_vec();
    b[at..at + 4].copy_from_slice(&f32::INFINITY.to_le_bytes());
    redigest(&mut b);
    assert!(matches!(
        Image::new_checked(&b[..], &other),
        Err(ImageError::FingerprintMismatch { .. })
    ));
    assert_eq!(
        Image::new_checked(&b[..], &scenario()),
        Err(ImageError::NonFiniteWeight { offset: at })
    );
}
