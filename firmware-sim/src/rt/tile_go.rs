//! Tile paths by geometric optics, in the tile's own frame (plate in the local z = 0
//! plane, normal +z): the mirror image of the transmitter in the tile plane gives the
//! specular point; the power gain is the image-source Friis gain (λ/(4π(d1+d2)))² when
//! that point falls inside the hexagon, else 0. This is what an exact image-method
//! solver such as Sionna RT's `PathSolver` computes for a flat metal tile, and is the
//! cross-check mode of the tracer.

use glam::{DVec2, DVec3};

use crate::rt::path::friis_gain;

/// True when `p` (local x-y, metres) lies inside or on the regular hexagon of
/// circumradius `circumradius_m` with vertices at 90° + 60°·m (vertices on ±y, flat
/// edges at x = ±(√3/2)·R).
pub fn hexagon_contains(circumradius_m: f64, p: DVec2) -> bool {
    let (x, y) = (p.x.abs(), p.y.abs());
    let half_sqrt3 = 0.5 * 3f64.sqrt();
    x <= half_sqrt3 * circumradius_m && y + x / 3f64.sqrt() <= circumradius_m
}

/// The specular point of `source` → plate → `receiver` (both local, in front: z > 0)
/// in the plate plane, and the unfolded length |image − receiver| in metres; `None`
/// when either is behind the plate.
pub fn specular_point(source: DVec3, receiver: DVec3) -> Option<(DVec2, f64)> {
    if source.z <= 0.0 || receiver.z <= 0.0 {
        return None;
    }
    let t = source.z / (source.z + receiver.z);
    let p = source.truncate() + (receiver.truncate() - source.truncate()) * t;
    let image = DVec3::new(source.x, source.y, -source.z);
    Some((p, (receiver - image).length()))
}

/// GO power gain of a hexagonal tile of circumradius `circumradius_m` (local frame,
/// isotropic antennas, perfect reflector): (λ/(4π(d1+d2)))² with the specular point
/// inside the hexagon, else 0.
pub fn go_tile_gain(circumradius_m: f64, source: DVec3, receiver: DVec3, wavelength_m: f64) -> f64 {
    match specular_point(source, receiver) {
        Some((p, length)) if hexagon_contains(circumradius_m, p) => {
            friis_gain(wavelength_m, length)
        }
        _ => 0.0,
    }
}

/// A cheap necessary condition for a GO tile path, fixed per tile position and pair of
/// ends: the specular point can lie on the hexagon only when the tile normal is within
/// a cone around the bisector of the directions from the tile centre to the source and
/// to the receiver.
///
/// Moving the reflection point from the centre to anywhere on the tile turns the two
/// directions by at most α = asin(R/d1) and β = asin(R/d2), and so their bisector by at
/// most (α + β)/(2 cos φ) to first order, φ the angle of incidence; the cone's half
/// angle is twice that (the whole sphere when it exceeds π).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpecularCone {
    /// Unit bisector of the directions to the source and the receiver, world frame.
    pub bisector: DVec3,
    /// The cosine of the cone's half angle.
    pub min_cos: f64,
}

impl SpecularCone {
    /// The cone of a tile of circumradius `circumradius_m` between `to_source` and
    /// `to_receiver` (from the tile centre, metres).
    pub fn new(circumradius_m: f64, to_source: DVec3, to_receiver: DVec3) -> Self {
        let (d1, d2) = (to_source.length(), to_receiver.length());
        let sum = to_source / d1 + to_receiver / d2;
        let cos_incidence = 0.5 * sum.length();
        let turn = (circumradius_m / d1).min(1.0).asin() + (circumradius_m / d2).min(1.0).asin();
        let half_angle = 2.0 * turn / (2.0 * cos_incidence);
        match sum.try_normalize() {
            Some(bisector) if half_angle < core::f64::consts::PI => {
                Self { bisector, min_cos: half_angle.cos() }
            }
            _ => Self { bisector: DVec3::Z, min_cos: -1.0 },
        }
    }

    /// False when a tile of unit normal `normal` (world frame) certainly has its
    /// specular point off the hexagon.
    pub fn admits(&self, normal: DVec3) -> bool {
        normal.dot(self.bisector) >= self.min_cos
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rt::tile_po::hexagon_local_vertices;

    const LAMBDA: f64 = 5e-3;

    #[test]
    fn hexagon_test_agrees_with_its_vertices() {
        let r = 0.118;
        for v in hexagon_local_vertices(r) {
            assert!(hexagon_contains(r, v * 0.999));
            assert!(!hexagon_contains(r, v * 1.001));
        }
        // Edge midpoints are at the apothem √3/2·R.
        let apothem = 0.5 * 3f64.sqrt() * r;
        assert!(hexagon_contains(r, DVec2::new(apothem * 0.999, 0.0)));
        assert!(!hexagon_contains(r, DVec2::new(apothem * 1.001, 0.0)));
    }

    #[test]
    fn specular_point_inside_gives_image_friis() {
        let s = DVec3::new(1.0, 0.0, 3.0);
        let u = DVec3::new(-2.0, 0.0, 6.0);
        let g = go_tile_gain(0.118, s, u, LAMBDA);
        let length = (u - DVec3::new(1.0, 0.0, -3.0)).length();
        assert!((g / friis_gain(LAMBDA, length) - 1.0).abs() < 1e-12);
        // d1 + d2 through the specular point equals the image distance.
        let (p, l) = specular_point(s, u).unwrap();
        let q = DVec3::new(p.x, p.y, 0.0);
        assert!(((s - q).length() + (u - q).length() - l).abs() < 1e-12);
    }

    #[test]
    fn zero_when_the_specular_point_is_outside_the_hexagon() {
        // Specular point at x = 0.2 m, outside a 0.118 m hexagon.
        let s = DVec3::new(0.4, 0.0, 1.0);
        let u = DVec3::new(0.0, 0.0, 1.0);
        assert_eq!(specular_point(s, u).unwrap().0, DVec2::new(0.2, 0.0));
        assert_eq!(go_tile_gain(0.118, s, u, LAMBDA), 0.0);
        // And zero from behind.
        assert_eq!(go_tile_gain(0.118, DVec3::new(0.0, 0.0, -1.0), u, LAMBDA), 0.0);
    }

    /// Over random ends and tile poses near the bisector, the cone never rejects a pose
    /// whose specular point is on the hexagon, and rejects most of those whose point is
    /// off it.
    #[test]
    fn the_specular_cone_never_drops_a_path_and_prunes_most_misses() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let r = 0.118;
        let (mut hits, mut misses, mut pruned) = (0, 0, 0);
        for _ in 0..20_000 {
            let mut end = || {
                let z = rng.random_range(0.05..4.0);
                DVec3::new(rng.random_range(-6.0..6.0), rng.random_range(-6.0..6.0), z)
            };
            let (s, u) = (end(), end());
            let cone = SpecularCone::new(r, s, u);
            let tilt = DVec3::new(rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2), 0.0);
            let normal = (cone.bisector + tilt).normalize();
            let x = normal.any_orthonormal_vector();
            let y = normal.cross(x);
            let local = |v: DVec3| DVec3::new(v.dot(x), v.dot(y), v.dot(normal));
            if go_tile_gain(r, local(s), local(u), LAMBDA) > 0.0 {
                assert!(cone.admits(normal), "{s} {u} {normal}");
                hits += 1;
            } else {
                misses += 1;
                pruned += usize::from(!cone.admits(normal));
            }
        }
        assert!(hits > 200, "{hits} hits");
        assert!(pruned * 2 > misses, "{pruned} of {misses} misses pruned");
    }
}
