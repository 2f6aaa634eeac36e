//! Specular wall reflections by the image method.
//!
//! The images of the transmitter in the reflecting faces, up to the chosen order, depend
//! only on the scene and are built once ([`ImageTree::new`]); a face sequence is kept
//! only when each face can see the next one. For a receiver, every sequence is then
//! unfolded backwards: the reflection point on the last face is where the line from the
//! last image to the receiver crosses it, and so on. A path exists when every reflection
//! point lies on its face, every leg arrives on the front side of its face, and no leg
//! is blocked (parry3d ray casts). The path's power gain is the unpolarized power of its
//! chain of Fresnel reflections with both polarizations tracked through every bounce
//! ([`polarization`](crate::rt::polarization)).

use glam::DVec3;

use crate::rt::fresnel::fresnel_reflection;
use crate::rt::path::{MAX_REFLECTION_ORDER, WallPath, friis_gain};
use crate::rt::polarization::{Bounce, unpolarized_power_gain};
use crate::rt::scene::{Face, SURFACE_OFFSET_M, Scene};

/// Faces closer than this (metres) to being coplanar with a point count as not seeing
/// it.
const FRONT_TOLERANCE_M: f64 = 1e-9;

#[derive(Clone, Copy, Debug)]
struct ImageNode {
    /// The face this image is mirrored in.
    face: u32,
    /// The image it was mirrored from, `None` for the transmitter itself.
    parent: Option<u32>,
    /// Reflections so far (1 for a first-order image).
    order: u8,
    /// The image point, metres.
    image: DVec3,
}

/// The images of one transmitter in the scene's faces, up to a reflection order.
#[derive(Clone, Debug)]
pub struct ImageTree {
    transmitter: DVec3,
    nodes: Vec<ImageNode>,
}

/// True when some corner of face `a` lies strictly in front of face `b`.
fn sees_front_of(a: &Face, b: &Face) -> bool {
    let axes: Vec<usize> = (0..3).filter(|&x| x != a.axis).collect();
    (0..4).any(|c| {
        let mut p = a.min;
        if c & 1 != 0 {
            p[axes[0]] = a.max[axes[0]];
        }
        if c & 2 != 0 {
            p[axes[1]] = a.max[axes[1]];
        }
        b.height_of(p) > FRONT_TOLERANCE_M
    })
}

impl ImageTree {
    /// The images of `transmitter` (metres) in `scene` up to `max_order` reflections
    /// (clamped to [`MAX_REFLECTION_ORDER`]).
    pub fn new(scene: &Scene, transmitter: DVec3, max_order: usize) -> Self {
        let faces = scene.faces();
        let max_order = max_order.min(MAX_REFLECTION_ORDER);
        let mut nodes = Vec::new();
        if max_order >= 1 {
            for (i, f) in faces.iter().enumerate() {
                if f.height_of(transmitter) > FRONT_TOLERANCE_M {
                    nodes.push(ImageNode {
                        face: i as u32,
                        parent: None,
                        order: 1,
                        image: f.mirror(transmitter),
                    });
                }
            }
        }
        let mut level_start = 0;
        for order in 2..=max_order {
            let level_end = nodes.len();
            for parent in level_start..level_end {
                let prev = nodes[parent];
                let g = &faces[prev.face as usize];
                for (i, f) in faces.iter().enumerate() {
                    if i == prev.face as usize || !sees_front_of(g, f) || !sees_front_of(f, g) {
                        continue;
                    }
                    nodes.push(ImageNode {
                        face: i as u32,
                        parent: Some(parent as u32),
                        order: order as u8,
                        image: f.mirror(prev.image),
                    });
                }
            }
            level_start = level_end;
        }
        Self { transmitter, nodes }
    }

