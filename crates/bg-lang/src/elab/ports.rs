//! Ports and bonds: a port's node, dotted node paths through instances,
//! and the bond statements resolved to nodes.

use super::*;

impl<'a> Elab<'a> {
    pub(super) fn port_node(&mut self, scope: usize, idx: usize, depth: usize) -> Option<NodeId> {
        let (target, resolved, span) = {
            let p = self.scopes.get(scope)?.ports.get(idx)?;
            (p.target, p.resolved, p.span)
        };
        if let Some(r) = resolved {
            return r;
        }
        if depth > MAX_INSTANCE_DEPTH + 2 {
            return None;
        }
        if let Some(p) = self
            .scopes
            .get_mut(scope)
            .and_then(|s| s.ports.get_mut(idx))
        {
            p.resolved = Some(None);
        }
        let r = self.node_path(scope, target, true, depth + 1);
        if let Some(n) = r {
            if let Some(node) = self.model.nodes.get(n.idx()) {
                if node.kind.is_two_port() {
                    let d = Diagnostic::error(
                        codes::PORT_ON_TWO_PORT,
                        format!("port must name a junction or a one-port element, `{}` is a {}", target.text(), node.kind),
                        target.span,
                    )
                    .with_label("two-port element")
                    .with_secondary(span, "port declared here")
                    .with_help("put a junction between the port and the two-port element and name the junction");
                    self.err(d);
                }
            }
        }
        if let Some(p) = self
            .scopes
            .get_mut(scope)
            .and_then(|s| s.ports.get_mut(idx))
        {
            p.resolved = Some(r);
        }
        if let Some(n) = r {
            self.port_nodes.insert(n);
        }
        r
    }

    /// Resolve a node path (junction, element, or port) from `scope`.
    /// `bond`: from a bond (inner nodes of instances must be ports).
    pub(super) fn node_path(
        &mut self,
        scope: usize,
        path: &ast::Path,
        bond: bool,
        depth: usize,
    ) -> Option<NodeId> {
        let mut cur = scope;
        let n = path.parts.len();
        for (i, part) in path.parts.iter().enumerate() {
            let last = i + 1 == n;
            let ent = self
                .scopes
                .get(cur)?
                .names
                .get(part.name.as_str())
                .map(|x| x.0);
            let ent = match ent {
                Some(e) => e,
                None => {
                    // alias ports (port n1: .. = n1) are not in names but are nodes anyway
                    self.unknown_node(cur, i > 0, part, bond);
                    return None;
                }
            };
            match ent {
                Entity::Instance(c) if !last => cur = c,
                Entity::Instance(c) => {
                    let comp = self
                        .scopes
                        .get(c)
                        .map(|s| s.comp_name.clone())
                        .unwrap_or_default();
                    let ports = self.port_list(c);
                    let d = Diagnostic::error(
                        codes::BOND_TO_INSTANCE,
                        format!("`{}` is an instance of `{comp}`, not a node", path.text()),
                        path.span,
                    )
                    .with_label("instance")
                    .with_help(if ports.is_empty() {
                        format!("`{comp}` has no ports")
                    } else {
                        format!(
                            "connect to one of its ports: {}",
                            ports
                                .iter()
                                .map(|p| format!("`{}.{p}`", path.text()))
                                .collect::<Vec<_>>()
                                .join(", ")
                        )
                    });
                    self.err(d);
                    return None;
                }
                Entity::Node(id) if last => {
                    if bond && i > 0 && !self.is_port_node(cur, &part.name) {
                        let comp = self
                            .scopes
                            .get(cur)
                            .map(|s| s.comp_name.clone())
                            .unwrap_or_default();
                        let ports = self.port_list(cur);
                        let mut d = Diagnostic::error(
                            codes::BOND_TO_MISSING_PORT,
                            format!("`{}` is not a port of `{comp}`", part.name),
                            part.span,
                        )
                        .with_label("inner node, not a port");
                        d = d.with_help(if ports.is_empty() {
                            format!("`{comp}` has no ports")
                        } else {
                            format!(
                                "bonds reach into a component only through its ports: {}",
                                ports.join(", ")
                            )
                        });
                        self.err(d);
                        return None;
                    }
                    return Some(id);
                }
                Entity::Port(pi) if last => return self.port_node(cur, pi, depth + 1),
                _ => {
                    let what = match ent {
                        Entity::Param(_) => "a parameter",
                        Entity::Signal(_) => "a signal",
                        Entity::Table(_) => "a table",
                        Entity::Node(_) | Entity::Port(_) => "a node",
                        Entity::Instance(_) => "an instance",
                    };
                    let d = Diagnostic::error(
                        codes::BOND_TO_NON_NODE,
                        format!("`{}` is {what}, not a node", part.name),
                        part.span,
                    )
                    .with_label(format!(
                        "expected a junction, an element or a port, found {what}"
                    ));
                    self.err(d);
                    return None;
                }
            }
        }
        None
    }

    pub(super) fn is_port_node(&self, scope: usize, name: &str) -> bool {
        self.scopes
            .get(scope)
            .is_some_and(|s| s.ports.iter().any(|p| p.name == name))
    }

    pub(super) fn port_list(&self, scope: usize) -> Vec<String> {
        self.scopes
            .get(scope)
            .map(|s| s.ports.iter().map(|p| p.name.clone()).collect())
            .unwrap_or_default()
    }

