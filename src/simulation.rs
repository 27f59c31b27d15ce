//! The solver options of a simulation, from the command line and the
//! model's `sim` block: shared by `bgc run` and `bgc sweep`.

use bg_codegen::EquationSystem;
use bg_runtime::{Method, OutputTimes, SolverOptions};

use crate::args::SimArgs;
use crate::limits::time;

/// The method a solver name stands for (one of [`bg_lang::ir::SOLVER_NAMES`],
/// which elaboration checks `sim { solver = … }` against); `rk4_h` is RK4's
/// fixed step.
fn method_of(name: &str, rk4_h: f64) -> Option<Method> {
    Some(match name {
        "rk4" => Method::Rk4 { h: rk4_h },
        "dopri5" => Method::Dopri5,
        "tsit5" => Method::Tsit5,
        "rodas" | "rodas4" => Method::Rodas,
        "bdf" => Method::Bdf,
        "auto" => Method::Auto,
        _ => return None,
    })
}

/// Solver options from the command line and the model's defaults.
pub fn solver_options(args: &SimArgs, sys: &EquationSystem) -> Result<SolverOptions, String> {
    let sim = &sys.sim;
    let t_start = sim.t_start.unwrap_or(0.0);
    let t_end = args.t_end.or(sim.t_end).unwrap_or(1.0);
    if !t_end.is_finite() || t_end <= t_start {
        return Err(format!(
            "the end time {t_end} must be a finite number after the start time {t_start}"
        ));
    }
    let dt_out = args
        .dt_out
        .or(sim.dt_out)
        .unwrap_or((t_end - t_start) / 500.0);
    if !dt_out.is_finite() || dt_out <= 0.0 {
        return Err(format!("the output interval {dt_out} must be positive"));
    }
    let solver = args
        .solver
        .clone()
        .or_else(|| sim.solver.clone())
        .unwrap_or_else(|| "rodas".into());
    let max_step = args.max_step.or(sim.max_step);
    if let Some(h) = max_step.filter(|h| !h.is_finite() || *h <= 0.0) {
        return Err(format!("the largest step {h} must be positive"));
    }
    let Some(method) = method_of(&solver, max_step.unwrap_or(dt_out / 10.0)) else {
        return Err(format!(
            "unknown solver `{solver}`: choose rodas, bdf, auto, tsit5, dopri5 or rk4"
        ));
    };
    let rtol = args.rtol.or(sim.rtol).unwrap_or(1e-6);
    let atol = args.atol.or(sim.atol).unwrap_or(1e-9);
    if !rtol.is_finite() || rtol <= 0.0 || !atol.is_finite() || atol <= 0.0 {
        return Err("tolerances must be positive".into());
    }
    let mut opts = SolverOptions::new(method, t_start, t_end)
        .tol(rtol, atol)
        .output(OutputTimes::Every(dt_out));
    opts.max_step = max_step;
    opts.max_rows = args.max_rows;
    if let Some(rows) = opts.output_rows().filter(|&r| r > args.max_rows as f64) {
        return Err(crate::limits::over(
            &format!(
                "rows of output from t = {} to {} every {}",
                time(t_start),
                time(t_end),
                time(dt_out)
            ),
            rows,
            args.max_rows,
            "--max-rows",
        ));
    }
    Ok(opts)
}

#[cfg(test)]
mod tests {
    use super::method_of;
    use bg_runtime::Method;

    /// Every name a `sim` block may give is a method `bgc run` knows, and
    /// they are the methods' own names (`rodas` short for `rodas4`).
    #[test]
    fn every_sim_solver_name_is_a_method() {
        for name in bg_lang::ir::SOLVER_NAMES {
            let m = method_of(name, 1e-3).unwrap_or_else(|| panic!("`{name}` has no method"));
            let full = if name == "rodas" { "rodas4" } else { name };
            assert_eq!(m.name(), full);
        }
        assert_eq!(method_of("rodas5", 1e-3), None::<Method>);
    }
}
