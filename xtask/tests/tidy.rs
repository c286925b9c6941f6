//! Repository rules, enforced by `cargo test`: every crate opts into the
//! workspace lints and is documented; the built-in default scenario is the
//! file in `scenarios/`; the docs linked from the README exist.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn crates() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> =
        std::fs::read_dir(root().join("crates")).unwrap().map(|e| e.unwrap().path()).filter(|p| p.is_dir()).collect();
    v.push(root().join("xtask"));
    v.sort();
    v
}

#[test]
fn every_crate_uses_workspace_lints_and_is_documented() {
    let readme = read(&root().join("README.md"));
    let architecture = read(&root().join("docs/architecture.md"));
    let members = read(&root().join("Cargo.toml"));
    for dir in crates() {
        let manifest = read(&dir.join("Cargo.toml"));
        assert!(manifest.contains("[lints]\nworkspace = true"), "{} must opt into workspace lints", dir.display());
        let folder = dir.file_name().unwrap().to_string_lossy().into_owned();
        let package = if folder == "xtask" { folder.clone() } else { format!("cesmpc-{folder}") };
        assert!(manifest.contains(&format!("name = \"{package}\"")), "{} must be named {package}", dir.display());
        assert!(readme.contains(&format!("`{package}`")), "README must list {package}");
        assert!(architecture.contains(&format!("`{package}`")), "docs/architecture.md must list {package}");
        let member = if folder == "xtask" { "\"xtask\"".to_owned() } else { format!("\"crates/{folder}\"") };
        assert!(members.contains(&member), "workspace must list {member}");
    }
}

#[test]
fn readme_links_point_to_existing_files() {
    let readme = read(&root().join("README.md"));
    for part in readme.split("](").skip(1) {
        let target = part.split(')').next().unwrap();
        if !target.starts_with("http") {
            assert!(root().join(target).exists(), "README links to missing {target}");
        }
    }
}

/// Control characters in a Markdown file (a `\t` or `\r` escape that a
/// script wrote instead of a TeX `\tau` or `\rho`), as `(line, column)`.
fn control_characters(text: &str) -> Vec<(usize, usize)> {
    text.lines()
        .enumerate()
        .flat_map(|(i, line)| {
            line.chars().enumerate().filter(|(_, c)| c.is_control()).map(move |(j, _)| (i + 1, j + 1))
        })
        .collect()
}

#[test]
fn docs_have_no_control_characters() {
    assert_eq!(control_characters("a $\\tau$\nb"), vec![]);
    assert_eq!(control_characters("a \tau\nb \rho"), vec![(1, 3), (2, 3)]);
    let mut files = vec![root().join("README.md")];
    for dir in ["docs", "python"] {
        for entry in std::fs::read_dir(root().join(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "md") {
                files.push(path);
            }
        }
    }
    for path in files {
        let at = control_characters(&read(&path));
        assert!(at.is_empty(), "{}: control characters at (line, column) {at:?}", path.display());
    }
}

#[test]
fn readme_gives_the_two_setup_commands_and_ci_runs_the_test_command() {
    let readme = read(&root().join("README.md"));
    let ci = read(&root().join(".ci/run"));
    assert!(readme.contains("cargo xtask run "));
    assert!(readme.contains("cargo test --workspace --release"));
    assert!(ci.lines().any(|l| l.trim() == "cargo test --workspace --release"));
}

#[test]
fn every_shipped_sweep_parses_and_validates() {
    let dir = root().join("scenarios/sweeps");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let sweep = cesmpc_sweep::Sweep::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(sweep.name, path.file_stem().unwrap().to_string_lossy(), "name must match the file name");
            count += 1;
        }
    }
    assert!(count >= 4, "{count} sweeps");
}

/// `cargo metadata` of the workspace's own packages.
fn workspace_metadata() -> serde_json::Value {
    let output = std::process::Command::new(env!("CARGO"))
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
        .current_dir(root())
        .output()
        .expect("cargo metadata runs");
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    serde_json::from_slice(&output.stdout).unwrap()
}

