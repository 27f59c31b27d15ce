//! Where a command's output goes: diagnostics to stderr, text to stdout or
//! to files written atomically.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use bg_lang::diag::{self, Diagnostic};
use bg_lang::ir::SourceMap;

use crate::{Failed, EXIT_IO, EXIT_USAGE};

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

/// What makes two paths the same file: device and inode (through symlinks,
/// `..` and hard links alike); elsewhere the canonical path. `None` for a
/// path that names no file yet.
#[cfg(unix)]
fn identity(p: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(p).ok().map(|m| (m.dev(), m.ino()))
}

#[cfg(not(unix))]
fn identity(p: &Path) -> Option<PathBuf> {
    std::fs::canonicalize(p).ok()
}

/// The files a model was read from: the model file, its imports and its
/// table files.
pub fn inputs_of(model: &bg_lang::ir::FlatModel) -> Vec<PathBuf> {
    let sources = model.sources.files.iter().map(|f| f.path.clone());
    sources.chain(model.data_files.iter().cloned()).collect()
}

/// Refuse, before anything runs, an output (flag, path) that is one of the
/// inputs: exit 2, both paths named. The one comparison of outputs with
/// inputs, for every command that writes files.
pub fn refuse_overwriting<P: AsRef<Path>>(
    inputs: &[PathBuf],
    outputs: &[(&str, P)],
) -> Result<(), Failed> {
    for (flag, out) in outputs {
        let out = out.as_ref();
        let Some(id) = identity(out) else { continue };
        if let Some(input) = inputs.iter().find(|i| identity(i).as_ref() == Some(&id)) {
            eprintln!(
                "error: `{flag} {}` is the file `{}` that this command reads: writing it would destroy it; name another output file",
                out.display(),
                input.display()
            );
            return Err(Failed(EXIT_USAGE));
        }
    }
    Ok(())
}
