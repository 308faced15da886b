//! The analysis of a run through time: the parts asked for, computed on the contacts of one
//! time, as one row of `analysis.csv` (column names fixed by design §13), and the force
//! correlation as rows of `analysis_correlation.csv`. The same functions as
//! [`crate::report::analyze`] compute each part, so a row equals the whole analysis of a
//! snapshot written at the same time.

use crate::correlation::{force_correlation, Correlation};
use crate::fit::{fit_pdf, Fit, Model};
use crate::mst::{largest_extent, multipass};
use crate::network::{components, strong_subnetwork, StrongNetworks};
use crate::pdf::{histogram, normalised};
use crate::report::{AnalysisParams, NetworkSummary};
use crate::snapshot::Snapshot;
use std::time::Instant;

/// One part of the analysis, by its name in `run.analyses`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Part {
    /// Force networks: count, largest (particles, edges, coordination), the rest.
    Networks,
    /// The strong subnetwork (F_n above the mean): count, largest, mean F_n.
    Strong,
    /// The force PDF's Eq. 11 fit: a, b, beta with their errors.
    Pdf,
    /// The multipass MST: N_E of the largest tree of every pass.
    Mst,
    /// The force-force correlation of Eq. 12 over all contacts.
    Correlation,
    /// The length scale: the largest distance within the largest network.
    Length,
}

impl Part {
    /// Every part, in the order of `analysis.csv`'s columns.
    pub const ALL: [Part; 6] = [
        Part::Networks,
        Part::Strong,
        Part::Pdf,
        Part::Mst,
        Part::Correlation,
        Part::Length,
    ];

    /// The part's name in `run.analyses`.
    pub fn name(self) -> &'static str {
        match self {
            Part::Networks => "networks",
            Part::Strong => "strong",
            Part::Pdf => "pdf",
            Part::Mst => "mst",
            Part::Correlation => "correlation",
            Part::Length => "length",
        }
    }

    /// The part named `name`, or an error listing the names.
    pub fn parse(name: &str) -> Result<Part, String> {
        Part::ALL
            .into_iter()
            .find(|p| p.name() == name)
            .ok_or_else(|| {
                format!(
                    "unknown analysis `{name}`; the analyses are {}",
                    Part::ALL.map(Part::name).join(", ")
                )
            })
    }
}

/// The parts computed at one time; a part not asked for is `None` (an empty cell).
#[derive(Debug, Clone, Default)]
pub struct Row {
    /// Particle-particle contacts with F_n > 0.
    pub contacts: usize,
    /// 2 contacts / particles.
    pub coordination: f64,
    /// Force networks: count, largest, the rest.
    pub networks: Option<NetworkSummary>,
    /// The strong subnetwork.
    pub strong: Option<StrongNetworks>,
    /// `Some(None)`: the PDF was asked for but could not be fitted.
    pub fit: Option<Option<Fit>>,
    /// N_E of the largest tree of passes 1..P.
    pub mst_edges: Option<Vec<usize>>,
    /// The force-force correlation (rows of `analysis_correlation.csv`).
    pub correlation: Option<Correlation>,
    /// d0.
    pub length_scale: Option<f64>,
    /// Wall time the row took, s.
    pub wall_seconds: f64,
}

/// The contact graph of one time: what the networks, the strong subnetwork and the PDF need,
/// without the particles' positions (a run hands it over every step for little).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ContactGraph {
    /// Number of particles (the graph's nodes, isolated ones included).
    pub particles: usize,
    /// The contacts with F_n > 0, as pairs of particle indices.
    pub edges: Vec<(usize, usize)>,
    /// Their normal forces, m0 g.
    pub normal_forces: Vec<f64>,
}

impl ContactGraph {
    /// The graph of `snapshot`'s contacts, in their order.
    pub fn of(snapshot: &Snapshot) -> ContactGraph {
        ContactGraph {
            particles: snapshot.particles.len(),
            edges: snapshot.contacts.iter().map(|c| (c.i, c.j)).collect(),
            normal_forces: snapshot.contacts.iter().map(|c| c.normal_force).collect(),
        }
    }
}

