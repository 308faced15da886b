//! The multipass Euclidean minimum spanning tree of Section III C and Table II.
//!
//! Pass 1 is the Euclidean MST of all particle centres; deleting the edges between particles
//! that do not touch leaves the trees of contacting particles (TCPs). Before each further pass
//! the current length of every edge chosen so far is multiplied by the elongation factor, and
//! the MST is built again; the contact edges chosen over all passes (each counted once) form
//! the TCPs of that pass.
//!
//! Exactness with a cutoff: Kruskal's choice of an edge of weight w depends only on the edges
//! lighter than w. A contact edge weighs at most W = L (the longest contact) times
//! elongation^(passes-1), so the MST restricted to all pairs closer than W chooses exactly the
//! contact edges the MST of the complete graph chooses (ties broken by (i, j) in both).
//!
//! Cheaper, and still exact: a large sphere's contacts make W twice the common contact's
//! reach, and the pairs within W eight times as many. So each pass runs Kruskal first over
//! the pairs closer than D = the longest common contact (at most 1.5 times the median
//! length) times the same stretch; that
//! forest is the complete graph's for all weights below D. An edge of weight in [D, W) can
//! only be chosen if it joins two of that forest's trees, so at least one of its ends lies
//! outside the largest tree; the pass then adds every pair within W of those few points and
//! goes on. The tests check this against a brute-force MST of the complete graph.

use crate::cells::CellList;
use crate::network::{components, Component, Rest};
use petgraph::unionfind::UnionFind;
use serde::Serialize;
use std::collections::HashMap;

/// A candidate edge between points `i < j` with its current weight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// One end (index), the smaller.
    pub i: usize,
    /// The other end (index).
    pub j: usize,
    /// Length, d0 (elongated by the passes that chose it).
    pub weight: f64,
}

/// All pairs closer than `cutoff`, by cell list on the thread pool, sorted by (i, j).
pub fn neighbour_edges(points: &[[f64; 3]], cutoff: f64) -> Vec<Edge> {
    use rayon::prelude::*;
    let cells = CellList::new(points, cutoff);
    let members = cells.members();
    let parts = cells.fold_pairs(cutoff, Vec::new, |edges: &mut Vec<Edge>, a, b, r2| {
        let (i, j) = (members[a], members[b]);
        edges.push(Edge {
            i: i.min(j),
            j: i.max(j),
            weight: r2.sqrt(),
        })
    });
    let mut edges = parts.concat();
    // Each (i, j) once: the order is the same whatever the thread count.
    edges.par_sort_unstable_by_key(|e| (e.i, e.j));
    edges
}

/// Strict order of edges: weight, then (i, j). Under it the minimum spanning forest is unique.
fn edge_order(edges: &[Edge], a: usize, b: usize) -> std::cmp::Ordering {
    let (x, y) = (&edges[a], &edges[b]);
    x.weight
        .total_cmp(&y.weight)
        .then(x.i.cmp(&y.i))
        .then(x.j.cmp(&y.j))
}

/// Kruskal's minimum spanning forest of `n` nodes over `edges`; returns the indices of the
/// chosen edges. Ties are broken by (i, j).
pub fn minimum_spanning_forest(n: usize, edges: &[Edge]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..edges.len()).collect();
    order.sort_unstable_by(|&a, &b| edge_order(edges, a, b));
    kruskal(n, edges, order.into_iter())
}

/// Kruskal over edge indices already in [`edge_order`].
fn kruskal(n: usize, edges: &[Edge], sorted: impl Iterator<Item = usize>) -> Vec<usize> {
    let mut sets = UnionFind::<usize>::new(n);
    let mut chosen = Vec::with_capacity(n.saturating_sub(1));
    kruskal_into(&mut sets, &mut chosen, n, edges, sorted);
    chosen
}

/// Merges two index lists, each in [`edge_order`], into one.
fn merge_sorted<'a>(
    edges: &'a [Edge],
    a: &'a [usize],
    b: &'a [usize],
    skip_in_a: &'a [bool],
) -> impl Iterator<Item = usize> + 'a {
    let mut a = a.iter().copied().filter(|&k| !skip_in_a[k]).peekable();
    let mut b = b.iter().copied().peekable();
    std::iter::from_fn(move || match (a.peek(), b.peek()) {
        (Some(&x), Some(&y)) => {
            if edge_order(edges, x, y).is_le() {
                a.next()
            } else {
                b.next()
            }
        }
        (Some(_), None) => a.next(),
        (None, _) => b.next(),
    })
}

