//! Checks of a loaded optimizer state: a checkpoint can be hand-crafted with a valid
//! checksum, so every field an optimizer reads is checked before it runs again.
//!
//! The rule: once [`AnyOptimizer::validate`](crate::AnyOptimizer::validate) returns
//! `Ok`, no method of the optimizer panics, and none allocates more than
//! O(population × n + n²) numbers for `n` parameters. Lengths must agree with the
//! start's, numbers that enter arithmetic must be finite, counts must be reachable,
//! and the sizes a state chooses (rather than carries) are bounded:
//!
//! - a batch holds at most [`MAX_POPULATION`] candidates and at most
//!   [`MAX_BATCH_NUMBERS`] numbers (population × n), so one batch stays below 1 GiB;
//! - counters (generations, steps, evaluations) stay below [`MAX_EVALUATIONS`], far
//!   from any overflow;
//! - a line search has at most [`MAX_TRIALS`] trial steps;
//! - a note or a convergence message is one log line, at most [`MAX_TEXT`] bytes.
//!
//! Sizes a state carries (a covariance of n² numbers, a simplex of (n + 1) × n) are
//! bounded by the memory that already holds them, and checked against `n`.

/// The largest batch of candidates a state may ask for (CMA-ES's λ, twice ARS's
/// directions, random search's batch). Populations in the literature stay in the
/// thousands (IPOP-CMA-ES doubles λ nine times from about 10).
pub const MAX_POPULATION: usize = 100_000;

/// The most numbers (candidates × parameters) in one batch a state may ask for:
/// 2²⁷ `f64`s, 1 GiB.
pub const MAX_BATCH_NUMBERS: usize = 1 << 27;

/// The largest count of evaluations, batches, generations or steps a state may hold:
/// 10¹⁵, over 30 years at a million evaluations a second, and far below `usize::MAX`
/// so a counter never wraps.
pub const MAX_EVALUATIONS: u64 = 1_000_000_000_000_000;

/// The most trial steps of one finite-difference line search: the steps halve from
/// 4s, so beyond 64 of them they fall below a double's resolution of the iterate.
pub const MAX_TRIALS: usize = 64;

/// The longest note or convergence message a state may hold, in bytes: one log line.
pub const MAX_TEXT: usize = 4096;

/// Why a loaded optimizer state (or run state) cannot be run. Each message names the
/// optimizer (or `run state`) and the field, as serialized (`constants.lambda`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StateError {
    /// A vector or matrix whose length disagrees with the dimension or another field.
    #[error("{owner}: `{field}` has {found} {unit}, not {expected} ({why})")]
    Length {
        /// The optimizer, or `run state`.
        owner: &'static str,
        /// The field.
        field: String,
        /// Its length.
        found: usize,
        /// What it counts (parameters, entries, samples…).
        unit: &'static str,
        /// The length it must have.
        expected: usize,
        /// Where that length comes from.
        why: String,
    },
    /// A number that must be finite is ±∞ or NaN.
    #[error("{owner}: `{field}` must be finite, not {}", real(*.value))]
    NotFinite {
        /// The optimizer, or `run state`.
        owner: &'static str,
        /// The field (with the index of the entry).
        field: String,
        /// The number found.
        value: f64,
    },
    /// A number that must be positive and finite is not.
    #[error("{owner}: `{field}` must be a positive finite number, not {}", real(*.value))]
    NotPositive {
        /// The optimizer, or `run state`.
        owner: &'static str,
        /// The field (with the index of the entry).
        field: String,
        /// The number found.
        value: f64,
    },
    /// A size or count beyond the bound that keeps allocations small.
    #[error("{owner}: `{field}` {value} exceeds the largest {what} ({limit})")]
    TooLarge {
        /// The optimizer, or `run state`.
        owner: &'static str,
        /// The field.
        field: String,
        /// The value found.
        value: u128,
        /// What the bound limits.
        what: &'static str,
        /// The bound.
        limit: u128,
    },
    /// A count larger than another that bounds it (`mu` > `lambda`).
    #[error("{owner}: `{field}` {value} > `{bound_field}` {bound}")]
    Exceeds {
        /// The optimizer, or `run state`.
        owner: &'static str,
        /// The field.
        field: String,
        /// Its value.
        value: u128,
        /// The field that bounds it.
        bound_field: String,
        /// That field's value.
        bound: u128,
    },
    /// A value outside its range.
    #[error("{owner}: `{field}` must be {range}, not {value}")]
    OutOfRange {
        /// The optimizer, or `run state`.
        owner: &'static str,
        /// The field.
        field: String,
        /// The value found, as text.
        value: String,
        /// The values allowed.
        range: String,
    },
    /// A field that contradicts the others (a covariance that is not symmetric, a
    /// line search without its gradient, a constant that does not follow from n).
    #[error("{owner}: `{field}` {problem}")]
    Inconsistent {
        /// The optimizer, or `run state`.
        owner: &'static str,
        /// The field.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
}