impl Part {
    /// Whether the part needs positions (the particles' or the contacts'), not only the
    /// contact graph.
    pub fn needs_positions(self) -> bool {
        matches!(self, Part::Mst | Part::Correlation | Part::Length)
    }
}

/// Computes `parts` of the analysis of `snapshot` with `params`.
pub fn analyze_parts(snapshot: &Snapshot, parts: &[Part], params: &AnalysisParams) -> Row {
    let clock = Instant::now();
    analyze(
        &ContactGraph::of(snapshot),
        Some(snapshot),
        parts,
        params,
        clock,
    )
}

/// Computes `parts` of the analysis of `graph` with `params`: the same row as
/// [`analyze_parts`] on a snapshot of the same contacts. A part that needs positions is an
/// error naming it.
pub fn analyze_graph(
    graph: &ContactGraph,
    parts: &[Part],
    params: &AnalysisParams,
) -> Result<Row, String> {
    let clock = Instant::now();
    if let Some(part) = parts.iter().find(|p| p.needs_positions()) {
        return Err(format!(
            "the `{}` analysis needs positions: analyse a snapshot, not a contact graph",
            part.name()
        ));
    }
    Ok(analyze(graph, None, parts, params, clock))
}

/// `parts` of the analysis of `graph`; `positions` (the snapshot the graph is of) only where a
/// part needs them; `clock` started when the row was asked for.
fn analyze(
    graph: &ContactGraph,
    positions: Option<&Snapshot>,
    parts: &[Part],
    params: &AnalysisParams,
    clock: Instant,
) -> Row {
    let asked = |part| parts.contains(&part);
    let located = |part| asked(part) && positions.is_some();
    let (n, edges, forces) = (graph.particles, &graph.edges, &graph.normal_forces);
    let mut row = Row {
        contacts: edges.len(),
        coordination: 2.0 * edges.len() as f64 / n.max(1) as f64,
        ..Row::default()
    };
    let centres: Vec<[f64; 3]> = match positions {
        Some(s) if asked(Part::Mst) || asked(Part::Length) => {
            s.particles.iter().map(|p| p.position).collect()
        }
        _ => Vec::new(),
    };
    if asked(Part::Networks) || located(Part::Length) {
        let networks = components(n, edges);
        if located(Part::Length) {
            let largest: Vec<usize> = (0..n).filter(|&k| networks.labels[k] == 0).collect();
            row.length_scale = Some(largest_extent(&centres, &largest));
        }
        if asked(Part::Networks) {
            row.networks = Some(NetworkSummary {
                count: networks.count,
                largest: networks.largest,
                rest: networks.rest,
            });
        }
    }
    if asked(Part::Strong) {
        row.strong = Some(strong_subnetwork(n, edges, forces));
    }
    let f = if asked(Part::Pdf) || located(Part::Correlation) {
        normalised(forces)
    } else {
        Vec::new()
    };
    if asked(Part::Pdf) {
        row.fit = Some(fit_pdf(&histogram(&f, params.pdf_bin_width), Model::Eq11));
    }
    if located(Part::Mst) {
        let result = multipass(&centres, edges, params.passes, params.elongation);
        row.mst_edges = Some(result.passes.iter().map(|p| p.largest.edges).collect());
    }
    if let Some(s) = positions.filter(|_| asked(Part::Correlation)) {
        let points: Vec<[f64; 3]> = s.contacts.iter().map(|c| c.point).collect();
        row.correlation = Some(force_correlation(&points, &f, params.correlation));
    }
    row.wall_seconds = clock.elapsed().as_secs_f64();
    row
}

