//! Two states of the same bed side by side (`bnp diff`): each particle's position, velocity
//! and spin, and each contact's normal and tangential force, matched by particle ids (and by
//! boundary for a boundary contact), with quantiles, the worst entries by name, and the
//! contacts each side has that the other has not.
//!
//! A state comes from a CSV pair with named columns (bnp's snapshot files, or a user's own
//! code's output written with the same names) or from a LAMMPS `dump custom` + `dump local`
//! pair. Nothing here knows a simulator's frame: a caller that knows one (a deck bnp exported
//! runs in its container's frame) moves the state with [`State::shift`] first.

use crate::read::{parse_column_map, read_csv, read_lammps_dump, DumpFrame};
use crate::snapshot::AnalysisError;
use serde::Serialize;
use std::collections::HashMap;
use std::path::Path;

/// One particle of a state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParticleState {
    /// The particle's id.
    pub id: i64,
    /// Centre, d0.
    pub position: [f64; 3],
    /// Velocity, d0/t0, where the source has it.
    pub velocity: Option<[f64; 3]>,
    /// Angular velocity, 1/t0, where the source has it.
    pub spin: Option<[f64; 3]>,
    /// The force on the particle (contacts, weight, drag), m0 g, where the source has it.
    pub force: Option<[f64; 3]>,
    /// The torque on it, m0 g d0, where the source has it.
    pub torque: Option<[f64; 3]>,
    /// Its mass, m0, where the source has it (a moving frame's fictitious force needs it).
    pub mass: Option<f64>,
}

/// One contact of a state, keyed so that both codes' records of it meet: a pair as (lower
/// id, higher id) with the forces on the lower id's particle; a boundary contact as
/// (particle id, the boundary's negative id).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactState {
    /// The particle (the lower id of a pair).
    pub i: i64,
    /// The other particle (the higher id), or a negative boundary id.
    pub j: i64,
    /// Signed normal force, m0 g (positive: repulsive).
    pub normal_force: f64,
    /// Tangential force on particle `i`, m0 g, where the source has it.
    pub tangential: Option<[f64; 3]>,
}

impl ContactState {
    /// The contact of particle `i` with `j` as a record gives it (forces on `i`), keyed.
    pub fn keyed(i: i64, j: i64, normal_force: f64, tangential: Option<[f64; 3]>) -> Self {
        if j >= 0 && j < i {
            ContactState {
                i: j,
                j: i,
                normal_force,
                tangential: tangential.map(|t| t.map(|c| -c)),
            }
        } else {
            ContactState {
                i,
                j,
                normal_force,
                tangential,
            }
        }
    }

    /// |F| = sqrt(fn^2 + |ft|^2), m0 g: the scale of a relative force difference.
    fn magnitude(&self) -> f64 {
        let t = self.tangential.unwrap_or([0.0; 3]);
        (self.normal_force.powi(2) + t.iter().map(|c| c * c).sum::<f64>()).sqrt()
    }
}

/// A bed at one time: its particles and contacts.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct State {
    /// Every particle.
    pub particles: Vec<ParticleState>,
    /// Every contact the source lists.
    pub contacts: Vec<ContactState>,
    /// The source's timestep, where it has one (a LAMMPS dump).
    pub step: Option<i64>,
}

impl State {
    /// The same state seen from a frame displaced by `dz` (d0), moving at `dvz` (d0/t0) and
    /// accelerating at `daz` (d0/t0^2) along z: a deck run in its container's frame back in the
    /// lab frame (its forces lose the fictitious -m a).
    pub fn shift(mut self, [dz, dvz, daz]: [f64; 3]) -> State {
        for p in &mut self.particles {
            p.position[2] += dz;
            if let Some(v) = &mut p.velocity {
                v[2] += dvz;
            }
            if let (Some(f), Some(m)) = (&mut p.force, p.mass) {
                f[2] += m * daz;
            }
        }
        self
    }

