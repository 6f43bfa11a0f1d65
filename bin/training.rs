//! What `train` and `compare` share: building optimizers from flags, the PEGASUS run
//! (with history and checkpoints), REINFORCE's episode loop, and the final report.

use std::cell::Cell;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use pegasus_core::{
    ActionSpace, EvalError, Evaluator, Fault, PolicyClass, PolicyKind, ScenarioSet, Task,
};
use pegasus_optim::{
    AnyOptimizer, Ars, ArsConfig, CmaEs, CmaEsConfig, FiniteDifference, FiniteDifferenceConfig,
    InputStatistics, LinearShape, NelderMead, NelderMeadConfig, Progress, RandomSearch,
    RandomSearchConfig, Reinforce, ReinforceConfig, RunState, Scheme, Spsa, SpsaConfig, Stop,
};
use serde_json::json;

use crate::args::{OptimizerName, SearchArgs};

/// The name of an optimizer on the command line (clap's value name).
pub fn name(optimizer: OptimizerName) -> String {
    clap::ValueEnum::to_possible_value(&optimizer)
        .map(|value| value.get_name().to_string())
        .unwrap_or_default()
}

fn positive(flag: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        bail!("{flag} must be a positive number, not {value}")
    }
}

/// The PEGASUS optimizer of the flags, from `start`, with its stream seeded by `seed`.
pub fn optimizer(
    which: OptimizerName,
    search: &SearchArgs,
    start: Vec<f64>,
    class: &PolicyClass,
    budget: usize,
    seed: u64,
) -> Result<AnyOptimizer> {
    let step = positive("--step", search.step)?;
    Ok(match which {
        OptimizerName::Fd => AnyOptimizer::Fd(FiniteDifference::new(
            start,
            FiniteDifferenceConfig {
                scheme: if search.fd_forward {
                    Scheme::Forward
                } else {
                    Scheme::Central
                },
                rel_step: positive("--fd-step", search.fd_step)?,
                initial_step: step,
                quasi_newton: !search.fd_steepest,
                ..FiniteDifferenceConfig::default()
            },
        )),
        OptimizerName::NelderMead => AnyOptimizer::NelderMead(NelderMead::new(
            start,
            NelderMeadConfig {
                initial_step: step,
                adaptive: search.nm_adaptive,
                restarts: search.nm_restarts,
                ..NelderMeadConfig::default()
            },
        )),
        OptimizerName::Cmaes => AnyOptimizer::Cmaes(CmaEs::new(
            start,
            CmaEsConfig {
                sigma: step,
                population: search.cmaes_population,
                seed,
                ..CmaEsConfig::default()
            },
        )),
        OptimizerName::Ars => {
            let normalize = search.ars_v2.then(|| LinearShape {
                inputs: class.input_dim(),
                outputs: class.output_dim(),
                bias: class.has_bias(),
            });
            if search.ars_top == 0 || search.ars_top > search.ars_directions {
                bail!(
                    "--ars-top must lie in 1..={} (--ars-directions), not {}",
                    search.ars_directions,
                    search.ars_top
                );
            }
            AnyOptimizer::Ars(Ars::new(
                start,
                ArsConfig {
                    step_size: positive(
                        "--ars-step-size",
                        search.ars_step_size.unwrap_or(step / 2.0),
                    )?,
                    exploration: step,
                    directions: search.ars_directions,
                    top: search.ars_top,
                    normalize,
                    seed,
                },
            ))
        }
        OptimizerName::Spsa => AnyOptimizer::Spsa(Spsa::new(
            start,
            SpsaConfig {
                perturbation: step,
                initial_step: positive(
                    "--spsa-initial-step",
                    search.spsa_initial_step.unwrap_or(step),
                )?,
                // Spall: about a tenth of the iterations (two evaluations each).
                stability: (budget as f64 / 20.0).max(1.0),
                seed,
                ..SpsaConfig::default()
            },
        )),
        OptimizerName::RandomSearch => AnyOptimizer::RandomSearch(RandomSearch::new(
            start,
            RandomSearchConfig {
                sigma: step,
                seed,
                ..RandomSearchConfig::default()
            },
        )),
        OptimizerName::Reinforce => bail!("reinforce is not a PEGASUS optimizer"),
    })
}

