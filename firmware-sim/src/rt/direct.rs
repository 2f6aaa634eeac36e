//! The direct path transmitter → receiver: Friis in free space, attenuated by the
//! ITU-R P.2040 slab transmittance of every wall it passes through.
//!
//! A wall crossed is treated as a slab whose normal is the axis through which the
//! segment enters the box and whose thickness is the chord inside the box times the
//! cosine of incidence (the box thickness when it leaves through the opposite face,
//! less when it cuts a corner).

use glam::DVec3;

use crate::rt::fresnel::slab_power_transmittance;
use crate::rt::path::{MAX_REFLECTION_ORDER, WallPath, friis_gain};
use crate::rt::scene::Scene;

/// The direct path from `transmitter` to `receiver` (metres), or `None` when the two
/// coincide. `wavelength_m` is the free-space wavelength.
pub fn direct_path(
    scene: &Scene,
    wavelength_m: f64,
    transmitter: DVec3,
    receiver: DVec3,
) -> Option<WallPath> {
    let d = receiver - transmitter;
    let length = d.length();
    let departure = d.try_normalize()?;
    let wavenumber = core::f64::consts::TAU / wavelength_m;
    let mut gain = friis_gain(wavelength_m, length);
    let mut walls_crossed = 0;
    for wall in scene.walls() {
        let Some((t0, t1, axis)) = wall.clip_segment(transmitter, receiver) else { continue };
        let cos_incidence = departure[axis].abs();
        let thickness_m = (t1 - t0) * length * cos_incidence;
        gain *= slab_power_transmittance(
            wall.material.relative_permittivity,
            cos_incidence,
            thickness_m,
            wavenumber,
        );
        walls_crossed += 1;
    }
    Some(WallPath {
        reflections: 0,
        reflection_points: [DVec3::ZERO; MAX_REFLECTION_ORDER],
        path_length_m: length,
        departure,
        propagation_gain: gain,
        walls_crossed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rt::fresnel::slab_power_transmittance;
    use crate::rt::material::wavelength_m;
    use tessera_shared::material::Material;
    use tessera_shared::scenario::Wall;

    #[test]
    fn free_space_is_friis_to_a_hundredth_of_a_db() {
        let s = Scene::new(
            &[Wall { min: [10.0; 3], max: [11.0; 3], material: Material::Concrete }],
            60.0,
        )
        .unwrap();
        let lambda = wavelength_m(60.0);
        for d in [0.5, 3.0, 12.7] {
            let p = direct_path(&s, lambda, DVec3::ZERO, DVec3::new(d, 0.0, 0.0)).unwrap();
            let want_db = 20.0 * (lambda / (4.0 * core::f64::consts::PI * d)).log10();
            assert!((10.0 * p.propagation_gain.log10() - want_db).abs() < 0.01);
            assert_eq!(p.walls_crossed, 0);
            assert!((p.path_length_m - d).abs() < 1e-12);
        }
        assert!(direct_path(&s, lambda, DVec3::ONE, DVec3::ONE).is_none());
    }

    #[test]
    fn a_wall_in_the_way_applies_its_slab_transmittance() {
        let s = Scene::new(
            &[Wall {
                min: [1.0, -5.0, -5.0],
                max: [1.25, 5.0, 5.0],
                material: Material::Plasterboard,
            }],
            60.0,
        )
        .unwrap();
        let lambda = wavelength_m(60.0);
        let rx = DVec3::new(3.0, 1.0, 0.0);
        let p = direct_path(&s, lambda, DVec3::ZERO, rx).unwrap();
        assert_eq!(p.walls_crossed, 1);
        let cos = 3.0 / 10f64.sqrt();
        let eps = s.walls()[0].material.relative_permittivity;
        let t = slab_power_transmittance(eps, cos, 0.25, core::f64::consts::TAU / lambda);
        let want = friis_gain(lambda, 10f64.sqrt()) * t;
        assert!((p.propagation_gain / want - 1.0).abs() < 1e-9, "{} vs {want}", p.propagation_gain);
    }
}