    /// Whether the state lists contacts with boundaries (a LAMMPS local dump lists pairs only).
    fn has_boundary_contacts(&self) -> bool {
        self.contacts.iter().any(|c| c.j < 0)
    }
}

fn vector(
    cells: &[String],
    at: &[usize],
    path: &Path,
    line: usize,
    names: [&str; 3],
) -> Result<Option<[f64; 3]>, AnalysisError> {
    if at.iter().any(|&k| cells[k].trim().is_empty()) {
        return Ok(None);
    }
    let mut v = [0.0; 3];
    for (c, (&k, name)) in v.iter_mut().zip(at.iter().zip(names)) {
        *c = crate::read::parse_number(path, line, name, &cells[k])?;
    }
    Ok(Some(v))
}

/// Reads a state from CSV files with named columns: particles `id,x,y,z` and, where given,
/// `vx,vy,vz`, `wx,wy,wz`, the force `fx,fy,fz`, the torque `tqx,tqy,tqz` and `mass`; contacts `i,j,fn` (j negative for a boundary) and the
/// tangential force as `ftx,fty,ftz`, or (bnp's contact files) the force on i `fx,fy,fz`
/// with the unit normal `nx,ny,nz`, ft = f - fn n.
pub fn read_csv_state(particles: &Path, contacts: Option<&Path>) -> Result<State, AnalysisError> {
    const P: [&str; 17] = [
        "id", "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "fx", "fy", "fz", "tqx", "tqy",
        "tqz", "mass",
    ];
    let mut state = State::default();
    for (line, cells) in read_csv(particles, &P[..4], &P[4..])? {
        let number = |k: usize| crate::read::parse_number(particles, line, P[k], &cells[k]);
        state.particles.push(ParticleState {
            id: crate::read::parse_id(particles, line, "id", &cells[0])?,
            position: [number(1)?, number(2)?, number(3)?],
            velocity: vector(&cells, &[4, 5, 6], particles, line, ["vx", "vy", "vz"])?,
            spin: vector(&cells, &[7, 8, 9], particles, line, ["wx", "wy", "wz"])?,
            force: vector(&cells, &[10, 11, 12], particles, line, ["fx", "fy", "fz"])?,
            torque: vector(
                &cells,
                &[13, 14, 15],
                particles,
                line,
                ["tqx", "tqy", "tqz"],
            )?,
            mass: match cells[16].trim() {
                "" => None,
                text => Some(crate::read::parse_number(particles, line, "mass", text)?),
            },
        });
    }
    let Some(path) = contacts else {
        return Ok(state);
    };
    const C: [&str; 12] = [
        "i", "j", "fn", "ftx", "fty", "ftz", "fx", "fy", "fz", "nx", "ny", "nz",
    ];
    for (line, cells) in read_csv(path, &C[..3], &C[3..])? {
        let normal_force = crate::read::parse_number(path, line, "fn", &cells[2])?;
        let given = vector(&cells, &[3, 4, 5], path, line, ["ftx", "fty", "ftz"])?;
        let tangential = match given {
            Some(t) => Some(t),
            None => {
                let f = vector(&cells, &[6, 7, 8], path, line, ["fx", "fy", "fz"])?;
                let n = vector(&cells, &[9, 10, 11], path, line, ["nx", "ny", "nz"])?;
                f.zip(n)
                    .map(|(f, n)| [0, 1, 2].map(|k| f[k] - normal_force * n[k]))
            }
        };
        state.contacts.push(ContactState::keyed(
            crate::read::parse_id(path, line, "i", &cells[0])?,
            crate::read::parse_id(path, line, "j", &cells[1])?,
            normal_force,
            tangential,
        ));
    }
    Ok(state)
}

/// The frame of a dump at `step` (the last without one).
fn frame_at<'a>(
    frames: &'a [DumpFrame],
    step: Option<i64>,
    path: &Path,
) -> Result<&'a DumpFrame, AnalysisError> {
    crate::read::pick_frame(frames, step, path)
}

