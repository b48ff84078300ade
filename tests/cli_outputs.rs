//! The `lario` binary as a careless user or a hostile environment drives it: an `--out` whose
//! write fails or is killed keeps the previous file, write errors say "cannot write", negative
//! numbers are refused by their range, a closed or broken standard output is a non-zero exit
//! with a message (never a panic, never a silent success).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn lario() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lario"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lario-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A short valid history: the forecaster's output for it is some kilobytes of JSON.
fn history(dir: &Path) -> PathBuf {
    let mut text = String::from("ds,y\n");
    for day in 1..=28 {
        text.push_str(&format!("2001-02-{day:02},{}\n", 100 + day % 7));
    }
    let path = dir.join("history.csv");
    std::fs::write(&path, text).unwrap();
    path
}

fn forecast(dir: &Path, scenarios: &str) -> Command {
    forecast_over(dir, scenarios, "24")
}

fn forecast_over(dir: &Path, scenarios: &str, horizon: &str) -> Command {
    let mut command = lario();
    command.args(["forecast", "--history"]).arg(history(dir)).args([
        "--horizon",
        horizon,
        "--scenarios",
        scenarios,
    ]);
    command
}

#[test]
fn a_failed_run_leaves_the_previous_out_file_untouched() {
    let dir = scratch("previous");
    let out = dir.join("result.json");
    std::fs::write(&out, "previous good result\n").unwrap();
    let done = lario()
        .args(["forecast", "--history"])
        .arg(dir.join("missing.csv"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(done.status.code(), Some(1));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "previous good result\n");
}

/// A file-size limit kills the process with SIGXFSZ in the middle of writing: the target keeps
/// its previous content, and no partial file takes its place.
#[cfg(unix)]
#[test]
fn a_run_killed_during_the_write_keeps_the_previous_file() {
    let dir = scratch("killed");
    let out = dir.join("result.json");
    std::fs::write(&out, "previous good result\n").unwrap();
    let mut inner = forecast(&dir, "200");
    inner.arg("--out").arg(&out);
    let program = format!("{:?}", inner.get_program());
    let args: Vec<String> = inner.get_args().map(|a| format!("{a:?}")).collect();
    let status = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -f 4; exec {program} {}", args.join(" ")))
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(!status.success(), "the size limit did not stop the write");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "previous good result\n");
}

#[test]
fn a_write_error_says_cannot_write() {
    let dir = scratch("write-error");
    for out in [dir.join("no/such/folder/result.json"), dir.clone()] {
        let done = forecast(&dir, "3").arg("--out").arg(&out).output().unwrap();
        let stderr = String::from_utf8_lossy(&done.stderr);
        assert_eq!(done.status.code(), Some(1), "{stderr}");
        assert!(stderr.contains("cannot write"), "{stderr}");
        assert!(!stderr.contains("cannot read"), "{stderr}");
    }
}

#[test]
fn a_successful_run_replaces_the_file_whole() {
    let dir = scratch("replace");
    let out = dir.join("result.json");
    std::fs::write(&out, "previous\n").unwrap();
    let done = forecast(&dir, "3").arg("--out").arg(&out).output().unwrap();
    assert!(done.status.success(), "{}", String::from_utf8_lossy(&done.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(serde_json::from_str::<serde_json::Value>(&text).is_ok());
    let names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 2, "a temporary file was left behind: {names:?}");
}

#[test]
fn negative_numbers_are_refused_by_their_range() {
    let dir = scratch("negative");
    for args in [
        &["solve", "--input", "p.json", "--repeat", "-1"][..],
        &["forecast", "--history", "h.csv", "--scenarios", "-1"],
        &["forecast", "--history", "h.csv", "--horizon", "-24"],
    ] {
        let done = lario().current_dir(&dir).args(args).output().unwrap();
        let stderr = String::from_utf8_lossy(&done.stderr);
        assert_eq!(done.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains("is not in"), "{args:?}: {stderr}");
    }
}

#[test]
fn a_forecast_past_the_size_cap_is_refused_before_it_allocates() {
    let dir = scratch("cap");
    let done = forecast_over(&dir, "100000", "8760").output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--scenarios") && stderr.contains("supported"), "{stderr}");
}

#[cfg(unix)]
#[test]
fn a_closed_pipe_is_an_error_with_a_message_not_a_panic() {
    let dir = scratch("pipe");
    let mut child = forecast(&dir, "1000")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Closing the read end at once: the first write gets EPIPE.
    drop(child.stdout.take());
    let done = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("cannot write to standard output"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[cfg(unix)]
#[test]
fn a_closed_standard_output_is_an_error_not_a_silent_success() {
    let dir = scratch("closed");
    let inner = forecast(&dir, "3");
    let program = format!("{:?}", inner.get_program());
    let args: Vec<String> = inner.get_args().map(|a| format!("{a:?}")).collect();
    let done = Command::new("sh")
        .arg("-c")
        .arg(format!("exec {program} {} >&-", args.join(" ")))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("closed"), "{stderr}");
    // Sent to /dev/null on purpose it is a success.
    let done = Command::new("sh")
        .arg("-c")
        .arg(format!("exec {program} {} > /dev/null", args.join(" ")))
        .output()
        .unwrap();
    assert!(done.status.success(), "{}", String::from_utf8_lossy(&done.stderr));
}

#[cfg(unix)]
#[test]
fn a_device_or_a_fifo_as_input_is_refused_at_once() {
    let dir = scratch("device");
    let fifo = dir.join("fifo");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    for input in [Path::new("/dev/zero"), fifo.as_path()] {
        let started = std::time::Instant::now();
        let done = lario().args(["solve", "--input"]).arg(input).output().unwrap();
        let stderr = String::from_utf8_lossy(&done.stderr);
        assert_eq!(done.status.code(), Some(1), "{stderr}");
        assert!(stderr.contains("not a regular file"), "{stderr}");
        assert!(started.elapsed().as_secs() < 10);
    }
}
