//! `bgc equations`: print the derived state equations, as text or LaTeX.

use crate::args::EquationsArgs;
use crate::pipeline::{compile, Stage};
use crate::{Failed, EXIT_OK};

pub fn run(args: &EquationsArgs) -> Result<u8, Failed> {
    let c = compile(&args.file, &args.set, Stage::Equations)?;
    let text = if args.latex {
        bg_codegen::print::equations_latex(c.system())
    } else {
        bg_codegen::print::equations_text(c.system())
    };
    print!("{text}");
    Ok(EXIT_OK)
}
