//! Golden files: compare an output with the file that holds it, or write the
//! file when blessing (`BLESS=1` in the environment).

use std::path::Path;

/// `BLESS=1`: the tests write their golden files instead of comparing.
pub fn blessing() -> bool {
    std::env::var_os("BLESS").is_some_and(|v| v == "1")
}

/// What [`check`] found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Golden {
    /// The output equals the golden file.
    Same,
    /// The golden file holds something else (its text).
    Differs(String),
    /// There is no golden file (or it cannot be read).
    Missing,
    /// Blessing: the output was written as the golden file.
    Blessed,
}

/// Compare `actual` with the golden file `path`, or write it there when
/// [`blessing`]. A mismatch never rewrites the file by itself; each test
/// words its own report of a [`Golden::Differs`] or [`Golden::Missing`].
pub fn check(path: &Path, actual: &str) -> Golden {
    if blessing() {
        std::fs::write(path, actual)
            .unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
        return Golden::Blessed;
    }
    match std::fs::read_to_string(path) {
        Ok(expected) if expected == actual => Golden::Same,
        Ok(expected) => Golden::Differs(expected),
        Err(_) => Golden::Missing,
    }
}
