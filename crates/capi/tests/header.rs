//! The checked-in header is what cbindgen generates from the crate now
//! (through `crates/capi/cbindgen`, a workspace of its own).
//! `CESMPC_BLESS=1 cargo test -p cesmpc-capi --test integration header`
//! rewrites it.

use std::path::PathBuf;
use std::process::Command;

#[test]
fn the_checked_in_header_is_the_generated_one() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let target = dir.join("../../target/cbindgen");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let output = Command::new(cargo)
        .args(["run", "--quiet", "--locked", "--manifest-path"])
        .arg(dir.join("cbindgen/Cargo.toml"))
        .arg("--")
        .arg(&dir)
        .env("CARGO_TARGET_DIR", &target)
        .output()
        .expect("cargo runs");
    assert!(output.status.success(), "the header generator failed: {}", String::from_utf8_lossy(&output.stderr));
    let now = String::from_utf8(output.stdout).expect("UTF-8");
    let path = dir.join("include/cesmpc.h");
    if std::env::var_os("CESMPC_BLESS").is_some() {
        std::fs::write(&path, &now).expect("write the header");
    }
    let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        checked_in == now,
        "{} is stale: regenerate it with CESMPC_BLESS=1 cargo test -p cesmpc-capi --test integration header",
        path.display()
    );
}