/// Table II row of one pass.
#[derive(Debug, Clone, Serialize)]
pub struct PassStats {
    /// Pass number, from 1.
    pub pass: usize,
    /// The largest TCP: N_P and N_E (distinct contact edges recovered so far).
    pub largest: Component,
    /// The other TCPs: N_T and their N_E.
    pub rest: Rest,
    /// Contact edges recovered in this pass for the first time.
    pub new_edges: usize,
    /// Contact edges recovered so far (all TCPs).
    pub recovered: usize,
    /// Indices (into the contact list) of the contacts recovered so far.
    #[serde(skip)]
    pub recovered_contacts: Vec<usize>,
}

/// The multipass result.
#[derive(Debug, Clone, Serialize)]
pub struct Multipass {
    /// The elongation factor used.
    pub elongation: f64,
    /// Table II, one row per pass.
    pub passes: Vec<PassStats>,
    /// Particles with a contact that no pass-1 TCP reaches (zero in a monodisperse bed;
    /// a large sphere or polydispersity can make a contact longer than a non-contact
    /// neighbour distance).
    pub missed_particles: usize,
    /// Cutoff of the neighbour graph, d0.
    pub cutoff: f64,
    /// Pass in which each contact was first recovered (usize::MAX: never).
    #[serde(skip)]
    pub first_pass: Vec<usize>,
}

/// Kruskal over edge indices already in [`edge_order`], continuing the forest in `sets`.
fn kruskal_into(
    sets: &mut UnionFind<usize>,
    chosen: &mut Vec<usize>,
    n: usize,
    edges: &[Edge],
    sorted: impl Iterator<Item = usize>,
) {
    for k in sorted {
        if chosen.len() + 1 >= n {
            return;
        }
        if sets.union(edges[k].i, edges[k].j) {
            chosen.push(k);
        }
    }
}

/// One phase of a pass: Kruskal over `unchosen` (edges never chosen, in order of length) and
/// `chosen` (the edges chosen before, in order of their grown weight), merged.
fn kruskal_phase(
    sets: &mut UnionFind<usize>,
    forest: &mut Vec<usize>,
    edges: &[Edge],
    (unchosen, chosen): (&[usize], &[usize]),
    chosen_ever: &[bool],
) {
    let n = sets.len();
    kruskal_into(
        sets,
        forest,
        n,
        edges,
        merge_sorted(edges, unchosen, chosen, chosen_ever),
    );
}

/// The points outside the largest tree of the forest in `sets`.
fn outside_largest_tree(sets: &mut UnionFind<usize>, n: usize) -> Vec<usize> {
    let roots: Vec<usize> = (0..n).map(|k| sets.find_mut(k)).collect();
    let mut size = vec![0usize; n];
    for &r in &roots {
        size[r] += 1;
    }
    let largest = (0..n).max_by_key(|&r| (size[r], std::cmp::Reverse(r)));
    (0..n).filter(|&k| Some(roots[k]) != largest).collect()
}

/// The candidate edges of a multipass run: the pairs closer than the dense cutoff, and the
/// longer ones added as passes need them; `by_length` holds every edge in [`edge_order`] of
/// its length.
struct CandidateEdges {
    edges: Vec<Edge>,
    length: Vec<f64>,
    by_length: Vec<usize>,
    known: std::collections::HashSet<(usize, usize)>,
}

impl CandidateEdges {
    fn new(points: &[[f64; 3]], cutoff: f64) -> Self {
        // Held in length order, so the sorted list is read in sequence.
        let mut edges = neighbour_edges(points, cutoff);
        edges.sort_unstable_by(|x, y| {
            x.weight
                .total_cmp(&y.weight)
                .then(x.i.cmp(&y.i))
                .then(x.j.cmp(&y.j))
        });
        let length: Vec<f64> = edges.iter().map(|e| e.weight).collect();
        let by_length: Vec<usize> = (0..edges.len()).collect();
        CandidateEdges {
            edges,
            length,
            by_length,
            known: std::collections::HashSet::new(),
        }
    }