/// The header of `analysis.csv` for `passes` MST passes (units: docs/analysis.md).
pub fn header(passes: usize) -> Vec<String> {
    let mut names: Vec<String> = [
        "t",
        "cycle",
        "contacts",
        "coordination",
        "networks",
        "largest_particles",
        "largest_edges",
        "largest_coordination",
        "rest_networks",
        "rest_edges",
        "strong_networks",
        "strong_largest_particles",
        "strong_largest_edges",
        "mean_fn",
        "eq11_a",
        "eq11_a_err",
        "eq11_b",
        "eq11_b_err",
        "eq11_beta",
        "eq11_beta_err",
    ]
    .map(String::from)
    .to_vec();
    names.extend((1..=passes).map(|k| format!("mst_edges_{k}")));
    names.push("length_scale".into());
    names.push("wall_s".into());
    names
}

/// Shortest text that reads back as the same f64.
fn number(x: f64) -> String {
    format!("{x:e}")
}

/// The row's cells in `header(passes)` order; `cycle` is None without vibration.
pub fn cells(t: f64, cycle: Option<f64>, row: &Row, passes: usize) -> Vec<String> {
    let empty = |k: usize| vec![String::new(); k];
    let mut cells = vec![
        number(t),
        cycle.map(number).unwrap_or_default(),
        row.contacts.to_string(),
        number(row.coordination),
    ];
    match &row.networks {
        Some(n) => cells.extend([
            n.count.to_string(),
            n.largest.particles.to_string(),
            n.largest.edges.to_string(),
            number(n.largest.coordination),
            n.rest.count.to_string(),
            n.rest.edges.to_string(),
        ]),
        None => cells.extend(empty(6)),
    }
    match &row.strong {
        Some(s) => cells.extend([
            s.count.to_string(),
            s.largest.particles.to_string(),
            s.largest.edges.to_string(),
            number(s.mean_fn),
        ]),
        None => cells.extend(empty(4)),
    }
    match &row.fit {
        Some(Some(f)) => cells.extend([f.a, f.a_err, f.b, f.b_err, f.beta, f.beta_err].map(number)),
        _ => cells.extend(empty(6)),
    }
    match &row.mst_edges {
        Some(edges) => cells.extend(edges.iter().map(usize::to_string)),
        None => cells.extend(empty(passes)),
    }
    cells.push(row.length_scale.map(number).unwrap_or_default());
    cells.push(number(row.wall_seconds));
    cells
}

/// The header of `analysis_correlation.csv`: one row per (time, bin).
pub const CORRELATION_HEADER: [&str; 5] = ["t", "cycle", "r", "correlation", "pairs"];

