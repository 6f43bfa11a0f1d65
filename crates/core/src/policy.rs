//! Policy classes: how a flat parameter vector θ and an observation become an action.
//!
//! Every class computes the affine outputs `z = W·x + b` (`W` is `output_dim × input_dim`,
//! `b` optional), then maps them to an action:
//!
//! | kind       | action space    | outputs | action                                         | draws per step |
//! |------------|-----------------|---------|------------------------------------------------|----------------|
//! | `linear`   | continuous      | dim     | `clip(z)`                                      | none           |
//! | `linear`   | 2 discrete      | 1       | `1` if `z > 0`, else `0`                       | none           |
//! | `linear`   | n > 2 discrete  | n       | `argmax z` (first on ties)                     | none           |
//! | `logistic` | 2 discrete      | 1       | `1` if `u < σ(z)`                              | 1 uniform      |
//! | `softmax`  | n discrete      | n       | inverse CDF of `softmax(z)` at `u`             | 1 uniform      |
//! | `gaussian` | continuous      | dim     | `clip(z + exp(log_std) ⊙ ε)`                   | dim normals    |
//!
//! Stochastic classes draw `u` or `ε` from the scenario's policy stream, so under
//! PEGASUS they are deterministic functions of θ too.
//!
//! θ is laid out as the rows of `W` in order, then `b` (if the class has a bias), then
//! `log_std` (gaussian only).
//!
//! An `mlp` computes `z` through hidden tanh layers instead,
//! `hₗ = tanh(Wₗ hₗ₋₁ + bₗ)` from `h₀ = x`, then `z = W_out h_L + b_out`, and maps `z`
//! to an action as `linear` does. Its θ holds each layer in turn, rows of `Wₗ` then
//! `bₗ` (every layer has an offset). Sums run in index order, so the outputs are the
//! same bits on every backend.

use std::fmt;

use serde::{Deserialize, Serialize};

use pegasus_lanes::{Lane, Mask, math};

use crate::scenario::Draws;
use crate::simulator::ActionSpace;

/// The family of a policy.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PolicyKind {
    /// Deterministic affine map, then the environment's action mapping.
    Linear,
    /// Bernoulli over two actions with probability `σ(z)`.
    Logistic,
    /// Categorical over `n` actions with probabilities `softmax(z)`.
    Softmax,
    /// Normal around `z` with a learned per-component standard deviation.
    Gaussian,
    /// A multilayer perceptron (tanh hidden layers), then `linear`'s action mapping.
    Mlp,
}

impl PolicyKind {
    /// All kinds, for help texts and listings.
    pub const ALL: [PolicyKind; 5] = [
        PolicyKind::Linear,
        PolicyKind::Logistic,
        PolicyKind::Softmax,
        PolicyKind::Gaussian,
        PolicyKind::Mlp,
    ];

    /// The name used in policy files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::Linear => "linear",
            PolicyKind::Logistic => "logistic",
            PolicyKind::Softmax => "softmax",
            PolicyKind::Gaussian => "gaussian",
            PolicyKind::Mlp => "mlp",
        }
    }
}

impl fmt::Display for PolicyKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a policy could not be built or read.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum PolicyError {
    /// The kind does not fit the environment's actions.
    #[error("a {kind} policy cannot drive {space}")]
    KindDoesNotFit {
        /// The requested kind.
        kind: PolicyKind,
        /// The action space, described.
        space: String,
    },
    /// A field has the wrong length.
    #[error("field `{field}` has length {found}, expected {expected}")]
    WrongLength {
        /// Which field (`weights`, `weights[2]`, `bias`, ...).
        field: String,
        /// What the file holds.
        found: usize,
        /// What the environment needs.
        expected: usize,
    },
    /// A field holds NaN or ±∞.
    #[error("field `{field}` holds the non-finite number {value}")]
    NonFinite {
        /// Which field.
        field: String,
        /// The offending value.
        value: f64,
    },
    /// Hidden layers given to a kind without them, or an mlp without any.
    #[error("{0}")]
    Layers(String),
    /// A field the kind needs is missing.
    #[error("a {kind} policy needs the field `{field}`")]
    MissingField {
        /// The policy kind.
        kind: PolicyKind,
        /// The missing field.
        field: &'static str,
    },
}

/// The most hidden layers an mlp may have.
pub const MAX_LAYERS: usize = 8;
/// The widest hidden layer.
pub const MAX_WIDTH: usize = 4096;

/// What a rollout shows of one step, before the simulator moves: what the policy
/// saw, its affine outputs, its own draws, and the action it chose.
#[derive(Clone, Copy, Debug)]
pub struct StepView<'a> {
    /// The observation.
    pub observation: &'a [f64],
    /// The policy's outputs `z = W·x + b`.
    pub outputs: &'a [f64],
    /// The policy's draws for this step.
    pub policy_noise: &'a [f64],
    /// The action taken.
    pub action: &'a [f64],
}

/// A policy class: a kind, its dimensions, and the environment's action space.
#[derive(Clone, Debug, PartialEq)]
pub struct PolicyClass {
    kind: PolicyKind,
    input_dim: usize,
    output_dim: usize,
    bias: bool,
    actions: ActionSpace,
    /// Hidden layer widths (mlp only).
    hidden: Vec<usize>,
}

