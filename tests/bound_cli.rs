//! `lario bound` from the command line: the JSON and CSV it writes, a sweep, and the exit
//! status and message of bad input. The runs on the record skip without the data folder.

use std::path::PathBuf;
use std::process::Command;

fn lario() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lario"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lario-bound-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn have_data() -> bool {
    let dir = lario::data::data_dir();
    let present = lario::data::data_available(&dir);
    if !present {
        eprintln!(
            "skipped: no Lake Como data at {} (set LARIO_DATA)",
            dir.display()
        );
    }
    present
}

#[test]
fn a_window_writes_its_plan_and_summary() {
    if !have_data() {
        return;
    }
    let dir = scratch("window");
    let (out, csv) = (dir.join("bound.json"), dir.join("plan.csv"));
    let status = lario()
        .args(["bound", "--start", "2010-05-01", "--days", "20", "--quiet"])
        .args(["--flood-weights", "1e3,1e6"])
        .arg("--out")
        .arg(&out)
        .arg("--csv")
        .arg(&csv)
        .status()
        .unwrap();
    assert!(status.success());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let runs = json["windows"][0]["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    for run in runs {
        assert_eq!(run["replay_check"]["passed"], true, "{run}");
        assert_eq!(run["plan"].as_array().unwrap().len(), 20);
        let j = run["replayed"]["total"].as_f64().unwrap();
        assert!(j <= run["baselines"]["historical"]["total"].as_f64().unwrap());
        assert!(j <= run["baselines"]["sop"]["total"].as_f64().unwrap());
    }
    assert_eq!(json["summary"].as_array().unwrap().len(), 2);
    // The observed level of 1 May 2010 is the default start.
    assert!(json["windows"][0]["level_start_m"]
        .as_f64()
        .unwrap()
        .is_finite());
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1 + 2 * 20);
    assert!(lines[0].starts_with("window_start,flood_weight,date,regime"));
    assert!(
        lines[1].starts_with("2010-05-01,1000,2010-05-01,controlled,"),
        "{}",
        lines[1]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_exits_2_with_one_line_naming_it() {
    let with_data = have_data();
    let cases: Vec<(Vec<&str>, &str, bool)> = vec![
        (
            vec!["--start", "2010-01-01", "--days", "0"],
            "--days 0",
            false,
        ),
        (
            vec!["--start", "2010-13-01", "--days", "5"],
            "--start",
            false,
        ),
        (
            vec!["--years", "test", "--flood-weights", "1,x"],
            "not a number",
            false,
        ),
        (vec!["--start", "1900-01-01", "--days", "5"], "covers", true),
        (
            vec![
                "--start",
                "2010-01-01",
                "--days",
                "5",
                "--flood-weight",
                "-1",
            ],
            "flood_weight",
            true,
        ),
        (
            vec!["--start", "2010-01-01", "--days", "5", "--sop-margin", "-1"],
            "margin",
            true,
        ),
    ];
    for (args, needle, needs_data) in cases {
        if needs_data && !with_data {
            continue;
        }
        let output = lario().arg("bound").args(&args).output().unwrap();
        assert_eq!(output.status.code(), Some(2), "{args:?}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            stderr.starts_with("lario bound: ") && stderr.contains(needle),
            "{args:?}: {stderr}"
        );
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
    }
    // --start without --days is a usage error from the argument parser.
    let output = lario()
        .args(["bound", "--start", "2010-01-01"])
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
}