/// The dependency table of `docs/architecture.md` (column "depends on")
/// lists exactly the normal dependencies that `cargo metadata` reports for
/// every workspace crate.
#[test]
fn architecture_dependency_table_matches_cargo_metadata() {
    let metadata = workspace_metadata();
    let architecture = read(&root().join("docs/architecture.md"));
    let table: std::collections::BTreeMap<String, std::collections::BTreeSet<String>> = architecture
        .lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| {
            let cells: Vec<&str> = l.split(" | ").collect();
            let name = cells[0].trim_start_matches("| ").trim_matches('`').to_owned();
            let deps = cells[1].split(", ").filter(|d| d.starts_with('`')).map(|d| d.trim_matches('`').to_owned());
            (name, deps.collect())
        })
        .collect();
    let packages = metadata["packages"].as_array().unwrap();
    assert_eq!(table.len(), packages.len(), "one table row per workspace crate: {:?}", table.keys());
    for package in packages {
        let name = package["name"].as_str().unwrap();
        let actual: std::collections::BTreeSet<String> = package["dependencies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["kind"].is_null())
            .map(|d| d["name"].as_str().unwrap().to_owned())
            .collect();
        let listed = table.get(name).unwrap_or_else(|| panic!("docs/architecture.md has no row for {name}"));
        assert_eq!(listed, &actual, "docs/architecture.md: dependencies of {name}");
    }
}

/// The README's "Use the controller in your own loop" code is the marked
/// part of the embedding example, verbatim (dedented), so it runs as written
/// wherever the example does.
#[test]
fn readme_embedding_code_is_the_example_verbatim() {
    let example = read(&root().join("crates/mpc/examples/closed_loop.rs"));
    let (begin, end) = ("    // README: begin\n", "    // README: end\n");
    let a = example.find(begin).expect("begin marker") + begin.len();
    let b = example.find(end).expect("end marker");
    let block: Vec<&str> = example[a..b].lines().map(|l| l.strip_prefix("    ").unwrap_or(l)).collect();
    let readme = read(&root().join("README.md"));
    assert!(readme.contains(&format!("```rust\n{}\n```", block.join("\n"))), "README differs from the example");
}

/// The sibling modules a module file refers to: every `crate::<module>`
/// path and every item of a `use crate::{...}` group, outside comments.
fn module_edges(text: &str, modules: &std::collections::BTreeSet<String>) -> std::collections::BTreeSet<String> {
    let code: String = text
        .lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .filter(|l| !l.trim_start().starts_with('#'))
        .collect::<Vec<_>>()
        .join("\n");
    let mut edges = std::collections::BTreeSet::new();
    let mut rest = code.as_str();
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + "crate::".len()..];
        let heads: Vec<String> = if let Some(group) = rest.strip_prefix('{') {
            // The first path segment of each item at the group's top level.
            let (mut depth, mut item, mut items) = (0, String::new(), Vec::new());
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => items.push(std::mem::take(&mut item)),
                    _ => {}
                }
                if depth == 0 && c != ',' {
                    item.push(c);
                }
            }
            items.push(item);
            items.iter().map(|i| i.trim().split("::").next().unwrap_or("").to_owned()).collect()
        } else {
            vec![rest.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect()]
        };
        edges.extend(heads.into_iter().filter(|h| modules.contains(h)));
    }
    edges
}

/// A cycle among the modules of `graph`, as a path that returns to its
/// start, if there is one (depth-first search).
fn find_cycle(graph: &std::collections::BTreeMap<String, std::collections::BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &std::collections::BTreeMap<String, std::collections::BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut std::collections::BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == node) {
            let mut cycle = path[i..].to_vec();
            cycle.push(node.to_owned());
            return Some(cycle);
        }
        if done.contains(node) {
            return None;
        }
        path.push(node.to_owned());
        for next in graph.get(node).into_iter().flatten() {
            if let Some(c) = visit(next, graph, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(node.to_owned());
        None
    }
    let mut done = std::collections::BTreeSet::new();
    graph.keys().find_map(|n| visit(n, graph, &mut Vec::new(), &mut done))
}

/// No two modules of a crate refer to each other, directly or through
/// others: each crate's modules form a layered graph (the crate root, which
/// declares and re-exports them, is not a module of the graph).
#[test]
fn no_crate_has_a_module_cycle() {
    let mut dirs: Vec<PathBuf> = crates().into_iter().map(|d| d.join("src")).collect();
    dirs.push(root().join("python/src"));
    for dir in dirs {
        let files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "rs"))
            .filter(|p| !p.ends_with("lib.rs") && !p.ends_with("main.rs"))
            .collect();
        let modules: std::collections::BTreeSet<String> =
            files.iter().map(|p| p.file_stem().unwrap().to_string_lossy().into_owned()).collect();
        let graph = files
            .iter()
            .map(|p| {
                let name = p.file_stem().unwrap().to_string_lossy().into_owned();
                let mut edges = module_edges(&read(p), &modules);
                edges.remove(&name);
                (name, edges)
            })
            .collect();
        if let Some(cycle) = find_cycle(&graph) {
            panic!("{}: module cycle {}", dir.display(), cycle.join(" -> "));
        }
    }
}

