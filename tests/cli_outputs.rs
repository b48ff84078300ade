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
    command
        .args(["forecast", "--history"])
        .arg(history(dir))
        .args(["--horizon", horizon, "--scenarios", scenarios]);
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
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        "previous good result\n"
    );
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
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        "previous good result\n"
    );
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
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(serde_json::from_str::<serde_json::Value>(&text).is_ok());
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        names.len(),
        2,
        "a temporary file was left behind: {names:?}"
    );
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
    assert!(
        stderr.contains("--scenarios") && stderr.contains("supported"),
        "{stderr}"
    );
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
    assert!(
        stderr.contains("cannot write to standard output"),
        "{stderr}"
    );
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
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
}

#[cfg(unix)]
#[test]
fn a_device_or_a_fifo_as_input_is_refused_at_once() {
    let dir = scratch("device");
    let fifo = dir.join("fifo");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    for input in [Path::new("/dev/zero"), fifo.as_path()] {
        let started = std::time::Instant::now();
        let done = lario()
            .args(["solve", "--input"])
            .arg(input)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&done.stderr);
        assert_eq!(done.status.code(), Some(1), "{stderr}");
        assert!(stderr.contains("not a regular file"), "{stderr}");
        assert!(started.elapsed().as_secs() < 10);
    }
}

/// Killed by SIGKILL or SIGINT at moments spread over a run that writes an 8.7 MB `--out`
/// (K = 2000, H = 168): after each kill the target holds the previous content or the whole new
/// document, never a partial or empty file.
#[cfg(unix)]
#[test]
fn a_run_killed_by_a_signal_at_any_moment_leaves_the_previous_or_the_whole_file() {
    let dir = scratch("signals");
    let out = dir.join("result.json");
    let mut killed = 0;
    for signal in ["KILL", "INT"] {
        for delay_ms in [30u64, 120, 250, 400, 600, 900] {
            std::fs::write(&out, "previous good result\n").unwrap();
            let mut child = forecast_over(&dir, "2000", "168")
                .arg("--out")
                .arg(&out)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
            std::thread::sleep(std::time::Duration::from_millis(delay_ms));
            let _ = Command::new("kill")
                .args(["-s", signal, &child.id().to_string()])
                .status()
                .unwrap();
            let status = child.wait().unwrap();
            if !status.success() {
                killed += 1;
            }
            let text = std::fs::read_to_string(&out).unwrap();
            if text != "previous good result\n" {
                let document: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| {
                    panic!(
                        "SIG{signal} after {delay_ms} ms left a partial file ({} bytes): {e}",
                        text.len()
                    )
                });
                assert!(document.is_object(), "SIG{signal} after {delay_ms} ms");
                assert!(status.success(), "a killed run replaced the file");
            }
        }
    }
    assert!(
        killed >= 2,
        "only {killed} of 12 runs were killed before they finished"
    );
}

/// A tiny deterministic generator for the mutations below (SplitMix64).
fn mix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// `text` with a few random deletions, insertions of hostile pieces and byte changes.
fn mutate(text: &str, state: &mut u64) -> Vec<u8> {
    let pieces: [&[u8]; 12] = [
        b"\n",
        b",",
        b"nan",
        b"-1e400",
        b"1e308",
        b"\"",
        b"{",
        b"]",
        b"[[]]",
        b"\xff",
        b"-0",
        b"9999-99-99",
    ];
    let mut bytes = text.as_bytes().to_vec();
    for _ in 0..1 + mix(state) % 4 {
        let at = (mix(state) as usize) % bytes.len().max(1);
        match mix(state) % 3 {
            0 if at < bytes.len() => {
                bytes.remove(at);
            }
            1 => {
                let piece = pieces[(mix(state) as usize) % pieces.len()];
                bytes.splice(at..at, piece.iter().copied());
            }
            _ if at < bytes.len() => bytes[at] = mix(state) as u8,
            _ => {}
        }
    }
    bytes
}

/// The binary itself on malformed PROBLEM.json and history CSV files (the fuzz suite's
/// mutations, 40 of each, through the real argument parsing, reading and output): every run
/// ends with exit status 0, 1 or 2, never a signal or a panic, and a failure is one line on
/// standard error naming the command.
#[test]
fn malformed_input_files_through_the_binary_are_an_error_or_a_result_never_a_crash() {
    let dir = scratch("malformed");
    let problem = r#"{"storage0_m3": 1.0e8, "dt_s": 3600, "scenarios_m3s": [[100, 100, 100], [150, 140, 130]], "demand_m3s": [180, 180, 180], "release_min_m3s": 0, "release_max_m3s": 491.61, "storage_min_m3": 4.377e7, "storage_max_m3": 2.53866e8, "c": 1e-4, "lambda": 1, "cost": "norm"}"#;
    let history = std::fs::read_to_string(self::history(&dir)).unwrap();
    let mut state = 0x11_2026;
    let (mut results, mut errors) = (0, 0);
    for case in 0..80 {
        let (command, name, seed_text) = if case % 2 == 0 {
            ("solve", "problem.json", problem)
        } else {
            ("forecast", "bad.csv", history.as_str())
        };
        let path = dir.join(name);
        let bytes = if case < 2 {
            seed_text.as_bytes().to_vec()
        } else {
            mutate(seed_text, &mut state)
        };
        std::fs::write(&path, &bytes).unwrap();
        let mut run = lario();
        if command == "solve" {
            run.args(["solve", "--input"]).arg(&path);
        } else {
            run.args(["forecast", "--history"]).arg(&path).args([
                "--horizon",
                "24",
                "--scenarios",
                "3",
            ]);
        }
        let done = run.output().unwrap();
        let stderr = String::from_utf8_lossy(&done.stderr);
        let input = String::from_utf8_lossy(&bytes);
        match done.status.code() {
            Some(0) => {
                results += 1;
                assert!(
                    serde_json::from_slice::<serde_json::Value>(&done.stdout).is_ok(),
                    "{command} on {input:?}"
                );
            }
            Some(1 | 2) => {
                errors += 1;
                assert!(
                    stderr.starts_with(&format!("lario {command}: ")),
                    "{command} on {input:?}: {stderr}"
                );
                assert_eq!(
                    stderr.trim_end().lines().count(),
                    1,
                    "{command} on {input:?}: {stderr}"
                );
            }
            other => panic!(
                "{command} on {input:?} ended with {other:?} ({:?}): {stderr}",
                done.status
            ),
        }
        assert!(
            !stderr.contains("panicked"),
            "{command} on {input:?}: {stderr}"
        );
        if case < 2 {
            assert_eq!(
                done.status.code(),
                Some(0),
                "the unmutated {name} must work: {stderr}"
            );
        }
    }
    assert!(
        errors > 20 && results >= 2,
        "{errors} errors, {results} results"
    );
}
