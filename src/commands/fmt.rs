//! `bgc fmt`: format a file canonically, in place or as a check.
//!
//! In place means the file itself: a symlink's target is formatted and the
//! link kept, a hard-linked file rewritten in place, the mode and owner
//! kept, a byte-order mark left where it is; a formatted file is not
//! touched. Only regular files are formatted (not a FIFO or a device).

use bg_lang::ir::SourceMap;
use bg_lang::load::{read_raw, MAX_MODEL_BYTES};

use crate::args::FmtArgs;
use crate::output::{report, write_out};
use crate::{Failed, EXIT_MODEL, EXIT_OK};

pub fn run(args: &FmtArgs) -> Result<u8, Failed> {
    let path = &args.file;
    let text = match read_raw(path, MAX_MODEL_BYTES, false) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: cannot format {}: {e}", path.display());
            return Ok(EXIT_MODEL);
        }
    };
    let (bom, body) = match text.strip_prefix('\u{feff}') {
        Some(rest) => ("\u{feff}", rest),
        None => ("", text.as_str()),
    };
    let formatted = match bg_lang::format_source(body) {
        Ok(f) => format!("{bom}{f}"),
        Err(diags) => {
            let mut sources = SourceMap::default();
            sources.add(path.to_path_buf(), body.to_string());
            report(&sources, &diags);
            return Ok(EXIT_MODEL);
        }
    };
    if args.check {
        if formatted == text {
            return Ok(EXIT_OK);
        }
        eprintln!(
            "{}: not formatted (run `bgc fmt {}`)",
            path.display(),
            path.display()
        );
        return Ok(EXIT_MODEL);
    }
    if formatted != text {
        write_out(Some(path), &formatted)?;
    }
    Ok(EXIT_OK)
}
