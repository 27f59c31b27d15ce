//! Elements: each element's value, unit and law, checked against its kind
//! and domain; the bond count of two-port elements and junctions.

use super::*;

/// "a C", "an R", ...
pub(super) fn article(k: NodeKind) -> String {
    let an = matches!(
        k,
        NodeKind::R
            | NodeKind::I
            | NodeKind::MR
            | NodeKind::MSe
            | NodeKind::MSf
            | NodeKind::MTF
            | NodeKind::MGY
            | NodeKind::Se
            | NodeKind::Sf
    );
    format!("{} {k}", if an { "an" } else { "a" })
}

impl<'a> Elab<'a> {
    pub(super) fn elements(&mut self) {
        let elems = std::mem::take(&mut self.elems);
        for el in &elems {
            self.element(el);
        }
        self.elems = elems;
    }

    pub(super) fn expected_param_dim(&self, el: &ElementSource) -> MaybeDim {
        kind_dim(
            el.kind,
            self.node_domains.get(el.node.idx()).copied().flatten()?,
        )
    }

    /// The dimension of an element's `= value` where it can be known before
    /// the domains are: its written unit, or an expression of parameters
    /// and numbers. `None` for a plain number (it is in the SI unit of the
    /// domain, whatever that is) and for anything else.
    pub(super) fn value_dim(&self, el: &ElementSource) -> Option<Dim> {
        let v = el.value?;
        if let Some(u) = el.unit {
            return self.unit_of_quiet(Some(u)).map(|x| x.1);
        }
        if matches!(v.kind, ExprKind::Num(_)) {
            return None;
        }
        self.probe_dim(el.scope, v)
    }

    /// [`Elab::value_dim`] of an expression: numbers, parameters (also
    /// `inst.p`), `pi`, `+ - * /`, a power with a number for exponent and
    /// `sqrt`; reads the parameters' dimensions and reports nothing.
    pub(super) fn probe_dim(&self, scope: usize, e: &ast::Expr) -> Option<Dim> {
        match &e.kind {
            ExprKind::Num(_) => Some(Dim::ONE),
            ExprKind::Name(p) => {
                let mut cur = scope;
                let n = p.parts.len();
                for (i, part) in p.parts.iter().enumerate() {
                    let last = i + 1 == n;
                    let ent = self.ent(cur, part.name.as_str());
                    match ent {
                        Some(Entity::Instance(c)) if !last => cur = c,
                        Some(Entity::Param(id)) if last => {
                            return self.param_dims.get(id.idx()).copied().flatten()
                        }
                        None if n == 1 && part.name == "pi" => return Some(Dim::ONE),
                        _ => return None,
                    }
                }
                None
            }
            ExprKind::Unary(UnOp::Neg, a) => self.probe_dim(scope, a),
            ExprKind::Bin(op, a, b) => {
                let x = self.probe_dim(scope, a)?;
                match op {
                    BinOp::Pow => match b.kind {
                        ExprKind::Num(k) => units::powf(x, k),
                        _ => None,
                    },
                    BinOp::Add | BinOp::Sub => (self.probe_dim(scope, b)? == x).then_some(x),
                    BinOp::Mul => Some(units::mul(x, self.probe_dim(scope, b)?)),
                    BinOp::Div => Some(units::div(x, self.probe_dim(scope, b)?)),
                    _ => None,
                }
            }
            ExprKind::Call(f, args) if f.name == "sqrt" && args.len() == 1 => {
                units::powf(self.probe_dim(scope, &args[0])?, 0.5)
            }
            _ => None,
        }
    }

    /// The value of an element that is not modulated must be constant:
    /// report the signal, node or time it reads at `dynamic`.
    fn require_constant(
        &mut self,
        modulated: bool,
        dynamic: Option<Span>,
        kind: NodeKind,
        nname: &str,
    ) {
        if modulated {
            return;
        }
        if let Some(s) = dynamic {
            let dg = Diagnostic::error(
                codes::SIGNAL_IN_NON_MODULATED,
                format!("`{kind} {nname}` is not modulated, so its value must be constant"),
                s,
            )
            .with_label("reads a signal, a node or the time")
            .with_help(Self::modulated_help(kind));
            self.err(dg);
        }
    }