#[test]
fn the_module_cycle_check_finds_a_cycle() {
    let modules: std::collections::BTreeSet<String> = ["a", "b", "c"].map(String::from).into();
    let a = module_edges("use crate::{b::X, error};\n// crate::c in a comment\nfn f() { crate::b::y() }", &modules);
    assert_eq!(a, ["b".to_owned()].into());
    let b = module_edges("use crate::{\n    c::{Y, Z},\n    lib,\n};", &modules);
    assert_eq!(b, ["c".to_owned()].into());
    let mut graph: std::collections::BTreeMap<String, std::collections::BTreeSet<String>> =
        [("a".to_owned(), a), ("b".to_owned(), b), ("c".to_owned(), Default::default())].into();
    assert_eq!(find_cycle(&graph), None);
    graph.get_mut("c").unwrap().insert("a".to_owned());
    assert_eq!(find_cycle(&graph).unwrap(), ["a", "b", "c", "a"]);
}

/// The layering of the crates, as edges that must not exist (normal and
/// optional dependencies, from `cargo metadata`): the model knows no other
/// crate of the workspace, and neither do the QP solvers (no edge from a
/// solver to `cesmpc-control`); nothing below the simulator knows it, the
/// scenarios or the sweeps; only the SDP links BLAS; only xtask uses the
/// application's crates (anyhow, clap, plotters, indicatif).
#[test]
fn no_crate_depends_on_a_layer_above_it() {
    let metadata = workspace_metadata();
    let application =
        ["cesmpc-sim", "cesmpc-scenario", "cesmpc-sweep", "xtask", "anyhow", "clap", "plotters", "indicatif"];
    let core = [
        "cesmpc-model",
        "cesmpc-contour",
        "cesmpc-qp",
        "cesmpc-control",
        "cesmpc-mpc",
        "cesmpc-baselines",
        "cesmpc-lmi",
        "cesmpc-urdf",
    ];
    for package in metadata["packages"].as_array().unwrap() {
        let name = package["name"].as_str().unwrap();
        let deps: Vec<&str> = package["dependencies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["kind"].is_null())
            .map(|d| d["name"].as_str().unwrap())
            .collect();
        let forbid = |what: &[&str], why: &str| {
            if let Some(d) = deps.iter().find(|d| what.contains(d)) {
                panic!("{name} must not depend on {d}: {why}");
            }
        };
        if name == "cesmpc-model" {
            forbid(&core, "the model is the bottom layer");
        }
        if name == "cesmpc-qp" {
            forbid(&core, "the QP solvers know nothing of controllers, models or their reports");
        }
        if core.contains(&name) {
            forbid(&application, "the libraries know nothing about simulation, files of scenarios or the command line");
        }
        if name != "cesmpc-lmi" && name != "xtask" && !application.contains(&name) {
            forbid(&["cesmpc-blas"], "only the SDP of cesmpc-lmi needs BLAS");
        }
        if name != "xtask" {
            forbid(&["anyhow", "clap", "plotters", "indicatif"], "libraries return typed errors and draw nothing");
        }
    }
}

/// `cesmpc-mpc`, as a user depends on it, pulls in no simulator, scenario,
/// SDP or BLAS crate (`cargo tree -p cesmpc-mpc -e normal`).
#[test]
fn the_mpc_crate_alone_links_no_simulator_and_no_blas() {
    let output = std::process::Command::new(env!("CARGO"))
        .args(["tree", "-p", "cesmpc-mpc", "-e", "normal", "--prefix", "none", "--offline"])
        .current_dir(root())
        .output()
        .expect("cargo tree runs");
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let tree = String::from_utf8_lossy(&output.stdout);
    let names: Vec<&str> = tree.lines().filter_map(|l| l.split_whitespace().next()).collect();
    assert!(names.contains(&"faer") && names.contains(&"cesmpc-control"), "{tree}");
    for forbidden in
        ["cesmpc-sim", "cesmpc-scenario", "cesmpc-lmi", "cesmpc-blas", "blas-src", "openblas-src", "lapack-src"]
    {
        assert!(!names.contains(&forbidden), "cesmpc-mpc pulls in {forbidden}:\n{tree}");
    }
}

/// The `(package, feature)` pairs `cargo tree` resolves with the edges
/// `edges` for `selection` (e.g. `-p xtask`).
fn resolved_features(selection: &[&str], edges: &str) -> std::collections::BTreeSet<(String, String)> {
    let output = std::process::Command::new(env!("CARGO"))
        .args(["tree", "-e", edges, "--prefix", "none", "--offline"])
        .args(selection)
        .current_dir(root())
        .output()
        .expect("cargo tree runs");
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter(|l| !l.contains("(command-line)"))
        .filter_map(|l| {
            let (package, rest) = l.split_once(" feature \"")?;
            Some((package.to_owned(), rest.split('"').next()?.to_owned()))
        })
        .collect()
}

/// The README's test command, run after `cargo xtask run`, builds only the
/// test targets and the dev-dependencies: no dev-dependency turns on a
/// feature of a crate that xtask's own build uses (else cargo compiles that
/// crate, and every crate above it, a second time: rand, serde and approx
/// did, which rebuilt the whole workspace).
#[test]
fn the_tests_turn_on_no_feature_of_the_commands_dependencies() {
    let normal = resolved_features(&["-p", "xtask"], "normal,build,features");
    let packages: std::collections::BTreeSet<&str> = normal.iter().map(|(p, _)| p.as_str()).collect();
    let all = resolved_features(&["--workspace"], "all,features");
    let extra: Vec<_> = all.difference(&normal).filter(|(p, _)| packages.contains(p.as_str())).collect();
    assert!(packages.len() > 50, "{packages:?}");
    assert!(extra.is_empty(), "features only the tests turn on (give them to the workspace's dependency): {extra:?}");
}

/// Words that name a lock or a lazily initialised global (which locks the
/// first time), in Rust source.
const LOCKS: [&str; 7] = ["Mutex", "RwLock", "Condvar", "OnceLock", "LazyLock", "Once::", ".lock()"];

/// The locks named in `text`, outside comments.
fn locks_in(text: &str) -> Vec<&'static str> {
    let code: String = text.lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n");
    LOCKS.into_iter().filter(|w| code.contains(w)).collect()
}

