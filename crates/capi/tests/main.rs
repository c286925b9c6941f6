//! Integration tests of the C ABI, one binary.
#![allow(unsafe_code)] // calls the C ABI as C does

mod abi;
mod header;
