//! Runs paper-check as a user would and checks its JSON and figures.

use std::process::Command;

const REQUIRED: [&str; 14] = [
    "eq4_as_printed",
    "sigma_max",
    "sigma_min",
    "thm2_bound_um20",
    "thm1_bound_um10",
    "tight_disc_um20",
    "sec5_um20_max_unscaled_wheel_speed",
    "sec5_um20_rod_error_period_1ms",
    "sec5_um10_max_unscaled_wheel_speed",
    "sec5_plan_a_um10_rod_error_per_robot_gamma",
    "sec5_plan_b_um10_rod_error_shared_gamma",
    "sec5_plan_a_um20_switch_wait",
    "sec5_um10_duration_boundary_layer",
    "sec5_um20_rod_error_grows_with_period",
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
        for key in [
            "claim",
            "paper",
            "reproduced",
            "tolerance",
            "verdict",
            "pass",
        ] {
            assert!(row.get(key).is_some(), "{id} lacks {key}");
        }
        assert!(
            row["reproduced"].as_f64().is_some_and(f64::is_finite),
            "{id}"
        );
    }
    // The two printed numbers that are off are reported as slips, with the corrected value.
    for id in ["thm2_bound_um20", "thm1_bound_um10"] {
        let row = rows.iter().find(|r| r["id"] == id).expect("row");
        assert!(
            row["verdict"]
                .as_str()
                .is_some_and(|v| v.starts_with("paper slip")),
            "{id}: {}",
            row["verdict"]
        );
    }
    // Rows with no number in the paper show none.
    for id in ["sigma_max", "sigma_min", "sec5_um20_min_gamma"] {
        let row = rows.iter().find(|r| r["id"] == id).expect("row");
        assert!(row["paper"].is_null(), "{id}: {}", row["paper"]);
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

/// The table a user reads fits a 100-column terminal, gives each row's criterion in words
/// and its claim below it, and lists the figure files it wrote, each of which exists.
#[test]
fn the_table_fits_100_columns_and_lists_its_figures() {
    let dir = std::env::temp_dir().join(format!("paper-check-table-{}", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_paper-check"))
        .arg("--out")
        .arg(&dir)
        .output()
        .expect("paper-check runs");
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).expect("text");
    for line in text.lines() {
        assert!(
            line.chars().count() <= 100,
            "{} columns: {line}",
            line.len()
        );
    }
    let rows: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("PASS ") || l.starts_with("FAIL "))
        .collect();
    assert!(rows.len() >= REQUIRED.len());
    for row in &rows {
        assert!(
            ["within ", "at most ", "at least "]
                .iter()
                .any(|c| row.contains(c)),
            "no criterion: {row}"
        );
    }
    for id in REQUIRED {
        assert!(
            rows.iter().any(|r| r.split_whitespace().nth(1) == Some(id)),
            "{id}"
        );
    }
    let listed: Vec<&str> = text
        .lines()
        .skip_while(|l| *l != "figures written:")
        .skip(1)
        .map(str::trim)
        .collect();
    assert!(listed.len() >= 4, "{listed:?}");
    for f in listed {
        assert!(
            std::fs::metadata(f).is_ok_and(|m| m.len() > 0),
            "{f} not written"
        );
        assert!(std::path::Path::new(f).starts_with(&dir), "{f}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
