//! 3D connected-component labelling (TR-459 §3.2.2).
//!
//! Zone points are joined when they are image neighbours *and* their 3D
//! distance is below τd, so two fingers that touch in the image but lie far
//! apart in depth (the paper's Fig. 4) stay two components.
//!
//! Union-find over the points with a row buffer per zone level: the scan needs
//! only the previous level and the point to the left, so the extra memory is
//! two rows of indices, not a label image.

use heapless::Vec;

use crate::config::MAX_ZONE_WIDTH;
use crate::zone::ZonePoint;

/// Marks "no point in this cell" in the row buffers.
const EMPTY: u16 = u16::MAX;

/// Labels of one frame's points: `labels[i]` is the component of point `i`,
/// numbered 0.. in order of each component's first point.
#[derive(Debug, Clone, Default)]
pub struct Labels<const P: usize> {
    parent: Vec<u16, P>,
    labels: Vec<u16, P>,
    count: u16,
}

impl<const P: usize> Labels<P> {
    /// Empty labels.
    pub const fn new() -> Self {
        Self {
            parent: Vec::new(),
            labels: Vec::new(),
            count: 0,
        }
    }

    /// Component of point `i`.
    pub fn of(&self, i: usize) -> Option<u16> {
        self.labels.get(i).copied()
    }

    /// All labels, in point order.
    pub fn as_slice(&self) -> &[u16] {
        &self.labels
    }

    /// Number of components.
    pub fn count(&self) -> u16 {
        self.count
    }

    fn find(&mut self, mut i: u16) -> u16 {
        // Path halving; parent[i] <= i always holds, so this terminates.
        while let Some(&p) = self.parent.get(usize::from(i)) {
            if p == i {
                break;
            }
            let grand = self.parent.get(usize::from(p)).copied().unwrap_or(p);
            if let Some(slot) = self.parent.get_mut(usize::from(i)) {
                *slot = grand;
            }
            i = p;
        }
        i
    }

    /// Joins the sets of `a` and `b`; the smaller index becomes the root, so
    /// every root is its component's first point.
    fn union(&mut self, a: u16, b: u16) {
        let (ra, rb) = (self.find(a), self.find(b));
        let (root, child) = if ra < rb { (ra, rb) } else { (rb, ra) };
        if let Some(slot) = self.parent.get_mut(usize::from(child)) {
            *slot = root;
        }
    }
}

