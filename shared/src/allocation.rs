//! Allocations (which user each segment serves) and the candidate set every decision
//! maker scores — the device's allocator, the trainer and the simulator's oracle — so
//! they all search the same allocations in the same order.
//!
//! When K^L ≤ [`MAX_ENUMERATED_ALLOCATIONS`] the candidates are every allocation, in
//! increasing index `Σ_l b_l K^l` (segment 0 the fastest digit). Otherwise they are a
//! base allocation followed by every change of exactly one segment (segment ascending,
//! then user ascending).

use crate::limits::MAX_SEGMENTS;
pub use crate::nets::MAX_ENUMERATED_ALLOCATIONS;

/// `b[l]` is the user segment l serves; entries past L are 0.
pub type Allocation = [u8; MAX_SEGMENTS];

/// K^L when it is at most [`MAX_ENUMERATED_ALLOCATIONS`], else `None`.
pub fn enumerable_count(users: usize, segments: usize) -> Option<usize> {
    (0..segments.min(MAX_SEGMENTS)).try_fold(1usize, |total, _| {
        total.checked_mul(users.max(1)).filter(|&t| t <= MAX_ENUMERATED_ALLOCATIONS)
    })
}

/// The allocation with index `index` (`Σ_l b_l K^l`).
pub fn allocation_from_index(index: usize, users: usize, segments: usize) -> Allocation {
    let k = users.max(1);
    let mut b = [0u8; MAX_SEGMENTS];
    let mut rest = index;
    for bl in b.iter_mut().take(segments) {
        *bl = (rest % k) as u8;
        rest /= k;
    }
    b
}

/// Index of the largest value: the first on ties, NaN never wins (index 0 when nothing
/// beats −∞).
pub fn argmax_first(values: &[f32]) -> usize {
    let mut best = (0, f32::NEG_INFINITY);
    for (i, &x) in values.iter().enumerate() {
        if x > best.1 {
            best = (i, x);
        }
    }
    best.0
}

/// The proposal's mode: segment l serves the user with the largest logit of its row
/// (`rows[l]` over the K users, [`argmax_first`]); segments past the rows serve user 0.
pub fn proposal_mode<'a>(rows: impl IntoIterator<Item = &'a [f32]>) -> Allocation {
    let mut b = [0u8; MAX_SEGMENTS];
    for (bl, row) in b.iter_mut().zip(rows) {
        *bl = argmax_first(row) as u8;
    }
    b
}

/// The running choice of a decision over candidates scored in order: the best score
/// among the candidates the compatibility prior admits (its coverage rule,
/// `CompatMatrix::coverage_floor`), or among all of them when it admits none. Ties and
/// NaN scores keep the earlier candidate. One definition for the device and the trainer;
/// `T` is what identifies a candidate (the allocation itself, or its index in a list).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BestCandidate<T> {
    admitted: Option<(T, f32)>,
    any: Option<(T, f32)>,
}

impl<T: Copy> BestCandidate<T> {
    /// No candidate yet.
    pub const fn new() -> Self {
        Self { admitted: None, any: None }
    }

    /// `candidate` with `score`, admitted by the prior or not.
    pub fn consider(&mut self, candidate: T, score: f32, admitted: bool) {
        let better = |best: &Option<(T, f32)>| best.as_ref().is_none_or(|(_, s)| score > *s);
        if score.is_nan() {
            return;
        }
        if better(&self.any) {
            self.any = Some((candidate, score));
        }
        if admitted && better(&self.admitted) {
            self.admitted = Some((candidate, score));
        }
    }

    /// The chosen candidate (`None` when every score was NaN or none was given).
    pub fn best(&self) -> Option<T> {
        self.admitted.or(self.any).map(|(c, _)| c)
    }
}

impl<T: Copy> Default for BestCandidate<T> {
    fn default() -> Self {
        Self::new()
    }
}

/// The candidate allocations (module docs); `base` is used only when K^L is too large
/// to enumerate.
#[derive(Clone, Debug)]
pub struct Candidates {
    users: usize,
    segments: usize,
    base: Allocation,
    enumerated: Option<usize>,
    next: usize,
}

