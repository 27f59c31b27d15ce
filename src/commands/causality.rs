//! `bgc causality`: the causal analysis as a table (with `--explain`, the
//! order in which strokes were placed), or as JSON.

use crate::args::CausalityArgs;
use crate::pipeline::{compile, Stage};
use crate::{Failed, EXIT_OK};

pub fn run(args: &CausalityArgs) -> Result<u8, Failed> {
    let c = compile(&args.file, &[], Stage::Causality)?;
    let (model, causal) = (&c.model, c.causal());
    if args.json {
        let v = bg_causality::to_json(model, causal);
        println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
    } else {
        print!("{}", bg_causality::table(model, causal));
        if args.explain {
            println!();
            print!("{}", bg_causality::explain(model, causal));
        }
    }
    Ok(EXIT_OK)
}
