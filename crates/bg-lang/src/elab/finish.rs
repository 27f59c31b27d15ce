//! Finishing: the `sim` settings and tables evaluated, states and signal
//! cycles checked, derived parameters computed, the model handed on.

use super::*;

impl<'a> Elab<'a> {
    pub(super) fn finish_sim(&mut self) {
        let exprs = std::mem::take(&mut self.sim_exprs);
        for (k, x, sp) in exprs {
            let Some(v) = eval(&x, &self.model.params, &self.model.tables) else {
                continue;
            };
            let positive = k != "t_start" && k != "t_end";
            if (positive && v <= 0.0) || !v.is_finite() {
                let d = Diagnostic::error(
                    codes::INVALID_SIM_VALUE,
                    format!("`{k}` must be positive, got {v}"),
                    sp,
                )
                .with_label("must be > 0");
                self.err(d);
                continue;
            }
            let slot = match k.as_str() {
                "t_start" => &mut self.model.sim.t_start,
                "t_end" => &mut self.model.sim.t_end,
                "dt_out" => &mut self.model.sim.dt_out,
                "rtol" => &mut self.model.sim.rtol,
                "atol" => &mut self.model.sim.atol,
                _ => &mut self.model.sim.max_step,
            };
            *slot = Some(v);
        }
        if let (Some(a), Some(b)) = (self.model.sim.t_start, self.model.sim.t_end) {
            if b <= a {
                if let Some(sp) = self.sim_seen {
                    let d = Diagnostic::error(
                        codes::INVALID_SIM_VALUE,
                        format!("`t_end` ({b}) must be after `t_start` ({a})"),
                        sp,
                    )
                    .with_label("in this `sim` block");
                    self.err(d);
                }
            }
        }
    }

    pub(super) fn finish_tables(&mut self) {
        let pts = std::mem::take(&mut self.table_points);
        for (ti, tp) in pts.iter().enumerate() {
            let mut xs = Vec::new();
            let mut ys = Vec::new();
            let mut prev_span = None;
            for (x, y, sp) in tp {
                let (Some(xv), Some(yv)) = (
                    eval(x, &self.model.params, &[]),
                    eval(y, &self.model.params, &[]),
                ) else {
                    continue;
                };
                if let (Some(&last), Some(ps)) = (xs.last(), prev_span) {
                    if xv <= last {
                        let name = self
                            .model
                            .tables
                            .get(ti)
                            .map(|t| t.name.clone())
                            .unwrap_or_default();
                        let d = Diagnostic::error(
                            codes::TABLE_NOT_INCREASING,
                            format!("the x values of table `{name}` must increase strictly"),
                            *sp,
                        )
                        .with_label(format!("x = {xv} comes after x = {last}"))
                        .with_secondary(ps, "previous point")
                        .with_help("sort the points by x and remove duplicates");
                        self.err(d);
                        break;
                    }
                }
                xs.push(xv);
                ys.push(yv);
                prev_span = Some(*sp);
            }
            if let Some(t) = self.model.tables.get_mut(ti) {
                t.xs = xs;
                t.ys = ys;
            }
        }
        self.table_points = pts;
    }

    pub(super) fn check_states(&mut self) {
        for i in 0..self.model.signals.len() {
            if !matches!(self.signal_sources.get(i), Some(SignalSource::State { .. })) {
                continue;
            }
            let id = SignalId::from(i);
            match self.ders.remove(&id) {
                Some((x, _)) => {
                    if let Some(Signal {
                        kind: SignalKind::State { der, .. },
                        ..
                    }) = self.model.signals.get_mut(i)
                    {
                        *der = x;
                    }
                }
                None => {
                    let (name, span) = self
                        .model
                        .signals
                        .get(i)
                        .map(|s| (s.name.clone(), s.span))
                        .unwrap_or_default();
                    let short = name.rsplit('.').next().unwrap_or(&name).to_string();
                    let d = Diagnostic::error(
                        codes::STATE_WITHOUT_DER,
                        format!("state `{name}` has no equation"),
                        span,
                    )
                    .with_label("declared as a state")
                    .with_help(format!("add `der({short}) = ...`, or make it a `signal`"));
                    self.err(d);
                }
            }
        }
    }

