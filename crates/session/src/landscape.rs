//! `landscape`: V̂ along a line through parameter space, on fixed scenarios and on
//! fresh random numbers.
//!
//! With the scenarios fixed, V̂ is a deterministic function of θ: a curve. With fresh
//! random numbers at every point it is a noisy estimate: a cloud of dots around it.
//! The picture shows why PEGASUS makes optimization easy.

use std::fmt::Write as _;

use pegasus_core::{ScenarioSet, TaskSpec};

use crate::error::SessionError;
use crate::objective::{BackendSpec, build_evaluator};

/// V̂ at each point of the line, and the SVG it was drawn to.
#[derive(Clone, Debug, PartialEq)]
pub struct Landscape {
    /// Scenarios per point.
    pub scenarios: usize,
    /// Their seed.
    pub seed: u64,
    /// The SVG file.
    pub svg: std::path::PathBuf,
    /// The positions along the unit direction.
    pub ts: Vec<f64>,
    /// V̂ on the fixed scenarios (NaN where undefined).
    pub fixed: Vec<f64>,
    /// V̂ on fresh scenarios of their own at each point (NaN where undefined).
    pub fresh: Vec<f64>,
}

/// V̂ at `points` points from `center − span·u` to `center + span·u`, `u` the unit
/// vector along the parameters of the policy file `direction` (of the same class as
/// the spec's), or along a random direction drawn from the scenarios' seed; drawn to
/// the SVG file `svg`.
#[allow(clippy::too_many_arguments)]
pub fn landscape(
    spec: &TaskSpec,
    backend: &BackendSpec,
    center: &[f64],
    direction: Option<&std::path::Path>,
    points: usize,
    span: f64,
    svg: &std::path::Path,
) -> Result<Landscape, SessionError> {
    let what = format!("--points {points} × {} scenarios", spec.scenarios.count);
    let held = (spec.scenarios.count).min(1 << pegasus_core::reduction::MAX_PIECE_LEVEL);
    crate::limits::check_table_fits(points, held, &what)?;
    let direction = match direction {
        Some(path) => {
            let env = pegasus_envs::build_of_spec(spec)?;
            let (policy, d) = crate::objective::policy_from_file(path, env.as_ref())?;
            if policy != spec.policy {
                return Err(SessionError::setting(
                    "--direction",
                    format!(
                        "{} is a {} policy, --from a {} one",
                        path.display(),
                        policy.kind,
                        spec.policy.kind
                    ),
                ));
            }
            d
        }
        None => pegasus_optim::Random::new(spec.scenarios.seed).normals(center.len()),
    };
    let norm = direction.iter().map(|d| d * d).sum::<f64>().sqrt();
    if norm.is_nan() || norm <= 0.0 {
        return Err(SessionError::setting("--direction", "is zero"));
    }
    if !(span.is_finite() && span > 0.0) {
        return Err(SessionError::setting(
            "--span",
            format!("must be a positive number, not {span}"),
        ));
    }
    let unit: Vec<f64> = direction.iter().map(|d| d / norm).collect();
    let mut evaluator = build_evaluator(spec, backend)?;
    let p = points;
    let ts: Vec<f64> = (0..p)
        .map(|i| {
            if p == 1 {
                0.0
            } else {
                -span + 2.0 * span * i as f64 / (p - 1) as f64
            }
        })
        .collect();
    let point = |t: f64| -> Vec<f64> { center.iter().zip(&unit).map(|(c, u)| c + t * u).collect() };
    let thetas: Vec<f64> = ts.iter().flat_map(|&t| point(t)).collect();
    let fixed = evaluator
        .evaluate(&spec.scenarios, &thetas)?
        .values_or(f64::NAN);
    // Fresh numbers at every point: a scenario set of its own seed for each.
    let (seed, m) = (spec.scenarios.seed, spec.scenarios.count);
    let mut fresh = Vec::with_capacity(p);
    for (i, &t) in ts.iter().enumerate() {
        let set = ScenarioSet::training(seed ^ (0x6672_6573_6800_0000 + i as u64), m);
        fresh.push(evaluator.evaluate(&set, &point(t))?.values_or(f64::NAN)[0]);
    }
    let line = Landscape {
        scenarios: m,
        seed,
        svg: svg.to_path_buf(),
        ts,
        fixed,
        fresh,
    };
    // Written in place, not through a rename: the path may be a device, a pipe or a
    // link that must stay what it is.
    std::fs::write(svg, line.svg_text()).map_err(SessionError::io("write --svg", svg))?;
    Ok(line)
}

impl Landscape {
    /// The picture, as a self-contained SVG.
    pub fn svg_text(&self) -> String {
        svg(&self.ts, &self.fixed, &self.fresh, self.scenarios)
    }
}

impl serde::Serialize for Landscape {
    /// `{scenarios, seed, points: [{t, fixed, fresh}], svg}`, `null` where V̂ is undefined.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let finite = crate::run::finite;
        let points: Vec<_> = (0..self.ts.len())
            .map(|i| {
                serde_json::json!({
                    "t": self.ts[i],
                    "fixed": finite(self.fixed[i]),
                    "fresh": finite(self.fresh[i]),
                })
            })
            .collect();
        let svg = self.svg.display().to_string();
        serde_json::json!({"scenarios": self.scenarios, "seed": self.seed, "points": points, "svg": svg})
            .serialize(s)
    }
}

impl std::fmt::Display for Landscape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:>10} {:>22} {:>22}",
            "t", "fixed scenarios", "fresh numbers"
        )?;
        for i in 0..self.ts.len() {
            write!(
                f,
                "\n{:>10.4} {:>22.8} {:>22.8}",
                self.ts[i], self.fixed[i], self.fresh[i]
            )?;
        }
        write!(f, "\ndrawn to {}", self.svg.display())
    }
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
