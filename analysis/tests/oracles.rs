//! The analysis against independent brute-force oracles.

use bnp_analysis::correlation::{force_correlation, CorrelationParams};
use bnp_analysis::mst::{minimum_spanning_forest, multipass, neighbour_edges};
use bnp_analysis::network::{components, strong_subnetwork};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Prim's algorithm on the complete graph with weights w(i, j), edges ordered strictly by
/// (weight, lower index, higher index); under a strict order the MST is unique.
fn prim(n: usize, weight: impl Fn(usize, usize) -> f64) -> Vec<(usize, usize)> {
    let key = |w: f64, i: usize, j: usize| (w, i.min(j), i.max(j));
    let less = |a: (f64, usize, usize), b: (f64, usize, usize)| {
        a.0.total_cmp(&b.0)
            .then(a.1.cmp(&b.1))
            .then(a.2.cmp(&b.2))
            .is_lt()
    };
    let mut in_tree = vec![false; n];
    let mut best: Vec<Option<(f64, usize, usize)>> = vec![None; n];
    let mut edges = Vec::new();
    in_tree[0] = true;
    for (j, slot) in best.iter_mut().enumerate().skip(1) {
        *slot = Some(key(weight(0, j), 0, j));
    }
    for _ in 1..n {
        let next = (0..n)
            .filter(|&j| !in_tree[j])
            .min_by(|&a, &b| {
                let (x, y) = (best[a].unwrap(), best[b].unwrap());
                if less(x, y) {
                    std::cmp::Ordering::Less
                } else if less(y, x) {
                    std::cmp::Ordering::Greater
                } else {
                    std::cmp::Ordering::Equal
                }
            })
            .unwrap();
        let (_, lo, hi) = best[next].unwrap();
        edges.push((lo, hi));
        in_tree[next] = true;
        for j in 0..n {
            if !in_tree[j] {
                let candidate = key(weight(next, j), next, j);
                if less(candidate, best[j].unwrap()) {
                    best[j] = Some(candidate);
                }
            }
        }
    }
    edges.sort_unstable();
    edges
}

fn random_points(n: usize, seed: u64, side: f64) -> Vec<[f64; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            [
                rng.random_range(0.0..side),
                rng.random_range(0.0..side),
                rng.random_range(0.0..side),
            ]
        })
        .collect()
}

/// A cubic lattice: every nearest-neighbour distance ties.
fn lattice(side: usize) -> Vec<[f64; 3]> {
    let mut points = Vec::new();
    for x in 0..side {
        for y in 0..side {
            for z in 0..side {
                points.push([x as f64, y as f64, z as f64]);
            }
        }
    }
    points
}

#[test]
fn kruskal_emst_equals_brute_force_prim() {
    let sets = [
        random_points(10, 1, 3.0),
        random_points(60, 2, 5.0),
        random_points(300, 3, 8.0),
        lattice(5),
    ];
    for points in sets {
        let edges = neighbour_edges(&points, f64::INFINITY);
        let mut ours: Vec<(usize, usize)> = minimum_spanning_forest(points.len(), &edges)
            .iter()
            .map(|&k| (edges[k].i, edges[k].j))
            .collect();
        ours.sort_unstable();
        let oracle = prim(points.len(), |i, j| dist(points[i], points[j]));
        let length = |e: &[(usize, usize)]| {
            e.iter()
                .map(|&(i, j)| dist(points[i], points[j]))
                .sum::<f64>()
        };
        assert_eq!(ours.len(), points.len() - 1);
        assert!((length(&ours) - length(&oracle)).abs() < 1e-9);
        assert_eq!(ours, oracle, "edge sets differ for {} points", points.len());
    }
}

/// Multipass on the complete graph by Prim: the oracle for the cutoff version.
fn multipass_oracle(
    points: &[[f64; 3]],
    contacts: &[(usize, usize)],
    passes: usize,
    elongation: f64,
) -> Vec<std::collections::BTreeSet<(usize, usize)>> {
    let n = points.len();
    let mut factor = vec![vec![1.0; n]; n];
    let mut chosen = vec![vec![false; n]; n];
    let is_contact: std::collections::HashSet<(usize, usize)> = contacts
        .iter()
        .map(|&(i, j)| (i.min(j), i.max(j)))
        .collect();
    let mut recovered = std::collections::BTreeSet::new();
    let mut per_pass = Vec::new();
    for pass in 0..passes {
        if pass > 0 {
            for i in 0..n {
                for j in 0..n {
                    if chosen[i][j] {
                        factor[i][j] *= elongation;
                    }
                }
            }
        }
        for (i, j) in prim(n, |i, j| {
            dist(points[i], points[j]) * factor[i.min(j)][i.max(j)]
        }) {
            chosen[i][j] = true;
            if is_contact.contains(&(i, j)) {
                recovered.insert((i, j));
            }
        }
        per_pass.push(recovered.clone());
    }
    per_pass
}

