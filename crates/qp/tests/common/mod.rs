//! The shared condensed-QP instances of `tests/data` (see its README), for
//! the tests and the benchmarks of this crate.
#![allow(dead_code, reason = "each test binary uses a subset")]

// A workspace build's Clarabel calls BLAS (see Cargo.toml).
use cesmpc_blas as _;
use cesmpc_qp::BoxQp;
use serde::Deserialize;

#[derive(Deserialize)]
struct File {
    #[serde(rename = "H")]
    h: Vec<Vec<f64>>,
    lb: Vec<f64>,
    ub: Vec<f64>,
    instances: Vec<Instance>,
}

/// One shared instance: linear term and reference minimiser.
#[derive(Deserialize)]
pub struct Instance {
    /// Linear term.
    pub f: Vec<f64>,
    /// Reference minimiser.
    pub x: Vec<f64>,
}

/// A shared instance file from `tests/data`: the QP with `f = 0` and the
/// instances.
pub fn load_instances(name: &str) -> (BoxQp, Vec<Instance>) {
    let data: File = read_data(name);
    (box_qp(&data.h, &data.lb, &data.ub), data.instances)
}

/// A JSON file of `tests/data`.
fn read_data<T: serde::de::DeserializeOwned>(name: &str) -> T {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The box QP with Hessian `h` (rows), bounds `lb`, `ub` and `f = 0`.
fn box_qp(h: &[Vec<f64>], lb: &[f64], ub: &[f64]) -> BoxQp {
    let mut qp = BoxQp::zeros(lb.len());
    for (i, row) in h.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            qp.h[(i, j)] = *v;
        }
    }
    for (i, (l, u)) in lb.iter().zip(ub).enumerate() {
        qp.lower[i] = *l;
        qp.upper[i] = *u;
    }
    qp
}

#[derive(Deserialize)]
struct PerInstanceFile {
    lb: Vec<f64>,
    ub: Vec<f64>,
    instances: Vec<PerInstance>,
}

#[derive(Deserialize)]
struct PerInstance {
    #[serde(rename = "H")]
    h: Vec<Vec<f64>>,
    f: Vec<f64>,
    x: Vec<f64>,
}

/// A shared file whose instances each have their own Hessian (the UR5
/// sets): per instance the QP and its reference minimiser.
pub fn load_per_instance(name: &str) -> Vec<(BoxQp, Vec<f64>)> {
    let data: PerInstanceFile = read_data(name);
    data.instances
        .into_iter()
        .map(|inst| {
            let mut qp = box_qp(&inst.h, &data.lb, &data.ub);
            for (i, f) in inst.f.iter().enumerate() {
                qp.f[i] = *f;
            }
            (qp, inst.x)
        })
        .collect()
}
