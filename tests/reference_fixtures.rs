//! `pegasus sim step` replays transitions recorded from transcriptions of the two
//! flagship simulators' reference code: `helicopter-hover` from RL-Library's
//! Java port of the 2008 RL-Competition code (`HelicopterState.java`, `Helicopter.java`),
//! `bicycle` from RLLib's `RandlovBike.h`, a port of Randløv's `bike.c`. Each file's
//! first line says how it was recorded and what its fields are; the noise is off.
//!
//! Both simulators' elementary functions (`sin`, `cos`, `tan`, `atan`, `asin`,
//! `atan2`) are pegasus-lanes' own (the same bits on every machine and in every lane
//! width), within 1 ulp of the libm the transcriptions were recorded with, so each
//! replays within the worst relative error measured on its fixture. Either way a
//! change that moves one bit of these dynamics shows here. The old body-frame crash
//! test failed 20 of the helicopter's 300 verdicts; the old RLPy-style heading put
//! every one of the bicycle's 200 next states beyond 10⁻⁹.

use crate::common::{fixture, run_with_input};

/// `|got − want| / |want|`, or `|got|` where `want` is 0.
fn relative_error(got: f64, want: f64) -> f64 {
    if want == 0.0 {
        got.abs()
    } else {
        (got - want).abs() / want.abs()
    }
}

fn number(value: &serde_json::Value, what: &str, line: usize) -> f64 {
    value
        .as_f64()
        .unwrap_or_else(|| panic!("line {line}: {what} is not a number: {value}"))
}

/// Feeds every transition of `file` to `sim step --env env`; checks each next state
/// (and, with `rewards`, each reward) within the relative error `tolerance` and each
/// `terminated` exactly. Returns the worst relative error and how many records had
/// ended.
fn replay(env: &str, file: &str, rewards: bool, tolerance: f64) -> (f64, usize) {
    let text = std::fs::read_to_string(fixture(file)).expect("read fixture");
    let mut lines = text.lines();
    let header: serde_json::Value =
        serde_json::from_str(lines.next().expect("a header line")).expect("header is JSON");
    assert_eq!(header["env"], env, "{header}");
    assert_eq!(header["noise"], "off", "{header}");
    let body: Vec<&str> = lines.collect();
    let records: Vec<serde_json::Value> = body
        .iter()
        .map(|l| serde_json::from_str(l).expect("record is JSON"))
        .collect();
    let input: String = body.iter().map(|l| format!("{l}\n")).collect();

    let output = run_with_input(&["sim", "step", "--env", env], &input);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let outputs: Vec<serde_json::Value> = String::from_utf8(output.stdout)
        .expect("UTF-8 output")
        .lines()
        .map(|l| serde_json::from_str(l).expect("output line is JSON"))
        .collect();
    assert_eq!(outputs.len(), records.len(), "one output line per record");

    let mut worst: f64 = 0.0;
    let mut ended = 0;
    for (i, (got, want)) in outputs.iter().zip(&records).enumerate() {
        let line = i + 2;
        let got_state = got["next_state"].as_array().expect("next_state");
        let want_state = want["next_state"].as_array().expect("next_state");
        assert_eq!(got_state.len(), want_state.len(), "line {line}");
        let mut pairs: Vec<(&str, f64, f64)> = got_state
            .iter()
            .zip(want_state)
            .map(|(g, w)| {
                let (g, w) = (number(g, "state", line), number(w, "state", line));
                ("next_state", g, w)
            })
            .collect();
        if rewards {
            let g = number(&got["reward"], "reward", line);
            pairs.push(("reward", g, number(&want["reward"], "reward", line)));
        } else {
            assert!(want["reward"].is_null(), "line {line}: a reward to compare");
        }
        for (what, g, w) in pairs {
            let error = relative_error(g, w);
            assert!(
                error <= tolerance,
                "line {line}: {what} {g} against {w} (relative error {error:e})\n\
                 got {got}\nwant {want}"
            );
            worst = worst.max(error);
        }
        assert_eq!(got["terminated"], want["terminated"], "line {line}: {want}");
        ended += usize::from(want["terminated"] == true);
    }
    eprintln!(
        "{env}: {} transitions, {ended} ended, worst relative error {worst:e}",
        records.len()
    );
    (worst, ended)
}

#[test]
fn the_helicopter_replays_the_2008_competition_code() {
    // 300 transitions, a third near the limits: crashes inside a step, the world-frame
    // limits, the penalty counting this step, and 18 at the 6000th step, which pays 0.
    let (worst, ended) = replay(
        "helicopter-hover",
        "reference/helicopter_hover_2008.jsonl",
        true,
        2.6e-16,
    );
    // Measured: 2.52e-16, about one ulp, on a quaternion component.
    assert!(worst <= 2.6e-16, "worst {worst:e}");
    assert_eq!(ended, 105, "the fixture exercises the crash verdicts");
}

#[test]
fn the_bicycle_replays_randlovs_bike_c() {
    // 200 transitions; the reward constants differ between ports, so only the next
    // state and the verdict are compared. 75 of them move the back tyre to close the
    // frame's length.
    let (worst, _) = replay("bicycle", "reference/bicycle_randlov.jsonl", false, 2.1e-16);
    // Measured: 2.06e-16, one ulp of a heading, from our atan, asin, atan2 and tan
    // against the libm the transcription was recorded with.
    assert!(worst <= 2.1e-16, "worst {worst:e}");
}
