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

/// The dependency table of `docs/architecture.md` (column "depends on")
/// lists exactly the normal dependencies that `cargo metadata` reports for
/// every workspace crate.
#[test]
fn architecture_dependency_table_matches_cargo_metadata() {
    let output = std::process::Command::new(env!("CARGO"))
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
        .current_dir(root())
        .output()
        .expect("cargo metadata runs");
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let metadata: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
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