/// Random polydisperse spheres: contacts are overlapping pairs.
fn polydisperse_bed(n: usize, seed: u64) -> (Vec<[f64; 3]>, Vec<(usize, usize)>) {
    polydisperse_bed_with(n, seed, 1.58)
}

/// Random spheres of radius 0.45-0.55 and one (point 0) of `large_radius`; contacts are
/// overlapping pairs.
fn polydisperse_bed_with(
    n: usize,
    seed: u64,
    large_radius: f64,
) -> (Vec<[f64; 3]>, Vec<(usize, usize)>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let points = random_points(n, seed, (n as f64 * 0.9).cbrt());
    let radii: Vec<f64> = (0..n)
        .map(|k| {
            if k == 0 {
                large_radius
            } else {
                rng.random_range(0.45..0.55)
            }
        })
        .collect();
    let mut contacts = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            if dist(points[i], points[j]) < radii[i] + radii[j] {
                contacts.push((i, j));
            }
        }
    }
    (points, contacts)
}

/// The contacts recovered by pass `pass` (first_pass counts from 1), as (lower, higher).
fn recovered_by(
    contacts: &[(usize, usize)],
    first_pass: &[usize],
    pass: usize,
) -> std::collections::BTreeSet<(usize, usize)> {
    contacts
        .iter()
        .zip(first_pass)
        .filter(|(_, &first)| first <= pass)
        .map(|(&(i, j), _)| (i.min(j), i.max(j)))
        .collect()
}

#[test]
fn cutoff_multipass_recovers_the_same_contacts_as_the_complete_graph() {
    for seed in [4, 5, 6] {
        let (points, contacts) = polydisperse_bed(150, seed);
        assert!(contacts.len() > 100, "a dense bed has contacts");
        let ours = multipass(&points, &contacts, 5, 1.2);
        let oracle = multipass_oracle(&points, &contacts, 5, 1.2);
        for (pass, expected) in oracle.iter().enumerate() {
            let recovered = recovered_by(&contacts, &ours.first_pass, pass + 1);
            assert_eq!(
                &recovered,
                expected,
                "seed {seed}, pass {}: the same contact edges",
                pass + 1
            );
            assert_eq!(ours.passes[pass].recovered, expected.len());
        }
        // The neighbour graph's cutoff is the proof's bound, and a real restriction: below
        // the largest distance between two points.
        let longest = contacts
            .iter()
            .map(|&(i, j)| dist(points[i], points[j]))
            .fold(0.0, f64::max);
        assert!((ours.cutoff - longest * 1.2f64.powi(4)).abs() < 1e-11 * ours.cutoff);
        let widest = (0..points.len())
            .flat_map(|i| (0..i).map(move |j| (i, j)))
            .map(|(i, j)| dist(points[i], points[j]))
            .fold(0.0, f64::max);
        assert!(
            ours.cutoff < widest,
            "cutoff {} against widest {widest}",
            ours.cutoff
        );
    }
}

