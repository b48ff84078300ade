//! The `lario` binary as a careless user or a hostile environment drives it: an `--out` whose
//! write fails or is killed keeps the previous file and leaves no temporary one, `--out` never
//! clobbers what lario does not own (devices, FIFOs, links, other users' and hard-linked
//! files), write errors say "cannot write", counts and negative numbers are refused by their
//! range, inputs are regular files or standard input, a closed or broken standard output is a
//! non-zero exit with a message (never a panic, never a silent success).
//!
//! The tests that need device nodes make them with mknod in a scratch folder (never the system's
//! /dev), and those and the other-user cases need root: without it they say so and pass.

use std::os::unix::fs::{FileTypeExt, MetadataExt, PermissionsExt};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn lario() -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_lario"));
    with_default_signals(&mut command);
    command
}

/// Children start with SIGINT and SIGTERM at their default action whatever this test process
/// inherited: a shell that starts the tests in the background without job control (`make test &`,
/// nohup) leaves SIGINT ignored, the children would inherit that, and lario rightly keeps an
/// ignored signal ignored (lario::cli_io::interrupt::install), so a test that signals a child
/// would see it finish instead.
fn with_default_signals(command: &mut Command) -> &mut Command {
    // SAFETY: signal(2) is async-signal-safe, so it may run between fork and exec.
    unsafe {
        command.pre_exec(|| {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            libc::signal(libc::SIGTERM, libc::SIG_DFL);
            Ok(())
        })
    }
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

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
}

/// A device node `name` in `dir` (`kind` libc::S_IFCHR or S_IFBLK), or None, said, without
/// root (mknod needs it).
fn device_node(
    dir: &Path,
    name: &str,
    kind: libc::mode_t,
    major: u32,
    minor: u32,
) -> Option<PathBuf> {
    if !is_root() {
        eprintln!("skipped: making the device node {name} needs root");
        return None;
    }
    let path = dir.join(name);
    let c_path = std::ffi::CString::new(path.to_str().unwrap()).unwrap();
    // SAFETY: a live C string.
    let made = unsafe { libc::mknod(c_path.as_ptr(), kind | 0o666, libc::makedev(major, minor)) };
    assert_eq!(made, 0, "mknod {name}: {}", std::io::Error::last_os_error());
    Some(path)
}

fn fifo(dir: &Path, name: &str) -> PathBuf {
    let path = dir.join(name);
    assert!(Command::new("mkfifo")
        .arg(&path)
        .status()
        .unwrap()
        .success());
    path
}