/// Reads a state from a LAMMPS `dump custom` (columns by name: `id x y z`, and where present
/// `vx vy vz`, `omegax omegay omegaz`, `fx fy fz`, `tqx tqy tqz` and `mass`) and optionally a `dump local` of pairs mapped by
/// `column_map` (as `bnp analyze --lammps-columns`; `ftx,fty,ftz` give the tangential force),
/// at timestep `step` (default: the atoms dump's last).
pub fn read_lammps_state(
    atoms: &Path,
    local: Option<&Path>,
    column_map: &str,
    step: Option<i64>,
) -> Result<State, AnalysisError> {
    let frames = read_lammps_dump(atoms)?;
    let frame = frame_at(&frames, step, atoms)?;
    if frame.local {
        return Err(AnalysisError::Usage(format!(
            "{} is a `dump local` (ITEM: ENTRIES); the particles come from a `dump custom`",
            atoms.display()
        )));
    }
    let column = |name: &str| frame.columns.iter().position(|c| c == name);
    let required = |name: &str| {
        column(name).ok_or_else(|| {
            AnalysisError::Usage(format!(
                "{}: the ATOMS header has no `{name}` column (needs id x y z)",
                atoms.display()
            ))
        })
    };
    let (id, x, y, z) = (
        required("id")?,
        required("x")?,
        required("y")?,
        required("z")?,
    );
    let triple = |names: [&str; 3]| -> Option<[usize; 3]> {
        Some([column(names[0])?, column(names[1])?, column(names[2])?])
    };
    let (v, w) = (
        triple(["vx", "vy", "vz"]),
        triple(["omegax", "omegay", "omegaz"]),
    );
    let (f, tq, mass) = (
        triple(["fx", "fy", "fz"]),
        triple(["tqx", "tqy", "tqz"]),
        column("mass"),
    );
    let mut state = State {
        step: Some(frame.timestep),
        ..State::default()
    };
    for (_, row) in &frame.rows {
        state.particles.push(ParticleState {
            id: row[id] as i64,
            position: [row[x], row[y], row[z]],
            velocity: v.map(|k| k.map(|k| row[k])),
            spin: w.map(|k| k.map(|k| row[k])),
            force: f.map(|k| k.map(|k| row[k])),
            torque: tq.map(|k| k.map(|k| row[k])),
            mass: mass.map(|k| row[k]),
        });
    }
    let Some(local) = local else {
        return Ok(state);
    };
    let names = parse_column_map(column_map)?;
    let frames = read_lammps_dump(local)?;
    let entries = frame_at(&frames, Some(frame.timestep), local)?;
    if !entries.local || names.len() != entries.columns.len() {
        return Err(AnalysisError::Usage(format!(
            "{}: expected a `dump local` with the {} columns of --lammps-columns ({}), got `{}`",
            local.display(),
            names.len(),
            names.join(","),
            entries.columns.join(" ")
        )));
    }
    let mapped = |name: &str| names.iter().position(|n| n == name);
    let position: HashMap<i64, [f64; 3]> =
        state.particles.iter().map(|p| (p.id, p.position)).collect();
    let (id1, id2) = (
        mapped("id1").expect("checked"),
        mapped("id2").expect("checked"),
    );
    let force = [mapped("fx"), mapped("fy"), mapped("fz")];
    let shear = [mapped("ftx"), mapped("fty"), mapped("ftz")];
    for (line, row) in &entries.rows {
        let (i, j) = (row[id1] as i64, row[id2] as i64);
        let normal_force = match (force, mapped("fn")) {
            ([Some(a), Some(b), Some(c)], _) => {
                let missing = |id: i64| {
                    crate::read::format_error(
                        local,
                        *line,
                        format!("atom id {id} is not in {}", atoms.display()),
                    )
                };
                let p = position.get(&i).ok_or_else(|| missing(i))?;
                let q = position.get(&j).ok_or_else(|| missing(j))?;
                let branch = [0, 1, 2].map(|k| p[k] - q[k]);
                let length = branch.iter().map(|c| c * c).sum::<f64>().sqrt();
                (row[a] * branch[0] + row[b] * branch[1] + row[c] * branch[2]) / length
            }
            (_, Some(k)) => row[k],
            _ => unreachable!("the column map is checked"),
        };
        let tangential = match shear {
            [Some(a), Some(b), Some(c)] => Some([row[a], row[b], row[c]]),
            _ => None,
        };
        state
            .contacts
            .push(ContactState::keyed(i, j, normal_force, tangential));
    }
    Ok(state)
}

