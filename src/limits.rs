//! The sizes a command checks before it allocates or runs anything, each
//! with the flag that raises it (docs/guide.md, Limits).

/// Rows of output of one run (`--max-rows`): the runtime's default.
pub const MAX_ROWS: u64 = bg_runtime::DEFAULT_MAX_ROWS;

/// Runs of one sweep, grid points or `--samples` (`--max-runs`).
pub const MAX_RUNS: u64 = 1_000_000;

/// Threads of a sweep (`--jobs`); not raised by a flag.
pub const MAX_JOBS: usize = 1024;

/// The message for a count over its limit: the count, the limit and the
/// flag that raises it.
pub fn over(what: &str, count: f64, limit: u64, flag: &str) -> String {
    let count = if count < 1e16 {
        format!("{count:.0}")
    } else {
        format!("{count:e}")
    };
    format!("{what}: {count}, more than the limit of {limit} (raise it with `{flag} N`)")
}

/// A time or an interval for a message: scientific notation when large
/// or small.
pub fn time(t: f64) -> String {
    if t != 0.0 && !(1e-3..1e6).contains(&t.abs()) {
        format!("{t:e}")
    } else {
        format!("{t}")
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_message_names_count_limit_and_flag() {
        assert_eq!(
            super::over("runs", 8e9, 1_000_000, "--max-runs"),
            "runs: 8000000000, more than the limit of 1000000 (raise it with `--max-runs N`)"
        );
        assert!(super::over("rows", 1e300, 10, "--max-rows").contains("rows: 1e300,"));
        assert_eq!(super::time(1e308), "1e308");
        assert_eq!(super::time(0.5), "0.5");
    }
}
