//! The what-if probe behind `tessera-sim power`: one question to the tracer — these
//! users, the tiles focused here (or at rest, or no reflectors at all) — and each
//! user's power with its per-segment breakdown.

use anyhow::{Context, anyhow, bail};
use tessera_shared::Scenario;
use tessera_shared::geometry::Vec3;

use crate::rt::world::{PowerReport, TileModel, TracerOptions, World, mw_to_dbm};
use crate::world::{AsBuiltRoom, Origin};

/// What the reflectors do.
#[derive(Clone, Debug, PartialEq)]
pub enum Reflectors {
    /// Every tile of segment l focuses on point l, or all on the single point given.
    Focus(Vec<Vec3>),
    /// Every tile at its rest angles.
    Rest,
    /// No reflectors: wall paths only.
    Absent,
}

impl Reflectors {
    /// A short description for reports.
    pub fn describe(&self) -> String {
        match self {
            Reflectors::Focus(points) => {
                let p: Vec<String> = points.iter().map(format_point).collect();
                format!("focused on {}", p.join("; "))
            }
            Reflectors::Rest => "at rest angles".into(),
            Reflectors::Absent => "absent".into(),
        }
    }

    /// The tile angles for `world`, or `None` for no reflectors. A focus list must have
    /// one point per segment or a single point.
    pub fn angles(&self, world: &World) -> anyhow::Result<Option<Vec<tessera_shared::TileAngles>>> {
        match self {
            Reflectors::Focus(points) => {
                let l = world.segment_count();
                if points.len() != 1 && points.len() != l {
                    bail!(
                        "{} focal points given; give one per segment ({l}) or one for all",
                        points.len()
                    );
                }
                Ok(Some(world.focus_angles(points)))
            }
            Reflectors::Rest => Ok(Some(world.rest_angles())),
            Reflectors::Absent => Ok(None),
        }
    }
}

fn format_point(p: &Vec3) -> String {
    format!("({:.2}, {:.2}, {:.2})", p.x, p.y, p.z)
}

/// Parses `X,Y[,Z][;X,Y[,Z]…]` (metres); a missing Z is `default_z_m`. Every coordinate
/// must be finite and within ±[`MAX_LENGTH_M`](tessera_shared::scenario::MAX_LENGTH_M).
pub fn parse_points(text: &str, default_z_m: f32) -> anyhow::Result<Vec<Vec3>> {
    text.split(';')
        .filter(|s| !s.trim().is_empty())
        .map(|item| {
            let v: Vec<f32> = item
                .split(',')
                .map(|c| {
                    c.trim()
                        .parse::<f32>()
                        .with_context(|| format!("`{c}` in `{item}` is not a number"))
                })
                .collect::<Result<_, _>>()?;
            let bound = tessera_shared::scenario::MAX_LENGTH_M;
            if let Some(c) = v.iter().find(|c| !c.is_finite() || c.abs() > bound) {
                return Err(anyhow!("`{c}` in `{item}`: coordinates must be within ±{bound} m"));
            }
            match v[..] {
                [x, y] => Ok(Vec3::new(x, y, default_z_m)),
                [x, y, z] => Ok(Vec3::new(x, y, z)),
                _ => Err(anyhow!("`{item}` is not X,Y or X,Y,Z")),
            }
        })
        .collect()
}

/// One user's answer.
#[derive(Clone, Debug, PartialEq)]
pub struct UserPower {
    /// Where the user is, metres.
    pub position: Vec3,
    /// Total received power, dBm (floored).
    pub power_dbm: f64,
    /// Power over wall paths alone, dBm (floored).
    pub wall_power_dbm: f64,
    /// Power through each segment's tiles, dBm (floored); empty without reflectors.
    pub segment_power_dbm: Vec<f64>,
    /// Which segments see the user by the compatibility rule (centroid ↔ user and
    /// AP ↔ centroid).
    pub segment_visible: Vec<bool>,
    /// Per segment, how many of its tiles see both the AP and the user (tile centres),
    /// and how many tiles it has: what actually reflects.
    pub segment_tiles_visible: Vec<(usize, usize)>,
}

