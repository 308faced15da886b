//! Force networks (Section III B): connected components of the graph whose nodes are
//! particles and whose edges are particle-particle contacts with F_n > 0, and the strong
//! subnetwork on the edges with F_n above the mean.

use petgraph::unionfind::UnionFind;
use serde::Serialize;

/// Size of one component.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Component {
    /// Particles in the component.
    pub particles: usize,
    /// Contacts (edges) in the component.
    pub edges: usize,
    /// Mean contacts per particle within the component, 2 edges / particles.
    pub coordination: f64,
}

/// Totals over the components other than the largest.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Rest {
    /// Number of components.
    pub count: usize,
    /// Their edges together.
    pub edges: usize,
}

/// The components (of two or more particles) of an edge set.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Networks {
    /// Number of components, the largest included.
    pub count: usize,
    /// The component with the most particles (ties: more edges, then the lowest index).
    pub largest: Component,
    /// The other components together.
    pub rest: Rest,
    /// Every component, largest first.
    #[serde(skip)]
    pub components: Vec<Component>,
    /// Component label of each particle (usize::MAX for a particle on no edge).
    #[serde(skip)]
    pub labels: Vec<usize>,
}

/// Connected components of the graph on `n` nodes with `edges` (pairs of node indices).
/// Isolated nodes are not components. Ties in size are broken by more edges, then by the
/// smallest particle index.
///
/// ```
/// // A triangle 0-1-2, a pair 3-4, and node 5 alone.
/// let networks = bnp_analysis::network::components(6, &[(0, 1), (1, 2), (2, 0), (3, 4)]);
/// assert_eq!(networks.count, 2);
/// assert_eq!((networks.largest.particles, networks.largest.edges), (3, 3));
/// assert_eq!(networks.largest.coordination, 2.0);
/// assert_eq!((networks.rest.count, networks.rest.edges), (1, 1));
/// assert_eq!(networks.labels[5], usize::MAX);
/// ```
pub fn components(n: usize, edges: &[(usize, usize)]) -> Networks {
    let mut sets = UnionFind::<usize>::new(n);
    for &(i, j) in edges {
        sets.union(i, j);
    }
    // Every node's root, found once (with path compression) rather than per use.
    let root = sets.into_labeling();
    let mut root_particles = vec![0usize; n];
    let mut root_edges = vec![0usize; n];
    let mut on_edge = vec![false; n];
    for &(i, j) in edges {
        root_edges[root[i]] += 1;
        on_edge[i] = true;
        on_edge[j] = true;
    }
    for k in 0..n {
        if on_edge[k] {
            root_particles[root[k]] += 1;
        }
    }
    let mut roots: Vec<usize> = (0..n).filter(|&r| root_particles[r] > 0).collect();
    roots.sort_by(|&a, &b| {
        root_particles[b]
            .cmp(&root_particles[a])
            .then(root_edges[b].cmp(&root_edges[a]))
            .then(a.cmp(&b))
    });
    let mut label_of_root = vec![usize::MAX; n];
    let components: Vec<Component> = roots
        .iter()
        .enumerate()
        .map(|(label, &r)| {
            label_of_root[r] = label;
            Component {
                particles: root_particles[r],
                edges: root_edges[r],
                coordination: 2.0 * root_edges[r] as f64 / root_particles[r] as f64,
            }
        })
        .collect();
    let labels = (0..n)
        .map(|k| {
            if on_edge[k] {
                label_of_root[root[k]]
            } else {
                usize::MAX
            }
        })
        .collect();
    let largest = components.first().copied().unwrap_or_default();
    let rest = Rest {
        count: components.len().saturating_sub(1),
        edges: components.iter().skip(1).map(|c| c.edges).sum(),
    };
    Networks {
        count: components.len(),
        largest,
        rest,
        components,
        labels,
    }
}

/// The force networks and the strong subnetwork of a snapshot.
#[derive(Debug, Clone, Serialize)]
pub struct StrongNetworks {
    /// Mean normal force over all contacts, m0 g.
    pub mean_fn: f64,
    /// Number of strong components.
    pub count: usize,
    /// The largest strong component.
    pub largest: Component,
    /// The other strong components together.
    pub rest: Rest,
}

/// Components of the contact graph restricted to edges with F_n > mean F_n.
pub fn strong_subnetwork(n: usize, edges: &[(usize, usize)], forces: &[f64]) -> StrongNetworks {
    let mean_fn = forces.iter().sum::<f64>() / forces.len().max(1) as f64;
    let strong: Vec<(usize, usize)> = edges
        .iter()
        .zip(forces)
        .filter(|(_, &f)| f > mean_fn)
        .map(|(&e, _)| e)
        .collect();
    let networks = components(n, &strong);
    StrongNetworks {
        mean_fn,
        count: networks.count,
        largest: networks.largest,
        rest: networks.rest,
    }
}
