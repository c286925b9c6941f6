//! A missing OpenBLAS stops the build with a one-line message that says how
//! to install it, not with a linker error.

use std::path::PathBuf;
use std::process::Command;

#[test]
fn missing_openblas_gives_an_install_instruction() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let empty = std::env::temp_dir().join(format!("cesmpc-no-openblas-{}", std::process::id()));
    let target = std::env::temp_dir().join(format!("cesmpc-blas-target-{}", std::process::id()));
    std::fs::create_dir_all(&empty).unwrap();
    let out = Command::new(env!("CARGO"))
        .args(["check", "--offline", "--quiet", "-p", "cesmpc-blas", "--target-dir"])
        .arg(&target)
        .env("OPENBLAS_LIB_DIR", &empty)
        .current_dir(&root)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "the build must stop");
    assert!(stderr.contains("OpenBLAS not found") && stderr.contains("apt-get install libopenblas-dev"), "{stderr}");
    assert!(!stderr.contains("undefined reference"), "{stderr}");
    let _ = std::fs::remove_dir_all(&empty);
    let _ = std::fs::remove_dir_all(&target);
}