#[test]
fn multipass_is_exact_when_trees_join_only_beyond_the_common_contacts_reach() {
    // Two polydisperse clumps, the first with a large sphere, and lone points, all farther
    // apart than the common contact's reach times 1.2^4 but within the longest (large-sphere)
    // contact's: the trees of the dense graph join only through the longer pairs a pass adds.
    // The large sphere is large enough that all its contacts are longer than that reach: it
    // joins the bed only through the longer pairs too.
    let clump = 300;
    for seed in [11, 12] {
        let (mut points, mut contacts) = polydisperse_bed_with(clump, seed, 2.3);
        // Nothing nearer the large sphere's centre than 2.4: it has no short pair at all.
        let centre = points[0];
        let cleared: Vec<usize> = (1..points.len())
            .filter(|&k| dist(points[k], centre) < 2.4)
            .collect();
        for &k in &cleared {
            points[k] = [-50.0 - 5.0 * k as f64, -50.0, -50.0];
        }
        contacts.retain(|(i, j)| !cleared.contains(i) && !cleared.contains(j));
        assert!(
            contacts.iter().filter(|&&(i, _)| i == 0).count() >= 5,
            "the large sphere keeps contacts"
        );
        let (other, other_contacts) = polydisperse_bed(clump, seed + 100);
        let side = (clump as f64 * 0.9).cbrt();
        let shift = side + 2.9;
        let n = points.len();
        // The second clump without its large sphere (its point 0 is moved far off).
        points.extend(other.iter().enumerate().map(|(k, p)| {
            if k == 0 {
                [-100.0, -100.0, -100.0]
            } else {
                [p[0] + shift, p[1], p[2]]
            }
        }));
        contacts.extend(
            other_contacts
                .iter()
                .filter(|&&(i, j)| i != 0 && j != 0)
                .map(|&(i, j)| (i + n, j + n)),
        );
        points.push([-3.0, side / 2.0, side / 2.0]);
        points.push([shift + side + 3.2, side / 2.0, side / 2.0]);
        let mut lengths: Vec<f64> = contacts
            .iter()
            .map(|&(i, j)| dist(points[i], points[j]))
            .collect();
        lengths.sort_by(f64::total_cmp);
        let median = lengths[lengths.len() / 2];
        let common = lengths
            .iter()
            .copied()
            .filter(|&l| l <= 1.5 * median)
            .fold(0.0, f64::max)
            * 1.2f64.powi(4);
        let longest = lengths.last().unwrap() * 1.2f64.powi(4);
        let closest_across = (0..n)
            .flat_map(|i| (n + 1..2 * n).map(move |j| (i, j)))
            .map(|(i, j)| dist(points[i], points[j]))
            .fold(f64::INFINITY, f64::min);
        assert!(
            common < closest_across && closest_across < longest,
            "the clumps are {closest_across} apart: beyond {common}, within {longest}"
        );
        let ours = multipass(&points, &contacts, 5, 1.2);
        let oracle = multipass_oracle(&points, &contacts, 5, 1.2);
        for (pass, expected) in oracle.iter().enumerate() {
            let recovered = recovered_by(&contacts, &ours.first_pass, pass + 1);
            assert_eq!(&recovered, expected, "seed {seed}, pass {}", pass + 1);
        }
    }
}

#[test]
fn multipass_recovers_every_contact_of_an_fcc_cluster_in_five_passes() {
    // A central sphere and its 12 FCC neighbours at distance 0.999 (all touching): 36 contacts,
    // 12 edges per spanning tree, so at least 3 passes. All lengths tie, so ties (broken by
    // particle index) decide; the complete-graph oracle fixes the count: all 36 by pass 5.
    let s = 0.999 / 2f64.sqrt();
    let mut points = vec![[0.0; 3]];
    for (a, b) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        points.push([a * s, b * s, 0.0]);
        points.push([a * s, 0.0, b * s]);
        points.push([0.0, a * s, b * s]);
    }
    let mut contacts = Vec::new();
    for i in 0..points.len() {
        for j in i + 1..points.len() {
            if dist(points[i], points[j]) < 1.0 {
                contacts.push((i, j));
            }
        }
    }
    assert_eq!(contacts.len(), 36);
    let result = multipass(&points, &contacts, 5, 1.2);
    let recovered: Vec<usize> = result.passes.iter().map(|p| p.recovered).collect();
    let oracle: Vec<usize> = multipass_oracle(&points, &contacts, 5, 1.2)
        .iter()
        .map(|set| set.len())
        .collect();
    assert_eq!(recovered, oracle);
    assert_eq!(recovered, vec![12, 23, 32, 35, 36]);
    let largest = &result.passes[4].largest;
    assert_eq!((largest.particles, largest.edges), (13, 36));
}

/// Components by breadth-first search: (particles, edges) per component, largest first.
fn bfs_components(n: usize, edges: &[(usize, usize)]) -> Vec<(usize, usize)> {
    let mut adjacency = vec![Vec::new(); n];
    for &(i, j) in edges {
        adjacency[i].push(j);
        adjacency[j].push(i);
    }
    let mut seen = vec![false; n];
    let mut sizes = Vec::new();
    for start in 0..n {
        if seen[start] || adjacency[start].is_empty() {
            continue;
        }
        let mut queue = std::collections::VecDeque::from([start]);
        seen[start] = true;
        let mut members = Vec::new();
        while let Some(k) = queue.pop_front() {
            members.push(k);
            for &m in &adjacency[k] {
                if !seen[m] {
                    seen[m] = true;
                    queue.push_back(m);
                }
            }
        }
        let set: std::collections::HashSet<usize> = members.iter().copied().collect();
        let count = edges.iter().filter(|(i, _)| set.contains(i)).count();
        sizes.push((members.len(), count));
    }
    sizes.sort_by(|a, b| b.cmp(a));
    sizes
}

