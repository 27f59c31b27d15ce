//! Statements resolved after declaration: `der`, tables and the `sim` block.

use super::*;

impl<'a> Elab<'a> {
    pub(super) fn late_statements(&mut self) {
        for s in 0..self.scopes.len() {
            let stmts = self.scopes.get(s).map(|x| x.stmts).unwrap_or(&[]);
            let is_top = self.scopes.get(s).is_some_and(|x| x.is_top);
            for st in stmts {
                match &st.kind {
                    StmtKind::Der { name, value } => self.der(s, name, value),
                    StmtKind::Table { name, src } => self.table(s, name, src),
                    StmtKind::Output { name, value, unit } if is_top => {
                        let mut cx = ResolveCtx::new(s);
                        let (x, d) = self.resolve(value, &mut cx);
                        let u = self.unit_of(unit.as_deref());
                        let (x, _) = self.apply_unit(
                            "output",
                            &name.name,
                            x,
                            d,
                            u,
                            unit.as_deref().map(|u| u.span),
                            value.span,
                        );
                        if let Some(prev) = self.model.outputs.iter().find(|o| o.name == name.name)
                        {
                            let d = Diagnostic::error(
                                codes::DUPLICATE_NAME,
                                format!("output `{}` is declared twice", name.name),
                                name.span,
                            )
                            .with_label("second declaration")
                            .with_secondary(prev.span, "first declared here");
                            self.err(d);
                            continue;
                        }
                        self.model.outputs.push(Output {
                            name: name.name.as_str().to_owned(),
                            expr: x,
                            span: name.span,
                        });
                    }
                    StmtKind::Sim { entries } => {
                        if !is_top {
                            let d = Diagnostic::error(
                                codes::MISPLACED_STATEMENT,
                                "`sim` is only allowed at the top level of a model",
                                st.span,
                            )
                            .with_label("inside a component");
                            self.err(d);
                            continue;
                        }
                        self.sim(s, entries, st.span);
                    }
                    _ => {}
                }
            }
        }
    }

    pub(super) fn der(&mut self, s: usize, name: &ast::Ident, value: &'a ast::Expr) {
        let ent = self.ent(s, name.name.as_str());
        let id = match ent {
            Some(Entity::Signal(id))
                if matches!(
                    self.signal_sources.get(id.idx()),
                    Some(SignalSource::State { .. })
                ) =>
            {
                id
            }
            Some(_) => {
                let d = Diagnostic::error(
                    codes::DER_OF_NON_STATE,
                    format!("`der({})`: `{}` is not a state", name.name, name.name),
                    name.span,
                )
                .with_label("not declared with `state`")
                .with_help(format!("declare it as a state: `state {} = 0`", name.name));
                self.err(d);
                return;
            }
            None => {
                let states: Vec<String> = self
                    .scopes
                    .get(s)
                    .map(|sc| {
                        sc.names
                            .order()
                            .iter()
                            .filter(|n| match sc.names.get(n).map(|x| x.0) {
                                Some(Entity::Signal(id)) => {
                                    matches!(
                                        self.signal_sources.get(id.idx()),
                                        Some(SignalSource::State { .. })
                                    )
                                }
                                _ => false,
                            })
                            .map(|n| n.to_string())
                            .collect()
                    })
                    .unwrap_or_default();
                let mut d = Diagnostic::error(
                    codes::DER_OF_NON_STATE,
                    format!("`der({})`: there is no state `{}`", name.name, name.name),
                    name.span,
                )
                .with_label("unknown state");
                d = match did_you_mean(&name.name, states.iter().map(|x| x.as_str())) {
                    Some(x) => d.with_help(format!("did you mean `{x}`?")),
                    None => d.with_help(format!(
                        "declare the state first: `state {} = 0`",
                        name.name
                    )),
                };
                self.err(d);
                return;
            }
        };
        if let Some((_, prev)) = self.ders.get(&id) {
            let d = Diagnostic::error(
                codes::DUPLICATE_DER,
                format!("state `{}` has two equations", name.name),
                name.span,
            )
            .with_label("second `der`")
            .with_secondary(*prev, "first `der`");
            self.err(d);
            return;
        }
        let mut cx = ResolveCtx::new(s);
        let (x, d) = self.resolve(value, &mut cx);
        let sd = self.signal_dim(id);
        if let (Some(sd), Some(d)) = (sd, d) {
            let want = units::div(sd, dim(0, 0, 1, 0));
            if want != d {
                let dg = Diagnostic::error(
                    codes::DER_UNIT_MISMATCH,
                    format!("unit mismatch in `der({})`", name.name),
                    value.span,
                )
                .with_label(format!(
                    "left side is {}, right side is {}",
                    units::show(want),
                    units::show(d)
                ));
                self.err(dg);
            }
        }
        self.ders.insert(id, (x, name.span));
    }