/// Quantiles of one difference over the matched entries.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    /// How many entries were compared.
    pub count: usize,
    /// The median.
    pub median: f64,
    /// The 99th percentile.
    pub p99: f64,
    /// The largest.
    pub max: f64,
}

impl Spread {
    fn of(mut values: Vec<f64>) -> Option<Spread> {
        if values.is_empty() {
            return None;
        }
        values.sort_by(f64::total_cmp);
        let at = |q: f64| values[((values.len() - 1) as f64 * q).round() as usize];
        Some(Spread {
            count: values.len(),
            median: at(0.5),
            p99: at(0.99),
            max: at(1.0),
        })
    }
}

/// One of the worst entries: what it is and how far apart.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Worst {
    /// The particle (`particle 17`) or contact (`contact 17-204`, `contact 17-boundary -2`).
    pub entry: String,
    /// The difference.
    pub difference: f64,
}

/// One compared quantity: its spread and its worst entries.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Compared {
    /// The quantity and its unit.
    pub quantity: &'static str,
    /// Quantiles over the matched entries.
    pub spread: Spread,
    /// The worst entries, worst first.
    pub worst: Vec<Worst>,
    /// log10 of every difference (0 as -20), for a histogram.
    #[serde(skip)]
    pub log10: Vec<f64>,
}

fn compared(quantity: &'static str, entries: Vec<(String, f64)>, worst: usize) -> Option<Compared> {
    let spread = Spread::of(entries.iter().map(|e| e.1).collect())?;
    let log10 = entries.iter().map(|e| e.1.max(1e-20).log10()).collect();
    let mut sorted = entries;
    sorted.sort_by(|a, b| b.1.total_cmp(&a.1));
    sorted.truncate(worst);
    Some(Compared {
        quantity,
        spread,
        worst: sorted
            .into_iter()
            .map(|(entry, difference)| Worst { entry, difference })
            .collect(),
        log10,
    })
}

/// What [`diff`] found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diff {
    /// Particles in both states.
    pub particles_matched: usize,
    /// Ids only in A, then only in B.
    pub particles_only: [Vec<i64>; 2],
    /// Per-particle differences: position (d0), velocity (d0/t0), spin (1/t0), each where
    /// both sides have it.
    pub particles: Vec<Compared>,
    /// Contacts in both states.
    pub contacts_matched: usize,
    /// Contacts only in A, then only in B, as (i, j).
    pub contacts_only: [Vec<(i64, i64)>; 2],
    /// Boundary contacts left out because the other side lists none (a LAMMPS local dump
    /// lists pairs only): A's, then B's.
    pub boundary_contacts_uncompared: [usize; 2],
    /// Per-contact differences, relative to the larger of the two contacts' |F|: normal force,
    /// and tangential force where both sides have it.
    pub contacts: Vec<Compared>,
}

