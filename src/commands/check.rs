//! `bgc check`: check a model or a library and print what it holds.

use bg_lang::names::counted;

use crate::args::CheckArgs;
use crate::pipeline;
use crate::{Failed, EXIT_OK};

pub fn run(args: &CheckArgs) -> Result<u8, Failed> {
    let path = &args.file;
    let (s, compiled) = pipeline::check(path)?;
    let states = match &compiled {
        // a model: its states as causality found them
        Some(c) => {
            let causal = c.causal();
            let integral = causal.integral_states().count();
            let derivative = causal.derivative_storage().count();
            let signal = c
                .model
                .signals
                .iter()
                .filter(|s| matches!(s.kind, bg_lang::ir::SignalKind::State { .. }))
                .count();
            format!(
                "{}, {} in derivative causality",
                counted(integral + signal, "state", "states"),
                counted(derivative, "storage element", "storage elements")
            )
        }
        None => format!(
            "{} and signal states",
            counted(s.states_hint, "storage element", "storage elements")
        ),
    };
    println!(
        "{}: ok ({}; {}, {}, {}, {}, {states})",
        path.display(),
        s.kind,
        counted(s.components, "component", "components"),
        counted(s.elements, "element", "elements"),
        counted(s.junctions, "junction", "junctions"),
        counted(s.bonds, "bond", "bonds"),
    );
    Ok(EXIT_OK)
}
