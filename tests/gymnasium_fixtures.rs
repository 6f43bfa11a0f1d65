//! `pegasus sim step` replays transitions recorded from gymnasium 1.4.0 (cartpole and
//! pendulum as given; acrobot and mountain car recorded by `fixtures/gymnasium/record.py`).

use crate::common::{fixture, run_with_input};

/// Feeds every recorded transition of `file` to `sim step --env env` and checks each
/// output number within `tolerance` and `terminated` exactly.
fn replay(env: &str, file: &str, tolerance: f64) {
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

    let mut worst: f64 = 0.0;
    for (i, (got, want)) in outputs.iter().zip(&records).enumerate() {
        let got_state = got["next_state"].as_array().unwrap();
        let want_state = want["next_state"].as_array().unwrap();
        assert_eq!(got_state.len(), want_state.len(), "line {i}");
        let pairs = got_state
            .iter()
            .zip(want_state)
            .chain([(&got["reward"], &want["reward"])]);
        for (g, w) in pairs {
            let error = (g.as_f64().unwrap() - w.as_f64().unwrap()).abs();
            assert!(error <= tolerance, "line {i}: {g} vs {w} in {got} / {want}");
            worst = worst.max(error);
        }
        assert_eq!(got["terminated"], want["terminated"], "line {i}");
    }
    eprintln!(
        "{env}: {} transitions, worst error {worst:e}",
        records.len()
    );
}

#[test]
fn cartpole_replays_gymnasium() {
    replay("cartpole", "gymnasium/cartpole_v1.jsonl", 0.0);
}

#[test]
fn pendulum_replays_gymnasium() {
    // NumPy's float32 square is one ulp off on one recorded input: 2.3e-10.
    replay("pendulum", "gymnasium/pendulum_v1.jsonl", 1e-9);
}

#[test]
fn acrobot_replays_gymnasium() {
    replay("acrobot", "gymnasium/acrobot_v1.jsonl", 1e-9);
}

#[test]
fn mountaincar_continuous_replays_gymnasium_bit_for_bit() {
    // float32 state storage, float32 actions and NumPy 2's promotion rules, exactly.
    replay(
        "mountaincar-continuous",
        "gymnasium/mountaincar_continuous_v0.jsonl",
        0.0,
    );
}