    pub(super) fn modulated_help(kind: NodeKind) -> String {
        match kind {
            NodeKind::Se => "use `MSe` for an effort source driven by a signal".into(),
            NodeKind::Sf => "use `MSf` for a flow source driven by a signal".into(),
            NodeKind::R => "use `MR` for a resistance driven by a signal, or write the law in braces: `R x { e = ... }`".into(),
            NodeKind::TF => "use `MTF` for a modulated transformer".into(),
            NodeKind::GY => "use `MGY` for a modulated gyrator".into(),
            NodeKind::C => "write a law that depends on signals in braces: `C x { e = ... }`".into(),
            NodeKind::I => "write a law that depends on signals in braces: `I x { f = ... }`".into(),
            _ => "use a modulated element (MSe, MSf, MR, MTF, MGY)".into(),
        }
    }

    pub(super) fn element(&mut self, el: &ElementSource<'a>) {
        let kind = el.kind;
        let nname = el.name.name.clone();
        let mut law: Option<(Law, Span)> = None;
        let mut init = None;
        let modulated = matches!(
            kind,
            NodeKind::MSe | NodeKind::MSf | NodeKind::MR | NodeKind::MTF | NodeKind::MGY
        );
        let set_law = |this: &mut Self, l: Law, sp: Span, law: &mut Option<(Law, Span)>| {
            if let Some((_, prev)) = law {
                let d = Diagnostic::error(
                    codes::DUPLICATE_LAW,
                    format!("element `{nname}` has two laws"),
                    sp,
                )
                .with_label("second law")
                .with_secondary(*prev, "first law")
                .with_help("give an element one law: either `= value` or one equation in braces");
                this.err(d);
            } else {
                *law = Some((l, sp));
            }
        };
        if let Some(v) = el.value {
            let mut cx = ResolveCtx::new(el.scope);
            let (x, d) = self.resolve(v, &mut cx);
            // A plain number is in the SI unit of the element's law; a written
            // unit converts it (or is checked against the expression).
            let u = self.unit_of(el.unit);
            let (x, d) = match u {
                Some(_) => self.apply_unit(
                    "the value of",
                    &nname,
                    x,
                    d,
                    u,
                    el.unit.map(|u| u.span),
                    v.span,
                ),
                None if numbers_and_time_only(&x) => (x, None),
                None => (x, d),
            };
            self.require_constant(modulated, cx.dynamic, kind, &nname);
            self.check_param_law(el, d, v.span);
            set_law(self, Law::Param(x), v.span, &mut law);
        }
        for item in el.law {
            match item {
                LawItem::Assign { var, value } => {
                    let v = var.name.as_str();
                    let allowed: &[&str] = match kind {
                        NodeKind::Se | NodeKind::MSe => &["e"],
                        NodeKind::Sf | NodeKind::MSf => &["f"],
                        NodeKind::C => &["e", "q"],
                        NodeKind::I => &["f", "p"],
                        NodeKind::R | NodeKind::MR => &["e", "f"],
                        _ => &["r"],
                    };
                    if !allowed.contains(&v) {
                        let d = Diagnostic::error(
                            codes::LAW_VARIABLE_NOT_OF_KIND,
                            format!("{} law cannot give `{v}`", article(kind)),
                            var.span,
                        )
                        .with_label("not allowed here")
                        .with_help(format!(
                            "{} law is written as {}",
                            article(kind),
                            allowed
                                .iter()
                                .map(|a| format!("`{a} = ...`"))
                                .collect::<Vec<_>>()
                                .join(" or ")
                        ));
                        self.err(d);
                        continue;
                    }
                    let source_like = matches!(
                        kind,
                        NodeKind::Se | NodeKind::MSe | NodeKind::Sf | NodeKind::MSf
                    ) || v == "r";
                    let mut cx = ResolveCtx::new(el.scope);
                    if !source_like {
                        cx.law = Some((el.node, kind));
                    }
                    let (x, d) = self.resolve(value, &mut cx);
                    if source_like {
                        let d = d.filter(|_| !numbers_and_time_only(&x));
                        self.require_constant(modulated, cx.dynamic, kind, &nname);
                        self.check_param_law(el, d, value.span);
                        set_law(self, Law::Param(x), value.span, &mut law);
                        continue;
                    }
                    let pv = match v {
                        "e" => PortVar::E,
                        "f" => PortVar::F,
                        "q" => PortVar::Q,
                        _ => PortVar::P,
                    };
                    let input = match (kind, pv) {
                        (NodeKind::C, PortVar::E) => PortVar::Q,
                        (NodeKind::C, _) => PortVar::E,
                        (NodeKind::I, PortVar::F) => PortVar::P,
                        (NodeKind::I, _) => PortVar::F,
                        (_, PortVar::E) => PortVar::F,
                        _ => PortVar::E,
                    };
                    let mut bad = None;
                    x.walk(&mut |y| {
                        if let Expr::NodeVar(n, w) = y {
                            if *n == el.node && *w != input && bad.is_none() {
                                bad = Some(*w);
                            }
                        }
                    });
                    if let Some(w) = bad {
                        let d = Diagnostic::error(
                            codes::LAW_WRONG_OWN_VARIABLE,
                            format!("the law `{v} = ...` of `{nname}` may only use `{}` of the element, but it uses `{}`", input.letter(), w.letter()),
                            value.span,
                        )
                        .with_label(format!("must be a function of `{}`", input.letter()))
                        .with_help(format!(
                            "{} law is `{v} = expr({})`; parameters, signals and sensors of other nodes are fine",
                            article(kind),
                            input.letter()
                        ));
                        self.err(d);
                    }
                    let dom = self.node_domains.get(el.node.idx()).copied().flatten();
                    if let (Some(l), Some(r)) = (var_dim(dom, pv), d) {
                        if l != r {
                            let dg = Diagnostic::error(
                                codes::LAW_UNIT_MISMATCH,
                                format!("unit mismatch in the law of `{nname}`"),
                                value.span,
                            )
                            .with_label(format!(
                                "left side is {}, right side is {}",
                                units::show(l),
                                units::show(r)
                            ))
                            .with_secondary(
                                var.span,
                                format!(
                                    "`{v}` of a {} element is {}",
                                    dom.map_or("", |d| d.name()),
                                    units::show(l)
                                ),
                            );
                            self.err(dg);
                        }
                    }
                    set_law(
                        self,
                        Law::Explicit { var: pv, expr: x },
                        value.span,
                        &mut law,
                    );
                }
                LawItem::Init { var, value } => {
                    let v = var.name.as_str();
                    let pv = match (kind, v) {
                        (NodeKind::C, "q") => Some(PortVar::Q),
                        (NodeKind::C, "e") => Some(PortVar::E),
                        (NodeKind::I, "p") => Some(PortVar::P),
                        (NodeKind::I, "f") => Some(PortVar::F),
                        _ => None,
                    };
                    let Some(pv) = pv else {
                        let help = match kind {
                            NodeKind::C => {
                                "a C starts from `init q = ...` or `init e = ...`".to_string()
                            }
                            NodeKind::I => {
                                "an I starts from `init p = ...` or `init f = ...`".to_string()
                            }
                            _ => format!(
                                "only C and I elements store energy; {} has no initial value",
                                article(kind)
                            ),
                        };
                        let d = Diagnostic::error(
                            codes::INIT_NOT_ALLOWED,
                            format!("`init {v}` is not allowed for {}", article(kind)),
                            var.span,
                        )
                        .with_label("not an initial value of this element")
                        .with_help(help);
                        self.err(d);
                        continue;
                    };
                    let mut cx = ResolveCtx::new(el.scope);
                    let (x, d) = self.resolve(value, &mut cx);
                    self.const_only(
                        &cx,
                        "the initial value of",
                        &nname,
                        "initial values are parameter expressions",
                    );
                    let dom = self.node_domains.get(el.node.idx()).copied().flatten();
                    // a plain number is in the SI unit of the variable, as an
                    // element's plain-number value is in its law's
                    let d = d.filter(|_| Self::literal_value(&x).is_none());
                    if let (Some(l), Some(r)) = (var_dim(dom, pv), d) {
                        if l != r {
                            let dg = Diagnostic::error(
                                codes::LAW_UNIT_MISMATCH,
                                format!("unit mismatch in the initial value of `{nname}`"),
                                value.span,
                            )
                            .with_label(format!(
                                "`{v}` is {}, the value is {}",
                                units::show(l),
                                units::show(r)
                            ));
                            self.err(dg);
                        }
                    }
                    if init.is_some() {
                        let d = Diagnostic::error(
                            codes::DUPLICATE_LAW,
                            format!("element `{nname}` has two initial values"),
                            var.span,
                        )
                        .with_label("second `init`");
                        self.err(d);
                    }
                    init = Some((pv, x));
                }
            }
        }
        let law = match law {
            Some((l, _)) => l,
            None => {
                let example = match kind {
                    NodeKind::C => format!("`C {nname} = compliance` or `C {nname} {{ e = ... }}`"),
                    NodeKind::I => format!("`I {nname} = inertance` or `I {nname} {{ f = ... }}`"),
                    NodeKind::R | NodeKind::MR => {
                        format!("`{kind} {nname} = resistance` or `{kind} {nname} {{ e = ... }}`")
                    }
                    NodeKind::TF | NodeKind::GY | NodeKind::MTF | NodeKind::MGY => {
                        format!("`{kind} {nname} = ratio`")
                    }
                    _ => format!("`{kind} {nname} = value`"),
                };
                let d = Diagnostic::error(
                    codes::MISSING_LAW,
                    format!("element `{nname}` has no law"),
                    el.name.span,
                )
                .with_label("needs a value or a law")
                .with_help(format!("write {example}"));
                self.err(d);
                Law::Param(Expr::Num(0.0))
            }
        };
        if let Some(n) = self.model.nodes.get_mut(el.node.idx()) {
            n.law = law;
            n.init = init.map(Box::new);
        }
    }