/// A number as a message shows it: the shortest digits that read back to it, with an
/// exponent when it is very large or very small (1e300, not 301 digits).
pub(crate) fn real(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-5..1e16).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// A value shown in a message: numbers through [`real`].
pub(crate) trait Shown {
    fn shown(&self) -> String;
}

impl Shown for f64 {
    fn shown(&self) -> String {
        real(*self)
    }
}

impl Shown for usize {
    fn shown(&self) -> String {
        self.to_string()
    }
}

impl Shown for String {
    fn shown(&self) -> String {
        self.clone()
    }
}

/// The checks, for one owner: each names the field it was given.
#[derive(Clone, Copy)]
pub(crate) struct Check {
    pub(crate) owner: &'static str,
}

pub(crate) type Checked = Result<(), StateError>;

impl Check {
    pub(crate) fn new(owner: &'static str) -> Check {
        Check { owner }
    }

    /// `found` must equal `expected`.
    pub(crate) fn length(
        self,
        field: &str,
        found: usize,
        unit: &'static str,
        expected: usize,
        why: impl Into<String>,
    ) -> Checked {
        if found == expected {
            return Ok(());
        }
        Err(StateError::Length {
            owner: self.owner,
            field: field.into(),
            found,
            unit,
            expected,
            why: why.into(),
        })
    }

    /// A vector of `n` parameters (the start's length), all finite.
    pub(crate) fn point(self, field: &str, xs: &[f64], n: usize) -> Checked {
        self.length(field, xs.len(), "parameters", n, "the length of `start`")?;
        self.finite(field, xs)
    }

    /// Every entry finite.
    pub(crate) fn finite(self, field: &str, xs: &[f64]) -> Checked {
        match xs.iter().position(|x| !x.is_finite()) {
            None => Ok(()),
            Some(i) => Err(StateError::NotFinite {
                owner: self.owner,
                field: format!("{field}[{i}]"),
                value: xs[i],
            }),
        }
    }

    /// One finite number.
    pub(crate) fn finite_value(self, field: &str, x: f64) -> Checked {
        if x.is_finite() {
            return Ok(());
        }
        Err(StateError::NotFinite {
            owner: self.owner,
            field: field.into(),
            value: x,
        })
    }

    /// One positive finite number.
    pub(crate) fn positive(self, field: &str, x: f64) -> Checked {
        if x.is_finite() && x > 0.0 {
            return Ok(());
        }
        Err(StateError::NotPositive {
            owner: self.owner,
            field: field.into(),
            value: x,
        })
    }

