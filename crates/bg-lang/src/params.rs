//! Parameter values, their one home: the constant evaluator of
//! parameter-only expressions, the re-evaluation of derived parameters in
//! dependency order, and `set` (what `--set` and each point of a sweep do).
//!
//! The table itself is [`FlatModel::params`] (names, SI values, units, and
//! the definitions of derived parameters); the elaborator fills it, the
//! validation and the code generator read it, and every value they see has
//! gone through [`set_param`].

use crate::ir::{BinOp, Expr, FlatModel, Param, ParamId, Table};

/// `--set NAME=VALUE`: set a parameter (SI value) and recompute the
/// parameters derived from it. Setting a derived parameter replaces its
/// definition by the value.
pub fn set_param(model: &mut FlatModel, name: &str, value: f64) -> Result<(), String> {
    let Some(id) = model.find_param(name) else {
        let hint = crate::names::did_you_mean(name, model.params.iter().map(|p| p.name.as_str()))
            .map(|s| format!("; did you mean `{s}`?"))
            .unwrap_or_default();
        return Err(format!("unknown parameter `{name}`{hint}"));
    };
    if !value.is_finite() {
        return Err(format!("the value for `{name}` must be a finite number"));
    }
    if let Some(p) = model.params.get_mut(id.idx()) {
        p.value = value;
        p.expr = None;
    }
    recompute(&mut model.params, &model.tables)
        .map_err(|_| "parameters are defined in a cycle".to_string())
}

/// Evaluate a parameter-only expression with the model's values; `None` if
/// it reads time, signals or nodes.
pub fn eval_const(model: &FlatModel, e: &Expr) -> Option<f64> {
    eval(e, &model.params, &model.tables)
}

/// The SI values of every parameter (base and derived), indexed like
/// [`ParamId`]: what the code generator's `Sym::Param` reads.
pub fn values(model: &FlatModel) -> Vec<f64> {
    model.params.iter().map(|p| p.value).collect()
}

/// Evaluate with parameter values from `params` (None for dynamic parts).
pub(crate) fn eval(e: &Expr, params: &[Param], tables: &[Table]) -> Option<f64> {
    Some(match e {
        Expr::Num(v) => *v,
        Expr::Param(p) => params.get(p.idx())?.value,
        Expr::Signal(_) | Expr::Time | Expr::NodeVar(..) => return None,
        Expr::Neg(a) => -eval(a, params, tables)?,
        Expr::Not(a) => {
            if eval(a, params, tables)? != 0.0 {
                0.0
            } else {
                1.0
            }
        }
        Expr::Bin(op, a, b) => {
            let x = eval(a, params, tables)?;
            let y = eval(b, params, tables)?;
            let t = |c: bool| if c { 1.0 } else { 0.0 };
            match op {
                BinOp::Add => x + y,
                BinOp::Sub => x - y,
                BinOp::Mul => x * y,
                BinOp::Div => x / y,
                BinOp::Pow => bg_math::pow(x, y),
                BinOp::Lt => t(x < y),
                BinOp::Le => t(x <= y),
                BinOp::Gt => t(x > y),
                BinOp::Ge => t(x >= y),
                BinOp::Eq => t(x == y),
                BinOp::Ne => t(x != y),
                BinOp::And => t(x != 0.0 && y != 0.0),
                BinOp::Or => t(x != 0.0 || y != 0.0),
            }
        }
        Expr::Call(b, args) => {
            if b.reads_time() {
                return None;
            }
            let mut v = Vec::with_capacity(args.len());
            for a in args {
                v.push(eval(a, params, tables)?);
            }
            // The builtin's lowering, onto numbers: exactly what generated code computes.
            b.eval(&v)?
        }
        Expr::If(c, a, b) => {
            if eval(c, params, tables)? != 0.0 {
                eval(a, params, tables)?
            } else {
                eval(b, params, tables)?
            }
        }
        Expr::Table(t, x) => {
            let x = eval(x, params, tables)?;
            let t = tables.get(t.idx())?;
            interp(&t.xs, &t.ys, x)
        }
    })
}

pub(crate) fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let n = xs.len().min(ys.len());
    if n == 0 {
        return 0.0;
    }
    if x <= xs[0] {
        return ys[0];
    }
    if x >= xs[n - 1] {
        return ys[n - 1];
    }
    for i in 1..n {
        if x <= xs[i] {
            let (x0, x1, y0, y1) = (xs[i - 1], xs[i], ys[i - 1], ys[i]);
            return y0 + (y1 - y0) * (x - x0) / (x1 - x0);
        }
    }
    ys[n - 1]
}

pub(super) fn param_deps(e: &Expr, out: &mut Vec<ParamId>) {
    e.walk(&mut |x| {
        if let Expr::Param(p) = x {
            out.push(*p)
        }
    });
}

/// Evaluate every derived parameter in dependency order. Returns the cycle,
/// if any (as a list of parameter ids).
pub(crate) fn recompute(params: &mut [Param], tables: &[Table]) -> Result<(), Vec<ParamId>> {
    for i in dependency_order(params)? {
        if let Some(e) = params[i].expr.clone() {
            if let Some(v) = eval(&e, params, tables) {
                params[i].value = v;
            }
        }
    }
    Ok(())
}

/// The parameters (indices) with each after those its definition reads, or
/// the cycle found (as a list of parameter ids).
fn dependency_order(params: &[Param]) -> Result<Vec<usize>, Vec<ParamId>> {
    let n = params.len();
    let mut state = vec![0u8; n];
    let mut order = Vec::new();
    for start in 0..n {
        if state[start] != 0 {
            continue;
        }
        // iterative DFS
        let mut stack: Vec<(usize, Vec<ParamId>, usize)> = Vec::new();
        let mut deps = Vec::new();
        if let Some(e) = &params[start].expr {
            param_deps(e, &mut deps);
        }
        state[start] = 1;
        stack.push((start, deps, 0));
        while let Some(top) = stack.last_mut() {
            let (node, deps, i) = (top.0, &top.1, top.2);
            if i < deps.len() {
                top.2 += 1;
                let d = deps[i].idx();
                if d >= n {
                    continue;
                }
                match state[d] {
                    0 => {
                        let mut dd = Vec::new();
                        if let Some(e) = &params[d].expr {
                            param_deps(e, &mut dd);
                        }
                        state[d] = 1;
                        stack.push((d, dd, 0));
                    }
                    1 => {
                        let mut cyc: Vec<ParamId> = Vec::new();
                        let pos = stack.iter().position(|s| s.0 == d).unwrap_or(0);
                        for s in &stack[pos..] {
                            cyc.push(ParamId::from(s.0));
                        }
                        return Err(cyc);
                    }
                    _ => {}
                }
            } else {
                state[node] = 2;
                order.push(node);
                stack.pop();
            }
        }
    }
    Ok(order)
}