    pub(super) fn check_param_law(&mut self, el: &ElementSource, d: MaybeDim, span: Span) {
        let Some(d) = d else {
            return;
        };
        if el.kind.is_two_port() {
            return; // checked with the bonds
        }
        if let Some(want) = self.expected_param_dim(el) {
            if want != d {
                let what = match el.kind {
                    NodeKind::Se | NodeKind::MSe => "effort",
                    NodeKind::Sf | NodeKind::MSf => "flow",
                    NodeKind::C => "compliance",
                    NodeKind::I => "inertance",
                    _ => "resistance",
                };
                let dom = self
                    .node_domains
                    .get(el.node.idx())
                    .copied()
                    .flatten()
                    .map_or("", |x| x.name());
                let dg = Diagnostic::error(
                    codes::LAW_UNIT_MISMATCH,
                    format!("unit mismatch in the law of `{}`", el.name.name),
                    span,
                )
                .with_label(format!("the value is {}", units::show(d)))
                .with_note(format!("the {what} of a {dom} {} is {}", el.kind, units::show(want)))
                .with_help(if d == units::inv(want) {
                    let eg = match el.kind {
                        NodeKind::C => ", e.g. `= 1 / k` for a stiffness k",
                        NodeKind::R | NodeKind::MR => ", e.g. `= 1 / G` for a conductance G",
                        _ => "",
                    };
                    format!("the value is in the inverse unit: {} takes its {what}{eg}", article(el.kind))
                } else {
                    "a plain number is taken in SI units of the element; otherwise write the unit, e.g. `= 2 [N*s/m]`".to_string()
                });
                let dg = match self.domain_origin(el.node) {
                    Some((sp, from)) if sp != el.name.span => {
                        dg.with_secondary(sp, format!("{dom} from {from}"))
                    }
                    _ => dg,
                };
                self.err(dg);
            }
        }
    }