    pub(super) fn table(&mut self, s: usize, name: &ast::Ident, src: &'a ast::TableSrc) {
        let Some(Entity::Table(tid)) = self.ent(s, name.name.as_str()) else {
            return;
        };
        let mut pts = Vec::new();
        match src {
            ast::TableSrc::Points(ps) => {
                for p in ps {
                    let mut cx = ResolveCtx::new(s);
                    let (x, _) = self.resolve(&p.x, &mut cx);
                    let (y, _) = self.resolve(&p.y, &mut cx);
                    self.const_only(
                        &cx,
                        "table",
                        &name.name,
                        "table points are numbers or parameter expressions",
                    );
                    pts.push((x, y, p.span));
                }
            }
            ast::TableSrc::File { path, span } => {
                let dir = self
                    .files
                    .iter()
                    .find(|f| f.id == span.file)
                    .map(|f| f.dir.clone())
                    .unwrap_or_default();
                let full = normalize(&dir.join(path));
                match crate::load::read_text(&full, crate::load::MAX_TABLE_BYTES, false) {
                    Err(crate::load::ReadError::NotFound) => {
                        let d = Diagnostic::error(
                            codes::TABLE_FILE_NOT_FOUND,
                            format!("cannot read table file `{path}`"),
                            *span,
                        )
                        .with_label("file not found")
                        .with_note(format!("looked for `{}`", full.display()))
                        .with_help("table paths are relative to the .bg file");
                        self.err(d);
                    }
                    Err(e) => {
                        let d = Diagnostic::error(
                            codes::NOT_A_MODEL_FILE,
                            format!("cannot read table file `{path}`: {e}"),
                            *span,
                        )
                        .with_label("table file")
                        .with_note(format!("read `{}`", full.display()));
                        self.err(d);
                    }
                    Ok(text) => {
                        self.model.data_files.push(full.clone());
                        for (ln, line) in text.lines().enumerate() {
                            let line = line.trim();
                            if line.is_empty() || line.starts_with('#') {
                                continue;
                            }
                            let cols: Vec<&str> = line
                                .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
                                .filter(|c| !c.is_empty())
                                .collect();
                            let nums: Option<Vec<f64>> =
                                cols.iter().map(|c| c.parse::<f64>().ok()).collect();
                            match nums {
                                Some(v) if v.len() == 2 && v.iter().all(|x| x.is_finite()) => {
                                    pts.push((Expr::Num(v[0]), Expr::Num(v[1]), *span));
                                }
                                _ if pts.is_empty() && ln == 0 => {} // header
                                _ => {
                                    let d = Diagnostic::error(
                                        codes::TABLE_FILE_BAD_LINE,
                                        format!("table file `{path}`, line {}: expected two numbers, found `{line}`", ln + 1),
                                        *span,
                                    )
                                    .with_label("in this file")
                                    .with_help("a table file has two numeric columns x,y (an optional header line first)");
                                    self.err(d);
                                    break;
                                }
                            }
                        }
                        if pts.is_empty() {
                            let d = Diagnostic::error(
                                codes::EMPTY_TABLE,
                                format!("table file `{path}` has no points"),
                                *span,
                            )
                            .with_label("empty table");
                            self.err(d);
                        }
                    }
                }
            }
        }
        if pts.is_empty() && matches!(src, ast::TableSrc::Points(_)) {
            {
                let d = Diagnostic::error(
                    codes::EMPTY_TABLE,
                    format!("table `{}` has no points", name.name),
                    name.span,
                )
                .with_label("empty table")
                .with_help("write points as `[(x1, y1), (x2, y2), ...]`");
                self.err(d);
            }
        }
        if let Some(t) = self.table_points.get_mut(tid.idx()) {
            *t = pts;
        }
    }

