//! Declarations: the files' global components and functions, and one
//! scope's statements declared in order.

use super::*;

impl<'a> Elab<'a> {
    pub(super) fn collect_globals(&mut self) {
        let files = self.files;
        for (fi, f) in files.iter().enumerate() {
            for st in &f.ast.stmts {
                match &st.kind {
                    StmtKind::Component(c) => {
                        if let Some((_, prev)) = self.components.get(c.name.name.as_str()) {
                            let d = Diagnostic::error(
                                codes::DUPLICATE_COMPONENT_OR_FUNCTION,
                                format!("component `{}` is declared twice", c.name.name),
                                c.name.span,
                            )
                            .with_label("second declaration")
                            .with_secondary(prev.name.span, "first declared here");
                            self.err(d);
                        } else {
                            self.components
                                .insert(c.name.name.as_str().to_owned(), (fi, c));
                        }
                    }
                    StmtKind::Fn { name, .. } if is_reserved_fn(&name.name) => {
                        self.diags.push(reserved_fn(name));
                    }
                    StmtKind::Fn { name, params, body } => {
                        if let Some(prev) = self.global_fns.get(name.name.as_str()) {
                            let d = Diagnostic::error(
                                codes::DUPLICATE_COMPONENT_OR_FUNCTION,
                                format!("function `{}` is declared twice", name.name),
                                name.span,
                            )
                            .with_label("second declaration")
                            .with_secondary(prev.name.span, "first declared here");
                            self.err(d);
                        } else {
                            // Root-file functions see the top-level parameters (scope 0).
                            let scope = if fi == 0 { Some(0) } else { None };
                            self.global_fns.insert(
                                name.name.as_str().to_owned(),
                                FnDef {
                                    name,
                                    params,
                                    body,
                                    scope,
                                },
                            );
                        }
                    }
                    StmtKind::Import { .. } => {}
                    _ if fi != 0 => {
                        let d = Diagnostic::error(
                            codes::IMPORTED_FILE_NOT_LIBRARY,
                            "an imported file may only declare components and functions",
                            st.span,
                        )
                        .with_label("not allowed in an imported file")
                        .with_help(
                            "move this into a component, or into the model file that imports this one",
                        );
                        self.err(d);
                    }
                    _ => {}
                }
            }
        }
    }

    /// Does the root file declare anything besides components, functions and imports?
    pub(crate) fn root_is_model(files: &[LoadedFile]) -> bool {
        files.first().is_some_and(|f| {
            f.ast.stmts.iter().any(|s| {
                !matches!(
                    s.kind,
                    StmtKind::Component(_) | StmtKind::Fn { .. } | StmtKind::Import { .. }
                )
            })
        })
    }

