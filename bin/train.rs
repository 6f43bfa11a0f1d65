//! `pegasus train`: optimize a policy on fixed scenarios, then report it on held-out ones.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use pegasus_core::{Fault, ScenarioSet};
use pegasus_optim::{FiniteDifference, FiniteDifferenceConfig, Optimizer, Scheme};
use serde_json::json;

use crate::args::{OptimizerName, TrainArgs};
use crate::setup;

fn optimizer(args: &TrainArgs, start: Vec<f64>) -> Result<Box<dyn Optimizer>> {
    if !(args.step.is_finite() && args.step > 0.0) {
        bail!("--step must be a positive number, not {}", args.step);
    }
    Ok(match args.optimizer {
        OptimizerName::Fd => {
            if !(args.fd_step.is_finite() && args.fd_step > 0.0) {
                bail!("--fd-step must be a positive number, not {}", args.fd_step);
            }
            let config = FiniteDifferenceConfig {
                scheme: if args.fd_forward {
                    Scheme::Forward
                } else {
                    Scheme::Central
                },
                rel_step: args.fd_step,
                initial_step: args.step,
                quasi_newton: !args.fd_steepest,
                ..FiniteDifferenceConfig::default()
            };
            Box::new(FiniteDifference::new(start, config))
        }
    })
}

pub fn train(args: &TrainArgs) -> Result<()> {
    let objective_args = &args.objective;
    let env = setup::environment(&objective_args.env)?;
    let env_id = env.simulator().id();
    let (class, start) = match &args.init {
        Some(path) => setup::policy_from_file(path, env.as_ref())?,
        None => {
            let bias = match (args.bias, args.no_bias) {
                (true, _) => Some(true),
                (_, true) => Some(false),
                _ => None,
            };
            let class = setup::policy_class(env.as_ref(), args.policy_kind, bias)?;
            let zeros = vec![0.0; class.param_count()];
            (class, zeros)
        }
    };
    let task = setup::task(objective_args, env, class.clone())?;
    let mut evaluator = setup::evaluator(objective_args, task)?;
    let backend = evaluator.backend();
    let training = setup::training_scenarios(objective_args);
    let mut optimizer = optimizer(args, start)?;

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create --out {}", args.out.display()))?;
    let history_path = args.out.join("history.jsonl");
    let mut history = BufWriter::new(
        File::create(&history_path)
            .with_context(|| format!("cannot write {}", history_path.display()))?,
    );

    let started = Instant::now();
    let mut faulted = 0;
    let mut first_fault: Option<Fault> = None;
    let mut history_error = None;
    let outcome = {
        let mut evaluate = |thetas: &[f64]| -> Result<Vec<f64>> {
            let evaluation = evaluator.evaluate(&training, thetas)?;
            faulted += evaluation.faults().len();
            if first_fault.is_none() {
                first_fault = evaluation.faults().first().copied();
            }
            Ok(evaluation.values_or(f64::NEG_INFINITY))
        };
        let mut observe = |p: &pegasus_optim::Progress| {
            let line = json!({
                "iteration": p.iteration,
                "evaluations": p.evaluations,
                "batch_best": finite_or_null(p.batch_best),
                "best": finite_or_null(p.best_value),
                "seconds": started.elapsed().as_secs_f64(),
                "note": p.note,
            });
            if let Err(e) = writeln!(history, "{line}") {
                history_error.get_or_insert(e);
            }
            if args.progress {
                eprintln!(
                    "batch {:>4}  evaluations {:>6}  best {:<24}  {}",
                    p.iteration, p.evaluations, p.best_value, p.note
                );
            }
        };
        pegasus_optim::run(optimizer.as_mut(), &mut evaluate, args.budget, &mut observe)?
    };
    if let Some(e) = history_error {
        return Err(e).with_context(|| format!("cannot write {}", history_path.display()));
    }
    history.flush()?;
    if outcome.iterations == 0 {
        bail!(
            "--budget {} is smaller than the optimizer's first batch",
            args.budget
        );
    }
    if !outcome.best_value.is_finite() {
        let fault = first_fault.map_or(String::new(), |f| format!(" (first: {f})"));
        bail!("every candidate had a non-finite payoff{fault}");
    }
    if let Some(fault) = first_fault {
        eprintln!(
            "warning: {faulted} candidates had non-finite payoffs and were ranked last (first: {fault})"
        );
    }
    let training_seconds = started.elapsed().as_secs_f64();

    // The best policy once more on the training scenarios (for its standard error, and
    // as a check that the objective is deterministic), then on the held-out ones.
    let again = evaluator.evaluate(&training, &outcome.best)?;
    let objective = again.values().map_err(|f| anyhow!("{f}"))?[0];
    if objective.to_bits() != outcome.best_value.to_bits() {
        bail!(
            "internal error: the objective is not deterministic ({} then {objective})",
            outcome.best_value
        );
    }
    let heldout = ScenarioSet::heldout(objective_args.seed, args.heldout_scenarios);
    let heldout_evaluation = evaluator.evaluate(&heldout, &outcome.best)?;
    let heldout_objective = heldout_evaluation
        .values()
        .map_err(|f| anyhow!("held-out evaluation: {f}"))?[0];

    let policy_path = args.out.join("policy.json");
    let policy = class.to_file(&outcome.best, env_id);
    std::fs::write(&policy_path, serde_json::to_string_pretty(&policy)? + "\n")
        .with_context(|| format!("cannot write {}", policy_path.display()))?;

    let summary = json!({
        "objective": objective,
        "standard_error": again.standard_error(0),
        "heldout_objective": heldout_objective,
        "heldout_standard_error": heldout_evaluation.standard_error(0),
        "heldout_scenarios": heldout.count,
        "scenarios": training.count,
        "seed": training.seed,
        "env": env_id,
        "policy_kind": class.kind(),
        "optimizer": optimizer.name(),
        "evaluations": outcome.evaluations,
        "iterations": outcome.iterations,
        "rollouts": outcome.evaluations * training.count,
        "stop": outcome.stop.to_string(),
        "faulted_candidates": faulted,
        "seconds": training_seconds,
        "backend": backend.name,
        "workers": backend.workers,
        "worker_failures": evaluator.failures(),
        "policy": policy_path,
    });
    let summary_path = args.out.join("summary.json");
    std::fs::write(
        &summary_path,
        serde_json::to_string_pretty(&summary)? + "\n",
    )
    .with_context(|| format!("cannot write {}", summary_path.display()))?;

    if args.json {
        println!("{summary}");
    } else {
        let se = |e: Option<f64>| e.map_or(String::new(), |e| format!(" ± {e:.4}"));
        println!(
            "{} on {env_id}: V̂ = {objective}{} on {training}, {heldout_objective}{} on {heldout}",
            optimizer.name(),
            se(again.standard_error(0)),
            se(heldout_evaluation.standard_error(0)),
        );
        println!(
            "{} evaluations in {} batches, {training_seconds:.2} s ({}); policy in {}",
            outcome.evaluations,
            outcome.iterations,
            outcome.stop,
            policy_path.display()
        );
    }
    Ok(())
}

fn finite_or_null(x: f64) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        serde_json::Value::Null
    }
}
