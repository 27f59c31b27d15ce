//! The columns of a results file: which to write (`--vars`, else the
//! declared outputs, else the states) and their units (for plot axes).

/// The columns to write: `--vars`, else declared outputs, else states.
pub fn columns(
    args_vars: &[String],
    state_names: &[String],
    output_names: &[String],
) -> Result<Vec<String>, String> {
    if args_vars.is_empty() {
        if output_names.is_empty() {
            return Ok(state_names.to_vec());
        }
        return Ok(output_names.to_vec());
    }
    for v in args_vars {
        check_column("--vars", v, state_names, output_names)?;
    }
    Ok(args_vars.to_vec())
}

/// `name` is a results column (`t`, a state or an output), or the message
/// for `flag`, with a did-you-mean and the columns there are.
pub fn check_column(
    flag: &str,
    name: &str,
    state_names: &[String],
    output_names: &[String],
) -> Result<(), String> {
    let all: Vec<&str> = std::iter::once("t")
        .chain(state_names.iter().map(String::as_str))
        .chain(output_names.iter().map(String::as_str))
        .collect();
    if all.contains(&name) {
        return Ok(());
    }
    let hint = bg_lang::names::did_you_mean(name, all.iter().copied())
        .map(|c| format!(" (did you mean `{c}`?)"))
        .unwrap_or_default();
    Err(format!(
        "`{flag} {name}`: no such column{hint}; columns are: {}",
        all.join(", ")
    ))
}

/// The unit of a results column, for plot axes: from the output's expression
/// (sensor domains, signal and parameter units); empty when unknown.
pub fn column_unit(model: &bg_lang::ir::FlatModel, column: &str) -> String {
    use bg_lang::ir::{Expr, SignalKind};
    fn of(model: &bg_lang::ir::FlatModel, e: &Expr, depth: usize) -> String {
        if depth > 16 {
            return String::new();
        }
        match e {
            Expr::NodeVar(n, v) => {
                let node = model.node(*n);
                let Some(d) = node.domain else {
                    return String::new();
                };
                port_variable_unit(d, *v).to_string()
            }
            Expr::Signal(s) => {
                let sig = model.signal(*s);
                match (&sig.kind, sig.dim) {
                    (_, Some(d)) if d != bg_lang::ir::Dim::ONE => bg_lang::units::show(d),
                    (SignalKind::Algebraic(inner), _) => of(model, inner, depth + 1),
                    _ => String::new(),
                }
            }
            // values are SI: a parameter written in degrees holds radians
            Expr::Param(p) => match model.param(*p).unit.as_str() {
                "deg" => "rad".to_string(),
                u => u.to_string(),
            },
            Expr::Neg(a) => of(model, a, depth + 1),
            Expr::Bin(bg_lang::ir::BinOp::Add | bg_lang::ir::BinOp::Sub, a, b) => {
                let u = of(model, a, depth + 1);
                if u.is_empty() {
                    of(model, b, depth + 1)
                } else {
                    u
                }
            }
            Expr::Bin(bg_lang::ir::BinOp::Mul, a, b) => {
                // a dimensionless factor times a quantity: the quantity's unit
                let (ua, ub) = (of(model, a, depth + 1), of(model, b, depth + 1));
                match (ua.is_empty(), ub.is_empty()) {
                    (true, false) if is_number(a) || matches!(**a, Expr::Call(..)) => ub,
                    (false, true) if is_number(b) || matches!(**b, Expr::Call(..)) => ua,
                    _ => String::new(),
                }
            }
            Expr::Call(bg_lang::ir::Builtin::Step | bg_lang::ir::Builtin::Pulse, args) => args
                .last()
                .map(|a| of(model, a, depth + 1))
                .unwrap_or_default(),
            _ => String::new(),
        }
    }
    fn is_number(e: &Expr) -> bool {
        matches!(e, Expr::Num(_))
    }
    model
        .outputs
        .iter()
        .find(|o| o.name == column)
        .map(|o| of(model, &o.expr, 0))
        .unwrap_or_default()
}

/// The SI unit of a port variable (effort, flow, displacement, momentum) in
/// a domain; empty for signals.
fn port_variable_unit(domain: bg_lang::ir::Domain, var: bg_lang::ir::PortVar) -> &'static str {
    use bg_lang::ir::{Domain, PortVar};
    match (domain, var) {
        (Domain::Hydraulic, PortVar::E) => "Pa",
        (Domain::Hydraulic, PortVar::F) => "m^3/s",
        (Domain::Hydraulic, PortVar::Q) => "m^3",
        (Domain::Hydraulic, PortVar::P) => "Pa*s",
        (Domain::Translational, PortVar::E) => "N",
        (Domain::Translational, PortVar::F) => "m/s",
        (Domain::Translational, PortVar::Q) => "m",
        (Domain::Translational, PortVar::P) => "N*s",
        (Domain::Rotational, PortVar::E) => "N*m",
        (Domain::Rotational, PortVar::F) => "rad/s",
        (Domain::Rotational, PortVar::Q) => "rad",
        (Domain::Rotational, PortVar::P) => "N*m*s",
        (Domain::Electrical, PortVar::E) => "V",
        (Domain::Electrical, PortVar::F) => "A",
        (Domain::Electrical, PortVar::Q) => "C",
        (Domain::Electrical, PortVar::P) => "V*s",
        (Domain::Signal, _) => "",
    }
}