/// What a training run produced.
pub struct Trained {
    /// The best parameters found, for `class`.
    pub theta: Vec<f64>,
    /// Their policy class (the deterministic mean policy for reinforce).
    pub class: PolicyClass,
    /// Objective evaluations (reinforce: episodes).
    pub evaluations: usize,
    /// Rollouts spent.
    pub rollouts: usize,
    /// Batches (reinforce: updates).
    pub iterations: usize,
    /// Why it ended.
    pub stop: String,
    /// Wall time.
    pub seconds: f64,
    /// Candidates with a non-finite payoff.
    pub faulted: usize,
    /// V̂ of `theta` as the run evaluated it (PEGASUS runs; reinforce never does).
    pub best_value: Option<f64>,
}

/// A checkpoint: enough to continue a PEGASUS run, and what it was started with.
#[derive(serde::Serialize, serde::Deserialize)]
struct Checkpoint {
    run: serde_json::Value,
    optimizer: AnyOptimizer,
    state: RunState,
    faulted: usize,
}

/// What identifies a run, to refuse resuming a checkpoint with other arguments.
pub fn run_identity(
    task: &Task,
    training: &ScenarioSet,
    optimizer: OptimizerName,
    budget: usize,
) -> serde_json::Value {
    let horizon = task.horizon();
    json!({
        "env": task.simulator().id(),
        "policy_kind": task.policy().kind(),
        "bias": task.policy().has_bias(),
        "scenarios": training.count,
        "seed": training.seed,
        "horizon": horizon.steps,
        "discount": horizon.discount,
        "optimizer": name(optimizer),
        "budget": budget,
    })
}

/// Writes `contents` to `path` through a temporary file and a rename, so a run killed
/// mid-write leaves the previous checkpoint intact.
fn write_atomically(path: &Path, contents: &str) -> Result<()> {
    let temporary = path.with_extension("json.partial");
    std::fs::write(&temporary, contents)
        .with_context(|| format!("cannot write {}", temporary.display()))?;
    std::fs::rename(&temporary, path).with_context(|| format!("cannot replace {}", path.display()))
}

/// Where a PEGASUS run logs to and checkpoints in.
pub struct RunFiles<'a> {
    /// One JSON line per batch.
    pub history: &'a mut dyn Write,
    /// checkpoint.json, rewritten after every batch (with what identifies the run).
    pub checkpoint: Option<(&'a Path, serde_json::Value)>,
    /// A line per batch on stderr.
    pub progress: bool,
}

/// Loads a checkpoint written for `identity`.
pub fn load_checkpoint(
    path: &Path,
    identity: &serde_json::Value,
) -> Result<(AnyOptimizer, RunState, usize)> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("--resume: cannot read {}", path.display()))?;
    let checkpoint: Checkpoint = serde_json::from_str(&text)
        .with_context(|| format!("--resume: {} is malformed", path.display()))?;
    if &checkpoint.run != identity {
        let differing: Vec<String> = identity
            .as_object()
            .into_iter()
            .flatten()
            .filter(|(k, v)| checkpoint.run.get(k.as_str()) != Some(v))
            .map(|(k, v)| {
                format!(
                    "{k} {v} (checkpoint: {})",
                    checkpoint.run.get(k.as_str()).unwrap_or(&json!(null))
                )
            })
            .collect();
        bail!(
            "--resume: {} belongs to another run: {}",
            path.display(),
            differing.join(", ")
        );
    }
    Ok((checkpoint.optimizer, checkpoint.state, checkpoint.faulted))
}