fn run(command: &mut Command) -> (Option<i32>, String) {
    let done = command.output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{stderr}");
    (done.status.code(), stderr)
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

/// A file-size limit makes the write fail with EFBIG (SIGXFSZ is ignored): an error like any
/// other write error, the target keeps its previous content and no temporary file is left.
#[cfg(unix)]
#[test]
fn a_file_size_limit_is_a_write_error_that_keeps_the_previous_file() {
    let dir = scratch("killed");
    let out = dir.join("result.json");
    std::fs::write(&out, "previous good result\n").unwrap();
    let mut inner = forecast(&dir, "200");
    inner.arg("--out").arg(&out);
    let program = format!("{:?}", inner.get_program());
    let args: Vec<String> = inner.get_args().map(|a| format!("{a:?}")).collect();
    let done = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -f 4; exec {program} {}", args.join(" ")))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(1), "{:?}: {stderr}", done.status);
    assert!(
        stderr.starts_with("lario forecast: cannot write") && stderr.contains("File too large"),
        "{stderr}"
    );
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        "previous good result\n"
    );
    assert_eq!(names(&dir), ["history.csv", "result.json"]);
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
        stderr.contains("--scenario-count") && stderr.contains("supported"),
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

/// `lario solve --input` and `lario forecast --history` refuse a FIFO (which would wait for a
/// writer for ever), a character device (`/dev/zero` never ends; a node made here) and a
/// folder, at once.
#[cfg(unix)]
#[test]
fn a_device_a_fifo_or_a_folder_as_input_is_refused_at_once() {
    let dir = scratch("device");
    let mut inputs = vec![fifo(&dir, "fifo"), dir.clone()];
    inputs.extend(device_node(&dir, "zero", libc::S_IFCHR, 1, 5));
    for input in &inputs {
        for option in ["solve --input", "forecast --history"] {
            let started = Instant::now();
            let mut command = lario();
            command.args(option.split(' ')).arg(input);
            let (code, stderr) = run(&mut command);
            assert_eq!(code, Some(1), "{option} {input:?}: {stderr}");
            assert!(
                stderr.contains("cannot read")
                    && (stderr.contains("not a regular file") || stderr.contains("folder")),
                "{option} {input:?}: {stderr}"
            );
            assert!(started.elapsed() < Duration::from_secs(10));
        }
    }
}

/// `-` is standard input for `--input` and `--history`, and so is `/dev/stdin`; an endless
/// standard input (a zero device) stops at the 256 MiB cap with an error, promptly.
#[cfg(unix)]
#[test]
fn standard_input_is_read_for_a_dash_up_to_the_size_cap() {
    let dir = scratch("stdin");
    let history_text = std::fs::read(history(&dir)).unwrap();
    let problem =
        br#"{"storage0_m3": 1.0e8, "dt_s": 3600, "scenarios_m3s": [[100, 100], [150, 140]],
        "demand_m3s": [180, 180], "release_min_m3s": 0, "release_max_m3s": 491.61,
        "storage_min_m3": 4.377e7, "storage_max_m3": 2.53866e8, "c": 1e-4, "lambda": 1}"#;
    let cases: [(&[&str], &[u8]); 4] = [
        (&["solve", "--input", "-"], problem),
        (&["solve", "--input", "/dev/stdin"], problem),
        (
            &[
                "forecast",
                "--scenarios",
                "3",
                "--horizon",
                "24",
                "--history",
                "-",
            ],
            &history_text,
        ),
        (
            &[
                "forecast",
                "--scenarios",
                "3",
                "--horizon",
                "24",
                "--history",
                "/dev/stdin",
            ],
            &history_text,
        ),
    ];
    for (args, input) in cases {
        let mut child = lario()
            .args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut stdin = child.stdin.take().unwrap();
        let input = input.to_vec();
        let feeder = std::thread::spawn(move || {
            use std::io::Write;
            stdin.write_all(&input).unwrap();
        });
        let done = child.wait_with_output().unwrap();
        feeder.join().unwrap();
        let stderr = String::from_utf8_lossy(&done.stderr);
        assert!(done.status.success(), "{args:?}: {stderr}");
        let document: serde_json::Value = serde_json::from_slice(&done.stdout).unwrap();
        assert!(document.is_object(), "{args:?}");
    }
    if let Some(zero) = device_node(&dir, "zero", libc::S_IFCHR, 1, 5) {
        for option in ["solve --input", "forecast --history"] {
            let started = Instant::now();
            let mut command = lario();
            command
                .args(option.split(' '))
                .arg("-")
                .stdin(std::fs::File::open(&zero).unwrap());
            let (code, stderr) = run(&mut command);
            assert_eq!(code, Some(1), "{option}: {stderr}");
            assert!(
                stderr.contains("more than the 268435456 bytes accepted"),
                "{option}: {stderr}"
            );
            assert!(started.elapsed() < Duration::from_secs(60));
        }
    }
}

