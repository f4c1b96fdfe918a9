//! Sum tree for proportional prioritized replay (Schaul et al. 2016, Appendix B.2.1): leaves hold
//! priorities, every inner node the sum of its children, so setting a priority and finding the
//! leaf where a cumulative mass falls are both O(log n). Parents are recomputed from their
//! children on every update (not adjusted by deltas), so float error never accumulates.

/// A binary sum tree over `capacity` priorities.
#[derive(Debug, Clone)]
pub struct SumTree {
    /// Leaves in `[leaves, 2·leaves)`, root at 1; index 0 unused.
    nodes: Vec<f64>,
    leaves: usize,
    capacity: usize,
}

impl SumTree {
    /// A tree of `capacity` zero priorities.
    pub fn new(capacity: usize) -> SumTree {
        let leaves = capacity.max(1).next_power_of_two();
        SumTree { nodes: vec![0.0; 2 * leaves], leaves, capacity }
    }

    /// The number of leaves in use (the replay's capacity).
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Sum of all priorities.
    pub fn total(&self) -> f64 {
        self.nodes[1]
    }

    /// The priority at leaf `index`.
    pub fn get(&self, index: usize) -> f64 {
        self.nodes[self.leaves + index]
    }

    /// Sets leaf `index` to `priority` (finite, ≥ 0) and updates its ancestors.
    pub fn set(&mut self, index: usize, priority: f64) {
        assert!(index < self.capacity, "sum-tree index {index} out of capacity {}", self.capacity);
        assert!(priority.is_finite() && priority >= 0.0, "priority must be finite and ≥ 0, got {priority}");
        let mut node = self.leaves + index;
        self.nodes[node] = priority;
        while node > 1 {
            node /= 2;
            self.nodes[node] = self.nodes[2 * node] + self.nodes[2 * node + 1];
        }
    }

    /// The leaf whose cumulative range [Σ_{j<i} p_j, Σ_{j≤i} p_j) contains `mass`, clamped to
    /// [0, total). Never returns a zero-priority leaf while the total is positive: where rounding
    /// would step into an empty subtree, the descent takes the other child.
    pub fn find(&self, mass: f64) -> usize {
        let mut mass = mass.clamp(0.0, self.total());
        let mut node = 1;
        while node < self.leaves {
            let (left, right) = (2 * node, 2 * node + 1);
            if (mass < self.nodes[left] || self.nodes[right] <= 0.0) && self.nodes[left] > 0.0 {
                node = left;
            } else {
                mass = (mass - self.nodes[left]).max(0.0);
                node = right;
            }
        }
        (node - self.leaves).min(self.capacity - 1)
    }

    /// All leaf priorities, in order (for saving).
    pub fn priorities(&self) -> &[f64] {
        &self.nodes[self.leaves..self.leaves + self.capacity]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn find_walks_the_cumulative_ranges() {
        let mut t = SumTree::new(5);
        for (i, p) in [1.0, 0.0, 2.0, 3.0, 4.0].into_iter().enumerate() {
            t.set(i, p);
        }
        assert_eq!(t.total(), 10.0);
        assert_eq!(t.find(0.0), 0);
        assert_eq!(t.find(0.999), 0);
        assert_eq!(t.find(1.0), 2, "the zero-priority leaf 1 is never found");
        assert_eq!(t.find(2.999), 2);
        assert_eq!(t.find(3.0), 3);
        assert_eq!(t.find(6.0), 4);
        assert_eq!(t.find(10.0), 4, "the total itself clamps into the last leaf");
        assert_eq!(t.find(1e9), 4);
    }

    #[test]
    fn sampling_frequency_tracks_priority() {
        let priorities = [0.5, 4.0, 1.0, 0.0, 2.5, 2.0];
        let mut t = SumTree::new(priorities.len());
        for (i, &p) in priorities.iter().enumerate() {
            t.set(i, p);
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let draws = 200_000;
        let mut counts = [0usize; 6];
        for _ in 0..draws {
            counts[t.find(rng.gen::<f64>() * t.total())] += 1;
        }
        for (i, &p) in priorities.iter().enumerate() {
            let expected = p / t.total();
            let observed = counts[i] as f64 / draws as f64;
            // 5 standard errors of a binomial proportion.
            let tolerance = 5.0 * (expected * (1.0 - expected) / draws as f64).sqrt() + 1e-9;
            assert!((observed - expected).abs() <= tolerance, "leaf {i}: {observed} vs {expected}");
        }
    }

    proptest! {
        #[test]
        fn the_root_is_the_sum_of_the_leaves(
            capacity in 1usize..200,
            updates in proptest::collection::vec((0usize..200, 0.0f64..100.0), 1..400),
        ) {
            let mut t = SumTree::new(capacity);
            let mut leaves = vec![0.0; capacity];
            for (i, p) in updates {
                let i = i % capacity;
                t.set(i, p);
                leaves[i] = p;
                let sum: f64 = leaves.iter().sum();
                prop_assert!((t.total() - sum).abs() <= 1e-9 * sum.max(1.0));
            }
            prop_assert_eq!(t.priorities(), &leaves[..]);
        }

        #[test]
        fn find_returns_a_leaf_with_positive_priority(
            priorities in proptest::collection::vec(prop_oneof![Just(0.0), 0.001f64..10.0], 1..64),
            u in 0.0f64..=1.0,
        ) {
            let mut t = SumTree::new(priorities.len());
            for (i, &p) in priorities.iter().enumerate() {
                t.set(i, p);
            }
            prop_assume!(t.total() > 0.0);
            let i = t.find(u * t.total());
            prop_assert!(priorities[i] > 0.0);
        }
    }
}
