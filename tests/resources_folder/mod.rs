//! A resources folder for tests that call the exported C API: small valid tables for both
//! models (so that initialization and steps are reached and stay fast) and hostile files: a
//! file whose content must never be logged, a malformed table quoting it, a symbolic link out
//! of the folder and a FIFO.

#![allow(dead_code)]

use std::ffi::CString;
use std::path::PathBuf;

use chrono::Datelike;

/// Content of the resource file that a file parameter may name but whose text must never be
/// logged (as `/proc/self/environ` would have put the environment in the log).
pub const SECRET: &str = "LARIO_SECRET_CONTENT";

/// The resources folder every fuzzed instance gets: small valid tables (so that initialization
/// and steps are reached and stay fast), and the hostile files.
pub struct Resources {
    /// The folder.
    pub dir: PathBuf,
    /// Its `file:` URI, for fmi2Instantiate.
    pub uri: CString,
}

impl Resources {
    /// A fresh folder named after the process and `tag`, removed when dropped.
    pub fn new(tag: &str) -> Resources {
        let dir = std::env::temp_dir().join(format!("lario-fuzz-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        let mut history = String::from("ds,y\n");
        for day in 1..=31 {
            history.push_str(&format!(
                "1999-12-{day:02},{}\n",
                100.0 + 10.0 * (day as f64).sin()
            ));
        }
        std::fs::write(dir.join("history.csv"), history).unwrap();
        let mut inflow = String::from("timestamp,inflow\n");
        let mut date = chrono::NaiveDate::from_ymd_opt(1998, 1, 1).unwrap();
        while date < chrono::NaiveDate::from_ymd_opt(2000, 4, 1).unwrap() {
            inflow.push_str(&format!("{date},{}\n", 80.0 + (date.ordinal() % 17) as f64));
            date = date.succ_opt().unwrap();
        }
        std::fs::write(dir.join("inflow.csv"), inflow).unwrap();
        let table: String = (0..365)
            .map(|d| format!("{}\n", 100.0 + d as f64 / 10.0))
            .collect();
        std::fs::write(dir.join("climatology.txt"), &table).unwrap();
        std::fs::write(dir.join("demand.txt"), &table).unwrap();
        std::fs::write(dir.join("secret.txt"), format!("{SECRET}=1\n{SECRET},2\n")).unwrap();
        std::fs::write(dir.join("sub/bad.csv"), format!("ds,y\n{SECRET},x\n")).unwrap();
        #[cfg(unix)]
        {
            let _ = std::os::unix::fs::symlink("/etc/hostname", dir.join("escape"));
            let _ = std::process::Command::new("mkfifo")
                .arg(dir.join("fifo"))
                .status();
        }
        let uri = CString::new(format!("file://{}", dir.display())).unwrap();
        Resources { dir, uri }
    }
}

impl Drop for Resources {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
