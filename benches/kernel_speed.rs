//! Each environment's payoff kernel on one core: scalar against lanes on every
//! instruction set this CPU has, measured round by round in one run, at K = 16
//! candidates per batch (what an optimizer's batch is) and K = 1 (what `eval` runs).
//! The noise is drawn once per batch and shared by its candidates.
//!
//! Run: `cargo bench --bench kernel_speed` (every environment), or name some:
//! `cargo bench --bench kernel_speed -- cartpole helicopter-hover`.
//! `pegasus bench --kernels --json` prints the same rows as JSON.

use pegasus_session::{KernelBenchConfig, bench_kernels};

fn main() {
    let envs: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    for candidates in [16, 1] {
        let report = bench_kernels(&KernelBenchConfig {
            envs: envs.clone(),
            scenarios: 256,
            candidates,
            repeats: 5,
        })
        .expect("the kernels agree");
        println!("{report}");
    }
}