/// Killed by SIGKILL, SIGINT or SIGTERM at moments spread over a run that writes an 8.7 MB
/// `--out` (K = 2000, H = 168): after each kill the target holds the previous content or the
/// whole new document, never a partial or empty file, and no temporary file is left (the
/// temporary has no name while it is written, SIGKILL included).
#[cfg(unix)]
#[test]
fn a_run_killed_by_a_signal_at_any_moment_leaves_the_previous_or_the_whole_file() {
    let dir = scratch("signals");
    let out = dir.join("result.json");
    let mut killed = 0;
    for signal in ["KILL", "INT", "TERM"] {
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
                // Whole; a signal may come after the rename, before the process ends.
                assert!(document.is_object(), "SIG{signal} after {delay_ms} ms");
            }
            assert_eq!(
                names(&dir),
                ["history.csv", "result.json"],
                "SIG{signal} after {delay_ms} ms left a file behind"
            );
        }
    }
    assert!(
        killed >= 3,
        "only {killed} of 18 runs were killed before they finished"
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

// ---------------------------------------------------------------------------------------------
// `--out` never clobbers what lario does not own
// ---------------------------------------------------------------------------------------------

/// A forecast small enough to be quick, writing to `out`.
fn small_forecast_to(dir: &Path, out: &Path) -> Command {
    let mut command = forecast(dir, "3");
    command.arg("--out").arg(out);
    command
}

/// A character device at `--out` is written through and stays the same device node:
/// a null device takes the output (exit 0), a full device is a write error (exit 1).
#[test]
fn a_character_device_at_out_is_written_through_and_stays_a_device() {
    let dir = scratch("char-device");
    let (Some(null), Some(full)) = (
        device_node(&dir, "null", libc::S_IFCHR, 1, 3),
        device_node(&dir, "full", libc::S_IFCHR, 1, 7),
    ) else {
        return;
    };
    let (code, stderr) = run(&mut small_forecast_to(&dir, &null));
    assert_eq!(code, Some(0), "{stderr}");
    let (code, stderr) = run(&mut small_forecast_to(&dir, &full));
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("cannot write") && stderr.contains("No space left on device"),
        "{stderr}"
    );
    for (node, minor) in [(&null, 3), (&full, 7)] {
        let metadata = std::fs::symlink_metadata(node).unwrap();
        assert!(
            metadata.file_type().is_char_device(),
            "{node:?} was replaced"
        );
        assert_eq!(metadata.rdev(), libc::makedev(1, minor));
    }
    assert_eq!(names(&dir), ["full", "history.csv", "null"]);
}

/// A FIFO at `--out` feeds its reader the whole document and stays a FIFO; with no reader it
/// is refused at once instead of waiting for one.
#[test]
fn a_fifo_at_out_feeds_its_reader_and_without_one_is_refused_at_once() {
    let dir = scratch("fifo-out");
    let pipe = fifo(&dir, "pipe");
    let started = Instant::now();
    let (code, stderr) = run(&mut small_forecast_to(&dir, &pipe));
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("no process is reading"), "{stderr}");
    assert!(started.elapsed() < Duration::from_secs(30));
    let reader = {
        let pipe = pipe.clone();
        std::thread::spawn(move || std::fs::read(pipe).unwrap())
    };
    // The reader's open waits for a writer; lario's open fails until the reader is there.
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let (code, stderr) = run(&mut small_forecast_to(&dir, &pipe));
        if code == Some(0) {
            break;
        }
        assert!(
            stderr.contains("no process is reading") && Instant::now() < deadline,
            "{stderr}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let document: serde_json::Value = serde_json::from_slice(&reader.join().unwrap()).unwrap();
    assert!(document["samples"].is_array());
    assert!(std::fs::symlink_metadata(&pipe)
        .unwrap()
        .file_type()
        .is_fifo());
}

/// A symbolic link at `--out` (a relative chain of two) has its target replaced, with the
/// target's mode kept, and stays a link; a link to nothing creates its target.
#[test]
fn a_link_at_out_has_its_target_replaced_and_stays_a_link() {
    let dir = scratch("link-out");
    std::fs::create_dir(dir.join("real")).unwrap();
    let target = dir.join("real/result.json");
    std::fs::write(&target, "previous\n").unwrap();
    std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o640)).unwrap();
    std::os::unix::fs::symlink("real/result.json", dir.join("first")).unwrap();
    std::os::unix::fs::symlink("first", dir.join("second")).unwrap();
    let (code, stderr) = run(&mut small_forecast_to(&dir, &dir.join("second")));
    assert_eq!(code, Some(0), "{stderr}");
    let text = std::fs::read_to_string(&target).unwrap();
    assert!(serde_json::from_str::<serde_json::Value>(&text).is_ok());
    assert_eq!(std::fs::metadata(&target).unwrap().mode() & 0o7777, 0o640);
    for link in ["first", "second"] {
        assert!(std::fs::symlink_metadata(dir.join(link))
            .unwrap()
            .file_type()
            .is_symlink());
    }
    std::os::unix::fs::symlink("real/new.json", dir.join("dangling")).unwrap();
    let (code, stderr) = run(&mut small_forecast_to(&dir, &dir.join("dangling")));
    assert_eq!(code, Some(0), "{stderr}");
    assert!(dir.join("real/new.json").is_file());
    assert!(std::fs::symlink_metadata(dir.join("dangling"))
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(names(&dir.join("real")), ["new.json", "result.json"]);
}