impl PolicyClass {
    /// The class of `kind` for an environment with `observation_dim` observations and
    /// the given actions; `bias` adds the offset `b`.
    pub fn new(
        kind: PolicyKind,
        observation_dim: usize,
        actions: ActionSpace,
        bias: bool,
    ) -> Result<PolicyClass, PolicyError> {
        let does_not_fit = || PolicyError::KindDoesNotFit {
            kind,
            space: describe(&actions),
        };
        let output_dim = match (kind, &actions) {
            (PolicyKind::Linear | PolicyKind::Mlp, ActionSpace::Discrete(2)) => 1,
            (PolicyKind::Linear | PolicyKind::Mlp, ActionSpace::Discrete(n)) => *n,
            (
                PolicyKind::Linear | PolicyKind::Gaussian | PolicyKind::Mlp,
                ActionSpace::Continuous { low, .. },
            ) => low.len(),
            (PolicyKind::Logistic, ActionSpace::Discrete(2)) => 1,
            (PolicyKind::Softmax, ActionSpace::Discrete(n)) => *n,
            _ => return Err(does_not_fit()),
        };
        Ok(PolicyClass {
            kind,
            input_dim: observation_dim,
            output_dim,
            bias: bias || kind == PolicyKind::Mlp,
            actions,
            hidden: Vec::new(),
        })
    }

    /// This class with hidden layers of the given widths: an mlp needs at least one
    /// (each 1 to [`MAX_WIDTH`] wide, at most [`MAX_LAYERS`]), any other kind none.
    pub fn with_hidden(mut self, hidden: &[usize]) -> Result<PolicyClass, PolicyError> {
        let layers = |problem: String| Err(PolicyError::Layers(problem));
        match (self.kind, hidden.is_empty()) {
            (PolicyKind::Mlp, true) => {
                return layers("an mlp policy needs hidden layers (--hidden 32,32)".into());
            }
            (PolicyKind::Mlp, false) => {}
            (kind, false) => {
                return layers(format!("a {kind} policy has no hidden layers (use mlp)"));
            }
            (_, true) => return Ok(self),
        }
        if hidden.len() > MAX_LAYERS {
            return layers(format!(
                "{} hidden layers are more than {MAX_LAYERS}",
                hidden.len()
            ));
        }
        if let Some(w) = hidden.iter().find(|w| !(1..=MAX_WIDTH).contains(*w)) {
            return layers(format!(
                "a hidden layer must be 1 to {MAX_WIDTH} wide, not {w}"
            ));
        }
        self.hidden = hidden.to_vec();
        Ok(self)
    }

    /// The hidden layer widths (empty but for mlp).
    pub fn hidden(&self) -> &[usize] {
        &self.hidden
    }

    /// Numbers of scratch the action needs: the outputs, then two hidden layers.
    pub fn scratch_len(&self) -> usize {
        self.output_dim + 2 * self.hidden.iter().copied().max().unwrap_or(0)
    }

    /// The widths of every layer, input first, output last.
    fn widths(&self) -> Vec<usize> {
        let mut widths = vec![self.input_dim];
        widths.extend_from_slice(&self.hidden);
        widths.push(self.output_dim);
        widths
    }

    /// The kind.
    pub fn kind(&self) -> PolicyKind {
        self.kind
    }

    /// Observations in.
    pub fn input_dim(&self) -> usize {
        self.input_dim
    }

    /// Affine outputs `z`.
    pub fn output_dim(&self) -> usize {
        self.output_dim
    }

    /// Whether the class has the offset `b`.
    pub fn has_bias(&self) -> bool {
        self.bias
    }

    /// The action space it maps to.
    pub fn action_space(&self) -> &ActionSpace {
        &self.actions
    }

    /// Length of θ.
    pub fn param_count(&self) -> usize {
        if self.kind == PolicyKind::Mlp {
            return self.widths().windows(2).map(|w| w[1] * w[0] + w[1]).sum();
        }
        let k = self.output_dim;
        let bias = if self.bias { k } else { 0 };
        let log_std = if self.kind == PolicyKind::Gaussian {
            k
        } else {
            0
        };
        k * self.input_dim + bias + log_std
    }

    /// Numbers the policy draws from its scenario stream each step.
    pub fn step_draws(&self) -> Draws {
        match self.kind {
            PolicyKind::Linear | PolicyKind::Mlp => Draws::NONE,
            PolicyKind::Logistic | PolicyKind::Softmax => Draws::uniforms(1),
            PolicyKind::Gaussian => Draws::normals(self.output_dim),
        }
    }

    /// The outputs `z` (`W·x + b`, or the mlp's) into `z[..output_dim]`; an mlp uses
    /// the rest of `z` ([`PolicyClass::scratch_len`] in all) for its hidden layers.
    #[inline(always)]
    pub fn outputs<L: Lane>(&self, theta: &[f64], observation: &[L], z: &mut [L]) {
        if !self.hidden.is_empty() {
            self.mlp_outputs(theta, observation, z);
            return;
        }
        let n = self.input_dim;
        let k = self.output_dim;
        let (weights, rest) = theta.split_at(n * k);
        for (j, z_j) in z[..k].iter_mut().enumerate() {
            let row = &weights[j * n..(j + 1) * n];
            let mut sum = L::splat(0.0);
            for (&w, &x) in row.iter().zip(observation) {
                sum = sum + L::splat(w) * x;
            }
            if self.bias {
                sum = sum + L::splat(rest[j]);
            }
            *z_j = sum;
        }
    }

