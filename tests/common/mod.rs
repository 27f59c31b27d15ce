//! What the tests that run the `bgc` binary share: the command, a scratch
//! folder per test binary, and reading the CSV it writes.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// `bgc`, run from the repository's root (where `models/` is).
pub fn bgc() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_bgc"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// A path in this test binary's scratch folder (made on first use).
pub fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "bgc-{}-{}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Write `text` to the scratch file `name`.
pub fn write(name: &str, text: &str) -> PathBuf {
    let p = tmp(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A CSV file of numbers: its header and its rows.
pub fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

/// Run `cmd` with a deadline of `secs`: its output, or `None` if it had to
/// be killed (a hang, or a check made only after a long run).
pub fn run_within(mut cmd: Command, secs: f64) -> Option<Output> {
    let child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_within(child, secs)
}

/// Wait for a child with a deadline: `None` if it had to be killed.
pub fn wait_within(mut child: Child, secs: f64) -> Option<Output> {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs_f64(secs) {
        if child.try_wait().unwrap().is_some() {
            return Some(child.wait_with_output().unwrap());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    let _ = child.wait();
    None
}
