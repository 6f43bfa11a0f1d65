//! `landscape`: V̂ along a line through parameter space, on fixed scenarios and on
//! fresh random numbers.
//!
//! With the scenarios fixed, V̂ is a deterministic function of θ: a curve. With fresh
//! random numbers at every point it is a noisy estimate: a cloud of dots around it.
//! The picture shows why PEGASUS makes optimization easy.

use pegasus_core::{ScenarioSet, TaskSpec};

use crate::backends::builder::{BackendSpec, build_evaluator};
use crate::process::error::SessionError;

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
pub fn landscape(
    spec: &TaskSpec,
    backend: &BackendSpec,
    center: &[f64],
    direction: Option<&std::path::Path>,
    points: usize,
    span: f64,
    svg: &std::path::Path,
) -> Result<Landscape, SessionError> {
    crate::commands::plot::check_svg_path(svg)?;
    let what = format!("--points {points} × {} scenarios", spec.scenarios.count);
    let held = (spec.scenarios.count).min(1 << pegasus_core::reduction::MAX_PIECE_LEVEL);
    crate::backends::guard::check_table_fits(points, held, &what)?;
    let direction = match direction {
        Some(path) => {
            let env = pegasus_envs::build_of_spec(spec)?;
            let (policy, d) = crate::artifacts::input_files::policy_from_file(path, env.as_ref())?;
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
    crate::commands::plot::write_svg(svg, line.svg_text())?;
    Ok(line)
}

impl Landscape {
    /// The picture, as a self-contained SVG.
    pub fn svg_text(&self) -> Result<String, pegasus_report::PlotError> {
        pegasus_report::landscape(&pegasus_report::LandscapePlot {
            ts: &self.ts,
            fixed: &self.fixed,
            fresh: &self.fresh,
            scenarios: self.scenarios,
        })
    }
}

impl serde::Serialize for Landscape {
    /// `{scenarios, seed, points: [{t, fixed, fresh}], svg}`, `null` where V̂ is undefined.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let finite = crate::process::human::finite;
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
