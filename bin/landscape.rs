//! `pegasus landscape`: V̂ along a line, on fixed scenarios and on fresh random numbers.

use anyhow::{Context, Result, bail};
use pegasus_core::PolicyKind;
use pegasus_optim::Random;
use serde_json::json;

use crate::args::LandscapeArgs;
use crate::config;

pub fn landscape(args: &LandscapeArgs) -> Result<()> {
    let objective = &args.objective;
    let (spec, center) =
        config::objective(objective, args.from.as_deref(), PolicyKind::Linear, None)?;
    let direction = match &args.direction {
        Some(path) => {
            let env = config::environment(&objective.env)?.env;
            let (policy, d) = pegasus_session::policy_from_file(path, env.as_ref())?;
            if policy != spec.policy {
                bail!(
                    "--direction {} is a {} policy, --from a {} one",
                    path.display(),
                    policy.kind,
                    spec.policy.kind
                );
            }
            d
        }
        None => Random::new(objective.seed).normals(center.len()),
    };
    let backend = config::backend(objective)?;
    let line =
        pegasus_session::landscape(&spec, &backend, &center, &direction, args.points, args.span)?;
    let m = spec.scenarios.count;
    std::fs::write(&args.svg, line.svg(m))
        .with_context(|| format!("cannot write --svg {}", args.svg.display()))?;
    if args.json {
        let finite = |x: f64| {
            if x.is_finite() {
                json!(x)
            } else {
                serde_json::Value::Null
            }
        };
        let points: Vec<_> = (0..line.ts.len())
            .map(|i| json!({"t": line.ts[i], "fixed": finite(line.fixed[i]), "fresh": finite(line.fresh[i])}))
            .collect();
        println!(
            "{}",
            json!({"scenarios": m, "seed": objective.seed, "points": points, "svg": args.svg})
        );
    } else {
        println!(
            "{:>10} {:>22} {:>22}",
            "t", "fixed scenarios", "fresh numbers"
        );
        for i in 0..line.ts.len() {
            println!(
                "{:>10.4} {:>22.8} {:>22.8}",
                line.ts[i], line.fixed[i], line.fresh[i]
            );
        }
        println!("drawn to {}", args.svg.display());
    }
    Ok(())
}
