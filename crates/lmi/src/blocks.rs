//! The decomposition of the SDP into the groups of states and inputs that
//! nothing couples (a union-find on the sparsity pattern), solved one by
//! one and assembled.

use clarabel::solver::SolverStatus;
use nalgebra::{DMatrix, DVector};

use crate::LmiError;
use crate::problem::TerminalSetProblem;
use crate::sdp::{SolveInfo, Solved, solve_two_pass};

/// The groups of states and inputs (indices into `δ` and `v`) that no
/// entry of `A`, `B`, `Q` or `R` couples: the connected components of
/// their sparsity pattern, each sorted, in order of their first state.
///
/// The SDP separates over these groups exactly. Flipping the sign of one
/// group's states and inputs maps the feasible set onto itself (the input
/// bound `X_jj <= v_max_j²` is per input) and leaves `log det S` unchanged;
/// averaging an optimum with its flip is feasible (convexity) and no worse
/// (concavity), and zeroes every `S`, `Y`, `X` entry between that group and
/// the rest. With all such entries zero every LMI is block diagonal, so the
/// problem is one independent SDP per group, with `log det S` their sum.
pub(crate) fn decoupled_blocks(problem: &TerminalSetProblem) -> Vec<(Vec<usize>, Vec<usize>)> {
    let (m, p) = (problem.a.nrows(), problem.b.ncols());
    // Nodes 0..m are states, m..m+p inputs.
    let mut parent: Vec<usize> = (0..m + p).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let mut join = |i: usize, j: usize| {
        let (a, b) = (root(&mut parent, i), root(&mut parent, j));
        parent[a.max(b)] = a.min(b);
    };
    for i in 0..m {
        for j in 0..m {
            if problem.a[(i, j)] != 0.0 || problem.q[(i, j)] != 0.0 {
                join(i, j);
            }
        }
        for j in 0..p {
            if problem.b[(i, j)] != 0.0 {
                join(i, m + j);
            }
        }
    }
    for i in 0..p {
        for j in 0..p {
            if problem.r[(i, j)] != 0.0 {
                join(m + i, m + j);
            }
        }
    }
    let mut groups: Vec<(usize, Vec<usize>, Vec<usize>)> = Vec::new();
    for node in 0..m + p {
        let r = root(&mut parent, node);
        let k = match groups.iter().position(|g| g.0 == r) {
            Some(k) => k,
            None => {
                groups.push((r, Vec::new(), Vec::new()));
                groups.len() - 1
            }
        };
        if node < m { groups[k].1.push(node) } else { groups[k].2.push(node - m) }
    }
    groups.into_iter().map(|(_, states, inputs)| (states, inputs)).collect()
}

/// The problem restricted to one group of states and inputs.
fn restricted(problem: &TerminalSetProblem, states: &[usize], inputs: &[usize]) -> TerminalSetProblem {
    let pick = |m: &DMatrix<f64>, rows: &[usize], cols: &[usize]| {
        DMatrix::from_fn(rows.len(), cols.len(), |i, j| m[(rows[i], cols[j])])
    };
    let pick_vector = |v: &DVector<f64>, idx: &[usize]| DVector::from_fn(idx.len(), |i, _| v[idx[i]]);
    TerminalSetProblem {
        a: pick(&problem.a, states, states),
        b: pick(&problem.b, states, inputs),
        q: pick(&problem.q, states, states),
        r: pick(&problem.r, inputs, inputs),
        v_max: pick_vector(&problem.v_max, inputs),
        state_scale: pick_vector(&problem.state_scale, states),
        input_scale: pick_vector(&problem.input_scale, inputs),
    }
}

