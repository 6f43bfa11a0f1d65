//! Load imbalance: one of two farm workers at half speed.
//!
//! `cargo bench --bench imbalance` times the bench workload (cartpole, 4096 scenarios
//! × 16 candidates, horizon 500) on one worker, then on two of which slot 0 rests as
//! long as it computes after every piece. The ideal time of the second is the total
//! work over the summed speeds, T₁ / 1.5; static halves would take T₁ / 2 × 2 = T₁,
//! 1.5 × the ideal. Prints the median of 5 batches and the ratio to the ideal.

use std::time::Instant;

use pegasus_session::{BackendKind, BackendSpec, BenchConfig, FarmSettings, build_evaluator};

fn median_seconds(workers: usize, half_speed_slot: Option<u32>) -> f64 {
    match half_speed_slot {
        // Read by the workers this farm starts.
        Some(slot) => unsafe {
            std::env::set_var("PEGASUS_FARM_HALF_SPEED_SLOT", slot.to_string())
        },
        None => unsafe { std::env::remove_var("PEGASUS_FARM_HALF_SPEED_SLOT") },
    }
    let (spec, thetas) =
        BenchConfig::workload("cartpole", None, None, 4096, 16).expect("the workload");
    let backend = BackendSpec {
        kind: BackendKind::Farm,
        local: BackendKind::Inproc,
        workers,
        noise_memory: 512 << 20,
        farm: FarmSettings::new(env!("CARGO_BIN_EXE_pegasus").into()),
    };
    let mut evaluator = build_evaluator(&spec, &backend).expect("a farm");
    evaluator
        .evaluate(&spec.scenarios, &thetas)
        .expect("warm-up");
    let mut times: Vec<f64> = (0..5)
        .map(|_| {
            let started = Instant::now();
            evaluator
                .evaluate(&spec.scenarios, &thetas)
                .expect("a batch");
            started.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[2]
}

fn main() {
    let one = median_seconds(1, None);
    let slowed = median_seconds(2, Some(0));
    let ideal = one / 1.5;
    println!("farm W=1: {one:.3} s per batch");
    println!("farm W=2, worker 0 at half speed: {slowed:.3} s per batch");
    println!(
        "ideal {ideal:.3} s (T₁ / 1.5): {:.3} × the ideal (static halves: 1.5 ×)",
        slowed / ideal
    );
}
