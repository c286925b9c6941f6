//! The shared UR5 QP sets (20 of the 100 instances of each, copied into
//! `crates/qp/tests/data`), read for the tests and the benchmarks: per
//! instance the state, the QP (its `H` and `f` are the condensed QP's times
//! `scale`) and the reference minimiser.

use std::path::PathBuf;

use serde_json::Value;

/// One instance of a UR5 set.
pub struct Ur5Instance {
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub scale: f64,
    pub h: Vec<Vec<f64>>,
    pub f: Vec<f64>,
    pub x: Vec<f64>,
}

/// The numbers of a JSON array.
fn numbers(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

/// The bounds `(lb, ub)` and the instances of the set `name`.
pub fn load(name: &str) -> (Vec<f64>, Vec<f64>, Vec<Ur5Instance>) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("../qp/tests/data").join(name)).unwrap();
    let file: Value = serde_json::from_str(&text).unwrap();
    let instances = file["instances"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| Ur5Instance {
            q: numbers(&i["q"]),
            qd: numbers(&i["qd"]),
            scale: i["scale"].as_f64().unwrap(),
            h: i["H"].as_array().unwrap().iter().map(numbers).collect(),
            f: numbers(&i["f"]),
            x: numbers(&i["x"]),
        })
        .collect();
    (numbers(&file["lb"]), numbers(&file["ub"]), instances)
}

/// The UR5 of `tests/data` (world to tool0).
pub fn ur5() -> cesmpc_model::SerialChain<6> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let chain = cesmpc_urdf::read_chain(&root.join("tests/data/ur5_robot.urdf"), "world", "tool0").unwrap();
    cesmpc_model::SerialChain::<6>::new(&chain.description).unwrap()
}