/// The correlation's rows at one time (bins without pairs are left out).
pub fn correlation_cells(t: f64, cycle: Option<f64>, c: &Correlation) -> Vec<Vec<String>> {
    (0..c.r.len())
        .filter(|&k| c.pairs[k] > 0)
        .map(|k| {
            vec![
                number(t),
                cycle.map(number).unwrap_or_default(),
                number(c.r[k]),
                number(c.value[k]),
                c.pairs[k].to_string(),
            ]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::analyze;
    use crate::{Contact, Particle};

    /// Two jittered cubic lattices of touching spheres, forces varying from contact to contact.
    fn lattice_snapshot() -> Snapshot {
        let mut snapshot = Snapshot::default();
        let side = 9;
        for k in 0..side * side * side {
            let (x, y, z) = (k % side, (k / side) % side, k / (side * side));
            let jitter = ((k * 7919) % 13) as f64 * 1e-3;
            snapshot.particles.push(Particle {
                id: k as i64 + 1,
                radius: 0.5,
                // A gap after the fifth layer: two networks.
                position: [
                    x as f64 * 0.99 + jitter + if x >= 5 { 0.5 } else { 0.0 },
                    y as f64 * 0.99,
                    z as f64 * 0.99,
                ],
            });
        }
        let n = snapshot.particles.len();
        for i in 0..n {
            for j in i + 1..n {
                let (p, q) = (
                    snapshot.particles[i].position,
                    snapshot.particles[j].position,
                );
                let d = crate::snapshot::distance(p, q);
                if d < 1.0 && (i * 31 + j * 17) % 5 != 0 {
                    snapshot.contacts.push(Contact {
                        i,
                        j,
                        normal_force: 0.2 + ((i * 13 + j * 7) % 41) as f64 * 0.1,
                        point: std::array::from_fn(|a| 0.5 * (p[a] + q[a])),
                    });
                }
            }
        }
        snapshot
    }

    #[test]
    fn a_row_of_every_part_equals_the_whole_analysis() {
        let snapshot = lattice_snapshot();
        let params = AnalysisParams::default();
        let whole = analyze(&snapshot, &params);
        let row = analyze_parts(&snapshot, &Part::ALL, &params);
        assert_eq!(row.contacts, whole.contacts);
        assert_eq!(row.coordination, whole.coordination);
        let networks = row.networks.expect("asked");
        assert_eq!(networks.count, whole.networks.count);
        assert_eq!(networks.largest, whole.networks.largest);
        assert_eq!(networks.rest, whole.networks.rest);
        let strong = row.strong.expect("asked");
        assert_eq!(
            (strong.count, strong.largest, strong.mean_fn),
            (
                whole.strong.count,
                whole.strong.largest,
                whole.strong.mean_fn
            )
        );
        let fit = row.fit.expect("asked").expect("fitted");
        let reference = whole.pdf.fit.expect("fitted");
        assert_eq!(
            (fit.a, fit.b, fit.beta),
            (reference.a, reference.b, reference.beta)
        );
        let edges: Vec<usize> = whole.mst.passes.iter().map(|p| p.largest.edges).collect();
        assert_eq!(row.mst_edges.expect("asked"), edges);
        let correlation = row.correlation.expect("asked");
        assert_eq!(correlation.pairs, whole.correlation.pairs);
        let bits = |c: &Correlation| c.value.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&correlation), bits(&whole.correlation));
        assert_eq!(row.length_scale, Some(whole.length_scale));
        assert!(whole.networks.count > 1 && edges.iter().all(|&e| e > 0));
    }

    #[test]
    fn parts_not_asked_for_are_empty_cells() {
        let snapshot = lattice_snapshot();
        let params = AnalysisParams::default();
        let row = analyze_parts(&snapshot, &[Part::Strong], &params);
        assert!(row.networks.is_none() && row.fit.is_none() && row.mst_edges.is_none());
        let cells = cells(1.5, None, &row, params.passes);
        let names = header(params.passes);
        assert_eq!(cells.len(), names.len());
        let cell = |name: &str| &cells[names.iter().position(|n| n == name).unwrap()];
        assert_eq!(cell("cycle"), "");
        assert_eq!(cell("networks"), "");
        assert_eq!(cell("mst_edges_5"), "");
        assert_eq!(
            cell("strong_networks"),
            &row.strong.unwrap().count.to_string()
        );
        assert_eq!(cell("contacts"), &snapshot.contacts.len().to_string());
    }

    #[test]
    fn the_contact_graph_alone_gives_the_snapshot_s_row_and_refuses_parts_with_positions() {
        let snapshot = lattice_snapshot();
        let params = AnalysisParams::default();
        let parts = [Part::Networks, Part::Strong, Part::Pdf];
        let graph = ContactGraph::of(&snapshot);
        let from_graph = analyze_graph(&graph, &parts, &params).unwrap();
        let from_snapshot = analyze_parts(&snapshot, &parts, &params);
        let cells = |row: &Row| {
            let mut c = super::cells(0.5, Some(0.1), row, params.passes);
            c.pop(); // wall_s
            c
        };
        assert_eq!(cells(&from_graph), cells(&from_snapshot));
        assert!(from_graph.networks.unwrap().count > 1 && from_graph.fit.is_some());
        for part in [Part::Mst, Part::Correlation, Part::Length] {
            let err = analyze_graph(&graph, &[Part::Networks, part], &params).unwrap_err();
            assert!(err.contains(&format!("`{}`", part.name())), "{err}");
        }
    }

    #[test]
    fn an_unknown_part_names_the_known_ones() {
        assert_eq!(Part::parse("mst"), Ok(Part::Mst));
        let err = Part::parse("msts").unwrap_err();
        assert!(
            err.contains("`msts`")
                && err.contains("networks, strong, pdf, mst, correlation, length"),
            "{err}"
        );
    }
}
