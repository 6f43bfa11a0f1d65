//! LQG: a linear system observed through noise, filtered by a steady-state Kalman
//! filter; the lecture's POMDP, whose optimum is known in closed form.
//!
//! ```text
//! x' = A x + B u + w,   w ~ N(0, W)        stage cost  x'Qx + u'Ru
//! y  = C x + v,         v ~ N(0, V)        the policy sees the estimate x̂ only
//! ```
//!
//! Each step: observe `y = Cx + v`, filter `x̂ ← x̂⁻ + L(y − Cx̂⁻)` with the
//! steady-state gain `L`, act `u = π(x̂)`, pay `x'Qx + u'Ru`, then `x ← Ax + Bu + w` and
//! `x̂⁻ ← Ax̂ + Bu`; `x₀ = 0` and `x̂⁻₀ = 0`. A scenario's payoff is minus the average
//! stage cost over the horizon (default 400). The internal state is `[x, x̂]` with `x̂`
//! already filtered with the current observation, so a step pays, moves, observes the
//! next `y` and filters it.
//!
//! | state       | meaning                                           |
//! |-------------|---------------------------------------------------|
//! | `0..n`      | the true state `x`                                |
//! | `n..2n`     | the filtered estimate `x̂` (the observation)       |
//!
//! Noise (the scenario's normals): reset, `p` normals for the first observation noise;
//! step, `n` normals for `w` then `p` for the next `v`, each scaled by a square root of
//! its covariance. Actions are unbounded. Default: the double integrator (dt 0.1) of
//! the lecture, `A = [[1, .1], [0, 1]]`, `B = [.005; .1]`, `C = [1 0]`, `Q = I`,
//! `R = 0.1`, `W = 0.01 I`, `V = 0.1`, whose optimum is `J* = 0.508713`.
//!
//! Theory (all exact, no Monte Carlo): `P = DARE(A, B, Q, R)`, `K = (R + B'PB)⁻¹B'PA`;
//! `Σ = DARE(A', C', W, V)`, `L = ΣC'(CΣC' + V)⁻¹`, `Σ⁺ = Σ − LCΣ`;
//! `J* = tr(PW) + tr(K'(R + B'PB)KΣ⁺)`, reached by `u = −Kx̂`. The average cost of any
//! gain `u = −Fx̂` follows from the stationary covariance `S` of `z = [x; x̂]`:
//! `S = MSM' + G·diag(W, V)·G'` with `M = [[A, −BF], [LCA, (I−LC)A − BF]]` and
//! `G = [[I, 0], [LC, L]]`; `J(F) = tr(Q S_xx) + tr(F'RF S_x̂x̂)`.
//!
//! Numerics at any scale: definiteness is judged against each matrix's own size, and
//! the structural tests (PBH, `rank [A − λI, B] = n` for every `|λ| ≥ 1`) on the pencil
//! scaled column-wise, so `B` of 10¹⁰ or `R` of 10⁻²⁰ is judged as `B` or `R` of 1. A
//! Riccati equation is solved by doubling and its solution checked against the
//! equation; when doubling fails or misses (an input weight far from `B'PB` makes
//! `I + GH` numerically singular), Newton's method (Hewer 1971) finishes from a
//! stabilizing gain, inverting `R + B'PB` and never `R`. A failed stabilizability or
//! detectability test that a solve with clearly stable closed loops contradicts was a
//! rounding artefact and is overruled; a refusal names the test, or the equation and
//! its matrices.

use nalgebra::{Complex, DMatrix};
use pegasus_core::{
    ActionSpace, Draws, LaneSimulator, LaneTransition, Payoff, PolicyClass, PolicyError,
    PolicyFile, PolicyKind, Simulator, Transition,
};
use pegasus_lanes::{Lane, Mask};
use serde::Deserialize;

use crate::ConfigError;

/// The system matrices (`--env-config`), as nested lists of rows.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct LqgConfig {
    /// Dynamics, n × n.
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    /// Input matrix, n × m.
    #[serde(rename = "B")]
    pub b: Vec<Vec<f64>>,
    /// Observation matrix, p × n.
    #[serde(rename = "C")]
    pub c: Vec<Vec<f64>>,
    /// State cost, n × n, symmetric positive semi-definite.
    #[serde(rename = "Q")]
    pub q: Vec<Vec<f64>>,
    /// Input cost, m × m, symmetric positive definite.
    #[serde(rename = "R")]
    pub r: Vec<Vec<f64>>,
    /// Process noise covariance, n × n, symmetric positive semi-definite.
    #[serde(rename = "W")]
    pub w: Vec<Vec<f64>>,
    /// Observation noise covariance, p × p, symmetric positive definite.
    #[serde(rename = "V")]
    pub v: Vec<Vec<f64>>,
}

impl Default for LqgConfig {
    fn default() -> Self {
        LqgConfig {
            a: vec![vec![1.0, 0.1], vec![0.0, 1.0]],
            b: vec![vec![0.005], vec![0.1]],
            c: vec![vec![1.0, 0.0]],
            q: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            r: vec![vec![0.1]],
            w: vec![vec![0.01, 0.0], vec![0.0, 0.01]],
            v: vec![vec![0.1]],
        }
    }
}

/// The closed-form solution of an LQG system.
#[derive(Clone, Debug, PartialEq)]
pub struct LqgOptimum {
    /// `K`: the optimal control is `u = −K x̂` (m × n).
    pub gain: DMatrix<f64>,
    /// `L`: the steady-state Kalman gain (n × p).
    pub kalman_gain: DMatrix<f64>,
    /// `J*`: the optimal average stage cost.
    pub average_cost: f64,
    /// `tr(PW)`: the average cost of full-state LQR, a lower bound.
    pub lqr_average_cost: f64,
}