    pub(super) fn unknown_node(
        &mut self,
        scope: usize,
        inside: bool,
        part: &ast::Ident,
        bond: bool,
    ) {
        let Some(sc) = self.scope_to_report(scope, inside, part) else {
            return;
        };
        let comp = sc.comp_name.clone();
        let mut d;
        if inside && bond {
            let ports = self.port_list(scope);
            d = Diagnostic::error(
                codes::BOND_TO_MISSING_PORT,
                format!("`{comp}` has no port `{}`", part.name),
                part.span,
            )
            .with_label("no such port");
            d = match did_you_mean(&part.name, ports.iter().map(|s| s.as_str())) {
                Some(s) => d.with_help(format!("did you mean `{s}`?")),
                None if ports.is_empty() => d.with_help(format!("`{comp}` has no ports")),
                None => d.with_help(format!("the ports of `{comp}` are: {}", ports.join(", "))),
            };
        } else {
            let cands: Vec<String> = sc
                .names
                .order()
                .iter()
                .filter(|n| {
                    matches!(
                        sc.names.get(n).map(|x| x.0),
                        Some(Entity::Node(_) | Entity::Port(_) | Entity::Instance(_))
                    )
                })
                .map(|n| n.to_string())
                .chain(sc.ports.iter().map(|p| p.name.clone()))
                .collect();
            let whose = if inside {
                format!(" in `{comp}`")
            } else {
                String::new()
            };
            d = Diagnostic::error(
                codes::UNKNOWN_NAME,
                format!("unknown node `{}`{whose}", part.name),
                part.span,
            )
            .with_label("not declared");
            d = match did_you_mean(&part.name, cands.iter().map(|s| s.as_str())) {
                Some(s) => d.with_help(format!("did you mean `{s}`?")),
                None => d.with_help(
                    "declare it as a junction (`0 name`, `1 name`) or an element (`C name = ...`)",
                ),
            };
        }
        self.err(d);
    }

    /// The domain of a bond endpoint if it is written as a port, with a description.
    pub(super) fn endpoint_port(&self, scope: usize, path: &ast::Path) -> Option<(Domain, String)> {
        let mut cur = scope;
        let n = path.parts.len();
        for (i, part) in path.parts.iter().enumerate() {
            let sc = self.scopes.get(cur)?;
            if i + 1 == n {
                let p = sc.ports.iter().find(|p| p.name == part.name)?;
                let d = p.domain?;
                return Some((d, format!("port `{}` of `{}`", p.name, sc.comp_name)));
            }
            match sc.names.get(part.name.as_str())?.0 {
                Entity::Instance(c) => cur = c,
                _ => return None,
            }
        }
        None
    }

    pub(super) fn resolve_bonds(&mut self) {
        for s in 0..self.scopes.len() {
            let nports = self.scopes.get(s).map_or(0, |x| x.ports.len());
            for p in 0..nports {
                self.port_node(s, p, 0);
            }
        }
        // one buffer for the endpoints of every bond statement
        let mut ids: Vec<Option<NodeId>> = Vec::new();
        for s in 0..self.scopes.len() {
            let (stmts, early) = match self.scopes.get_mut(s) {
                Some(x) => (x.stmts, std::mem::take(&mut x.early)),
                None => (&[][..], Vec::new()),
            };
            let mut early = early.into_iter();
            for st in stmts {
                let StmtKind::Bond { nodes, arrows } = &st.kind else {
                    continue;
                };
                ids.clear();
                for p in nodes {
                    let id = match early.next() {
                        Some(e) if e != NO_NODE => Some(NodeId(e)),
                        _ => self.node_path(s, p, true, 0),
                    };
                    ids.push(id);
                }
                for (i, (stroke, _asp)) in arrows.iter().enumerate() {
                    let (Some(pa), Some(pb)) = (nodes.get(i), nodes.get(i + 1)) else {
                        continue;
                    };
                    let span = pa.span.to(pb.span);
                    let (Some(Some(a)), Some(Some(b))) = (ids.get(i), ids.get(i + 1)) else {
                        for x in [ids.get(i), ids.get(i + 1)].into_iter().flatten().flatten() {
                            self.excused.insert(*x);
                        }
                        continue;
                    };
                    if a == b {
                        let d = Diagnostic::error(
                            codes::SELF_BOND,
                            format!("bond from `{}` to itself", pa.text()),
                            span,
                        )
                        .with_label("both ends are the same node");
                        self.err(d);
                        continue;
                    }
                    let da = self.endpoint_port(s, pa);
                    let db = self.endpoint_port(s, pb);
                    let mut mismatch = false;
                    if let (Some((x, dx)), Some((y, dy))) = (&da, &db) {
                        if x != y {
                            mismatch = true;
                            let d = Diagnostic::error(
                                codes::PORT_DOMAIN_MISMATCH,
                                format!("{dy} expects {}, got {}", y.name(), x.name()),
                                pb.span,
                            )
                            .with_label(format!("{} port", y.name()))
                            .with_secondary(pa.span, format!("{dx} is {}", x.name()))
                            .with_help("a bond joins two ports of the same domain; put a TF or GY between domains");
                            self.err(d);
                        }
                    }
                    self.model.bonds.push(Bond {
                        from: *a,
                        to: *b,
                        forced: *stroke,
                        domain: if mismatch { Some(Domain::Signal) } else { None },
                        span,
                    });
                }
            }
        }
    }
}
