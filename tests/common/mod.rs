//! What the tests that run the `bgc` binary share: the command, a scratch
//! folder per test binary, and reading the CSV it writes.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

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