/// Why an LQG system was refused; the message names the matrix (`A`, `B`, `C`, `Q`,
/// `R`, `W` or `V`, as in the JSON configuration).
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum LqgError {
    /// A row of a different length than row 0.
    #[error("matrix {matrix}: row {row} has {found} entries, row 0 has {expected}")]
    RaggedRow {
        /// The matrix.
        matrix: &'static str,
        /// The offending row.
        row: usize,
        /// Its entries.
        found: usize,
        /// Entries in row 0.
        expected: usize,
    },
    /// An entry that is NaN or ±∞.
    #[error("matrix {matrix}: row {row} holds the non-finite number {value}")]
    NonFinite {
        /// The matrix.
        matrix: &'static str,
        /// The row holding it.
        row: usize,
        /// The entry.
        value: f64,
    },
    /// An entry so large that the products the solver forms overflow.
    #[error(
        "matrix {matrix}: row {row} holds {value:e}, beyond ±{MAX_ENTRY:e} (products of two such entries overflow)"
    )]
    Magnitude {
        /// The matrix.
        matrix: &'static str,
        /// The row holding it.
        row: usize,
        /// The entry.
        value: f64,
    },
    /// Not as many rows as the other matrices ask for.
    #[error("matrix {matrix} has {found} rows, expected {expected}")]
    WrongRowCount {
        /// The matrix.
        matrix: &'static str,
        /// Rows given.
        found: usize,
        /// Rows it needs.
        expected: usize,
    },
    /// Not as many columns as the other matrices ask for.
    #[error("matrix {matrix} has {found} columns, expected {expected}")]
    WrongColumnCount {
        /// The matrix.
        matrix: &'static str,
        /// Columns given.
        found: usize,
        /// Columns it needs.
        expected: usize,
    },
    /// `A` is empty or not square.
    #[error("matrix {matrix} must be square and non-empty, not {rows}×{columns}")]
    NotSquare {
        /// The matrix (`A`).
        matrix: &'static str,
        /// Its rows.
        rows: usize,
        /// Its columns.
        columns: usize,
    },
    /// No inputs (`B` without columns) or no observations (`C` without rows).
    #[error("matrix {matrix} needs at least one {needs}")]
    Empty {
        /// The matrix (`B` or `C`).
        matrix: &'static str,
        /// `"column"` or `"row"`.
        needs: &'static str,
    },
    /// More states or observations than the step's buffers hold.
    #[error("matrix {matrix}: at most {limit} states and observations, not {found}")]
    TooLarge {
        /// The matrix whose size is too large (`A` for states, `C` for observations).
        matrix: &'static str,
        /// The limit.
        limit: usize,
        /// The size given.
        found: usize,
    },
    /// A cost or covariance that is not symmetric.
    #[error("matrix {matrix} is not symmetric")]
    NotSymmetric {
        /// The matrix (`Q`, `R`, `W` or `V`).
        matrix: &'static str,
    },
    /// `R` or `V` with an eigenvalue ≤ 0.
    #[error(
        "matrix {matrix} is not positive definite (smallest eigenvalue {smallest_eigenvalue:e})"
    )]
    NotPositiveDefinite {
        /// The matrix (`R` or `V`).
        matrix: &'static str,
        /// Its smallest eigenvalue.
        smallest_eigenvalue: f64,
    },
    /// `R` or `V` whose eigenvalues are positive but so spread that the smallest is
    /// within rounding of 0 (10⁻¹² of its largest entry).
    #[error(
        "matrix {matrix} is singular to working precision: its eigenvalues run from {smallest_eigenvalue:e} to {largest_eigenvalue:e}"
    )]
    NumericallySingular {
        /// The matrix (`R` or `V`).
        matrix: &'static str,
        /// Its smallest eigenvalue.
        smallest_eigenvalue: f64,
        /// Its largest eigenvalue.
        largest_eigenvalue: f64,
    },
    /// `Q` or `W` with a negative eigenvalue.
    #[error(
        "matrix {matrix} is not positive semi-definite (smallest eigenvalue {smallest_eigenvalue:e})"
    )]
    NotPositiveSemiDefinite {
        /// The matrix (`Q` or `W`).
        matrix: &'static str,
        /// Its smallest eigenvalue.
        smallest_eigenvalue: f64,
    },
    /// A mode of `A` on or outside the unit circle that `B` cannot steer.
    #[error(
        "matrix B: the pair (A, B) is not stabilizable: the mode {mode} of A cannot be steered{}",
        rank_note(*reach)
    )]
    NotStabilizable {
        /// The eigenvalue of `A`.
        mode: Complex<f64>,
        /// The smallest singular value of the scaled PBH pencil, relative to its largest.
        reach: f64,
    },
    /// A mode of `A` on or outside the unit circle that `C` does not observe.
    #[error(
        "matrix C: the pair (A, C) is not detectable: the mode {mode} of A is not observed{}",
        rank_note(*reach)
    )]
    NotDetectable {
        /// The eigenvalue of `A`.
        mode: Complex<f64>,
        /// The smallest singular value of the scaled PBH pencil, relative to its largest.
        reach: f64,
    },
    /// An unstable mode of `A` that `Q` does not penalize.
    #[error(
        "matrix Q: the unstable mode {mode} of A carries no cost, so the optimal control leaves it unstable"
    )]
    UncostedMode {
        /// The eigenvalue of `A`.
        mode: Complex<f64>,
    },
    /// An unstable mode of `A` that `W` does not excite.
    #[error(
        "matrix W: the unstable mode {mode} of A has no process noise, so the Kalman filter does not converge"
    )]
    UnexcitedMode {
        /// The eigenvalue of `A`.
        mode: Complex<f64>,
    },
    /// A Riccati equation could not be solved (though every structural test passed).
    #[error(
        "the {equation} Riccati equation in {} has no solution: {failure}",
        unknowns(equation)
    )]
    Riccati {
        /// `"control"` (`A, B, Q, R`) or `"filter"` (`A', C', W, V`).
        equation: &'static str,
        /// What went wrong.
        failure: RiccatiFailure,
    },
    /// A matrix the solution inverts is singular.
    #[error("{what} is singular")]
    Singular {
        /// The matrix, as in the theory (`R + B'PB`, `CΣC' + V`).
        what: &'static str,
    },
    /// The optimal gain leaves `A − BK` unstable.
    #[error(
        "the control Riccati equation in A, B, Q, R: its gain K leaves A − BK with spectral radius {radius} (≥ 1){}",
        weight_hint("R", "B'PB", *weight_ratio, "control is too costly to move")
    )]
    UnstableControl {
        /// The spectral radius of `A − BK`.
        radius: f64,
        /// `‖R‖ / ‖B'PB‖`: how much heavier the input weight is than what it buys.
        weight_ratio: f64,
    },
    /// The Kalman gain leaves `(I − LC)A` unstable.
    #[error(
        "the filter Riccati equation in A, C, W, V: its gain L leaves (I − LC)A with spectral radius {radius} (≥ 1){}",
        weight_hint("V", "CΣC'", *weight_ratio, "observations are too noisy to reveal")
    )]
    UnstableFilter {
        /// The spectral radius of `(I − LC)A`.
        radius: f64,
        /// `‖V‖ / ‖CΣC'‖`: how much heavier the observation noise is than the signal.
        weight_ratio: f64,
    },
}

/// A rank test's margin, when it is not plainly zero: a mode reached at 10⁻¹⁰ of the
/// pencil's scale may be a rounding artefact of a badly scaled system, and the user
/// should see how close the verdict was.
fn rank_note(reach: f64) -> String {
    if reach > 1e-13 {
        format!(" (the rank test reaches it at {reach:.1e} of its scale, below {RANK_TOLERANCE:e})")
    } else {
        String::new()
    }
}

/// The matrices of a Riccati equation, for messages.
fn unknowns(equation: &str) -> &'static str {
    match equation {
        "control" => "A, B, Q, R",
        _ => "A', C', W, V",
    }
}

/// Why a closed loop stays on the unit circle when the weight dwarfs what it weighs:
/// the optimal correction is then below double precision.
fn weight_hint(weight: &str, against: &str, ratio: f64, consequence: &str) -> String {
    if ratio > 1e12 {
        format!(
            ": matrix {weight} is {ratio:.1e} times {against}, so the {consequence} the modes of A on the unit circle within double precision"
        )
    } else {
        String::new()
    }
}

/// Why a Riccati equation gave no solution.
#[derive(Clone, Copy, Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum RiccatiFailure {
    /// The input weight (`R`, or `V` for the filter) cannot be inverted.
    #[error("matrix {matrix} is singular")]
    SingularWeight {
        /// `R` or `V`.
        matrix: &'static str,
    },
    /// `I + G H` was singular at some iteration.
    #[error("the doubling iteration met a singular matrix")]
    SingularIteration,
    /// The iterate grew to ±∞ or NaN.
    #[error("the Riccati iteration diverged")]
    Diverged,
    /// No fixed point within the iteration limit.
    #[error("the Riccati iteration did not converge")]
    NotConverged,
    /// Neither the doubling iteration nor Newton's method found a solution that meets
    /// the equation to [`RICCATI_TOLERANCE`].
    #[error(
        "no solution meets it: the closest misses by {residual:e} of its terms (the tolerance is {RICCATI_TOLERANCE:e})"
    )]
    Inaccurate {
        /// The smallest relative residual reached.
        residual: f64,
    },
}

/// Why a policy file is not a gain whose exact cost [`Lqg::gain_of_policy`] can read.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum GainError {
    /// The policy is not linear, or has a non-zero bias.
    #[error(
        "the exact cost needs a linear policy without bias (a pure gain u = W·x̂), not a {kind} policy{}",
        if *with_bias { " with a bias" } else { "" }
    )]
    NotAPureGain {
        /// The file's policy kind.
        kind: PolicyKind,
        /// Whether it has a non-zero bias.
        with_bias: bool,
    },
    /// The file does not fit the system (its dimensions, a non-finite weight, ...).
    #[error(transparent)]
    Policy(#[from] PolicyError),
}

/// The LQG environment.
#[derive(Clone, Debug)]
pub struct Lqg {
    n: usize,
    m: usize,
    p: usize,
    matrices: Matrices,
    optimum: LqgOptimum,
    // Row-major copies for the step.
    rows: Rows,
}

#[derive(Clone, Debug)]
struct Matrices {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    w: DMatrix<f64>,
    v: DMatrix<f64>,
}

#[derive(Clone, Debug)]
struct Rows {
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    q: Vec<f64>,
    r: Vec<f64>,
    l: Vec<f64>,
    w_root: Vec<f64>,
    v_root: Vec<f64>,
}

