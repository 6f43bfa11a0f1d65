//! `pegasus sim step` replays transitions recorded from gymnasium 1.4.0 (cartpole and
//! pendulum as given; acrobot and mountain car recorded by `fixtures/gymnasium/record.py`).
//!
//! Our `sin`, `cos` and `exp` are pegasus-lanes' own, within 1 ulp of libm's (which
//! NumPy and Python call), so that every machine computes the same bits; a step's
//! outputs therefore agree with gymnasium's to within a few ulps, and each test asserts
//! the worst case measured on its fixture.

use crate::common::{fixture, run_with_input};

/// Ulps between two f64s (0 for equal numbers, ±0 included).
fn ulps(a: f64, b: f64) -> u64 {
    if a == b {
        return 0;
    }
    let key = |x: f64| {
        let bits = x.to_bits() as i64;
        if bits < 0 { i64::MIN - bits } else { bits }
    };
    key(a).abs_diff(key(b))
}

/// The worst distances of a replay from gymnasium, in ulps.
#[derive(Debug, PartialEq)]
struct Worst {
    state: u64,
    reward: u64,
}

/// Feeds every recorded transition of `file` to `sim step --env env`, checks
/// `terminated` exactly, and returns the worst ulps of the next states and rewards.
fn replay(env: &str, file: &str) -> Worst {
    let text = std::fs::read_to_string(fixture(file)).expect("read fixture");
    let mut lines = text.lines();
    let header: serde_json::Value = serde_json::from_str(lines.next().unwrap()).unwrap();
    assert_eq!(header["version"], "1.4.0");
    let records: Vec<serde_json::Value> = lines.map(|l| serde_json::from_str(l).unwrap()).collect();
    let input: String = text.lines().skip(1).map(|l| format!("{l}\n")).collect();

    let output = run_with_input(&["sim", "step", "--env", env], &input);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let outputs: Vec<serde_json::Value> = String::from_utf8(output.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(
        outputs.len(),
        records.len(),
        "one output line per input line"
    );

    let mut worst = Worst {
        state: 0,
        reward: 0,
    };
    for (i, (got, want)) in outputs.iter().zip(&records).enumerate() {
        let got_state = got["next_state"].as_array().unwrap();
        let want_state = want["next_state"].as_array().unwrap();
        assert_eq!(got_state.len(), want_state.len(), "line {i}");
        let distance = |g: &serde_json::Value, w: &serde_json::Value| {
            ulps(g.as_f64().unwrap(), w.as_f64().unwrap())
        };
        for (g, w) in got_state.iter().zip(want_state) {
            worst.state = worst.state.max(distance(g, w));
        }
        worst.reward = worst.reward.max(distance(&got["reward"], &want["reward"]));
        assert_eq!(got["terminated"], want["terminated"], "line {i}");
    }
    eprintln!("{env}: {} transitions, worst {worst:?} ulps", records.len());
    worst
}

// The bounds are the worst cases measured on each fixture, which our math makes the
// same on every machine: a regression of the step or of the math shows here.

#[test]
fn cartpole_replays_gymnasium_within_16_ulps() {
    let worst = replay("cartpole", "gymnasium/cartpole_v1.jsonl");
    assert_eq!(
        worst,
        Worst {
            state: 16,
            reward: 0
        }
    );
}

#[test]
fn pendulum_replays_gymnasium_within_8_ulps() {
    let worst = replay("pendulum", "gymnasium/pendulum_v1.jsonl");
    // The reward differs on one recorded input by NumPy's float32 square, one float32
    // ulp off (2.3e-10): 2¹⁷ f64 ulps of the reward.
    assert_eq!(
        worst,
        Worst {
            state: 8,
            reward: 1 << 17
        }
    );
}

#[test]
fn acrobot_replays_gymnasium_within_136_ulps() {
    let worst = replay("acrobot", "gymnasium/acrobot_v1.jsonl");
    assert_eq!(
        worst,
        Worst {
            state: 136,
            reward: 0
        }
    );
}

#[test]
fn mountaincar_continuous_replays_gymnasium_bit_for_bit() {
    // float32 state storage, float32 actions and NumPy 2's promotion rules, exactly:
    // the float32 rounding absorbs the cosine's last bit.
    let worst = replay(
        "mountaincar-continuous",
        "gymnasium/mountaincar_continuous_v0.jsonl",
    );
    assert_eq!(
        worst,
        Worst {
            state: 0,
            reward: 0
        }
    );
}
