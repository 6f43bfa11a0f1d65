//! Rollout throughput on one core, and what keeping scenario noise buys.
//!
//! Workload: cartpole with wind (1 normal per step), a balancing linear policy so
//! episodes run their full 500 steps, 4,096 scenarios, batches of 16 candidates.
//! Three ways to supply the noise, all giving the same payoffs bit for bit:
//! - redrawn for every rollout (each candidate draws its scenario's numbers again);
//! - drawn once per batch and scenario, shared by the batch's 16 candidates;
//! - kept between batches (the memory budget allows: 4,096 × 500 × 8 B = 16 MiB).
//!
//! Run: `cargo bench --bench rollout_speed`.

use std::hint::black_box;
use std::time::Instant;

use pegasus_core::{Draws, Horizon, NoiseCache, PolicyClass, PolicyKind, ScenarioSet, Task};

const SCENARIOS: usize = 4096;
const CANDIDATES: usize = 16;
const REPEATS: usize = 5;

fn batch() -> Vec<f64> {
    (0..CANDIDATES)
        .flat_map(|c| pegasus_envs::BALANCING_POLICY.map(|w| w * (1.0 + 0.001 * c as f64)))
        .collect()
}

/// Best of `REPEATS` timings of `f`, which returns the steps it simulated.
fn best_rate(mut f: impl FnMut() -> u64) -> (f64, u64) {
    let mut best = f64::INFINITY;
    let mut steps = 0;
    for _ in 0..REPEATS {
        let start = Instant::now();
        steps = black_box(f());
        best = best.min(start.elapsed().as_secs_f64());
    }
    (steps as f64 / best, steps)
}

fn main() {
    let env = pegasus_envs::build("cartpole", None).expect("cartpole");
    let sim = env.simulator();
    let policy = PolicyClass::new(PolicyKind::Linear, 4, sim.action_space(), true).unwrap();
    let task = Task::new(
        env.clone(),
        policy,
        Horizon {
            steps: 500,
            discount: 1.0,
        },
    )
    .unwrap();
    let scenarios = ScenarioSet::training(1, SCENARIOS);
    let thetas = batch();
    let mut out = vec![0.0; CANDIDATES * SCENARIOS];

    println!(
        "cartpole, wind on, {SCENARIOS} scenarios × {CANDIDATES} candidates, horizon 500, one thread"
    );

    let (per_rollout, _) = best_rate(|| {
        let mut steps = 0;
        let mut one = vec![0.0; SCENARIOS];
        for theta in thetas.chunks_exact(5) {
            steps += task.payoffs(
                &scenarios,
                theta,
                0..SCENARIOS,
                &mut NoiseCache::new(0),
                &mut one,
            );
        }
        steps
    });
    let (per_batch, steps) = best_rate(|| {
        task.payoffs(
            &scenarios,
            &thetas,
            0..SCENARIOS,
            &mut NoiseCache::new(0),
            &mut out,
        )
    });
    let mut kept_cache = NoiseCache::new(usize::MAX);
    task.payoffs(&scenarios, &thetas, 0..SCENARIOS, &mut kept_cache, &mut out);
    let (kept, _) =
        best_rate(|| task.payoffs(&scenarios, &thetas, 0..SCENARIOS, &mut kept_cache, &mut out));
    let mean_length = steps as f64 / (SCENARIOS * CANDIDATES) as f64;

    println!("  mean episode length {mean_length:.1} steps");
    println!(
        "  noise redrawn every rollout     {:>7.2} M steps/s per core",
        per_rollout / 1e6
    );
    println!(
        "  noise drawn once per batch      {:>7.2} M steps/s per core",
        per_batch / 1e6
    );
    println!(
        "  noise kept between batches      {:>7.2} M steps/s per core  ({:.1} MiB held)",
        kept / 1e6,
        kept_cache.bytes() as f64 / (1 << 20) as f64
    );

    // The generator alone, one stream number per draw: standard normals by
    // inversion, and uniforms (the ChaCha8 stream with only a conversion).
    let draws = 10_000_000;
    for (name, per_step) in [
        ("normals ", Draws::normals(1)),
        ("uniforms", Draws::uniforms(1)),
    ] {
        let (per_second, _) = best_rate(|| {
            let set = ScenarioSet::training(2, 1);
            let mut noise = set.noise(0, Draws::NONE, per_step, Draws::NONE, draws);
            let (tape, _) = noise.tapes();
            let mut sum = 0.0;
            for t in 0..draws {
                sum += tape.step(t)[0];
            }
            black_box(sum);
            draws as u64
        });
        println!(
            "  scenario {name}                {:>7.2} M draws/s",
            per_second / 1e6
        );
    }

    // The simulator step alone, on a fixed state, with and without a gust.
    let mut state = [0.01, 0.0, 0.02, 0.0];
    let (steps_per_second, _) = best_rate(|| {
        let n = 20_000_000u64;
        for i in 0..n {
            let action = [(i & 1) as f64];
            let gust = [if i & 2 == 0 { 0.3 } else { -0.3 }];
            let t = sim.step(black_box(&mut state), &action, &gust);
            if t.terminated {
                state = [0.01, 0.0, 0.02, 0.0];
            }
        }
        n
    });
    println!(
        "  cartpole step alone (dyn call)  {:>7.2} M steps/s",
        steps_per_second / 1e6
    );
}
