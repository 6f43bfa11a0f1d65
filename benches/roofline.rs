//! Each environment's kernel against its roofline on this core: what the step
//! computes, counted from the code, against what the core can compute, measured.
//!
//! - **The step's operations**: one environment step (as the kernel runs it, given
//!   its observation), its policy's action and the kernel's bookkeeping, run on [`Counted`] lanes along a real episode, averaged
//!   per step: arithmetic (`+ − × neg`), divisions and square roots, and the rest
//!   (comparisons, selects, mask logic, f32 roundings, bit moves).
//! - **The core's peak**, per instruction set: independent chains of `x · a + b`
//!   (arithmetic) and of `a / x` (divisions), as many as keep the units busy.
//! - **The bound**: a step needs the larger of `(arithmetic + rest) / peak` and
//!   `divisions / peak÷` seconds per lane at best (every operation is one vector
//!   instruction; the divider runs beside the other units), and the
//!   kernel's rate (`pegasus bench --kernels`, K = 16 × 256) is a fraction of it.
//!
//! Memory is not the bound: a step reads each of its draws from a tape shared by 16
//! candidates, a few bytes per step, from L1/L2.
//!
//! Run: `cargo bench --bench roofline` (cartpole, pendulum, mountain car, acrobot),
//! or name environments: `cargo bench --bench roofline -- lqg bicycle`.

use std::hint::black_box;
use std::time::Instant;

use pegasus_core::{LaneSimulator, PolicyClass};
use pegasus_envs::{Acrobot, Bicycle, CartPole, Helicopter, Lqg, MountainCar, Pendulum};
use pegasus_lanes::{Counted, Isa, Lane, LaneKernel, Operations, count, dispatch};
use pegasus_session::{BenchConfig, KernelBenchConfig, bench_kernels};

/// The lane kernel's own operations per step and rollout (`run_group` in
/// `crates/core/src/lane_rollout.rs`): the weighted reward and its select, the step
/// count and its select, the running mask's `& !terminated`, and its `any()`.
const BOOKKEEPING: Operations = Operations {
    arithmetic: 3,
    divisions: 0,
    other: 5,
};

/// Steps averaged over when counting.
const COUNTED_STEPS: usize = 200;

fn main() {
    let mut envs: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    if envs.is_empty() {
        envs = ["cartpole", "pendulum", "mountaincar-continuous", "acrobot"]
            .map(String::from)
            .to_vec();
    }
    let isas: Vec<Isa> = Isa::available();
    println!("peak lane operations per second on one core (median of 5):");
    let peaks: Vec<(Isa, f64, f64)> = isas
        .iter()
        .map(|&isa| {
            let (arithmetic, divisions) = (peak(isa, Unit::Arithmetic), peak(isa, Unit::Divider));
            println!(
                "  {:<7} arithmetic {:>6.2} G/s, divisions {:>6.3} G/s",
                isa.name(),
                arithmetic / 1e9,
                divisions / 1e9
            );
            (isa, arithmetic, divisions)
        })
        .collect();
    let kernels = bench_kernels(&KernelBenchConfig {
        envs: envs.clone(),
        scenarios: 256,
        candidates: 16,
        repeats: 5,
    })
    .expect("the kernels agree");
    println!();
    println!(
        "| environment | ops per step (arith + div + other) | isa | bound M steps/s | measured | of bound | bound by |"
    );
    println!("|---|---|---|---:|---:|---:|---|");
    for env in &envs {
        let ops = step_operations(env);
        let per_step = Operations {
            arithmetic: ops.arithmetic + BOOKKEEPING.arithmetic,
            divisions: ops.divisions + BOOKKEEPING.divisions,
            other: ops.other + BOOKKEEPING.other,
        };
        for &(isa, arithmetic, divisions) in &peaks {
            let compute = (per_step.arithmetic + per_step.other) as f64 / arithmetic;
            let divide = per_step.divisions as f64 / divisions;
            let bound = 1.0 / compute.max(divide);
            let measured = kernels
                .rows
                .iter()
                .find(|row| row.env == *env && row.isa == isa.name())
                .map_or(f64::NAN, |row| row.steps_per_second);
            println!(
                "| {env} | {} + {} + {} | {} | {:.0} | {:.1} | {:.0}% | {} |",
                per_step.arithmetic,
                per_step.divisions,
                per_step.other,
                isa.name(),
                bound / 1e6,
                measured / 1e6,
                100.0 * measured / bound,
                if divide > compute {
                    "divider"
                } else {
                    "arithmetic"
                }
            );
        }
    }
}

