//! Newton blocks in generated code: the scalar and the coupled iteration of each algebraic loop.

use super::*;

impl Func<'_, '_> {
    /// The Newton iteration of block `j` (`sys.newton[i]`), as in `eval::Compiled`.
    pub(super) fn newton(&mut self, j: usize, i: usize) -> String {
        let b = self.em.sys.newton[i].clone();
        let k = b.unknown;
        let lvl = j as u32 + 1;
        // the residual closure: local lets (children first), then (R, R')
        let local = self.loop_bound[j].0.clone();
        let mut body = String::new();
        for n in local {
            debug_assert_eq!(self.em.level[n.idx()], lvl);
            self.let_to(&mut body, n, Scope::Loop(j));
        }
        let r = self.expr(b.residual, Scope::Loop(j));
        let dr = self.expr(b.dresidual, Scope::Loop(j));
        let guess = self.expr(b.guess, Scope::Main);
        let name = fmt_lit_body(&b.name);
        let fail = match self.fail {
            Fail::Err => {
                self.time = true;
                format!(
                    "return Err({}::RhsError::Recoverable(format!(\"Newton iteration for {name} did not converge at t = {{t}}: |R| = {{:e}} at z = {{:e}}, dR/dz = {{:e}}\", r[1], r[0], r[2])))",
                    self.em.rt
                )
            }
            Fail::None => "return None".to_string(),
        };
        let pat = if self.fail == Fail::Err {
            "Err(r)"
        } else {
            "Err(_)"
        };
        format!(
            "let z{k} = match {}::newton::scalar({guess}, |z{k}: f64| {{ {body} ({r}, {dr}) }}) {{ Ok(z) => z, {pat} => {fail}, }};\n",
            self.em.rt
        )
    }

    /// The Newton iteration of the coupled block `j` (`sys.coupled[c]`), by
    /// `bg_runtime::newton::coupled`, as in `eval::Compiled`.
    pub(super) fn coupled(&mut self, j: usize, c: usize) -> String {
        let b = self.em.sys.coupled[c].clone();
        let m = b.unknowns.len();
        let lvl = j as u32 + 1;
        let local = self.loop_bound[j].0.clone();
        let mut body = String::new();
        for (i, &u) in b.unknowns.iter().enumerate() {
            let _ = writeln!(body, "let z{u}: f64 = zv[{i}];");
        }
        for n in local {
            debug_assert_eq!(self.em.level[n.idx()], lvl);
            self.let_to(&mut body, n, Scope::Loop(j));
        }
        for (i, &r) in b.residuals.iter().enumerate() {
            let e = self.expr(r, Scope::Loop(j));
            let _ = writeln!(body, "rv[{i}] = {e};");
        }
        for (i, &d) in b.jacobian.iter().enumerate() {
            let e = self.expr(d, Scope::Loop(j));
            let _ = writeln!(body, "jv[{i}] = {e};");
        }
        let guesses: Vec<String> = b
            .guesses
            .iter()
            .map(|&g| self.expr(g, Scope::Main))
            .collect();
        let names = fmt_lit_body(&b.names.join(", "));
        let zb = format!("zb{}", b.unknowns[0]);
        let fail = match self.fail {
            Fail::Err => {
                self.time = true;
                format!(
                    "return Err({}::RhsError::Recoverable(format!(\"Newton iteration for the coupled loop ({names}) did not converge at t = {{t}}: ‖R‖ = {{norm:e}} at z = [{{}}]\", {zb}.iter().map(|v| format!(\"{{v:e}}\")).collect::<Vec<_>>().join(\", \"))))",
                    self.em.rt
                )
            }
            Fail::None => "return None".to_string(),
        };
        let pat = if self.fail == Fail::Err {
            "Err(norm)"
        } else {
            "Err(_)"
        };
        let nw = 2 * m * m + 4 * m;
        let u0 = b.unknowns[0];
        // the scratch of a large block on the heap, as large dense Jacobians
        let work = if nw > MAX_STACK_JACOBIAN {
            format!("let mut wb{u0}: Vec<f64> = vec![0.0; {nw}];")
        } else {
            format!("let mut wb{u0}: [f64; {nw}] = [0.0; {nw}];")
        };
        let mut out = format!(
            "let mut {zb}: [f64; {m}] = [{}];\n{work}\n\
             match {rt}::newton::coupled(&mut {zb}, &mut wb{u0}, |zv: &[f64], rv: &mut [f64], jv: &mut [f64]| {{ {body} }}) {{ Ok(()) => {{}} {pat} => {fail}, }}\n",
            guesses.join(", "),
            rt = self.em.rt,
        );
        // the solution, as far as the rest of the function reads it
        for (i, &u) in b.unknowns.iter().enumerate() {
            if self.coupled_read.contains(&u) {
                let _ = writeln!(out, "let z{u}: f64 = {zb}[{i}];");
            }
        }
        out
    }
}
