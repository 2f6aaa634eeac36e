//! Scene export for Sionna RT: a Mitsuba 3 XML scene with one binary PLY mesh per wall
//! box and one for all tiles (flat metal hexagons at their current angles), materials as
//! Sionna's `itu-radio-material` (type and slab thickness), and `devices.json` beside it
//! with the transmitters (AP sectors: position, look-at, power, pattern), the receivers
//! and the frequency — so a configuration can be cross-checked in Sionna RT (GO mode is
//! the comparable tile model).

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use anyhow::Context;
use tessera_shared::geometry::{Vec3, hexagon_vertices};
use tessera_shared::{Scenario, TileAngles};

/// Thickness given to the exported tiles, metres (thin metal sheets).
const TILE_THICKNESS_M: f32 = 0.002;

/// Writes `mesh` (vertices, triangles) as a binary little-endian PLY.
fn write_ply(path: &Path, vertices: &[[f32; 3]], triangles: &[[u32; 3]]) -> anyhow::Result<()> {
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        vertices.len(),
        triangles.len()
    )
    .into_bytes();
    for v in vertices {
        for c in v {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    for t in triangles {
        out.push(3);
        for i in t {
            out.extend_from_slice(&i.to_le_bytes());
        }
    }
    fs::write(path, out).with_context(|| format!("cannot write {}", path.display()))
}

/// The 8 corners and 12 outward-wound triangles of a box.
fn box_mesh(min: [f32; 3], max: [f32; 3]) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let vertices = (0..8u32)
        .map(|c| {
            let pick = |bit: u32, a: usize| if c & bit != 0 { max[a] } else { min[a] };
            [pick(1, 0), pick(2, 1), pick(4, 2)]
        })
        .collect();
    let triangles = vec![
        [0, 2, 3],
        [0, 3, 1],
        [4, 5, 7],
        [4, 7, 6],
        [0, 1, 5],
        [0, 5, 4],
        [2, 6, 7],
        [2, 7, 3],
        [0, 4, 6],
        [0, 6, 2],
        [1, 3, 7],
        [1, 7, 5],
    ];
    (vertices, triangles)
}

/// Sionna's material type name (`ceiling_board`) from the `itu_…` radio-material name.
fn sionna_type(itu_name: &str) -> &str {
    itu_name.strip_prefix("itu_").unwrap_or(itu_name)
}

/// Writes `scene.xml`, `meshes/*.ply` and `devices.json` for `scenario` into `dir`, the
/// tiles at `angles` (one per tile) and `receivers` (metres) listed as receivers.
pub fn export_scene(
    scenario: &Scenario,
    angles: &[TileAngles],
    receivers: &[Vec3],
    dir: &Path,
) -> anyhow::Result<()> {
    let meshes = dir.join("meshes");
    fs::create_dir_all(&meshes).with_context(|| format!("cannot create {}", meshes.display()))?;
    // (material, thickness) → bsdf id.
    let mut materials: BTreeMap<String, (String, f32)> = BTreeMap::new();
    let mut shapes = String::new();
    for (i, w) in scenario.walls.iter().enumerate() {
        let thickness = (0..3).map(|a| w.max[a] - w.min[a]).fold(f32::INFINITY, f32::min);
        let itu = w.material.itu_radio_material();
        let id = format!("mat-{itu}-{thickness:.3}");
        materials.entry(id.clone()).or_insert((sionna_type(itu).to_string(), thickness));
        let (v, t) = box_mesh(w.min, w.max);
        write_ply(&meshes.join(format!("wall-{i}.ply")), &v, &t)?;
        shapes += &format!(
            "    <shape type=\"ply\" id=\"mesh-wall-{i}\">\n        <string name=\"filename\" value=\"meshes/wall-{i}.ply\"/>\n        <boolean name=\"face_normals\" value=\"true\"/>\n        <ref id=\"{id}\" name=\"bsdf\"/>\n    </shape>\n"
        );
    }
    let (mut tv, mut tt) = (Vec::new(), Vec::new());
    let radius = scenario.tiles.circumradius_m;
    for (i, a) in angles.iter().enumerate().take(scenario.tile_count()) {
        let Some(tile) = scenario.tile(i) else { continue };
        let base = tv.len() as u32;
        tv.push([tile.centre.x, tile.centre.y, tile.centre.z]);
        for v in hexagon_vertices(&tile.centre, radius, *a) {
            tv.push([v.x, v.y, v.z]);
        }
        for m in 0..6u32 {
            tt.push([base, base + 1 + m, base + 1 + (m + 1) % 6]);
        }
    }
    if !tt.is_empty() {
        let itu = tessera_shared::material::Material::Metal.itu_radio_material();
        let id = format!("mat-{itu}-tiles");
        materials.insert(id.clone(), (sionna_type(itu).to_string(), TILE_THICKNESS_M));
        write_ply(&meshes.join("tiles.ply"), &tv, &tt)?;
        shapes += &format!(
            "    <shape type=\"ply\" id=\"mesh-tiles\">\n        <string name=\"filename\" value=\"meshes/tiles.ply\"/>\n        <boolean name=\"face_normals\" value=\"true\"/>\n        <ref id=\"{id}\" name=\"bsdf\"/>\n    </shape>\n"
        );
    }
    let mut xml = String::from("<scene version=\"2.1.0\">\n");
    for (id, (kind, thickness)) in &materials {
        xml += &format!(
            "    <bsdf type=\"itu-radio-material\" id=\"{id}\">\n        <string name=\"type\" value=\"{kind}\"/>\n        <float name=\"thickness\" value=\"{thickness}\"/>\n    </bsdf>\n"
        );
    }
    xml += &shapes;
    xml += "</scene>\n";
    let xml_path = dir.join("scene.xml");
    fs::write(&xml_path, xml).with_context(|| format!("cannot write {}", xml_path.display()))?;

    let ap = scenario.access_point.position;
    let transmitters: Vec<serde_json::Value> = scenario
        .access_point
        .sectors
        .iter()
        .enumerate()
        .map(|(i, s)| {
            serde_json::json!({
                "name": format!("ap-sector-{i}"),
                "position": ap,
                "look_at": s.look_at,
                "power_dbm": s.power_dbm,
                "pattern": match s.pattern {
                    tessera_shared::scenario::AntennaPattern::Isotropic => "iso",
                    tessera_shared::scenario::AntennaPattern::Tr38901 => "tr38901",
                },
            })
        })
        .collect();
    let receivers: Vec<serde_json::Value> = receivers
        .iter()
        .enumerate()
        .map(|(k, r)| serde_json::json!({ "name": format!("user-{k}"), "position": [r.x, r.y, r.z], "pattern": "iso" }))
        .collect();
    let devices = serde_json::json!({
        "scenario": scenario.name.as_str(),
        "frequency_hz": f64::from(scenario.frequency_ghz) * 1e9,
        "transmitters": transmitters,
        "receivers": receivers,
        "note": "Tessera sums path powers incoherently (Sionna RT radio-map RSS convention); compare with Sionna's PathSolver and Tessera's GO tile model.",
    });
    let json_path = dir.join("devices.json");
    fs::write(&json_path, serde_json::to_string_pretty(&devices)?)
        .with_context(|| format!("cannot write {}", json_path.display()))
}

