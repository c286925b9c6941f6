//! [`synthesize`]: the terminal-set synthesis (ERRATA 13-14), which splits
//! the SDP into the groups nothing couples (`blocks`), solves each (`sdp`)
//! and certifies the assembled answer (`certificate`).

use crate::blocks::{decoupled_blocks, solve_blocks};
use crate::certificate::{TerminalSet, certify};
use crate::problem::{TerminalSetProblem, validate};
use crate::sdp::solve_two_pass;
use crate::{LmiError, Uncertified};

/// Solves the SDP of ERRATA 14 with γ = 1, maximising `log det S` (the
/// volume of Ω):
///
/// ```text
/// [ S          (AS+BY)ᵀ   S Fᵀ    Yᵀ Gᵀ ]
/// [ AS+BY      S          0       0     ]  ⪰ 0,    [ X  Y ]  ⪰ 0,  X_jj <= v_max_j²,
/// [ F S        0          I       0     ]          [ Yᵀ S ]
/// [ G Y        0          0       I     ]
/// ```
///
/// with `FᵀF = Q`, `GᵀG = R`, then `P = S⁻¹`, `H = Y S⁻¹`. `log det S` is
/// represented exactly by `[S Z; Zᵀ diag(Z)] ⪰ 0` with `Z` lower triangular
/// and `t_i <= log Z_ii` (exponential cones). The result is checked against
/// the decrease inequality and the input bound; a small violation (solver
/// tolerance) is removed by scaling `P` up by at most [`MAX_BACK_OFF`](crate::MAX_BACK_OFF), which
/// shrinks Ω and keeps both certificates valid.
///
/// Groups of states and inputs that no entry of `A`, `B`, `Q`, `R` couples
/// (each joint of the double integrator with diagonal weights) are solved as
/// separate SDPs, which has the same optimum (a symmetry argument, at
/// `decoupled_blocks` in the source):
/// a 6-joint arm is six 2 x 2 problems instead of one 12 x 12 problem, whose
/// badly scaled cones Clarabel does not solve. The certificate is checked on
/// the assembled whole.
///
/// # Errors
/// [`LmiError::Solver`] when Clarabel finds the SDP infeasible or fails
/// without an iterate, [`LmiError::Uncertified`] when the answer cannot be
/// certified. A solve that stalls (e.g. `InsufficientProgress` on a badly
/// scaled first pass) is not an error by itself: its iterate is used, and
/// the certificate decides; the status is kept in the diagnostics.
pub fn synthesize(problem: &TerminalSetProblem) -> Result<TerminalSet, LmiError> {
    validate(problem)?;
    cesmpc_blas::single_threaded();
    let blocks = decoupled_blocks(problem);
    let solved = if blocks.len() > 1 && blocks.iter().all(|(states, inputs)| !states.is_empty() && !inputs.is_empty()) {
        solve_blocks(problem, &blocks)?
    } else {
        solve_two_pass(problem)?
    };
    let p_raw = solved.s.try_inverse().ok_or(LmiError::Uncertified(Uncertified::Singular("S")))?;
    let h = &solved.y * &p_raw;
    certify(problem, p_raw, h, solved.info)
}
