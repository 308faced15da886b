//! `dem` mode's candidate pairs: every pair of spheres closer than the skin, found at each
//! refresh by rapier's broad-phase algorithm (parry's bounding-volume tree, the structure
//! rapier's `BroadPhaseBvh` is built on, over each sphere's box loosened by half the skin,
//! traversed against itself), then tested exactly. The tree is refitted from one refresh to
//! the next, as rapier's broad phase refits it from one step to the next.
//!
//! The list lives in flat arrays in (i, j) order, each particle's pairs as i one block, so the
//! force pass can cut it into domains of consecutive particles with their blocks and sum each
//! particle's forces in exactly the order a serial loop over the list would: the result does
//! not depend on the thread count.
//!
//! rapier's own `CollisionPipeline` did this job before: its narrow phase builds a contact
//! manifold and graph edge per pair, which cost 150-230 ms per refresh of the 7601 bed and
//! kept ~37 B per sphere more memory after every call; the tree alone costs a few ms.

use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy, BvhWorkspace};
use rapier3d_f64::math::Vector;

/// The candidate pair list with its tangential histories, and each particle's block of pairs.
///
/// In a list sorted by (i, j), particle k's pairs where it is the higher index j all come
/// before those where it is i (their i is below k), and those where it is i are one block.
/// A serial loop over the list therefore adds to particle k first its pairs as j, in list
/// order, then its block: the force pass's domains add them in that order too.
#[derive(Debug, Clone, Default)]
pub(super) struct PairList {
    /// Lower particle index of each pair; sorted with `j` as (i, j).
    pub i: Vec<u32>,
    /// Higher particle index of each pair.
    pub j: Vec<u32>,
    /// Tangential history u_t of each pair (zero while not touching), d0.
    pub shear: Vec<Vector>,
    /// Whether each pair may hold a history: it touched at its last evaluation, or came with a
    /// nonzero one. Only such a pair has one to forget when it is found apart, so the pair
    /// pass reads this byte, not the history, for the two-thirds of candidates that are apart.
    pub live: Vec<bool>,
    /// Particle k's pairs as i are `block[k]..block[k + 1]`.
    block: Vec<u32>,
    /// The force pass's work on the particles before k, in units of a candidate's distance
    /// test ([`WORK_OF_TOUCHING`], [`WORK_OF_PARTICLE`]), by the histories at the refresh.
    work: Vec<u64>,
}

/// What the force pass costs for a touching pair beyond its distance test, and for a particle
/// (weight, boundaries, kick), in distance tests. A profile of the 7601 bed on one thread puts
/// 34% of the step in 44.8k distance tests, 38% in the law of 16.4k touching pairs and 17% in
/// the particles' own work, which gives about 3 for each. But the vibrated bed's compacted
/// bottom holds more touching pairs per candidate than its dilated top: with 3 for a touching
/// pair, the bottom domain of two took 11-23% longer than the top one (each domain's task
/// timed over 3000 steps, three runs); with 8, -3% to +6%.
const WORK_OF_TOUCHING: u64 = 8;
const WORK_OF_PARTICLE: u64 = 3;

impl PairList {
    /// A list of these pairs (sorted, each once) with their histories, for `particles` spheres.
    pub fn from_histories(pairs: &[(u32, u32, Vector)], particles: usize) -> PairList {
        let mut list = PairList {
            i: pairs.iter().map(|p| p.0).collect(),
            j: pairs.iter().map(|p| p.1).collect(),
            shear: pairs.iter().map(|p| p.2).collect(),
            ..PairList::default()
        };
        list.mark_live();
        list.index_particles(particles);
        list
    }

    pub fn len(&self) -> usize {
        self.i.len()
    }

    /// Replaces the list by `found` (sorted pair keys, each once: [`pair_key`]), keeping the
    /// history of every pair that stays a candidate.
    ///
    /// Only the pairs that may hold a history (a third of the list) carry one over: they are
    /// set aside and the old histories dropped before the new ones are allocated, so the two
    /// lists' histories never coexist whole (at 120k spheres that was 17 MB of the refresh's
    /// peak).
    pub fn replace(&mut self, found: Vec<u64>, particles: usize) {
        let carried: Vec<(u64, Vector)> = (self.i.iter().zip(&self.j))
            .zip(self.shear.iter().zip(&self.live))
            .filter(|(_, (_, &live))| live)
            .map(|((&i, &j), (&u, _))| (pair_key(i, j), u))
            .collect();
        self.shear = Vec::new();
        let mut shear = Vec::with_capacity(found.len());
        let mut carried = carried.into_iter().peekable();
        for &key in &found {
            while carried.next_if(|&(old, _)| old < key).is_some() {}
            let kept = carried.next_if(|&(old, _)| old == key);
            shear.push(kept.map_or(Vector::ZERO, |(_, u)| u));
        }
        self.i.clear();
        self.i.extend(found.iter().map(|&key| (key >> 32) as u32));
        self.j.clear();
        self.j.extend(found.iter().map(|&key| key as u32));
        self.shear = shear;
        self.mark_live();
        self.index_particles(particles);
    }