fn random_graph(n: usize, m: usize, seed: u64) -> (Vec<(usize, usize)>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut edges = std::collections::BTreeSet::new();
    while edges.len() < m {
        let (i, j) = (rng.random_range(0..n), rng.random_range(0..n));
        if i != j {
            edges.insert((i.min(j), i.max(j)));
        }
    }
    let forces = (0..m).map(|_| rng.random_range(0.0..3.0)).collect();
    (edges.into_iter().collect(), forces)
}

#[test]
fn components_and_strong_subnetwork_equal_breadth_first_oracles() {
    for (n, m, seed) in [(50, 30, 1), (500, 400, 2), (2000, 2100, 3)] {
        let (edges, forces) = random_graph(n, m, seed);
        let ours = components(n, &edges);
        let mut sizes: Vec<(usize, usize)> = ours
            .components
            .iter()
            .map(|c| (c.particles, c.edges))
            .collect();
        sizes.sort_by(|a, b| b.cmp(a));
        assert_eq!(sizes, bfs_components(n, &edges));
        assert_eq!(ours.count, sizes.len());
        assert_eq!((ours.largest.particles, ours.largest.edges), sizes[0]);

        let mean = forces.iter().sum::<f64>() / m as f64;
        let filtered: Vec<(usize, usize)> = edges
            .iter()
            .zip(&forces)
            .filter(|(_, &f)| f > mean)
            .map(|(&e, _)| e)
            .collect();
        let strong = strong_subnetwork(n, &edges, &forces);
        let oracle = bfs_components(n, &filtered);
        assert_eq!(strong.count, oracle.len());
        assert_eq!((strong.largest.particles, strong.largest.edges), oracle[0]);
    }
}

#[test]
fn correlation_of_independent_forces_is_flat_and_the_cell_list_matches_the_double_loop() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let points = random_points(3000, 10, 14.0);
    // Exponential forces with mean 1, independent of position.
    let f: Vec<f64> = (0..points.len())
        .map(|_| -(1.0 - rng.random::<f64>()).ln())
        .collect();
    let mean = f.iter().sum::<f64>() / f.len() as f64;
    let f: Vec<f64> = f.iter().map(|x| x / mean).collect();
    let params = CorrelationParams {
        bin_width: 0.5,
        r_max: 6.0,
    };
    let cells = force_correlation(&points, &f, params);
    // The oracle: Eq. 12 by a plain double loop in f64, nothing of the library's (its cell
    // list, its fixed-point sums) shared.
    let bins = (params.r_max / params.bin_width).ceil() as usize;
    let (mut sums, mut pairs) = (vec![0.0f64; bins], vec![0u64; bins]);
    for i in 0..points.len() {
        for j in i + 1..points.len() {
            let r = (0..3)
                .map(|k| (points[i][k] - points[j][k]).powi(2))
                .sum::<f64>()
                .sqrt();
            if r < params.r_max {
                let k = ((r / params.bin_width) as usize).min(bins - 1);
                sums[k] += f[i] * f[j];
                pairs[k] += 1;
            }
        }
    }
    assert_eq!(cells.pairs, pairs);
    // The sweep runs on the thread pool: one thread and three give the same bits (and so
    // do the MST's neighbour edges).
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let c = force_correlation(&points, &f, params);
            let edges = bnp_analysis::mst::neighbour_edges(&points, 1.5);
            (
                c.value.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                c.pairs,
                edges
                    .iter()
                    .map(|e| (e.i, e.j, e.weight.to_bits()))
                    .collect::<Vec<_>>(),
            )
        })
    };
    assert!(on(1) == on(3), "one thread and three differ");
    for (k, (&a, (&s, &n))) in cells.value.iter().zip(sums.iter().zip(&pairs)).enumerate() {
        if n == 0 {
            assert!(a.is_nan(), "bin {k}: no pairs, F = {a}");
            continue;
        }
        // Each product is rounded to 2^-40 in the library's exact sums: 1e-12 on a mean.
        let b = s / n as f64;
        assert!(
            (a - b).abs() < 1e-11,
            "bin {k}: cell list {a} vs double loop {b}"
        );
    }
    for (k, (&v, &n)) in cells.value.iter().zip(&cells.pairs).enumerate().skip(2) {
        // Noise of a mean of n products of unit-mean exponentials (variance 3) ~ sqrt(3/n),
        // inflated for the pairs sharing a point.
        let noise = 5.0 * (3.0 / n as f64).sqrt() + 0.05;
        assert!((v - 1.0).abs() < noise, "bin {k}: F = {v} with {n} pairs");
    }
}
