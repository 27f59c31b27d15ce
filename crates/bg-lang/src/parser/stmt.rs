//! Statements: AST nodes built from the pest pairs of one statement.

use super::fast::fast_element_kind;
use super::*;

/// The element kind the grammar accepted (`fast_element_kind`'s table).
pub(super) fn element_kind(s: &str) -> NodeKind {
    fast_element_kind(s).unwrap_or(NodeKind::MGY)
}

impl Builder<'_> {
    pub(super) fn sp(&self, p: &Pair<Rule>) -> Span {
        let s = p.as_span();
        Span::new(self.file, self.off + s.start(), self.off + s.end())
    }
    pub(super) fn ident(&self, p: Pair<Rule>) -> Ident {
        Ident {
            name: Name::new(p.as_str()),
            span: self.sp(&p),
        }
    }
    pub(super) fn path(&self, p: Pair<Rule>) -> Path {
        let span = self.sp(&p);
        Path {
            parts: p.into_inner().map(|i| self.ident(i)).collect(),
            span,
        }
    }
    pub(super) fn unit(&self, p: Pair<Rule>) -> Option<Box<Unit>> {
        let t = p.into_inner().find(|i| i.as_rule() == Rule::unit_text)?;
        Some(Box::new(Unit {
            text: t.as_str().to_string(),
            span: self.sp(&t),
        }))
    }

    /// A quoted string and its span; `None` (an error reported) when it is
    /// not closed, so that the statement holding it is dropped rather than
    /// read as naming the empty path.
    pub(super) fn str_lit(&mut self, p: Pair<Rule>) -> Option<(String, Span)> {
        let span = self.sp(&p);
        match p.into_inner().next() {
            Some(s) if s.as_rule() == Rule::string => {
                let inner = s.as_str();
                let t = inner
                    .strip_prefix('"')
                    .and_then(|x| x.strip_suffix('"'))
                    .unwrap_or(inner);
                Some((t.to_string(), span))
            }
            _ => {
                self.diags.push(
                    Diagnostic::error(codes::UNTERMINATED_STRING, "unterminated string", span)
                        .with_label("this string has no closing `\"`")
                        .with_help("close the string with `\"` on the same line"),
                );
                None
            }
        }
    }

    pub(super) fn stmt(&mut self, p: Pair<Rule>) -> Option<Stmt> {
        let span = self.sp(&p);
        let rule = p.as_rule();
        let mut it = p.into_inner().filter(|x| {
            !matches!(
                x.as_rule(),
                Rule::EQ
                    | Rule::COLON
                    | Rule::COMMA
                    | Rule::SEMI
                    | Rule::LPAREN
                    | Rule::RPAREN
                    | Rule::LBRACE
                    | Rule::RBRACE
                    | Rule::kw_import
                    | Rule::kw_param
                    | Rule::kw_signal
                    | Rule::kw_state
                    | Rule::kw_der
                    | Rule::kw_output
                    | Rule::kw_input
                    | Rule::kw_port
                    | Rule::kw_fn
                    | Rule::kw_table
                    | Rule::kw_sim
            )
        });
        let kind = match rule {
            Rule::import_stmt => {
                let (path, path_span) = self.str_lit(it.next()?)?;
                StmtKind::Import { path, path_span }
            }
            Rule::param_stmt | Rule::signal_stmt | Rule::state_stmt | Rule::output_stmt => {
                let name = self.ident(it.next()?);
                let value = self.expr(it.next()?, 0);
                let unit = it.next().and_then(|u| self.unit(u));
                match rule {
                    Rule::param_stmt => StmtKind::Param { name, value, unit },
                    Rule::signal_stmt => StmtKind::Signal { name, value, unit },
                    Rule::state_stmt => StmtKind::State {
                        name,
                        init: value,
                        unit,
                    },
                    _ => StmtKind::Output { name, value, unit },
                }
            }
            Rule::der_stmt => {
                let name = self.ident(it.next()?);
                let value = self.expr(it.next()?, 0);
                StmtKind::Der { name, value }
            }
            Rule::input_stmt => {
                let name = self.ident(it.next()?);
                let unit = it.next().and_then(|u| self.unit(u));
                StmtKind::Input { name, unit }
            }
            Rule::port_stmt => {
                let name = self.ident(it.next()?);
                let domain = self.ident(it.next()?);
                let target = self.path(it.next()?);
                StmtKind::Port {
                    name,
                    domain,
                    target,
                }
            }
            Rule::fn_stmt => {
                let name = self.ident(it.next()?);
                let mut params = Vec::new();
                let mut body = None;
                for x in it {
                    if x.as_rule() == Rule::ident {
                        params.push(self.ident(x));
                    } else if x.as_rule() == Rule::expr {
                        body = Some(self.expr(x, 0));
                    }
                }
                StmtKind::Fn {
                    name,
                    params,
                    body: body?,
                }
            }
            Rule::table_stmt => {
                let name = self.ident(it.next()?);
                let src = it.next()?;
                let src = if src.as_rule() == Rule::table_points {
                    let mut pts = Vec::new();
                    for pt in src.into_inner().filter(|x| x.as_rule() == Rule::point) {
                        let psp = self.sp(&pt);
                        let mut ex = pt.into_inner().filter(|x| x.as_rule() == Rule::expr);
                        let (Some(x), Some(y)) = (ex.next(), ex.next()) else {
                            continue;
                        };
                        let x = self.expr(x, 0);
                        let y = self.expr(y, 0);
                        pts.push(Point { x, y, span: psp });
                    }
                    TableSrc::Points(pts)
                } else {
                    let (path, span) = self.str_lit(src)?;
                    TableSrc::File { path, span }
                };
                StmtKind::Table { name, src }
            }
            Rule::sim_stmt => {
                let mut entries = Vec::new();
                for e in it.filter(|x| x.as_rule() == Rule::sim_entry) {
                    let mut ei = e.into_inner().filter(|x| x.as_rule() != Rule::EQ);
                    let (Some(k), Some(v)) = (ei.next(), ei.next()) else {
                        continue;
                    };
                    let k = self.ident(k);
                    let v = self.expr(v, 0);
                    entries.push((k, v));
                }
                StmtKind::Sim { entries }
            }
            Rule::junction_stmt => {
                let k = it.next()?;
                let kind = if k.as_str() == "0" {
                    NodeKind::Zero
                } else {
                    NodeKind::One
                };
                StmtKind::Junction {
                    kind,
                    names: it.map(|i| self.ident(i)).collect(),
                }
            }
            Rule::element_stmt => {
                let k = it.next()?;
                let kind_span = self.sp(&k);
                let kind = element_kind(k.as_str());
                let name = self.ident(it.next()?);
                let mut value = None;
                let mut unit = None;
                let mut law = Vec::new();
                for x in it {
                    match x.as_rule() {
                        Rule::expr => value = Some(self.expr(x, 0)),
                        Rule::unit => unit = self.unit(x),
                        Rule::law_block => {
                            for item in x.into_inner() {
                                let r = item.as_rule();
                                if r != Rule::init_item && r != Rule::assign_item {
                                    continue;
                                }
                                let mut ii = item
                                    .into_inner()
                                    .filter(|y| matches!(y.as_rule(), Rule::ident | Rule::expr));
                                let (Some(v), Some(e)) = (ii.next(), ii.next()) else {
                                    continue;
                                };
                                let var = self.ident(v);
                                let value = self.expr(e, 0);
                                law.push(if r == Rule::init_item {
                                    LawItem::Init { var, value }
                                } else {
                                    LawItem::Assign { var, value }
                                });
                            }
                        }
                        _ => {}
                    }
                }
                StmtKind::Element {
                    kind,
                    kind_span,
                    name,
                    value,
                    unit,
                    law: law.into_boxed_slice(),
                }
            }
            Rule::bond_stmt => {
                let mut nodes = List::new();
                let mut arrows = List::new();
                for x in it {
                    if x.as_rule() == Rule::path {
                        nodes.push(self.path(x));
                    } else if x.as_rule() == Rule::arrow {
                        let s = match x.as_str() {
                            "->|" => Some(Stroke::AtTo),
                            "|->" => Some(Stroke::AtFrom),
                            _ => None,
                        };
                        arrows.push((s, self.sp(&x)));
                    }
                }
                StmtKind::Bond { nodes, arrows }
            }
            Rule::instance_stmt => {
                let comp = self.ident(it.next()?);
                let name = self.ident(it.next()?);
                let mut args = Vec::new();
                for a in it.filter(|x| x.as_rule() == Rule::arg) {
                    let asp = self.sp(&a);
                    let mut ai = a.into_inner().filter(|x| x.as_rule() != Rule::EQ);
                    let (Some(n), Some(v)) = (ai.next(), ai.next()) else {
                        continue;
                    };
                    let name = self.ident(n);
                    let value = self.expr(v, 0);
                    let unit = ai.next().and_then(|u| self.unit(u));
                    args.push(Arg {
                        name,
                        value,
                        unit,
                        span: asp,
                    });
                }
                StmtKind::Instance { comp, name, args }
            }
            _ => return None,
        };
        Some(Stmt {
            kind,
            doc: None,
            span,
        })
    }
}
