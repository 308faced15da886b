//! The library's layers run one way: each top-level module of `src/` may use only the modules
//! before it in [`LAYERS`], and no two files import each other through any chain. This is the
//! one place the order is written; `src/lib.rs` describes it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The library's modules, bottom to top.
const LAYERS: &[&str] = &[
    "contact", "boundary", "body", "scene", "engine", "output", "run", "post", "prepare", "lammps",
    "sweep", "view", "bench",
];

/// Files of the binary, above every layer (they may use anything; nothing uses them).
const BINARY: &[&str] = &["main", "cli", "progress"];

/// A file's module path below `src/` (`engine/dem.rs` → `engine::dem`, `run/mod.rs` → `run`).
fn module_of(relative: &str) -> String {
    let path = relative.trim_end_matches(".rs");
    let path = path.strip_suffix("/mod").unwrap_or(path);
    path.replace('/', "::")
}

/// The text without comments (doc links are not dependencies) and string literals.
fn code_of(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let code = match line.find("//") {
            Some(k) => &line[..k],
            None => line,
        };
        let mut in_string = false;
        let mut escaped = false;
        for c in code.chars() {
            if in_string {
                if escaped {
                    escaped = false;
                } else if c == '\\' {
                    escaped = true;
                } else if c == '"' {
                    in_string = false;
                }
                continue;
            }
            if c == '"' {
                in_string = true;
                continue;
            }
            out.push(c);
        }
        out.push('\n');
    }
    out
}

/// Every path a file names through `crate::` or `super::`, as absolute module paths, with
/// `use crate::{a::X, b::{c, d}}` groups expanded (one level of nesting).
fn paths_named(module: &str, is_mod_file: bool, code: &str) -> Vec<String> {
    let parent: Vec<&str> = {
        let mut parts: Vec<&str> = module.split("::").collect();
        if !is_mod_file {
            parts.pop();
        }
        parts
    };
    let mut found = Vec::new();
    let bytes = code.as_bytes();
    for (prefix, base) in [("crate::", Vec::new()), ("super::", parent)] {
        let mut from = 0;
        while let Some(k) = code[from..].find(prefix) {
            let start = from + k;
            from = start + prefix.len();
            let preceded = start > 0 && {
                let c = bytes[start - 1] as char;
                c.is_alphanumeric() || c == '_' || c == ':'
            };
            if preceded {
                continue;
            }
            let rest = &code[from..];
            let (head, group) =
                match rest.find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':')) {
                    Some(end) if rest[end..].starts_with('{') => {
                        let close = rest[end..].find('}').map_or(rest.len(), |c| end + c);
                        (&rest[..end], Some(&rest[end + 1..close]))
                    }
                    Some(end) => (&rest[..end], None),
                    None => (rest, None),
                };
            let join = |tail: &str| {
                let mut p: Vec<String> = base.iter().map(|s| s.to_string()).collect();
                p.extend(head.split("::").filter(|s| !s.is_empty()).map(String::from));
                p.extend(tail.split("::").filter(|s| !s.is_empty()).map(String::from));
                p.join("::")
            };
            match group {
                Some(items) => {
                    for item in items.split([',', '{']) {
                        let item = item.split_whitespace().next().unwrap_or("");
                        found.push(join(item));
                    }
                }
                None => found.push(join("")),
            }
        }
    }
    found
}

/// The longest module of `modules` that `path` lies in.
fn owner<'a>(path: &str, modules: &'a BTreeSet<String>) -> Option<&'a String> {
    let parts: Vec<&str> = path.split("::").collect();
    (1..=parts.len())
        .rev()
        .find_map(|k| modules.get(&parts[..k].join("::")))
}

/// The layer violations and import circles of a crate's files (`relative path` → text).
fn check(files: &BTreeMap<String, String>) -> Vec<String> {
    let modules: BTreeSet<String> = files.keys().map(|f| module_of(f)).collect();
    let rank = |module: &str| {
        let top = module.split("::").next().unwrap_or("");
        LAYERS
            .iter()
            .position(|l| *l == top)
            .or_else(|| BINARY.contains(&top).then_some(LAYERS.len()))
    };
    let mut problems = Vec::new();
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (file, text) in files {
        let module = module_of(file);
        if module == "lib" {
            continue;
        }
        let Some(own_rank) = rank(&module) else {
            problems.push(format!(
                "src/{file}: module `{module}` is in no layer; add it to LAYERS in tests/layers.rs"
            ));
            continue;
        };
        let is_mod_file = file.ends_with("mod.rs");
        for path in paths_named(&module, is_mod_file, &code_of(text)) {
            let Some(target) = owner(&path, &modules) else {
                continue;
            };
            if *target == module || target == "lib" {
                continue;
            }
            if let Some(target_rank) = rank(target) {
                if target_rank > own_rank {
                    problems.push(format!(
                        "src/{file}: `crate::{path}` is an upward import ({} is above {} in the layers)",
                        target.split("::").next().unwrap_or(""),
                        module.split("::").next().unwrap_or("")
                    ));
                }
            }
            // A module file is its folder's table of contents: its children's use of it is no
            // dependency of the parent on them, so only edges between distinct files count.
            let parent_of_target = target.starts_with(&format!("{module}::")) && is_mod_file;
            if !parent_of_target {
                edges
                    .entry(module.clone())
                    .or_default()
                    .insert(target.clone());
            }
        }
    }
    for circle in circles(&edges) {
        problems.push(format!(
            "files import each other in a circle: {}",
            circle.join(" -> ")
        ));
    }
    problems
}