/// The operations of one step of `env` (simulator, observation and the policy's
/// action), averaged along an episode of its benchmark policy with neutral noise.
fn step_operations(env: &str) -> Operations {
    let (spec, thetas) = BenchConfig::workload(env, None, None, 1, 1).expect("a workload");
    let task = pegasus_envs::build_task(&spec).expect("a task");
    let theta = &thetas[..task.dim()];
    let policy = task.policy();
    match env {
        "cartpole" => average(
            &CartPole::new(Default::default()).expect("defaults"),
            policy,
            theta,
        ),
        "pendulum" => average(
            &Pendulum::new(Default::default()).expect("defaults"),
            policy,
            theta,
        ),
        "mountaincar-continuous" => average(
            &MountainCar::new(Default::default()).expect("defaults"),
            policy,
            theta,
        ),
        "acrobot" => average(
            &Acrobot::new(Default::default()).expect("defaults"),
            policy,
            theta,
        ),
        "lqg" => average(
            &Lqg::new(Default::default()).expect("defaults"),
            policy,
            theta,
        ),
        "helicopter-hover" => average(
            &Helicopter::new(Default::default()).expect("defaults"),
            policy,
            theta,
        ),
        "bicycle" => average(
            &Bicycle::new(Default::default()).expect("defaults"),
            policy,
            theta,
        ),
        other => panic!("no roofline for {other}"),
    }
}

/// [`step_operations`] of one simulator: [`COUNTED_STEPS`] steps from its reset with
/// neutral draws (uniforms ½, normals 0), restarted where an episode ends.
fn average<S: LaneSimulator>(sim: &S, policy: &PolicyClass, theta: &[f64]) -> Operations {
    let lanes = |values: &[f64]| values.iter().map(|&x| Counted(x)).collect::<Vec<_>>();
    let mut reset = vec![0.0; sim.state_dim()];
    sim.reset(&sim.reset_draws().neutral(), &mut reset);
    let mut state = lanes(&reset);
    let mut observation = lanes(&vec![0.0; sim.observation_dim()]);
    let mut scratch = lanes(&vec![0.0; policy.scratch_len()]);
    let mut action = lanes(&vec![0.0; sim.action_space().dim()]);
    let env_noise = lanes(&sim.step_draws().neutral());
    let policy_noise = lanes(&policy.step_draws().neutral());
    let mut total = Operations::default();
    for _ in 0..COUNTED_STEPS {
        let mut ended = false;
        let ops = count(|| {
            sim.observe_lanes(&state, &mut observation);
            policy.act(
                theta,
                &observation,
                &policy_noise,
                &mut scratch,
                &mut action,
            );
            ended = sim
                .step_observed(&mut state, &observation, &action, &env_noise)
                .terminated
                .0;
        });
        total.arithmetic += ops.arithmetic;
        total.divisions += ops.divisions;
        total.other += ops.other;
        if ended {
            state = lanes(&reset);
        }
    }
    let steps = COUNTED_STEPS as u64;
    Operations {
        arithmetic: total.arithmetic.div_ceil(steps),
        divisions: total.divisions.div_ceil(steps),
        other: total.other.div_ceil(steps),
    }
}

#[derive(Clone, Copy)]
enum Unit {
    Arithmetic,
    Divider,
}

/// Lane operations per second of `unit` with the lanes of `isa`, the median of 5.
fn peak(isa: Isa, unit: Unit) -> f64 {
    let mut rates: Vec<f64> = (0..5).map(|_| dispatch(isa, Peak { unit })).collect();
    rates.sort_by(f64::total_cmp);
    rates[2]
}

/// Independent chains enough to cover each unit's latency (3–4 cycles for an add or a
/// multiply, 13 for a division) at the widest issue rate, and few enough to stay in
/// registers: 12 registers' worth (a lane of pairs is two registers).
const REGISTERS: usize = 12;
const ROUNDS: usize = 2_000_000;

struct Peak {
    unit: Unit,
}

impl LaneKernel for Peak {
    type Output = f64;
    #[inline(always)]
    fn run<L: Lane>(self) -> f64 {
        if L::WIDTH == 1 {
            self.chains::<L, REGISTERS>()
        } else {
            self.chains::<L, { REGISTERS / 2 }>()
        }
    }
}

impl Peak {
    /// The rate with `CHAINS` independent chains of `L`.
    #[inline(always)]
    fn chains<L: Lane, const CHAINS: usize>(self) -> f64 {
        let (a, b) = (L::splat(black_box(0.5)), L::splat(black_box(1.0)));
        let mut x: [L; CHAINS] = std::array::from_fn(|i| L::splat(1.0 + i as f64 / 64.0));
        let start = Instant::now();
        let per_round = match self.unit {
            Unit::Arithmetic => {
                for _ in 0..ROUNDS {
                    for v in &mut x {
                        *v = *v * a + b;
                    }
                }
                2
            }
            Unit::Divider => {
                for _ in 0..ROUNDS / 8 {
                    for v in &mut x {
                        *v = b / *v;
                    }
                }
                1
            }
        };
        let seconds = start.elapsed().as_secs_f64();
        black_box(&x);
        let rounds = match self.unit {
            Unit::Arithmetic => ROUNDS,
            Unit::Divider => ROUNDS / 8,
        };
        (rounds * CHAINS * per_round * L::WIDTH) as f64 / seconds
    }
}
