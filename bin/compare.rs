//! `pegasus compare`: several optimizers, one environment, one rollout budget.

use std::time::Instant;

use anyhow::{Result, bail};
use pegasus_core::ScenarioSet;
use pegasus_optim::RunState;
use serde_json::json;

use crate::args::{CompareArgs, OptimizerName, PolicyKindArg};
use crate::setup;
use crate::training::{self, RunFiles};

pub fn compare(args: &CompareArgs) -> Result<()> {
    let objective_args = &args.objective;
    let env = setup::environment(&objective_args.env)?;
    let env_id = env.simulator().id();
    let bias = setup::bias_choice(args.bias, args.no_bias);
    let class = setup::policy_class(env.as_ref(), PolicyKindArg::Linear, bias)?;
    let task = setup::task(objective_args, env, class.clone())?;
    let training_set = setup::training_scenarios(objective_args);
    let heldout = ScenarioSet::heldout(objective_args.seed, args.heldout_scenarios);
    let m = training_set.count;
    if args.rollouts < m
        && args
            .optimizers
            .iter()
            .any(|o| *o != OptimizerName::Reinforce)
    {
        bail!(
            "--rollouts {} is less than one evaluation ({m} scenarios)",
            args.rollouts
        );
    }
    let mut evaluator = setup::evaluator(objective_args, task.clone())?;
    let start = vec![0.0; class.param_count()];

    let mut rows = Vec::new();
    for &which in &args.optimizers {
        let started = Instant::now();
        let mut sink = std::io::sink();
        let trained = if which == OptimizerName::Reinforce {
            training::reinforce(
                &task,
                &start,
                &args.search,
                args.rollouts,
                objective_args.seed,
                &mut sink,
                false,
            )?
        } else {
            let budget = args.rollouts / m;
            let optimizer = training::optimizer(
                which,
                &args.search,
                start.clone(),
                &class,
                budget,
                objective_args.seed,
            )?;
            let files = RunFiles {
                history: &mut sink,
                checkpoint: None,
                progress: false,
            };
            training::pegasus(
                evaluator.as_mut(),
                &training_set,
                optimizer,
                RunState::new(),
                0,
                budget,
                files,
            )?
        };
        let report = training::report(evaluator.as_mut(), &training_set, &heldout, &trained.theta)?;
        rows.push(json!({
            "optimizer": training::name(which),
            "rollouts": trained.rollouts,
            "evaluations": trained.evaluations,
            "objective": report.objective,
            "heldout_objective": report.heldout_objective,
            "heldout_standard_error": report.heldout_standard_error,
            "seconds": started.elapsed().as_secs_f64(),
            "stop": trained.stop,
            "policy": trained.class.to_file(&trained.theta, env_id),
        }));
    }

    if args.json {
        let report = json!({
            "env": env_id,
            "scenarios": m,
            "seed": objective_args.seed,
            "heldout_scenarios": heldout.count,
            "rollout_budget": args.rollouts,
            "results": rows,
        });
        println!("{report}");
        return Ok(());
    }
    println!(
        "{env_id}: {} rollouts each; PEGASUS optimizers on {m} fixed scenarios (seed {}), reinforce on fresh ones; held out: {} scenarios",
        args.rollouts, objective_args.seed, heldout.count
    );
    // Spelled out: "V̂" is two chars wide to the formatter but one on screen.
    println!("optimizer      rollouts    training V̂   held-out V̂ ± s.e.      seconds");
    for row in &rows {
        let number = |key: &str| row[key].as_f64().unwrap_or(f64::NAN);
        println!(
            "{:<14} {:>8}    {:>9.6}    {:>9.6} ± {:<8.6} {:>8.2}",
            row["optimizer"].as_str().unwrap_or("?"),
            row["rollouts"].as_u64().unwrap_or(0),
            number("objective"),
            number("heldout_objective"),
            number("heldout_standard_error"),
            number("seconds"),
        );
    }
    Ok(())
}