/// A control step takes no lock, through every binding: the
/// crates and modules its code runs in name none (the thread-local error
/// message of the C ABI is per thread; the Python binding's mutex is
/// Python's, outside this path).
#[test]
fn the_step_path_takes_no_lock() {
    assert_eq!(locks_in("let m = std::sync::Mutex::new(0); // a Mutex in a comment"), ["Mutex"]);
    assert!(locks_in("// std::sync::Mutex only in a comment").is_empty());
    let mut files = vec![root().join("crates/scenario/src/erased.rs"), root().join("crates/scenario/src/config.rs")];
    for dir in ["capi", "control", "mpc", "qp", "model", "contour", "baselines"] {
        let src = root().join("crates").join(dir).join("src");
        let mut stack = vec![src];
        while let Some(d) = stack.pop() {
            for entry in std::fs::read_dir(&d).unwrap() {
                let path = entry.unwrap().path();
                if path.is_dir() {
                    stack.push(path);
                } else if path.extension().is_some_and(|e| e == "rs") {
                    files.push(path);
                }
            }
        }
    }
    assert!(files.len() > 40, "{} files", files.len());
    for file in files {
        let found = locks_in(&read(&file));
        assert!(found.is_empty(), "{} names {found:?}: a step must not lock", file.display());
    }
}

/// `name version` -> features of every package that `cargo tree` resolves
/// for the normal and build edges of `args` (a selection or a manifest) on
/// this machine's target.
fn package_features(args: &[&str]) -> std::collections::BTreeMap<String, String> {
    let output = std::process::Command::new(env!("CARGO"))
        .args(["tree", "-e", "normal,build", "--prefix", "none", "-f", "{p}|{f}"])
        .args(args)
        .current_dir(root())
        .output()
        .expect("cargo tree runs");
    assert!(
        output.status.success(),
        "cargo tree {args:?} (it needs the registry): {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter_map(|l| {
            let (package, features) = l.split_once('|')?;
            let key = package.split_whitespace().take(2).collect::<Vec<_>>().join(" ");
            Some((key, features.trim_end_matches(" (*)").trim().to_owned()))
        })
        .collect()
}