    pub(super) fn check_signal_cycles(&mut self) {
        let n = self.model.signals.len();
        let deps: Vec<Vec<usize>> = self
            .model
            .signals
            .iter()
            .map(|s| {
                let mut v = Vec::new();
                if let SignalKind::Algebraic(e) = &s.kind {
                    e.walk(&mut |x| {
                        if let Expr::Signal(d) = x {
                            v.push(d.idx());
                        }
                    });
                }
                v
            })
            .collect();
        let alg = |i: usize, m: &FlatModel| {
            matches!(
                m.signals.get(i).map(|s| &s.kind),
                Some(SignalKind::Algebraic(_))
            )
        };
        let mut state = vec![0u8; n];
        for start in 0..n {
            if state[start] != 0 || !alg(start, &self.model) {
                continue;
            }
            let mut stack: Vec<(usize, usize)> = vec![(start, 0)];
            state[start] = 1;
            while let Some(&mut (node, ref mut i)) = stack.last_mut() {
                let ds = deps.get(node).map(|v| v.as_slice()).unwrap_or(&[]);
                if *i < ds.len() {
                    let d = ds[*i];
                    *i += 1;
                    if d >= n || !alg(d, &self.model) {
                        continue;
                    }
                    if state[d] == 0 {
                        state[d] = 1;
                        stack.push((d, 0));
                    } else if state[d] == 1 {
                        let pos = stack.iter().position(|s| s.0 == d).unwrap_or(0);
                        let cyc: Vec<usize> = stack[pos..].iter().map(|s| s.0).collect();
                        let mut names: Vec<String> = cyc
                            .iter()
                            .filter_map(|c| {
                                self.model.signals.get(*c).map(|s| format!("`{}`", s.name))
                            })
                            .collect();
                        if let Some(f) = names.first().cloned() {
                            names.push(f);
                        }
                        let first = self
                            .model
                            .signals
                            .get(d)
                            .map(|s| s.span)
                            .unwrap_or_default();
                        let mut dg = Diagnostic::error(
                            codes::SIGNAL_CYCLE,
                            format!("signals depend on each other in a cycle: {}", names.join(" → ")),
                            first,
                        )
                        .with_label("this signal depends on itself")
                        .with_help("break the loop with a `state` (e.g. a first-order lag) or compute one of them without the others");
                        for c in cyc.iter().skip(1) {
                            if let Some(s) = self.model.signals.get(*c) {
                                dg = dg.with_secondary(s.span, "part of the cycle");
                            }
                        }
                        self.err(dg);
                    }
                } else {
                    state[node] = 2;
                    stack.pop();
                }
            }
        }
    }

    pub(super) fn finish(mut self) -> Outcome {
        self.resolve_bonds();
        // the parameters' dimensions first: element values made of
        // parameters name the domains of the graph that no port reaches
        for p in 0..self.model.params.len() {
            self.ensure_param(ParamId::from(p));
        }
        self.propagate_domains();
        for s in 0..self.model.signals.len() {
            self.ensure_signal(SignalId::from(s));
        }
        self.elements();
        self.late_statements();
        match recompute(&mut self.model.params, &[]) {
            Ok(()) => {}
            Err(cyc) => {
                let mut names: Vec<String> = cyc
                    .iter()
                    .filter_map(|p| {
                        self.model
                            .params
                            .get(p.idx())
                            .map(|x| format!("`{}`", x.name))
                    })
                    .collect();
                if let Some(f) = names.first().cloned() {
                    names.push(f);
                }
                let span = cyc
                    .first()
                    .and_then(|p| self.model.params.get(p.idx()))
                    .map(|p| p.span)
                    .unwrap_or_default();
                let d = Diagnostic::error(
                    codes::PARAMETER_CYCLE,
                    format!("parameters defined in a cycle: {}", names.join(" → ")),
                    span,
                )
                .with_label("depends on itself");
                self.err(d);
            }
        }
        for p in &self.model.params {
            if !p.value.is_finite() {
                let d = Diagnostic::warning(
                    codes::NON_FINITE_PARAMETER,
                    format!(
                        "parameter `{}` is not a finite number ({})",
                        p.name, p.value
                    ),
                    p.span,
                )
                .with_label("evaluates to a non-finite value");
                self.diags.push(d);
            }
        }
        self.finish_tables();
        self.finish_sim();
        self.check_states();
        self.check_signal_cycles();
        let lib = self.standalone;
        self.check_two_ports(lib);
        // Dedupe (inlined functions may repeat the same problem).
        let mut seen = FxHashSet::default();
        let diags: Vec<Diagnostic> = std::mem::take(&mut self.diags)
            .into_iter()
            .filter(|d| seen.insert((d.code, d.message.clone(), d.span, d.label.clone())))
            .collect();
        Outcome {
            model: self.model,
            diags,
            instances: self.inst_count,
        }
    }
}
