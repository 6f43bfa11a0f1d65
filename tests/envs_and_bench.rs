//! `envs` and `bench`: what they list and measure.

use crate::common::{number, run, run_json};

#[test]
fn envs_lists_every_environment_with_its_dimensions() {
    let output = run(&["envs", "--json"]);
    assert!(output.status.success());
    let rows: Vec<serde_json::Value> = String::from_utf8_lossy(&output.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object a line"))
        .collect();
    let ids: Vec<&str> = rows.iter().map(|r| r["id"].as_str().unwrap()).collect();
    let registered: Vec<&str> = pegasus_envs::ENVIRONMENTS.iter().map(|e| e.id).collect();
    assert_eq!(ids, registered);
    assert_eq!(ids[0], "cartpole");
    let cartpole = &rows[0];
    assert_eq!(
        (
            cartpole["state_dim"].as_u64(),
            cartpole["observation_dim"].as_u64()
        ),
        (Some(4), Some(4))
    );
    assert_eq!(
        (
            cartpole["action_kind"].as_str(),
            cartpole["actions"].as_u64()
        ),
        (Some("discrete"), Some(2))
    );
    assert_eq!(rows[5]["observation_dim"], 12);
    let text = run(&["envs"]);
    assert_eq!(String::from_utf8_lossy(&text.stdout).lines().count(), 7);
}

#[test]
fn bench_measures_every_backend_on_the_same_bits() {
    let report = run_json(&[
        "bench",
        "--scenarios",
        "64",
        "--horizon",
        "20",
        "--candidates",
        "4",
        "--repeats",
        "1",
        "--round-trips",
        "5",
        "--farm-workers",
        "1,2",
        "--threads",
        "2",
        "--json",
    ]);
    // The balancing policy never drops the pole in 20 steps: 4 × 64 × 20 steps.
    assert_eq!(report["steps_per_batch"], 4 * 64 * 20);
    let rows = report["results"].as_array().unwrap();
    let backends: Vec<(&str, u64)> = rows
        .iter()
        .map(|r| {
            (
                r["backend"].as_str().unwrap(),
                r["workers"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        backends,
        [("inproc", 1), ("inproc", 2), ("farm", 1), ("farm", 2)]
    );
    for row in rows {
        assert_eq!(row["identical_to_serial"], true);
        assert!(number(row, "steps_per_second") > 0.0);
    }
    assert_eq!(number(&rows[0], "speedup_over_serial"), 1.0);
    assert!(
        rows[2]["overhead_seconds"].is_number(),
        "the farm reports its overhead"
    );
    // A farm's batch is at least its request and one result per worker; threads
    // send no messages.
    assert!(rows[0]["messages_per_batch"].is_null());
    for row in &rows[2..] {
        let workers = row["workers"].as_u64().unwrap();
        assert!(
            number(row, "messages_per_batch") >= (1 + workers) as f64,
            "{row}"
        );
    }
    let trips = report["empty_batch_round_trip"].as_array().unwrap();
    assert_eq!(trips.len(), 2);
    assert!(number(&trips[0], "median_us") > 0.0);
}

#[test]
fn bench_kernels_prints_one_row_per_environment_and_kernel() {
    let rows = run_json(&[
        "bench",
        "--kernels",
        "--env",
        "cartpole",
        "--scenarios",
        "9",
        "--candidates",
        "2",
        "--repeats",
        "1",
        "--json",
    ]);
    let rows = rows.as_array().expect("an array of rows");
    let isas: Vec<&str> = rows.iter().map(|r| r["isa"].as_str().unwrap()).collect();
    let available: Vec<&str> = pegasus_core::Isa::available()
        .iter()
        .map(|isa| isa.name())
        .collect();
    assert_eq!(
        isas, available,
        "scalar first, then every ISA this CPU has: {rows:?}"
    );
    for row in rows {
        assert_eq!(row["env"], "cartpole");
        let scalar = row["isa"] == "scalar";
        assert_eq!(row["kernel"], if scalar { "scalar" } else { "lanes" });
        assert!(row["steps_per_second"].as_f64().unwrap() > 0.0, "{row}");
    }
    assert_eq!(rows[0]["speedup_over_scalar"].as_f64().unwrap(), 1.0);
    let refused = run(&["bench", "--kernels", "--policy", "p.json"]);
    assert_eq!(refused.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("--policy") && stderr.lines().count() == 1,
        "{stderr}"
    );
}
