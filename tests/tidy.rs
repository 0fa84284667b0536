//! Tidy: the layering of the workspace and the physics citations, read from the files.
//!
//! - Layering (ARCHITECTURE.md "Dependency direction"), from every member's `Cargo.toml`:
//!   a physics crate depends only on the physics crates below it and on the allowed external
//!   list; no physics crate depends on the runner or a tool, in any kind of dependency; the
//!   runner library depends only on the physics crates, serde, thiserror and toml; no library
//!   crate (physics, runner, the `vsim` facade) depends on a tool (render, view, cli, xtask);
//!   the test kit (`vsim-testkit`, unpublished scaffolding) is only ever a dev-dependency of
//!   a library crate (a tool may depend on it normally), and depends on no tool itself.
//! - Citations: every `physics.md#anchor` cited in a source, README or doc names an anchor
//!   that `docs/physics.md` defines, and no file cites the course report's equations or the
//!   physics notes (neither is in the repository) without also citing `docs/physics.md`.
//! - Every crate root says `#![forbid(unsafe_code)]`.
//!
//! The layering and citation rules are also run on a manifest or text that breaks them, so
//! those checks can fail.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The physics crates, each with the vsim crates it may depend on (its place in the DAG).
const PHYSICS: &[(&str, &[&str])] = &[
    ("vsim-math", &[]),
    ("vsim-octree", &["vsim-math"]),
    ("vsim-spook-solver", &["vsim-math"]),
    (
        "vsim-springs",
        &["vsim-math", "vsim-octree", "vsim-spook-solver"],
    ),
    (
        "vsim-rigid",
        &["vsim-math", "vsim-octree", "vsim-spook-solver"],
    ),
];
/// External crates a physics crate may use (normal and optional dependencies).
/// (`pulp`: the contact kernel's safe run-time dispatch to the CPU's widest SIMD registers.)
const PHYSICS_EXTERNAL: &[&str] = &["glam", "bytemuck", "serde", "thiserror", "rayon", "pulp"];
/// External crates a physics crate's tests and benches may use besides those.
const PHYSICS_DEV: &[&str] = &["criterion"];
/// The runner library and what it may depend on besides the physics crates.
const RUNNER: &str = "vsim-sim-runner";
const RUNNER_EXTERNAL: &[&str] = &["serde", "thiserror", "toml"];
/// The tools: what the command line, the viewer, the Python package (`vsim-python`, PyO3 and
/// NumPy) and the workspace's own tasks need.
const TOOLS: &[&str] = &[
    "vsim-render",
    "vsim-view",
    "vsim-cli",
    "vsim-python",
    "xtask",
];
/// Library crates that are not physics crates: the runner and the facade.
const LIBRARIES: &[&str] = &[RUNNER, "vsim"];
/// The test kit: scenes, run-and-measure helpers and bench set-ups shared by the tests, the
/// criterion benches and xtask; a dev-dependency of the libraries only.
const TESTKIT: &str = "vsim-testkit";

/// One package's dependencies by kind (`normal`, `dev`, `build`), as package names.
#[derive(Debug, Default)]
struct Manifest {
    name: String,
    deps: BTreeMap<&'static str, BTreeSet<String>>,
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn parse_manifest(text: &str) -> Manifest {
    let doc: toml::Table = text.parse().expect("Cargo.toml parses");
    let name = doc["package"]["name"].as_str().unwrap().to_owned();
    let mut m = Manifest {
        name,
        ..Manifest::default()
    };
    let mut add = |kind: &'static str, table: Option<&toml::Value>| {
        let Some(table) = table.and_then(toml::Value::as_table) else {
            return;
        };
        for (key, spec) in table {
            // A renamed dependency names its package in `package = "..."`.
            let package = spec
                .get("package")
                .and_then(toml::Value::as_str)
                .unwrap_or(key);
            m.deps.entry(kind).or_default().insert(package.to_owned());
        }
    };
    add("normal", doc.get("dependencies"));
    add("dev", doc.get("dev-dependencies"));
    add("build", doc.get("build-dependencies"));
    if let Some(targets) = doc.get("target").and_then(toml::Value::as_table) {
        for t in targets.values() {
            add("normal", t.get("dependencies"));
            add("dev", t.get("dev-dependencies"));
            add("build", t.get("build-dependencies"));
        }
    }
    m
}

