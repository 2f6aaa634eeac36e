//! The geometric compatibility matrix C (paper §III-C, DESIGN.md §5):
//! C_kl = exp(−|u_k − r_l| / d0) · cos θ_kl, with θ_kl the angle between the normal
//! segment l needs to serve user k (at its centroid) and the segment's rest normal;
//! 0 when the segment cannot see the user or that normal is outside the servo range.

use crate::focus::unclamped_tile_angles;
use crate::geometry::Vec3;
use crate::limits::{MAX_SEGMENTS, MAX_USERS};
use crate::scenario::Scenario;

/// Which (user, segment) pairs have line of sight, supplied by the caller (the
/// simulator traces it; the device gets it from its installer's survey or assumes all).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VisibilityMask {
    bits: [u16; MAX_USERS],
}

impl VisibilityMask {
    /// Every segment sees every user.
    pub const fn all_visible() -> Self {
        Self { bits: [u16::MAX; MAX_USERS] }
    }

    /// No segment sees any user.
    pub const fn none_visible() -> Self {
        Self { bits: [0; MAX_USERS] }
    }

    /// Marks whether segment `segment` sees user `user`; out-of-range indices are ignored.
    pub fn set(&mut self, user: usize, segment: usize, visible: bool) {
        if let (Some(b), true) = (self.bits.get_mut(user), segment < MAX_SEGMENTS) {
            if visible { *b |= 1 << segment } else { *b &= !(1 << segment) }
        }
    }

    /// Whether segment `segment` sees user `user` (false out of range).
    pub fn get(&self, user: usize, segment: usize) -> bool {
        segment < MAX_SEGMENTS && self.bits.get(user).is_some_and(|b| b & (1 << segment) != 0)
    }
}

/// How many users an allocation serves ([`CompatMatrix::coverage`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Coverage {
    /// Users with at least one segment that can serve them (C > 0).
    pub seen: usize,
    /// Users with at least one segment.
    pub assigned: usize,
}

impl Coverage {
    /// Whether this coverage reaches `floor` on both counts.
    pub fn meets(&self, floor: &Coverage) -> bool {
        self.seen >= floor.seen && self.assigned >= floor.assigned
    }
}

/// C as a K × L matrix (rows users, columns segments), values in [0, 1].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompatMatrix {
    /// `values[k][l]`; entries past `users` × `segments` are 0.
    pub values: [[f32; MAX_SEGMENTS]; MAX_USERS],
    /// K.
    pub users: usize,
    /// L.
    pub segments: usize,
}

impl CompatMatrix {
    /// C for the users at `users` (metres) in `scenario`. Non-finite user positions get
    /// an all-zero row.
    pub fn compute(scenario: &Scenario, users: &[Vec3], visible: &VisibilityMask) -> Self {
        let mut values = [[0.0; MAX_SEGMENTS]; MAX_USERS];
        let k_n = users.len().min(MAX_USERS);
        let l_n = scenario.segment_count().min(MAX_SEGMENTS);
        let ap = scenario.access_point();
        let d0 = scenario.control.compat_distance_m;
        for (k, user) in users.iter().take(k_n).enumerate() {
            for (l, value) in values[k].iter_mut().enumerate().take(l_n) {
                let Some(seg) = scenario.segment(l) else { continue };
                if !visible.get(k, l) {
                    continue;
                }
                let Some(angles) =
                    unclamped_tile_angles(&seg.centroid, &ap, user, seg.limits.rest_phi)
                else {
                    continue;
                };
                if !seg.limits.contains(angles) {
                    continue;
                }
                let rest = seg.limits.rest().normal();
                let cos = angles.normal().dot(&rest).max(0.0);
                let c = libm::expf(-(user - seg.centroid).norm() / d0) * cos;
                *value = if c.is_finite() { c } else { 0.0 };
            }
        }
        CompatMatrix { values, users: k_n, segments: l_n }
    }

