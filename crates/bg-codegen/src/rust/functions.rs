//! The generated functions (`rhs`, `jacobian_values`, `outputs`, `energy`, ...), each from its roots.

use super::*;

impl Emitter<'_> {
    /// The code of the generated functions, and the helpers and tables they
    /// use. Each function is printed on its own (the emitter is only read),
    /// so on large models the Jacobian and the energy (which sums over
    /// every storage element) are printed on a second thread while this one
    /// prints the others; the text is the same either way.
    pub(super) fn functions(&self) -> (Functions, Used) {
        // Per call, the hoisted nodes come from the cache; `hoist`,
        // `initial_state` and `discontinuities` (once per parameter set or
        // run) compute them.
        let second = || {
            let mut u = Used::default();
            let jacobian = self.fn_jacobian(&mut u);
            let time_derivative = self.fn_time_derivative(&mut u);
            let energy = self.fn_energy(&mut u);
            ((jacobian, time_derivative, energy), u)
        };
        let rest = || {
            let mut u = Used::default();
            let hoist = if self.cache_nodes.is_empty() {
                String::new()
            } else {
                self.fn_hoist(&mut u)
            };
            let initial_state = self.fn_initial_state(&mut u);
            let rhs = self.fn_rhs(&mut u);
            let outputs = self.fn_outputs(&mut u);
            let discontinuities = self.fn_discontinuities(&mut u);
            ([hoist, initial_state, rhs, outputs, discontinuities], u)
        };
        let (((jacobian, time_derivative, energy), mut used), (rest, u)) =
            if self.sys.arena.len() >= PARALLEL_NODES {
                std::thread::scope(|s| {
                    match std::thread::Builder::new()
                        .name("bg-emit".into())
                        .spawn_scoped(s, second)
                    {
                        Ok(h) => {
                            let r = rest();
                            match h.join() {
                                Ok(j) => (j, r),
                                Err(p) => std::panic::resume_unwind(p),
                            }
                        }
                        Err(_) => (second(), rest()),
                    }
                })
            } else {
                (second(), rest())
            };
        used.merge(u);
        let [hoist, initial_state, rhs, outputs, discontinuities] = rest;
        (
            Functions {
                hoist,
                initial_state,
                rhs,
                jacobian,
                time_derivative,
                outputs,
                discontinuities,
                energy,
            },
            used,
        )
    }

    /// `let`s of the parameters `body` reads, from `src` (a `&Params`), and
    /// of the cache slots it reads.
    pub(super) fn param_reads(&self, body: &Body, src: &str) -> String {
        let mut s = String::with_capacity(24 * (body.cached.len() + body.params.len()));
        for &k in &body.cached {
            s.push_str("let ");
            push_tagged(&mut s, 'c', k as u64);
            s.push_str(" = self.c[");
            push_digits(&mut s, k as u64);
            s.push_str("];\n");
        }
        for &i in &body.params {
            match &self.fields[i as usize] {
                Some(f) => {
                    let _ = writeln!(s, "let p{i} = {src}.{f};");
                }
                // a derived parameter left in an expression: its file value
                None => {
                    let _ = writeln!(
                        s,
                        "let p{i} = {};",
                        f64_lit(self.sys.params[i as usize].value)
                    );
                }
            }
        }
        s
    }

    pub(super) fn state_reads(body: &Body) -> String {
        let mut s = String::with_capacity(24 * body.states.len());
        for &i in &body.states {
            s.push_str("let ");
            push_tagged(&mut s, 's', u64::from(i));
            s.push_str(" = y[");
            push_digits(&mut s, u64::from(i));
            s.push_str("];\n");
        }
        s
    }

    pub(super) fn fn_initial_state(&self, used: &mut Used) -> String {
        let n = self.sys.states.len();
        let roots: Vec<ExprId> = self.sys.states.iter().map(|s| s.init).collect();
        let body = self.body(&roots, Fail::None, true, false, used);
        if n == 0 {
            return "fn initial_state(&self, _y: &mut [f64]) {}\n".into();
        }
        let mut s = String::from("fn initial_state(&self, y: &mut [f64]) {\n");
        s.push_str(&self.param_reads(&body, "self.params"));
        s.push_str(&body.stmts);
        let _ = writeln!(
            s,
            "let y: &mut [f64; {n}] = y.try_into().expect(\"initial_state: y must have n_states() entries\");"
        );
        for (i, r) in body.roots.iter().enumerate() {
            push_indexed_assign(&mut s, "y", i, r);
        }
        s.push_str("}\n");
        s
    }

    /// Shared shape of `rhs`, `outputs`, `jacobian_values` and
    /// `time_derivative`: root `i` into `out[i]`, or with `at` (ascending)
    /// into `out[at[i]]` and every other entry 0.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn fn_eval(
        &self,
        used: &mut Used,
        head: &str,
        out: &str,
        out_len: usize,
        roots: &[ExprId],
        at: Option<&[usize]>,
        ok: &str,
    ) -> String {
        let rt = self.rt.clone();
        let n = self.sys.states.len();
        let (entries_n, entries_out) = (
            counted(n, "entry", "entries"),
            counted(out_len, "entry", "entries"),
        );
        let body = self.body(roots, Fail::Err, false, true, used);
        let tn = if body.time { "t" } else { "_t" };
        let yn = if body.states.is_empty() { "_y" } else { "y" };
        let on = if out_len == 0 {
            format!("_{out}")
        } else {
            out.to_string()
        };
        let (state_reads, param_reads) = (
            Self::state_reads(&body),
            self.param_reads(&body, "self.params"),
        );
        // the whole function's room at once (no copies while it grows)
        let mut s = String::with_capacity(
            512 + state_reads.len()
                + param_reads.len()
                + body.stmts.len()
                + body.roots.iter().map(|r| r.len() + 24).sum::<usize>(),
        );
        let _ = writeln!(
            s,
            "fn {head}(&self, {tn}: f64, {yn}: &[f64], {on}: &mut [f64]) -> Result<{ok}, {rt}::RhsError> {{"
        );
        if !body.states.is_empty() {
            let _ = writeln!(
                s,
                "let Ok(y) = <&[f64; {n}]>::try_from(y) else {{ return Err({rt}::RhsError::Fatal(String::from(\"{head}: y must have {entries_n}\"))); }};"
            );
        }
        if out_len > 0 {
            let _ = writeln!(
                s,
                "let Ok({out}) = <&mut [f64; {out_len}]>::try_from({out}) else {{ return Err({rt}::RhsError::Fatal(String::from(\"{head}: `{out}` must have {entries_out}\"))); }};"
            );
        }
        s.push_str(&state_reads);
        s.push_str(&param_reads);
        s.push_str(&body.stmts);
        if let Some(at) = at {
            if at.len() < out_len {
                let _ = writeln!(s, "{out}.fill(0.0);");
            }
            for (&i, r) in at.iter().zip(&body.roots) {
                push_indexed_assign(&mut s, out, i, r);
            }
        } else {
            for (i, r) in body.roots.iter().enumerate() {
                push_indexed_assign(&mut s, out, i, r);
            }
        }
        s
    }

    pub(super) fn fn_rhs(&self, used: &mut Used) -> String {
        let n = self.sys.states.len();
        let roots = &self.sys.derivs;
        let mut s = self.fn_eval(used, "rhs", "dy", n, roots, None, "()");
        s.push_str("Ok(())\n}\n");
        s
    }

    pub(super) fn fn_outputs(&self, used: &mut Used) -> String {
        let m = self.sys.outputs.len();
        let roots: Vec<ExprId> = self.sys.outputs.iter().map(|o| o.expr).collect();
        let mut s = self.fn_eval(used, "outputs", "out", m, &roots, None, "()");
        s.push_str("Ok(())\n}\n");
        s
    }

    /// The Jacobian entries emitted: those inside the state block.
    pub(super) fn jacobian_entries(&self) -> Option<Vec<(usize, usize, ExprId)>> {
        let n = self.sys.states.len();
        let entries = self.sys.jacobian.as_ref()?;
        Some(
            entries
                .iter()
                .copied()
                .filter(|e| e.0 < n && e.1 < n)
                .collect(),
        )
    }

    /// `JACOBIAN_PATTERN`: the analytic Jacobian's entries, or without one
    /// the structural nonzeros (`EquationSystem::jacobian_pattern`).
    pub(super) fn jacobian_pattern_const(&self) -> String {
        let pairs: Vec<(usize, usize)> = match (self.jacobian_entries(), &self.sys.jacobian_pattern)
        {
            (Some(entries), _) => entries.iter().map(|e| (e.0, e.1)).collect(),
            (None, Some(p)) => p.clone(),
            (None, None) => return String::new(),
        };
        let mut s = String::from(if self.sys.jacobian.is_some() {
            "/// Structural nonzeros `(row, column)` of the Jacobian, each once, in the order of\n\
             /// `jacobian_values`.\npub const JACOBIAN_PATTERN: &[(u32, u32)] = &["
        } else {
            "/// Structural nonzeros `(row, column)` of the Jacobian, each once (its values are\n\
             /// not derived: the runtime differences it, grouping columns by this pattern).\n\
             pub const JACOBIAN_PATTERN: &[(u32, u32)] = &["
        });
        for (k, e) in pairs.iter().enumerate() {
            if k > 0 {
                s.push_str(", ");
            }
            let _ = write!(s, "({}, {})", e.0, e.1);
        }
        s.push_str("];\n");
        s
    }

    /// `hoist`: the cache of parameter-only subexpressions from `params`.
    pub(super) fn fn_hoist(&self, used: &mut Used) -> String {
        let k = self.cache_nodes.len();
        let body = self.body(&self.cache_nodes, Fail::None, true, false, used);
        let pn = if body.params.is_empty() {
            "_params"
        } else {
            "params"
        };
        let mut s = format!(
            "/// Compute the parameter-only subexpressions of the per-call functions.\n\
             fn hoist({pn}: &Params, c: &mut [f64; {k}]) {{\n"
        );
        s.push_str(&self.param_reads(&body, "params"));
        s.push_str(&body.stmts);
        for (i, r) in body.roots.iter().enumerate() {
            push_indexed_assign(&mut s, "c", i, r);
        }
        s.push_str("}\n");
        s
    }

    /// `jacobian_pattern`, `jacobian_values` and the dense `jacobian` over
    /// them.
    pub(super) fn fn_jacobian(&self, used: &mut Used) -> String {
        let rt = self.rt.clone();
        let n = self.sys.states.len();
        let Some(entries) = self.jacobian_entries() else {
            let mut s = format!(
                "fn jacobian(&self, _t: f64, _y: &[f64], _jac: &mut [f64]) -> Result<bool, {rt}::RhsError> {{ Ok(false) }}\n"
            );
            if self.sys.jacobian_pattern.is_some() {
                s.push_str(
                    "fn jacobian_pattern(&self) -> Option<Vec<(usize, usize)>> { \
                     Some(Self::JACOBIAN_PATTERN.iter().map(|&(i, j)| (i as usize, j as usize)).collect()) }\n",
                );
            }
            return s;
        };
        let nnz = entries.len();
        let roots: Vec<ExprId> = entries.iter().map(|e| e.2).collect();
        let mut s = String::from(
            "fn jacobian_pattern(&self) -> Option<Vec<(usize, usize)>> { \
             Some(Self::JACOBIAN_PATTERN.iter().map(|&(i, j)| (i as usize, j as usize)).collect()) }\n",
        );
        s.push_str(&self.fn_eval(used, "jacobian_values", "vals", nnz, &roots, None, "bool"));
        s.push_str("Ok(true)\n}\n");
        let nn = n * n;
        let nn_entries = counted(nn, "entry", "entries");
        let vals = if nnz > MAX_STACK_JACOBIAN {
            format!("vec![0.0_f64; {nnz}]")
        } else {
            format!("[0.0_f64; {nnz}]")
        };
        let (pat, at) = if n == 1 {
            ("(_, j)", "j as usize".to_string())
        } else {
            ("(i, j)", format!("i as usize * {n} + j as usize"))
        };
        let _ = writeln!(
            s,
            "fn jacobian(&self, t: f64, y: &[f64], jac: &mut [f64]) -> Result<bool, {rt}::RhsError> {{\n\
             if jac.len() != {nn} {{ return Err({rt}::RhsError::Fatal(String::from(\"jacobian: `jac` must have {nn_entries}\"))); }}\n\
             let mut vals = {vals};\n\
             if !{rt}::Model::jacobian_values(self, t, y, &mut vals)? {{ return Ok(false); }}\n\
             jac.fill(0.0);\n\
             for (&{pat}, &v) in Self::JACOBIAN_PATTERN.iter().zip(&vals) {{ jac[{at}] = v; }}\n\
             Ok(true)\n}}"
        );
        s
    }

    /// `time_derivative` (∂f/∂t), for models with an analytic Jacobian;
    /// only the entries that are not identically 0 are computed (a step
    /// input's derivative is 0 between its discontinuities).
    pub(super) fn fn_time_derivative(&self, used: &mut Used) -> String {
        let sys = self.sys;
        let n = sys.states.len();
        if sys.jacobian.is_none() || sys.dfdt.len() != n {
            return String::new();
        }
        let (at, roots) = sys.dfdt_nonzero();
        if roots.is_empty() {
            // autonomous between discontinuities (no walk over the DAG)
            let rt = &self.rt;
            return format!(
                "fn time_derivative(&self, _t: f64, _y: &[f64], dfdt: &mut [f64]) -> Result<bool, {rt}::RhsError> {{\n\
                 if dfdt.len() != {n} {{ return Err({rt}::RhsError::Fatal(String::from(\"time_derivative: `dfdt` must have {}\"))); }}\n\
                 dfdt.fill(0.0);\nOk(true)\n}}\n",
                counted(n, "entry", "entries")
            );
        }
        let mut s = self.fn_eval(
            used,
            "time_derivative",
            "dfdt",
            n,
            &roots,
            Some(&at),
            "bool",
        );
        s.push_str("Ok(true)\n}\n");
        s
    }

    pub(super) fn fn_discontinuities(&self, used: &mut Used) -> String {
        let sys = self.sys;
        let roots: Vec<ExprId> = sys
            .discontinuities
            .iter()
            .copied()
            .filter(|&e| !sys.arena.depends_on(e, &|s| !matches!(s, Sym::Param(_))))
            .collect();
        if roots.is_empty() {
            return "fn discontinuities(&self) -> Vec<f64> { Vec::new() }\n".into();
        }
        let body = self.body(&roots, Fail::None, true, false, used);
        let mut s = String::from("fn discontinuities(&self) -> Vec<f64> {\n");
        s.push_str(&self.param_reads(&body, "self.params"));
        s.push_str(&body.stmts);
        let _ = writeln!(
            s,
            "let mut v: Vec<f64> = vec![{}];\nv.retain(|x: &f64| x.is_finite());\nv.sort_by(f64::total_cmp);\nv.dedup();\nv\n}}",
            body.roots.join(", ")
        );
        s
    }

    pub(super) fn fn_energy(&self, used: &mut Used) -> String {
        let rt = self.rt.clone();
        let n = self.sys.states.len();
        let Some(en) = self.sys.energy.clone() else {
            return format!(
                "fn energy(&self, _t: f64, _y: &[f64]) -> Option<{rt}::Energy> {{ None }}\n"
            );
        };
        let body = self.body(
            &[en.stored, en.supplied, en.dissipated],
            Fail::None,
            false,
            true,
            used,
        );
        let tn = if body.time { "t" } else { "_t" };
        let yn = if body.states.is_empty() { "_y" } else { "y" };
        let mut s =
            format!("fn energy(&self, {tn}: f64, {yn}: &[f64]) -> Option<{rt}::Energy> {{\n");
        if !body.states.is_empty() {
            let _ = writeln!(s, "let y = <&[f64; {n}]>::try_from(y).ok()?;");
        }
        s.push_str(&Self::state_reads(&body));
        s.push_str(&self.param_reads(&body, "self.params"));
        s.push_str(&body.stmts);
        let _ = writeln!(
            s,
            "Some({rt}::Energy {{ stored: {}, supplied: {}, dissipated: {} }})\n}}",
            body.roots[0], body.roots[1], body.roots[2]
        );
        s
    }
}
