//! Links the system OpenBLAS (BLAS and LAPACK) for Clarabel's SDP support.
//!
//! Clarabel's `sdp` feature declares BLAS/LAPACK functions but provides no
//! implementation; this crate's build script links the system library
//! (Debian: `apt-get install libopenblas-dev`; elsewhere set
//! `OPENBLAS_LIB_DIR`). Nothing is downloaded or compiled from source. Every
//! crate of the workspace that uses Clarabel depends on this one, because
//! Cargo unifies Clarabel's features across the workspace: once one crate
//! enables `sdp`, every binary that contains Clarabel needs the library.
//!
//! Depend on it and write `use cesmpc_blas as _;` so that the link takes
//! effect.
//!
//! # Example
//!
//! ```
//! use cesmpc_blas as _; // the link
//! cesmpc_blas::single_threaded(); // before solving SDPs on several threads
//! ```

use std::sync::Once;

#[allow(unsafe_code, reason = "the one FFI declaration of this crate")]
mod ffi {
    unsafe extern "C" {
        /// OpenBLAS's thread-count setter.
        pub safe fn openblas_set_num_threads(count: std::ffi::c_int);
    }
}

/// Makes OpenBLAS run on the calling thread only (once per process).
///
/// The SDPs here are tiny (matrices of order 10): BLAS threads only add
/// synchronisation, and with several sweep workers each spawning its own
/// BLAS threads they oversubscribe the cores (measured: a two-worker sweep
/// ran at 1.8 points/s with threaded OpenBLAS, 5.1 with one BLAS thread).
pub fn single_threaded() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| ffi::openblas_set_num_threads(1));
}
