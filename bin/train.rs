//! `pegasus train`: optimize a policy on fixed scenarios, then report it on held-out ones.

use anyhow::Result;
use pegasus_session::TrainConfig;

use crate::args::TrainArgs;
use crate::config;

pub fn train(args: &TrainArgs) -> Result<()> {
    let bias = config::bias_choice(args.bias, args.no_bias);
    let (spec, start) = config::objective(
        &args.objective,
        args.init.as_deref(),
        args.policy_kind,
        bias,
    )?;
    let config = TrainConfig {
        spec,
        backend: config::backend(&args.objective)?,
        optimizer: args.optimizer,
        settings: config::hyperparameters(&args.search),
        start,
        budget: args.budget,
        heldout: args.heldout_scenarios,
        out: args.out.clone(),
        resume: args.resume,
        progress: args.progress,
    };
    let summary = pegasus_session::train(&config)?;
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
        return Ok(());
    }
    let se = |e: Option<f64>| e.map_or(String::new(), |e| format!(" ± {e:.4}"));
    let training = config.spec.scenarios;
    let heldout = pegasus_core::ScenarioSet::heldout(training.seed, summary.heldout_scenarios);
    println!(
        "{} on {}: V̂ = {}{} on {training}, {}{} on {heldout}",
        summary.optimizer,
        summary.env,
        summary.objective,
        se(summary.standard_error),
        summary.heldout_objective,
        se(summary.heldout_standard_error),
    );
    println!(
        "{} evaluations in {} batches ({} rollouts), {:.2} s ({}); policy in {}",
        summary.evaluations,
        summary.iterations,
        summary.rollouts,
        summary.seconds,
        summary.stop,
        summary.policy.display()
    );
    Ok(())
}
