//! Focal point → tile normal → servo angles (paper §III-A, DESIGN.md §3).
//!
//! A tile at r reflects the access point at s towards the focal point f when its
//! normal bisects the two directions: n = normalize((f − r)/|f − r| + (s − r)/|s − r|).

use crate::angles::{ServoLimits, TileAngles, wrap_around};
use crate::geometry::Vec3;

/// Below this length (metres, or for the unit-vector sum) a direction is degenerate.
const DEGENERATE_LENGTH: f32 = 1e-6;

/// The unit normal that reflects the ray from `access_point` at `tile_centre` towards
/// `focal_point`, or `None` when any input is non-finite, the focal point or the access
/// point coincides with the tile, or the two directions are opposite.
pub fn ideal_normal(tile_centre: &Vec3, access_point: &Vec3, focal_point: &Vec3) -> Option<Vec3> {
    let to_focus = focal_point - tile_centre;
    let to_ap = access_point - tile_centre;
    let (df, ds) = (to_focus.norm(), to_ap.norm());
    if !(df.is_finite() && ds.is_finite()) || df < DEGENERATE_LENGTH || ds < DEGENERATE_LENGTH {
        return None;
    }
    let sum = to_focus / df + to_ap / ds;
    let len = sum.norm();
    (len.is_finite() && len > DEGENERATE_LENGTH).then(|| sum / len)
}

/// (θ, φ) of a unit normal, with φ wrapped into (φ0 − π, φ0 + π]. Not clamped.
pub fn normal_to_angles(normal: &Vec3, rest_phi: f32) -> TileAngles {
    let theta = libm::acosf(normal.z.clamp(-1.0, 1.0));
    let phi = wrap_around(libm::atan2f(normal.y, normal.x), rest_phi);
    TileAngles::new(theta, phi)
}

/// The angles that focus the tile on `focal_point`, before clamping, or `None` when
/// the geometry is degenerate (see [`ideal_normal`]).
pub fn unclamped_tile_angles(
    tile_centre: &Vec3,
    access_point: &Vec3,
    focal_point: &Vec3,
    rest_phi: f32,
) -> Option<TileAngles> {
    ideal_normal(tile_centre, access_point, focal_point).map(|n| normal_to_angles(&n, rest_phi))
}

/// The servo angles for a tile focusing on `focal_point`: the ideal angles clamped to
/// `limits`. Degenerate or non-finite input gives the rest angles. The result is always
/// finite and inside `limits`.
pub fn tile_angles(
    tile_centre: &Vec3,
    access_point: &Vec3,
    focal_point: &Vec3,
    limits: &ServoLimits,
) -> TileAngles {
    match unclamped_tile_angles(tile_centre, access_point, focal_point, limits.rest_phi) {
        Some(a) => limits.clamp(a),
        None => limits.rest(),
    }
}

/// Mirror-reflects direction `d` about the plane with unit normal `n`.
pub fn reflect(d: &Vec3, n: &Vec3) -> Vec3 {
    d - n * (2.0 * d.dot(n))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::vec3;

    fn limits(phi0_deg: f32) -> ServoLimits {
        ServoLimits::symmetric(phi0_deg.to_radians(), 29.9f32.to_radians())
    }

    #[test]
    fn hand_computed_normal_incidence() {
        // AP and focal point both straight out along -x from a tile at the origin.
        let a = unclamped_tile_angles(
            &Vec3::zeros(),
            &Vec3::new(-5.0, 0.0, 0.0),
            &Vec3::new(-3.0, 0.0, 0.0),
            core::f32::consts::PI,
        )
        .unwrap();
        assert!((a.theta.to_degrees() - 90.0).abs() < 1e-4);
        assert!((a.phi.to_degrees() - 180.0).abs() < 1e-4);
    }

    #[test]
    fn hand_computed_oblique_case() {
        // AP along -x, focus along -y, both 1 m away: the normal bisects them at
        // azimuth -135°, horizontal.
        let a = unclamped_tile_angles(
            &Vec3::zeros(),
            &Vec3::new(-1.0, 0.0, 0.0),
            &Vec3::new(0.0, -1.0, 0.0),
            (-150f32).to_radians(),
        )
        .unwrap();
        assert!((a.theta.to_degrees() - 90.0).abs() < 1e-4);
        assert!((a.phi.to_degrees() + 135.0).abs() < 1e-4);
        // Focus straight below the AP direction: normal tilts down by half the angle.
        let a = unclamped_tile_angles(
            &Vec3::zeros(),
            &Vec3::new(-1.0, 0.0, 0.0),
            &Vec3::new(0.0, 0.0, -1.0),
            core::f32::consts::PI,
        )
        .unwrap();
        assert!((a.theta.to_degrees() - 135.0).abs() < 1e-4);
        assert!((a.phi.to_degrees() - 180.0).abs() < 1e-4);
    }

    #[test]
    fn reflected_ap_direction_points_at_the_focal_point() {
        let tile = vec3([7.3, 9.4, 2.9]);
        let ap = vec3([0.0, 8.0, 3.8]);
        for f in [[1.0, 0.0, 1.5], [3.0, -4.0, 1.5], [-2.0, 2.0, 0.5], [6.0, 3.0, 3.0]] {
            let focal = vec3(f);
            let a = unclamped_tile_angles(&tile, &ap, &focal, (-150f32).to_radians()).unwrap();
            let n = a.normal();
            let incoming = (tile - ap).normalize();
            let out = reflect(&incoming, &n);
            let want = (focal - tile).normalize();
            assert!((out - want).norm() < 1e-5, "{out:?} vs {want:?}");
        }
    }

    #[test]
    fn degenerate_focus_gives_rest_angles() {
        let l = limits(-150.0);
        let tile = vec3([7.4, 9.5, 2.86]);
        let ap = vec3([0.0, 8.0, 3.8]);
        assert_eq!(tile_angles(&tile, &ap, &tile, &l), l.rest());
        let nan = Vec3::new(f32::NAN, 0.0, 0.0);
        assert_eq!(tile_angles(&tile, &ap, &nan, &l), l.rest());
    }

    fn any_coordinate() -> impl proptest::strategy::Strategy<Value = f32> {
        use proptest::prelude::*;
        prop_oneof![
            -20.0f32..20.0,
            proptest::num::f32::ANY,
            Just(f32::NAN),
            Just(f32::INFINITY),
            Just(f32::NEG_INFINITY),
            Just(f32::MAX),
            Just(-f32::MAX),
            Just(f32::MIN_POSITIVE),
        ]
    }

    proptest::proptest! {
        #[test]
        fn any_focal_point_gives_finite_angles_inside_the_limits(
            x in any_coordinate(), y in any_coordinate(), z in any_coordinate(),
            tile in 0usize..126,
        ) {
            let s = crate::scenario::Scenario::preset(crate::scenario::Preset::Conference2Ue);
            let t = s.tile(tile).unwrap();
            let a = tile_angles(&t.centre, &s.access_point(), &Vec3::new(x, y, z), &t.limits);
            proptest::prop_assert!(a.theta.is_finite() && a.phi.is_finite());
            proptest::prop_assert!(t.limits.contains(a), "{:?} outside {:?}", a, t.limits);
        }
    }

    #[test]
    fn out_of_range_focus_is_clamped() {
        let l = limits(-150.0);
        let tile = vec3([7.4, 9.5, 2.86]);
        let ap = vec3([0.0, 8.0, 3.8]);
        // A focal point straight behind the array needs a normal far outside the range.
        let a = tile_angles(&tile, &ap, &vec3([20.0, 20.0, 2.86]), &l);
        assert!(l.contains(a));
    }
}