    /// Adds each pair (i, j) not already held, as a new unchosen edge of weight `length`;
    /// returns how many were new.
    fn add(&mut self, pairs: impl IntoIterator<Item = (usize, usize, f64)>) -> usize {
        let first = self.edges.len();
        for (i, j, length) in pairs {
            if self.known.insert((i, j)) {
                self.edges.push(Edge {
                    i,
                    j,
                    weight: length,
                });
                self.length.push(length);
            }
        }
        // Ordered by length, then (i, j): chosen edges' weights have grown since.
        let (edges, length) = (&self.edges, &self.length);
        let by_length = |a: usize, b: usize| {
            length[a]
                .total_cmp(&length[b])
                .then(edges[a].i.cmp(&edges[b].i))
                .then(edges[a].j.cmp(&edges[b].j))
        };
        let mut fresh: Vec<usize> = (first..edges.len()).collect();
        fresh.sort_unstable_by(|&a, &b| by_length(a, b));
        let mut merged = Vec::with_capacity(self.by_length.len() + fresh.len());
        let (mut old, mut new) = (self.by_length.iter().peekable(), fresh.iter().peekable());
        while let (Some(&&x), Some(&&y)) = (old.peek(), new.peek()) {
            if by_length(x, y).is_le() {
                merged.push(x);
                old.next();
            } else {
                merged.push(y);
                new.next();
            }
        }
        merged.extend(old);
        merged.extend(new);
        self.by_length = merged;
        fresh.len()
    }
}

/// Runs `passes` MST passes over `points` whose contacts are `contacts` (pairs of point
/// indices).
pub fn multipass(
    points: &[[f64; 3]],
    contacts: &[(usize, usize)],
    passes: usize,
    elongation: f64,
) -> Multipass {
    let n = points.len();
    let stretch = elongation.max(1.0).powi(passes.saturating_sub(1) as i32) * (1.0 + 1e-12);
    let mut lengths: Vec<f64> = contacts
        .iter()
        .map(|&(i, j)| crate::snapshot::distance(points[i], points[j]))
        .collect();
    lengths.sort_unstable_by(f64::total_cmp);
    let longest = lengths.last().copied().unwrap_or(0.0);
    let cutoff = longest * stretch;
    // The dense graph's reach; built a little wider than the phase threshold, so no pair of
    // length below the threshold is lost to the rounding of a squared distance.
    let median = lengths.get(lengths.len() / 2).copied().unwrap_or(0.0);
    let common = lengths
        .iter()
        .copied()
        .take_while(|&l| l <= 1.5 * median)
        .last()
        .unwrap_or(0.0);
    let dense = (common * stretch).min(cutoff);
    let built = (dense * (1.0 + 1e-9)).min(cutoff);
    let mut graph = CandidateEdges::new(points, built);
    let far = (dense < cutoff).then(|| CellList::new(points, cutoff));
    // Which candidate edge is which contact.
    let contact_of: HashMap<(usize, usize), usize> = contacts
        .iter()
        .enumerate()
        .map(|(k, &(i, j))| ((i.min(j), i.max(j)), k))
        .collect();
    // Unchosen edges keep their length and their place in one sorted list; the edges chosen so
    // far (at most passes * (n - 1)) are re-sorted each pass and merged in.
    let mut chosen_ever = vec![false; graph.edges.len()];
    let mut chosen_list: Vec<usize> = Vec::new();
    let mut recovered = vec![false; contacts.len()];
    let mut first_pass = vec![usize::MAX; contacts.len()];
    let mut results = Vec::with_capacity(passes);
    let mut missed_particles = 0;
    for pass in 1..=passes {
        if pass > 1 {
            for &k in &chosen_list {
                graph.edges[k].weight *= elongation;
            }
        }
        chosen_list.sort_unstable_by(|&a, &b| edge_order(&graph.edges, a, b));
        let mut sets = UnionFind::<usize>::new(n);
        let mut chosen = Vec::with_capacity(n.saturating_sub(1));
        // Weights below `dense` (every such pair is in the dense graph): an unchosen edge
        // weighs its length.
        let a = graph
            .by_length
            .partition_point(|&k| graph.length[k] < dense);
        let b = chosen_list.partition_point(|&k| graph.edges[k].weight < dense);
        let phase = (&graph.by_length[..a], &chosen_list[..b]);
        kruskal_phase(&mut sets, &mut chosen, &graph.edges, phase, &chosen_ever);
        if let Some(far) = &far {
            let mut longer = Vec::new();
            for s in outside_largest_tree(&mut sets, n) {
                far.for_each_partner(s, cutoff, |j, r2| {
                    if r2 > built * built {
                        longer.push((s.min(j), s.max(j), r2.sqrt()));
                    }
                });
            }
            if graph.add(longer) > 0 {
                chosen_ever.resize(graph.edges.len(), false);
            }
        }
        // The longer pairs were added at lengths >= `dense`: the split point is unchanged.
        let phase = (&graph.by_length[a..], &chosen_list[b..]);
        kruskal_phase(&mut sets, &mut chosen, &graph.edges, phase, &chosen_ever);
        let mut new_edges = 0;
        for k in chosen {
            if !chosen_ever[k] {
                chosen_ever[k] = true;
                chosen_list.push(k);
            }
            let e = &graph.edges[k];
            if let Some(&c) = contact_of.get(&(e.i, e.j)) {
                if !recovered[c] {
                    recovered[c] = true;
                    first_pass[c] = pass;
                    new_edges += 1;
                }
            }
        }
        let recovered_contacts: Vec<usize> =
            (0..contacts.len()).filter(|&c| recovered[c]).collect();
        let tcp_edges: Vec<(usize, usize)> =
            recovered_contacts.iter().map(|&c| contacts[c]).collect();
        let tcps = components(n, &tcp_edges);
        if pass == 1 {
            let mut has_contact = vec![false; n];
            for &(i, j) in contacts {
                has_contact[i] = true;
                has_contact[j] = true;
            }
            missed_particles = (0..n)
                .filter(|&k| has_contact[k] && tcps.labels[k] == usize::MAX)
                .count();
        }
        results.push(PassStats {
            pass,
            largest: tcps.largest,
            rest: tcps.rest,
            new_edges,
            recovered: recovered_contacts.len(),
            recovered_contacts,
        });
    }
    Multipass {
        elongation,
        passes: results,
        missed_particles,
        cutoff,
        first_pass,
    }
}