    fn mark_live(&mut self) {
        self.live.clear();
        self.live
            .extend(self.shear.iter().map(|&u| u != Vector::ZERO));
    }

    /// Builds each particle's block (counts, then their running sum), and the running work.
    fn index_particles(&mut self, particles: usize) {
        let mut block = vec![0u32; particles + 1];
        let mut work = vec![0u64; particles + 1];
        for (&i, &live) in self.i.iter().zip(&self.live) {
            block[i as usize + 1] += 1;
            work[i as usize + 1] += 1 + WORK_OF_TOUCHING * u64::from(live);
        }
        for k in 0..particles {
            block[k + 1] += block[k];
            work[k + 1] += work[k] + WORK_OF_PARTICLE;
        }
        self.block = block;
        self.work = work;
    }

    /// The pairs whose i is one of the particles `first..end` (a range of the list).
    pub fn blocks_of(&self, first: usize, end: usize) -> std::ops::Range<usize> {
        self.block[first] as usize..self.block[end] as usize
    }

    /// The particles `0..particles` cut into `parts` consecutive ranges with about the same
    /// work each (pairs, touching pairs and particles), every range but the last a whole
    /// number of `align`s long (some may be empty).
    pub fn split(
        &self,
        particles: usize,
        parts: usize,
        align: usize,
    ) -> Vec<std::ops::Range<usize>> {
        // The first particle of each domain after the first: where the running work reaches
        // its share, to the nearest multiple of `align` (rising with d, so the ranges tile
        // 0..particles in order).
        let work = &self.work[..=particles];
        let cuts: Vec<usize> = std::iter::once(0)
            .chain((1..parts).map(|d| {
                let target = work[particles] * d as u64 / parts as u64;
                let cut = work.partition_point(|&w| w < target);
                ((cut + align / 2) / align * align).min(particles)
            }))
            .chain(std::iter::once(particles))
            .collect();
        cuts.windows(2).map(|w| w[0]..w[1]).collect()
    }

    /// (i, j, u_t) of every pair, in list order (the checkpoint's form).
    pub fn histories(&self) -> Vec<(u32, u32, Vector)> {
        (0..self.len())
            .map(|p| (self.i[p], self.j[p], self.shear[p]))
            .collect()
    }
}

/// Refreshes a kept tree is refitted for before it is built afresh: a vibrated bed convects
/// over a run, and a refitted tree's boxes loosen as its leaves drift apart.
const REFITS_PER_BUILD: u32 = 25;

/// The tree over the spheres' loosened boxes, kept from one refresh to the next.
#[derive(Default)]
pub(super) struct PairFinder {
    tree: Option<Bvh>,
    /// Refits since the tree was built.
    refits: u32,
    workspace: BvhWorkspace,
}

impl PairFinder {
    /// Forgets the tree (its leaves are particle indices, which a removal renumbers).
    pub fn forget(&mut self) {
        self.tree = None;
    }

    /// The spheres whose boxes of the last [`PairFinder::find`] (each loosened by half its
    /// skin) meet `aabb`, sorted: a body's candidates, from the pairs' own tree.
    pub fn spheres_meeting(&self, aabb: &Aabb) -> Vec<u32> {
        let mut found: Vec<u32> = (self.tree.iter())
            .flat_map(|tree| tree.intersect_aabb(aabb))
            .collect();
        found.sort_unstable();
        found
    }

    /// Every pair (i < j) whose gap a_i + a_j - |x_i - x_j| is above -`skin`, sorted.
    ///
    /// The tree of the last refresh is refitted in place to the new boxes, as rapier's
    /// `BroadPhaseBvh` refits its tree each step (a tenth of a fresh build's cost; the spheres
    /// move less than the skin between refreshes), and built afresh every
    /// [`REFITS_PER_BUILD`] refreshes. Any tree gives the same sorted list. (parry's parallel
    /// traversal saved 20-25 ms of a 120k refresh on two threads, and held its 1.2 million
    /// box pairs at once; not kept.) `expected` is about how many there will be (the last
    /// refresh's count), so the list is allocated once, not grown by doubling and copying.
    /// Each pair comes as its [`pair_key`].
    pub fn find(
        &mut self,
        position: &[Vector],
        radius: &[f64],
        skin: f64,
        expected: usize,
    ) -> Vec<u64> {
        let loosen = Vector::splat(skin / 2.0);
        let boxes = position.iter().zip(radius).map(|(&x, &a)| {
            let half = Vector::splat(a) + loosen;
            Aabb::new(x - half, x + half)
        });
        let tree = match &mut self.tree {
            Some(tree)
                if tree.leaf_count() as usize == position.len()
                    && self.refits < REFITS_PER_BUILD =>
            {
                for (i, aabb) in boxes.enumerate() {
                    tree.insert_or_update_partially(aabb, i as u32, 0.0);
                }
                tree.refit_without_opt();
                self.refits += 1;
                tree
            }
            kept => {
                self.refits = 0;
                kept.insert(Bvh::from_iter(BvhBuildStrategy::Binned, boxes.enumerate()))
            }
        };
        let keys = Vec::with_capacity(expected + expected / 16);
        close_pairs(tree, position, radius, skin, &mut self.workspace, keys)
    }
}