    /// The compatibility-greedy allocation (the `heuristic` method and the
    /// controller's fallback): first every user, strongest first, takes its most
    /// compatible free segment, so no user is left out while L ≥ K; then every
    /// remaining segment goes to its most compatible user, or — when it sees nobody —
    /// to the user with the fewest segments. Ties go to the lower index. `b[l]` is the
    /// user of segment l; entries past L are 0.
    pub fn greedy_allocation(&self) -> [u8; MAX_SEGMENTS] {
        let mut b = [0u8; MAX_SEGMENTS];
        let mut taken = [false; MAX_SEGMENTS];
        let mut counts = [0usize; MAX_USERS];
        let best_free = |k: usize, taken: &[bool; MAX_SEGMENTS]| {
            (0..self.segments).filter(|&l| !taken[l]).fold(None, |best: Option<(usize, f32)>, l| {
                match best {
                    Some((_, c)) if c >= self.values[k][l] => best,
                    _ => Some((l, self.values[k][l])),
                }
            })
        };
        let mut served = [false; MAX_USERS];
        for _ in 0..self.users.min(self.segments) {
            // The unserved user whose best free segment is strongest.
            let mut pick: Option<(usize, usize, f32)> = None;
            for k in (0..self.users).filter(|&k| !served[k]) {
                if let Some((l, c)) = best_free(k, &taken)
                    && pick.is_none_or(|(_, _, pc)| c > pc)
                {
                    pick = Some((k, l, c));
                }
            }
            let Some((k, l, _)) = pick else { break };
            (b[l], taken[l], served[k]) = (k as u8, true, true);
            counts[k] += 1;
        }
        for l in (0..self.segments).filter(|&l| !taken[l]) {
            let best = (0..self.users).fold(None, |best: Option<(usize, f32)>, k| match best {
                Some((_, c)) if c >= self.values[k][l] => best,
                _ => Some((k, self.values[k][l])),
            });
            let k = match best {
                Some((k, c)) if c > 0.0 => k,
                _ => (0..self.users).min_by_key(|&k| counts[k]).unwrap_or(0),
            };
            b[l] = k as u8;
            counts[k] += 1;
        }
        b
    }

    /// The coverage of allocation `b`: how many users it serves with at least one segment
    /// that can serve them (C > 0: sees them, inside the servo range), and how many users
    /// have any segment at all. Indices out of range serve nobody.
    pub fn coverage(&self, allocation: &[u8]) -> Coverage {
        let (mut seen, mut assigned) = ([false; MAX_USERS], [false; MAX_USERS]);
        for (l, &k) in allocation.iter().take(self.segments).enumerate() {
            let k = usize::from(k);
            if k < self.users {
                assigned[k] = true;
                seen[k] |= self.values[k][l] > 0.0;
            }
        }
        let count = |v: [bool; MAX_USERS]| v.iter().filter(|&&s| s).count();
        Coverage { seen: count(seen), assigned: count(assigned) }
    }

    /// The coverage the prior demands of every candidate: the compatibility-greedy
    /// allocation's (every user the room allows with a segment that sees it, and every
    /// user with some segment while L ≥ K).
    pub fn coverage_floor(&self) -> Coverage {
        self.coverage(&self.greedy_allocation()[..self.segments.min(MAX_SEGMENTS)])
    }

