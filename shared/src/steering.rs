//! The focal-point move of one device tick — the one rule the controller, the trainer's
//! environment and its evaluation all apply (`docs/NETWORKS.md`, "Device step").
//!
//! Two stages, per axis, metres (world frame):
//!
//! 1. the geometric move toward the user, [`aim_point`]: `f̃ = clip_box(f + clip(û − f, ±g))`;
//! 2. the policy's correction, [`next_focal_point`]: `f' = clip_box(f̃ + Δ)`.
//!
//! `û` is the held position of the segment's user, `f` its current focal point, `g` the
//! image's *tracking step* ([`crate::image::ImageHeader::tracking_step_m`]) and
//! `Δ = tanh(μ)·δmax` the policy's action (δmax the scenario's `control.max_focal_step_m`).
//! The policy observes `f̃` (`tessera_shared::obs::low_level_observation`), so it corrects
//! what the geometric move leaves. `g = 0` is the paper's action (`f̃ = f`); with `g > 0`
//! the policy learns a bounded correction around the geometric move (a residual action,
//! an extension beyond the paper).

use crate::geometry::{Aabb, Vec3};

/// The geometric move: `clip_box(f + clip(û − f, ±g))`. A non-finite `user` coordinate
/// gives no move on that axis, a non-finite or negative `g` is 0; the result is always
/// inside `focal_box` (see [`Aabb::clamp_point`]).
pub fn aim_point(focal_point: &Vec3, user: &Vec3, tracking_step_m: f32, focal_box: &Aabb) -> Vec3 {
    let g = if tracking_step_m.is_finite() { tracking_step_m.max(0.0) } else { 0.0 };
    let mut aim = *focal_point;
    for a in 0..3 {
        let toward = user[a] - focal_point[a];
        aim[a] += if toward.is_finite() { toward.clamp(-g, g) } else { 0.0 };
    }
    focal_box.clamp_point(&aim)
}

/// The next focal point: `clip_box(aim + Δ)` with `aim` from [`aim_point`]; a non-finite
/// `delta` coordinate is 0. Always inside `focal_box`.
pub fn next_focal_point(aim: &Vec3, delta: [f32; 3], focal_box: &Aabb) -> Vec3 {
    let mut next = *aim;
    for (a, d) in delta.iter().enumerate() {
        next[a] += if d.is_finite() { *d } else { 0.0 };
    }
    focal_box.clamp_point(&next)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn room() -> Aabb {
        Aabb::new([-10.0, -10.0, -4.0], [10.0, 10.0, 5.0])
    }

    fn step(f: &Vec3, u: &Vec3, delta: [f32; 3], g: f32, b: &Aabb) -> Vec3 {
        next_focal_point(&aim_point(f, u, g, b), delta, b)
    }

    #[test]
    fn paper_action_moves_by_delta_only() {
        let f = Vec3::new(0.0, 0.0, 1.5);
        let u = Vec3::new(3.0, -2.0, 1.5);
        assert_eq!(aim_point(&f, &u, 0.0, &room()), f);
        assert_eq!(step(&f, &u, [0.3, -0.1, 0.0], 0.0, &room()), Vec3::new(0.3, -0.1, 1.5));
    }

    #[test]
    fn tracking_step_moves_toward_the_user_bounded_per_axis() {
        let f = Vec3::new(0.0, 0.0, 1.5);
        let u = Vec3::new(3.0, -0.5, 1.5);
        // x is bounded by g = 1, y reaches the user, the learned Δ adds on top.
        assert_eq!(aim_point(&f, &u, 1.0, &room()), Vec3::new(1.0, -0.5, 1.5));
        assert_eq!(step(&f, &u, [0.0, 0.25, 0.0], 1.0, &room()), Vec3::new(1.0, -0.25, 1.5));
        // A large step lands on the user exactly when Δ = 0.
        assert_eq!(step(&f, &u, [0.0; 3], 50.0, &room()), u);
    }

    #[test]
    fn the_result_stays_in_the_box_for_any_input() {
        let b = room();
        let f = Vec3::new(9.9, 0.0, 0.0);
        for (u, d, g) in [
            (Vec3::new(f32::NAN, 1.0, 0.0), [f32::INFINITY, 0.0, f32::NAN], 1.0),
            (Vec3::new(100.0, -100.0, 0.0), [5.0, -5.0, 0.0], f32::INFINITY),
            (Vec3::new(0.0, 0.0, 0.0), [0.0; 3], f32::NAN),
            (Vec3::new(0.0, 0.0, 0.0), [0.0; 3], -3.0),
        ] {
            assert!(b.contains(&aim_point(&f, &u, g, &b)));
            assert!(b.contains(&step(&f, &u, d, g, &b)));
        }
        // A NaN user gives no geometric move; a negative or NaN step is no step.
        assert_eq!(
            aim_point(&f, &Vec3::new(f32::NAN, 0.0, 0.0), 1.0, &b),
            Vec3::new(9.9, 0.0, 0.0)
        );
        assert_eq!(aim_point(&f, &Vec3::zeros(), -3.0, &b), f);
        assert_eq!(aim_point(&f, &Vec3::zeros(), f32::NAN, &b), f);
    }
}
