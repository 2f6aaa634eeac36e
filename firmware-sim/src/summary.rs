//! A plain-text summary of a scenario: arrays, tiles, segments, servo limits and the
//! fingerprint the device and the trainer agree on.

use core::fmt::Write;

use tessera_shared::Scenario;

/// What the fingerprint line says the hash leaves out, and why (see
/// `tessera_shared::fingerprint`): an image trained in one room deploys into a room with
/// other walls.
pub const FINGERPRINT_SCOPE: &str =
    "walls, materials, powers and mobility are not in it: physics the device never sees";

/// The summary as lines of text.
pub fn scenario_summary(s: &Scenario) -> String {
    let mut out = String::new();
    let ap = s.access_point.position;
    let _ = writeln!(out, "scenario      {}", s.name);
    let _ = writeln!(out, "frequency     {} GHz", s.frequency_ghz);
    let _ = writeln!(
        out,
        "access point  ({:.2}, {:.2}, {:.2}) m, {} sector(s)",
        ap[0],
        ap[1],
        ap[2],
        s.access_point.sectors.len()
    );
    let _ = writeln!(out, "walls         {} boxes", s.walls.len());
    let _ = writeln!(out, "users         K = {} at {} m", s.users.count, s.users.height_m);
    for (a, c) in s.arrays.iter().enumerate() {
        let _ = writeln!(
            out,
            "array {a}       centre ({:.2}, {:.2}, {:.2}) m, φ0 = {}°, {} × {} = {} tiles, {} segments",
            c.centre[0],
            c.centre[1],
            c.centre[2],
            c.rest_phi_deg,
            c.rows,
            c.columns,
            c.rows as usize * c.columns as usize,
            c.segments
        );
    }
    let _ = writeln!(
        out,
        "tiles         {} in all, L = {} segments",
        s.tile_count(),
        s.segment_count()
    );
    for l in 0..s.segment_count() {
        if let Some(seg) = s.segment(l) {
            let c = seg.centroid;
            let _ = writeln!(
                out,
                "segment {l}     array {}, tiles {}..{}, centroid ({:.3}, {:.3}, {:.3}) m",
                seg.array, seg.tiles.start, seg.tiles.end, c.x, c.y, c.z
            );
        }
    }
    let v = &s.servo;
    let _ = writeln!(
        out,
        "servo limits  θ ∈ [{}°, {}°], φ ∈ φ0 + [{}°, {}°]",
        v.theta_min_deg, v.theta_max_deg, v.phi_offset_min_deg, v.phi_offset_max_deg
    );
    let _ = writeln!(
        out,
        "control       T = {} ticks, δmax = {} m",
        s.control.allocation_period_ticks, s.control.max_focal_step_m
    );
    let _ = writeln!(out, "fingerprint   {} ({FINGERPRINT_SCOPE})", s.fingerprint());
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use tessera_shared::Preset;

    #[test]
    fn summary_lists_counts_and_fingerprint() {
        let s = Scenario::preset(Preset::Conference2Ue);
        let text = scenario_summary(&s);
        assert!(text.contains("126 in all, L = 4 segments"), "{text}");
        let line = format!("fingerprint   {} ({FINGERPRINT_SCOPE})", s.fingerprint());
        assert!(text.contains(&line), "{text}");
        assert!(text.contains("7 × 9 = 63 tiles"));
    }
}