/// One SDP per decoupled group ([`decoupled_blocks`]), assembled into the
/// block-diagonal `S` and `Y` of the whole problem. A group whose
/// restricted problem equals an earlier group's (joints with the same
/// weights and bound) takes that group's solution: the solver is
/// deterministic, so solving it again would give the same numbers.
pub(crate) fn solve_blocks(
    problem: &TerminalSetProblem,
    blocks: &[(Vec<usize>, Vec<usize>)],
) -> Result<Solved, LmiError> {
    let (m, p) = (problem.a.nrows(), problem.b.ncols());
    let mut s = DMatrix::zeros(m, m);
    let mut y = DMatrix::zeros(p, m);
    let mut statuses: Vec<SolverStatus> = Vec::new();
    let (mut iterations, mut time) = (0, 0.0);
    let mut solved: Vec<(TerminalSetProblem, Solved)> = Vec::new();
    for (states, inputs) in blocks {
        let group = restricted(problem, states, inputs);
        let index = match solved.iter().position(|(earlier, _)| *earlier == group) {
            Some(index) => index,
            None => {
                let part = solve_two_pass(&group)?;
                for &status in &part.info.statuses {
                    if !statuses.contains(&status) {
                        statuses.push(status);
                    }
                }
                iterations += part.info.iterations;
                time += part.info.time;
                solved.push((group, part));
                solved.len() - 1
            }
        };
        let part = &solved[index].1;
        for (a, &i) in states.iter().enumerate() {
            for (b, &j) in states.iter().enumerate() {
                s[(i, j)] = part.s[(a, b)];
            }
        }
        for (a, &i) in inputs.iter().enumerate() {
            for (b, &j) in states.iter().enumerate() {
                y[(i, j)] = part.y[(a, b)];
            }
        }
    }
    Ok(Solved { s, y, info: SolveInfo { statuses, iterations, time, blocks: blocks.len() } })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log_det(s: &DMatrix<f64>) -> f64 {
        s.clone().cholesky().expect("S > 0").l().diagonal().iter().map(|d| 2.0 * d.ln()).sum()
    }

    /// The block-by-block solve reaches the optimum of the whole SDP: on
    /// two-joint problems with unequal joints, `log det S` agrees to solver
    /// tolerance and `S` entry by entry.
    #[test]
    fn the_blocks_have_the_optimum_of_the_whole_sdp() {
        let cases = [
            (0.002, [10.0, 10.0], [0.0, 0.0], [0.0, 0.0], [50.0, 50.0]),
            (0.002, [10.0, 40.0], [0.1, 0.0], [0.0, 1e-5], [23.0, 180.0]),
            (0.005, [3.0, 90.0], [0.5, 0.02], [1e-5, 0.0], [8.0, 60.0]),
        ];
        for (t, q1, q2, r, v_max) in cases {
            let problem = TerminalSetProblem::double_integrator(t, &q1, &q2, &r, &v_max).unwrap();
            let blocks = decoupled_blocks(&problem);
            assert_eq!(blocks, vec![(vec![0, 2], vec![0]), (vec![1, 3], vec![1])]);
            let whole = solve_two_pass(&problem).unwrap();
            let split = solve_blocks(&problem, &blocks).unwrap();
            let (a, b) = (log_det(&whole.s), log_det(&split.s));
            assert!((a - b).abs() <= 1e-6, "log det S: whole {a}, blocks {b}");
            for i in 0..4 {
                for j in 0..4 {
                    let scale = (whole.s[(i, i)] * whole.s[(j, j)]).sqrt();
                    assert!((whole.s[(i, j)] - split.s[(i, j)]).abs() <= 1e-5 * scale, "S[{i},{j}]");
                }
            }
        }
    }

    /// Any coupling entry joins the groups it touches.
    #[test]
    fn a_coupling_entry_joins_its_groups() {
        let base = TerminalSetProblem::double_integrator(0.002, &[1.0; 3], &[0.0; 3], &[0.0; 3], &[10.0; 3]).unwrap();
        assert_eq!(decoupled_blocks(&base).len(), 3);
        let mut coupled_q = base.clone();
        coupled_q.q[(0, 4)] = 0.1;
        coupled_q.q[(4, 0)] = 0.1;
        assert_eq!(decoupled_blocks(&coupled_q), vec![(vec![0, 1, 3, 4], vec![0, 1]), (vec![2, 5], vec![2])]);
        let mut coupled_r = base.clone();
        coupled_r.r[(2, 0)] = 1e-6;
        assert_eq!(decoupled_blocks(&coupled_r), vec![(vec![0, 2, 3, 5], vec![0, 2]), (vec![1, 4], vec![1])]);
        let mut coupled_a = base.clone();
        coupled_a.a[(1, 5)] = 1e-3;
        assert_eq!(decoupled_blocks(&coupled_a).len(), 2);
        let mut coupled_b = base;
        coupled_b.b[(3, 2)] = 1e-3;
        assert_eq!(decoupled_blocks(&coupled_b), vec![(vec![0, 2, 3, 5], vec![0, 2]), (vec![1, 4], vec![1])]);
    }
}
