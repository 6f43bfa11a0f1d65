//! `pegasus train`: optimize a policy on fixed scenarios, then report it on held-out ones.

use std::fs::OpenOptions;
use std::io::BufWriter;

use anyhow::{Context, Result, bail};
use pegasus_core::{PolicyKind, ScenarioSet};
use pegasus_optim::RunState;
use serde_json::json;

use crate::args::{OptimizerName, TrainArgs};
use crate::setup;
use crate::training::{self, RunFiles};

pub fn train(args: &TrainArgs) -> Result<()> {
    let objective_args = &args.objective;
    let env = setup::environment(&objective_args.env)?;
    let env_id = env.simulator().id();
    let bias = setup::bias_choice(args.bias, args.no_bias);
    let (class, start) = match &args.init {
        Some(path) => setup::policy_from_file(path, env.as_ref())?,
        None => {
            let class = setup::policy_class(env.as_ref(), args.policy_kind, bias)?;
            let zeros = vec![0.0; class.param_count()];
            (class, zeros)
        }
    };
    if args.optimizer == OptimizerName::Reinforce && class.kind() != PolicyKind::Linear {
        bail!(
            "reinforce trains the stochastic class for the actions itself: start it from a linear policy"
        );
    }
    let task = setup::task(objective_args, env, class.clone())?;
    let training_set = setup::training_scenarios(objective_args);
    let heldout = ScenarioSet::heldout(objective_args.seed, args.heldout_scenarios);

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create --out {}", args.out.display()))?;
    let history_path = args.out.join("history.jsonl");
    let history_file = OpenOptions::new()
        .create(true)
        .write(true)
        .append(args.resume)
        .truncate(!args.resume)
        .open(&history_path)
        .with_context(|| format!("cannot write {}", history_path.display()))?;
    let mut history = BufWriter::new(history_file);
    let mut evaluator = setup::evaluator(objective_args, task.clone())?;
    let backend = evaluator.backend();

    let trained = match args.optimizer {
        OptimizerName::Reinforce => {
            if args.resume {
                bail!("--resume: reinforce runs keep no checkpoint");
            }
            training::reinforce(
                &task,
                &start,
                &args.search,
                args.budget,
                objective_args.seed,
                &mut history,
                args.progress,
            )?
        }
        which => {
            let identity = training::run_identity(&task, &training_set, which, args.budget);
            let checkpoint = args.out.join("checkpoint.json");
            let (optimizer, state, faulted) = if args.resume {
                training::load_checkpoint(&checkpoint, &identity)?
            } else {
                let optimizer = training::optimizer(
                    which,
                    &args.search,
                    start,
                    &class,
                    args.budget,
                    objective_args.seed,
                )?;
                (optimizer, RunState::new(), 0)
            };
            let files = RunFiles {
                history: &mut history,
                checkpoint: Some((&checkpoint, identity)),
                progress: args.progress,
            };
            training::pegasus(
                evaluator.as_mut(),
                &training_set,
                optimizer,
                state,
                faulted,
                args.budget,
                files,
            )?
        }
    };

    let report = training::report(evaluator.as_mut(), &training_set, &heldout, &trained.theta)?;
    if let Some(value) = trained.best_value
        && value.to_bits() != report.objective.to_bits()
    {
        bail!(
            "internal error: the objective is not deterministic ({value} then {})",
            report.objective
        );
    }
    let policy_path = args.out.join("policy.json");
    let policy = trained.class.to_file(&trained.theta, env_id);
    std::fs::write(&policy_path, serde_json::to_string_pretty(&policy)? + "\n")
        .with_context(|| format!("cannot write {}", policy_path.display()))?;

    let summary = json!({
        "objective": report.objective,
        "standard_error": report.standard_error,
        "heldout_objective": report.heldout_objective,
        "heldout_standard_error": report.heldout_standard_error,
        "heldout_scenarios": heldout.count,
        "scenarios": training_set.count,
        "seed": training_set.seed,
        "env": env_id,
        "policy_kind": trained.class.kind(),
        "optimizer": training::name(args.optimizer),
        "evaluations": trained.evaluations,
        "iterations": trained.iterations,
        "rollouts": trained.rollouts,
        "stop": trained.stop,
        "faulted_candidates": trained.faulted,
        "seconds": trained.seconds,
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
            "{} on {env_id}: V̂ = {}{} on {training_set}, {}{} on {heldout}",
            training::name(args.optimizer),
            report.objective,
            se(report.standard_error),
            report.heldout_objective,
            se(report.heldout_standard_error),
        );
        println!(
            "{} evaluations in {} batches ({} rollouts), {:.2} s ({}); policy in {}",
            trained.evaluations,
            trained.iterations,
            trained.rollouts,
            trained.seconds,
            trained.stop,
            policy_path.display()
        );
    }
    Ok(())
}
