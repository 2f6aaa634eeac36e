//! The world-frame vector every other module speaks in: a leaf module, so that
//! `geometry` and `angles` can both use it without importing each other.

use nalgebra::Vector3;

/// A point or direction in the world frame, metres, z up.
pub type Vec3 = Vector3<f32>;

/// Builds a [`Vec3`] from an `[x, y, z]` array (the scenario file's form).
pub fn vec3(p: [f32; 3]) -> Vec3 {
    Vec3::new(p[0], p[1], p[2])
}