/// Runs a PEGASUS optimizer on the training scenarios through `evaluator`.
pub fn pegasus(
    evaluator: &mut dyn Evaluator,
    training: &ScenarioSet,
    mut optimizer: AnyOptimizer,
    mut state: RunState,
    faulted: usize,
    budget: usize,
    files: RunFiles<'_>,
) -> Result<Trained> {
    let started = Instant::now();
    let task = evaluator.task().clone();
    let class = task.policy().clone();
    // Counted by the evaluation, saved by the checkpoint.
    let faulted = Cell::new(faulted);
    let first_fault: Cell<Option<Fault>> = Cell::new(None);
    let mut io_error: Option<anyhow::Error> = None;
    let RunFiles {
        history,
        checkpoint,
        progress,
    } = files;
    let stop = {
        let mut evaluate = |thetas: &[f64]| -> Result<Vec<f64>, EvalError> {
            let evaluation = evaluator.evaluate(training, thetas)?;
            faulted.set(faulted.get() + evaluation.faults().len());
            if first_fault.get().is_none() {
                first_fault.set(evaluation.faults().first().copied());
            }
            Ok(evaluation.values_or(f64::NEG_INFINITY))
        };
        // ARS V2: statistics of the observations the policy visits, in process.
        let mut inputs = |theta: &[f64]| -> Result<InputStatistics, EvalError> {
            Ok(input_statistics(&task, training, theta))
        };
        let mut observe = |p: &Progress, state: &RunState, optimizer: &AnyOptimizer| {
            let finite = |x: f64| {
                if x.is_finite() {
                    json!(x)
                } else {
                    serde_json::Value::Null
                }
            };
            let line = json!({
                "iteration": p.iteration,
                "evaluations": p.evaluations,
                "batch_best": finite(p.batch_best),
                "best": finite(p.best_value),
                "seconds": started.elapsed().as_secs_f64(),
                "note": p.note,
            });
            if let Err(e) = writeln!(history, "{line}").and_then(|_| history.flush()) {
                io_error.get_or_insert(e.into());
            }
            if let Some((path, run)) = &checkpoint {
                let saved = Checkpoint {
                    run: run.clone(),
                    optimizer: optimizer.clone(),
                    state: state.clone(),
                    faulted: faulted.get(),
                };
                let written = serde_json::to_string(&saved)
                    .map_err(anyhow::Error::from)
                    .and_then(|text| write_atomically(path, &text));
                if let Err(e) = written {
                    io_error.get_or_insert(e);
                }
            }
            if progress {
                eprintln!(
                    "batch {:>4}  evaluations {:>7}  best {:<24}  {}",
                    p.iteration, p.evaluations, p.best_value, p.note
                );
            }
        };
        pegasus_optim::run(
            &mut optimizer,
            &mut state,
            &mut evaluate,
            Some(&mut inputs),
            budget,
            &mut observe,
        )?
    };
    if let Some(e) = io_error {
        return Err(e);
    }
    if state.iterations == 0 {
        bail!("--budget {budget} is smaller than the optimizer's first batch");
    }
    let (faulted, first_fault) = (faulted.get(), first_fault.get());
    if !state.best_value.is_finite() {
        let fault = first_fault.map_or(String::new(), |f| format!(" (first: {f})"));
        bail!("every candidate had a non-finite payoff{fault}");
    }
    if let Some(fault) = first_fault {
        eprintln!(
            "warning: {faulted} candidates had non-finite payoffs and were ranked last (first: {fault})"
        );
    }
    Ok(Trained {
        theta: state.best,
        class,
        evaluations: state.evaluations,
        rollouts: state.evaluations * training.count,
        iterations: state.iterations,
        stop: match stop {
            Stop::Budget => "evaluation budget reached".to_string(),
            Stop::Converged(reason) => reason,
        },
        seconds: started.elapsed().as_secs_f64(),
        faulted,
        best_value: Some(state.best_value),
    })
}

/// Count, sum and sum of squares of the observations θ visits on `scenarios`.
pub fn input_statistics(task: &Task, scenarios: &ScenarioSet, theta: &[f64]) -> InputStatistics {
    let n = task.policy().input_dim();
    let mut statistics = InputStatistics {
        count: 0.0,
        sum: vec![0.0; n],
        sum_squares: vec![0.0; n],
    };
    task.episodes(
        scenarios,
        theta,
        0..scenarios.count,
        &mut |_, step| {
            statistics.count += 1.0;
            for (i, x) in step.observation.iter().enumerate() {
                statistics.sum[i] += x;
                statistics.sum_squares[i] += x * x;
            }
        },
        &mut |_, _| {},
    );
    statistics
}

/// The stochastic policy class REINFORCE trains for actions like `linear`'s.
pub fn stochastic_class(linear: &PolicyClass) -> Result<PolicyClass> {
    let kind = match linear.action_space() {
        ActionSpace::Discrete(2) => PolicyKind::Logistic,
        ActionSpace::Discrete(_) => PolicyKind::Softmax,
        ActionSpace::Continuous { .. } => PolicyKind::Gaussian,
    };
    Ok(PolicyClass::new(
        kind,
        linear.input_dim(),
        linear.action_space().clone(),
        linear.has_bias(),
    )?)
}