fn row_major(m: &DMatrix<f64>) -> Vec<f64> {
    m.transpose().as_slice().to_vec()
}

/// `out = M x` for the row-major `rows × cols` matrix `m`, lane by lane.
#[inline(always)]
fn mul<L: Lane>(out: &mut [L], m: &[f64], x: &[L]) {
    let cols = x.len();
    for (o, row) in out.iter_mut().zip(m.chunks_exact(cols)) {
        let mut sum = L::splat(0.0);
        for (&a, &b) in row.iter().zip(x) {
            sum = sum + b * a;
        }
        *o = sum;
    }
}

/// `x' M x` for the row-major square `m`, lane by lane.
#[inline(always)]
fn quadratic<L: Lane>(m: &[f64], x: &[L]) -> L {
    let n = x.len();
    let mut total = L::splat(0.0);
    for (i, row) in m.chunks_exact(n).enumerate() {
        let mut sum = L::splat(0.0);
        for (&a, &b) in row.iter().zip(x) {
            sum = sum + b * a;
        }
        total = total + x[i] * sum;
    }
    total
}

impl Lqg {
    /// The LQG system of `config`, validated and solved.
    pub fn new(config: LqgConfig) -> Result<Lqg, ConfigError> {
        let a = matrix("A", &config.a, None, None)?;
        let n = a.nrows();
        if n == 0 || a.ncols() != n {
            return Err(LqgError::NotSquare {
                matrix: "A",
                rows: a.nrows(),
                columns: a.ncols(),
            }
            .into());
        }
        let b = matrix("B", &config.b, Some(n), None)?;
        let m = b.ncols();
        let c = matrix("C", &config.c, None, Some(n))?;
        let p = c.nrows();
        if m == 0 {
            return Err(LqgError::Empty {
                matrix: "B",
                needs: "column",
            }
            .into());
        }
        if p == 0 {
            return Err(LqgError::Empty {
                matrix: "C",
                needs: "row",
            }
            .into());
        }
        for (matrix, found) in [("A", n), ("C", p)] {
            if found > MAX_SMALL {
                return Err(LqgError::TooLarge {
                    matrix,
                    limit: MAX_SMALL,
                    found,
                }
                .into());
            }
        }
        let q = matrix("Q", &config.q, Some(n), Some(n))?;
        let r = matrix("R", &config.r, Some(m), Some(m))?;
        let w = matrix("W", &config.w, Some(n), Some(n))?;
        let v = matrix("V", &config.v, Some(p), Some(p))?;
        check_symmetric_definite("Q", &q, false)?;
        check_symmetric_definite("R", &r, true)?;
        check_symmetric_definite("W", &w, false)?;
        check_symmetric_definite("V", &v, true)?;
        let matrices = Matrices {
            a,
            b,
            c,
            q,
            r,
            w,
            v,
        };
        let optimum = match structural_defect(&matrices) {
            None => solve(&matrices, 0.0)?,
            Some((defect, false)) => return Err(defect.into()),
            // A rank decision on an ill-scaled pencil is only numerical: a solve whose
            // closed loops are stable with room to spare proves the pair is fine.
            Some((defect, true)) => {
                solve(&matrices, CONFIRMED_MARGIN).map_err(|_| ConfigError::from(defect))?
            }
        };
        let rows = Rows {
            a: row_major(&matrices.a),
            b: row_major(&matrices.b),
            c: row_major(&matrices.c),
            q: row_major(&matrices.q),
            r: row_major(&matrices.r),
            l: row_major(&optimum.kalman_gain),
            w_root: row_major(&symmetric_root(&matrices.w)),
            v_root: row_major(&symmetric_root(&matrices.v)),
        };
        Ok(Lqg {
            n,
            m,
            p,
            matrices,
            optimum,
            rows,
        })
    }

    /// The optimal controller and its cost.
    pub fn optimum(&self) -> &LqgOptimum {
        &self.optimum
    }

    /// The exact average stage cost of the linear policy `u = G x̂` (a policy file's
    /// weights), or `None` if the closed loop is unstable (the cost grows without bound).
    pub fn average_cost_of_policy(&self, gain: &DMatrix<f64>) -> Option<f64> {
        average_cost(&self.matrices, &self.optimum.kalman_gain, &(-gain))
    }

    /// The optimal controller `u = −K x̂` as a policy file for env `lqg`: a linear
    /// policy without bias whose weights are `−K`.
    pub fn optimal_policy_file(&self) -> PolicyFile {
        self.gain_class()
            .to_file((-&self.optimum.gain).transpose().as_slice(), "lqg")
    }

    /// The gain `G` (m × n, `u = G x̂`) of a policy file, for
    /// [`Lqg::average_cost_of_policy`]. Only a linear policy without bias (or with an
    /// all-zero one) is a pure gain; its dimensions must fit this system.
    pub fn gain_of_policy(&self, file: &PolicyFile) -> Result<DMatrix<f64>, GainError> {
        let with_bias = file
            .bias
            .as_ref()
            .is_some_and(|b| b.iter().any(|x| *x != 0.0));
        if file.kind != PolicyKind::Linear || with_bias {
            return Err(GainError::NotAPureGain {
                kind: file.kind,
                with_bias,
            });
        }
        let theta = self.gain_class().params_from_file(&PolicyFile {
            bias: None,
            ..file.clone()
        })?;
        Ok(DMatrix::from_row_slice(self.m, self.n, &theta))
    }

    /// The linear policies without bias on `x̂`: the pure gains.
    fn gain_class(&self) -> PolicyClass {
        PolicyClass::new(PolicyKind::Linear, self.n, self.action_space(), false)
            .expect("a linear policy drives any continuous actions")
    }
}

/// The largest magnitude an entry may have: the Riccati and Lyapunov equations
/// multiply entries, and a product of two beyond 10¹⁵⁰ leaves the f64 range.
const MAX_ENTRY: f64 = 1e150;

/// A matrix from nested lists, with its expected shape checked.
fn matrix(
    name: &'static str,
    rows: &[Vec<f64>],
    nrows: Option<usize>,
    ncols: Option<usize>,
) -> Result<DMatrix<f64>, LqgError> {
    let width = rows.first().map_or(0, Vec::len);
    for (i, row) in rows.iter().enumerate() {
        if row.len() != width {
            return Err(LqgError::RaggedRow {
                matrix: name,
                row: i,
                found: row.len(),
                expected: width,
            });
        }
        if let Some(&value) = row.iter().find(|x| !x.is_finite()) {
            return Err(LqgError::NonFinite {
                matrix: name,
                row: i,
                value,
            });
        }
        if let Some(&value) = row.iter().find(|x| x.abs() > MAX_ENTRY) {
            return Err(LqgError::Magnitude {
                matrix: name,
                row: i,
                value,
            });
        }
    }
    if let Some(expected) = nrows
        && rows.len() != expected
    {
        return Err(LqgError::WrongRowCount {
            matrix: name,
            found: rows.len(),
            expected,
        });
    }
    if let Some(expected) = ncols
        && width != expected
    {
        return Err(LqgError::WrongColumnCount {
            matrix: name,
            found: width,
            expected,
        });
    }
    Ok(DMatrix::from_fn(rows.len(), width, |i, j| rows[i][j]))
}

/// Symmetric, and positive definite (`strict`) or semi-definite, each judged against
/// the matrix's own size `‖m‖` (its largest entry), never against 1: `R` of 10⁻²⁰ is
/// as positive definite as `R` of 1. Symmetric means `|mᵢⱼ − mⱼᵢ| ≤ 10⁻¹²‖m‖`;
/// definite, a smallest eigenvalue above 10⁻¹²‖m‖ (below it the eigensolver's rounding
/// cannot tell it from 0); semi-definite, one above −10⁻¹²‖m‖.
fn check_symmetric_definite(
    name: &'static str,
    m: &DMatrix<f64>,
    strict: bool,
) -> Result<(), LqgError> {
    let scale = m.amax();
    if (m - m.transpose()).amax() > 1e-12 * scale {
        return Err(LqgError::NotSymmetric { matrix: name });
    }
    let eigenvalues = m.clone().symmetric_eigenvalues();
    let smallest = eigenvalues.min();
    let tolerance = 1e-12 * scale;
    if strict && smallest <= 0.0 {
        return Err(LqgError::NotPositiveDefinite {
            matrix: name,
            smallest_eigenvalue: smallest,
        });
    }
    if strict && smallest <= tolerance {
        return Err(LqgError::NumericallySingular {
            matrix: name,
            smallest_eigenvalue: smallest,
            largest_eigenvalue: eigenvalues.max(),
        });
    }
    if !strict && smallest < -tolerance {
        return Err(LqgError::NotPositiveSemiDefinite {
            matrix: name,
            smallest_eigenvalue: smallest,
        });
    }
    Ok(())
}

