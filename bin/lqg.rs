//! `pegasus lqg-optimum`: the closed-form LQG solution, and a policy's exact cost.

use anyhow::{Context, Result, bail};
use nalgebra::DMatrix;
use pegasus_core::{PolicyClass, PolicyFile, PolicyKind};
use serde_json::json;

use crate::args::LqgOptimumArgs;
use crate::setup;

/// A matrix as nested rows.
fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

pub fn optimum(args: &LqgOptimumArgs) -> Result<()> {
    let config: Option<serde_json::Value> = match &args.env_config {
        Some(path) => Some(setup::read_json(path, "environment config")?),
        None => None,
    };
    let lqg = pegasus_envs::lqg(config.as_ref()).with_context(|| match &args.env_config {
        Some(path) => format!("--env-config {}", path.display()),
        None => "the default system".to_string(),
    })?;
    let optimum = lqg.optimum();
    let (m, n) = optimum.gain.shape();

    // The optimal controller as a policy file: u = −K x̂ is a gain of −K.
    let gain_class = PolicyClass::new(
        PolicyKind::Linear,
        n,
        pegasus_core::Simulator::action_space(&lqg),
        false,
    )?;
    let optimal_policy = gain_class.to_file((-&optimum.gain).transpose().as_slice(), "lqg");

    let policy_cost = match &args.policy {
        None => None,
        Some(path) => {
            let file: PolicyFile = setup::read_json(path, "policy file")?;
            if file.kind != PolicyKind::Linear
                || file
                    .bias
                    .as_ref()
                    .is_some_and(|b| b.iter().any(|x| *x != 0.0))
            {
                bail!(
                    "policy file {}: the exact cost needs a linear policy without bias (a pure gain u = W·x̂)",
                    path.display()
                );
            }
            let theta = gain_class
                .params_from_file(&PolicyFile { bias: None, ..file })
                .with_context(|| format!("policy file {}", path.display()))?;
            let gain = DMatrix::from_row_slice(m, n, &theta);
            Some(lqg.average_cost_of_policy(&gain))
        }
    };

    if args.json {
        let mut report = json!({
            "optimal_gain": rows(&optimum.gain),
            "kalman_gain": rows(&optimum.kalman_gain),
            "optimal_average_cost": optimum.average_cost,
            "lqr_average_cost": optimum.lqr_average_cost,
            "optimal_policy": optimal_policy,
        });
        if let Some(cost) = policy_cost {
            report["policy_average_cost"] = json!(cost);
            report["policy_closed_loop_stable"] = json!(cost.is_some());
        }
        println!("{report}");
    } else {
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
    }
    Ok(())
}