    pub(crate) fn root_components(files: &'a [LoadedFile]) -> Vec<&'a ast::Component> {
        files
            .first()
            .map(|f| {
                f.ast
                    .stmts
                    .iter()
                    .filter_map(|s| match &s.kind {
                        StmtKind::Component(c) => Some(c),
                        _ => None,
                    })
                    .collect()
            })
            .unwrap_or_default()
    }

    pub(super) fn declare_body(
        &mut self,
        scope: usize,
        stmts: &'a [ast::Stmt],
        stack: &mut Vec<String>,
    ) {
        let is_top = self.scopes.get(scope).is_some_and(|s| s.is_top);
        self.reserve_for(scope, stmts);
        for st in stmts {
            let doc = st.doc.as_deref();
            match &st.kind {
                StmtKind::Param { name, value, unit } => {
                    let u = unit
                        .as_ref()
                        .map(|u| u.text.trim().to_string())
                        .unwrap_or_default();
                    self.new_param(
                        scope,
                        name,
                        doc,
                        ParamSource::Default {
                            scope,
                            expr: value,
                            unit: unit.as_deref(),
                        },
                        &u,
                    );
                }
                StmtKind::Signal { name, value, unit } => {
                    let src = SignalSource::algebraic(scope, value, unit);
                    self.new_signal(scope, name, doc, src);
                }
                StmtKind::Output { name, value, unit } if !is_top => {
                    let src = SignalSource::algebraic(scope, value, unit);
                    self.new_signal(scope, name, doc, src);
                }
                StmtKind::State { name, init, unit } => {
                    self.new_signal(
                        scope,
                        name,
                        doc,
                        SignalSource::State {
                            scope,
                            init,
                            unit: unit.as_deref(),
                        },
                    );
                }
                StmtKind::Input { name, unit } => {
                    if is_top {
                        let d = Diagnostic::error(
                            codes::MISPLACED_STATEMENT,
                            "`input` is only allowed inside a component",
                            st.span,
                        )
                        .with_label("at the top level")
                        .with_help("at the top level, declare a `signal` instead, e.g. `signal u = step(0.1, 1)`");
                        self.err(d);
                        continue;
                    }
                    self.new_signal(
                        scope,
                        name,
                        doc,
                        SignalSource::Input {
                            unit: unit.as_deref(),
                            binding: None,
                        },
                    );
                }
                StmtKind::Port {
                    name,
                    domain,
                    target,
                } => {
                    if is_top {
                        let d = Diagnostic::error(
                            codes::MISPLACED_STATEMENT,
                            "`port` is only allowed inside a component",
                            st.span,
                        )
                        .with_label("at the top level");
                        self.err(d);
                        continue;
                    }
                    let dom = parse_domain(&domain.name);
                    if dom.is_none() {
                        let mut d = Diagnostic::error(
                            codes::UNKNOWN_DOMAIN,
                            format!("unknown port domain `{}`", domain.name),
                            domain.span,
                        )
                        .with_label("not a domain");
                        let doms = ["hydraulic", "translational", "rotational", "electrical"];
                        d = match did_you_mean(&domain.name, doms) {
                            Some(s) => d.with_help(format!("did you mean `{s}`?")),
                            None => d.with_help(
                                "domains are hydraulic, translational, rotational and electrical",
                            ),
                        };
                        self.err(d);
                    }
                    let Some(sc) = self.scopes.get_mut(scope) else {
                        continue;
                    };
                    let idx = sc.ports.len();
                    sc.ports.push(PortDecl {
                        name: name.name.as_str().to_owned(),
                        domain: dom,
                        target,
                        span: name.span,
                        resolved: None,
                    });
                    let alias = target.parts.len() == 1
                        && target.parts.first().is_some_and(|p| p.name == name.name);
                    if !alias {
                        self.declare(scope, name, Entity::Port(idx));
                    }
                }
                StmtKind::Fn { name, params, body } => {
                    if is_top {
                        continue; // global
                    }
                    if is_reserved_fn(&name.name) {
                        self.diags.push(reserved_fn(name));
                        continue;
                    }
                    if let Some(sc) = self.scopes.get_mut(scope) {
                        if let Some(prev) = sc.fns.get(name.name.as_str()) {
                            let prev = prev.name.span;
                            let d = Diagnostic::error(
                                codes::DUPLICATE_COMPONENT_OR_FUNCTION,
                                format!("function `{}` is declared twice", name.name),
                                name.span,
                            )
                            .with_label("second declaration")
                            .with_secondary(prev, "first declared here");
                            self.err(d);
                        } else {
                            sc.fns.insert(
                                name.name.as_str().to_owned(),
                                FnDef {
                                    name,
                                    params,
                                    body,
                                    scope: Some(scope),
                                },
                            );
                        }
                    }
                }
                StmtKind::Table { name, .. } => {
                    let id = TableId::from(self.model.tables.len());
                    let path = self
                        .scopes
                        .get(scope)
                        .map(|s| s.path.clone())
                        .unwrap_or_default();
                    self.model.tables.push(Table {
                        name: join(&path, &name.name),
                        xs: Vec::new(),
                        ys: Vec::new(),
                        span: name.span,
                    });
                    self.table_points.push(Vec::new());
                    self.declare(scope, name, Entity::Table(id));
                }
                StmtKind::Junction { kind, names } => {
                    for n in names {
                        self.new_node(scope, n, *kind, doc);
                    }
                }
                StmtKind::Element {
                    kind,
                    name,
                    value,
                    unit,
                    law,
                    ..
                } => {
                    let id = self.new_node(scope, name, *kind, doc);
                    self.elems.push(ElementSource {
                        node: id,
                        scope,
                        kind: *kind,
                        name,
                        value: value.as_ref(),
                        unit: unit.as_deref(),
                        law,
                    });
                }
                StmtKind::Instance { comp, name, args } => {
                    self.instantiate(scope, comp, name, args, doc, stack);
                }
                StmtKind::Bond { nodes, .. } => {
                    // An end that names a node of this scope declared above
                    // resolves now, as `node_path` would later (no
                    // diagnostic is possible for it); the rest wait for
                    // `resolve_bonds`, which reports in its own order.
                    let Some(sc) = self.scopes.get_mut(scope) else {
                        continue;
                    };
                    for p in nodes {
                        let id = match &*p.parts {
                            [part] => match sc.names.get(part.name.as_str()) {
                                Some((Entity::Node(id), _)) => id.0,
                                _ => NO_NODE,
                            },
                            _ => NO_NODE,
                        };
                        sc.early.push(id);
                    }
                }
                StmtKind::Component(_) if !is_top => {}
                _ => {}
            }
        }
    }

    /// Room for the nodes, elements, bonds and names that `stmts` declare
    /// (large flat models: no regrowth of these tables while declaring).
    pub(super) fn reserve_for(&mut self, scope: usize, stmts: &[ast::Stmt]) {
        let (mut nodes, mut elems, mut bonds, mut names, mut ends) = (0, 0, 0, 0, 0);
        for st in stmts {
            match &st.kind {
                StmtKind::Junction { names: n, .. } => {
                    nodes += n.len();
                    names += n.len();
                }
                StmtKind::Element { .. } => {
                    nodes += 1;
                    elems += 1;
                    names += 1;
                }
                StmtKind::Bond { arrows, nodes: n } => {
                    bonds += arrows.len();
                    ends += n.len();
                }
                StmtKind::Component(_) | StmtKind::Import { .. } | StmtKind::Sim { .. } => {}
                _ => names += 1,
            }
        }
        self.model.nodes.reserve(nodes);
        self.node_domains.reserve(nodes);
        self.elems.reserve(elems);
        self.model.bonds.reserve(bonds);
        if let Some(sc) = self.scopes.get_mut(scope) {
            sc.names.reserve(names);
            sc.early.reserve(ends);
        }
    }
}