/// The `[profile.release*]` tables of a manifest, header -> sorted settings.
fn release_profiles(manifest: &str) -> std::collections::BTreeMap<String, Vec<String>> {
    let mut tables = std::collections::BTreeMap::<String, Vec<String>>::new();
    let mut current = None;
    for line in manifest.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('#')) {
        if line.starts_with('[') {
            current = line.starts_with("[profile.release").then(|| line.to_owned());
        } else if let Some(header) = &current {
            tables.entry(header.clone()).or_default().push(line.to_owned());
        }
    }
    tables.values_mut().for_each(|v| v.sort());
    tables
}

/// `pip install ./python`, run in the workspace's target folder after the
/// README's test command (as CI does), reuses what that command compiled:
/// the two workspaces resolve every shared package to the same version with
/// the same features and build it with the same release profile. One
/// exception cannot be aligned: pyo3's procedural macros turn on syn's
/// `extra-traits` and `visit-mut`, which (for procedural macros) only
/// another procedural macro or a build script could turn on in the
/// workspace, so serde's derive and the crates above serde (the project's
/// own) are compiled again; the linear algebra (faer, gemm, nalgebra,
/// Clarabel) is not.
#[test]
fn the_python_package_reuses_the_workspaces_dependencies() {
    let workspace = package_features(&["-p", "xtask"]);
    let python = package_features(&["--manifest-path", "python/Cargo.toml"]);
    let names = |m: &std::collections::BTreeMap<String, String>| -> std::collections::BTreeSet<String> {
        m.keys().map(|k| k.split(' ').next().unwrap_or_default().to_owned()).collect()
    };
    let shared = names(&workspace);
    assert!(shared.contains("faer") && names(&python).contains("pyo3"), "{shared:?}");
    let differing: Vec<_> = python
        .iter()
        .filter(|(k, _)| shared.contains(k.split(' ').next().unwrap_or_default()) && !k.starts_with("syn "))
        .filter(|(k, f)| workspace.get(*k) != Some(*f))
        .map(|(k, f)| format!("{k}: python [{f}], workspace [{}]", workspace.get(k).map_or("another version", |s| s)))
        .collect();
    assert!(
        differing.is_empty(),
        "align python/Cargo.lock, or give the feature to xtask's dependencies: {differing:#?}"
    );
    let profiles = release_profiles(&read(&root().join("Cargo.toml")));
    assert!(profiles.len() > 1, "{profiles:?}");
    assert_eq!(release_profiles(&read(&root().join("python/Cargo.toml"))), profiles);
}

/// The files a reader of the code, scenarios and docs meets (text files
/// under the repository's own folders; build output, virtual environments
/// and vendored test data aside).
fn authored_files() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            if path.is_dir() {
                if !(name.starts_with('.') && name != ".ci" && name != ".cargo"
                    || ["target", "data", "__pycache__", "node_modules", "out"].contains(&name.as_str())
                    || name.ends_with("venv"))
                {
                    walk(&path, out);
                }
            } else if ["rs", "py", "toml", "sh", "c", "h", "md", "yml", "yaml"]
                .iter()
                .any(|e| path.extension().is_some_and(|x| x == *e))
                || name == "run"
            {
                out.push(path);
            }
        }
    }
    let mut files = Vec::new();
    walk(&root(), &mut files);
    files.sort();
    files
}

/// Places where `text` cites an issue by number (the word, in any case,
/// with or without a plural `s`, a space or a `#`, then digits), as
/// `(line, text)`.
fn issue_citations(text: &str) -> Vec<(usize, String)> {
    let mut found = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let lower = line.to_lowercase();
        let mut rest = lower.as_str();
        while let Some(at) = rest.find("issue") {
            let after = rest[at + 5..].trim_start_matches('s').trim_start_matches(' ').trim_start_matches('#');
            if after.starts_with(|c: char| c.is_ascii_digit()) {
                found.push((i + 1, line.trim().to_owned()));
                break;
            }
            rest = &rest[at + 5..];
        }
    }
    found
}

#[test]
fn the_issue_citation_check_finds_a_citation() {
    // Built from parts, so that this file does not cite one itself.
    let word = "iss".to_owned() + "ue";
    let text =
        format!("fine\n// the structured solve ({word} 23)\n{word}s #4 and 5\nan {word} to fix\nIs{}UE 7\n", "S");
    let cited = issue_citations(&text);
    assert_eq!(cited.iter().map(|(line, _)| *line).collect::<Vec<_>>(), [2, 3, 5]);
}