    /// The action for `observation` under θ, using this step's policy draws `noise`.
    /// `z` is scratch of [`PolicyClass::scratch_len`] numbers; `action` receives the
    /// action ([`ActionSpace::dim`] numbers). Written once over lanes: `f64` acts for
    /// one scenario, wider lanes for several, with the same bits in each.
    #[inline(always)]
    pub fn act<L: Lane>(
        &self,
        theta: &[f64],
        observation: &[L],
        noise: &[L],
        z: &mut [L],
        action: &mut [L],
    ) {
        self.outputs(theta, observation, z);
        // An mlp keeps its hidden layers after the outputs: the action sees `z` only.
        let z = &z[..self.output_dim];
        let (zero, one) = (L::splat(0.0), L::splat(1.0));
        match (self.kind, &self.actions) {
            (PolicyKind::Linear | PolicyKind::Mlp, ActionSpace::Discrete(2)) => {
                action[0] = L::select(z[0].gt(zero), one, zero);
            }
            (PolicyKind::Linear | PolicyKind::Mlp, ActionSpace::Discrete(_)) => {
                action[0] = argmax(z).0;
            }
            (PolicyKind::Logistic, _) => {
                action[0] = L::select(noise[0].lt(logistic(z[0])), one, zero);
            }
            (PolicyKind::Softmax, _) => {
                action[0] = sample_softmax(z, noise[0]);
            }
            (PolicyKind::Gaussian, ActionSpace::Continuous { low, high }) => {
                let log_std = self.log_std(theta);
                for j in 0..action.len() {
                    let std = math::exp(L::splat(log_std[j]));
                    let raw = z[j] + std * noise[j];
                    action[j] = raw.clamp(L::splat(low[j]), L::splat(high[j]));
                }
            }
            (_, ActionSpace::Continuous { low, high }) => {
                for j in 0..action.len() {
                    action[j] = z[j].clamp(L::splat(low[j]), L::splat(high[j]));
                }
            }
            (PolicyKind::Gaussian, ActionSpace::Discrete(_)) => {
                unreachable!("PolicyClass::new refuses gaussian policies on discrete actions")
            }
        }
    }

    #[inline(always)]
    fn mlp_outputs<L: Lane>(&self, theta: &[f64], observation: &[L], scratch: &mut [L]) {
        let (z, hidden) = scratch.split_at_mut(self.output_dim);
        let width = self.hidden.iter().copied().max().unwrap_or(0);
        let (mut from, mut to) = hidden.split_at_mut(width);
        let mut offset = 0;
        let mut fan_in = self.input_dim;
        for (l, &h) in self.hidden.iter().enumerate() {
            let layer = &theta[offset..offset + h * fan_in + h];
            offset += layer.len();
            let input = if l == 0 { observation } else { &from[..fan_in] };
            dense(layer, input, &mut to[..h]);
            for v in &mut to[..h] {
                *v = math::tanh(*v);
            }
            std::mem::swap(&mut from, &mut to);
            fan_in = h;
        }
        let k = self.output_dim;
        dense(&theta[offset..offset + k * fan_in + k], &from[..fan_in], z);
    }

    /// Whether actions are drawn at random (logistic, softmax, gaussian): what
    /// REINFORCE's likelihood-ratio gradient needs.
    pub fn is_stochastic(&self) -> bool {
        !matches!(self.kind, PolicyKind::Linear | PolicyKind::Mlp)
    }

    /// The start of a search: θ = 0, but for an mlp, whose zero is a saddle (no
    /// gradient reaches a layer whose successor is zero), hidden weights drawn
    /// uniformly from ±`parameter_scale` by a ChaCha stream of `seed`, with zero
    /// offsets and a zero output layer (so the first policy is still the zero action).
    pub fn initial_params(&self, seed: u64, observation_scale: &[f64]) -> Vec<f64> {
        let mut theta = vec![0.0; self.param_count()];
        if self.kind != PolicyKind::Mlp {
            return theta;
        }
        use rand_core::{Rng, SeedableRng};
        let mut key = [0u8; 32];
        key[..8].copy_from_slice(&seed.to_le_bytes());
        key[8..].copy_from_slice(b"pegasus-mlp-initializing");
        let mut rng = rand_chacha::ChaCha8Rng::from_seed(key);
        let scale = self.parameter_scale(observation_scale);
        let widths = self.widths();
        let mut offset = 0;
        for w in widths.windows(2).take(self.hidden.len()) {
            let weights = w[1] * w[0];
            for i in offset..offset + weights {
                let uniform = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
                theta[i] = scale[i] * (2.0 * uniform - 1.0);
            }
            offset += weights + w[1];
        }
        theta
    }

