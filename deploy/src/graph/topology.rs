//! Start order of the process graph: a topological order of the
//! `depends_on` relation, or the cycle that prevents one.

/// Start order as indices into `depends_on` (process `i` depends on the
/// processes `depends_on[i]`).
///
/// Kahn's algorithm; among processes whose dependencies are all started, the
/// one earliest in the file goes first, so a file already written in a valid
/// order starts exactly in that order.
///
/// On a cycle returns it as `[a, b, …]` meaning a depends on b depends on …
/// depends on a.
pub(crate) fn start_order(depends_on: &[Vec<usize>]) -> Result<Vec<usize>, Vec<usize>> {
    let n = depends_on.len();
    let mut started = vec![false; n];
    let mut order = Vec::with_capacity(n);
    while order.len() < n {
        let next = (0..n).find(|&i| !started[i] && depends_on[i].iter().all(|&d| started[d]));
        match next {
            Some(i) => {
                started[i] = true;
                order.push(i);
            }
            None => return Err(find_cycle(depends_on, &started)),
        }
    }
    Ok(order)
}

/// Every process not yet started has an unstarted dependency, so following
/// such dependencies from any of them must revisit a process: that loop is
/// the cycle.
fn find_cycle(depends_on: &[Vec<usize>], started: &[bool]) -> Vec<usize> {
    let Some(mut current) = (0..depends_on.len()).find(|&i| !started[i]) else {
        return Vec::new();
    };
    let mut path: Vec<usize> = Vec::new();
    loop {
        if let Some(pos) = path.iter().position(|&p| p == current) {
            return path[pos..].to_vec();
        }
        path.push(current);
        match depends_on[current].iter().find(|&&d| !started[d]) {
            Some(&d) => current = d,
            None => return path,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_respects_every_dependency_and_keeps_file_order_otherwise() {
        // 0 depends on 2, 1 on nothing, 2 on 1, 3 on nothing.
        let deps = vec![vec![2], vec![], vec![1], vec![]];
        let order = start_order(&deps).unwrap();
        assert_eq!(order, vec![1, 2, 0, 3]);
        for (i, d) in deps.iter().enumerate() {
            let pos_i = order.iter().position(|&x| x == i).unwrap();
            for &dep in d {
                assert!(order.iter().position(|&x| x == dep).unwrap() < pos_i);
            }
        }
    }

    #[test]
    fn cycle_is_named_in_dependency_direction() {
        // 0 -> 1 -> 2 -> 0, 3 depends on the cycle.
        let deps = vec![vec![1], vec![2], vec![0], vec![0]];
        assert_eq!(start_order(&deps).unwrap_err(), vec![0, 1, 2]);
    }

    #[test]
    fn self_dependency_is_a_cycle_of_one() {
        let deps = vec![vec![], vec![1]];
        assert_eq!(start_order(&deps).unwrap_err(), vec![1]);
    }
}