/// A replaced file keeps its mode (a 0600 file stays 0600, not the umask's 0644) and, when
/// root replaces another user's file, its owner and group.
#[test]
fn a_replaced_file_keeps_its_mode_and_owner() {
    let dir = scratch("mode");
    let out = dir.join("result.json");
    for mode in [0o600, 0o640, 0o604] {
        std::fs::write(&out, "previous\n").unwrap();
        std::fs::set_permissions(&out, std::fs::Permissions::from_mode(mode)).unwrap();
        let (code, stderr) = run(&mut small_forecast_to(&dir, &out));
        assert_eq!(code, Some(0), "{stderr}");
        assert_eq!(std::fs::metadata(&out).unwrap().mode() & 0o7777, mode);
    }
    if !is_root() {
        eprintln!("skipped: the owner case needs root");
        return;
    }
    std::os::unix::fs::chown(&out, Some(65534), Some(65534)).unwrap();
    let (code, stderr) = run(&mut small_forecast_to(&dir, &out));
    assert_eq!(code, Some(0), "{stderr}");
    let metadata = std::fs::metadata(&out).unwrap();
    assert_eq!((metadata.uid(), metadata.gid()), (65534, 65534));
    assert!(std::fs::read_to_string(&out).unwrap().starts_with('{'));
    assert_eq!(names(&dir), ["history.csv", "result.json"]);
}

/// A file with another hard link is refused: a replacement would leave the other name with the
/// previous content. Both names keep it.
#[test]
fn a_hard_linked_file_at_out_is_refused_and_both_names_keep_their_content() {
    let dir = scratch("hard-link");
    let out = dir.join("result.json");
    std::fs::write(&out, "previous\n").unwrap();
    std::fs::hard_link(&out, dir.join("other-name.json")).unwrap();
    let (code, stderr) = run(&mut small_forecast_to(&dir, &out));
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("2 hard links"), "{stderr}");
    for name in ["result.json", "other-name.json"] {
        assert_eq!(
            std::fs::read_to_string(dir.join(name)).unwrap(),
            "previous\n"
        );
    }
    assert_eq!(std::fs::metadata(&out).unwrap().nlink(), 2);
    assert_eq!(
        names(&dir),
        ["history.csv", "other-name.json", "result.json"]
    );
}

/// A block device and a socket at `--out` are refused and stay what they were.
#[test]
fn a_block_device_or_a_socket_at_out_is_refused() {
    let dir = scratch("block");
    let socket = dir.join("socket");
    let _listener = std::os::unix::net::UnixListener::bind(&socket).unwrap();
    let mut cases = vec![(socket, "socket")];
    cases.extend(
        device_node(&dir, "block", libc::S_IFBLK, 7, 250).map(|path| (path, "block device")),
    );
    for (path, kind) in cases {
        let (code, stderr) = run(&mut small_forecast_to(&dir, &path));
        assert_eq!(code, Some(1), "{stderr}");
        assert!(stderr.contains(&format!("it is a {kind}")), "{stderr}");
        let now = std::fs::symlink_metadata(&path).unwrap().file_type();
        assert!(
            now.is_socket() || now.is_block_device(),
            "{path:?} was replaced"
        );
    }
}

