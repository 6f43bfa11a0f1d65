//! `pegasus lqg-optimum`: the closed-form LQG solution, and a policy's exact cost.

use anyhow::{Context, Result};
use nalgebra::DMatrix;
use pegasus_core::PolicyFile;
use serde_json::json;

use crate::args::LqgOptimumArgs;

/// A matrix as nested rows.
fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

pub fn optimum(args: &LqgOptimumArgs) -> Result<()> {
    let config: Option<serde_json::Value> = match &args.env_config {
        Some(path) => Some(pegasus_session::read_json(path, "environment config")?),
        None => None,
    };
    let lqg = pegasus_envs::lqg(config.as_ref()).with_context(|| match &args.env_config {
        Some(path) => format!("--env-config {}", path.display()),
        None => "the default system".to_string(),
    })?;
    let optimum = lqg.optimum();
    let policy_cost = match &args.policy {
        None => None,
        Some(path) => {
            let file: PolicyFile = pegasus_session::read_json(path, "policy file")?;
            let gain = lqg
                .gain_of_policy(&file)
                .with_context(|| format!("policy file {}", path.display()))?;
            Some(lqg.average_cost_of_policy(&gain))
        }
    };

    if args.json {
        let mut report = json!({
            "optimal_gain": rows(&optimum.gain),
            "kalman_gain": rows(&optimum.kalman_gain),
            "optimal_average_cost": optimum.average_cost,
            "lqr_average_cost": optimum.lqr_average_cost,
            "optimal_policy": lqg.optimal_policy_file(),
        });
        if let Some(cost) = policy_cost {
            report["policy_average_cost"] = json!(cost);
            report["policy_closed_loop_stable"] = json!(cost.is_some());
        }
        println!("{report}");
        return Ok(());
    }
    println!("optimal gain K (u = −K x̂): {:?}", rows(&optimum.gain));
    println!(
        "Kalman gain L:              {:?}",
        rows(&optimum.kalman_gain)
    );
    println!("optimal average cost J*:    {}", optimum.average_cost);
    println!("full-state LQR cost tr(PW): {}", optimum.lqr_average_cost);
    match policy_cost {
        Some(Some(cost)) => println!(
            "policy average cost:        {cost} ({:+.3}% over J*)",
            100.0 * (cost / optimum.average_cost - 1.0)
        ),
        Some(None) => {
            println!("policy average cost:        unbounded (the closed loop is unstable)")
        }
        None => {}
    }
    Ok(())
}
