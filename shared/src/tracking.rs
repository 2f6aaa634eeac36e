//! Held user positions, tracked through noisy localization fixes.
//!
//! The device never sees a true position, only fixes: truth + N(0, σ²) per horizontal
//! axis, independent every tick (`localization.sigma_m`), of users that random-walk
//! `mobility.step_m` every `mobility.every_ticks` in a uniformly random direction. For
//! that model the best linear estimate of a user's position is a Kalman filter on a
//! random walk, whose gain settles within a few ticks at
//!
//! `P⁻ = (q + √(q² + 4qr)) / 2`, `k = P⁻ / (P⁻ + r)`,
//!
//! with `q = step² / (2 · every)` (per-axis variance the user moves per tick) and
//! `r = σ²`; [`UserTracks`] applies that steady-state gain, `p ← p + k (fix − p)` on x and
//! y. With σ = 0 the gain is exactly 1 and a held position is the last fix, as before
//! tracking existed. At the conference presets' mobility (0.3 m every 2 ticks) and
//! σ = 0.5 m, k ≈ 0.26 and the held position's error falls from 0.5 m to ≈ 0.25 m per axis.
//!
//! Fixes that are missing, not finite or outside the user region are ignored (the last
//! held position stays); a user's first valid fix is taken as it is.

use crate::geometry::Vec3;
use crate::limits::MAX_USERS;
use crate::scenario::Scenario;

/// The smallest gain: users that never move (q = 0) would otherwise freeze on their first
/// fix forever; this keeps a held position following a user who does move.
pub const MIN_GAIN: f32 = 1.0 / 32.0;

/// The steady-state Kalman gain of a random walk with per-tick process variance `q_m2`
/// observed with measurement variance `r_m2` (both per axis, m²), clamped to
/// `[MIN_GAIN, 1]`; 1 when `r_m2` is 0 (exact fixes). Non-finite or negative inputs read
/// as 0.
pub fn steady_state_gain(q_m2: f32, r_m2: f32) -> f32 {
    let clean = |v: f32| if v.is_finite() && v > 0.0 { v } else { 0.0 };
    let (q, r) = (clean(q_m2), clean(r_m2));
    if r == 0.0 {
        return 1.0;
    }
    let prior = 0.5 * (q + libm::sqrtf(q * q + 4.0 * q * r));
    (prior / (prior + r)).clamp(MIN_GAIN, 1.0)
}

/// The gain for `scenario`'s localization error and mobility.
pub fn gain_for(scenario: &Scenario) -> f32 {
    let m = &scenario.mobility;
    let q = m.step_m * m.step_m / (2.0 * f32::from(m.every_ticks.max(1)));
    let sigma = scenario.localization.sigma_m;
    steady_state_gain(q, sigma * sigma)
}

/// Every user's held position (metres, world frame) and whether a fix has been seen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UserTracks {
    positions: [Vec3; MAX_USERS],
    seen: [bool; MAX_USERS],
    gain: f32,
}

impl UserTracks {
    /// Every user at the origin, gain 1: the tracks of no scenario (before one is known).
    pub const EMPTY: Self = Self {
        positions: [Vec3::new(0.0, 0.0, 0.0); MAX_USERS],
        seen: [false; MAX_USERS],
        gain: 1.0,
    };

    /// Every user at the region centre, at user height, with `scenario`'s gain.
    pub fn new(scenario: &Scenario) -> Self {
        let r = &scenario.users.region;
        let centre =
            Vec3::new(0.5 * (r.x[0] + r.x[1]), 0.5 * (r.y[0] + r.y[1]), scenario.users.height_m);
        Self { positions: [centre; MAX_USERS], seen: [false; MAX_USERS], gain: gain_for(scenario) }
    }

    /// The gain applied to every fix after a user's first.
    pub fn gain(&self) -> f32 {
        self.gain
    }

    /// Folds one tick's fixes in (`fixes[k]` for user k; extra entries are ignored).
    pub fn hold(&mut self, scenario: &Scenario, fixes: &[Option<Vec3>]) {
        let region = &scenario.users.region;
        let tracks = self.positions.iter_mut().zip(self.seen.iter_mut());
        for ((held, seen), fix) in tracks.zip(fixes) {
            let Some(p) = fix.filter(|p| p.iter().all(|v| v.is_finite()) && region.contains_xy(p))
            else {
                continue;
            };
            if *seen {
                held.x += self.gain * (p.x - held.x);
                held.y += self.gain * (p.y - held.y);
                held.z = p.z;
            } else {
                *held = p;
                *seen = true;
            }
        }
    }

