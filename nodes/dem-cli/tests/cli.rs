//! The `dem` binary end to end: a membrane run from a prepared packing, and
//! a bad boundary rejected with the key named.

use std::process::Command;

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

/// Prepare a small packing (short preparation), load it under membranes for
/// a few time units: the summary names the boundary and counts membrane
/// grains, and L_x comes from the membranes (not the frozen side walls).
#[test]
fn membrane_run_from_a_packing() {
    let dir = std::env::temp_dir().join(format!("dem-cli-membrane-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let packing = dir.join("packing.json");
    let out = dem()
        .args(["prepare", "--n", "16", "--seed", "3", "--t-start", "-2"])
        .arg("--out")
        .arg(&packing)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = dem()
        .args([
            "run",
            "--boundary",
            "membrane",
            "--k-mem",
            "0.5",
            "--t-max",
            "0.5",
        ])
        .arg("--packing")
        .arg(&packing)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["boundary"], "membrane");
    assert_eq!(summary["k_mem"], 0.5);
    assert_eq!(summary["n"], 16);
    assert!(summary["membrane_grains_start"].as_u64().unwrap() >= 4);
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let first: Vec<f64> = csv
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    let packing: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&packing).unwrap()).unwrap();
    let w = &packing["walls"]["position"];
    let walls_x = w[1].as_f64().unwrap() - w[0].as_f64().unwrap();
    let l_x = first[col("L_x")];
    assert!(
        l_x != walls_x && (l_x - walls_x).abs() < 0.2 * walls_x,
        "{l_x} vs {walls_x}"
    );
    // sigma_x from the membranes' inward force: about 2 k_mem over L_y.
    let sigma_x = first[col("sigma_x")] * first[col("L_y")];
    assert!((sigma_x / (2.0 * 0.5) - 1.0).abs() < 0.1, "{sigma_x}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_boundary_is_rejected_by_name() {
    let out = dem()
        .args(["run", "--n", "16", "--boundary", "sponge"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("`boundary`") && err.contains("sponge"),
        "{err}"
    );
    let out = dem()
        .args(["run", "--n", "16", "--boundary", "membrane", "--k-mem", "0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("`k_mem`"));
}
