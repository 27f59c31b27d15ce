//! Where a command's output goes: diagnostics to stderr, text to stdout or
//! to files written atomically.

use std::io::IsTerminal;
use std::path::Path;

use bg_lang::diag::{self, Diagnostic};
use bg_lang::ir::SourceMap;

use crate::{Failed, EXIT_IO};

/// Print diagnostics to stderr (with colour on a terminal).
pub fn report(sources: &SourceMap, diags: &[Diagnostic]) {
    let color = std::io::stderr().is_terminal();
    eprint!("{}", diag::render_with(sources, diags, color));
}

/// Create the folder a results file goes into (`bgc run -o`, `--plot`,
/// `bgc plot -o`), so that commands write where asked on a fresh clone.
pub fn create_parent_dir(path: &Path) -> Result<(), Failed> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if let Err(e) = std::fs::create_dir_all(dir) {
            eprintln!("error: cannot create the folder {}: {e}", dir.display());
            return Err(Failed(EXIT_IO));
        }
    }
    Ok(())
}

/// Write `text` to `path` atomically, or to stdout when `path` is `None`.
pub fn write_out(path: Option<&Path>, text: &str) -> Result<(), Failed> {
    match path {
        None => {
            print!("{text}");
            Ok(())
        }
        Some(p) => bg_runtime::output::write_atomic(p, text.as_bytes()).map_err(|e| {
            eprintln!("error: cannot write {}: {e}", p.display());
            Failed(EXIT_IO)
        }),
    }
}
