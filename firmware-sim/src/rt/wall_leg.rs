//! Tile paths with one wall reflection beside the tile: AP → wall → tile → user, where
//! the tile is lit by the AP's mirror image in the wall, and AP → tile → wall → user,
//! where the tile lights the user's mirror image. Either way the tile sees an image
//! point instead of the real one, so the tile models evaluate it unchanged with the
//! image in place of the AP or of the user (for GO the specular point of the image, for
//! PO the plate integral towards it).
//!
//! A [`WallLeg`] is found at the tile centre, like the direct tile path's visibility:
//! the line from the image to the tile centre must cross the wall face on its
//! rectangle, both halves of the real leg (end → wall point → tile centre) must be clear
//! of walls and of the other tiles, and both the end and the tile centre must be in
//! front of the face.

use glam::DVec3;

use crate::rt::fresnel::fresnel_reflection;
use crate::rt::polarization::Bounce;
use crate::rt::scene::{Face, SURFACE_OFFSET_M, Scene};
use crate::rt::tile_plates::TilePlates;

/// Points closer than this (metres) to a face plane count as not in front of it.
const FRONT_TOLERANCE_M: f64 = 1e-9;

/// Which way a leg is travelled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LegDirection {
    /// From its end (the AP) over the wall to the tile.
    TowardsTile,
    /// From the tile over the wall to its end (a user).
    FromTile,
}

/// One first-order wall reflection between a tile centre and a fixed end (the AP or a
/// user), world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallLeg {
    /// The end's mirror image in the wall minus the tile centre, metres.
    pub to_image: DVec3,
    /// |to_image|: the unfolded length of the leg, metres.
    pub image_distance_m: f64,
    /// The point where the leg meets the wall, metres.
    pub wall_point: DVec3,
    /// The wall reflection, in the leg's direction of travel.
    pub bounce: Bounce,
}

/// The reflection of the leg between `end` and `tile_centre` (metres) off face `face` of
/// `scene`, travelled in `direction`, or `None` when the face does not give one or a
/// wall or another tile of `plates` blocks it.
pub fn wall_leg(
    scene: &Scene,
    plates: &TilePlates,
    face: &Face,
    end: DVec3,
    tile_centre: DVec3,
    direction: LegDirection,
) -> Option<WallLeg> {
    if face.height_of(end) <= FRONT_TOLERANCE_M || face.height_of(tile_centre) <= FRONT_TOLERANCE_M
    {
        return None;
    }
    let image = face.mirror(end);
    let wall_point = face.intersect_segment(image, tile_centre)?;
    if !face.contains_in_plane(wall_point) {
        return None;
    }
    let lifted = wall_point + face.normal() * SURFACE_OFFSET_M;
    if scene.is_blocked(end, lifted)
        || scene.is_blocked(lifted, tile_centre)
        || plates.blocks_leg(end, lifted, tile_centre)
    {
        return None;
    }
    let (from, to) = match direction {
        LegDirection::TowardsTile => (end, tile_centre),
        LegDirection::FromTile => (tile_centre, end),
    };
    let incoming = (wall_point - from).try_normalize()?;
    let outgoing = (to - wall_point).try_normalize()?;
    let eps = scene.walls()[face.wall].material.relative_permittivity;
    let to_image = image - tile_centre;
    Some(WallLeg {
        to_image,
        image_distance_m: to_image.length(),
        wall_point,
        bounce: Bounce {
            incoming,
            outgoing,
            normal: face.normal(),
            coefficients: fresnel_reflection(eps, incoming[face.axis].abs()),
        },
    })
}

/// Appends to `out` the leg of every face of `scene` that gives one between `end` and
/// `tile_centre`.
pub fn wall_legs(
    scene: &Scene,
    plates: &TilePlates,
    end: DVec3,
    tile_centre: DVec3,
    direction: LegDirection,
    out: &mut Vec<WallLeg>,
) {
    out.extend(
        scene
            .faces()
            .iter()
            .filter_map(|f| wall_leg(scene, plates, f, end, tile_centre, direction)),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use tessera_shared::material::Material;
    use tessera_shared::scenario::Wall;

    fn no_tiles() -> TilePlates {
        TilePlates::new(core::iter::empty(), &crate::rt::tile_po::hexagon_local_vertices(0.118))
    }

    /// A floor, and with `pillar` a concrete pillar standing on it over x ∈ [1.4, 1.6].
    fn floor_and_pillar(pillar: bool) -> Scene {
        let concrete = |min, max| Wall { min, max, material: Material::Concrete };
        let mut walls = vec![concrete([-10.0, -10.0, -0.2], [10.0, 10.0, 0.0])];
        if pillar {
            walls.push(concrete([1.4, -0.3, 0.0], [1.6, 0.3, 2.5]));
        }
        Scene::new(&walls, 60.0).unwrap()
    }

    #[test]
    fn the_leg_unfolds_through_the_image_and_reflects_on_the_face() {
        let scene = floor_and_pillar(false);
        let (ap, tile) = (DVec3::new(-2.0, 0.0, 3.0), DVec3::new(2.0, 0.0, 1.0));
        let mut legs = Vec::new();
        wall_legs(&scene, &no_tiles(), ap, tile, LegDirection::TowardsTile, &mut legs);
        assert_eq!(legs.len(), 1, "{legs:?}");
        let leg = legs[0];
        assert_eq!(leg.to_image, DVec3::new(-4.0, 0.0, -4.0));
        // The wall point is on the floor where the two halves add up to the image distance.
        let q = leg.wall_point;
        assert!(q.z.abs() < 1e-12);
        assert!(((q - ap).length() + (tile - q).length() - leg.image_distance_m).abs() < 1e-12);
        // Specular: the angle of incidence equals the angle of reflection.
        assert!((leg.bounce.incoming.z + leg.bounce.outgoing.z).abs() < 1e-12);
        assert!(leg.bounce.incoming.z < 0.0);
        // Travelled the other way: the same wall point, the directions reversed.
        legs.clear();
        wall_legs(&scene, &no_tiles(), ap, tile, LegDirection::FromTile, &mut legs);
        let back = legs[0];
        assert!((back.wall_point - q).length() < 1e-12);
        assert!((back.bounce.incoming + leg.bounce.outgoing).length() < 1e-12);
    }

    #[test]
    fn a_blocked_half_or_an_end_behind_the_face_gives_no_leg() {
        let (ap, tile) = (DVec3::new(-2.0, 0.0, 3.0), DVec3::new(2.0, 0.0, 1.0));
        let mut legs = Vec::new();
        // The pillar stands over the second half (wall point at x = 1, tile at x = 2).
        wall_legs(
            &floor_and_pillar(true),
            &no_tiles(),
            ap,
            tile,
            LegDirection::TowardsTile,
            &mut legs,
        );
        assert!(legs.iter().all(|l| l.wall_point.z != 0.0), "{legs:?}");
        legs.clear();
        wall_legs(
            &floor_and_pillar(false),
            &no_tiles(),
            DVec3::new(-2.0, 0.0, -0.5),
            tile,
            LegDirection::TowardsTile,
            &mut legs,
        );
        assert!(legs.is_empty(), "{legs:?}");
    }
}
