//! `pegasus eval`: V̂ of a policy file on a scenario set.

use anyhow::Result;
use pegasus_core::{PolicyKind, ScenarioSet, Split};
use serde_json::json;

use crate::args::EvalArgs;
use crate::config;

pub fn eval(args: &EvalArgs) -> Result<()> {
    let objective = &args.objective;
    let (spec, theta) = config::objective(objective, Some(&args.policy), PolicyKind::Linear, None)?;
    let scenarios = ScenarioSet {
        split: if args.heldout {
            Split::Heldout
        } else {
            Split::Training
        },
        ..spec.scenarios
    };
    let backend = config::backend(objective)?;
    let report = pegasus_session::evaluate_policy(
        &spec,
        &backend,
        &theta,
        &scenarios,
        args.payoffs,
        args.episodes,
    )?;
    if !args.json {
        let error = report
            .standard_error
            .map_or(String::new(), |e| format!(" ± {e}"));
        println!(
            "V̂ = {}{error} on {scenarios} ({} backend, {} workers; {} steps in {:.3} s)",
            report.objective, report.backend, report.workers, report.steps, report.seconds
        );
        return Ok(());
    }
    let mut out = json!({
        "objective": report.objective,
        "standard_error": report.standard_error,
        "scenarios": scenarios.count,
        "seed": scenarios.seed,
        "split": scenarios.split,
        "env": spec.env,
        "horizon": spec.horizon,
        "discount": spec.discount,
        "backend": report.backend,
        "workers": report.workers,
        "steps": report.steps,
        "seconds": report.seconds,
    });
    if let Some(payoffs) = &report.payoffs {
        out["payoffs"] = json!(payoffs);
    }
    if let Some(episodes) = &report.episodes {
        out["terminated_episodes"] = json!(episodes.iter().filter(|e| e.terminated).count());
        out["episodes"] = json!(episodes);
    }
    println!("{out}");
    Ok(())
}