/// Labels `points` (ordered by level, then column, as [`crate::zone::extract`]
/// writes them) into components. Points are neighbours when their cells touch
/// (8-connectivity in zone coordinates) and they are closer than
/// `max_distance_mm` in 3D.
pub fn label<const P: usize>(points: &[ZonePoint], max_distance_mm: f32, out: &mut Labels<P>) {
    out.parent.clear();
    out.labels.clear();
    out.count = 0;
    let max_d2 = max_distance_mm * max_distance_mm;
    let mut below = [EMPTY; MAX_ZONE_WIDTH];
    let mut current = [EMPTY; MAX_ZONE_WIDTH];
    let mut level = points.first().map_or(0, |p| p.level);
    let mut written: Vec<u16, MAX_ZONE_WIDTH> = Vec::new();
    let mut written_below: Vec<u16, MAX_ZONE_WIDTH> = Vec::new();

    for (i, p) in points.iter().enumerate().take(P.min(usize::from(EMPTY))) {
        let i = i as u16;
        if p.level != level {
            // Move to a new level: `current` becomes `below` (or is cleared when a level was skipped).
            for &c in &written_below {
                if let Some(cell) = below.get_mut(usize::from(c)) {
                    *cell = EMPTY;
                }
            }
            written_below.clear();
            let adjacent = p.level == level.saturating_add(1);
            for &c in &written {
                if let (Some(src), true) = (current.get(usize::from(c)).copied(), adjacent) {
                    if let Some(cell) = below.get_mut(usize::from(c)) {
                        *cell = src;
                    }
                    let _ = written_below.push(c);
                }
                if let Some(cell) = current.get_mut(usize::from(c)) {
                    *cell = EMPTY;
                }
            }
            written.clear();
            level = p.level;
        }
        if out.parent.push(i).is_err() {
            break;
        }
        let col = usize::from(p.col);
        let left = col.checked_sub(1).and_then(|c| current.get(c)).copied();
        let neighbours = [
            left,
            col.checked_sub(1).and_then(|c| below.get(c)).copied(),
            below.get(col).copied(),
            below.get(col + 1).copied(),
        ];
        for j in neighbours.into_iter().flatten().filter(|&j| j != EMPTY) {
            if let Some(q) = points.get(usize::from(j)) {
                if (q.surface - p.surface).norm_squared() < max_d2 {
                    out.union(i, j);
                }
            }
        }
        if let Some(cell) = current.get_mut(col) {
            *cell = i;
            let _ = written.push(p.col);
        }
    }

    // Roots are first points of their components, so one forward pass numbers them.
    for i in 0..out.parent.len() {
        let root = out.find(i as u16);
        let label = if usize::from(root) == i {
            out.count += 1;
            out.count - 1
        } else {
            out.labels.get(usize::from(root)).copied().unwrap_or(0)
        };
        let _ = out.labels.push(label);
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn point(col: u16, level: u16, depth: f32) -> ZonePoint {
        ZonePoint {
            col,
            level,
            row: 100 - level,
            depth_mm: depth,
            surface: Vector3::new(f32::from(col) * 2.0, depth, f32::from(level) * 2.0),
        }
    }

    /// Enough for the 24 × 6 cells of the property test.
    type Points = Vec<ZonePoint, 144>;

    /// In scan order; the tests' (level, col) keys are unique, so an unstable sort is exact.
    fn sorted(mut pts: Points) -> Points {
        pts.sort_unstable_by_key(|p| (p.level, p.col));
        pts
    }

    #[test]
    fn fingers_touching_in_the_image_but_far_in_depth_are_two_blobs() {
        // Paper Fig. 4: columns 0..5 at 1000 mm, columns 5..10 at 1300 mm, adjacent in the image.
        let mut pts = Points::new();
        for level in 0..4 {
            for col in 0..10 {
                pts.push(point(col, level, if col < 5 { 1000.0 } else { 1300.0 }))
                    .unwrap();
            }
        }
        let pts = sorted(pts);
        let mut labels = Labels::<64>::new();
        label(&pts, 15.0, &mut labels);
        assert_eq!(labels.count(), 2);
        // A plain 2D CCL (no depth test) merges them: the paper's failure case.
        label(&pts, f32::INFINITY, &mut labels);
        assert_eq!(labels.count(), 1);
    }

    #[test]
    fn gaps_split_components_and_levels_must_be_adjacent() {
        let pts = sorted(Points::from_array([
            point(0, 0, 1000.0),
            point(2, 0, 1000.0),
            point(0, 2, 1000.0),
            point(1, 1, 1000.0),
        ]));
        let mut labels = Labels::<8>::new();
        label(&pts, 15.0, &mut labels);
        // (0,0) and (2,0) both touch (1,1) diagonally, (0,2) touches (1,1) diagonally.
        assert_eq!(labels.count(), 1);
        let pts = sorted(Points::from_array([
            point(0, 0, 1000.0),
            point(0, 2, 1000.0),
        ]));
        label(&pts, 15.0, &mut labels);
        assert_eq!(labels.count(), 2, "a skipped level does not connect");
    }

    #[test]
    fn capacity_limits_points_without_panicking() {
        let pts = sorted((0..20).map(|c| point(c, 0, 1000.0)).collect());
        let mut labels = Labels::<8>::new();
        label(&pts, 15.0, &mut labels);
        assert_eq!(labels.as_slice().len(), 8);
        assert_eq!(labels.count(), 1);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(128))]
        /// Labels as a partition do not depend on scan order: labelling the
        /// mirrored zone (columns reversed) gives the same components.
        #[test]
        fn labels_do_not_depend_on_scan_order(cells in proptest::collection::btree_set((0u16..24, 0u16..6), 0..100), depths in proptest::collection::vec(900.0f32..1100.0, 144)) {
            let make = |mirror: bool| -> Points {
                sorted(cells.iter().map(|&(c, l)| {
                    let depth = depths[usize::from(c) * 6 + usize::from(l)];
                    let mut p = point(c, l, depth);
                    if mirror { p.col = 23 - c; }
                    p
                }).collect())
            };
            let (a, b) = (make(false), make(true));
            let (mut la, mut lb) = (Labels::<128>::new(), Labels::<128>::new());
            label(&a, 30.0, &mut la);
            label(&b, 30.0, &mut lb);
            proptest::prop_assert_eq!(la.count(), lb.count());
            // Same partition: two cells share a label in one iff they do in the other.
            let key = |p: &ZonePoint, mirror: bool| (if mirror { 23 - p.col } else { p.col }, p.level);
            // For each point of `a`, the index of the same cell in `b`.
            let index_b: Vec<usize, 144> = a.iter().map(|p| b.iter().position(|q| key(q, true) == key(p, false)).unwrap()).collect();
            for (i, &bi) in index_b.iter().enumerate() {
                for (j, &bj) in index_b.iter().enumerate() {
                    proptest::prop_assert_eq!(la.of(i) == la.of(j), lb.of(bi) == lb.of(bj));
                }
            }
        }
    }
}