/// The pairs of `tree`'s leaves closer than `skin`, as sorted keys.
fn close_pairs(
    tree: &Bvh,
    position: &[Vector],
    radius: &[f64],
    skin: f64,
    workspace: &mut BvhWorkspace,
    mut keys: Vec<u64>,
) -> Vec<u64> {
    tree.traverse_bvtt_single_tree::<false>(workspace, &mut |a, b| {
        let (i, j) = (a.min(b), a.max(b));
        let reach = radius[i as usize] + radius[j as usize] + skin;
        if (position[i as usize] - position[j as usize]).length_squared() < reach * reach {
            keys.push(pair_key(i, j));
        }
    });
    keys.sort_unstable();
    keys
}

/// Pair (i, j), i < j, as one number that sorts as (i, j) does: a u64 sorts faster than a
/// tuple, and takes the list's 8 bytes a pair once, not again as tuples.
pub(super) fn pair_key(i: u32, j: u32) -> u64 {
    u64::from(i) << 32 | u64::from(j)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A refresh keeps the history of every pair that stays a candidate, starts the new ones
    /// at zero and drops those that left, against a brute-force lookup in the old list: the
    /// histories carried over are only those of pairs that may hold one, which must be all
    /// the nonzero ones.
    #[test]
    fn a_refresh_keeps_exactly_the_histories_of_the_pairs_that_stay() {
        let particles = 300;
        let history = |i: u32, j: u32| Vector::new(f64::from(i), f64::from(j), 0.5);
        // Every third pair touches (a history); the rest are apart (none).
        let old: Vec<(u32, u32, Vector)> = (0..particles as u32 - 5)
            .flat_map(|i| (1..=4).map(move |d| (i, i + d)))
            .enumerate()
            .map(|(k, (i, j))| {
                (
                    i,
                    j,
                    if k % 3 == 0 {
                        history(i, j)
                    } else {
                        Vector::ZERO
                    },
                )
            })
            .collect();
        let mut list = PairList::from_histories(&old, particles);
        // The new list: some old pairs gone (d = 4 at even i), new ones (d = 5), in order.
        let found: Vec<u64> = (0..particles as u32 - 5)
            .flat_map(|i| (1..=5).map(move |d| (i, i + d)))
            .filter(|&(i, j)| !(j - i == 4 && i % 2 == 0))
            .map(|(i, j)| pair_key(i, j))
            .collect();
        list.replace(found.clone(), particles);
        assert_eq!(list.len(), found.len());
        for k in 0..list.len() {
            let (i, j) = (list.i[k], list.j[k]);
            assert_eq!(pair_key(i, j), found[k]);
            let before = old
                .iter()
                .find(|p| (p.0, p.1) == (i, j))
                .map_or(Vector::ZERO, |p| p.2);
            assert_eq!(list.shear[k], before, "pair ({i}, {j})");
            assert_eq!(list.live[k], before != Vector::ZERO);
        }
        assert!(list.live.iter().filter(|&&l| l).count() > list.len() / 5);
    }

    /// The domains tile the particles in order, each cut on a chunk boundary, and hold about
    /// equal shares of the work (within a chunk's work of the share): pairs, touching pairs
    /// (those with a history) and particles.
    #[test]
    fn domains_tile_the_particles_on_chunk_boundaries_with_equal_shares() {
        let particles = 5000;
        // Particle k has k % 7 pairs as i (to the next ones), so the pairs are unevenly spread;
        // those to the next particle touch (they carry a history).
        let pairs: Vec<(u32, u32, Vector)> = (0..particles as u32 - 7)
            .flat_map(|i| (1..=i % 7).map(move |d| (i, i + d, Vector::splat(f64::from(d == 1)))))
            .collect();
        let list = PairList::from_histories(&pairs, particles);
        for parts in [1, 2, 3, 4, 7] {
            let domains = list.split(particles, parts, 256);
            assert_eq!(domains.len(), parts);
            assert_eq!(domains[0].start, 0);
            assert_eq!(domains[parts - 1].end, particles);
            for w in domains.windows(2) {
                assert_eq!(w[0].end, w[1].start);
                assert_eq!(w[0].end % 256, 0, "{domains:?}");
            }
            let work = |d: &std::ops::Range<usize>| {
                let own = list.blocks_of(d.start, d.end);
                let touching = list.live[own.clone()].iter().filter(|&&l| l).count();
                (own.len() as u64 + WORK_OF_TOUCHING * touching as u64) as f64
                    + (WORK_OF_PARTICLE * d.len() as u64) as f64
            };
            let fair = work(&(0..particles)) / parts as f64;
            // The most a particle's work is (6 pairs, one touching), over half a chunk at
            // either cut.
            let chunk_work = 256.0 * (6 + WORK_OF_TOUCHING + WORK_OF_PARTICLE) as f64;
            for d in &domains {
                assert!((work(d) - fair).abs() <= chunk_work, "{domains:?}");
            }
        }
    }
}