fn workspace_manifests() -> Vec<Manifest> {
    let root = root();
    let text = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
    let doc: toml::Table = text.parse().unwrap();
    let mut out = vec![parse_manifest(&text)];
    for member in doc["workspace"]["members"].as_array().unwrap() {
        let dir = root.join(member.as_str().unwrap());
        out.push(parse_manifest(
            &std::fs::read_to_string(dir.join("Cargo.toml")).unwrap(),
        ));
    }
    out
}

/// Every broken layering rule, one line each.
fn layering_violations(manifests: &[Manifest]) -> Vec<String> {
    let mut bad = Vec::new();
    let physics: BTreeMap<&str, &[&str]> = PHYSICS.iter().copied().collect();
    for m in manifests {
        let name = m.name.as_str();
        for (kind, deps) in &m.deps {
            for dep in deps {
                let dep = dep.as_str();
                let is_tool = TOOLS.contains(&dep);
                let is_library = physics.contains_key(name) || LIBRARIES.contains(&name);
                if dep == TESTKIT {
                    if is_library && *kind != "dev" {
                        bad.push(format!(
                            "library crate {name} has a {kind} dependency on the test kit (dev only)"
                        ));
                    }
                    continue;
                }
                if name == TESTKIT && is_tool {
                    bad.push(format!(
                        "the test kit has a {kind} dependency on the tool {dep}"
                    ));
                }
                if let Some(below) = physics.get(name) {
                    let ok = if dep.starts_with("vsim") {
                        below.contains(&dep)
                    } else {
                        PHYSICS_EXTERNAL.contains(&dep)
                            || (*kind == "dev" && PHYSICS_DEV.contains(&dep))
                    };
                    if !ok {
                        bad.push(format!(
                            "physics crate {name} has a {kind} dependency on {dep}"
                        ));
                    }
                } else if LIBRARIES.contains(&name) && is_tool {
                    bad.push(format!(
                        "library crate {name} has a {kind} dependency on the tool {dep}"
                    ));
                }
                if name == RUNNER
                    && *kind == "normal"
                    && !physics.contains_key(dep)
                    && !RUNNER_EXTERNAL.contains(&dep)
                {
                    bad.push(format!("the runner library depends on {dep} (allowed: the physics crates, {RUNNER_EXTERNAL:?})"));
                }
            }
        }
    }
    bad
}

#[test]
fn the_layering_holds() {
    let manifests = workspace_manifests();
    let names: BTreeSet<&str> = manifests.iter().map(|m| m.name.as_str()).collect();
    for expected in PHYSICS
        .iter()
        .map(|p| p.0)
        .chain(LIBRARIES.iter().copied())
        .chain(TOOLS.iter().copied())
        .chain([TESTKIT])
    {
        assert!(
            names.contains(expected),
            "{expected} is not a workspace member: update tidy.rs"
        );
    }
    let bad = layering_violations(&manifests);
    assert!(bad.is_empty(), "layering broken:\n{}", bad.join("\n"));
}

#[test]
fn every_crate_root_forbids_unsafe_code() {
    let root = root();
    let text = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
    let doc: toml::Table = text.parse().unwrap();
    let mut dirs = vec![root.clone()];
    for member in doc["workspace"]["members"].as_array().unwrap() {
        dirs.push(root.join(member.as_str().unwrap()));
    }
    for dir in dirs {
        let lib = dir.join("src/lib.rs");
        let crate_root = if lib.exists() {
            lib
        } else {
            dir.join("src/main.rs")
        };
        let src = std::fs::read_to_string(&crate_root).unwrap();
        assert!(
            src.contains("#![forbid(unsafe_code)]"),
            "{} does not forbid unsafe code",
            crate_root.display()
        );
    }
}