impl Candidates {
    /// The candidates for K = `users`, L = `segments` (capped at [`MAX_SEGMENTS`]).
    pub fn new(users: usize, segments: usize, base: Allocation) -> Self {
        let segments = segments.min(MAX_SEGMENTS);
        Self {
            users: users.max(1),
            segments,
            base,
            enumerated: enumerable_count(users, segments),
            next: 0,
        }
    }
}

impl Iterator for Candidates {
    type Item = Allocation;

    fn next(&mut self) -> Option<Allocation> {
        if let Some(total) = self.enumerated {
            let i = self.next;
            self.next += 1;
            return (i < total).then(|| allocation_from_index(i, self.users, self.segments));
        }
        // 0 is the base; then candidate 1 + l·K + k changes segment l to user k, skipping
        // the base's own user.
        loop {
            let i = self.next;
            self.next += 1;
            if i == 0 {
                return Some(self.base);
            }
            let (l, k) = ((i - 1) / self.users, (i - 1) % self.users);
            if l >= self.segments {
                return None;
            }
            if usize::from(self.base[l]) != k {
                let mut b = self.base;
                b[l] = k as u8;
                return Some(b);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn argmax_keeps_the_first_best_and_nan_never_wins() {
        assert_eq!(argmax_first(&[1.0, 3.0, 3.0]), 1);
        assert_eq!(argmax_first(&[f32::NAN, 0.5, f32::NAN]), 1);
        assert_eq!(argmax_first(&[f32::NAN, f32::NEG_INFINITY]), 0);
        let rows: [&[f32]; 3] = [&[0.0, 2.0], &[f32::NAN, -1.0], &[5.0, 5.0]];
        assert_eq!(proposal_mode(rows)[..4], [1, 1, 0, 0]);
    }

    #[test]
    fn best_candidate_prefers_admitted_then_any_ties_keep_the_first() {
        let mut b = BestCandidate::new();
        assert_eq!(b.best(), None);
        b.consider(0, 5.0, false);
        b.consider(1, 1.0, true);
        b.consider(2, 1.0, true);
        b.consider(3, f32::NAN, true);
        assert_eq!(b.best(), Some(1), "the best admitted, not the best overall");
        let mut b = BestCandidate::new();
        b.consider(0, 2.0, false);
        b.consider(1, 3.0, false);
        b.consider(2, 3.0, false);
        assert_eq!(b.best(), Some(1), "nothing admitted: the best of all, first on ties");
        let mut b = BestCandidate::new();
        b.consider(7, f32::NAN, true);
        assert_eq!(b.best(), None, "NaN never wins");
    }

    #[test]
    fn small_problems_enumerate_everything_in_index_order() {
        let all: heapless::Vec<Allocation, 16> = Candidates::new(2, 4, [0; MAX_SEGMENTS]).collect();
        assert_eq!(all.len(), 16);
        assert_eq!(&all[1][..4], &[1, 0, 0, 0]);
        assert_eq!(&all[2][..4], &[0, 1, 0, 0]);
        assert_eq!(&all[15][..4], &[1, 1, 1, 1]);
        assert_eq!(enumerable_count(4, 4), Some(256));
        assert_eq!(enumerable_count(3, 6), None);
    }

    #[test]
    fn large_problems_take_the_base_and_its_single_changes() {
        let base: Allocation = [0, 1, 2, 0, 1, 2, 0, 0];
        let c: heapless::Vec<Allocation, 64> = Candidates::new(3, 6, base).collect();
        // The base, then 6 segments × 2 other users.
        assert_eq!(c.len(), 1 + 6 * 2);
        assert_eq!(c[0], base);
        assert_eq!(&c[1][..6], &[1, 1, 2, 0, 1, 2]);
        assert_eq!(&c[2][..6], &[2, 1, 2, 0, 1, 2]);
        assert!(c.iter().skip(1).all(|b| b.iter().zip(&base).filter(|(x, y)| x != y).count() == 1));
    }
}