/// The probe's answer.
#[derive(Clone, Debug, PartialEq)]
pub struct PowerProbe {
    /// Scenario name.
    pub scenario: String,
    /// Tile model used.
    pub tile_model: TileModel,
    /// What the reflectors did.
    pub reflectors: String,
    /// Where the room as built came from.
    pub installation: Origin,
    /// One entry per user, in the order given.
    pub users: Vec<UserPower>,
}

/// Traces `users` in `scenario` as built (`room`) with the tiles as `reflectors` says:
/// aimed from the nominal model, held by the servos as built.
pub fn probe_power(
    room: &AsBuiltRoom,
    scenario: &Scenario,
    users: &[Vec3],
    reflectors: &Reflectors,
    tile_model: TileModel,
) -> anyhow::Result<PowerProbe> {
    let world = room.world(scenario, TracerOptions::with_tile_model(tile_model))?;
    let links = users
        .iter()
        .map(|u| world.link(u).with_context(|| format!("user at {}", format_point(u))))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut report = PowerReport::default();
    let angles = reflectors.angles(&world)?.map(|a| room.held_angles(&world, a));
    if let Some(angles) = &angles {
        world.received_power(&links, angles, &mut report)?;
    }
    let mask = world.visibility(&links);
    let l = world.segment_count();
    let users = users
        .iter()
        .zip(&links)
        .enumerate()
        .map(|(k, (u, link))| {
            let wall_power_dbm = mw_to_dbm(if angles.is_some() {
                link.wall_power_mw()
            } else {
                link.empty_room_power_mw()
            });
            UserPower {
                position: *u,
                power_dbm: if angles.is_some() { report.power_dbm[k] } else { wall_power_dbm },
                wall_power_dbm,
                segment_power_dbm: if angles.is_some() {
                    (0..l).map(|s| report.segment_power_dbm(k, s)).collect()
                } else {
                    Vec::new()
                },
                segment_visible: (0..l).map(|s| mask.get(k, s)).collect(),
                segment_tiles_visible: (0..l)
                    .map(|s| {
                        let tiles =
                            world.tiles().iter().enumerate().filter(|(_, t)| t.segment == s);
                        tiles.fold((0, 0), |(seen, all), (i, _)| {
                            (seen + usize::from(link.tile_visible(i)), all + 1)
                        })
                    })
                    .collect(),
            }
        })
        .collect();
    Ok(PowerProbe {
        scenario: scenario.name.to_string(),
        tile_model,
        reflectors: reflectors.describe(),
        installation: room.origin.clone(),
        users,
    })
}

impl PowerProbe {
    /// Human-readable lines: one per user with the per-segment breakdown.
    pub fn to_text(&self) -> String {
        let mut out = format!(
            "{}: tile model {}, reflectors {}",
            self.scenario, self.tile_model, self.reflectors
        );
        if self.installation != Origin::IDEAL {
            out += &format!(", room as built {}", self.installation.describe());
        }
        out.push('\n');
        for (k, u) in self.users.iter().enumerate() {
            out += &format!(
                "user {k} at {}: {:.2} dBm (walls alone {:.2} dBm)\n",
                format_point(&u.position),
                u.power_dbm,
                u.wall_power_dbm
            );
            for (l, p) in u.segment_power_dbm.iter().enumerate() {
                let (seen, all) = u.segment_tiles_visible[l];
                let sight = match (seen, u.segment_visible[l]) {
                    (0, _) => " (no tile sees the user)".to_string(),
                    (s, true) if s == all => String::new(),
                    (s, true) => format!(" ({s} of {all} tiles see the user)"),
                    (s, false) => {
                        format!(" ({s} of {all} tiles see the user; its centroid does not)")
                    }
                };
                out += &format!("  segment {l}: {p:.2} dBm{sight}\n");
            }
        }
        out
    }