#[test]
fn the_layering_check_catches_each_kind_of_break() {
    let broken = [
        (
            "vsim-octree",
            "[dev-dependencies]\nvsim-sim-runner = { path = \"x\" }\n",
        ),
        (
            "vsim-math",
            "[dependencies]\nvsim-octree = { path = \"x\" }\n",
        ),
        ("vsim-rigid", "[dependencies]\nfaer = \"0.24\"\n"),
        (
            "vsim-springs",
            "[dependencies]\nrenamed = { package = \"vsim-view\", path = \"x\" }\n",
        ),
        ("vsim-sim-runner", "[dependencies]\npng = \"0.18\"\n"),
        (
            "vsim-sim-runner",
            "[dev-dependencies]\nvsim-render = { path = \"x\" }\n",
        ),
        (
            "vsim",
            "[target.'cfg(unix)'.dependencies]\nvsim-cli = { path = \"x\" }\n",
        ),
        (
            "vsim-rigid",
            "[dependencies]\nvsim-testkit = { path = \"x\" }\n",
        ),
        (
            "vsim-sim-runner",
            "[build-dependencies]\nvsim-testkit = { path = \"x\" }\n",
        ),
        (
            "vsim-testkit",
            "[dependencies]\nvsim-render = { path = \"x\" }\n",
        ),
    ];
    for (name, deps) in broken {
        let m = parse_manifest(&format!("[package]\nname = \"{name}\"\n{deps}"));
        assert_eq!(layering_violations(&[m]).len(), 1, "{name}: {deps}");
    }
    // What the layering allows passes.
    let ok = parse_manifest(
        "[package]\nname = \"vsim-rigid\"\n[dependencies]\nvsim-octree = \"0.1\"\nthiserror = \"2\"\n[dev-dependencies]\ncriterion = \"0.8\"\nvsim-testkit = { path = \"x\" }\n",
    );
    assert!(layering_violations(&[ok]).is_empty());
    let tool = parse_manifest(
        "[package]\nname = \"xtask\"\n[dependencies]\nvsim-testkit = { path = \"x\" }\n",
    );
    assert!(layering_violations(&[tool]).is_empty());
}

/// The anchors `docs/physics.md` defines: `<a id="...">`.
fn anchors(text: &str) -> BTreeSet<String> {
    text.split("<a id=\"")
        .skip(1)
        .filter_map(|rest| rest.split_once('"').map(|(id, _)| id.to_owned()))
        .collect()
}

/// Every broken citation rule in `text` (the file `path`), given the defined anchors.
fn citation_violations(path: &Path, text: &str, defined: &BTreeSet<String>) -> Vec<String> {
    let mut bad = Vec::new();
    for (i, _) in text.match_indices("physics.md#") {
        let id: String = text[i + "physics.md#".len()..]
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
            .collect();
        if !defined.contains(&id) {
            bad.push(format!(
                "{}: cites physics.md#{id}, which is not an anchor",
                path.display()
            ));
        }
    }
    // Further anchors of the same citation: `docs/physics.md#spook, #report-rope-claims`.
    for (i, _) in text.match_indices(", #") {
        let id: String = text[i + 3..]
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
            .collect();
        if !id.is_empty()
            && text[..i]
                .rsplit('\n')
                .next()
                .is_some_and(|l| l.contains("physics.md#"))
            && !defined.contains(&id)
        {
            bad.push(format!(
                "{}: cites #{id}, which is not an anchor",
                path.display()
            ));
        }
    }
    let lower = text.to_lowercase();
    let cites_outside = ["report eq", "physics notes", "physics-notes"]
        .iter()
        .any(|p| lower.contains(p));
    if cites_outside && !text.contains("physics.md") {
        bad.push(format!(
            "{}: cites the report's equations or the physics notes but not docs/physics.md",
            path.display()
        ));
    }
    for p in ["physics notes §", "physics-notes §"] {
        if lower.contains(p) {
            bad.push(format!(
                "{}: cites `{p}` (not in the repository; cite docs/physics.md)",
                path.display()
            ));
        }
    }
    bad
}

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let name = e.file_name();
        let name = name.to_string_lossy();
        if p.is_dir() {
            if !matches!(name.as_ref(), "target" | ".git" | "assets") && !name.starts_with("target")
            {
                files(&p, out);
            }
        } else if name.ends_with(".rs") || name.ends_with(".md") {
            out.push(p);
        }
    }
}