/// Singular values of a scaled PBH pencil below this fraction of the largest count as
/// zero.
const RANK_TOLERANCE: f64 = 1e-9;

/// How far inside the unit circle the closed loops must lie to overrule a failed
/// stabilizability or detectability test: a mode the test calls unsteerable, if it is,
/// stays at its |λ| ≥ 1 in `A − BK`, up to rounding.
const CONFIRMED_MARGIN: f64 = 1e-8;

/// The first failed structural test, in the order stabilizable (B), detectable (C),
/// costed (Q), excited (W); with `true` when it is one of the first two, which a solve
/// can overrule (they ask whether some gain works, which the solve answers exactly,
/// while the last two ask whether the optimal one does).
fn structural_defect(s: &Matrices) -> Option<(LqgError, bool)> {
    let (a, at) = (&s.a, &s.a.transpose());
    type Defect = fn(Complex<f64>, f64) -> LqgError;
    type Verdict = Result<(), (Complex<f64>, f64)>;
    let tests: [(Verdict, Defect); 4] = [
        (check_stabilizable(a, &s.b), |mode, reach| {
            LqgError::NotStabilizable { mode, reach }
        }),
        (check_stabilizable(at, &s.c.transpose()), |mode, reach| {
            LqgError::NotDetectable { mode, reach }
        }),
        (check_stabilizable(at, &s.q), |mode, _| {
            LqgError::UncostedMode { mode }
        }),
        (check_stabilizable(a, &s.w), |mode, _| {
            LqgError::UnexcitedMode { mode }
        }),
    ];
    let failed: Vec<(usize, LqgError)> = tests
        .into_iter()
        .enumerate()
        .filter_map(|(i, (result, error))| {
            result.err().map(|(mode, reach)| (i, error(mode, reach)))
        })
        .collect();
    let overrulable = failed.iter().all(|(i, _)| *i < 2);
    failed
        .into_iter()
        .next()
        .map(|(_, error)| (error, overrulable))
}

/// The Popov–Belevitch–Hautus test: every eigenvalue `λ` of `a` with `|λ| ≥ 1` has
/// `rank [a − λI, b] = n`. Returns the first offending eigenvalue. The rank is that of
/// the pencil scaled column-wise, which leaves it unchanged: `a − λI` by
/// `max(|a|, |λ|)` as a whole (its columns carry λ's rounding error, which a column of
/// its own must not inflate) and each column of `b` to unit length, so that `B` of
/// 10¹⁰ or 10⁻¹⁰ is judged as `B` of 1. Singular values below 10⁻⁹ of the largest
/// count as zero ([`RANK_TOLERANCE`]).
fn check_stabilizable(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<(), (Complex<f64>, f64)> {
    let n = a.nrows();
    let complex = |m: &DMatrix<f64>| m.map(|x| Complex::new(x, 0.0));
    let mut b = b.clone();
    for mut column in b.column_iter_mut() {
        let norm = column.norm();
        if norm > 0.0 {
            column /= norm;
        }
    }
    for lambda in eigenvalues(a).iter() {
        if lambda.norm() < 1.0 - 1e-9 {
            continue;
        }
        let scale = a.amax().max(lambda.norm());
        let mut pencil = DMatrix::<Complex<f64>>::zeros(n, n + b.ncols());
        pencil.view_mut((0, 0), (n, n)).copy_from(
            &((complex(a) - DMatrix::identity(n, n) * *lambda) / Complex::new(scale, 0.0)),
        );
        pencil
            .view_mut((0, n), (n, b.ncols()))
            .copy_from(&complex(&b));
        let singular = pencil.singular_values();
        let largest = singular.max();
        let rank = singular
            .iter()
            .filter(|s| **s > RANK_TOLERANCE * largest)
            .count();
        if rank < n {
            // The n-th largest singular value: the one the rank lacks.
            let mut sorted: Vec<f64> = singular.iter().copied().collect();
            sorted.sort_by(|x, y| y.total_cmp(x));
            let reach = sorted.get(n - 1).map_or(0.0, |s| s / largest);
            return Err((*lambda, reach));
        }
    }
    Ok(())
}

/// A square root `S` of a symmetric positive semi-definite `m` (`S S' = m`), from its
/// eigendecomposition so that singular covariances work too.
fn symmetric_root(m: &DMatrix<f64>) -> DMatrix<f64> {
    let eigen = m.clone().symmetric_eigen();
    let roots = eigen.eigenvalues.map(|l| l.max(0.0).sqrt());
    &eigen.eigenvectors * DMatrix::from_diagonal(&roots)
}

fn spectral_radius(m: &DMatrix<f64>) -> f64 {
    eigenvalues(m).iter().map(|l| l.norm()).fold(0.0, f64::max)
}

/// The eigenvalues of `m`, from its real Schur form. nalgebra's QR iteration has no
/// exceptional shifts and, asked for machine precision without a bound, can sweep
/// forever on clustered eigenvalues (a near-scalar `A` of 16 states did). Each try is
/// bounded, and the deflation tolerance is relaxed step by step: an eigenvalue off by
/// 1e-10 of the matrix's scale changes none of the decisions made here (|λ| against 1).
fn eigenvalues(m: &DMatrix<f64>) -> Vec<Complex<f64>> {
    let sweeps = 100 * m.nrows().max(1);
    for eps in [f64::EPSILON, 1e-14, 1e-12, 1e-10] {
        if let Some(schur) = nalgebra::linalg::Schur::try_new(m.clone(), eps, sweeps) {
            return schur.complex_eigenvalues().iter().copied().collect();
        }
    }
    // Every bounded try stalled: a tiny, fixed perturbation of the diagonal breaks the
    // symmetry that stalls the shifts.
    let n = m.nrows();
    let scale = m.amax().max(f64::MIN_POSITIVE);
    let nudged = m + DMatrix::from_fn(n, n, |i, j| {
        if i == j {
            1e-12 * scale * (i + 1) as f64
        } else {
            0.0
        }
    });
    nalgebra::linalg::Schur::try_new(nudged, 1e-10, 100 * sweeps)
        .map(|schur| schur.complex_eigenvalues().iter().copied().collect())
        .unwrap_or_else(|| vec![Complex::new(f64::INFINITY, 0.0)])
}

/// The stabilizing solution of `X = A'XA − A'XB(R + B'XB)⁻¹B'XA + Q` by the
/// structure-preserving doubling algorithm (Chu, Fan & Lin 2005), which converges
/// quadratically. `r_name` names `r` in the configuration (`R`, or `V` for the filter).
fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    r_name: &'static str,
) -> Result<DMatrix<f64>, RiccatiFailure> {
    let n = a.nrows();
    let r_inv = r
        .clone()
        .try_inverse()
        .ok_or(RiccatiFailure::SingularWeight { matrix: r_name })?;
    let mut ak = a.clone();
    let mut gk = b * r_inv * b.transpose();
    let mut hk = q.clone();
    for _ in 0..200 {
        let inverse = (DMatrix::identity(n, n) + &gk * &hk)
            .try_inverse()
            .ok_or(RiccatiFailure::SingularIteration)?;
        let a_next = &ak * &inverse * &ak;
        let g_next = &gk + &ak * &inverse * &gk * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &inverse * &ak;
        let change = (&h_next - &hk).amax();
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if !hk.iter().all(|x| x.is_finite()) {
            return Err(RiccatiFailure::Diverged);
        }
        if change <= 1e-15 * hk.amax().max(1.0) {
            return Ok((&hk + hk.transpose()) * 0.5);
        }
    }
    Err(RiccatiFailure::NotConverged)
}