/// REINFORCE on fresh random numbers for every episode, `budget` episodes in all; the
/// result is the deterministic mean policy (`linear`, the stochastic policy without its
/// noise), to be reported like every other optimizer's.
pub fn reinforce(
    linear_task: &Task,
    start: &[f64],
    search: &SearchArgs,
    budget: usize,
    seed: u64,
    history: &mut dyn Write,
    progress: bool,
) -> Result<Trained> {
    let started = Instant::now();
    let linear = linear_task.policy().clone();
    let stochastic = stochastic_class(&linear)?;
    let task = linear_task.with_policy(stochastic.clone())?;
    let mut theta0 = start.to_vec();
    if stochastic.kind() == PolicyKind::Gaussian {
        let log_std = positive("--reinforce-std", search.reinforce_std)?.ln();
        theta0.extend(std::iter::repeat_n(log_std, stochastic.output_dim()));
    }
    let config = ReinforceConfig {
        learning_rate: positive("--learning-rate", search.learning_rate)?,
        batch: search.reinforce_batch,
    };
    let batch = config.batch;
    let mut learner = Reinforce::new(theta0, config);
    // Fresh numbers: a key of their own, a new scenario index for every episode.
    let fresh = ScenarioSet::training(seed ^ 0x7265_696e_666f_7263, budget.max(1));
    let mut episodes = 0;
    let mut updates = 0;
    while episodes + batch <= budget {
        let range = episodes..episodes + batch;
        let mut returns = vec![0.0; batch];
        let mut scores = vec![vec![0.0; stochastic.param_count()]; batch];
        let theta = learner.theta().to_vec();
        task.episodes(
            &fresh,
            &theta,
            range.clone(),
            &mut |j, step| {
                stochastic.add_log_prob_gradient(&theta, step, &mut scores[j - range.start])
            },
            &mut |j, episode| returns[j - range.start] = episode.payoff,
        );
        if returns.iter().any(|r| !r.is_finite()) {
            bail!("reinforce: an episode returned a non-finite payoff");
        }
        let update = learner.update(&returns, &scores);
        episodes += batch;
        updates += 1;
        let line = json!({
            "iteration": updates,
            "episodes": episodes,
            "mean_return": update.mean_return,
            "gradient_norm": update.gradient_norm,
            "seconds": started.elapsed().as_secs_f64(),
        });
        writeln!(history, "{line}")?;
        if progress {
            eprintln!(
                "update {updates:>5}  episodes {episodes:>7}  mean return {:<24}",
                update.mean_return
            );
        }
    }
    if updates == 0 {
        bail!("--budget {budget} episodes is smaller than one batch of {batch}");
    }
    Ok(Trained {
        theta: learner.theta()[..linear.param_count()].to_vec(),
        class: linear,
        evaluations: episodes,
        rollouts: episodes,
        iterations: updates,
        stop: "episode budget reached".into(),
        seconds: started.elapsed().as_secs_f64(),
        faulted: 0,
        best_value: None,
    })
}

/// V̂ with standard errors on the training and held-out scenarios.
pub struct Report {
    /// On the training scenarios.
    pub objective: f64,
    /// Its standard error.
    pub standard_error: Option<f64>,
    /// On the held-out scenarios.
    pub heldout_objective: f64,
    /// Its standard error.
    pub heldout_standard_error: Option<f64>,
}

/// Evaluates the trained policy on both scenario sets.
pub fn report(
    evaluator: &mut dyn Evaluator,
    training: &ScenarioSet,
    heldout: &ScenarioSet,
    theta: &[f64],
) -> Result<Report> {
    let on_training = evaluator.evaluate(training, theta)?;
    let objective = on_training.values().map_err(|f| anyhow!("{f}"))?[0];
    let on_heldout = evaluator.evaluate(heldout, theta)?;
    let heldout_objective = on_heldout
        .values()
        .map_err(|f| anyhow!("held-out evaluation: {f}"))?[0];
    Ok(Report {
        objective,
        standard_error: on_training.standard_error(0),
        heldout_objective,
        heldout_standard_error: on_heldout.standard_error(0),
    })
}
