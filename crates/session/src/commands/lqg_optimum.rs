//! `lqg-optimum`: the closed-form LQG solution, and a policy's exact cost.

use nalgebra::DMatrix;
use pegasus_core::PolicyFile;
use serde::Serialize;

use crate::process::error::SessionError;

/// The optimum of an LQG system, and a policy's exact cost if one was given.
#[derive(Clone, Debug, Serialize)]
pub struct LqgReport {
    /// K, with u = −K x̂.
    pub optimal_gain: Vec<Vec<f64>>,
    /// The steady-state Kalman gain L.
    pub kalman_gain: Vec<Vec<f64>>,
    /// J*.
    pub optimal_average_cost: f64,
    /// The full-state LQR cost tr(PW).
    pub lqr_average_cost: f64,
    /// The optimal controller as a policy file.
    pub optimal_policy: PolicyFile,
    /// The policy's exact average cost (null when its closed loop is unstable).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub policy_average_cost: Option<Option<f64>>,
    /// Whether the policy's closed loop is stable.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub policy_closed_loop_stable: Option<bool>,
}

/// A matrix as nested rows.
fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

/// Solves the system of the `env_config` file (the double integrator by default),
/// with the exact cost of the gain of the `policy` file; errors name the file.
pub fn lqg_optimum(
    env_config: Option<&std::path::Path>,
    policy: Option<&std::path::Path>,
) -> Result<LqgReport, SessionError> {
    let (config, source) = crate::read_env_config(env_config, "the default system".into())?;
    let lqg =
        pegasus_envs::lqg(config.as_ref()).map_err(|source_error| SessionError::EnvConfig {
            source_name: source,
            source: source_error,
        })?;
    let optimum = lqg.optimum();
    let cost = match policy {
        None => None,
        Some(path) => {
            let file = crate::read_policy_file(path)?;
            if let Some(env) = file.env.as_deref().filter(|env| *env != "lqg") {
                return Err(SessionError::Policy {
                    path: path.to_path_buf(),
                    problem: format!("was made for env `{env}`, not `lqg`"),
                });
            }
            let gain = lqg
                .gain_of_policy(&file)
                .map_err(|e| SessionError::Policy {
                    path: path.to_path_buf(),
                    problem: e.to_string(),
                })?;
            Some(lqg.average_cost_of_policy(&gain))
        }
    };
    Ok(LqgReport {
        optimal_gain: rows(&optimum.gain),
        kalman_gain: rows(&optimum.kalman_gain),
        optimal_average_cost: optimum.average_cost,
        lqr_average_cost: optimum.lqr_average_cost,
        optimal_policy: lqg.optimal_policy_file(),
        policy_average_cost: cost,
        policy_closed_loop_stable: cost.map(|c| c.is_some()),
    })
}

impl std::fmt::Display for LqgReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "optimal gain K (u = −K x̂): {:?}", self.optimal_gain)?;
        writeln!(f, "Kalman gain L:              {:?}", self.kalman_gain)?;
        writeln!(
            f,
            "optimal average cost J*:    {}",
            self.optimal_average_cost
        )?;
        write!(f, "full-state LQR cost tr(PW): {}", self.lqr_average_cost)?;
        match self.policy_average_cost {
            Some(Some(cost)) => write!(
                f,
                "\npolicy average cost:        {cost} ({:+.3}% over J*)",
                100.0 * (cost / self.optimal_average_cost - 1.0)
            ),
            Some(None) => {
                write!(
                    f,
                    "\npolicy average cost:        unbounded (the closed loop is unstable)"
                )
            }
            None => Ok(()),
        }
    }
}