/// How far a Riccati solution may miss its equation, relative to the size of the
/// equation's terms: the doubling iteration meets 10⁻¹⁵ on well-scaled systems, and an
/// answer off by more than this (a cheap control's, once `R` is 10⁻³⁰ of `B'PB`) is not
/// an answer.
const RICCATI_TOLERANCE: f64 = 1e-8;

/// How far `x` misses `X = A'XA − A'XB(R + B'XB)⁻¹B'XA + Q`, relative to the largest
/// of those terms (∞ if `R + B'XB` is singular or a term is not finite).
fn riccati_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> f64 {
    let bxa = b.transpose() * x * a;
    let Some(gain) = (r + b.transpose() * x * b).lu().solve(&bxa) else {
        return f64::INFINITY;
    };
    let correction = bxa.transpose() * gain;
    let axa = a.transpose() * x * a;
    let residual = q + &axa - x - &correction;
    let size = [q.amax(), axa.amax(), x.amax(), correction.amax()]
        .into_iter()
        .fold(0.0, f64::max);
    let miss = residual.amax();
    match (miss.is_finite() && size.is_finite(), size > 0.0) {
        (false, _) => f64::INFINITY,
        (true, false) => 0.0,
        (true, true) => miss / size,
    }
}

/// The gain `(R + B'XB)⁻¹B'XA` of a solution `x`, by LU (never `R⁻¹`).
fn riccati_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    (r + b.transpose() * x * b)
        .lu()
        .solve(&(b.transpose() * x * a))
}

/// `X = F'XF + M` for a stable `F`, by doubling (`X ← X + F'XF`, `F ← F²`); `None` if
/// `F` is not stable or the sum does not settle.
fn lyapunov(f: &DMatrix<f64>, m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    if spectral_radius(f) >= 1.0 {
        return None;
    }
    let mut x = m.clone();
    let mut power = f.clone();
    for _ in 0..200 {
        let next = &x + power.transpose() * &x * &power;
        let change = (&next - &x).amax();
        x = next;
        power = &power * &power;
        if !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        if change <= 1e-16 * x.amax() {
            return Some(x);
        }
    }
    None
}

/// Newton's method on the Riccati equation (Hewer, "An iterative technique for the
/// computation of the steady state gains for the discrete optimal regulator", IEEE
/// TAC 1971) from the stabilizing gain `k`: each step solves the Lyapunov equation of
/// `A − BK` and takes `K ← (R + B'XB)⁻¹B'XA`. It inverts `R + B'XB`, never `R`, so an
/// input weight that is tiny (or huge) beside `B'XB` costs it nothing, and the
/// iterates decrease to the stabilizing solution.
fn hewer(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    mut k: DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    let mut last: Option<DMatrix<f64>> = None;
    for _ in 0..100 {
        let x = lyapunov(&(a - b * &k), &(q + k.transpose() * r * &k))?;
        let x = (&x + x.transpose()) * 0.5;
        k = riccati_gain(a, b, r, &x)?;
        if let Some(previous) = &last
            && (&x - previous).amax() <= 1e-15 * x.amax()
        {
            return Some(x);
        }
        last = Some(x);
    }
    last
}

/// The stabilizing solution of `X = A'XA − A'XB(R + B'XB)⁻¹B'XA + Q`, checked against
/// the equation. The doubling iteration ([`dare`]) answers well-scaled systems; when it
/// fails or misses the equation (an input weight far from `B'XB`, as with `B` of 10¹⁰
/// or `R` of 10⁻²⁰: `I + GH` is then numerically singular), Newton's method
/// ([`hewer`]) takes over from a stabilizing gain: the doubling's own, or that of the
/// same system with a heavier input weight `R + δI`, which the doubling solves.
fn riccati_solution(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    r_name: &'static str,
) -> Result<DMatrix<f64>, RiccatiFailure> {
    let doubling = dare(a, b, q, r, r_name);
    let mut starts = Vec::new();
    let mut residual = f64::INFINITY;
    if let Ok(x) = &doubling {
        residual = riccati_residual(a, b, q, r, x);
        if residual <= RICCATI_TOLERANCE {
            return doubling;
        }
        starts.extend(riccati_gain(a, b, r, x));
    }
    // The doubling stops on an absolute change once the solution is below 1: a cost of
    // 10⁻²⁰ is solved as the same equation scaled to ‖Q‖ = 1 (X scales with Q and R).
    let cost = q.amax();
    if cost > 0.0
        && cost.is_finite()
        && cost != 1.0
        && let Ok(x) = dare(a, b, &(q / cost), &(r / cost), r_name)
    {
        let x = x * cost;
        let miss = riccati_residual(a, b, q, r, &x);
        if miss <= RICCATI_TOLERANCE {
            return Ok(x);
        }
        residual = residual.min(miss);
        starts.extend(riccati_gain(a, b, r, &x));
    }
    // δ on the scale of B'QB, so that G = B(R + δI)⁻¹B' is of the order of Q⁻¹.
    let scale = b.amax().powi(2) * q.amax();
    let scale = if scale > 0.0 && scale.is_finite() {
        scale
    } else {
        1.0
    };
    let m = b.ncols();
    for factor in [1.0, 1e4, 1e8, 1e-4] {
        let heavier = r + DMatrix::identity(m, m) * (factor * scale);
        if let Ok(x) = dare(a, b, q, &heavier, r_name) {
            starts.extend(riccati_gain(a, b, &heavier, &x));
        }
    }
    for k in starts {
        if spectral_radius(&(a - b * &k)) >= 1.0 {
            continue;
        }
        if let Some(x) = hewer(a, b, q, r, k) {
            let miss = riccati_residual(a, b, q, r, &x);
            if miss <= RICCATI_TOLERANCE {
                return Ok(x);
            }
            residual = residual.min(miss);
        }
    }
    match doubling {
        Err(failure) if residual.is_infinite() => Err(failure),
        _ => Err(RiccatiFailure::Inaccurate { residual }),
    }
}

/// Solves the control and filter Riccati equations and the optimal cost. The closed
/// loops must have spectral radii below `1 − margin`.
fn solve(s: &Matrices, margin: f64) -> Result<LqgOptimum, LqgError> {
    let riccati = |equation| move |failure| LqgError::Riccati { equation, failure };
    let singular = |what| LqgError::Singular { what };
    let p = riccati_solution(&s.a, &s.b, &s.q, &s.r, "R").map_err(riccati("control"))?;
    let btpb = s.b.transpose() * &p * &s.b;
    let k = (&s.r + &btpb)
        .try_inverse()
        .ok_or_else(|| singular("R + B'PB"))?
        * s.b.transpose()
        * &p
        * &s.a;
    let sigma = riccati_solution(&s.a.transpose(), &s.c.transpose(), &s.w, &s.v, "V")
        .map_err(riccati("filter"))?;
    let innovation = &s.c * &sigma * s.c.transpose() + &s.v;
    let l = &sigma
        * s.c.transpose()
        * innovation
            .try_inverse()
            .ok_or_else(|| singular("CΣC' + V"))?;
    let sigma_posterior = &sigma - &l * &s.c * &sigma;
    let lqr = (&p * &s.w).trace();
    let average_cost = lqr + (k.transpose() * (&s.r + &btpb) * &k * &sigma_posterior).trace();
    let ratio = |weight: &DMatrix<f64>, against: &DMatrix<f64>| weight.amax() / against.amax();
    let radius = spectral_radius(&(&s.a - &s.b * &k));
    if radius >= 1.0 - margin {
        return Err(LqgError::UnstableControl {
            radius,
            weight_ratio: ratio(&s.r, &btpb),
        });
    }
    let n = s.a.nrows();
    let radius = spectral_radius(&((DMatrix::identity(n, n) - &l * &s.c) * &s.a));
    if radius >= 1.0 - margin {
        return Err(LqgError::UnstableFilter {
            radius,
            weight_ratio: ratio(&s.v, &(&s.c * &sigma * s.c.transpose())),
        });
    }
    Ok(LqgOptimum {
        gain: k,
        kalman_gain: l,
        average_cost,
        lqr_average_cost: lqr,
    })
}

