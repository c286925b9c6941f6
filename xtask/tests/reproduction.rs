//! docs/reproduction.md holds what `cargo xtask reproduce` writes now: the
//! command is run into a copy of the document, which must come out
//! unchanged. The command pins its BLAS kernels, so that this holds on
//! Intel's and AMD's CPUs alike.

use std::path::PathBuf;
use std::process::Command;

#[test]
fn the_reproduction_document_is_up_to_date() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = std::env::temp_dir().join(format!("cesmpc-reproduction-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let committed = std::fs::read_to_string(root.join("docs/reproduction.md")).unwrap();
    let doc = dir.join("reproduction.md");
    std::fs::write(&doc, &committed).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .arg("reproduce")
        .arg("--out")
        .arg(dir.join("out"))
        .arg("--doc")
        .arg(&doc)
        .arg("--img")
        .arg(dir.join("img"))
        .env_remove("OPENBLAS_CORETYPE")
        .current_dir(&root)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let written = std::fs::read_to_string(&doc).unwrap();
    let stale = committed.lines().zip(written.lines()).position(|(a, b)| a != b);
    assert!(
        written == committed,
        "docs/reproduction.md is stale from line {}: run `cargo xtask reproduce`",
        stale.map_or(committed.lines().count().min(written.lines().count()), |i| i) + 1
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
