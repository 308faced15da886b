//! The reference pages cannot drift from the code: every option a command's `--help` lists is
//! in its section of `docs/commands.md`, every scene key is in `docs/scene-format.md`, every
//! `series.csv` column has its row in `docs/outputs.md`, and every relative link of the README
//! and the docs reaches a file.

use assert_cmd::Command;
use bnp::boundary::{BoundaryParams, MotionKind, MotionParams, ShapeKind};
use bnp::output::SeriesColumn;
use bnp::Scene;
use std::collections::BTreeSet;
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn page(name: &str) -> String {
    let path = root().join("docs").join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Every leaf command of the binary, as `bnp --help` and each group's `--help` list them.
fn commands() -> Vec<Vec<String>> {
    let listed = |args: &[String]| -> Vec<String> {
        let out = Command::cargo_bin("bnp")
            .unwrap()
            .args(args)
            .arg("--help")
            .output()
            .unwrap();
        let text = String::from_utf8(out.stdout).unwrap();
        let section = text.split("Commands:").nth(1).unwrap_or("");
        let section = section.split("\n\n").next().unwrap_or("");
        (section.lines())
            .filter_map(|l| l.split_whitespace().next())
            .filter(|c| *c != "help")
            .map(String::from)
            .collect()
    };
    let mut leaves = Vec::new();
    let mut stack: Vec<Vec<String>> = listed(&[]).into_iter().map(|c| vec![c]).collect();
    while let Some(command) = stack.pop() {
        let children = listed(&command);
        // `bnp sweep FILE` is a command and has a `collect` subcommand: both are documented.
        if children.is_empty() || command == ["sweep"] {
            leaves.push(command.clone());
        }
        stack.extend(children.into_iter().map(|c| {
            let mut path = command.clone();
            path.push(c);
            path
        }));
    }
    leaves.sort();
    leaves
}

/// The long options `bnp <command> --help` lists.
fn options(command: &[String]) -> BTreeSet<String> {
    let out = Command::cargo_bin("bnp")
        .unwrap()
        .args(command)
        .arg("--help")
        .output()
        .unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    let section = text.split("Options:").nth(1).unwrap_or("");
    section
        .lines()
        .filter_map(|l| {
            let l = l.trim_start();
            // "-h, --help": the long form after the short one.
            let short = l.len() > 1 && l.starts_with('-') && !l.starts_with("--");
            let l = if short {
                l.split_once(", ").map_or(l, |(_, r)| r)
            } else {
                l
            };
            l.starts_with("--").then(|| {
                l.split(|c: char| c.is_whitespace() || c == '=' || c == '[' || c == '<')
                    .next()
                    .unwrap()
                    .to_string()
            })
        })
        .collect()
}

#[test]
fn every_command_and_option_is_in_the_commands_page() {
    let text = page("commands.md");
    let commands = commands();
    assert!(commands.len() >= 20, "{commands:?}");
    for command in commands {
        let heading = format!("## `bnp {}`", command.join(" "));
        let start = text
            .find(&format!("{heading}\n"))
            .unwrap_or_else(|| panic!("docs/commands.md has no section {heading}"));
        let body = &text[start + heading.len()..];
        let section = &body[..body.find("\n## ").unwrap_or(body.len())];
        let listed = options(&command);
        assert!(listed.contains("--help"), "{command:?}: {listed:?}");
        for option in listed {
            assert!(
                section.contains(&format!("`{option}`"))
                    || section.contains(&format!("`{option} ")),
                "docs/commands.md: {heading} does not document {option}"
            );
        }
    }
}

/// The dotted key paths of a TOML table's leaves.
fn leaf_keys(table: &toml::Table, prefix: &str, out: &mut BTreeSet<String>) {
    for (key, value) in table {
        let path = format!("{prefix}{key}");
        match value {
            toml::Value::Table(t) => leaf_keys(t, &format!("{path}."), out),
            toml::Value::Array(items)
                if items.iter().all(toml::Value::is_table) && !items.is_empty() =>
            {
                for item in items {
                    leaf_keys(item.as_table().unwrap(), &format!("{path}."), out);
                }
            }
            _ => {
                out.insert(path);
            }
        }
    }
}

#[test]
fn every_scene_key_is_in_the_scene_format_page() {
    let text = page("scene-format.md");
    // Every key of a scene with every table present and its defaults resolved.
    let mut scene = Scene::from_toml(concat!(
        "[run]\nanalyze_every = 1.0\npdf_every = 1.0\nmst_every = 1.0\ncorrelation_every = 1.0\n",
        "length_every = 1.0\nframes_every = 1.0\ncheckpoint_every = 1.0\ntrack = [1]\n",
        "analyses = [\"networks\"]\n[vibration]\n[packing]\nfile = \"p.csv\"\n",
        "[sink]\nz = -3.0\nmin = [0.0, 0.0, 0.0]\nmax = [1.0, 1.0, 1.0]\n",
        "[[place]]\nspecies = \"large\"\nposition = [0.0, 0.0, 2.0]\n"
    ))
    .unwrap();
    scene.resolve_defaults();
    // A boundary with every key (a new key fails to compile here until it is documented).
    let boundary = BoundaryParams {
        name: "b".into(),
        shape: ShapeKind::Plane,
        point: Some([0.0; 3]),
        normal: Some([0.0; 3]),
        center: Some([0.0; 3]),
        axis: Some([0.0; 3]),
        radius: Some(1.0),
        hole_radius: Some(1.0),
        length: Some(1.0),
        size: Some([1.0; 3]),
        radius_bottom: Some(1.0),
        radius_top: Some(1.0),
        inside: Some(true),
        file: Some("f".into()),
        scale: Some(1.0),
        offset: Some([0.0; 3]),
        two_sided: Some(true),
        kn: Some(1.0),
        kt: Some(1.0),
        gamma_n: Some(1.0),
        gamma_t: Some(1.0),
        mu: Some(1.0),
        motion: MotionParams {
            kind: MotionKind::Sine,
            axis: Some([0.0; 3]),
            frequency: Some(1.0),
            amplitude: Some(1.0),
            gamma: Some(1.0),
            phase: Some(1.0),
            point: Some([0.0; 3]),
            omega: Some(1.0),
            ramp: Some(1.0),
            duration: Some(1.0),
            period: Some(1.0),
        },
        group: Some("g".into()),
        shutter: true,
    };
    let mut table = toml::Table::try_from(&scene).unwrap();
    table.insert(
        "boundary".into(),
        toml::Value::try_from(vec![boundary]).unwrap(),
    );
    let mut keys = BTreeSet::new();
    leaf_keys(&table, "", &mut keys);
    assert!(keys.len() > 60, "{keys:?}");
    for key in keys {
        let leaf = key.rsplit('.').next().unwrap();
        assert!(
            text.contains(&format!("`{leaf}`")),
            "docs/scene-format.md does not document `{key}`"
        );
    }
}

#[test]
fn every_series_column_has_its_row_in_the_outputs_page() {
    let text = page("outputs.md");
    for column in SeriesColumn::ALL {
        let row = format!("| `{}` |", column.name());
        let line = text
            .lines()
            .find(|l| l.starts_with(&row))
            .unwrap_or_else(|| panic!("docs/outputs.md has no row {row}"));
        assert!(
            line.contains(column.unit()),
            "docs/outputs.md: {row} does not give the unit {}",
            column.unit()
        );
    }
    for extra in ["com_z_", "z_", "particles"] {
        assert!(text.contains(&format!("`{extra}")), "{extra}");
    }
}

#[test]
fn every_file_the_architecture_page_names_exists() {
    let text = page("architecture.md");
    let mut named = 0;
    for piece in text.split('`').skip(1).step_by(2) {
        let is_path = ["src/", "analysis/", "tests/", "docs/"]
            .iter()
            .any(|p| piece.starts_with(p))
            && !piece.contains(' ');
        if is_path {
            let path = piece.trim_end_matches('/');
            assert!(
                root().join(path).exists(),
                "docs/architecture.md names {piece}, which is not there"
            );
            named += 1;
        }
    }
    assert!(named > 20, "{named} paths");
}

#[test]
fn every_relative_link_of_the_readme_and_the_docs_reaches_a_file() {
    let mut pages = vec![root().join("README.md")];
    for entry in std::fs::read_dir(root().join("docs")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "md") {
            pages.push(path);
        }
    }
    let mut checked = 0;
    for path in pages {
        let text = std::fs::read_to_string(&path).unwrap();
        let dir = path.parent().unwrap();
        for piece in text.split("](").skip(1) {
            let target = piece.split(')').next().unwrap().split('#').next().unwrap();
            if target.is_empty() || target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            assert!(
                dir.join(target).exists(),
                "{}: the link ({target}) reaches no file",
                path.display()
            );
            checked += 1;
        }
    }
    assert!(checked > 50, "{checked} links");
}