/// `tessera-sim export-scene`: the tiles of `scenario` focused on `focus` (`X,Y[,Z];…`,
/// one per segment or one for all, the focal points also written as receivers; empty for
/// rest angles), exported into `dir`.
pub fn export_scene_command(scenario: &Scenario, focus: &str, dir: &Path) -> anyhow::Result<()> {
    let points = crate::probe::parse_points(focus, scenario.users.height_m)?;
    let l = scenario.segment_count();
    if !points.is_empty() && points.len() != 1 && points.len() != l {
        anyhow::bail!(
            "{} focal points given; give one per segment ({l}) or one for all",
            points.len()
        );
    }
    let tiles: Vec<_> = (0..scenario.tile_count()).filter_map(|i| scenario.tile(i)).collect();
    let mut angles: Vec<TileAngles> = tiles.iter().map(|t| t.limits.rest()).collect();
    crate::rt::world::focus_tile_angles(&tiles, &scenario.access_point(), &points, &mut angles);
    export_scene(scenario, &angles, &points, dir)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tessera_shared::Preset;

    #[test]
    fn export_writes_xml_meshes_and_devices() {
        let s = Scenario::preset(Preset::Conference2Ue);
        let dir = std::env::temp_dir().join(format!("tessera-export-{}", std::process::id()));
        let angles: Vec<TileAngles> =
            (0..s.tile_count()).map(|i| s.tile(i).unwrap().limits.rest()).collect();
        export_scene(&s, &angles, &[Vec3::new(1.0, 2.0, 1.5)], &dir).unwrap();
        let xml = fs::read_to_string(dir.join("scene.xml")).unwrap();
        assert_eq!(xml.matches("<shape type=\"ply\"").count(), s.walls.len() + 1);
        assert!(xml.contains("value=\"plasterboard\"") && xml.contains("value=\"metal\""));
        let ply = fs::read(dir.join("meshes/tiles.ply")).unwrap();
        let header_end = ply.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        let tiles = s.tile_count();
        assert_eq!(ply.len() - header_end, tiles * 7 * 12 + tiles * 6 * 13);
        let devices: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(dir.join("devices.json")).unwrap()).unwrap();
        assert_eq!(devices["transmitters"].as_array().unwrap().len(), 2);
        assert_eq!(devices["receivers"][0]["position"][1], 2.0);
        fs::remove_dir_all(&dir).unwrap();
    }
}