/// The exact average stage cost of `u = −F x̂` with the filter gain `l`, or `None`
/// when the closed loop is unstable.
fn average_cost(s: &Matrices, l: &DMatrix<f64>, f: &DMatrix<f64>) -> Option<f64> {
    let (n, p) = (s.a.nrows(), s.c.nrows());
    let bf = &s.b * f;
    let lc = l * &s.c;
    let mut closed = DMatrix::zeros(2 * n, 2 * n);
    closed.view_mut((0, 0), (n, n)).copy_from(&s.a);
    closed.view_mut((0, n), (n, n)).copy_from(&(-&bf));
    closed.view_mut((n, 0), (n, n)).copy_from(&(&lc * &s.a));
    closed
        .view_mut((n, n), (n, n))
        .copy_from(&((DMatrix::identity(n, n) - &lc) * &s.a - &bf));
    if spectral_radius(&closed) >= 1.0 {
        return None;
    }
    let mut g = DMatrix::zeros(2 * n, n + p);
    g.view_mut((0, 0), (n, n))
        .copy_from(&DMatrix::identity(n, n));
    g.view_mut((n, 0), (n, n)).copy_from(&lc);
    g.view_mut((n, n), (n, p)).copy_from(l);
    let mut noise = DMatrix::zeros(n + p, n + p);
    noise.view_mut((0, 0), (n, n)).copy_from(&s.w);
    noise.view_mut((n, n), (p, p)).copy_from(&s.v);
    // S = Σ_k M^k N M'^k, by doubling: S ← S + M S M', M ← M².
    let mut covariance = &g * noise * g.transpose();
    let mut power = closed;
    for _ in 0..200 {
        let next = &covariance + &power * &covariance * power.transpose();
        let change = (&next - &covariance).amax();
        covariance = next;
        power = &power * &power;
        if change <= 1e-16 * covariance.amax() {
            break;
        }
    }
    let sxx = covariance.view((0, 0), (n, n));
    let shh = covariance.view((n, n), (n, n));
    Some((&s.q * sxx).trace() + (f.transpose() * &s.r * f * shh).trace())
}

impl Simulator for Lqg {
    fn id(&self) -> &'static str {
        "lqg"
    }

    fn state_dim(&self) -> usize {
        2 * self.n
    }

    fn observation_dim(&self) -> usize {
        self.n
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous {
            low: vec![f64::NEG_INFINITY; self.m],
            high: vec![f64::INFINITY; self.m],
        }
    }

    fn default_horizon(&self) -> usize {
        400
    }

    fn payoff(&self) -> Payoff {
        Payoff::Average
    }

    fn reset_draws(&self) -> Draws {
        Draws::normals(self.p)
    }

    fn step_draws(&self) -> Draws {
        Draws::normals(self.n + self.p)
    }

    fn reset(&self, noise: &[f64], state: &mut [f64]) {
        // x₀ = 0, x̂⁻₀ = 0: the first estimate is L(C·0 + v₀) = L v₀.
        let (x, estimate) = state.split_at_mut(self.n);
        x.fill(0.0);
        let mut v = [0.0; MAX_SMALL];
        mul(&mut v[..self.p], &self.rows.v_root, noise);
        mul::<f64>(estimate, &self.rows.l, &v[..self.p]);
    }

    fn observe(&self, state: &[f64], observation: &mut [f64]) {
        self.observe_lanes(state, observation);
    }

    fn step(&self, state: &mut [f64], action: &[f64], noise: &[f64]) -> Transition {
        self.step_lanes(state, action, noise).into()
    }
}

impl crate::Configured for Lqg {
    type Config = LqgConfig;

    fn from_config(config: LqgConfig) -> Result<Lqg, crate::ConfigError> {
        Lqg::new(config)
    }
}

impl LaneSimulator for Lqg {
    #[inline(always)]
    fn observe_lanes<L: Lane>(&self, state: &[L], observation: &mut [L]) {
        observation.copy_from_slice(&state[self.n..]);
    }

    /// The step, with stack buffers of the smallest size class that holds the system
    /// (initializing 32 lanes of 8 for a system of 2 would cost more than the step).
    #[inline(always)]
    fn step_lanes<L: Lane>(&self, state: &mut [L], action: &[L], noise: &[L]) -> LaneTransition<L> {
        match self.n.max(self.p) {
            0..=4 => self.step_in(&mut [[L::splat(0.0); 4]; 5], state, action, noise),
            5..=8 => self.step_in(&mut [[L::splat(0.0); 8]; 5], state, action, noise),
            // Larger systems (rare) take heap buffers rather than a third size class.
            width => {
                let mut buffers = vec![vec![L::splat(0.0); width]; 5];
                self.step_in(&mut buffers, state, action, noise)
            }
        }
    }
}

impl Lqg {
    /// The step with five scratch buffers of at least `max(n, p)` lanes each.
    #[inline(always)]
    fn step_in<L: Lane, B: AsMut<[L]>>(
        &self,
        buffers: &mut [B],
        state: &mut [L],
        action: &[L],
        noise: &[L],
    ) -> LaneTransition<L> {
        let (n, p) = (self.n, self.p);
        let rows = &self.rows;
        let cost = quadratic(&rows.q, &state[..n]) + quadratic(&rows.r, action);

        let [next_x, prior, noise_term, innovation, predicted] = buffers else {
            unreachable!("five buffers")
        };
        let (next_x, prior, noise_term) = (next_x.as_mut(), prior.as_mut(), noise_term.as_mut());
        let (innovation, predicted) = (innovation.as_mut(), predicted.as_mut());
        // x' = A x + B u + W^½ ε_w
        mul(&mut next_x[..n], &rows.a, &state[..n]);
        mul(&mut noise_term[..n], &rows.b, action);
        mul(&mut innovation[..n], &rows.w_root, &noise[..n]);
        for i in 0..n {
            next_x[i] = next_x[i] + (noise_term[i] + innovation[i]);
        }
        // x̂⁻ = A x̂ + B u
        mul(&mut prior[..n], &rows.a, &state[n..]);
        for i in 0..n {
            prior[i] = prior[i] + noise_term[i];
        }
        // y − C x̂⁻ = C x' + V^½ ε_v − C x̂⁻
        mul(&mut innovation[..p], &rows.c, &next_x[..n]);
        mul(&mut noise_term[..p], &rows.v_root, &noise[n..n + p]);
        mul(&mut predicted[..p], &rows.c, &prior[..n]);
        for i in 0..p {
            innovation[i] = innovation[i] + (noise_term[i] - predicted[i]);
        }
        // x̂ = x̂⁻ + L (y − C x̂⁻)
        mul(&mut noise_term[..n], &rows.l, &innovation[..p]);
        state[..n].copy_from_slice(&next_x[..n]);
        for i in 0..n {
            state[n + i] = prior[i] + noise_term[i];
        }
        LaneTransition {
            reward: -cost,
            terminated: L::Mask::splat(false),
        }
    }
}

/// The largest state or observation dimension the step's stack buffers hold.
const MAX_SMALL: usize = 32;

#[cfg(test)]
mod tests {
    use super::*;

    /// A near-scalar A of 16 states, whose clustered eigenvalues stalled nalgebra's
    /// unbounded QR sweeps forever: the system builds, and its closed loops are stable.
    #[test]
    fn clustered_eigenvalues_do_not_stall_the_checks() {
        let n = 16;
        let matrix = |scale: f64, diagonal: f64, phase: f64| -> Vec<Vec<f64>> {
            (0..n)
                .map(|i| {
                    (0..n)
                        .map(|j| {
                            let wobble = scale * ((i + j) as f64 + phase).sin();
                            if i == j { diagonal + wobble } else { wobble }
                        })
                        .collect()
                })
                .collect()
        };
        let config = LqgConfig {
            a: matrix(1e-3, 0.9, 0.1),
            b: matrix(1e-3, 0.1, 0.2),
            c: matrix(1e-3, 1.0, 0.3),
            q: matrix(1e-3, 1.0, 0.4),
            r: matrix(1e-3, 1.0, 0.5),
            w: matrix(1e-5, 0.01, 0.6),
            v: matrix(1e-5, 0.1, 0.7),
        };
        let lqg = Lqg::new(config).unwrap();
        let cost = lqg.optimum().average_cost;
        assert!(cost.is_finite() && cost > 0.0, "{cost}");
    }