    /// Adds `∇θ log π(a | x)` of one step (`a` the action taken, drawn with the step's
    /// policy noise) to `gradient`, laid out as θ. Gaussian actions are scored before
    /// clipping, as usual. A `linear` policy has no score and adds nothing.
    pub fn add_log_prob_gradient(&self, theta: &[f64], step: &StepView<'_>, gradient: &mut [f64]) {
        let k = self.output_dim;
        let z = &step.outputs[..k];
        let mut dz = vec![0.0; k];
        match self.kind {
            PolicyKind::Linear | PolicyKind::Mlp => return,
            PolicyKind::Logistic => dz[0] = step.action[0] - logistic(z[0]),
            PolicyKind::Softmax => {
                softmax(z, &mut dz);
                let taken = step.action[0] as usize;
                for (j, d) in dz.iter_mut().enumerate() {
                    *d = f64::from(u8::from(j == taken)) - *d;
                }
            }
            PolicyKind::Gaussian => {
                let log_std = self.log_std(theta);
                let offset = gradient.len() - k;
                for j in 0..k {
                    let epsilon = step.policy_noise[j];
                    dz[j] = epsilon / math::exp(log_std[j]);
                    gradient[offset + j] += epsilon * epsilon - 1.0;
                }
            }
        }
        let n = self.input_dim;
        for (j, d) in dz.iter().enumerate() {
            for (g, x) in gradient[j * n..(j + 1) * n]
                .iter_mut()
                .zip(step.observation)
            {
                *g += d * x;
            }
            if self.bias {
                gradient[k * n + j] += d;
            }
        }
    }

    /// Each parameter's natural scale, rounded to a power of two (so that scaling a
    /// point and scaling it back are exact): the action's half-range (1 for discrete
    /// or unbounded actions) over the observation's typical size
    /// ([`Simulator::observation_scale`](crate::Simulator::observation_scale)) for a
    /// weight, the action's half-range for an offset, 1 for a `log_std`. A unit step
    /// in every scaled parameter then moves each output by about its action range.
    /// In an mlp the first layer's weights take the observation's scale, later
    /// weights `1/√fan-in` (times the action's half-range in the output layer),
    /// hidden offsets 1.
    pub fn parameter_scale(&self, observation_scale: &[f64]) -> Vec<f64> {
        let action = |j: usize| match &self.actions {
            ActionSpace::Continuous { low, high } if (high[j] - low[j]).is_finite() => {
                (high[j] - low[j]) / 2.0
            }
            _ => 1.0,
        };
        let typical = |i: usize| match observation_scale.get(i) {
            Some(&x) if x.is_finite() && x > 0.0 => x,
            _ => 1.0,
        };
        if self.kind == PolicyKind::Mlp {
            let widths = self.widths();
            let last = widths.len() - 2;
            let mut scale = Vec::with_capacity(self.param_count());
            for (l, w) in widths.windows(2).enumerate() {
                let (fan_in, out) = (w[0], w[1]);
                let output = |j: usize| if l == last { action(j) } else { 1.0 };
                for j in 0..out {
                    scale.extend((0..fan_in).map(|i| match l {
                        0 => output(j) / typical(i),
                        _ => output(j) / (fan_in as f64).sqrt(),
                    }));
                }
                scale.extend((0..out).map(output));
            }
            return scale.into_iter().map(power_of_two).collect();
        }
        let k = self.output_dim;
        let mut scale = Vec::with_capacity(self.param_count());
        for j in 0..k {
            scale.extend((0..self.input_dim).map(|i| action(j) / typical(i)));
        }
        if self.bias {
            scale.extend((0..k).map(action));
        }
        scale.resize(self.param_count(), 1.0);
        scale.into_iter().map(power_of_two).collect()
    }

