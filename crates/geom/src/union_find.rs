//! Disjoint sets over `0..n` (union-find), for connected components of
//! meshes and pixel graphs.

/// Disjoint sets of the elements `0..n`, with path halving and union by
/// size: near-constant time per operation.
///
/// ```
/// use relief_geom::UnionFind;
/// let mut sets = UnionFind::new(5);
/// assert!(sets.union(0, 3));
/// assert!(sets.union(3, 4));
/// assert!(!sets.union(0, 4)); // already joined
/// assert_eq!(sets.labels(), (vec![0, 1, 2, 0, 0], 3));
/// ```
#[derive(Clone, Debug)]
pub struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    /// `n` singleton sets.
    ///
    /// # Panics
    /// If `n` exceeds `u32::MAX` (elements are `u32`).
    pub fn new(n: usize) -> Self {
        assert!(u32::try_from(n).is_ok(), "{n} elements do not fit u32");
        Self {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
        }
    }

    /// The number of elements.
    pub fn len(&self) -> usize {
        self.parent.len()
    }

    /// No elements.
    pub fn is_empty(&self) -> bool {
        self.parent.is_empty()
    }

    /// The representative of `x`'s set (halving the path to it).
    ///
    /// # Panics
    /// If `x` is not below [`UnionFind::len`].
    pub fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let grand = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = grand;
            x = grand;
        }
        x
    }

    /// Joins the sets of `a` and `b` (the larger one's representative
    /// stays, `a`'s on a tie); true when they were different.
    ///
    /// # Panics
    /// As [`UnionFind::find`].
    pub fn union(&mut self, a: u32, b: u32) -> bool {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        if self.size[ra as usize] < self.size[rb as usize] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb as usize] = ra;
        self.size[ra as usize] += self.size[rb as usize];
        true
    }

    /// The number of elements in `x`'s set.
    ///
    /// # Panics
    /// As [`UnionFind::find`].
    pub fn set_size(&mut self, x: u32) -> usize {
        let r = self.find(x);
        self.size[r as usize] as usize
    }

    /// Dense labels `0..count` per element, numbered in order of each set's
    /// first element, and `count`.
    pub fn labels(&mut self) -> (Vec<u32>, usize) {
        let n = self.parent.len();
        let mut root_label = vec![u32::MAX; n];
        let mut labels = vec![0u32; n];
        let mut count = 0u32;
        for (i, label) in labels.iter_mut().enumerate() {
            let r = self.find(i as u32) as usize;
            if root_label[r] == u32::MAX {
                root_label[r] = count;
                count += 1;
            }
            *label = root_label[r];
        }
        (labels, count as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SplitMix64;

    #[test]
    fn labels_sets_in_order_of_first_element() {
        let mut uf = UnionFind::new(6);
        assert!(uf.union(0, 2));
        assert!(uf.union(4, 2));
        assert!(!uf.union(0, 4));
        assert!(uf.union(1, 5));
        assert_eq!(uf.labels(), (vec![0, 1, 0, 2, 0, 1], 3));
        assert_eq!((uf.set_size(4), uf.set_size(5), uf.set_size(3)), (3, 2, 1));
        assert_eq!(UnionFind::new(0).labels(), (vec![], 0));
        assert!(UnionFind::new(0).is_empty());
    }

    #[test]
    fn the_larger_set_keeps_its_representative() {
        let mut uf = UnionFind::new(4);
        uf.union(1, 2);
        uf.union(1, 3);
        let big = uf.find(1);
        // {0} joins {1, 2, 3}: the representative stays, whichever side.
        uf.union(0, 3);
        assert_eq!(uf.find(0), big);
        // On a tie, `a`'s representative stays.
        let mut tie = UnionFind::new(2);
        tie.union(1, 0);
        assert_eq!(tie.find(0), 1);
    }

    #[test]
    fn agrees_with_a_naive_relabelling_on_random_unions() {
        // The naive reference: a label per element, relabelled wholesale on
        // each union.
        let mut rng = SplitMix64::new(19);
        for n in [1usize, 2, 7, 50, 300] {
            let mut uf = UnionFind::new(n);
            let mut naive: Vec<usize> = (0..n).collect();
            for _ in 0..n {
                let a = (rng.next_u64() % n as u64) as u32;
                let b = (rng.next_u64() % n as u64) as u32;
                let (la, lb) = (naive[a as usize], naive[b as usize]);
                assert_eq!(uf.union(a, b), la != lb);
                naive.iter_mut().filter(|l| **l == lb).for_each(|l| *l = la);
            }
            let (labels, count) = uf.labels();
            let mut distinct = naive.clone();
            distinct.sort_unstable();
            distinct.dedup();
            assert_eq!(count, distinct.len());
            for i in 0..n {
                for j in 0..n {
                    assert_eq!(labels[i] == labels[j], naive[i] == naive[j]);
                }
                assert_eq!(
                    uf.set_size(i as u32),
                    naive.iter().filter(|&&l| l == naive[i]).count()
                );
            }
            // Labels are numbered by first element.
            let mut next = 0;
            for &l in &labels {
                assert!(l <= next);
                next = next.max(l + 1);
            }
        }
    }
}