    #[test]
    fn the_double_integrator_has_the_lecture_optimum() {
        let lqg = Lqg::new(LqgConfig::default()).unwrap();
        let optimum = lqg.optimum();
        assert!(
            (optimum.gain[(0, 0)] - 2.5857).abs() < 1e-4,
            "{}",
            optimum.gain
        );
        assert!(
            (optimum.gain[(0, 1)] - 3.4434).abs() < 1e-4,
            "{}",
            optimum.gain
        );
        assert!((optimum.kalman_gain[(0, 0)] - 0.3316).abs() < 1e-4);
        assert!((optimum.kalman_gain[(1, 0)] - 0.2585).abs() < 1e-4);
        assert!(
            (optimum.average_cost - 0.508713).abs() < 5e-7,
            "{}",
            optimum.average_cost
        );
        assert!((optimum.lqr_average_cost - 0.179207).abs() < 5e-7);
        // The Lyapunov route gives the closed form at the optimal gain.
        let exact = lqg.average_cost_of_policy(&(-&optimum.gain)).unwrap();
        assert!((exact - optimum.average_cost).abs() < 1e-12, "{exact}");
        // Any other gain costs more; an unstable one has no finite cost.
        let worse = lqg.average_cost_of_policy(&(-&optimum.gain * 0.8)).unwrap();
        assert!(worse > optimum.average_cost);
        assert_eq!(
            lqg.average_cost_of_policy(&DMatrix::from_row_slice(1, 2, &[5.0, 0.0])),
            None
        );
    }

    #[test]
    fn bad_systems_are_refused_naming_the_matrix() {
        let with = |edit: fn(&mut LqgConfig)| {
            let mut config = LqgConfig::default();
            edit(&mut config);
            match Lqg::new(config) {
                Err(ConfigError::Lqg(error)) => error,
                other => panic!("not an LQG error: {other:?}"),
            }
        };
        let message = |edit| with(edit).to_string();
        assert_eq!(
            with(|c| c.b = vec![vec![0.0, 1.0]]),
            LqgError::WrongRowCount {
                matrix: "B",
                found: 1,
                expected: 2
            }
        );
        assert_eq!(
            message(|c| c.b = vec![vec![0.0, 1.0]]),
            "matrix B has 1 rows, expected 2"
        );
        assert_eq!(
            message(|c| c.a[1] = vec![1.0]),
            "matrix A: row 1 has 1 entries, row 0 has 2"
        );
        assert_eq!(
            message(|c| c.c = vec![vec![1.0]]),
            "matrix C has 1 columns, expected 2"
        );
        assert_eq!(
            message(|c| c.a = vec![vec![1.0, 0.1]]),
            "matrix A must be square and non-empty, not 1×2"
        );
        assert_eq!(
            message(|c| c.b = vec![vec![], vec![]]),
            "matrix B needs at least one column"
        );
        assert_eq!(
            message(|c| c.c = vec![]),
            "matrix C has 0 columns, expected 2"
        );
        assert_eq!(
            message(|c| c.w = vec![vec![0.01, 0.001], vec![0.0, 0.01]]),
            "matrix W is not symmetric"
        );
        assert!(
            message(|c| c.v = vec![vec![0.0]]).starts_with("matrix V is not positive definite")
        );
        assert!(matches!(
            with(|c| c.r = vec![vec![-1.0]]),
            LqgError::NotPositiveDefinite { matrix: "R", smallest_eigenvalue } if smallest_eigenvalue == -1.0
        ));
        assert!(
            message(|c| c.q = vec![vec![1.0, 2.0], vec![2.0, 1.0]])
                .starts_with("matrix Q is not positive semi-definite")
        );
        // Velocity unobserved, position uncontrolled.
        assert!(
            message(|c| c.b = vec![vec![0.0], vec![0.0]])
                .starts_with("matrix B: the pair (A, B) is not stabilizable")
        );
        assert!(
            message(|c| c.c = vec![vec![0.0, 0.0]])
                .starts_with("matrix C: the pair (A, C) is not detectable")
        );
        assert!(matches!(
            with(|c| c.q = vec![vec![0.0, 0.0], vec![0.0, 0.0]]),
            LqgError::UncostedMode { .. }
        ));
        assert!(matches!(
            with(|c| c.w = vec![vec![0.0, 0.0], vec![0.0, 0.0]]),
            LqgError::UnexcitedMode { .. }
        ));
    }

    /// The system of `edit` applied to the default, built or refused.
    fn built(edit: impl FnOnce(&mut LqgConfig)) -> Result<Lqg, LqgError> {
        let mut config = LqgConfig::default();
        edit(&mut config);
        Lqg::new(config).map_err(|e| match e {
            ConfigError::Lqg(error) => error,
            other => panic!("not an LQG error: {other:?}"),
        })
    }

    /// The optimum is self-consistent: stable closed loops, and the Lyapunov route's
    /// cost of `u = −Kx̂` is the closed form `J*`.
    fn assert_consistent(lqg: &Lqg) {
        let optimum = lqg.optimum();
        let j = optimum.average_cost;
        let exact = lqg
            .average_cost_of_policy(&(-&optimum.gain))
            .expect("the optimal closed loop is stable");
        assert!(j.is_finite() && j > 0.0, "{j}");
        assert!((exact - j).abs() <= 1e-6 * j, "J* {j}, Lyapunov {exact}");
    }

    /// `B` of 10¹⁰ is as controllable as `B` of 1: it is not refused as not
    /// stabilizable, and the doubling meets no singular matrix. Its optimum is that of
    /// `B/10¹⁰` with `R/10²⁰` (u scaled by 10¹⁰).
    #[test]
    fn a_controllable_b_of_1e10_builds() {
        let big = built(|c| c.b = vec![vec![1e10], vec![1e10]]).unwrap();
        assert_consistent(&big);
        let unit = built(|c| {
            c.b = vec![vec![1.0], vec![1.0]];
            c.r = vec![vec![0.1e-20]];
        })
        .unwrap();
        let (j_big, j_unit) = (big.optimum().average_cost, unit.optimum().average_cost);
        assert!((j_big - j_unit).abs() <= 1e-9 * j_unit, "{j_big} {j_unit}");
        let small = built(|c| c.b = vec![vec![1e-10], vec![1e-10]]).unwrap();
        assert_consistent(&small);
    }

    /// `A₁₁ = 10⁶` is detectable: `C = [1 0]` observes both modes (`CA = [10⁶, 0.1]`). It builds with stable closed loops;
    /// its filter barely sees the mode at 1 (`(I − LC)A` has radius 1 − 2.5·10⁻⁹), so
    /// the 2n-state Lyapunov route of `average_cost_of_policy` is not asked of it.
    #[test]
    fn an_a11_of_1e6_builds() {
        let lqg = built(|c| c.a[0][0] = 1e6).unwrap();
        let (s, optimum) = (&lqg.matrices, lqg.optimum());
        assert!(optimum.average_cost.is_finite() && optimum.average_cost > 0.0);
        assert!(spectral_radius(&(&s.a - &s.b * &optimum.gain)) < 1.0);
        let error_dynamics = (DMatrix::identity(2, 2) - &optimum.kalman_gain * &s.c) * &s.a;
        assert!(spectral_radius(&error_dynamics) < 1.0);
        let p = riccati_solution(&s.a, &s.b, &s.q, &s.r, "R").unwrap();
        assert!(riccati_residual(&s.a, &s.b, &s.q, &s.r, &p) <= RICCATI_TOLERANCE);
        let observed = built(|c| c.c = vec![vec![1e10, 0.0]]).unwrap();
        assert_consistent(&observed);
    }

