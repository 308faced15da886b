//! PDF fits on synthetic samples, the LAMMPS sample's stated numbers, and reader errors.

use bnp_analysis::fit::{fit_pdf, Model};
use bnp_analysis::pdf::histogram;
use bnp_analysis::read::{read_bnp, read_lammps, DEFAULT_LAMMPS_COLUMNS};
use bnp_analysis::report::{analyze, AnalysisParams};
use bnp_analysis::AnalysisError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

/// Eq. 11 without its normalisation a.
fn shape(b: f64, beta: f64, f: f64) -> f64 {
    (1.0 - b * (-f * f).exp()) * (-beta * f).exp()
}

#[test]
fn eq11_fit_recovers_known_parameters_from_samples() {
    let (b, beta) = (0.75, 1.5);
    // a normalises the density: 1 / integral of the shape (Simpson on [0, 40]).
    let n = 40_000;
    let h = 40.0 / n as f64;
    let integral: f64 = (0..=n)
        .map(|k| {
            let w = if k == 0 || k == n {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            w * shape(b, beta, k as f64 * h)
        })
        .sum::<f64>()
        * h
        / 3.0;
    let a = 1.0 / integral;
    // Rejection sampling from an exponential envelope e^(-beta f) >= shape.
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut samples = Vec::new();
    while samples.len() < 200_000 {
        let f = -(1.0 - rng.random::<f64>()).ln() / beta;
        if rng.random::<f64>() < 1.0 - b * (-f * f).exp() {
            samples.push(f);
        }
    }
    let fit = fit_pdf(&histogram(&samples, 0.1), Model::Eq11).expect("fit converges");
    println!("true a = {a:.4}, b = {b}, beta = {beta}; fit {fit:?}");
    for (name, value, err, truth) in [
        ("a", fit.a, fit.a_err, a),
        ("b", fit.b, fit.b_err, b),
        ("beta", fit.beta, fit.beta_err, beta),
    ] {
        assert!(
            err > 0.0 && err < 0.05 * truth,
            "{name}: error {err} must be small and positive"
        );
        assert!(
            (value - truth).abs() < 3.0 * err,
            "{name} = {value} ± {err}, true {truth}"
        );
    }
    assert!(
        fit.reduced_chi_square < 2.0,
        "a good fit: reduced chi-square {}",
        fit.reduced_chi_square
    );
}

#[test]
fn eq13_fit_recovers_a_shift() {
    let (b, beta, shift) = (0.8, 1.4, 0.3);
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let mut samples = Vec::new();
    while samples.len() < 200_000 {
        let x = -(1.0 - rng.random::<f64>()).ln() / beta;
        // Density ∝ (1 - b e^(-x^2)) e^(-beta x) on x >= 0, shifted by `shift`.
        if rng.random::<f64>() < 1.0 - b * (-x * x).exp() {
            samples.push(x + shift);
        }
    }
    let fit = fit_pdf(&histogram(&samples, 0.05), Model::Eq13).expect("fit converges");
    println!("{fit:?}");
    assert!(
        (fit.alpha.unwrap() - shift).abs() < 3.0 * fit.alpha_err.unwrap().max(0.01),
        "alpha = {:?} ± {:?}",
        fit.alpha,
        fit.alpha_err
    );
    assert!(
        (fit.beta - beta).abs() < 3.0 * fit.beta_err.max(0.01),
        "beta = {} ± {}",
        fit.beta,
        fit.beta_err
    );
}

fn sample(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures/lammps-sample")
        .join(name)
}

#[test]
fn lammps_sample_gives_the_numbers_its_readme_states() {
    // The two files in either order.
    let snapshot = read_lammps(
        &sample("contacts.dump"),
        &sample("particles.dump"),
        DEFAULT_LAMMPS_COLUMNS,
        None,
    )
    .unwrap();
    let reversed = read_lammps(
        &sample("particles.dump"),
        &sample("contacts.dump"),
        DEFAULT_LAMMPS_COLUMNS,
        Some(120000),
    )
    .unwrap();
    assert_eq!(snapshot.contacts, reversed.contacts);
    let a = analyze(&snapshot, &AnalysisParams::default());
    assert_eq!(a.particles, 501);
    assert_eq!(a.contacts, 1044);
    assert!((a.coordination - 4.168).abs() < 5e-4);
    assert_eq!(
        (
            a.networks.count,
            a.networks.largest.particles,
            a.networks.largest.edges
        ),
        (1, 494, 1044)
    );
    assert!((a.strong.mean_fn - 6.0548).abs() < 5e-5);
    assert_eq!(
        (
            a.strong.count,
            a.strong.largest.particles,
            a.strong.largest.edges
        ),
        (4, 243, 339)
    );
    let edges: Vec<usize> = a.mst.passes.iter().map(|p| p.largest.edges).collect();
    assert_eq!(edges, vec![493, 940, 1022, 1023, 1024]);
    assert!(a.mst.passes.iter().all(|p| p.largest.particles == 494));
    assert!((a.length_scale - 11.970).abs() < 5e-4);
}

#[test]
fn lammps_column_map_can_use_fn_only() {
    let map = "id1,id2,_,fn,_,_,_,_,_,_";
    let by_fn = read_lammps(
        &sample("particles.dump"),
        &sample("contacts.dump"),
        map,
        None,
    )
    .unwrap();
    let by_projection = read_lammps(
        &sample("particles.dump"),
        &sample("contacts.dump"),
        DEFAULT_LAMMPS_COLUMNS,
        None,
    )
    .unwrap();
    assert_eq!(by_fn.contacts.len(), by_projection.contacts.len());
    for (x, y) in by_fn.contacts.iter().zip(&by_projection.contacts) {
        assert!(
            (x.normal_force - y.normal_force).abs() < 1e-6 * x.normal_force.max(1.0),
            "the normal vector is fn along the branch"
        );
    }
}

/// Writes `text` to a temporary file named `name`.
fn temp_file(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn message(result: Result<impl std::fmt::Debug, AnalysisError>) -> String {
    result.expect_err("bad input must be refused").to_string()
}

#[test]
fn bad_lammps_input_names_file_line_and_column() {
    let dir = tempfile_dir("lammps");
    let particles = std::fs::read_to_string(sample("particles.dump")).unwrap();
    let contacts = std::fs::read_to_string(sample("contacts.dump")).unwrap();
    let truncated = temp_file(
        &dir,
        "truncated.dump",
        &contacts.lines().take(100).collect::<Vec<_>>().join("\n"),
    );
    let m = message(read_lammps(
        &sample("particles.dump"),
        &truncated,
        DEFAULT_LAMMPS_COLUMNS,
        None,
    ));
    assert!(
        m.contains("truncated.dump") && m.contains("truncated") && m.contains("1044 rows"),
        "{m}"
    );

    let no_radius = temp_file(
        &dir,
        "no_radius.dump",
        &particles.replace("id type radius mass", "id type size mass"),
    );
    let m = message(read_lammps(
        &no_radius,
        &sample("contacts.dump"),
        DEFAULT_LAMMPS_COLUMNS,
        None,
    ));
    assert!(
        m.contains("no_radius.dump") && m.contains("`radius`"),
        "{m}"
    );

    let unknown_id = temp_file(
        &dir,
        "unknown_id.dump",
        &contacts.replacen("150 66 ", "150 9999 ", 1),
    );
    let m = message(read_lammps(
        &sample("particles.dump"),
        &unknown_id,
        DEFAULT_LAMMPS_COLUMNS,
        None,
    ));
    assert!(
        m.contains("unknown_id.dump, line 10") && m.contains("column 2") && m.contains("9999"),
        "{m}"
    );

    let nan = temp_file(
        &dir,
        "nan.dump",
        &contacts.replacen("15.1588689105", "nan", 1),
    );
    let m = message(read_lammps(
        &sample("particles.dump"),
        &nan,
        DEFAULT_LAMMPS_COLUMNS,
        None,
    ));
    assert!(
        m.contains("nan.dump, line 10") && m.contains("c_pf[2]") && m.contains("finite"),
        "{m}"
    );

    let m = message(read_lammps(
        &sample("particles.dump"),
        &sample("contacts.dump"),
        "id1,id2,fn",
        None,
    ));
    assert!(m.contains("names 3 columns") && m.contains("has 10"), "{m}");
    let m = message(read_lammps(
        &sample("particles.dump"),
        &sample("contacts.dump"),
        DEFAULT_LAMMPS_COLUMNS,
        Some(5),
    ));
    assert!(m.contains("no timestep 5") && m.contains("120000"), "{m}");
}

#[test]
fn lammps_file_with_several_timesteps_picks_the_requested_one() {
    let dir = tempfile_dir("multi");
    let particles = std::fs::read_to_string(sample("particles.dump")).unwrap();
    let contacts = std::fs::read_to_string(sample("contacts.dump")).unwrap();
    // Timestep 100 first with an empty contact list, then the real one.
    let empty = "ITEM: TIMESTEP\n100\nITEM: NUMBER OF ENTRIES\n0\nITEM: BOX BOUNDS ff ff mm\n0 1\n0 1\n0 1\nITEM: ENTRIES c_pl[1] c_pl[2] c_pf[1] c_pf[2] c_pf[3] c_pf[4] c_pf[5] c_pf[6] c_pf[7] c_pf[8]\n";
    let two_contacts = temp_file(&dir, "c.dump", &format!("{empty}{contacts}"));
    let two_particles = temp_file(
        &dir,
        "p.dump",
        &format!("{}{particles}", particles.replacen("120000", "100", 1)),
    );
    let early = read_lammps(
        &two_particles,
        &two_contacts,
        DEFAULT_LAMMPS_COLUMNS,
        Some(100),
    )
    .unwrap();
    assert!(early.contacts.is_empty());
    let late = read_lammps(
        &two_particles,
        &two_contacts,
        DEFAULT_LAMMPS_COLUMNS,
        Some(120000),
    )
    .unwrap();
    assert_eq!(late.contacts.len(), 1044);
}

#[test]
fn bad_bnp_input_names_file_line_and_column() {
    let dir = tempfile_dir("bnp");
    let particles = temp_file(
        &dir,
        "particles_1.000.csv",
        "id,species,x,y,z,radius\n1,small,0,0,0.5,0.5\n2,small,0,0,1.49,0.5\n",
    );
    let good = temp_file(
        &dir,
        "contacts_1.000.csv",
        "i,j,kind,px,py,pz,fn\n2,1,particle,0,0,1,2.0\n1,-2,base,0,0,0,1.0\n",
    );
    let snapshot = read_bnp(&particles, &good).unwrap();
    assert_eq!(
        snapshot.contacts.len(),
        1,
        "wall and base contacts are not network edges"
    );
    let unknown = temp_file(
        &dir,
        "unknown.csv",
        "i,j,kind,px,py,pz,fn\n2,7,particle,0,0,1,2.0\n",
    );
    let m = message(read_bnp(&particles, &unknown));
    assert!(
        m.contains("unknown.csv, line 2") && m.contains("`j`") && m.contains("id 7"),
        "{m}"
    );
    let missing = temp_file(
        &dir,
        "missing.csv",
        "i,j,kind,px,py,pz\n2,1,particle,0,0,1\n",
    );
    let m = message(read_bnp(&particles, &missing));
    assert!(
        m.contains("missing.csv") && m.contains("missing column `fn`"),
        "{m}"
    );
    let nan = temp_file(
        &dir,
        "nan.csv",
        "i,j,kind,px,py,pz,fn\n2,1,particle,0,NaN,1,2.0\n",
    );
    let m = message(read_bnp(&particles, &nan));
    assert!(m.contains("nan.csv, line 2") && m.contains("`py`"), "{m}");
    let truncated = temp_file(
        &dir,
        "truncated.csv",
        "i,j,kind,px,py,pz,fn\n2,1,particle,0,0\n",
    );
    let m = message(read_bnp(&particles, &truncated));
    assert!(m.contains("truncated.csv, line 2"), "{m}");
}

fn tempfile_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bnp-analysis-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
