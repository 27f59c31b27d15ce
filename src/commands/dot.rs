//! `bgc dot`: the bond graph as Graphviz DOT, with its causal strokes unless
//! `--no-causality`.

use crate::args::DotArgs;
use crate::output::{inputs_of, refuse_overwriting, write_out};
use crate::pipeline::{compile, Stage};
use crate::{Failed, EXIT_OK};

pub fn run(args: &DotArgs) -> Result<u8, Failed> {
    let until = if args.no_causality {
        Stage::Elaborated
    } else {
        Stage::Causality
    };
    let c = compile(&args.file, &[], until)?;
    if let Some(o) = &args.output {
        refuse_overwriting(&inputs_of(&c.model), &[("-o", o)])?;
    }
    let dot = bg_causality::to_dot(&c.model, c.causal.as_ref());
    write_out(args.output.as_deref(), &dot)?;
    Ok(EXIT_OK)
}
