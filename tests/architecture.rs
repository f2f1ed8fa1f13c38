//! The module graph of the library is the one docs/architecture.md draws: every `crate::…` use in
//! the code is an edge the page lists, every edge it lists is in the code, there is no loop, and
//! detectors reach neither the world, the hand, a trial nor the labels.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

type Graph = BTreeMap<String, BTreeSet<String>>;

fn repo(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// The top-level module a library file belongs to (`src/run/report.rs` → `run`).
fn module_of(rel: &Path) -> String {
    let first = rel
        .components()
        .next()
        .unwrap()
        .as_os_str()
        .to_string_lossy();
    first.trim_end_matches(".rs").to_string()
}

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// `crate::NAME` references in the library (the binary, main.rs, args.rs and terminal.rs, is not
/// a module).
fn code_graph() -> Graph {
    let src = repo("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut g = Graph::new();
    for f in files {
        let rel = f.strip_prefix(&src).unwrap();
        let name = rel.to_string_lossy();
        if ["main.rs", "args.rs", "terminal.rs", "lib.rs"].contains(&name.as_ref()) {
            continue;
        }
        let from = module_of(rel);
        let text = std::fs::read_to_string(&f).unwrap();
        let deps = g.entry(from.clone()).or_default();
        for (i, _) in text.match_indices("crate::") {
            let rest = &text[i + 7..];
            let to: String = rest
                .chars()
                .take_while(|c| c.is_ascii_lowercase() || *c == '_' || c.is_ascii_digit())
                .collect();
            if !to.is_empty() && to != from {
                deps.insert(to);
            }
        }
    }
    g
}

/// The "may use" column of docs/architecture.md's module table.
fn documented_graph() -> Graph {
    let text = std::fs::read_to_string(repo("docs/architecture.md")).unwrap();
    let mut g = Graph::new();
    let mut in_table = false;
    for line in text.lines() {
        if line.starts_with("| module | what it is | may use |") {
            in_table = true;
            continue;
        }
        if in_table && !line.starts_with('|') {
            break;
        }
        if !in_table || line.starts_with("|---") {
            continue;
        }
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let module = cells[1].trim_matches('`').to_string();
        let uses = cells[3]
            .split(',')
            .map(|s| s.trim().trim_matches('`').to_string())
            .filter(|s| !s.is_empty() && s != "—")
            .collect();
        g.insert(module, uses);
    }
    assert!(g.len() > 10, "the module table was found");
    g
}

#[test]
fn the_import_graph_is_the_one_docs_architecture_md_draws() {
    let code = code_graph();
    let doc = documented_graph();
    let mut problems = Vec::new();
    for (m, deps) in &code {
        let Some(allowed) = doc.get(m) else {
            problems.push(format!("module {m} is not in the table"));
            continue;
        };
        for d in deps.difference(allowed) {
            problems.push(format!("{m} uses {d}, which the table does not allow"));
        }
        for d in allowed.difference(deps) {
            problems.push(format!("the table says {m} uses {d}, the code does not"));
        }
    }
    for m in doc.keys().filter(|m| !code.contains_key(*m)) {
        problems.push(format!("the table lists {m}, which is not a module"));
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_module_graph_has_no_loop() {
    let g = code_graph();
    // Depth-first search for a back edge.
    fn visit<'a>(
        g: &'a Graph,
        m: &'a str,
        path: &mut Vec<&'a str>,
        done: &mut BTreeSet<&'a str>,
    ) -> Option<String> {
        if let Some(i) = path.iter().position(|p| *p == m) {
            return Some(format!("{} → {m}", path[i..].join(" → ")));
        }
        if !done.insert(m) {
            return None;
        }
        path.push(m);
        for d in g.get(m).into_iter().flatten() {
            if let Some(l) = visit(g, d, path, done) {
                return Some(l);
            }
        }
        path.pop();
        None
    }
    let mut done = BTreeSet::new();
    for m in g.keys() {
        if let Some(l) = visit(&g, m, &mut Vec::new(), &mut done) {
            panic!("a loop: {l}");
        }
    }
}

#[test]
fn detectors_never_reach_the_world_the_hand_a_trial_or_the_labels() {
    let g = code_graph();
    for forbidden in [
        "scene", "physics", "gripper", "trial", "label", "run", "pipeline",
    ] {
        assert!(!g["detect"].contains(forbidden), "detect uses {forbidden}");
    }
    for (m, forbidden) in [("label", "run"), ("pipeline", "label"), ("pipeline", "run")] {
        assert!(!g[m].contains(forbidden), "{m} uses {forbidden}");
    }
}

/// The border docs/architecture.md draws between describing a scene and moving it: `scene` never
/// uses `physics`, and no file of `scene` builds, steps or weighs rapier bodies.
#[test]
fn the_scene_describes_and_physics_moves() {
    let g = code_graph();
    assert!(!g["scene"].contains("physics"), "scene uses physics");
    let mut files = Vec::new();
    rust_files(&repo("src/scene"), &mut files);
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        for world_type in [
            "PhysicsWorld",
            "RigidBodyBuilder",
            "ColliderBuilder",
            "IntegrationParameters",
            "MassProperties",
            "narrow_phase",
        ] {
            assert!(
                !text.contains(world_type),
                "{} uses {world_type}: the world is physics' (docs/architecture.md)",
                f.display()
            );
        }
    }
}

#[test]
fn the_library_has_no_clap_or_indicatif_in_its_signatures() {
    let src = repo("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    for f in files {
        let name = f.strip_prefix(&src).unwrap().to_string_lossy().to_string();
        if name == "main.rs" || name == "args.rs" {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        for line in text
            .lines()
            .filter(|l| l.trim_start().starts_with("pub fn"))
        {
            assert!(
                !line.contains("clap::") && !line.contains("indicatif::"),
                "{name}: {line}"
            );
        }
    }
}