    /// The held positions of the first `users` users (at most [`MAX_USERS`]).
    pub fn positions(&self, users: usize) -> &[Vec3] {
        &self.positions[..users.min(MAX_USERS)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Preset;

    #[test]
    fn exact_fixes_are_held_as_they_are() {
        assert_eq!(steady_state_gain(0.0225, 0.0), 1.0);
        let s = Scenario::preset(Preset::Conference2Ue);
        assert_eq!(gain_for(&s), 1.0, "the presets declare σ = 0");
        let mut t = UserTracks::new(&s);
        let a = Vec3::new(1.0, 2.0, s.users.height_m);
        let b = Vec3::new(-1.5, 0.5, s.users.height_m);
        t.hold(&s, &[Some(a), None]);
        t.hold(&s, &[Some(b), Some(a)]);
        assert_eq!(t.positions(2), &[b, a]);
    }

    #[test]
    fn the_gain_is_the_kalman_steady_state() {
        // Fixed point of the Riccati recursion: P⁻ = (1 − k) P⁻ + q with k = P⁻ / (P⁻ + r).
        for (q, r) in [(0.0225f32, 0.25f32), (0.01, 1.0), (0.5, 0.09)] {
            let k = steady_state_gain(q, r);
            let prior = k * r / (1.0 - k);
            assert!(((1.0 - k) * prior + q - prior).abs() < 1e-6, "q {q} r {r} k {k}");
        }
        let mut s = Scenario::preset(Preset::Conference2Ue);
        s.localization.sigma_m = 0.5;
        assert!((gain_for(&s) - 0.258).abs() < 0.002, "{}", gain_for(&s));
        assert_eq!(steady_state_gain(0.0, 0.25), MIN_GAIN, "static users");
        assert_eq!(steady_state_gain(f32::NAN, 0.25), MIN_GAIN);
    }

    /// A random walk observed with σ = 0.5 m: the tracked error is about half the fixes'.
    #[test]
    fn tracking_halves_the_error_of_noisy_fixes_on_a_random_walk() {
        let mut s = Scenario::preset(Preset::Conference2Ue);
        s.localization.sigma_m = 0.5;
        s.users.region.x = [-100.0, 100.0];
        s.users.region.y = [-100.0, 100.0];
        // Uniform in (0, 1] from the shared seeded generator, normal by Box–Muller.
        let mut rng = crate::rng::SplitMix64::new(0x2545_f491_4f6c_dd1d);
        let mut uniform = move || 1.0 - rng.next_unit_f32();
        let normal = |u: &mut dyn FnMut() -> f32| {
            let (a, b) = (u(), u());
            libm::sqrtf(-2.0 * libm::logf(a)) * libm::cosf(core::f32::consts::TAU * b)
        };
        let mut truth = Vec3::new(0.0, 0.0, s.users.height_m);
        let mut t = UserTracks::new(&s);
        let (mut raw, mut tracked, mut n) = (0.0f64, 0.0f64, 0u32);
        for tick in 0..20_000u32 {
            if tick > 0 && tick % 2 == 0 {
                let phi = core::f32::consts::TAU * uniform();
                truth.x += 0.3 * libm::cosf(phi);
                truth.y += 0.3 * libm::sinf(phi);
            }
            let fix = Vec3::new(
                truth.x + 0.5 * normal(&mut uniform),
                truth.y + 0.5 * normal(&mut uniform),
                truth.z,
            );
            t.hold(&s, &[Some(fix)]);
            if tick >= 100 {
                raw += f64::from((fix.x - truth.x).powi(2));
                tracked += f64::from((t.positions(1)[0].x - truth.x).powi(2));
                n += 1;
            }
        }
        let (raw, tracked) = (libm::sqrt(raw / f64::from(n)), libm::sqrt(tracked / f64::from(n)));
        assert!((raw - 0.5).abs() < 0.02, "fix error {raw}");
        assert!((0.22..0.30).contains(&tracked), "tracked error {tracked} m per axis");
    }

    #[test]
    fn invalid_fixes_keep_the_held_position() {
        let mut s = Scenario::preset(Preset::Conference2Ue);
        s.localization.sigma_m = 0.3;
        let mut t = UserTracks::new(&s);
        let start = t.positions(1)[0];
        let outside = Vec3::new(s.users.region.x[1] + 5.0, 0.0, s.users.height_m);
        t.hold(&s, &[Some(Vec3::new(f32::NAN, 0.0, 1.0))]);
        t.hold(&s, &[Some(outside)]);
        t.hold(&s, &[None]);
        assert_eq!(t.positions(1)[0], start);
    }
}
