//! What the agents see: the 9-value low-level observation and the high-level global
//! state as a set of entities. Positions are normalized by the scenario's
//! [`Normalization`]; every value is finite and bounded for any input.

use crate::geometry::Vec3;
use crate::limits::MAX_ENTITIES;
use crate::scenario::Normalization;

/// Length of one low-level observation: the assigned user relative to the focal point
/// (3), segment centroid (3), focal point (3).
pub const LOW_LEVEL_OBS_LEN: usize = 9;

/// Bound of the relative user offset `(û − f)/δmax` in the low-level observation, in
/// units of δmax (larger offsets read as this bound; at δmax = 0.3 m, 6 m).
pub const OFFSET_BOUND: f32 = 20.0;

/// Features per entity of the global state: `[is_user, is_segment, x, y, z, fx, fy,
/// fz]`, positions normalized; a user's focal slots are 0, a segment's position is its
/// centroid and `f` its focal point.
pub const ENTITY_FEATURES: usize = 8;

/// The low-level agent's observation: the paper's nine values `[u_π(l), r_l, f_l]` in
/// the frame the policy acts in — the user relative to the focal point in units of the
/// action bound, `clip((û − f)/δmax, ±OFFSET_BOUND)` (so a 0.1 m miss at δmax = 0.3 m
/// reads 0.33), then the segment centroid and the focal point normalized by the scenario.
/// Non-finite input reads as 0; every value is finite and bounded.
pub fn low_level_observation(
    norm: &Normalization,
    user: &Vec3,
    centroid: &Vec3,
    focal_point: &Vec3,
    max_focal_step_m: f32,
) -> [f32; LOW_LEVEL_OBS_LEN] {
    let mut out = [0.0; LOW_LEVEL_OBS_LEN];
    out[0..3].copy_from_slice(&offset_in_steps(user, focal_point, max_focal_step_m));
    out[3..6].copy_from_slice(&norm.apply(centroid));
    out[6..9].copy_from_slice(&norm.apply(focal_point));
    out
}

/// `clip((user − focal_point)/step, ±OFFSET_BOUND)` per axis: how far the user is from
/// the focal point in units of a move bound `step` (metres). NaN reads as 0; every value
/// is finite and bounded.
pub fn offset_in_steps(user: &Vec3, focal_point: &Vec3, step: f32) -> [f32; 3] {
    core::array::from_fn(|a| {
        let v = (user[a] - focal_point[a]) / step;
        if v.is_nan() { 0.0 } else { v.clamp(-OFFSET_BOUND, OFFSET_BOUND) }
    })
}

/// The high-level global state: users first, then segments, one row of
/// [`ENTITY_FEATURES`] each.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GlobalState {
    /// Entity rows; only the first `users + segments` are meaningful, the rest are 0.
    pub entities: [[f32; ENTITY_FEATURES]; MAX_ENTITIES],
    /// Number of user rows (K).
    pub users: usize,
    /// Number of segment rows (L).
    pub segments: usize,
}

impl GlobalState {
    /// Encodes users, segment centroids and focal points. Lists longer than the
    /// capacity are cut (users keep up to [`MAX_ENTITIES`] rows, segments the rest);
    /// `focal_points` pairs with `centroids` by index, a missing one reads as 0.
    pub fn encode(
        norm: &Normalization,
        users: &[Vec3],
        centroids: &[Vec3],
        focal_points: &[Vec3],
    ) -> Self {
        let mut entities = [[0.0; ENTITY_FEATURES]; MAX_ENTITIES];
        let users_n = users.len().min(MAX_ENTITIES);
        let segments_n = centroids.len().min(MAX_ENTITIES - users_n);
        for (row, u) in entities.iter_mut().zip(users.iter().take(users_n)) {
            row[0] = 1.0;
            row[2..5].copy_from_slice(&norm.apply(u));
        }
        for (l, row) in entities[users_n..users_n + segments_n].iter_mut().enumerate() {
            row[1] = 1.0;
            row[2..5].copy_from_slice(&norm.apply(&centroids[l]));
            if let Some(f) = focal_points.get(l) {
                row[5..8].copy_from_slice(&norm.apply(f));
            }
        }
        GlobalState { entities, users: users_n, segments: segments_n }
    }

    /// The meaningful rows.
    pub fn rows(&self) -> &[[f32; ENTITY_FEATURES]] {
        &self.entities[..self.users + self.segments]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{Preset, Scenario};

    #[test]
    fn low_level_observation_is_the_user_offset_in_steps_then_normalized_positions() {
        let n = Scenario::preset(Preset::Conference2Ue).normalization;
        let o = low_level_observation(
            &n,
            &Vec3::new(0.6, -7.0, 1.5),
            &Vec3::new(0.0, 10.5, 4.0),
            &Vec3::new(0.0, -8.0, 0.0),
            0.5,
        );
        // (û − f)/δmax = (1.2, 2, 3): x and y as is, z from 1.5 m.
        let expected = [1.2, 2.0, 3.0, 0.0, 1.0, 1.0, 0.0, -1.0, -1.0];
        for (a, b) in o.iter().zip(expected) {
            assert!((a - b).abs() < 1e-6, "{o:?}");
        }
        // Far offsets saturate, NaN reads 0: always finite.
        let o = low_level_observation(
            &n,
            &Vec3::new(f32::NAN, 1e9, -1e9),
            &Vec3::zeros(),
            &Vec3::zeros(),
            0.3,
        );
        assert_eq!(&o[0..3], &[0.0, OFFSET_BOUND, -OFFSET_BOUND]);
        assert!(o.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn global_state_lays_out_users_then_segments() {
        let n = Scenario::preset(Preset::Conference2Ue).normalization;
        let users = [Vec3::new(0.0, 1.25, 2.0), Vec3::new(8.2, 1.25, 2.0)];
        let centroids = [Vec3::new(0.0, 10.5, 2.0)];
        let focals = [Vec3::new(-8.2, 1.25, 0.0)];
        let g = GlobalState::encode(&n, &users, &centroids, &focals);
        assert_eq!((g.users, g.segments), (2, 1));
        assert_eq!(g.rows()[1], [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(g.rows()[2], [0.0, 1.0, 0.0, 1.0, 0.0, -1.0, 0.0, -1.0]);
        assert!(g.entities[3..].iter().all(|r| r.iter().all(|&v| v == 0.0)));
        // Over-long input is cut, never out of bounds.
        let many = [Vec3::zeros(); 40];
        let g = GlobalState::encode(&n, &many, &many, &[]);
        assert_eq!(g.users + g.segments, MAX_ENTITIES);
    }
}