fn contact_name(c: (i64, i64)) -> String {
    if c.1 < 0 {
        format!("contact {}-boundary {}", c.0, c.1)
    } else {
        format!("contact {}-{}", c.0, c.1)
    }
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

/// Compares state `a` with state `b`, naming the `worst` largest differences of each quantity.
pub fn diff(a: &State, b: &State, worst: usize) -> Diff {
    let in_b: HashMap<i64, &ParticleState> = b.particles.iter().map(|p| (p.id, p)).collect();
    let in_a: HashMap<i64, &ParticleState> = a.particles.iter().map(|p| (p.id, p)).collect();
    let pairs: Vec<(&ParticleState, &ParticleState)> = (a.particles.iter())
        .filter_map(|p| Some((p, *in_b.get(&p.id)?)))
        .collect();
    let mut only_a: Vec<i64> = (a.particles.iter())
        .filter(|p| !in_b.contains_key(&p.id))
        .map(|p| p.id)
        .collect();
    let mut only_b: Vec<i64> = (b.particles.iter())
        .filter(|p| !in_a.contains_key(&p.id))
        .map(|p| p.id)
        .collect();
    only_a.sort_unstable();
    only_b.sort_unstable();
    // In the quantity's own unit: a particle's net force can be near zero (a grain at rest),
    // so no size of its own makes a fair scale.
    let per_particle = |quantity, of: fn(&ParticleState) -> Option<[f64; 3]>| {
        let entries: Vec<(String, f64)> = (pairs.iter())
            .filter_map(|(p, q)| Some((format!("particle {}", p.id), distance(of(p)?, of(q)?))))
            .collect();
        compared(quantity, entries, worst)
    };
    let particles = [
        per_particle("position (d0)", |p| Some(p.position)),
        per_particle("velocity (d0/t0)", |p| p.velocity),
        per_particle("spin (1/t0)", |p| p.spin),
        per_particle("force (m0 g)", |p| p.force),
        per_particle("torque (m0 g d0)", |p| p.torque),
    ]
    .into_iter()
    .flatten()
    .collect();

    let compare_boundaries = a.has_boundary_contacts() && b.has_boundary_contacts();
    let uncompared = |s: &State| {
        if compare_boundaries {
            0
        } else {
            s.contacts.iter().filter(|c| c.j < 0).count()
        }
    };
    let keep = |s: &State| -> HashMap<(i64, i64), ContactState> {
        (s.contacts.iter())
            .filter(|c| compare_boundaries || c.j >= 0)
            .map(|c| ((c.i, c.j), *c))
            .collect()
    };
    let (ca, cb) = (keep(a), keep(b));
    let mut matched: Vec<((i64, i64), ContactState, ContactState)> = (ca.iter())
        .filter_map(|(k, c)| Some((*k, *c, *cb.get(k)?)))
        .collect();
    matched.sort_by_key(|m| m.0);
    let mut only = [
        ca.keys()
            .filter(|k| !cb.contains_key(k))
            .copied()
            .collect::<Vec<_>>(),
        cb.keys()
            .filter(|k| !ca.contains_key(k))
            .copied()
            .collect::<Vec<_>>(),
    ];
    only.iter_mut().for_each(|o| o.sort_unstable());
    let normal = matched
        .iter()
        .map(|(k, p, q)| {
            let scale = p.magnitude().max(q.magnitude());
            (
                contact_name(*k),
                (p.normal_force - q.normal_force).abs() / scale,
            )
        })
        .collect();
    let tangential = matched
        .iter()
        .filter_map(|(k, p, q)| {
            let scale = p.magnitude().max(q.magnitude());
            Some((
                contact_name(*k),
                distance(p.tangential?, q.tangential?) / scale,
            ))
        })
        .collect();
    let contacts = [
        compared("normal force (relative to |F|)", normal, worst),
        compared("tangential force (relative to |F|)", tangential, worst),
    ]
    .into_iter()
    .flatten()
    .collect();
    Diff {
        particles_matched: pairs.len(),
        particles_only: [only_a, only_b],
        particles,
        contacts_matched: matched.len(),
        contacts_only: only,
        boundary_contacts_uncompared: [uncompared(a), uncompared(b)],
        contacts,
    }
}

impl Diff {
    /// The report as text: counts, each quantity's quantiles and its worst entries.
    pub fn text(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "particles: {} matched, {} only in A, {} only in B",
            self.particles_matched,
            self.particles_only[0].len(),
            self.particles_only[1].len()
        );
        let _ = writeln!(
            s,
            "contacts: {} matched, {} only in A, {} only in B",
            self.contacts_matched,
            self.contacts_only[0].len(),
            self.contacts_only[1].len()
        );
        for (side, n) in ["A", "B"].iter().zip(self.boundary_contacts_uncompared) {
            if n > 0 {
                let _ = writeln!(s, "  {n} boundary contacts of {side} not compared: the other side lists none (a LAMMPS local dump lists pairs only)");
            }
        }
        for (side, only) in ["A", "B"].iter().zip(&self.contacts_only) {
            if !only.is_empty() {
                let names: Vec<String> = only.iter().take(5).map(|&c| contact_name(c)).collect();
                let more = if only.len() > 5 { ", ..." } else { "" };
                let _ = writeln!(s, "  only in {side}: {}{more}", names.join(", "));
            }
        }
        for c in self.particles.iter().chain(&self.contacts) {
            let q = c.spread;
            let _ = writeln!(
                s,
                "{:<36} median {:.2e}  99th pct {:.2e}  max {:.2e}  ({} compared)",
                c.quantity, q.median, q.p99, q.max, q.count
            );
            let worst: Vec<String> = c
                .worst
                .iter()
                .map(|w| format!("{} {:.2e}", w.entry, w.difference))
                .collect();
            if !worst.is_empty() {
                let _ = writeln!(s, "  worst: {}", worst.join(", "));
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn particle(id: i64, x: f64) -> ParticleState {
        ParticleState {
            id,
            position: [x, 0.0, 0.0],
            velocity: Some([0.0, 0.0, x]),
            spin: None,
            force: None,
            torque: None,
            mass: None,
        }
    }

    #[test]
    fn a_pair_meets_its_reversed_record_and_differences_are_named() {
        let a = State {
            particles: vec![particle(1, 0.0), particle(2, 1.0), particle(3, 2.0)],
            contacts: vec![
                ContactState::keyed(1, 2, 10.0, Some([1.0, 0.0, 0.0])),
                ContactState::keyed(3, -2, 4.0, None),
            ],
            step: None,
        };
        let b = State {
            particles: vec![particle(2, 1.0 + 1e-9), particle(1, 0.0), particle(4, 5.0)],
            // The same pair recorded from particle 2: the force on 2 is minus that on 1.
            contacts: vec![
                ContactState::keyed(2, 1, 10.0 + 1e-6, Some([-1.0, 0.0, 0.0])),
                ContactState::keyed(2, 4, 1.0, None),
            ],
            step: None,
        };
        let d = diff(&a, &b, 2);
        assert_eq!(d.particles_matched, 2);
        assert_eq!(d.particles_only, [vec![3], vec![4]]);
        let position = &d.particles[0];
        assert!((position.spread.max - 1e-9).abs() < 1e-15);
        assert_eq!(position.worst[0].entry, "particle 2");
        assert_eq!(d.contacts_matched, 1);
        assert_eq!(d.contacts_only, [vec![], vec![(2, 4)]]);
        // A lists a boundary contact, B none: left out, and said.
        assert_eq!(d.boundary_contacts_uncompared, [1, 0]);
        let normal = &d.contacts[0];
        let scale = (10.0f64 + 1e-6).hypot(1.0);
        assert!((normal.spread.max - 1e-6 / scale).abs() < 1e-15);
        assert_eq!(
            d.contacts[1].spread.max, 0.0,
            "the tangential forces agree once keyed"
        );
        assert!(d.text().contains("only in B: contact 2-4"));
    }
}
