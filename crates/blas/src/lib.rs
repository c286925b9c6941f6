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
