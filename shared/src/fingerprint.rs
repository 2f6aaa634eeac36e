//! The scenario fingerprint: a stable 64-bit hash of everything the device and the
//! trainer must agree on, so a policy image trained for one layout is refused on
//! another.
//!
//! Hashed, in this order, as little-endian IEEE-754 `f32` bit patterns and
//! little-endian `u32` counts behind the tag `tessera-fingerprint-v1`: access-point
//! position; per array its centre, φ0, rows, columns, segments and focal box; tile
//! circumradius and pitches; the servo range; K, the user height and region; L, T,
//! δmax, d0 and the normalization. Walls, materials, powers and mobility are physics
//! the device never sees and are left out, by decision: an image trained in one room
//! deploys into the same room with moved walls (the crate README, "Scenario files:
//! ranges and checks", gives the reasons). The hash is the first 8 bytes of the
//! SHA-256 digest read little-endian, identical on every platform.

use core::fmt;

use sha2::{Digest, Sha256};

use crate::scenario::Scenario;

/// The first 8 bytes of the SHA-256 of a scenario's agreed fields (see module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Fingerprint(pub u64);

impl fmt::Display for Fingerprint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:016x}", self.0)
    }
}

struct Feed(Sha256);

impl Feed {
    fn floats(&mut self, values: &[f32]) {
        for v in values {
            self.0.update(v.to_bits().to_le_bytes());
        }
    }

    fn count(&mut self, v: usize) {
        self.0.update((v as u32).to_le_bytes());
    }
}

impl Scenario {
    /// The fingerprint of this scenario's device-relevant fields.
    pub fn fingerprint(&self) -> Fingerprint {
        let mut h = Feed(Sha256::new());
        h.0.update(b"tessera-fingerprint-v1");
        h.floats(&self.access_point.position);
        h.count(self.arrays.len());
        for a in &self.arrays {
            h.floats(&a.centre);
            h.floats(&[a.rest_phi_deg]);
            h.count(a.rows.into());
            h.count(a.columns.into());
            h.count(a.segments.into());
            h.floats(&a.focal_box.min);
            h.floats(&a.focal_box.max);
        }
        let t = &self.tiles;
        h.floats(&[t.circumradius_m, t.pitch_horizontal_m, t.pitch_vertical_m]);
        let s = &self.servo;
        h.floats(&[s.theta_min_deg, s.theta_max_deg, s.phi_offset_min_deg, s.phi_offset_max_deg]);
        let u = &self.users;
        h.count(u.count.into());
        h.floats(&[u.height_m, u.region.x[0], u.region.x[1], u.region.y[0], u.region.y[1]]);
        h.count(self.segment_count());
        h.count(self.control.allocation_period_ticks.into());
        h.floats(&[self.control.max_focal_step_m, self.control.compat_distance_m]);
        h.floats(&self.normalization.centre);
        h.floats(&self.normalization.scale);
        let digest = h.0.finalize();
        let mut first = [0u8; 8];
        first.copy_from_slice(&digest[..8]);
        Fingerprint(u64::from_le_bytes(first))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Material;
    use crate::scenario::Preset;

    /// Golden values: a change here is a change of the device contract (bump the tag).
    #[test]
    fn golden_fingerprints() {
        let got: [(Preset, u64); 2] = [
            (Preset::Conference2Ue, Scenario::preset(Preset::Conference2Ue).fingerprint().0),
            (Preset::Conference4Ue, Scenario::preset(Preset::Conference4Ue).fingerprint().0),
        ];
        assert_eq!(got, [(Preset::Conference2Ue, GOLDEN_2UE), (Preset::Conference4Ue, GOLDEN_4UE)]);
    }

    // Regression pins copied from the output of `fingerprint()` (nothing computes them
    // independently): they catch an unintended change of the hashed fields or their
    // encoding. After a deliberate change, copy the new values (`tessera-sim summary
    // --scenario conference-2ue` / `conference-4ue` prints them in hex; the failing assert
    // prints them in decimal) into these two constants and into the no_std proof's copy
    // of GOLDEN_2UE (tests/nostd-proof/src/main.rs).
    const GOLDEN_2UE: u64 = 0x7485_f1c5_5388_fdaf;
    const GOLDEN_4UE: u64 = 0xb3e9_1b40_5a59_3d92;

    #[test]
    fn every_agreed_field_changes_the_fingerprint() {
        let base = Scenario::preset(Preset::Conference2Ue);
        let f0 = base.fingerprint();
        type Edit = (&'static str, fn(&mut Scenario));
        let edits: [Edit; 19] = [
            ("ap position", |s| s.access_point.position[2] += 0.01),
            ("array centre", |s| s.arrays[1].centre[0] += 0.01),
            ("rest phi", |s| s.arrays[0].rest_phi_deg += 0.1),
            ("rows", |s| s.arrays[0].rows += 1),
            ("columns", |s| s.arrays[0].columns -= 1),
            ("segments", |s| s.arrays[0].segments = 3),
            ("focal box", |s| s.arrays[1].focal_box.max[2] = 4.0),
            ("circumradius", |s| s.tiles.circumradius_m = 0.117),
            ("pitch", |s| s.tiles.pitch_vertical_m = 0.23),
            ("theta limit", |s| s.servo.theta_max_deg = 119.0),
            ("phi limit", |s| s.servo.phi_offset_min_deg = -29.0),
            ("K", |s| s.users.count = 3),
            ("user height", |s| s.users.height_m = 1.4),
            ("user region", |s| s.users.region.y[1] = 4.0),
            ("T", |s| s.control.allocation_period_ticks = 5),
            ("delta max", |s| s.control.max_focal_step_m = 0.2),
            ("d0", |s| s.control.compat_distance_m = 4.0),
            ("norm centre", |s| s.normalization.centre[1] = 1.0),
            ("norm scale", |s| s.normalization.scale[0] = 8.0),
        ];
        for (name, edit) in edits {
            let mut s = base.clone();
            edit(&mut s);
            assert_ne!(s.fingerprint(), f0, "{name} did not change the fingerprint");
        }
        // Physics the device never sees leaves it alone: walls included, so an image
        // trained in one room deploys where a wall moved.
        let mut s = base.clone();
        s.walls[4].material = Material::Glass;
        s.walls[6].min[1] -= 1.0;
        s.walls[6].max[1] -= 1.0;
        s.access_point.sectors[0].power_dbm = 10.0;
        s.localization.sigma_m = 1.0;
        assert_eq!(s.fingerprint(), f0);
    }
}