    /// One JSON object: `scenario`, `tile_model`, `reflectors`, `installation`
    /// ([`Origin::to_json`]) and `users`, each with
    /// `position`, `power_dbm`, `wall_power_dbm`, `segment_power_dbm`, `segment_visible`,
    /// `segment_tiles_visible` (`[seen, of]` per segment).
    pub fn to_json(&self) -> String {
        let users: Vec<serde_json::Value> = self
            .users
            .iter()
            .map(|u| {
                serde_json::json!({
                    "position": [u.position.x, u.position.y, u.position.z],
                    "power_dbm": u.power_dbm,
                    "wall_power_dbm": u.wall_power_dbm,
                    "segment_power_dbm": u.segment_power_dbm,
                    "segment_visible": u.segment_visible,
                    "segment_tiles_visible": u.segment_tiles_visible,
                })
            })
            .collect();
        serde_json::json!({
            "scenario": self.scenario,
            "tile_model": self.tile_model.to_string(),
            "reflectors": self.reflectors,
            "installation": self.installation.to_json(),
            "users": users,
        })
        .to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_parse_with_and_without_height() {
        let p = parse_points("1,2;3.5, -4, 0.7", 1.5).unwrap();
        assert_eq!(p, vec![Vec3::new(1.0, 2.0, 1.5), Vec3::new(3.5, -4.0, 0.7)]);
        assert!(parse_points("1", 1.5).is_err());
        assert!(parse_points("1,x", 1.5).unwrap_err().to_string().contains("`x`"));
    }

    #[test]
    fn wrong_number_of_focal_points_is_an_error() {
        let s = Scenario::preset(tessera_shared::Preset::Conference2Ue);
        let two = Reflectors::Focus(vec![Vec3::new(0.0, 0.0, 1.5); 2]);
        let ideal = AsBuiltRoom::ideal(&s);
        let user = [Vec3::new(0.0, 0.0, 1.5)];
        let e = probe_power(&ideal, &s, &user, &two, TileModel::GeometricOptics).unwrap_err();
        assert!(e.to_string().contains("one per segment (4)"), "{e}");
    }

    /// The tile counts say what reflects: every tile is counted once, a segment none of
    /// whose tiles sees the user delivers only what its tiles send over a wall (far
    /// below a segment in sight), and one whose tiles all see the user is labelled
    /// plainly.
    #[test]
    fn tile_visibility_counts_agree_with_the_segment_powers() {
        let s = Scenario::preset(tessera_shared::Preset::Conference2Ue);
        let users: Vec<Vec3> =
            (0..8).map(|i| Vec3::new(-4.0 + 1.1 * i as f32, -5.0 + 1.2 * i as f32, 1.5)).collect();
        let focus = Reflectors::Focus(vec![Vec3::new(0.0, 0.0, 1.5)]);
        let ideal = AsBuiltRoom::ideal(&s);
        let probe = probe_power(&ideal, &s, &users, &focus, TileModel::PhysicalOptics).unwrap();
        let (mut hidden, mut partial) = (0, 0);
        let in_sight = probe.users.iter().flat_map(|u| {
            u.segment_tiles_visible.iter().zip(&u.segment_power_dbm).filter(|((s, _), _)| *s > 0)
        });
        let strongest = in_sight.map(|(_, &p)| p).fold(f64::NEG_INFINITY, f64::max);
        for u in &probe.users {
            let total: usize = u.segment_tiles_visible.iter().map(|&(_, all)| all).sum();
            assert_eq!(total, s.tile_count());
            for (&(seen, all), &p) in u.segment_tiles_visible.iter().zip(&u.segment_power_dbm) {
                assert!(seen <= all);
                if seen == 0 {
                    assert!(p < strongest - 30.0, "a hidden segment delivers {p} dBm");
                    hidden += 1;
                } else if seen < all {
                    partial += 1;
                }
            }
        }
        assert!(hidden > 0, "the sample crosses a shadow (the partition)");
        let text = probe.to_text();
        assert_eq!(text.matches("no tile sees the user").count(), hidden, "{text}");
        assert!(partial == 0 || text.contains("tiles see the user"), "{text}");
    }
}