    /// The `log_std` part of θ (gaussian only).
    fn log_std<'a>(&self, theta: &'a [f64]) -> &'a [f64] {
        &theta[theta.len() - self.output_dim..]
    }

    /// θ from a policy file, checking the file against this class.
    pub fn params_from_file(&self, file: &PolicyFile) -> Result<Vec<f64>, PolicyError> {
        if self.kind == PolicyKind::Mlp {
            return self.mlp_params_from_file(file);
        }
        if file.layers.is_some() || file.hidden.is_some() {
            return Err(PolicyError::Layers(format!(
                "a {} policy file has no `hidden` or `layers`",
                self.kind
            )));
        }
        check_len("input_dim".into(), file.input_dim, self.input_dim)?;
        check_len("output_dim".into(), file.output_dim, self.output_dim)?;
        check_len("weights".into(), file.weights.len(), self.output_dim)?;
        let mut theta = Vec::with_capacity(self.param_count());
        for (j, row) in file.weights.iter().enumerate() {
            check_len(format!("weights[{j}]"), row.len(), self.input_dim)?;
            push_finite(&mut theta, &format!("weights[{j}]"), row)?;
        }
        match (&file.bias, self.bias) {
            (Some(bias), true) => {
                check_len("bias".into(), bias.len(), self.output_dim)?;
                push_finite(&mut theta, "bias", bias)?;
            }
            (None, true) => {
                return Err(PolicyError::MissingField {
                    kind: self.kind,
                    field: "bias",
                });
            }
            // A file with a bias for a class without one: only an all-zero bias fits.
            (Some(bias), false) if bias.iter().any(|b| *b != 0.0) => {
                return Err(PolicyError::WrongLength {
                    field: "bias".into(),
                    found: bias.len(),
                    expected: 0,
                });
            }
            _ => {}
        }
        if self.kind == PolicyKind::Gaussian {
            let log_std = file.log_std.as_ref().ok_or(PolicyError::MissingField {
                kind: self.kind,
                field: "log_std",
            })?;
            check_len("log_std".into(), log_std.len(), self.output_dim)?;
            push_finite(&mut theta, "log_std", log_std)?;
        }
        Ok(theta)
    }

    fn mlp_params_from_file(&self, file: &PolicyFile) -> Result<Vec<f64>, PolicyError> {
        check_len("input_dim".into(), file.input_dim, self.input_dim)?;
        check_len("output_dim".into(), file.output_dim, self.output_dim)?;
        if !file.weights.is_empty() || file.bias.is_some() || file.log_std.is_some() {
            return Err(PolicyError::Layers(
                "an mlp policy file keeps its weights in `layers`, not `weights` or `bias`".into(),
            ));
        }
        let layers = file.layers.as_ref().ok_or(PolicyError::MissingField {
            kind: self.kind,
            field: "layers",
        })?;
        let widths = self.widths();
        check_len("layers".into(), layers.len(), widths.len() - 1)?;
        let mut theta = Vec::with_capacity(self.param_count());
        for (l, (layer, w)) in layers.iter().zip(widths.windows(2)).enumerate() {
            check_len(format!("layers[{l}].weights"), layer.weights.len(), w[1])?;
            for (j, row) in layer.weights.iter().enumerate() {
                let field = format!("layers[{l}].weights[{j}]");
                check_len(field.clone(), row.len(), w[0])?;
                push_finite(&mut theta, &field, row)?;
            }
            check_len(format!("layers[{l}].bias"), layer.bias.len(), w[1])?;
            push_finite(&mut theta, &format!("layers[{l}].bias"), &layer.bias)?;
        }
        Ok(theta)
    }

    /// The policy file holding θ.
    pub fn to_file(&self, theta: &[f64], env: &str) -> PolicyFile {
        assert_eq!(theta.len(), self.param_count(), "θ has the wrong length");
        if self.kind == PolicyKind::Mlp {
            let mut rest = theta;
            let layers = self
                .widths()
                .windows(2)
                .map(|w| {
                    let (weights, after) = rest.split_at(w[0] * w[1]);
                    let (bias, after) = after.split_at(w[1]);
                    rest = after;
                    LayerFile {
                        weights: weights.chunks(w[0]).map(<[f64]>::to_vec).collect(),
                        bias: bias.to_vec(),
                    }
                })
                .collect();
            return PolicyFile {
                kind: self.kind,
                input_dim: self.input_dim,
                output_dim: self.output_dim,
                weights: Vec::new(),
                bias: None,
                log_std: None,
                hidden: Some(self.hidden.clone()),
                layers: Some(layers),
                env: Some(env.to_string()),
            };
        }
        let n = self.input_dim;
        let k = self.output_dim;
        let weights = (0..k).map(|j| theta[j * n..(j + 1) * n].to_vec()).collect();
        let mut rest = &theta[n * k..];
        let bias = self.bias.then(|| {
            let (bias, after) = rest.split_at(k);
            rest = after;
            bias.to_vec()
        });
        let log_std = (self.kind == PolicyKind::Gaussian).then(|| rest.to_vec());
        PolicyFile {
            kind: self.kind,
            input_dim: n,
            output_dim: k,
            weights,
            bias,
            log_std,
            hidden: None,
            layers: None,
            env: Some(env.to_string()),
        }
    }
}

/// The policy file of the command-line contract:
/// `{"kind", "input_dim", "output_dim", "weights": [[rows]], "bias": [..]}`, plus
/// `log_std` for gaussian policies and the `env` it was trained on. An mlp file
/// holds `hidden` (the widths) and `layers` (`{"weights", "bias"}` each, input layer
/// first) instead of `weights` and `bias`. A linear policy
/// without `bias` is a pure gain `u = W·x`. Unknown fields are refused (a misspelt
/// `"bais"` would otherwise drop the bias silently).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyFile {
    /// The policy family.
    pub kind: PolicyKind,
    /// Observations in.
    pub input_dim: usize,
    /// Affine outputs.
    pub output_dim: usize,
    /// `output_dim` rows of `input_dim` numbers (empty for an mlp).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub weights: Vec<Vec<f64>>,
    /// The offset `b`, if the policy has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bias: Option<Vec<f64>>,
    /// Per-output log standard deviation (gaussian).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub log_std: Option<Vec<f64>>,
    /// Hidden layer widths (mlp).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hidden: Option<Vec<usize>>,
    /// Every layer of an mlp, input layer first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layers: Option<Vec<LayerFile>>,
    /// The environment id the policy was made for.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub env: Option<String>,
}

/// One layer of an mlp policy file: `weights` (a row per output) and `bias`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerFile {
    /// Rows of the layer's weights, one per output.
    pub weights: Vec<Vec<f64>>,
    /// Its offsets.
    pub bias: Vec<f64>,
}