#[test]
fn every_physics_citation_points_at_an_anchor_of_docs_physics_md() {
    let root = root();
    let physics = std::fs::read_to_string(root.join("docs/physics.md")).unwrap();
    let defined = anchors(&physics);
    assert!(defined.len() > 20, "{defined:?}");
    let mut all = Vec::new();
    for d in ["src", "tests", "benches", "crates", "xtask", "docs", "peer"] {
        files(&root.join(d), &mut all);
    }
    for f in ["README.md", "ARCHITECTURE.md"] {
        all.push(root.join(f));
    }
    let mut bad = Vec::new();
    let mut cited = 0;
    for path in &all {
        let text = std::fs::read_to_string(path).unwrap();
        cited += text.matches("physics.md#").count();
        if path.ends_with("tests/tidy.rs") {
            continue; // this file names the patterns it looks for
        }
        bad.extend(citation_violations(
            path.strip_prefix(&root).unwrap(),
            &text,
            &defined,
        ));
    }
    assert!(bad.is_empty(), "citations broken:\n{}", bad.join("\n"));
    assert!(
        cited >= 55,
        "only {cited} citations of docs/physics.md found"
    );
}

#[test]
fn the_citation_check_catches_each_kind_of_break() {
    let defined: BTreeSet<String> = ["spook", "gauss-seidel"].map(String::from).into();
    let p = Path::new("x.rs");
    for text in [
        "/// see docs/physics.md#no-such-anchor",
        "/// see docs/physics.md#spook, #no-such-anchor",
        "/// the force (report eq. 2.7)",
        "/// as corrected in physics-notes §1 (docs/physics.md#spook)",
    ] {
        assert_eq!(citation_violations(p, text, &defined).len(), 1, "{text}");
    }
    assert!(
        citation_violations(
            p,
            "/// (report eq. 3.8; docs/physics.md#spook, #gauss-seidel)",
            &defined
        )
        .is_empty()
    );
}

/// Lines of a library file's non-test code that build SPOOK parameters from a raw `d` with
/// `SpookParams::new` instead of `SpookParams::substep` (docs/physics.md#spook-parameters):
/// the relaxation would count substeps again, and changing `substeps` would change the physics.
fn raw_spook_params(path: &Path, text: &str) -> Vec<String> {
    let code = text.split("#[cfg(test)]").next().unwrap_or("");
    code.lines()
        .enumerate()
        .filter(|(_, l)| {
            let t = l.trim_start();
            !t.starts_with("//") && t.contains("SpookParams::new(")
        })
        .map(|(i, l)| format!("{}:{}: {}", path.display(), i + 1, l.trim()))
        .collect()
}

#[test]
fn spook_parameters_are_built_from_a_softness_in_one_place() {
    let root = root();
    let mut all = Vec::new();
    files(&root.join("crates"), &mut all);
    let mut bad = Vec::new();
    for path in &all {
        let rel = path.strip_prefix(&root).unwrap();
        let parts: Vec<_> = rel.components().collect();
        // Library code only: crates/<name>/src/..., not the definition itself.
        if parts.len() < 4
            || parts[2].as_os_str() != "src"
            || rel == Path::new("crates/spook-solver/src/params.rs")
            || !rel.to_string_lossy().ends_with(".rs")
        {
            continue;
        }
        let text = std::fs::read_to_string(path).unwrap();
        bad.extend(raw_spook_params(rel, &text));
    }
    assert!(
        bad.is_empty(),
        "SPOOK parameters from a raw relaxation (use SpookParams::substep):\n{}",
        bad.join("\n")
    );
    let p = Path::new("x.rs");
    assert_eq!(
        raw_spook_params(p, "let p = SpookParams::new(hs, eps, d)?;").len(),
        1
    );
    assert!(
        raw_spook_params(
            p,
            "/// SpookParams::new(h, eps, d)\n#[cfg(test)]\nSpookParams::new("
        )
        .is_empty()
    );
}