/// As a user other than root (nobody, uid 65534), in a folder that user may write: a file it
/// may not write (root's 0644) and a file it may write but does not own (root's 0666, whose
/// replacement could not be given root as owner) are refused, untouched, with no temporary
/// file left; its own read-only file (0444) too. Root itself may write a read-only file in
/// place, so it may replace one (keeping its mode 0444).
#[test]
fn a_file_the_process_could_not_have_written_in_place_is_refused() {
    if !is_root() {
        eprintln!("skipped: running lario as another user needs root");
        return;
    }
    let dir = scratch("not-ours");
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
    let history = history(&dir);
    let as_nobody = |out: &Path| {
        let mut command = lario();
        command
            .args([
                "forecast",
                "--scenarios",
                "3",
                "--horizon",
                "24",
                "--history",
            ])
            .arg(&history)
            .arg("--out")
            .arg(out)
            .uid(65534)
            .gid(65534);
        run(&mut command)
    };
    let read_only = dir.join("root-0644.json");
    let foreign = dir.join("root-0666.json");
    let own_read_only = dir.join("nobody-0444.json");
    for (path, mode) in [
        (&read_only, 0o644),
        (&foreign, 0o666),
        (&own_read_only, 0o444),
    ] {
        std::fs::write(path, "previous\n").unwrap();
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode)).unwrap();
    }
    std::os::unix::fs::chown(&own_read_only, Some(65534), Some(65534)).unwrap();
    for (path, needle) in [
        (&read_only, "Permission denied"),
        (&foreign, "belongs to user 0"),
        (&own_read_only, "Permission denied"),
    ] {
        let (code, stderr) = as_nobody(path);
        assert_eq!(code, Some(1), "{path:?}: {stderr}");
        assert!(
            stderr.contains("cannot write") && stderr.contains(needle),
            "{path:?}: {stderr}"
        );
        assert_eq!(std::fs::read_to_string(path).unwrap(), "previous\n");
    }
    // A new file in the folder is the user's own.
    let (code, stderr) = as_nobody(&dir.join("new.json"));
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(
        std::fs::metadata(dir.join("new.json")).unwrap().uid(),
        65534
    );
    let root_read_only = dir.join("root-0444.json");
    std::fs::write(&root_read_only, "previous\n").unwrap();
    std::fs::set_permissions(&root_read_only, std::fs::Permissions::from_mode(0o444)).unwrap();
    let (code, stderr) = run(&mut small_forecast_to(&dir, &root_read_only));
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(
        std::fs::metadata(&root_read_only).unwrap().mode() & 0o7777,
        0o444
    );
    assert_eq!(
        names(&dir),
        [
            "history.csv",
            "new.json",
            "nobody-0444.json",
            "root-0444.json",
            "root-0644.json",
            "root-0666.json"
        ]
    );
}

// ---------------------------------------------------------------------------------------------
// Signals while the output is written
// ---------------------------------------------------------------------------------------------

/// The file in `dir` other than those `except` that process `pid` has open, as /proc shows it
/// (`…/#<inode> (deleted)` for a file without a name).
fn open_in(pid: u32, dir: &Path, except: &[&Path]) -> Option<PathBuf> {
    let entries = std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?;
    entries.filter_map(Result::ok).find_map(|entry| {
        std::fs::read_link(entry.path())
            .ok()
            .filter(|target| target.starts_with(dir) && !except.contains(&target.as_path()))
    })
}

