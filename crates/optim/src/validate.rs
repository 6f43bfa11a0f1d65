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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{
        AnyOptimizer, Ars, ArsConfig, CmaEs, CmaEsConfig, FiniteDifference, FiniteDifferenceConfig,
        InputStatistics, LinearShape, NelderMead, NelderMeadConfig, Optimizer, RandomSearch,
        RandomSearchConfig, RunState, Scheme, Spsa, SpsaConfig,
    };
    use serde_json::{Value, json};

    /// Maximize −‖x − 1‖², failing (−∞) where x₀ > 2, so failure paths run too.
    fn sphere(batch: &[Vec<f64>]) -> Vec<f64> {
        batch
            .iter()
            .map(|x| {
                if x.first().is_some_and(|x0| *x0 > 2.0) {
                    f64::NEG_INFINITY
                } else {
                    -x.iter().map(|xi| (xi - 1.0).powi(2)).sum::<f64>()
                }
            })
            .collect()
    }

    /// One optimizer of each kind (and each variant with state of its own), on three
    /// parameters.
    fn fresh() -> Vec<(&'static str, AnyOptimizer)> {
        let start = vec![0.5, -0.25, 0.0];
        let shape = LinearShape {
            inputs: 2,
            outputs: 1,
            bias: true,
        };
        vec![
            (
                "fd",
                AnyOptimizer::Fd(FiniteDifference::new(
                    start.clone(),
                    FiniteDifferenceConfig::default(),
                )),
            ),
            (
                "fd-forward",
                AnyOptimizer::Fd(FiniteDifference::new(
                    start.clone(),
                    FiniteDifferenceConfig {
                        scheme: Scheme::Forward,
                        quasi_newton: false,
                        ..FiniteDifferenceConfig::default()
                    },
                )),
            ),
            (
                "nelder-mead",
                AnyOptimizer::NelderMead(NelderMead::new(
                    start.clone(),
                    NelderMeadConfig {
                        adaptive: true,
                        x_tolerance: 1e-3,
                        f_tolerance: 1e-3,
                        ..NelderMeadConfig::default()
                    },
                )),
            ),
            (
                "cmaes",
                AnyOptimizer::Cmaes(CmaEs::new(
                    start.clone(),
                    CmaEsConfig {
                        sigma: 0.5,
                        seed: 3,
                        restarts: 2,
                        ..CmaEsConfig::default()
                    },
                )),
            ),
            (
                "ars",
                AnyOptimizer::Ars(Ars::new(
                    start.clone(),
                    ArsConfig {
                        seed: 4,
                        ..ArsConfig::default()
                    },
                )),
            ),
            (
                "ars-v2",
                AnyOptimizer::Ars(Ars::new(
                    start.clone(),
                    ArsConfig {
                        normalize: Some(shape),
                        seed: 5,
                        ..ArsConfig::default()
                    },
                )),
            ),
            (
                "spsa",
                AnyOptimizer::Spsa(Spsa::new(
                    start.clone(),
                    SpsaConfig {
                        seed: 6,
                        ..SpsaConfig::default()
                    },
                )),
            ),
            (
                "random-search",
                AnyOptimizer::RandomSearch(RandomSearch::new(
                    start,
                    RandomSearchConfig {
                        seed: 7,
                        ..RandomSearchConfig::default()
                    },
                )),
            ),
        ]
    }

    /// Inputs a linear policy of two inputs might see.
    fn statistics(theta: &[f64]) -> InputStatistics {
        let x0 = 1.0 + theta.first().copied().unwrap_or(0.0).tanh();
        InputStatistics {
            count: 4.0,
            sum: vec![4.0 * x0, 2.0],
            sum_squares: vec![4.0 * x0 * x0 + 1.0, 3.0],
        }
    }

    /// Up to `k` rounds of statistics → ask → tell, fewer if the optimizer stops;
    /// `each` sees the optimizer after every tell.
    fn rounds_with(o: &mut AnyOptimizer, k: usize, each: &mut dyn FnMut(&AnyOptimizer)) {
        for _ in 0..k {
            if o.converged().is_some() {
                return;
            }
            if let Some(theta) = o.wants_input_statistics() {
                o.tell_input_statistics(&statistics(&theta));
            }
            let batch = o.ask();
            let n = o.start().len();
            assert!(batch.len() <= MAX_POPULATION && batch.len() * n <= MAX_BATCH_NUMBERS);
            if batch.is_empty() {
                return;
            }
            o.tell(&sphere(&batch));
            let _ = (o.note(), o.recommendation());
            each(o);
        }
    }

    fn rounds(o: &mut AnyOptimizer, k: usize) {
        rounds_with(o, k, &mut |_| {});
    }

    /// The serialized optimizer named `variant` in [`fresh`] after each of its first
    /// rounds (the fresh state first).
    fn states(variant: &str) -> Vec<serde_json::Value> {
        let (_, mut o) = fresh()
            .into_iter()
            .find(|(name, _)| *name == variant)
            .expect("a known variant");
        let mut found = vec![serde_json::to_value(&o).unwrap()];
        rounds_with(&mut o, 30, &mut |o| {
            found.push(serde_json::to_value(o).unwrap())
        });
        found
    }

    #[test]
    fn states_along_real_runs_validate() {
        for (name, mut o) in fresh() {
            assert_eq!(o.validate(), Ok(()), "{name}, fresh");
            let mut round = 0;
            rounds_with(&mut o, 300, &mut |o| {
                round += 1;
                if let Err(e) = o.validate() {
                    panic!("{name} after round {round}: {e}");
                }
                // And through JSON, as a checkpoint would hold it.
                let back: AnyOptimizer =
                    serde_json::from_value(serde_json::to_value(o).unwrap()).unwrap();
                assert_eq!(back.validate(), Ok(()), "{name} after round {round}");
            });
        }
    }

    /// One corruption: the variant of [`fresh`], the JSON-pointer edits (relative to
    /// the optimizer's own object), the field the error must name, and a pointer that
    /// must hold a non-null value in the state corrupted (the first edit's if `None`).
    struct Case {
        variant: &'static str,
        edits: Vec<(&'static str, Value)>,
        field: &'static str,
        when: Option<&'static str>,
    }

    impl Case {
        fn when(mut self, pointer: &'static str) -> Case {
            self.when = Some(pointer);
            self
        }
    }

    fn case(
        variant: &'static str,
        pointer: &'static str,
        value: Value,
        field: &'static str,
    ) -> Case {
        Case {
            variant,
            edits: vec![(pointer, value)],
            field,
            when: None,
        }
    }

    /// Applies each case to the first state it fits, and asserts the state decodes
    /// but is refused by `validate`, naming the optimizer and the field.
    fn refuses(cases: Vec<Case>) {
        for case in cases {
            let tag = fresh()
                .into_iter()
                .find(|(name, _)| *name == case.variant)
                .map(|(_, o)| o.name())
                .expect("a known variant");
            let when = case.when.unwrap_or(case.edits[0].0);
            let what = format!("{} {:?}", case.variant, case.edits);
            let mut state = states(case.variant)
                .into_iter()
                .find(|s| s[tag].pointer(when).is_some_and(|v| !v.is_null()))
                .unwrap_or_else(|| panic!("no state of {what} has {when}"));
            for (pointer, value) in &case.edits {
                let slot = state[tag]
                    .pointer_mut(pointer)
                    .unwrap_or_else(|| panic!("{what}: no {pointer}"));
                *slot = value.clone();
            }
            let corrupted: AnyOptimizer = serde_json::from_value(state)
                .unwrap_or_else(|e| panic!("{what} does not decode: {e}"));
            let error = match corrupted.validate() {
                Ok(()) => panic!("{what} is accepted"),
                Err(e) => e.to_string(),
            };
            assert!(
                error.starts_with(&format!("{tag}: "))
                    && error.contains(&format!("`{}", case.field)),
                "{what}: `{error}` does not name {tag}'s `{}`",
                case.field
            );
        }
    }

    fn long_note() -> Value {
        json!("x".repeat(MAX_TEXT + 1))
    }

    #[test]
    fn cmaes_refuses_each_corrupted_field() {
        let c = |p, v, f| case("cmaes", p, v, f);
        let mut cases = vec![
            c("/config/sigma", json!(-1.0), "config.sigma"),
            c(
                "/config/population",
                json!(1_000_000_000_000u64),
                "config.population",
            )
            .when("/config"),
            c("/config/tol_x", json!(-1.0), "config.tol_x"),
            c("/config/tol_fun", json!(-1.0), "config.tol_fun"),
            c("/config/seed", json!(99), "random.seed"),
            c(
                "/constants/lambda",
                json!(1_000_000_000_000u64),
                "constants.lambda",
            ),
            c("/constants/lambda", json!(0), "constants.lambda"),
            c("/constants/lambda", json!(8), "constants.lambda"),
            c("/constants/mu", json!(9), "constants.mu"),
            c("/constants/mu", json!(0), "constants.mu"),
            c("/constants/mu", json!(2), "constants.mu"),
            c("/constants/weights", json!([0.5, 0.5]), "constants.weights"),
            c("/constants/weights/0", json!(-0.5), "constants.weights"),
            c("/constants/weights/1", json!(0.3), "constants.weights"),
            c("/constants/mu_eff", json!(3.0), "constants.mu_eff"),
            c("/constants/c_sigma", json!(1.5), "constants.c_sigma"),
            c("/constants/d_sigma", json!(0.0), "constants.d_sigma"),
            c("/constants/c_c", json!(0.1), "constants.c_c"),
            c("/constants/c_1", json!(0.5), "constants.c_1"),
            c("/constants/c_mu", json!(2.0), "constants.c_mu"),
            c("/constants/chi_n", json!(1e300), "constants.chi_n"),
            c("/mean", json!([1.0, 2.0]), "mean"),
            c("/sigma", json!(-1.0), "sigma"),
            c("/sigma", json!(0.0), "sigma"),
            c("/covariance", json!([1.0]), "covariance"),
            c("/covariance/0", json!(-1.0), "covariance"),
            c("/covariance/1", json!(5.0), "covariance"),
            c("/basis/0", json!(2.0), "basis"),
            c("/basis", json!([1.0, 0.0]), "basis"),
            c("/scales/0", json!(-1.0), "scales"),
            c("/scales/0", json!(2.0), "scales"),
            c("/scales", json!([1.0]), "scales"),
            c("/scales/1", json!(1e300), "scales[1]"),
            c("/random/spare", json!(9.0), "random.spare"),
            c("/p_sigma", json!([]), "p_sigma"),
            c("/p_c", json!([0.0, 0.0, 0.0, 0.0]), "p_c"),
            c("/generation", json!(u64::MAX), "generation"),
            c("/random/seed", json!(4), "random.seed"),
            c("/pending", json!([[1.0, 2.0, 3.0]]), "pending"),
            c("/pending/0", json!([1.0, 2.0]), "pending[0]"),
            c("/recent_best", json!(vec![1.0; 100]), "recent_best"),
            c("/recent_best/0", json!("NaN"), "recent_best[0]"),
            c("/large_restarts", json!(3), "large_restarts"),
            c("/population", json!(1_000_000_000), "population").when("/restarts_done"),
            c("/population", json!(7), "population").when("/restarts_done"),
            c("/note", long_note(), "note"),
        ];
        // Symmetric, with a positive diagonal, but |c₀₁| > √(c₀₀ c₁₁).
        cases.push(Case {
            variant: "cmaes",
            edits: vec![("/covariance/1", json!(5.0)), ("/covariance/3", json!(5.0))],
            field: "covariance",
            when: None,
        });
        refuses(cases);
    }

    #[test]
    fn fd_refuses_each_corrupted_field() {
        let c = |p, v, f| case("fd", p, v, f);
        let f = |p, v, f| case("fd-forward", p, v, f);
        refuses(vec![
            c("/config/rel_step", json!(0.0), "config.rel_step"),
            c("/config/initial_step", json!(-1.0), "config.initial_step"),
            c("/config/armijo", json!(1.5), "config.armijo"),
            c("/config/seed", json!(99), "random.seed"),
            c("/config/quasi_newton", json!(false), "config.quasi_newton").when("/inverse_hessian"),
            c("/x", json!([1.0, 2.0]), "x"),
            c("/fx", json!("NaN"), "fx"),
            c("/fx", json!(null), "fx").when("/phase/LineSearch"),
            c("/gradient", json!([1.0]), "gradient"),
            c("/gradient", json!(null), "gradient").when("/phase/LineSearch"),
            c("/gradient", json!([0.0, 0.0, 0.0]), "gradient").when("/phase/LineSearch"),
            f("/previous", json!([[1.0], [1.0, 2.0, 3.0]]), "previous[0]"),
            f("/previous", json!([[1.0, 2.0, 3.0], []]), "previous[1]"),
            c("/inverse_hessian", json!([1.0, 2.0]), "inverse_hessian"),
            c("/inverse_hessian/1", json!(7.0), "inverse_hessian"),
            c("/best", json!([[1.0, 2.0], 0.0]), "best[0]"),
            c("/rung", json!(99), "rung"),
            c("/failed_rungs", json!(99), "failed_rungs"),
            c("/radius", json!(0.0), "radius"),
            c("/restarts_done", json!(4), "restarts_done"),
            c("/phase/LineSearch/newton", json!([1.0]), "phase.newton"),
            c(
                "/phase/LineSearch/probe",
                json!([[1.0], 2.0]),
                "phase.probe[0]",
            ),
            c("/phase/LineSearch/shrink", json!(100_000), "phase.shrink"),
            c("/phase", json!("Gradient"), "phase").when("/phase/LineSearch"),
            c("/pending", json!(1_000_000), "pending"),
            c("/note", long_note(), "note"),
        ]);
    }

    #[test]
    fn nelder_mead_refuses_each_corrupted_field() {
        let c = |p, v, f| case("nelder-mead", p, v, f);
        let trial = json!([0.0, 0.0, 0.0]);
        refuses(vec![
            c("/config/initial_step", json!(0.0), "config.initial_step"),
            c("/config/x_tolerance", json!(-1.0), "config.x_tolerance"),
            c("/config/f_tolerance", json!(-1.0), "config.f_tolerance"),
            c("/config/adaptive", json!(false), "config.adaptive"),
            c("/coefficients/expansion", json!(3.0), "coefficients"),
            c("/simplex", json!([[0.0, 0.0, 0.0]]), "simplex"),
            c("/simplex/2", json!([1.0]), "simplex[2]"),
            c("/values", json!([]), "values").when("/phase/Trials"),
            c("/values/0", json!("NaN"), "values[0]"),
            c("/values", json!([-4.0, -3.0, -2.0, -1.0]), "values").when("/phase/Trials"),
            c(
                "/phase/Trials/points",
                json!([trial, trial, trial]),
                "phase.points",
            ),
            c("/phase/Trials/points/0", json!([1.0]), "phase.points[0]"),
            c(
                "/phase",
                json!({"Shrink": {"points": [trial]}}),
                "phase.points",
            )
            .when("/phase/Trials"),
            c("/phase", json!({"Simplex": {"keep_best": true}}), "values").when("/phase/Trials"),
            c("/pending", json!(1_000_000), "pending"),
            c("/restarts_done", json!(4), "restarts_done"),
            c("/restarts_done", json!(1), "best_before_restart"),
            c("/best_before_restart", json!(1.0), "best_before_restart").when("/config"),
            c("/note", long_note(), "note"),
            c("/converged", long_note(), "converged").when("/config"),
        ]);
    }

    #[test]
    fn ars_refuses_each_corrupted_field() {
        let c = |p, v, f| case("ars", p, v, f);
        let v2 = |p, v, f| case("ars-v2", p, v, f);
        let shape = json!({"inputs": 2, "outputs": 1, "bias": true});
        let normalizer =
            json!({"shape": shape, "count": 0.0, "mean": [0.0, 0.0], "m2": [0.0, 0.0]});
        let mut cases = vec![
            c("/config/step_size", json!(0.0), "config.step_size"),
            c("/config/exploration", json!(-1.0), "config.exploration"),
            c("/config/directions", json!(0), "config.directions"),
            c(
                "/config/directions",
                json!(1_000_000_000_000u64),
                "config.directions",
            ),
            c("/config/top", json!(0), "config.top"),
            c("/config/top", json!(9), "config.top"),
            c("/config/normalize", shape, "normalizer").when("/config"),
            c("/normalizer", normalizer, "normalizer").when("/config"),
            c("/center", json!([1.0]), "center"),
            c("/random/seed", json!(99), "random.seed"),
            c("/pending", json!([[1.0, 2.0, 3.0]]), "pending"),
            c("/pending/0", json!([1.0]), "pending[0]"),
            c("/note", long_note(), "note"),
            v2("/normalizer/shape/inputs", json!(3), "normalizer.shape"),
            v2("/normalizer/count", json!(-1.0), "normalizer.count"),
            v2("/normalizer/mean", json!([1.0]), "normalizer.mean"),
            v2("/normalizer/m2", json!([1.0, 2.0, 3.0]), "normalizer.m2"),
            v2("/normalizer/m2/1", json!(-1.0), "normalizer.m2[1]"),
            v2("/normalizer", json!(null), "normalizer").when("/config"),
        ];
        // Shapes that agree but do not fit in three parameters.
        cases.push(Case {
            variant: "ars-v2",
            edits: vec![
                ("/config/normalize/inputs", json!(5)),
                ("/normalizer/shape/inputs", json!(5)),
            ],
            field: "normalizer.shape",
            when: None,
        });
        refuses(cases);
    }

    #[test]
    fn spsa_refuses_each_corrupted_field() {
        let c = |p, v, f| case("spsa", p, v, f);
        refuses(vec![
            c("/config/perturbation", json!(0.0), "config.perturbation"),
            c("/config/initial_step", json!(-1.0), "config.initial_step"),
            c("/config/stability", json!(-1.0), "config.stability"),
            c("/config/alpha", json!(-1.0), "config.alpha"),
            c("/config/gamma", json!(-1.0), "config.gamma"),
            c("/theta", json!([1.0]), "theta"),
            c("/k", json!(u64::MAX), "k"),
            c("/gain", json!(0.0), "gain"),
            c("/gain", json!(-2.0), "gain"),
            c("/random/seed", json!(99), "random.seed"),
            c("/delta", json!([1.0, 1.0]), "delta"),
            c("/delta/0", json!(0.5), "delta[0]"),
            c("/calibration", json!(vec![1.0; 5]), "calibration"),
            c("/calibration", json!([1.0]), "calibration").when("/gain"),
            c("/calibration", json!([-1.0]), "calibration[0]").when("/delta/0"),
            c("/note", long_note(), "note"),
        ]);
    }

    #[test]
    fn random_search_refuses_each_corrupted_field() {
        let c = |p, v, f| case("random-search", p, v, f);
        refuses(vec![
            c("/config/sigma", json!(0.0), "config.sigma"),
            c("/config/batch", json!(0), "config.batch"),
            c("/config/batch", json!(1_000_000_000_000u64), "config.batch"),
            c("/best", json!([1.0]), "best"),
            c("/best_value", json!("NaN"), "best_value"),
            c("/sigma", json!(-1.0), "sigma"),
            c("/random/seed", json!(99), "random.seed"),
            c("/pending", json!([[1.0, 2.0, 3.0]]), "pending"),
            c("/pending/0", json!([1.0]), "pending[0]"),
            c("/note", long_note(), "note"),
        ]);
    }

    /// Every leaf of `value` (and every array), as JSON pointers.
    fn leaves(value: &Value, at: String, out: &mut Vec<String>) {
        match value {
            Value::Object(map) => {
                for (k, v) in map {
                    leaves(v, format!("{at}/{k}"), out);
                }
            }
            Value::Array(items) => {
                out.push(at.clone());
                for (i, v) in items.iter().enumerate() {
                    leaves(v, format!("{at}/{i}"), out);
                }
            }
            _ => out.push(at),
        }
    }

    /// The rule: whatever one edit does to a real state, either `validate` refuses it
    /// or 20 rounds run without a panic (and within the batch bounds, which
    /// [`rounds_with`] asserts).
    #[test]
    fn accepted_states_run_without_panicking() {
        let replacements = [
            json!(0),
            json!(1),
            json!(-1.0),
            json!(0.5),
            json!(1e300),
            json!(-1e300),
            json!(1e-300),
            json!(1_000_000_000_000u64),
            json!(u64::MAX),
            json!("NaN"),
            json!("inf"),
            json!("-inf"),
            json!(null),
            json!(true),
            json!([]),
            json!([0.0]),
            json!([1.0, 2.0, 3.0]),
        ];
        let (mut accepted, mut refused, mut panicked) = (0, 0, Vec::new());
        for (name, _) in fresh() {
            let all = states(name);
            for state in [&all[0], &all[1], &all[all.len() / 2], &all[all.len() - 1]] {
                let mut pointers = Vec::new();
                leaves(state, String::new(), &mut pointers);
                for pointer in &pointers {
                    for replacement in &replacements {
                        let mut edited = state.clone();
                        *edited.pointer_mut(pointer).unwrap() = replacement.clone();
                        let Ok(mut o) = serde_json::from_value::<AnyOptimizer>(edited) else {
                            continue;
                        };
                        if o.validate().is_err() {
                            refused += 1;
                            continue;
                        }
                        accepted += 1;
                        let ran = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                            rounds(&mut o, 20)
                        }));
                        if ran.is_err() {
                            panicked.push(format!("{name} {pointer} = {replacement}"));
                        }
                    }
                }
            }
        }
        assert!(
            panicked.is_empty(),
            "accepted, then panicked: {panicked:#?}"
        );
        assert!(
            accepted > 100 && refused > 100,
            "{accepted} accepted, {refused} refused"
        );
    }

    #[test]
    fn run_states_are_checked() {
        let good = RunState {
            best: vec![1.0, 2.0],
            best_value: -3.0,
            evaluations: 10,
            iterations: 2,
        };
        assert_eq!(good.validate(2), Ok(()));
        assert_eq!(RunState::new().validate(2), Ok(()));
        let bad = |edit: &dyn Fn(&mut RunState), field: &str| {
            let mut state = good.clone();
            edit(&mut state);
            let error = state.validate(2).expect_err(field).to_string();
            assert!(
                error.starts_with("run state: ") && error.contains(&format!("`{field}`")),
                "{error}"
            );
        };
        bad(&|s| s.best = vec![1.0], "best");
        bad(&|s| s.best[1] = f64::NAN, "best[1]");
        bad(&|s| s.best[0] = f64::INFINITY, "best[0]");
        bad(&|s| s.best_value = f64::NAN, "best_value");
        bad(&|s| s.evaluations = 10usize.pow(19), "evaluations");
        bad(&|s| s.iterations = usize::MAX, "iterations");
        bad(&|s| s.iterations = 11, "iterations");
        bad(&|s| s.iterations = 0, "iterations");
        bad(
            &|s| {
                s.evaluations = 0;
                s.iterations = 0;
            },
            "best",
        );
    }

    #[test]
    fn messages_name_the_optimizer_and_the_field() {
        let check = Check::new("cmaes");
        let text = |r: Checked| r.unwrap_err().to_string();
        assert_eq!(
            text(check.batch("constants.lambda", 1_000_000_000_000, 3)),
            "cmaes: `constants.lambda` 1000000000000 exceeds the largest population (100000)"
        );
        assert_eq!(
            text(check.positive("sigma", -1.0)),
            "cmaes: `sigma` must be a positive finite number, not -1"
        );
        assert_eq!(
            text(check.not_above("constants.mu", 9, "constants.lambda", 6)),
            "cmaes: `constants.mu` 9 > `constants.lambda` 6"
        );
        assert_eq!(
            text(Check::new("fd").point("x", &[1.0, 2.0, 3.0], 4)),
            "fd: `x` has 3 parameters, not 4 (the length of `start`)"
        );
        assert_eq!(
            text(check.finite("mean", &[1.0, f64::NAN])),
            "cmaes: `mean[1]` must be finite, not NaN"
        );
    }
}