/// Code, scenarios and docs say what they mean, not which issue asked for
/// it: an issue number tells a reader of the code nothing. The dated
/// history (CHANGELOG.md) may cite them.
#[test]
fn no_file_cites_an_issue_number() {
    let changelog = root().join("CHANGELOG.md");
    let files = authored_files();
    assert!(files.len() > 100, "found only {} files", files.len());
    let cited: Vec<String> = files
        .iter()
        .filter(|f| **f != changelog)
        .flat_map(|f| {
            let text = std::fs::read_to_string(f).unwrap_or_default();
            issue_citations(&text).into_iter().map(move |(line, text)| format!("{}:{line}: {text}", f.display()))
        })
        .collect();
    assert!(cited.is_empty(), "issue numbers cited:\n{}", cited.join("\n"));
}

/// docs/performance.md holds today's numbers, short enough to find them;
/// the history is CHANGELOG.md's, the generated tables docs/benchmarks.md's.
#[test]
fn the_performance_doc_is_todays_numbers() {
    let doc = read(&root().join("docs/performance.md"));
    assert!(doc.lines().count() <= 300, "docs/performance.md has {} lines", doc.lines().count());
    assert!(!doc.contains("bench-report:begin"), "the generated tables belong in docs/benchmarks.md");
    assert!(read(&root().join("docs/benchmarks.md")).contains("<!-- bench-report:begin -->"));
}

/// The library crates' errors are data: no function returns a bare
/// message (`Result<_, String>`), and no error variant holds one as its
/// only content for a bad input (`Input(String)`). Comments aside.
#[test]
fn library_errors_are_typed_not_strings() {
    let mut sources = Vec::new();
    for dir in crates().into_iter().filter(|d| !d.ends_with("xtask")).chain([root().join("python")]) {
        sources.extend(authored_files_under(&dir.join("src")));
    }
    assert!(sources.len() > 50, "found only {} sources", sources.len());
    let mut found = Vec::new();
    for file in &sources {
        for (i, line) in read(file).lines().enumerate() {
            let code = line.split("//").next().unwrap_or_default();
            let bare = code.contains("Result<") && code.contains(", String>");
            // A "cannot happen" variant: a second pass re-deriving what the
            // first already knew.
            if bare || code.contains("Input(String)") || code.contains("Inconsistent(") {
                found.push(format!("{}:{}: {}", file.display(), i + 1, line.trim()));
            }
        }
    }
    assert!(found.is_empty(), "errors as strings or impossible states:\n{}", found.join("\n"));
}

/// The places in `text` where an error repeats the error it wraps: a
/// message that prints `{cause}`, `{source}` or the `{0}` of a variant
/// holding an `…Error`, and a field `cause` that is not marked `#[source]`.
/// `(line, text)`, lines from 1.
fn repeated_sources(text: &str) -> Vec<(usize, String)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut found = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let code = line.trim();
        let message = code.strip_prefix("#[error(\"").map(|m| m.split("\")").next().unwrap_or(m));
        let holds_error = || {
            let variant = lines[i + 1..].iter().find(|l| !l.trim().starts_with("//") && !l.trim().starts_with("#["));
            variant.is_some_and(|v| v.contains("Error)") || v.contains("Error>)"))
        };
        let repeats = message.is_some_and(|m| {
            ["{cause}", "{cause:", "{source}", "{source:"].iter().any(|p| m.contains(p))
                || (m.contains("{0}") && holds_error())
        });
        let unmarked = code.starts_with("cause:") && lines[..i].last().is_none_or(|l| l.trim() != "#[source]");
        if repeats || unmarked {
            found.push((i + 1, code.to_owned()));
        }
    }
    found
}

/// The check finds each kind of repetition in a probe, and passes the
/// convention.
#[test]
fn the_repeated_source_check_finds_repetitions() {
    let probe = "#[error(\"cannot read `{source_name}`: {cause}\")]\nIo {\n#[source]\ncause: io::Error },\n\
        #[error(\"model: {0}\")]\nModel(#[from] ModelError),\n\
        #[error(\"`{0}` is not a table\")]\nNotATable(String),\n\
        #[error(\"results `{source_name}`\")]\nResults {\ncause: Problem },\n\
        #[error(\"kept\")]\nKept {\n#[source]\ncause: Problem },\n";
    let lines: Vec<usize> = repeated_sources(probe).into_iter().map(|(line, _)| line).collect();
    assert_eq!(lines, [1, 5, 11]);
}