    /// `R = 10⁻²⁰` is positive definite, however small: it is the cheap-control limit,
    /// `K = [200/21, 220/21]` for the double integrator, and `R = 10⁻³⁰` gives the same
    /// (a naive doubling answers it with a wrong `J*` of 0.152).
    #[test]
    fn an_r_of_1e_minus_20_builds_as_the_cheap_control_limit() {
        let limit = [200.0 / 21.0, 220.0 / 21.0];
        for r in [1e-20, 1e-30] {
            let lqg = built(|c| c.r = vec![vec![r]]).unwrap();
            assert_consistent(&lqg);
            let k = &lqg.optimum().gain;
            assert!(
                (k[(0, 0)] - limit[0]).abs() < 1e-9 && (k[(0, 1)] - limit[1]).abs() < 1e-9,
                "R = {r}: K = {k}"
            );
        }
        let moderate = built(|c| c.r = vec![vec![1e-12]]).unwrap();
        let cheap = built(|c| c.r = vec![vec![1e-20]]).unwrap();
        let (a, b) = (
            moderate.optimum().average_cost,
            cheap.optimum().average_cost,
        );
        assert!((a - b).abs() < 1e-9, "{a} {b}");
        // Tiny noise and tiny costs likewise.
        assert_consistent(&built(|c| c.v = vec![vec![1e-20]]).unwrap());
        assert_consistent(&built(|c| c.q = vec![vec![1e-20, 0.0], vec![0.0, 1e-20]]).unwrap());
    }

    /// `R = 10¹⁰⁰` is blamed on R, not on Q: the control is then too
    /// costly to move the double integrator's modes at 1 in double precision: the
    /// error names R and the control equation (and `V = 10¹⁰⁰` names V and the filter).
    #[test]
    fn an_r_of_1e100_is_blamed_on_r_not_q() {
        let error = built(|c| c.r = vec![vec![1e100]]).unwrap_err();
        assert!(
            matches!(error, LqgError::UnstableControl { weight_ratio, .. } if weight_ratio > 1e20),
            "{error:?}"
        );
        let message = error.to_string();
        assert!(
            message.contains("control Riccati equation in A, B, Q, R")
                && message.contains("matrix R is")
                && !message.contains("matrix Q"),
            "{message}"
        );
        let message = built(|c| c.v = vec![vec![1e100]]).unwrap_err().to_string();
        assert!(
            message.contains("filter Riccati equation") && message.contains("matrix V is"),
            "{message}"
        );
        // A heavy weight the control can still afford builds.
        assert_consistent(&built(|c| c.r = vec![vec![1e20]]).unwrap());
    }

    /// Definiteness against the matrix's own size: tiny is not singular, spread is.
    #[test]
    fn definiteness_is_judged_against_the_matrix_itself() {
        let two_inputs = |c: &mut LqgConfig, r: [f64; 2]| {
            c.b = vec![vec![0.005, 0.0], vec![0.1, 0.1]];
            c.r = vec![vec![r[0], 0.0], vec![0.0, r[1]]];
        };
        assert!(built(|c| two_inputs(c, [1e-20, 2e-20])).is_ok());
        let message = built(|c| two_inputs(c, [1.0, 1e-20]))
            .unwrap_err()
            .to_string();
        assert!(
            message.starts_with("matrix R is singular to working precision"),
            "{message}"
        );
        assert!(built(|c| c.w = vec![vec![1e-30, 0.0], vec![0.0, 1e-30]]).is_ok());
    }

    /// A Riccati solution is checked against its equation: the default's residual is
    /// at rounding level, and a wrong matrix misses.
    #[test]
    fn riccati_solutions_are_checked_against_the_equation() {
        let s = LqgConfig::default();
        let m = |rows: &Vec<Vec<f64>>| matrix("M", rows, None, None).unwrap();
        let (a, b, q, r) = (m(&s.a), m(&s.b), m(&s.q), m(&s.r));
        let p = riccati_solution(&a, &b, &q, &r, "R").unwrap();
        assert!(riccati_residual(&a, &b, &q, &r, &p) < 1e-14);
        assert!(riccati_residual(&a, &b, &q, &r, &(&p * 1.01)) > 1e-4);
    }

    #[test]
    fn the_optimal_policy_file_holds_minus_k_bit_for_bit() {
        let lqg = Lqg::new(LqgConfig::default()).unwrap();
        let file = lqg.optimal_policy_file();
        assert_eq!(file.kind, PolicyKind::Linear);
        assert_eq!((file.input_dim, file.output_dim), (2, 1));
        assert_eq!(file.bias, None);
        assert_eq!(file.env.as_deref(), Some("lqg"));
        let gain = lqg.gain_of_policy(&file).unwrap();
        let minus_k = -&lqg.optimum().gain;
        assert_eq!(gain.shape(), minus_k.shape());
        for (g, k) in gain.iter().zip(minus_k.iter()) {
            assert_eq!(g.to_bits(), k.to_bits());
        }
        assert_eq!(
            lqg.average_cost_of_policy(&gain),
            lqg.average_cost_of_policy(&minus_k)
        );
        // Through JSON too, as `pegasus lqg-optimum --policy` reads it back.
        let text = serde_json::to_string(&file).unwrap();
        let read: PolicyFile = serde_json::from_str(&text).unwrap();
        assert_eq!(lqg.gain_of_policy(&read).unwrap(), gain);
        // An all-zero bias is still a pure gain.
        let zero_bias = PolicyFile {
            bias: Some(vec![0.0]),
            ..file
        };
        assert_eq!(lqg.gain_of_policy(&zero_bias).unwrap(), gain);
    }

    #[test]
    fn the_gain_of_several_inputs_is_read_row_by_row() {
        let config = LqgConfig {
            b: vec![vec![0.005, 0.0], vec![0.1, 0.1]],
            r: vec![vec![0.1, 0.0], vec![0.0, 0.2]],
            ..LqgConfig::default()
        };
        let lqg = Lqg::new(config).unwrap();
        let file = PolicyFile {
            kind: PolicyKind::Linear,
            input_dim: 2,
            output_dim: 2,
            weights: vec![vec![1.0, 2.0], vec![3.0, 4.0]],
            bias: None,
            log_std: None,
            hidden: None,
            layers: None,
            env: None,
        };
        assert_eq!(
            lqg.gain_of_policy(&file).unwrap(),
            DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 3.0, 4.0])
        );
        let optimal = lqg.optimal_policy_file();
        assert_eq!(lqg.gain_of_policy(&optimal).unwrap(), -&lqg.optimum().gain);
    }

    #[test]
    fn only_a_pure_gain_of_the_right_size_has_an_exact_cost() {
        let lqg = Lqg::new(LqgConfig::default()).unwrap();
        let gain = lqg.optimal_policy_file();
        let biased = PolicyFile {
            bias: Some(vec![0.5]),
            ..gain.clone()
        };
        let refused = lqg.gain_of_policy(&biased).unwrap_err();
        assert_eq!(
            refused,
            GainError::NotAPureGain {
                kind: PolicyKind::Linear,
                with_bias: true
            }
        );
        assert!(
            refused.to_string().starts_with(
                "the exact cost needs a linear policy without bias (a pure gain u = W·x̂)"
            ),
            "{refused}"
        );
        let gaussian = PolicyFile {
            kind: PolicyKind::Gaussian,
            log_std: Some(vec![0.0]),
            ..gain.clone()
        };
        assert!(matches!(
            lqg.gain_of_policy(&gaussian),
            Err(GainError::NotAPureGain {
                kind: PolicyKind::Gaussian,
                with_bias: false
            })
        ));
        let too_wide = PolicyFile {
            input_dim: 3,
            weights: vec![vec![1.0, 2.0, 3.0]],
            ..gain
        };
        assert_eq!(
            lqg.gain_of_policy(&too_wide).unwrap_err().to_string(),
            "field `input_dim` has length 3, expected 2"
        );
    }

    #[test]
    fn the_noiseless_step_follows_the_equations() {
        let lqg = Lqg::new(LqgConfig::default()).unwrap();
        let mut state = [1.0, -0.5, 0.8, -0.4];
        let t = lqg.step(&mut state, &[0.3], &[0.0; 3]);
        // cost = x'Qx + u'Ru = 1 + 0.25 + 0.1·0.09
        assert!((t.reward + 1.259).abs() < 1e-15);
        let x = [1.0 - 0.05 + 0.0015, -0.5 + 0.03];
        let prior = [0.8 - 0.04 + 0.0015, -0.4 + 0.03];
        let l = &lqg.optimum().kalman_gain;
        let innovation = x[0] - prior[0];
        assert!((state[0] - x[0]).abs() < 1e-15 && (state[1] - x[1]).abs() < 1e-15);
        assert!((state[2] - (prior[0] + l[(0, 0)] * innovation)).abs() < 1e-15);
        assert!((state[3] - (prior[1] + l[(1, 0)] * innovation)).abs() < 1e-15);
    }
}