/// Largest distance between two of `members` (the geometric length scale of a network).
///
/// Exact, without visiting every pair: a point's distance to any member is at most its
/// distance to the farthest corner of the members' box (and, rounding being monotone, so are
/// the computed distances), so points are taken by that bound, largest first, until the bound
/// falls to the longest distance found.
pub fn largest_extent(points: &[[f64; 3]], members: &[usize]) -> f64 {
    use crate::snapshot::distance_sq;
    let (mut low, mut high) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for &i in members {
        for k in 0..3 {
            low[k] = low[k].min(points[i][k]);
            high[k] = high[k].max(points[i][k]);
        }
    }
    let bound = |p: [f64; 3]| {
        let far = std::array::from_fn(|k| {
            if p[k] - low[k] > high[k] - p[k] {
                low[k]
            } else {
                high[k]
            }
        });
        distance_sq(p, far)
    };
    let mut order: Vec<(f64, usize)> = members.iter().map(|&i| (bound(points[i]), i)).collect();
    order.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
    let mut best: f64 = 0.0;
    for (reach, i) in order {
        if reach <= best {
            break;
        }
        for &j in members {
            best = best.max(distance_sq(points[i], points[j]));
        }
    }
    best.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn largest_extent_equals_the_largest_of_all_pair_distances() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for n in [1, 2, 3, 10, 200] {
            // A long thin cloud, as a bed's network is, and a round one.
            for shape in [[3.0, 3.0, 40.0], [5.0, 5.0, 5.0]] {
                let points: Vec<[f64; 3]> = (0..n)
                    .map(|_| std::array::from_fn(|k| rng.random_range(0.0..shape[k])))
                    .collect();
                let members: Vec<usize> = (0..n).filter(|k| k % 3 != 1).collect();
                let mut brute: f64 = 0.0;
                for &i in &members {
                    for &j in &members {
                        brute = brute.max(crate::snapshot::distance_sq(points[i], points[j]));
                    }
                }
                assert_eq!(largest_extent(&points, &members), brute.sqrt(), "n = {n}");
            }
        }
    }
}
