//! `pegasus eval`: V̂ of a policy file on a scenario set.

use std::time::Instant;

use anyhow::{Result, anyhow};
use pegasus_core::{ScenarioSet, Split};
use serde_json::json;

use crate::args::EvalArgs;
use crate::setup;

pub fn eval(args: &EvalArgs) -> Result<()> {
    let objective_args = &args.objective;
    let env = setup::environment(&objective_args.env)?;
    let (class, theta) = setup::policy_from_file(&args.policy, env.as_ref())?;
    let task = setup::task(objective_args, env, class)?;
    let horizon = task.horizon();
    let episode_task = task.clone();
    let mut evaluator = setup::evaluator(objective_args, task)?;
    let backend = evaluator.backend();
    let scenarios = ScenarioSet {
        split: if args.heldout {
            Split::Heldout
        } else {
            Split::Training
        },
        ..setup::training_scenarios(objective_args)
    };

    let started = Instant::now();
    let evaluation = evaluator.evaluate(&scenarios, &theta)?;
    let seconds = started.elapsed().as_secs_f64();
    let objective = evaluation
        .values()
        .map_err(|fault| anyhow!("{fault}: the objective is undefined"))?[0];
    let standard_error = evaluation.standard_error(0);

    if args.json {
        let mut report = json!({
            "objective": objective,
            "standard_error": standard_error,
            "scenarios": scenarios.count,
            "seed": scenarios.seed,
            "split": scenarios.split,
            "env": objective_args.env.env,
            "horizon": horizon.steps,
            "discount": horizon.discount,
            "backend": backend.name,
            "workers": backend.workers,
            "steps": evaluation.steps(),
            "seconds": seconds,
        });
        if args.payoffs {
            report["payoffs"] = json!(evaluation.payoffs(0));
        }
        if args.episodes {
            let mut episodes = Vec::with_capacity(scenarios.count);
            episode_task.episodes(
                &scenarios,
                &theta,
                0..scenarios.count,
                &mut |_, _| {},
                &mut |j, e| {
                    debug_assert_eq!(e.payoff.to_bits(), evaluation.payoffs(0)[j].to_bits());
                    episodes.push(json!({
                        "steps": e.steps,
                        "terminated": e.terminated,
                        "final_reward": e.final_reward,
                    }));
                },
            );
            report["terminated_episodes"] =
                json!(episodes.iter().filter(|e| e["terminated"] == true).count());
            report["episodes"] = json!(episodes);
        }
        println!("{report}");
    } else {
        let error = standard_error.map_or(String::new(), |e| format!(" ± {e}"));
        println!(
            "V̂ = {objective}{error} on {scenarios} ({} backend, {} workers; {} steps in {seconds:.3} s)",
            backend.name,
            backend.workers,
            evaluation.steps()
        );
    }
    Ok(())
}
