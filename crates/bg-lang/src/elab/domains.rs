//! Physical domains: the effort and flow dimensions of each domain, and the
//! domain of every node, propagated from ports and element values.

use super::*;

/// The physical domains, in the order element values are matched against.
pub(super) const DOMAINS: [Domain; 4] = [
    Domain::Hydraulic,
    Domain::Translational,
    Domain::Rotational,
    Domain::Electrical,
];

pub(super) fn domain_dims(d: Domain) -> Option<(Dim, Dim)> {
    Some(match d {
        Domain::Hydraulic => (dim(-1, 1, -2, 0), dim(3, 0, -1, 0)),
        Domain::Translational => (dim(1, 1, -2, 0), dim(1, 0, -1, 0)),
        Domain::Rotational => (dim(2, 1, -2, 0), dim(0, 0, -1, 0)),
        Domain::Electrical => (dim(2, 1, -3, -1), dim(0, 0, 0, 1)),
        Domain::Signal => return None,
    })
}

/// The dimension of the value of an element of `kind` in domain `dom`:
/// distinct for every domain (a translational I is in kg, a rotational one
/// in kg m^2, a hydraulic one in kg/m^4, an electrical one in H), so a
/// value of known dimension names its domain.
pub(super) fn kind_dim(kind: NodeKind, dom: Domain) -> MaybeDim {
    let (e, f) = domain_dims(dom)?;
    let s = dim(0, 0, 1, 0);
    Some(match kind {
        NodeKind::Se | NodeKind::MSe => e,
        NodeKind::Sf | NodeKind::MSf => f,
        NodeKind::C => units::div(units::mul(f, s), e),
        NodeKind::I => units::div(units::mul(e, s), f),
        NodeKind::R | NodeKind::MR => units::div(e, f),
        _ => return None,
    })
}

pub(super) fn var_dim(d: Option<Domain>, v: PortVar) -> MaybeDim {
    let (e, f) = domain_dims(d?)?;
    let s = dim(0, 0, 1, 0);
    Some(match v {
        PortVar::E => e,
        PortVar::F => f,
        PortVar::Q => units::mul(f, s),
        PortVar::P => units::mul(e, s),
    })
}

pub(super) fn parse_domain(s: &str) -> Option<Domain> {
    Some(match s {
        "hydraulic" => Domain::Hydraulic,
        "translational" => Domain::Translational,
        "rotational" => Domain::Rotational,
        "electrical" => Domain::Electrical,
        _ => return None,
    })
}

