//! Runs paper-check as a user would and checks its JSON and figures.

use std::process::Command;

const REQUIRED: [&str; 12] = [
    "sigma_max",
    "sigma_min",
    "thm2_bound_um20",
    "thm1_bound_um10",
    "tight_disc_um20",
    "sec5_um20_max_wheel_speed",
    "sec5_um20_max_rod_error",
    "sec5_um10_max_wheel_speed",
    "sec5_um10_rod_error_per_robot_gamma",
    "sec5_um10_rod_error_shared_gamma",
    "sec5_um10_duration_sign",
    "sec5_um10_duration_boundary_layer",
];

#[test]
fn json_has_every_required_row_and_all_pass() {
    let dir = std::env::temp_dir().join(format!("paper-check-test-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_paper-check"))
        .args(["--json", "--out"])
        .arg(&dir)
        .output()
        .expect("paper-check runs");
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let rows = v["rows"].as_array().expect("a rows array");
    for id in REQUIRED {
        let row = rows
            .iter()
            .find(|r| r["id"] == id)
            .unwrap_or_else(|| panic!("row {id} missing"));
        for key in ["claim", "paper", "reproduced", "tolerance", "pass"] {
            assert!(row.get(key).is_some(), "{id} lacks {key}");
        }
        assert!(
            row["reproduced"].as_f64().is_some_and(f64::is_finite),
            "{id}"
        );
    }
    let failed: Vec<_> = rows
        .iter()
        .filter(|r| r["pass"] != true)
        .map(|r| r["id"].clone())
        .collect();
    assert!(failed.is_empty(), "failed rows: {failed:?}");
    for fig in [
        "fig2_reachable_set.svg",
        "fig4_rod.svg",
        "fig6_wheel_speeds_um20.svg",
        "fig7_wheel_speeds_um10.svg",
    ] {
        let text = std::fs::read_to_string(dir.join(fig)).expect("figure written");
        assert!(
            text.starts_with("<svg") && text.contains("polyline"),
            "{fig} is not a plot"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