    pub(super) fn check_two_ports(&mut self, lib: bool) {
        // bonds per node, built once (a scan per node would be quadratic), in
        // bond order, as one flat array: node i's are
        // `flat[start[i]..start[i + 1]]` (no `Vec` per node)
        let n = self.model.nodes.len();
        let mut start = vec![0u32; n + 1];
        let ends = |b: &Bond| {
            let to = (b.to != b.from).then_some(b.to.idx());
            [Some(b.from.idx()), to]
                .into_iter()
                .flatten()
                .filter(|&x| x < n)
        };
        for b in &self.model.bonds {
            for x in ends(b) {
                start[x + 1] += 1;
            }
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill: Vec<u32> = start[..n].to_vec();
        let mut flat = vec![0u32; start[n] as usize];
        for (j, b) in self.model.bonds.iter().enumerate() {
            for x in ends(b) {
                flat[fill[x] as usize] = j as u32;
                fill[x] += 1;
            }
        }
        drop(fill);
        let mut bonds: Vec<&Bond> = Vec::new();
        for (i, node) in self.model.nodes.iter().enumerate() {
            let id = NodeId::from(i);
            let nname = self.model.name(node.name);
            bonds.clear();
            bonds.extend(
                flat[start[i] as usize..start[i + 1] as usize]
                    .iter()
                    .map(|&j| &self.model.bonds[j as usize]),
            );
            let mut ds = Vec::new();
            if node.kind.is_two_port() {
                let ins: Vec<&&Bond> = bonds.iter().filter(|b| b.to == id).collect();
                let outs: Vec<&&Bond> = bonds.iter().filter(|b| b.from == id).collect();
                if (ins.len() != 1 || outs.len() != 1) && !self.excused.contains(&id) {
                    let msg = if bonds.len() == 2 && ins.len() == 2 {
                        format!("{} `{}` has both bonds pointing into it", node.kind, nname)
                    } else if bonds.len() == 2 && outs.len() == 2 {
                        format!(
                            "{} `{}` has both bonds pointing out of it",
                            node.kind, nname
                        )
                    } else {
                        format!(
                            "{} `{}` needs exactly two bonds, one in and one out; it has {}",
                            node.kind,
                            nname,
                            bonds.len()
                        )
                    };
                    let mut d = Diagnostic::error(codes::TWO_PORT_BOND_COUNT, msg, node.span)
                        .with_label("two-port element")
                        .with_help("a two-port sits in a chain: `a -> TF -> b` (power in from `a`, out to `b`)");
                    for b in &bonds {
                        d = d.with_secondary(
                            b.span,
                            if b.to == id { "bond in" } else { "bond out" },
                        );
                    }
                    ds.push(d);
                } else if let (Some(bi), Some(bo)) = (ins.first(), outs.first()) {
                    // modulus dimension
                    if let (Some(di), Some(dout), Law::Param(r)) = (bi.domain, bo.domain, &node.law)
                    {
                        if let (Some((ei, fi)), Some((eo, fo))) =
                            (domain_dims(di), domain_dims(dout))
                        {
                            let want = if node.kind.is_transformer() {
                                units::div(eo, ei)
                            } else {
                                units::div(ei, fo)
                            };
                            let _ = (fi, fo);
                            let got = self.law_dim(r);
                            if let Some(got) = got {
                                if got != want {
                                    let inverted = got == units::inv(want);
                                    let (code, mut d) = if inverted {
                                        (
                                            codes::RATIO_LOOKS_INVERTED,
                                            Diagnostic::warning(
                                                codes::RATIO_LOOKS_INVERTED,
                                                format!(
                                                    "the ratio of {} `{}` looks inverted",
                                                    node.kind,
                                                    nname.rsplit('.').next().unwrap_or(nname)
                                                ),
                                                node.span,
                                            ),
                                        )
                                    } else {
                                        (
                                            codes::RATIO_UNIT_MISMATCH,
                                            Diagnostic::error(
                                                codes::RATIO_UNIT_MISMATCH,
                                                format!(
                                                    "unit mismatch in the ratio of {} `{}`",
                                                    node.kind, nname
                                                ),
                                                node.span,
                                            ),
                                        )
                                    };
                                    let _ = code;
                                    let rel = if node.kind.is_transformer() {
                                        "e_out = r * e_in"
                                    } else {
                                        "e_in = r * f_out"
                                    };
                                    d = d
                                        .with_label(format!(
                                            "the ratio is {}, but {rel} needs {}",
                                            units::show(got),
                                            units::show(want)
                                        ))
                                        .with_secondary(bi.span, format!("bond in: {}", di.name()))
                                        .with_secondary(
                                            bo.span,
                                            format!("bond out: {}", dout.name()),
                                        );
                                    if inverted {
                                        d = d.with_help("the bond into a TF is `in`, the bond out of it is `out`; write the reciprocal ratio (`1 / r`) or reverse the chain");
                                    }
                                    ds.push(d);
                                }
                            }
                        }
                    }
                }
            } else if !node.kind.is_junction() {
                if bonds.len() != 1
                    && !self.excused.contains(&id)
                    && !(lib && self.port_nodes.contains(&id) && bonds.is_empty())
                {
                    let msg = if bonds.is_empty() {
                        format!("element `{}` is not connected", nname)
                    } else {
                        format!(
                            "{} `{}` has {} bonds, a one-port element has exactly one",
                            node.kind,
                            nname,
                            bonds.len()
                        )
                    };
                    let mut d = Diagnostic::error(codes::ONE_PORT_BOND_COUNT, msg, node.span)
                        .with_label("one-port element");
                    for b in &bonds {
                        d = d.with_secondary(b.span, "bond");
                    }
                    if bonds.len() > 1 {
                        d = d.with_help("join several bonds at a junction (`0 name` or `1 name`) and bond the element to it");
                    } else {
                        d = d.with_help(format!(
                            "bond it to a junction: `j -> {}`",
                            nname.rsplit('.').next().unwrap_or("")
                        ));
                    }
                    ds.push(d);
                }
            } else if bonds.is_empty()
                && !(lib && self.port_nodes.contains(&id))
                && !self.port_nodes.contains(&id)
            {
                ds.push(
                    Diagnostic::warning(
                        codes::JUNCTION_WITHOUT_BONDS,
                        format!("junction `{}` has no bonds", nname),
                        node.span,
                    )
                    .with_label("unused junction"),
                );
            }
            self.diags.extend(ds);
        }
    }
}
