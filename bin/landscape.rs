//! `pegasus landscape`: V̂ along a line, on fixed scenarios and on fresh random numbers.
//!
//! With the scenarios fixed, V̂ is a deterministic function of θ: a curve. With fresh
//! random numbers at every point it is a noisy estimate: a cloud of dots around it.
//! The picture shows why PEGASUS makes optimization easy.

use std::fmt::Write as _;

use anyhow::{Context, Result, bail};
use pegasus_core::ScenarioSet;
use pegasus_optim::Random;
use serde_json::json;

use crate::args::{LandscapeArgs, PolicyKindArg};
use crate::setup;

pub fn landscape(args: &LandscapeArgs) -> Result<()> {
    let objective_args = &args.objective;
    let env = setup::environment(&objective_args.env)?;
    let (class, center) = match &args.from {
        Some(path) => setup::policy_from_file(path, env.as_ref())?,
        None => {
            let class = setup::policy_class(env.as_ref(), PolicyKindArg::Linear, None)?;
            let zeros = vec![0.0; class.param_count()];
            (class, zeros)
        }
    };
    let direction = match &args.direction {
        Some(path) => {
            let (other, d) = setup::policy_from_file(path, env.as_ref())?;
            if other != class {
                bail!(
                    "--direction {} is a {} policy, --from a {} one",
                    path.display(),
                    other.kind(),
                    class.kind()
                );
            }
            d
        }
        None => Random::new(objective_args.seed).normals(class.param_count()),
    };
    let norm = direction.iter().map(|d| d * d).sum::<f64>().sqrt();
    if norm.is_nan() || norm <= 0.0 {
        bail!("the direction is zero");
    }
    if !(args.span.is_finite() && args.span > 0.0) {
        bail!("--span must be a positive number, not {}", args.span);
    }
    let unit: Vec<f64> = direction.iter().map(|d| d / norm).collect();
    let task = setup::task(objective_args, env, class)?;
    let mut evaluator = setup::evaluator(objective_args, task)?;

    let p = args.points;
    let ts: Vec<f64> = (0..p)
        .map(|i| {
            if p == 1 {
                0.0
            } else {
                -args.span + 2.0 * args.span * i as f64 / (p - 1) as f64
            }
        })
        .collect();
    let point = |t: f64| -> Vec<f64> { center.iter().zip(&unit).map(|(c, u)| c + t * u).collect() };
    let thetas: Vec<f64> = ts.iter().flat_map(|&t| point(t)).collect();
    let m = objective_args.scenarios;

    let fixed_set = setup::training_scenarios(objective_args);
    let fixed = evaluator.evaluate(&fixed_set, &thetas)?.values_or(f64::NAN);
    // Fresh numbers at every point: a scenario set of its own seed for each.
    let mut fresh = Vec::with_capacity(p);
    for (i, &t) in ts.iter().enumerate() {
        let set =
            ScenarioSet::training(objective_args.seed ^ (0x6672_6573_6800_0000 + i as u64), m);
        fresh.push(evaluator.evaluate(&set, &point(t))?.values_or(f64::NAN)[0]);
    }

    std::fs::write(&args.svg, svg(&ts, &fixed, &fresh, m))
        .with_context(|| format!("cannot write --svg {}", args.svg.display()))?;
    let finite = |x: f64| {
        if x.is_finite() {
            json!(x)
        } else {
            serde_json::Value::Null
        }
    };
    if args.json {
        let points: Vec<_> = (0..p)
            .map(|i| json!({"t": ts[i], "fixed": finite(fixed[i]), "fresh": finite(fresh[i])}))
            .collect();
        println!(
            "{}",
            json!({"scenarios": m, "seed": objective_args.seed, "points": points, "svg": args.svg})
        );
    } else {
        println!(
            "{:>10} {:>22} {:>22}",
            "t", "fixed scenarios", "fresh numbers"
        );
        for i in 0..p {
            println!("{:>10.4} {:>22.8} {:>22.8}", ts[i], fixed[i], fresh[i]);
        }
        println!("drawn to {}", args.svg.display());
    }
    Ok(())
}

/// A self-contained SVG: the fixed-scenario curve in black, the fresh dots in red.
fn svg(ts: &[f64], fixed: &[f64], fresh: &[f64], m: usize) -> String {
    let (width, height, margin) = (720.0, 420.0, 60.0);
    let values = fixed.iter().chain(fresh).copied().filter(|v| v.is_finite());
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let (lo, hi) = if lo < hi {
        (lo, hi)
    } else {
        (lo - 1.0, hi + 1.0)
    };
    let (t0, t1) = (ts[0], ts[ts.len() - 1].max(ts[0] + 1e-12));
    let x = |t: f64| margin + (t - t0) / (t1 - t0) * (width - 2.0 * margin);
    let y = |v: f64| height - margin - (v - lo) / (hi - lo) * (height - 2.0 * margin);
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif" font-size="13">"#
    );
    let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        out,
        r#"<line x1="{margin}" y1="{b}" x2="{r}" y2="{b}" stroke="gray"/><line x1="{margin}" y1="{margin}" x2="{margin}" y2="{b}" stroke="gray"/>"#,
        b = height - margin,
        r = width - margin
    );
    let _ = writeln!(
        out,
        r#"<text x="{}" y="{}" text-anchor="middle">step along the direction</text>"#,
        width / 2.0,
        height - 20.0
    );
    let _ = writeln!(
        out,
        r#"<text x="{margin}" y="{}">{hi:.4}</text><text x="{margin}" y="{}">{lo:.4}</text>"#,
        margin - 8.0,
        height - margin + 16.0
    );
    let curve: Vec<String> = ts
        .iter()
        .zip(fixed)
        .filter(|(_, v)| v.is_finite())
        .map(|(&t, &v)| format!("{:.2},{:.2}", x(t), y(v)))
        .collect();
    let _ = writeln!(
        out,
        r#"<polyline points="{}" fill="none" stroke="black" stroke-width="2"/>"#,
        curve.join(" ")
    );
    for (&t, &v) in ts.iter().zip(fresh).filter(|(_, v)| v.is_finite()) {
        let _ = writeln!(
            out,
            r#"<circle cx="{:.2}" cy="{:.2}" r="3" fill="crimson"/>"#,
            x(t),
            y(v)
        );
    }
    let _ = writeln!(
        out,
        r#"<text x="{}" y="24">V̂ on {m} fixed scenarios (black) and on {m} fresh ones per point (red)</text>"#,
        margin
    );
    out.push_str("</svg>\n");
    out
}