    /// Every entry positive and finite.
    pub(crate) fn all_positive(self, field: &str, xs: &[f64]) -> Checked {
        match xs.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
            None => Ok(()),
            Some(i) => Err(StateError::NotPositive {
                owner: self.owner,
                field: format!("{field}[{i}]"),
                value: xs[i],
            }),
        }
    }

    /// One finite number ≥ 0 (a tolerance, a rate).
    pub(crate) fn non_negative(self, field: &str, x: f64) -> Checked {
        if x.is_finite() && x >= 0.0 {
            return Ok(());
        }
        self.out_of_range(field, x, "a finite number ≥ 0")
    }

    /// A value (±∞ allowed: a failed evaluation is told −∞) that is not NaN.
    pub(crate) fn value(self, field: &str, x: f64) -> Checked {
        if x.is_nan() {
            return Err(self.not_nan_error(field.into(), x));
        }
        Ok(())
    }

    /// Values, none NaN.
    pub(crate) fn values(self, field: &str, xs: &[f64]) -> Checked {
        match xs.iter().position(|x| x.is_nan()) {
            None => Ok(()),
            Some(i) => Err(self.not_nan_error(format!("{field}[{i}]"), xs[i])),
        }
    }

    fn not_nan_error(self, field: String, x: f64) -> StateError {
        StateError::OutOfRange {
            owner: self.owner,
            field,
            value: real(x),
            range: "a number or ±inf".into(),
        }
    }

    /// A value outside `range` (described in words).
    pub(crate) fn out_of_range(
        self,
        field: &str,
        value: impl Shown,
        range: impl Into<String>,
    ) -> Checked {
        Err(StateError::OutOfRange {
            owner: self.owner,
            field: field.into(),
            value: value.shown(),
            range: range.into(),
        })
    }

    /// `value` ≤ `limit`, the largest `what`.
    pub(crate) fn at_most(
        self,
        field: &str,
        value: impl Into<u128>,
        limit: impl Into<u128>,
        what: &'static str,
    ) -> Checked {
        let (value, limit) = (value.into(), limit.into());
        if value <= limit {
            return Ok(());
        }
        Err(StateError::TooLarge {
            owner: self.owner,
            field: field.into(),
            value,
            what,
            limit,
        })
    }

    /// A counter below [`MAX_EVALUATIONS`].
    pub(crate) fn count(self, field: &str, value: usize) -> Checked {
        self.at_most(field, value as u64, MAX_EVALUATIONS, "count")
    }

    /// A batch of `candidates` points of `n` parameters: at most [`MAX_POPULATION`]
    /// candidates and [`MAX_BATCH_NUMBERS`] numbers.
    pub(crate) fn batch(self, field: &str, candidates: usize, n: usize) -> Checked {
        self.at_most(
            field,
            candidates as u64,
            MAX_POPULATION as u64,
            "population",
        )?;
        let numbers = candidates as u128 * n as u128;
        if numbers <= MAX_BATCH_NUMBERS as u128 {
            return Ok(());
        }
        self.inconsistent(
            field,
            format!(
                "asks for batches of {candidates} candidates × {n} parameters = {numbers} \
                 numbers, more than {MAX_BATCH_NUMBERS}"
            ),
        )
    }

    /// `value` ≤ `bound`, the value of `bound_field`.
    pub(crate) fn not_above(
        self,
        field: &str,
        value: usize,
        bound_field: &str,
        bound: usize,
    ) -> Checked {
        if value <= bound {
            return Ok(());
        }
        Err(StateError::Exceeds {
            owner: self.owner,
            field: field.into(),
            value: value as u128,
            bound_field: bound_field.into(),
            bound: bound as u128,
        })
    }

    /// A note or message: one log line.
    pub(crate) fn text(self, field: &str, text: &str) -> Checked {
        if text.len() <= MAX_TEXT {
            return Ok(());
        }
        self.inconsistent(
            field,
            format!(
                "has {} bytes, more than one log line ({MAX_TEXT})",
                text.len()
            ),
        )
    }

    /// An error naming `field` with `problem`.
    pub(crate) fn inconsistent(self, field: &str, problem: impl Into<String>) -> Checked {
        Err(StateError::Inconsistent {
            owner: self.owner,
            field: field.into(),
            problem: problem.into(),
        })
    }

    /// An `n × n` row-major matrix of finite numbers.
    pub(crate) fn square(self, field: &str, rows: &[f64], n: usize) -> Checked {
        self.length(
            field,
            rows.len(),
            "entries",
            n * n,
            format!("an n × n matrix for the n = {n} parameters of `start`"),
        )?;
        self.finite(field, rows)
    }

    /// Symmetric up to rounding: `|aᵢⱼ − aⱼᵢ| ≤ 10⁻⁹ max |a|` (the updates that build
    /// these matrices are symmetric but round each half on its own).
    pub(crate) fn symmetric(self, field: &str, rows: &[f64], n: usize) -> Checked {
        let largest = rows.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for i in 0..n {
            for j in i + 1..n {
                let (a, b) = (rows[i * n + j], rows[j * n + i]);
                if (a - b).abs() > 1e-9 * largest {
                    return self.inconsistent(
                        field,
                        format!(
                            "is not symmetric: entry ({i}, {j}) is {} but ({j}, {i}) is {}",
                            real(a),
                            real(b)
                        ),
                    );
                }
            }
        }
        Ok(())
    }
}