/// The strongly connected components of more than one node (Tarjan).
fn circles(edges: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    struct Walk<'a> {
        edges: &'a BTreeMap<String, BTreeSet<String>>,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        on_stack: BTreeSet<&'a str>,
        found: Vec<Vec<String>>,
    }
    impl<'a> Walk<'a> {
        fn visit(&mut self, v: &'a str) {
            let k = self.index.len();
            self.index.insert(v, k);
            self.low.insert(v, k);
            self.stack.push(v);
            self.on_stack.insert(v);
            for w in self.edges.get(v).into_iter().flatten() {
                let w = w.as_str();
                if !self.index.contains_key(w) {
                    self.visit(w);
                    let low = self.low[v].min(self.low[w]);
                    self.low.insert(v, low);
                } else if self.on_stack.contains(w) {
                    let low = self.low[v].min(self.index[w]);
                    self.low.insert(v, low);
                }
            }
            if self.low[v] == self.index[v] {
                let mut component = Vec::new();
                loop {
                    let w = self.stack.pop().expect("v is on the stack");
                    self.on_stack.remove(w);
                    component.push(w.to_string());
                    if w == v {
                        break;
                    }
                }
                if component.len() > 1 {
                    component.sort();
                    self.found.push(component);
                }
            }
        }
    }
    let mut walk = Walk {
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        found: Vec::new(),
    };
    for v in edges.keys() {
        if !walk.index.contains_key(v.as_str()) {
            walk.visit(v);
        }
    }
    walk.found
}

/// Every `.rs` file below `dir`, by its path relative to `root`.
fn read_tree(root: &Path, dir: &Path, files: &mut BTreeMap<String, String>) {
    for entry in std::fs::read_dir(dir).expect("src/ is readable") {
        let path = entry.expect("a directory entry").path();
        if path.is_dir() {
            read_tree(root, &path, files);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let relative = path.strip_prefix(root).expect("below root");
            let text = std::fs::read_to_string(&path).expect("a source file is UTF-8");
            files.insert(relative.to_string_lossy().replace('\\', "/"), text);
        }
    }
}

fn source_files() -> BTreeMap<String, String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = BTreeMap::new();
    read_tree(&root, &root, &mut files);
    files
}

#[test]
fn the_library_layers_run_one_way_with_no_circle_of_files() {
    let files = source_files();
    assert!(files.len() > 50, "read {} files", files.len());
    let problems = check(&files);
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn an_upward_import_and_a_circle_of_files_are_caught() {
    let mut files = source_files();
    // The scene reaching up into the engine, as it once did for the overlap limit.
    let scene = files.get_mut("scene/mod.rs").expect("scene/mod.rs");
    scene.push_str("\nconst LIMIT: f64 = crate::engine::OVERLAP_LIMIT;\n");
    let problems = check(&files);
    assert!(
        problems.iter().any(|p| p.contains("src/scene/mod.rs")
            && p.contains("crate::engine::OVERLAP_LIMIT")
            && p.contains("upward")),
        "{problems:?}"
    );
    // A group import upwards, and two files of one folder that import each other.
    let mut files = source_files();
    files
        .get_mut("boundary/set.rs")
        .expect("boundary/set.rs")
        .push_str("\nuse crate::{contact::law::LawParams, scene::Scene};\n");
    files
        .get_mut("output/sink.rs")
        .expect("output/sink.rs")
        .push_str("\nuse super::checkpoint::Checkpointer;\n");
    let problems = check(&files);
    assert!(
        problems
            .iter()
            .any(|p| p.contains("src/boundary/set.rs") && p.contains("crate::scene::Scene")),
        "{problems:?}"
    );
    assert!(
        !problems.iter().any(|p| p.contains("crate::contact::law")),
        "a downward import is allowed: {problems:?}"
    );
    assert!(
        problems.iter().any(|p| p.contains("circle")
            && p.contains("output::checkpoint")
            && p.contains("output::sink")),
        "{problems:?}"
    );
    // Comments and strings name paths without using them.
    let mut files = source_files();
    files
        .get_mut("contact/law.rs")
        .expect("contact/law.rs")
        .push_str(
            "\n/// See [`crate::engine::DemEngine`].\nconst NOTE: &str = \"crate::bench\";\n",
        );
    assert!(check(&files).is_empty());
}
