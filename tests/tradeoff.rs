//! The quick trade-off bench on a reduced run of the small bed: every column is there, every
//! setting has a row, and the reference row is the reference. No timing is asserted.

use assert_cmd::Command;
use bnp::bench::tradeoff::{ladder, COLUMNS};

#[test]
fn quick_tradeoff_writes_every_column_for_every_setting() {
    let out = tempfile::tempdir().unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    Command::cargo_bin("bnp")
        .unwrap()
        .current_dir(root)
        .args(["bench", "tradeoff", "scenes/small_bed.toml", "--quick"])
        .args([
            "--cycles", "0.02", "--seeds", "2", "--rest", "0.05", "--out",
        ])
        .arg(out.path())
        .assert()
        .success();
    let csv = std::fs::read_to_string(out.path().join("tradeoff.csv")).unwrap();
    let mut reader = csv::Reader::from_reader(csv.as_bytes());
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(header, COLUMNS);
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), ladder(4.97e-3, true).len());
    let column = |name: &str| COLUMNS.iter().position(|c| *c == name).unwrap();
    assert_eq!(&rows[0][column("mode")], "dem");
    assert!(rows.iter().any(|r| &r[column("mode")] == "impulse"));
    for row in &rows {
        assert_eq!(row.len(), COLUMNS.len());
        // A setting whose every seed a guard stopped reports NaN curves, and says so.
        let cost: f64 = row[column("wall_s_per_cycle")].parse().unwrap();
        let all_stopped = row[column("stopped_seeds")].starts_with("2:");
        assert!(cost > 0.0 || (cost.is_nan() && all_stopped), "{row:?}");
        for name in ["restitution", "contact_time_t0", "base_force_over_weight"] {
            let v: f64 = row[column(name)].parse().unwrap();
            assert!(v.is_finite(), "{name} of {row:?}");
        }
    }
    // The reference row (dem at t_c/50) against the paper: Eq. 9's small-small e_n = 0.9054
    // and Eq. 10's t_c = 4.970e-3 (Table I), to the 0.4% and 1.1% a t_c/50 collision gives
    // (tests/restitution.rs measures 0.04% and 0.11%).
    let value = |row: &csv::StringRecord, name: &str| -> f64 { row[column(name)].parse().unwrap() };
    let e = value(&rows[0], "restitution");
    assert!((e / 0.9054 - 1.0).abs() < 4e-3, "reference e_n {e}");
    let tc = value(&rows[0], "contact_time_t0");
    assert!((tc / 4.970e-3 - 1.0).abs() < 1.1e-2, "reference t_c {tc}");
    // Every other row is measured against it: a coarser dem step errs (a signed relative
    // error), and says by how much.
    let coarse = (rows.iter().skip(1))
        .filter(|r| &r[column("mode")] == "dem")
        .map(|r| value(r, "restitution_rel_error"))
        .collect::<Vec<f64>>();
    assert!(
        !coarse.is_empty() && coarse.iter().all(|&x| x.abs() > 0.0),
        "{coarse:?}"
    );
    // The reference row compares with itself.
    for name in [
        "restitution_rel_error",
        "contact_time_rel_error",
        "coordination_rms_error",
        "pdf_l1_distance",
    ] {
        let v: f64 = rows[0][column(name)].parse().unwrap();
        assert_eq!(v, 0.0, "{name}");
    }
    let markdown = std::fs::read_to_string(out.path().join("tradeoff.md")).unwrap();
    assert!(markdown.starts_with(&format!("| {} |", COLUMNS.join(" | "))));
    // The plot has its axes and a labelled point per setting that ran.
    let svg = std::fs::read_to_string(out.path().join("pareto.svg")).unwrap();
    assert!(
        svg.contains("wall seconds per simulated cycle"),
        "the cost axis"
    );
    for row in rows.iter().filter(|r| value(r, "wall_s_per_cycle") > 0.0) {
        let label = &row[column("setting")];
        assert!(svg.contains(label), "{label} drawn");
    }
}
