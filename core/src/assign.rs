//! Minimum-cost one-to-one assignment of rows to columns (the tracker
//! pairs tracks with detections with it), in fixed memory: an `N × N` cost
//! matrix in, the column of each row out, with nothing but arrays of `N` on
//! the stack.

/// Marks "no row" / "no column" in [`assign`].
const NONE: usize = usize::MAX;

fn at<T: Copy>(a: &[T], i: usize, or: T) -> T {
    a.get(i).copied().unwrap_or(or)
}

fn put<T>(a: &mut [T], i: usize, value: T) {
    if let Some(slot) = a.get_mut(i) {
        *slot = value;
    }
}

/// Minimum-cost perfect assignment on the leading `n × n` block of `cost`
/// (all entries finite): the column of each row, [`NONE`] beyond `n`.
///
/// Shortest augmenting paths with dual potentials (Jonker–Volgenant, as
/// laid out by Crouse, "On implementing 2D rectangular assignment
/// algorithms", 2016): one Dijkstra-like search per row, O(n³) in all.
pub(crate) fn assign<const N: usize>(cost: &[[f32; N]; N], n: usize) -> [usize; N] {
    let n = n.min(N);
    let c = |i: usize, j: usize| {
        cost.get(i)
            .and_then(|r| r.get(j))
            .copied()
            .unwrap_or(f32::INFINITY)
    };
    let (mut u, mut v) = ([0.0f32; N], [0.0f32; N]);
    let (mut col4row, mut row4col, mut path) = ([NONE; N], [NONE; N], [NONE; N]);
    let mut shortest = [f32::INFINITY; N];
    let (mut row_seen, mut col_seen) = ([false; N], [false; N]);
    let mut remaining = [NONE; N];

    for current in 0..n {
        shortest.fill(f32::INFINITY);
        row_seen.fill(false);
        col_seen.fill(false);
        for (it, r) in remaining.iter_mut().take(n).enumerate() {
            *r = n - it - 1;
        }
        let mut left = n;
        let mut min_val = 0.0f32;
        let mut i = current;
        let mut sink = NONE;
        while sink == NONE && left > 0 {
            put(&mut row_seen, i, true);
            let mut index = NONE;
            let mut lowest = f32::INFINITY;
            for it in 0..left {
                let j = at(&remaining, it, NONE);
                let reduced = min_val + c(i, j) - at(&u, i, 0.0) - at(&v, j, 0.0);
                if reduced < at(&shortest, j, f32::INFINITY) {
                    put(&mut path, j, i);
                    put(&mut shortest, j, reduced);
                }
                let s = at(&shortest, j, f32::INFINITY);
                if s < lowest || (s == lowest && at(&row4col, j, NONE) == NONE) {
                    lowest = s;
                    index = it;
                }
            }
            if index == NONE {
                return col4row; // only with non-finite costs
            }
            min_val = lowest;
            let j = at(&remaining, index, NONE);
            put(&mut col_seen, j, true);
            left -= 1;
            let last = at(&remaining, left, NONE);
            put(&mut remaining, index, last);
            match at(&row4col, j, NONE) {
                NONE => sink = j,
                row => i = row,
            }
        }
        if sink == NONE {
            return col4row;
        }

        // Update the dual potentials.
        for (r, (ur, &seen)) in u.iter_mut().zip(row_seen.iter()).enumerate().take(n) {
            if r == current {
                *ur += min_val;
            } else if seen {
                *ur += min_val - at(&shortest, at(&col4row, r, NONE), 0.0);
            }
        }
        for (j, (vj, &seen)) in v.iter_mut().zip(col_seen.iter()).enumerate().take(n) {
            if seen {
                *vj -= min_val - at(&shortest, j, 0.0);
            }
        }

        // Augment along the path back to `current`; at most n steps.
        let mut j = sink;
        for _ in 0..n {
            let r = at(&path, j, NONE);
            put(&mut row4col, j, r);
            let previous = at(&col4row, r, NONE);
            put(&mut col4row, r, j);
            j = previous;
            if r == current {
                break;
            }
        }
    }
    col4row
}

#[cfg(test)]
mod tests {
    use super::*;
    use heapless::index_set::FnvIndexSet;

    #[test]
    fn assign_is_one_to_one_and_optimal() {
        #[rustfmt::skip]
        let cost = [
            [0.36, 0.00, 1.00],
            [0.01, 0.04, 9.00],
            [9.00, 0.05, 9.00],
        ];
        // Greedy takes (0,1) = 0, then (1,0) = 0.01, then (2,2) = 9.
        let cols = assign(&cost, 3);
        assert_eq!(cols, [2, 0, 1]);
        let mut seen = cols;
        seen.sort_unstable();
        assert_eq!(seen, [0, 1, 2]);
    }

    fn brute_force_min(cost: &[[f32; 5]; 5], n: usize) -> f32 {
        fn go(cost: &[[f32; 5]; 5], n: usize, row: usize, used: &mut [bool; 5]) -> f32 {
            if row == n {
                return 0.0;
            }
            let mut best = f32::INFINITY;
            for j in 0..n {
                if used.get(j) == Some(&false) {
                    put(used, j, true);
                    let c = cost
                        .get(row)
                        .and_then(|r| r.get(j))
                        .copied()
                        .unwrap_or(f32::INFINITY);
                    best = best.min(c + go(cost, n, row + 1, used));
                    put(used, j, false);
                }
            }
            best
        }
        go(cost, n, 0, &mut [false; 5])
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

        #[test]
        fn assign_matches_brute_force(
            values in proptest::collection::vec(0.0f32..10.0, 25),
            n in 0usize..=5,
        ) {
            let mut cost = [[0.0f32; 5]; 5];
            for (c, v) in cost.iter_mut().flatten().zip(values.iter()) {
                *c = *v;
            }
            let cols = assign(&cost, n);
            let mut used = FnvIndexSet::<usize, 8>::new();
            let mut total = 0.0;
            for (i, &j) in cols.iter().enumerate().take(n) {
                proptest::prop_assert!(j < n && used.insert(j) == Ok(true), "one to one: {:?}", cols);
                total += cost.get(i).and_then(|r| r.get(j)).copied().unwrap_or(f32::NAN);
            }
            proptest::prop_assert!(cols.iter().skip(n).all(|&j| j == NONE));
            let best = brute_force_min(&cost, n);
            proptest::prop_assert!((total - best).abs() < 1e-3, "{} vs {}", total, best);
        }
    }
}
