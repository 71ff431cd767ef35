//! The assignment problem, solved exactly (Hungarian method, shortest augmenting paths with
//! potentials, O(n² m)).

/// Minimum-cost assignment of the rows of `cost` (n rows × m columns, any shape) to distinct
/// columns. Returns, for each row, its column, or `None` for the rows left over when n > m.
/// Every cost must be finite; callers encode "not allowed" as a large finite cost and drop
/// such pairs afterwards.
pub fn solve_assignment(cost: &[Vec<f64>]) -> Vec<Option<usize>> {
    let n = cost.len();
    let m = cost.first().map_or(0, |r| r.len());
    if n == 0 || m == 0 {
        return vec![None; n];
    }
    if n > m {
        // Solve the transpose (rows ≤ columns) and read it back.
        let t: Vec<Vec<f64>> = (0..m)
            .map(|j| (0..n).map(|i| cost[i][j]).collect())
            .collect();
        let cols = solve_assignment(&t);
        let mut out = vec![None; n];
        for (j, i) in cols.iter().enumerate() {
            if let Some(i) = *i {
                out[i] = Some(j);
            }
        }
        return out;
    }
    // 1-based arrays; index 0 is the virtual start column.
    let mut u = vec![0.0f64; n + 1];
    let mut v = vec![0.0f64; m + 1];
    let mut p = vec![0usize; m + 1]; // p[j]: row assigned to column j
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0usize;
        let mut minv = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0usize;
            for j in 1..=m {
                if !used[j] {
                    let cur = cost[i0 - 1][j - 1] - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            if j1 == 0 {
                // Only non-finite costs left: cannot happen with finite input; stop safely.
                break;
            }
            for j in 0..=m {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut out = vec![None; n];
    for j in 1..=m {
        if p[j] != 0 {
            out[p[j] - 1] = Some(j - 1);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute_force(cost: &[Vec<f64>]) -> f64 {
        // Best total over all ways of making exactly min(n, m) distinct pairs.
        fn rec(cost: &[Vec<f64>], row: usize, used: &mut [bool], assigned: usize) -> f64 {
            let want = cost.len().min(used.len());
            if row == cost.len() {
                return if assigned == want { 0.0 } else { f64::INFINITY };
            }
            let mut best = rec(cost, row + 1, used, assigned);
            for j in 0..used.len() {
                if !used[j] {
                    used[j] = true;
                    best = best.min(cost[row][j] + rec(cost, row + 1, used, assigned + 1));
                    used[j] = false;
                }
            }
            best
        }
        rec(cost, 0, &mut vec![false; cost[0].len()], 0)
    }

    fn total(cost: &[Vec<f64>], a: &[Option<usize>]) -> f64 {
        a.iter()
            .enumerate()
            .filter_map(|(i, j)| j.map(|j| cost[i][j]))
            .sum()
    }

    #[test]
    fn a_known_case() {
        let cost = vec![
            vec![4.0, 1.0, 3.0],
            vec![2.0, 0.0, 5.0],
            vec![3.0, 2.0, 2.0],
        ];
        let a = solve_assignment(&cost);
        assert_eq!(a, vec![Some(1), Some(0), Some(2)]);
        assert_eq!(total(&cost, &a), 5.0);
        assert_eq!(solve_assignment(&[]), Vec::<Option<usize>>::new());
    }

    proptest! {
        #[test]
        fn optimal_and_one_to_one_for_any_shape(
            n in 1usize..5, m in 1usize..5, seed in proptest::collection::vec(0.0f64..100.0, 25)
        ) {
            let cost: Vec<Vec<f64>> = (0..n).map(|i| (0..m).map(|j| seed[i * 5 + j]).collect()).collect();
            let a = solve_assignment(&cost);
            let cols: Vec<usize> = a.iter().flatten().copied().collect();
            let mut dedup = cols.clone();
            dedup.sort_unstable();
            dedup.dedup();
            prop_assert_eq!(dedup.len(), cols.len());
            prop_assert_eq!(cols.len(), n.min(m));
            prop_assert!((total(&cost, &a) - brute_force(&cost)).abs() < 1e-9);
        }
    }
}
