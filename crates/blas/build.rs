//! Links the system OpenBLAS, which Clarabel's SDP support needs for BLAS and
//! LAPACK. Nothing is downloaded or built from source. A missing library is
//! reported in one line with the command that installs it.

use std::path::Path;

const DIRS: [&str; 6] = [
    "/usr/lib/x86_64-linux-gnu",
    "/usr/lib/aarch64-linux-gnu",
    "/usr/lib64",
    "/usr/lib",
    "/usr/local/lib",
    "/opt/homebrew/opt/openblas/lib",
];

fn main() {
    println!("cargo::rerun-if-env-changed=OPENBLAS_LIB_DIR");
    // OPENBLAS_LIB_DIR, when set, is the only folder searched.
    let custom = std::env::var("OPENBLAS_LIB_DIR").ok();
    let dirs: Vec<&str> = match &custom {
        Some(dir) => vec![dir.as_str()],
        None => DIRS.to_vec(),
    };
    let found = dirs.into_iter().find(|d| {
        ["libopenblas.so", "libopenblas.a", "libopenblas.dylib"].iter().any(|f| Path::new(d).join(f).exists())
    });
    match found {
        Some(dir) => {
            println!("cargo::rustc-link-search=native={dir}");
            println!("cargo::rustc-link-lib=openblas");
        }
        None => {
            println!(
                "cargo::error=OpenBLAS not found (needed by the SDP solver): install it with `sudo apt-get install libopenblas-dev` (Debian/Ubuntu) or set OPENBLAS_LIB_DIR to the folder holding libopenblas"
            );
        }
    }
}