/// SIGINT, SIGTERM or SIGKILL while lario has its temporary output file open (seen in /proc, a
/// file in the folder that is neither the history nor the target): the process ends by the
/// signal, the target keeps its previous content and nothing else is left in the folder (for
/// SIGKILL, because the temporary file has no name). Each signal is sent in several runs, as
/// soon as the file is seen open.
#[test]
fn a_signal_while_the_output_is_written_leaves_the_previous_file_and_no_temporary() {
    let dir = scratch("write-signal");
    let out = dir.join("result.json");
    let history = dir.join("history.csv");
    let mut caught = 0;
    for (signal, number) in [
        ("INT", libc::SIGINT),
        ("TERM", libc::SIGTERM),
        ("KILL", libc::SIGKILL),
    ] {
        for _ in 0..4 {
            std::fs::write(&out, "previous good result\n").unwrap();
            let mut child = forecast_over(&dir, "2000", "168")
                .arg("--out")
                .arg(&out)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
            let pid = child.id();
            let deadline = Instant::now() + Duration::from_secs(120);
            let mut seen = false;
            while Instant::now() < deadline && child.try_wait().unwrap().is_none() {
                // SIGKILL only while the file has no name: the name it gets to be renamed
                // (microseconds) is what a SIGKILL can leave, and no handler can remove.
                let open = open_in(pid, &dir, &[&history, &out]);
                if open.is_some_and(|file| {
                    number != libc::SIGKILL || file.to_string_lossy().ends_with(" (deleted)")
                }) {
                    seen = true;
                    break;
                }
                std::thread::sleep(Duration::from_micros(200));
            }
            if seen {
                // SAFETY: a signal to our own child, which has not been waited for.
                assert_eq!(unsafe { libc::kill(pid as libc::pid_t, number) }, 0);
            }
            let status = child.wait().unwrap();
            if seen && status.signal() == Some(number) {
                caught += 1;
                assert_eq!(
                    std::fs::read_to_string(&out).unwrap(),
                    "previous good result\n"
                );
            }
            assert_eq!(names(&dir), ["history.csv", "result.json"], "SIG{signal}");
        }
    }
    assert!(
        caught >= 3,
        "only {caught} of 12 signals came while the file was written"
    );
}

/// The temporary file of a filesystem without `O_TMPFILE` has a name for the whole write: a
/// SIGINT or SIGTERM while it exists removes it (lario::cli_io::interrupt). Driven through the
/// library in a child process (this test binary run again), which writes 200 MB under a named
/// temporary file and is signalled as soon as the name appears.
#[test]
fn a_signal_removes_a_named_temporary_file() {
    const CHILD: &str = "LARIO_TEST_NAMED_TEMPORARY_CHILD";
    if let Ok(target) = std::env::var(CHILD) {
        lario::cli_io::interrupt::install();
        let bytes = vec![b' '; 200 << 20];
        let _ = lario::cli_io::output::write_file_with(
            Path::new(&target),
            &bytes,
            lario::cli_io::output::TemporaryFile::Named,
        );
        return;
    }
    let dir = scratch("named-temporary");
    let out = dir.join("result.json");
    for (signal, number) in [("INT", libc::SIGINT), ("TERM", libc::SIGTERM)] {
        std::fs::write(&out, "previous\n").unwrap();
        let mut child = with_default_signals(&mut Command::new(std::env::current_exe().unwrap()))
            .args([
                "--exact",
                "a_signal_removes_a_named_temporary_file",
                "--nocapture",
            ])
            .env(CHILD, &out)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(120);
        while names(&dir).len() < 2 {
            assert!(Instant::now() < deadline, "no temporary file appeared");
            assert!(child.try_wait().unwrap().is_none(), "the child ended first");
            std::thread::sleep(Duration::from_micros(200));
        }
        let temporary = names(&dir);
        assert!(
            temporary[0].starts_with(".result.json.") && temporary[0].ends_with(".tmp"),
            "{temporary:?}"
        );
        Command::new("kill")
            .args(["-s", signal, &child.id().to_string()])
            .status()
            .unwrap();
        let status = child.wait().unwrap();
        assert_eq!(status.signal(), Some(number), "SIG{signal}: {status:?}");
        assert_eq!(names(&dir), ["result.json"], "SIG{signal}");
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "previous\n");
    }
}

// ---------------------------------------------------------------------------------------------
// Counts capped before allocation
// ---------------------------------------------------------------------------------------------