    pub(super) fn sim(&mut self, s: usize, entries: &'a [(ast::Ident, ast::Expr)], span: Span) {
        if !self.model.sim.eq(&SimSettings::default()) || self.sim_seen.is_some() {
            let mut d =
                Diagnostic::error(codes::DUPLICATE_SIM_SETTING, "a second `sim` block", span)
                    .with_label("second `sim`");
            if let Some(p) = self.sim_seen {
                d = d.with_secondary(p, "first `sim`");
            }
            self.err(d);
            return;
        }
        self.sim_seen = Some(span);
        const KEYS: [&str; 7] = [
            "t_start", "t_end", "dt_out", "solver", "rtol", "atol", "max_step",
        ];
        let mut seen: FxHashMap<String, Span> = FxHashMap::default();
        for (k, v) in entries {
            if !KEYS.contains(&k.name.as_str()) {
                let mut d = Diagnostic::error(
                    codes::UNKNOWN_SIM_SETTING,
                    format!("unknown `sim` setting `{}`", k.name),
                    k.span,
                )
                .with_label("unknown setting");
                d = match did_you_mean(&k.name, KEYS) {
                    Some(x) => d.with_help(format!("did you mean `{x}`?")),
                    None => d.with_help(format!("the settings are {}", KEYS.join(", "))),
                };
                self.err(d);
                continue;
            }
            if let Some(p) = seen.get(k.name.as_str()) {
                let d = Diagnostic::error(
                    codes::DUPLICATE_SIM_SETTING,
                    format!("`{}` is set twice", k.name),
                    k.span,
                )
                .with_label("second value")
                .with_secondary(*p, "first value");
                self.err(d);
                continue;
            }
            seen.insert(k.name.as_str().to_owned(), k.span);
            if k.name == "solver" {
                match &v.kind {
                    ExprKind::Name(p) if p.parts.len() == 1 => {
                        let name = p.text();
                        if SOLVER_NAMES.contains(&name.as_str()) {
                            self.model.sim.solver = Some(name);
                        } else {
                            let d = Diagnostic::error(
                                codes::INVALID_SIM_VALUE,
                                format!("unknown solver `{name}`"),
                                v.span,
                            )
                            .with_label("unknown solver");
                            let d = match did_you_mean(&name, SOLVER_NAMES) {
                                Some(x) => d.with_help(format!("did you mean `{x}`?")),
                                None => d.with_help(
                                    "the solvers are rodas (stiff, the default), bdf (stiff), \
                                     auto (tsit5 switching to bdf where stiff), \
                                     tsit5, dopri5 and rk4 (explicit)",
                                ),
                            };
                            self.err(d);
                        }
                    }
                    _ => {
                        let d = Diagnostic::error(
                            codes::INVALID_SIM_VALUE,
                            "`solver` must be a solver name",
                            v.span,
                        )
                        .with_label("not a name")
                        .with_help("e.g. `solver = rodas`");
                        self.err(d);
                    }
                }
                continue;
            }
            let mut cx = ResolveCtx::new(s);
            let (x, _) = self.resolve(v, &mut cx);
            self.const_only(
                &cx,
                "sim setting",
                &k.name,
                "simulation settings are numbers or parameter expressions",
            );
            self.sim_exprs.push((k.name.as_str().to_owned(), x, v.span));
        }
    }
}
