//! `bgc fmt`: format a file canonically, in place or as a check.

use bg_lang::ir::SourceMap;

use crate::args::FmtArgs;
use crate::output::{report, write_out};
use crate::{Failed, EXIT_MODEL, EXIT_OK};

pub fn run(args: &FmtArgs) -> Result<u8, Failed> {
    let path = &args.file;
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: cannot read {}: {e}", path.display());
            return Ok(EXIT_MODEL);
        }
    };
    let formatted = match bg_lang::format_source(&text) {
        Ok(f) => f,
        Err(diags) => {
            let mut sources = SourceMap::default();
            sources.add(path.to_path_buf(), text);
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