/// An error that wraps another keeps it as its `source` and does not
/// print it: the chain reads each message once.
#[test]
fn wrapped_errors_are_sources_not_repeated() {
    let mut sources = Vec::new();
    for dir in crates().into_iter().chain([root().join("python")]) {
        sources.extend(authored_files_under(&dir.join("src")));
    }
    let found: Vec<String> = sources
        .iter()
        .flat_map(|f| {
            repeated_sources(&read(f)).into_iter().map(move |(line, text)| format!("{}:{line}: {text}", f.display()))
        })
        .collect();
    assert!(found.is_empty(), "errors that repeat their source:\n{}", found.join("\n"));
}

/// The Rust sources under `dir` (none when it does not exist).
fn authored_files_under(dir: &Path) -> Vec<PathBuf> {
    if !dir.exists() {
        return Vec::new();
    }
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|x| x == "rs") {
                out.push(path);
            }
        }
    }
    out
}

/// The lines of `text` that name a variant of the enum `name` (a match on
/// them), comments aside; lines from 1.
fn variants_named(text: &str, name: &str) -> Vec<usize> {
    let prefix = format!("{name}::");
    let named = |code: &str| {
        code.match_indices(&prefix)
            .any(|(i, p)| code[i + p.len()..].chars().next().is_some_and(|c| c.is_ascii_uppercase()))
    };
    let lines = text.lines().enumerate();
    lines.filter(|(_, l)| named(l.split("//").next().unwrap_or_default())).map(|(i, _)| i + 1).collect()
}

/// The check finds a variant, and not the type or its methods.
#[test]
fn the_variant_check_finds_a_variant() {
    let probe = "use spec::ControllerSpec;\nControllerSpec::CesMpc(s) => s.horizon,\nspec.kind() // ControllerSpec::Ctc\n\
        let s = ControllerSpec::deserialize(v)?;\nArmSpec::Urdf(u) => u.file,\n";
    assert_eq!(variants_named(probe, "ControllerSpec"), [2]);
    assert_eq!(variants_named(probe, "ArmSpec"), [5]);
}

/// The controller kinds and the robot families are each dispatched in one
/// place, their registry (`crates/scenario/src/kinds`,
/// `crates/scenario/src/families`): no other library source names a
/// variant of `ControllerSpec`, `ArmSpec` or `ResolvedArm`.
#[test]
fn kinds_and_families_are_dispatched_by_their_registry_only() {
    let mut sources = Vec::new();
    for dir in crates().into_iter().filter(|d| !d.ends_with("xtask")).chain([root().join("python")]) {
        sources.extend(authored_files_under(&dir.join("src")));
    }
    let mut found = Vec::new();
    for (registry, names) in [("kinds", &["ControllerSpec"][..]), ("families", &["ArmSpec", "ResolvedArm"])] {
        let registry = root().join("crates/scenario/src").join(registry);
        for file in sources.iter().filter(|f| !f.starts_with(&registry)) {
            let text = read(file);
            for name in names {
                found
                    .extend(variants_named(&text, name).into_iter().map(|l| format!("{}:{l}: {name}", file.display())));
            }
        }
    }
    assert!(found.is_empty(), "a dispatch outside its registry:\n{}", found.join("\n"));
}

/// A scenario's components are resolved in one pass: validation calls
/// `ScenarioSpec::components` once and keeps the result, which the build
/// uses.
#[test]
fn components_are_resolved_in_one_place() {
    let calls: Vec<String> = authored_files_under(&root().join("crates/scenario/src"))
        .iter()
        .flat_map(|f| {
            let text = read(f);
            let lines: Vec<(usize, String)> = (text.lines().enumerate())
                .filter(|(_, l)| l.split("//").next().unwrap_or_default().contains(".components::<"))
                .map(|(i, _)| (i + 1, f.display().to_string()))
                .collect();
            lines.into_iter().map(|(line, file)| format!("{file}:{line}"))
        })
        .collect();
    assert_eq!(calls.len(), 1, "{calls:?}");
    assert!(calls[0].contains("validate.rs"), "{calls:?}");
}
