//! `bgc compile`: generate the Rust module of a model.

use crate::args::CompileArgs;
use crate::output::{inputs_of, refuse_overwriting, write_out};
use crate::pipeline::{compile, Stage};
use crate::{Failed, EXIT_OK};

pub fn run(args: &CompileArgs) -> Result<u8, Failed> {
    let c = compile(&args.file, &[], Stage::Equations)?;
    if let Some(o) = &args.output {
        refuse_overwriting(&inputs_of(&c.model), &[("-o", o)])?;
    }
    let opts = bg_codegen::rust::EmitOptions {
        source: Some(args.file.display().to_string()),
        ..Default::default()
    };
    let text = bg_codegen::rust::emit(c.system(), &opts);
    write_out(args.output.as_deref(), &text)?;
    Ok(EXIT_OK)
}