impl<'a> Elab<'a> {
    pub(super) fn propagate_domains(&mut self) {
        let n = self.model.nodes.len();
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(p: &mut [usize], mut x: usize) -> usize {
            while p[x] != x {
                p[x] = p[p[x]];
                x = p[x];
            }
            x
        }
        let two =
            |m: &FlatModel, id: NodeId| m.nodes.get(id.idx()).is_none_or(|x| x.kind.is_two_port());
        for b in &self.model.bonds {
            if b.domain == Some(Domain::Signal) {
                continue; // reported mismatch
            }
            if !two(&self.model, b.from) && !two(&self.model, b.to) {
                let (x, y) = (
                    find(&mut parent, b.from.idx()),
                    find(&mut parent, b.to.idx()),
                );
                parent[x] = y;
            }
        }
        // per root, an index into `doms`: the domain and where it comes from
        // (an array, where a map was probed once per node)
        let mut set_dom: Vec<u32> = vec![u32::MAX; n];
        let mut doms: Vec<(Domain, Span, String)> = Vec::new();
        let mut conflicts = Vec::new();
        for s in 0..self.scopes.len() {
            let comp = self
                .scopes
                .get(s)
                .map(|x| x.comp_name.clone())
                .unwrap_or_default();
            #[allow(clippy::type_complexity)]
            let ports: Vec<(Option<Domain>, Option<Option<NodeId>>, Span, String)> = self
                .scopes
                .get(s)
                .map(|x| {
                    x.ports
                        .iter()
                        .map(|p| (p.domain, p.resolved, p.span, p.name.clone()))
                        .collect()
                })
                .unwrap_or_default();
            for (d, r, sp, pname) in ports {
                let (Some(d), Some(Some(nid))) = (d, r) else {
                    continue;
                };
                if nid.idx() >= n || two(&self.model, nid) {
                    continue;
                }
                let root = find(&mut parent, nid.idx());
                match doms.get(set_dom[root] as usize) {
                    Some((d0, sp0, what)) if *d0 != d => {
                        conflicts.push((
                            d,
                            sp,
                            format!("port `{pname}` of `{comp}`"),
                            *d0,
                            *sp0,
                            what.clone(),
                        ));
                    }
                    Some(_) => {}
                    None => {
                        set_dom[root] = doms.len() as u32;
                        doms.push((d, sp, format!("port `{pname}` of `{comp}`")));
                    }
                }
            }
        }
        // The parts of the graph that no port reaches take the domain their
        // elements' values name (`Se F = 1 [N]`, `I mass = m` with m in kg):
        // the first such element in source order sets it, and the values of
        // the others are checked against it (E0404), as they are against a
        // port's domain.
        for el in &self.elems {
            let i = el.node.idx();
            if i >= n || el.kind.is_two_port() {
                continue;
            }
            let root = find(&mut parent, i);
            if set_dom[root] != u32::MAX {
                continue;
            }
            let Some(d) = self.value_dim(el) else {
                continue;
            };
            let mut named = DOMAINS
                .iter()
                .filter(|&&dom| kind_dim(el.kind, dom) == Some(d));
            if let (Some(&dom), None) = (named.next(), named.next()) {
                set_dom[root] = doms.len() as u32;
                doms.push((
                    dom,
                    el.name.span,
                    format!(
                        "`{} {}`, whose value is {}",
                        el.kind,
                        el.name.name,
                        units::show(d)
                    ),
                ));
            }
        }
        let mut seen = FxHashSet::default();
        for (d, sp, what, d0, sp0, what0) in conflicts {
            if !seen.insert((sp.start, sp.file)) {
                continue;
            }
            let e = Diagnostic::error(
                codes::DOMAIN_CONFLICT,
                format!(
                    "{what} is {} but it is connected to {what0}, which is {}",
                    d.name(),
                    d0.name()
                ),
                sp,
            )
            .with_label(format!("{} port", d.name()))
            .with_secondary(sp0, format!("{} port", d0.name()))
            .with_help("only TF and GY elements connect different domains");
            self.err(e);
        }
        self.domain_from = vec![u32::MAX; n];
        for i in 0..n {
            if two(&self.model, NodeId::from(i)) {
                continue;
            }
            let k = set_dom[find(&mut parent, i)];
            let Some(&(d, _, _)) = doms.get(k as usize) else {
                continue;
            };
            self.node_domains[i] = Some(d);
            if let Some(node) = self.model.nodes.get_mut(i) {
                node.domain = Some(d);
            }
            self.domain_from[i] = k;
        }
        self.domain_origins = doms.into_iter().map(|(_, sp, what)| (sp, what)).collect();
        for bi in 0..self.model.bonds.len() {
            let (f, t, dom) = {
                let b = &self.model.bonds[bi];
                (b.from, b.to, b.domain)
            };
            let d = if dom == Some(Domain::Signal) {
                None
            } else if !two(&self.model, f) {
                self.node_domains.get(f.idx()).copied().flatten()
            } else if !two(&self.model, t) {
                self.node_domains.get(t.idx()).copied().flatten()
            } else {
                None
            };
            self.model.bonds[bi].domain = d;
        }
    }

    /// Where the domain of `node` was set (a port, or an element's value).
    pub(super) fn domain_origin(&self, node: NodeId) -> Option<(Span, String)> {
        let k = *self.domain_from.get(node.idx())?;
        self.domain_origins.get(k as usize).cloned()
    }
}
