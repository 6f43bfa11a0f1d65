//! `pegasus compare`: several optimizers, one environment, one rollout budget.

use anyhow::Result;
use pegasus_core::PolicyKind;
use serde_json::json;

use crate::args::CompareArgs;
use crate::config;

pub fn compare(args: &CompareArgs) -> Result<()> {
    let objective = &args.objective;
    let bias = config::bias_choice(args.bias, args.no_bias);
    let (spec, _) = config::objective(objective, None, PolicyKind::Linear, bias)?;
    let rows = pegasus_session::compare(
        &spec,
        &config::backend(objective)?,
        &args.optimizers,
        &config::hyperparameters(&args.search),
        args.rollouts,
        args.heldout_scenarios,
    )?;
    let (m, seed) = (spec.scenarios.count, spec.scenarios.seed);
    if args.json {
        let report = json!({
            "env": spec.env,
            "scenarios": m,
            "seed": seed,
            "heldout_scenarios": args.heldout_scenarios,
            "rollout_budget": args.rollouts,
            "results": rows,
        });
        println!("{report}");
        return Ok(());
    }
    println!(
        "{}: {} rollouts each; PEGASUS optimizers on {m} fixed scenarios (seed {seed}), reinforce on fresh ones; held out: {} scenarios",
        spec.env, args.rollouts, args.heldout_scenarios
    );
    // Spelled out: "V̂" is two chars wide to the formatter but one on screen.
    println!("optimizer      rollouts    training V̂   held-out V̂ ± s.e.      seconds");
    for row in &rows {
        println!(
            "{:<14} {:>8}    {:>9.6}    {:>9.6} ± {:<8.6} {:>8.2}",
            row.optimizer.name(),
            row.rollouts,
            row.objective,
            row.heldout_objective,
            row.heldout_standard_error.unwrap_or(f64::NAN),
            row.seconds,
        );
    }
    Ok(())
}
