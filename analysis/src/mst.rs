//! The multipass Euclidean minimum spanning tree of Section III C and Table II.
//!
//! Pass 1 is the Euclidean MST of all particle centres; deleting the edges between particles
//! that do not touch leaves the trees of contacting particles (TCPs). Before each further pass
//! the current length of every edge chosen so far is multiplied by the elongation factor, and
//! the MST is built again; the contact edges chosen over all passes (each counted once) form
//! the TCPs of that pass.
//!
//! Exactness with a cutoff: Kruskal's choice of an edge of weight w depends only on the edges
//! lighter than w. A contact edge weighs at most L (the longest contact) times
//! elongation^(passes-1), so the MST restricted to all pairs closer than that cutoff chooses
//! exactly the contact edges the MST of the complete graph chooses (ties broken by (i, j) in
//! both). The tests check this against a brute-force MST of the complete graph.

use crate::cells::CellList;
use crate::network::{components, Component, Rest};
use petgraph::unionfind::UnionFind;
use serde::Serialize;
use std::collections::HashMap;

/// A candidate edge between points `i < j` with its current weight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    pub i: usize,
    pub j: usize,
    pub weight: f64,
}

/// All pairs closer than `cutoff`, by cell list, sorted by (i, j).
pub fn neighbour_edges(points: &[[f64; 3]], cutoff: f64) -> Vec<Edge> {
    let cells = CellList::new(points, cutoff);
    let mut edges = Vec::new();
    for i in 0..points.len() {
        let start = edges.len();
        cells.for_each_partner_above(i, cutoff, |j, r2| {
            edges.push(Edge {
                i,
                j,
                weight: r2.sqrt(),
            })
        });
        edges[start..].sort_unstable_by_key(|e| e.j);
    }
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
    for k in sorted {
        if sets.union(edges[k].i, edges[k].j) {
            chosen.push(k);
            if chosen.len() + 1 == n {
                break;
            }
        }
    }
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
    pub elongation: f64,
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

/// Runs `passes` MST passes over `points` whose contacts are `contacts` (pairs of point
/// indices).
pub fn multipass(
    points: &[[f64; 3]],
    contacts: &[(usize, usize)],
    passes: usize,
    elongation: f64,
) -> Multipass {
    let longest = contacts
        .iter()
        .map(|&(i, j)| crate::snapshot::distance(points[i], points[j]))
        .fold(0.0, f64::max);
    let cutoff =
        longest * elongation.max(1.0).powi(passes.saturating_sub(1) as i32) * (1.0 + 1e-12);
    let mut edges = neighbour_edges(points, cutoff);
    // Which candidate edge is which contact.
    let contact_of: HashMap<(usize, usize), usize> = contacts
        .iter()
        .enumerate()
        .map(|(k, &(i, j))| ((i.min(j), i.max(j)), k))
        .collect();
    let edge_contact: Vec<Option<usize>> = edges
        .iter()
        .map(|e| contact_of.get(&(e.i, e.j)).copied())
        .collect();
    // Unchosen edges keep their length and their place in one sorted list; the edges chosen so
    // far (at most passes * (n - 1)) are re-sorted each pass and merged in.
    let mut by_length: Vec<usize> = (0..edges.len()).collect();
    by_length.sort_unstable_by(|&a, &b| edge_order(&edges, a, b));
    let mut chosen_ever = vec![false; edges.len()];
    let mut chosen_list: Vec<usize> = Vec::new();
    let mut recovered = vec![false; contacts.len()];
    let mut first_pass = vec![usize::MAX; contacts.len()];
    let mut results = Vec::with_capacity(passes);
    let mut missed_particles = 0;
    for pass in 1..=passes {
        if pass > 1 {
            for &k in &chosen_list {
                edges[k].weight *= elongation;
            }
        }
        chosen_list.sort_unstable_by(|&a, &b| edge_order(&edges, a, b));
        let mut new_edges = 0;
        let chosen = kruskal(
            points.len(),
            &edges,
            merge_sorted(&edges, &by_length, &chosen_list, &chosen_ever),
        );
        for k in chosen {
            if !chosen_ever[k] {
                chosen_ever[k] = true;
                chosen_list.push(k);
            }
            if let Some(c) = edge_contact[k] {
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
        let tcps = components(points.len(), &tcp_edges);
        if pass == 1 {
            let mut has_contact = vec![false; points.len()];
            for &(i, j) in contacts {
                has_contact[i] = true;
                has_contact[j] = true;
            }
            missed_particles = (0..points.len())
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
pub fn largest_extent(points: &[[f64; 3]], members: &[usize]) -> f64 {
    let mut best: f64 = 0.0;
    for (a, &i) in members.iter().enumerate() {
        for &j in &members[a + 1..] {
            best = best.max(crate::snapshot::distance_sq(points[i], points[j]));
        }
    }
    best.sqrt()
}