/// Counts past their caps (the ones that aborted on an allocation, and the integer limits) are
/// a usage error naming the option and the range, promptly: exit status 2, never a signal.
#[test]
fn counts_past_their_caps_are_refused_naming_the_option_and_the_cap() {
    let dir = scratch("counts");
    let cases: [(&[&str], &str); 10] = [
        (
            &["solve", "--input", "p.json", "--repeat", "1000000000"],
            "--repeat",
        ),
        (
            &["solve", "--input", "p.json", "--repeat", "4294967296"],
            "--repeat",
        ),
        (
            &[
                "solve",
                "--input",
                "p.json",
                "--repeat",
                "18446744073709551616",
            ],
            "--repeat",
        ),
        (
            &["forecast", "--history", "h.csv", "--repeat", "1000000000"],
            "--repeat",
        ),
        (
            &[
                "forecast",
                "--history",
                "h.csv",
                "--scenario-count",
                "100001",
            ],
            "--scenario-count",
        ),
        (
            &["forecast", "--history", "h.csv", "--horizon", "8761"],
            "--horizon",
        ),
        (
            &["verify", "--scenario-count", "1000000000"],
            "--scenario-count",
        ),
        // The former name is a hidden alias: clap's message names the option itself.
        (&["verify", "--scenarios", "1000000000"], "--scenario-count"),
        (
            &["verify", "--ar-order", "18446744073709551615"],
            "--ar-order",
        ),
        (&["verify", "--fit-window-days", "-1"], "--fit-window-days"),
    ];
    for (args, option) in cases {
        let started = Instant::now();
        let (code, stderr) = run(lario().current_dir(&dir).args(args));
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(option) && stderr.contains("is not in"),
            "{args:?}: {stderr}"
        );
        assert!(started.elapsed() < Duration::from_secs(10), "{args:?}");
    }
}

// ---------------------------------------------------------------------------------------------
// Impossible values
// ---------------------------------------------------------------------------------------------

/// PROBLEM.json values no reservoir can have (they gave an "optimal" plan, or a fallback whose
/// reason hid the cause) are refused naming the field: a negative storage, a negative demand,
/// flows beyond 1e6 m³/s. A negative net inflow stays a valid problem.
#[test]
fn impossible_values_in_problem_json_are_refused_naming_the_field() {
    let dir = scratch("impossible");
    let bounds = r#""dt_s": 3600, "release_min_m3s": 0, "release_max_m3s": 491.61,
        "storage_min_m3": 4.377e7, "storage_max_m3": 2.53866e8, "c": 1e-4, "lambda": 1"#;
    let problem = |fields: &str| format!("{{{fields}, {bounds}}}");
    let valid = r#""storage0_m3": 1e8, "scenarios_m3s": [[100, 100]], "demand_m3s": [180, 180]"#;
    let cases = [
        (
            valid.replace("1e8", "-1e9"),
            "storage0_m3 = -1000000000",
            "cannot be negative",
        ),
        (
            valid.replace("[180, 180]", "[-1e300, 180]"),
            "demand_m3s[0]",
            "cannot be negative",
        ),
        (
            valid.replace("[180, 180]", "[180, 1e7]"),
            "demand_m3s[1]",
            "any river",
        ),
        (
            valid.replace("[[100, 100]]", "[[100, 100], [1e300, 1]]"),
            "scenarios_m3s[1][0]",
            "any river",
        ),
        (
            format!(r#"{valid}, "test_scenarios_m3s": [[1, -2e6]]"#),
            "test_scenarios_m3s[0][1]",
            "any river",
        ),
    ];
    let path = dir.join("problem.json");
    for (fields, field, reason) in cases {
        std::fs::write(&path, problem(&fields)).unwrap();
        let (code, stderr) = run(lario().args(["solve", "--input"]).arg(&path));
        assert_eq!(code, Some(2), "{fields}: {stderr}");
        assert!(
            stderr.contains(field) && stderr.contains(reason),
            "{fields}: {stderr}"
        );
    }
    let dry = valid.replace("[[100, 100]]", "[[-50, -50]]");
    std::fs::write(&path, problem(&dry)).unwrap();
    let (code, stderr) = run(lario().args(["solve", "--input"]).arg(&path));
    assert_eq!(code, Some(0), "{stderr}");
}