    /// Number of images (candidate face sequences).
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True when there are no images (order 0, or no face seen by the transmitter).
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Appends to `out` every valid reflected path from the transmitter to `receiver`
    /// (metres); `wavelength_m` is the free-space wavelength.
    pub fn paths_to(
        &self,
        scene: &Scene,
        wavelength_m: f64,
        receiver: DVec3,
        out: &mut Vec<WallPath>,
    ) {
        for node in &self.nodes {
            if let Some(p) = self.unfold(scene, wavelength_m, node, receiver) {
                out.push(p);
            }
        }
    }

    fn unfold(
        &self,
        scene: &Scene,
        wavelength_m: f64,
        node: &ImageNode,
        receiver: DVec3,
    ) -> Option<WallPath> {
        let faces = scene.faces();
        let order = node.order as usize;
        // Chain of (face, image) from the last reflection back to the first.
        let mut chain = [(0usize, DVec3::ZERO); MAX_REFLECTION_ORDER];
        let mut cur = Some(*node);
        for slot in (0..order).rev() {
            let n = cur?;
            chain[slot] = (n.face as usize, n.image);
            cur = n.parent.map(|p| self.nodes[p as usize]);
        }
        let mut points = [DVec3::ZERO; MAX_REFLECTION_ORDER];
        let mut target = receiver;
        for slot in (0..order).rev() {
            let (fi, image) = chain[slot];
            let face = &faces[fi];
            if face.height_of(target) <= FRONT_TOLERANCE_M {
                return None;
            }
            let p = face.intersect_segment(image, target)?;
            if !face.contains_in_plane(p) {
                return None;
            }
            points[slot] = p;
            target = p;
        }
        // Each leg must arrive from the front of its face (for the first face this
        // holds by construction of the tree).
        for slot in 1..order {
            if faces[chain[slot].0].height_of(points[slot - 1]) <= FRONT_TOLERANCE_M {
                return None;
            }
        }
        let lifted = |slot: usize| points[slot] + faces[chain[slot].0].normal() * SURFACE_OFFSET_M;
        let mut from = self.transmitter;
        for slot in 0..order {
            let to = lifted(slot);
            if scene.is_blocked(from, to) {
                return None;
            }
            from = to;
        }
        if scene.is_blocked(from, receiver) {
            return None;
        }
        let vertex = |i: usize| match i {
            0 => self.transmitter,
            i if i <= order => points[i - 1],
            _ => receiver,
        };
        let mut bounces = [None; MAX_REFLECTION_ORDER];
        for (slot, b) in bounces.iter_mut().enumerate().take(order) {
            let face = &faces[chain[slot].0];
            let incoming = (vertex(slot + 1) - vertex(slot)).try_normalize()?;
            let outgoing = (vertex(slot + 2) - vertex(slot + 1)).try_normalize()?;
            let eps = scene.walls()[face.wall].material.relative_permittivity;
            *b = Some(Bounce {
                incoming,
                outgoing,
                normal: face.normal(),
                coefficients: fresnel_reflection(eps, incoming[face.axis].abs()),
            });
        }
        let gain = unpolarized_power_gain(bounces.iter().flatten().copied());
        let length = (receiver - chain[order - 1].1).length();
        Some(WallPath {
            reflections: order,
            reflection_points: points,
            path_length_m: length,
            departure: (points[0] - self.transmitter).try_normalize()?,
            propagation_gain: gain * friis_gain(wavelength_m, length),
            walls_crossed: 0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rt::fresnel::power_reflectance;
    use crate::rt::material::wavelength_m;
    use tessera_shared::material::Material;
    use tessera_shared::scenario::Wall;

    fn wall(min: [f32; 3], max: [f32; 3]) -> Wall {
        Wall { min, max, material: Material::Concrete }
    }

    /// A floor slab z ∈ [-0.2, 0] over x, y ∈ [-10, 10].
    fn floor() -> Wall {
        wall([-10.0, -10.0, -0.2], [10.0, 10.0, 0.0])
    }

    fn first_order(scene: &Scene, tx: DVec3, rx: DVec3) -> Vec<WallPath> {
        let mut out = Vec::new();
        ImageTree::new(scene, tx, 1).paths_to(scene, wavelength_m(60.0), rx, &mut out);
        out
    }

    #[test]
    fn single_bounce_length_is_image_to_receiver() {
        let s = Scene::new(&[floor()], 60.0).unwrap();
        let (tx, rx) = (DVec3::new(-2.0, 0.0, 3.0), DVec3::new(4.0, 1.0, 1.5));
        let paths = first_order(&s, tx, rx);
        assert_eq!(paths.len(), 1, "{paths:?}");
        let p = &paths[0];
        let image = DVec3::new(-2.0, 0.0, -3.0);
        assert!((p.path_length_m - (image - rx).length()).abs() < 1e-12);
        // The reflection point is on the floor, where the two legs add up to the length.
        let q = p.reflection_points[0];
        assert!(q.z.abs() < 1e-12);
        assert!(((q - tx).length() + (rx - q).length() - p.path_length_m).abs() < 1e-9);
        let cos = 4.5 / p.path_length_m;
        let eps = s.walls()[0].material.relative_permittivity;
        let want = power_reflectance(eps, cos) * friis_gain(wavelength_m(60.0), p.path_length_m);
        assert!((p.propagation_gain / want - 1.0).abs() < 1e-12);
    }

    #[test]
    fn off_face_reflection_point_gives_no_path() {
        // A small plate: the specular point of this geometry lies beyond its edge.
        let s = Scene::new(&[wall([-1.0, -1.0, -0.2], [1.0, 1.0, 0.0])], 60.0).unwrap();
        let tx = DVec3::new(-2.0, 0.0, 3.0);
        assert!(first_order(&s, tx, DVec3::new(6.0, 0.0, 3.0)).is_empty());
        // Moving the receiver so the specular point falls on the plate restores it.
        assert_eq!(first_order(&s, tx, DVec3::new(1.0, 0.0, 3.0)).len(), 1);
    }

    #[test]
    fn blocked_leg_gives_no_path() {
        let (tx, rx) = (DVec3::new(-2.0, 0.0, 3.0), DVec3::new(4.0, 0.0, 3.0));
        let open = Scene::new(&[floor()], 60.0).unwrap();
        assert_eq!(first_order(&open, tx, rx).len(), 1);
        // A pillar over the second leg (reflection point at x = 1).
        let blocked =
            Scene::new(&[floor(), wall([2.0, -0.5, 0.5], [2.5, 0.5, 2.5])], 60.0).unwrap();
        let paths = first_order(&blocked, tx, rx);
        assert!(paths.iter().all(|p| p.reflection_points[0].z != 0.0), "{paths:?}");
    }

    #[test]
    fn second_order_between_two_parallel_walls() {
        // Two walls at x = ±3 (faces at ±2.9), tx and rx between them.
        let s = Scene::new(
            &[
                wall([-3.0, -10.0, -10.0], [-2.9, 10.0, 10.0]),
                wall([2.9, -10.0, -10.0], [3.0, 10.0, 10.0]),
            ],
            60.0,
        )
        .unwrap();
        let (tx, rx) = (DVec3::new(-1.0, 0.0, 0.0), DVec3::new(1.0, 4.0, 0.0));
        let mut out = Vec::new();
        let tree = ImageTree::new(&s, tx, 2);
        tree.paths_to(&s, wavelength_m(60.0), rx, &mut out);
        assert_eq!(out.iter().filter(|p| p.reflections == 1).count(), 2);
        let second: Vec<_> = out.iter().filter(|p| p.reflections == 2).collect();
        assert_eq!(second.len(), 2, "{out:?}");
        // Left then right: image x = -1 → -4.8 → 10.6 (walls in f32: 1e-5 m).
        let want = (DVec3::new(10.6, 0.0, 0.0) - rx).length();
        assert!(second.iter().any(|p| (p.path_length_m - want).abs() < 1e-5));
    }
}