/// `found` must be `expected`, else the field is named.
fn check_len(field: String, found: usize, expected: usize) -> Result<(), PolicyError> {
    if found == expected {
        return Ok(());
    }
    Err(PolicyError::WrongLength {
        field,
        found,
        expected,
    })
}

fn push_finite(theta: &mut Vec<f64>, field: &str, values: &[f64]) -> Result<(), PolicyError> {
    if let Some(&value) = values.iter().find(|v| !v.is_finite()) {
        return Err(PolicyError::NonFinite {
            field: field.to_string(),
            value,
        });
    }
    theta.extend_from_slice(values);
    Ok(())
}

fn describe(actions: &ActionSpace) -> String {
    match actions {
        ActionSpace::Discrete(n) => format!("{n} discrete actions"),
        ActionSpace::Continuous { low, .. } => format!("{} continuous actions", low.len()),
    }
}

/// `output = W·input + b` from a layer's parameters (rows of W, then b).
#[inline(always)]
fn dense<L: Lane>(layer: &[f64], input: &[L], output: &mut [L]) {
    let n = input.len();
    let (weights, bias) = layer.split_at(output.len() * n);
    for (j, out) in output.iter_mut().enumerate() {
        let mut sum = L::splat(0.0);
        for (&w, &x) in weights[j * n..(j + 1) * n].iter().zip(input) {
            sum = sum + L::splat(w) * x;
        }
        *out = sum + L::splat(bias[j]);
    }
}

/// The power of two nearest `x` in ratio (1 for anything but a positive finite x).
fn power_of_two(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    2f64.powi(x.log2().round().clamp(-1000.0, 1000.0) as i32)
}

/// σ(z) = 1 / (1 + e⁻ᶻ).
#[inline(always)]
pub fn logistic<L: Lane>(z: L) -> L {
    L::splat(1.0) / (L::splat(1.0) + math::exp(-z))
}

/// The largest value and its index (as a number), the first one on ties.
#[inline(always)]
fn argmax<L: Lane>(values: &[L]) -> (L, L) {
    let mut best = values[0];
    let mut index = L::splat(0.0);
    for (i, &v) in values.iter().enumerate().skip(1) {
        let better = v.gt(best);
        best = L::select(better, v, best);
        index = L::select(better, L::splat(i as f64), index);
    }
    (index, best)
}

/// Writes `softmax(z)` into `probabilities`, computed stably (shifted by the maximum).
pub fn softmax(z: &[f64], probabilities: &mut [f64]) {
    let max = argmax(z).1;
    let mut total = 0.0;
    for (p, &v) in probabilities.iter_mut().zip(z) {
        *p = math::exp(v - max);
        total += *p;
    }
    for p in probabilities.iter_mut() {
        *p /= total;
    }
}