    /// `Σ_l C[b_l, l]` for allocation `b` (`b[l]` = user of segment l); indices out of
    /// range contribute 0.
    pub fn allocation_score(&self, allocation: &[u8]) -> f32 {
        allocation
            .iter()
            .take(self.segments)
            .enumerate()
            .map(|(l, &k)| self.values.get(k as usize).map_or(0.0, |row| row[l]))
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Preset;

    #[test]
    fn coverage_counts_seen_and_assigned_users() {
        let mut c =
            CompatMatrix { values: [[0.0; MAX_SEGMENTS]; MAX_USERS], users: 3, segments: 4 };
        // User 0 is seen by every segment, user 1 by segment 3 only, user 2 by nobody.
        c.values[0][..4].copy_from_slice(&[0.9, 0.8, 0.7, 0.6]);
        c.values[1][3] = 0.2;
        let cov = |seen, assigned| Coverage { seen, assigned };
        assert_eq!(c.coverage(&[0, 0, 0, 0]), cov(1, 1));
        assert_eq!(c.coverage(&[0, 1, 0, 1]), cov(2, 2));
        // Segment 0 given user 1 (it cannot see it) does not serve it; out of range: nobody.
        assert_eq!(c.coverage(&[1, 2, 7, 0]), cov(1, 3));
        // Greedy serves both servable users and gives user 2 a segment too.
        let floor = c.coverage_floor();
        assert_eq!(floor, cov(2, 3));
        assert!(c.coverage(&[0, 2, 0, 1]).meets(&floor));
        assert!(!c.coverage(&[0, 1, 0, 1]).meets(&floor), "user 2 has no segment");
        assert!(!c.coverage(&[1, 2, 7, 0]).meets(&floor), "user 1 is not seen");
    }

    #[test]
    fn values_follow_the_formula_and_the_mask() {
        let s = Scenario::preset(Preset::Conference2Ue);
        let user = Vec3::new(2.0, 3.0, 1.5);
        let mut mask = VisibilityMask::all_visible();
        mask.set(0, 3, false);
        let c = CompatMatrix::compute(&s, &[user], &mask);
        assert_eq!((c.users, c.segments), (1, 4));
        assert_eq!(c.values[0][3], 0.0);
        let seg = s.segment(0).unwrap();
        let a = unclamped_tile_angles(&seg.centroid, &s.access_point(), &user, seg.limits.rest_phi)
            .unwrap();
        assert!(seg.limits.contains(a));
        let want = libm::expf(-(user - seg.centroid).norm() / 5.0)
            * a.normal().dot(&seg.limits.rest().normal());
        assert!((c.values[0][0] - want).abs() < 1e-6);
        assert!(c.values[0][0] > 0.0 && c.values[0][0] <= 1.0);
    }

    #[test]
    fn user_behind_the_array_is_incompatible() {
        let s = Scenario::preset(Preset::Conference2Ue);
        // Far east of the east array, behind its plane: needs a normal beyond the servos.
        let c =
            CompatMatrix::compute(&s, &[Vec3::new(7.9, 12.0, 1.5)], &VisibilityMask::all_visible());
        assert_eq!(c.values[0][0], 0.0);
        let nan = CompatMatrix::compute(
            &s,
            &[Vec3::new(f32::NAN, 0.0, 1.5)],
            &VisibilityMask::all_visible(),
        );
        assert!(nan.values[0].iter().all(|&v| v == 0.0));
    }

    #[test]
    fn allocation_score_sums_the_chosen_entries() {
        let mut c =
            CompatMatrix { values: [[0.0; MAX_SEGMENTS]; MAX_USERS], users: 2, segments: 3 };
        c.values[0] = [0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0];
        c.values[1] = [0.4, 0.5, 0.6, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert!((c.allocation_score(&[1, 0, 1]) - (0.4 + 0.2 + 0.6)).abs() < 1e-6);
        assert!((c.allocation_score(&[7, 0]) - 0.2).abs() < 1e-6);
    }

    #[test]
    fn greedy_serves_every_user_then_follows_compatibility() {
        let mut c =
            CompatMatrix { values: [[0.0; MAX_SEGMENTS]; MAX_USERS], users: 2, segments: 4 };
        // User 0 is best everywhere; user 1 still gets its best segment (2).
        c.values[0] = [0.9, 0.8, 0.7, 0.6, 0.0, 0.0, 0.0, 0.0];
        c.values[1] = [0.1, 0.2, 0.5, 0.3, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(&c.greedy_allocation()[..4], &[0, 0, 1, 0]);
        // A segment that sees nobody goes to the user with the fewest segments.
        c.values[0] = [0.9, 0.8, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        c.values[1] = [0.0, 0.7, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let b = c.greedy_allocation();
        assert_eq!(&b[..2], &[0, 1]);
        assert_eq!((b[2], b[3]), (0, 1));
    }

    #[test]
    fn mask_ignores_out_of_range_indices() {
        let mut m = VisibilityMask::none_visible();
        m.set(99, 0, true);
        m.set(0, 99, true);
        m.set(1, 2, true);
        assert!(!m.get(99, 0) && !m.get(0, 99) && m.get(1, 2) && !m.get(1, 1));
    }
}