/// The first action whose cumulative weight exceeds `u` times the total weight.
#[inline(always)]
fn sample_softmax<L: Lane>(z: &[L], u: L) -> L {
    let max = argmax(z).1;
    let mut total = L::splat(0.0);
    for &v in z {
        total = total + math::exp(v - max);
    }
    let threshold = u * total;
    let mut cumulative = L::splat(0.0);
    let mut chosen = L::splat((z.len() - 1) as f64);
    let mut found = L::Mask::splat(false);
    for (i, &v) in z.iter().enumerate() {
        cumulative = cumulative + math::exp(v - max);
        let first = threshold.lt(cumulative) & !found;
        chosen = L::select(first, L::splat(i as f64), chosen);
        found = found | first;
    }
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;

    fn continuous(dim: usize) -> ActionSpace {
        ActionSpace::Continuous {
            low: vec![-2.0; dim],
            high: vec![2.0; dim],
        }
    }

    #[test]
    fn parameter_counts_follow_the_layout() {
        let linear = PolicyClass::new(PolicyKind::Linear, 4, ActionSpace::Discrete(2), true);
        assert_eq!(linear.unwrap().param_count(), 5);
        let gain = PolicyClass::new(PolicyKind::Linear, 2, continuous(1), false).unwrap();
        assert_eq!(gain.param_count(), 2);
        let softmax = PolicyClass::new(PolicyKind::Softmax, 6, ActionSpace::Discrete(3), true);
        assert_eq!(softmax.unwrap().param_count(), 21);
        let gaussian = PolicyClass::new(PolicyKind::Gaussian, 3, continuous(2), true).unwrap();
        assert_eq!(gaussian.param_count(), 2 * 3 + 2 + 2);
    }

    #[test]
    fn an_mlp_computes_its_layers_and_round_trips_through_its_file() {
        let mlp = PolicyClass::new(PolicyKind::Mlp, 2, continuous(1), false)
            .and_then(|c| c.with_hidden(&[2]))
            .unwrap();
        // (2·2 + 2) + (1·2 + 1) parameters, every layer with offsets.
        assert_eq!(mlp.param_count(), 9);
        let theta = [1.0, 0.0, 0.0, 1.0, 0.5, -0.5, 2.0, -1.0, 0.25];
        let mut z = vec![0.0; mlp.scratch_len()];
        let x = [0.3, 0.2];
        mlp.outputs(&theta, &x, &mut z);
        // Against libm's tanh: ours is within a few ulps of it.
        let expected = 2.0 * (0.3f64 + 0.5).tanh() - (0.2f64 - 0.5).tanh() + 0.25;
        assert!(
            (z[0] - expected).abs() <= 4.0 * f64::EPSILON * expected,
            "{}",
            z[0]
        );
        let file = mlp.to_file(&theta, "pendulum");
        assert_eq!(file.hidden, Some(vec![2]));
        assert_eq!(mlp.params_from_file(&file).unwrap(), theta);
        let mut bad = file.clone();
        bad.layers.as_mut().unwrap()[1].bias.push(1.0);
        assert!(matches!(
            mlp.params_from_file(&bad),
            Err(PolicyError::WrongLength { field, .. }) if field == "layers[1].bias"
        ));
        let no_layers = PolicyClass::new(PolicyKind::Mlp, 2, continuous(1), false).unwrap();
        assert!(no_layers.with_hidden(&[]).is_err());
        let linear = PolicyClass::new(PolicyKind::Linear, 2, continuous(1), false).unwrap();
        assert!(linear.with_hidden(&[4]).is_err());
        // Seeded hidden weights, a zero output layer; the same for the same seed.
        let start = mlp.initial_params(3, &[1.0, 1.0]);
        assert_eq!(start, mlp.initial_params(3, &[1.0, 1.0]));
        assert_ne!(start, mlp.initial_params(4, &[1.0, 1.0]));
        assert!(start[..4].iter().all(|w| *w != 0.0 && w.abs() <= 1.0));
        assert!(start[4..].iter().all(|w| *w == 0.0));
    }

    #[test]
    fn an_mlp_on_three_actions_chooses_among_its_outputs_not_its_hidden_layer() {
        let mlp = PolicyClass::new(PolicyKind::Mlp, 1, ActionSpace::Discrete(3), false)
            .and_then(|c| c.with_hidden(&[4]))
            .unwrap();
        // Hidden units tanh(1), output layer zero: every output is 0, so action 0.
        let mut theta = vec![0.0; mlp.param_count()];
        theta[..4].fill(1.0);
        let mut z = vec![0.0; mlp.scratch_len()];
        let mut a = [0.0];
        mlp.act(&theta, &[1.0], &[], &mut z, &mut a);
        assert_eq!(a[0], 0.0);
    }

    #[test]
    fn kinds_that_do_not_fit_are_refused() {
        let err = PolicyClass::new(PolicyKind::Logistic, 3, continuous(1), true).unwrap_err();
        assert_eq!(
            err.to_string(),
            "a logistic policy cannot drive 1 continuous actions"
        );
        assert!(PolicyClass::new(PolicyKind::Gaussian, 4, ActionSpace::Discrete(2), true).is_err());
        assert!(PolicyClass::new(PolicyKind::Logistic, 4, ActionSpace::Discrete(3), true).is_err());
    }

    #[test]
    fn linear_actions_map_as_the_contract_says() {
        let mut z = [0.0; 3];
        let mut a = [0.0];
        let two = PolicyClass::new(PolicyKind::Linear, 2, ActionSpace::Discrete(2), true).unwrap();
        two.act(&[1.0, -1.0, 0.5], &[0.2, 0.9], &[], &mut z, &mut a);
        assert_eq!(a[0], 0.0, "0.2 − 0.9 + 0.5 < 0 picks action 0");
        two.act(&[1.0, -1.0, 0.0], &[0.0, 0.0], &[], &mut z, &mut a);
        assert_eq!(a[0], 0.0, "exactly 0 is not > 0");
        let three = PolicyClass::new(PolicyKind::Linear, 1, ActionSpace::Discrete(3), false);
        three
            .unwrap()
            .act(&[1.0, 3.0, 3.0], &[1.0], &[], &mut z, &mut a);
        assert_eq!(a[0], 1.0, "argmax takes the first of equal outputs");
        let clip = PolicyClass::new(PolicyKind::Linear, 1, continuous(1), true).unwrap();
        clip.act(&[10.0, 1.0], &[1.0], &[], &mut z[..1], &mut a);
        assert_eq!(a[0], 2.0);
    }

    #[test]
    fn stochastic_actions_follow_their_draws() {
        let mut z = [0.0; 3];
        let mut a = [0.0];
        let logistic = PolicyClass::new(PolicyKind::Logistic, 1, ActionSpace::Discrete(2), false);
        let logistic = logistic.unwrap();
        // z = 0: probability ½ of action 1.
        logistic.act(&[0.0], &[1.0], &[0.49], &mut z[..1], &mut a);
        assert_eq!(a[0], 1.0);
        logistic.act(&[0.0], &[1.0], &[0.51], &mut z[..1], &mut a);
        assert_eq!(a[0], 0.0);
        // Equal logits over three actions: thirds of [0, 1).
        let softmax = PolicyClass::new(PolicyKind::Softmax, 1, ActionSpace::Discrete(3), false);
        let softmax = softmax.unwrap();
        for (u, expected) in [(0.1, 0.0), (0.5, 1.0), (0.9, 2.0)] {
            softmax.act(&[0.0, 0.0, 0.0], &[1.0], &[u], &mut z, &mut a);
            assert_eq!(a[0], expected, "u = {u}");
        }
        let gaussian = PolicyClass::new(PolicyKind::Gaussian, 1, continuous(1), false).unwrap();
        // μ = 0.5, σ = e^0 = 1, ε = 0.25.
        gaussian.act(&[0.5, 0.0], &[1.0], &[0.25], &mut z[..1], &mut a);
        assert_eq!(a[0], 0.75);
    }

    /// Central differences of `log π(a | x)` in θ, to check the analytic score.
    fn numeric_score(class: &PolicyClass, theta: &[f64], x: &[f64], a: &[f64]) -> Vec<f64> {
        let log_prob = |theta: &[f64]| {
            let mut z = vec![0.0; class.output_dim()];
            class.outputs(theta, x, &mut z);
            match class.kind() {
                PolicyKind::Logistic => {
                    let p = logistic(z[0]);
                    if a[0] == 1.0 { p.ln() } else { (1.0 - p).ln() }
                }
                PolicyKind::Softmax => {
                    let mut p = vec![0.0; z.len()];
                    softmax(&z, &mut p);
                    p[a[0] as usize].ln()
                }
                _ => {
                    // The density of the raw sample z + s ε held fixed.
                    let k = z.len();
                    let log_std = &theta[theta.len() - k..];
                    (0..k)
                        .map(|j| {
                            let raw = a[j];
                            let s = log_std[j].exp();
                            -((raw - z[j]) / s).powi(2) / 2.0 - log_std[j]
                        })
                        .sum()
                }
            }
        };
        (0..theta.len())
            .map(|i| {
                let h = 1e-6;
                let mut plus = theta.to_vec();
                let mut minus = theta.to_vec();
                plus[i] += h;
                minus[i] -= h;
                (log_prob(&plus) - log_prob(&minus)) / (2.0 * h)
            })
            .collect()
    }

    #[test]
    fn score_functions_match_numeric_derivatives() {
        let x = [0.3, -1.2];
        let cases = [
            (
                PolicyKind::Logistic,
                ActionSpace::Discrete(2),
                vec![0.4, -0.2, 0.1],
                vec![0.7],
                vec![1.0],
            ),
            (
                PolicyKind::Softmax,
                ActionSpace::Discrete(3),
                vec![0.4, -0.2, 0.1, 0.3, -0.5, 0.2, 0.0, 0.1, -0.1],
                vec![0.5],
                vec![1.0],
            ),
        ];
        for (kind, space, theta, noise, action) in cases {
            let class = PolicyClass::new(kind, 2, space, true).unwrap();
            let mut z = vec![0.0; class.output_dim()];
            class.outputs(&theta, &x, &mut z);
            let step = StepView {
                observation: &x,
                outputs: &z,
                policy_noise: &noise,
                action: &action,
            };
            let mut analytic = vec![0.0; theta.len()];
            class.add_log_prob_gradient(&theta, &step, &mut analytic);
            let numeric = numeric_score(&class, &theta, &x, &action);
            for (a, n) in analytic.iter().zip(&numeric) {
                assert!((a - n).abs() < 1e-6, "{kind}: {analytic:?} vs {numeric:?}");
            }
        }
        // Gaussian: the raw sample μ + sε, with ε = 0.8, scored at fixed raw sample.
        let class = PolicyClass::new(PolicyKind::Gaussian, 2, continuous(1), true).unwrap();
        let theta = vec![0.4, -0.2, 0.1, -0.3];
        let mut z = vec![0.0];
        class.outputs(&theta, &x, &mut z);
        let epsilon = 0.8;
        let raw = z[0] + theta[3].exp() * epsilon;
        let step = StepView {
            observation: &x,
            outputs: &z,
            policy_noise: &[epsilon],
            action: &[raw],
        };
        let mut analytic = vec![0.0; 4];
        class.add_log_prob_gradient(&theta, &step, &mut analytic);
        let numeric = numeric_score(&class, &theta, &x, &[raw]);
        for (a, n) in analytic.iter().zip(&numeric) {
            assert!(
                (a - n).abs() < 1e-6,
                "gaussian: {analytic:?} vs {numeric:?}"
            );
        }
    }

    #[test]
    fn files_round_trip_and_bad_files_name_the_field() {
        let class = PolicyClass::new(PolicyKind::Gaussian, 2, continuous(2), true).unwrap();
        let theta: Vec<f64> = (0..class.param_count()).map(|i| i as f64 * 0.1).collect();
        let file = class.to_file(&theta, "pendulum");
        assert_eq!(class.params_from_file(&file).unwrap(), theta);

        let mut short = file.clone();
        short.weights[1].pop();
        let err = class.params_from_file(&short).unwrap_err();
        assert_eq!(
            err.to_string(),
            "field `weights[1]` has length 1, expected 2"
        );

        let mut nan = file.clone();
        nan.bias = Some(vec![0.0, f64::NAN]);
        let err = class.params_from_file(&nan).unwrap_err();
        assert_eq!(
            err.to_string(),
            "field `bias` holds the non-finite number NaN"
        );

        let mut no_std = file;
        no_std.log_std = None;
        let err = class.params_from_file(&no_std).unwrap_err();
        assert_eq!(
            err.to_string(),
            "a gaussian policy needs the field `log_std`"
        );
    }
}
