//! Building a [`FlatModel`] in code: for tests, benchmarks and tools that do
//! not go through the parser.
//!
//! ```
//! use bg_causality::builder::Builder;
//! use bg_lang::ir::{Expr, Law, NodeKind};
//! let mut b = Builder::new("msd");
//! b.node("F", NodeKind::Se, Law::Param(Expr::Num(1.0)));
//! b.node("v", NodeKind::One, Law::None);
//! b.node("m", NodeKind::I, Law::Param(Expr::Num(2.0)));
//! b.bond("F", "v");
//! b.bond("v", "m");
//! let model = b.finish();
//! assert_eq!(model.bonds.len(), 2);
//! ```

use rustc_hash::FxHashMap;

use bg_lang::ir::{
    Bond, BondId, Expr, FlatModel, Law, Node, NodeId, NodeKind, PortVar, Span, Stroke,
};

/// Incremental builder. Every node and bond gets a distinct fake span
/// (nodes at 10 i, bonds at 100 000 + 10 j) so diagnostics can be checked.
#[derive(Default)]
pub struct Builder {
    model: FlatModel,
    names: FxHashMap<String, NodeId>,
    instance: String,
}

impl Builder {
    pub fn new(name: &str) -> Self {
        Builder {
            model: FlatModel {
                name: name.to_string(),
                ..FlatModel::default()
            },
            ..Builder::default()
        }
    }

    /// Nodes added from now on belong to this instance path (`""`: top level).
    /// Their names are prefixed with it (`inst.name`).
    pub fn instance(&mut self, path: &str) -> &mut Self {
        self.instance = path.to_string();
        self
    }

    /// The span the builder gives node `i`.
    pub fn node_span(i: usize) -> Span {
        Span::new(0, 10 * i, 10 * i + 5)
    }

    /// The span the builder gives bond `j`.
    pub fn bond_span(j: usize) -> Span {
        Span::new(0, 100_000 + 10 * j, 100_000 + 10 * j + 5)
    }

    /// Add a node; returns its id. With an instance set, the full name is `instance.name`.
    pub fn node(&mut self, name: &str, kind: NodeKind, law: Law) -> NodeId {
        let id = NodeId::from(self.model.nodes.len());
        let name_ref = self.model.push_node_name(&self.instance, name);
        self.model.nodes.push(Node {
            name: name_ref,
            kind,
            domain: None,
            law,
            init: None,
            doc: None,
            span: Self::node_span(id.idx()),
        });
        self.names.insert(self.model.name(name_ref).to_string(), id);
        id
    }

    /// A junction (`Law::None`).
    pub fn junction(&mut self, name: &str, kind: NodeKind) -> NodeId {
        self.node(name, kind, Law::None)
    }

    /// An element with a linear law `Param(Num(v))`.
    pub fn linear(&mut self, name: &str, kind: NodeKind, v: f64) -> NodeId {
        self.node(name, kind, Law::Param(Expr::Num(v)))
    }

    /// An element with an explicit law for `var` (the expression is a placeholder).
    pub fn explicit(&mut self, name: &str, kind: NodeKind, var: PortVar) -> NodeId {
        self.node(
            name,
            kind,
            Law::Explicit {
                var,
                expr: Expr::Num(0.0),
            },
        )
    }

    /// The id of a node by full name; an unknown name gives an invalid id
    /// (`u32::MAX`), which [`crate::build`] reports instead of panicking.
    pub fn id(&self, name: &str) -> NodeId {
        self.names.get(name).copied().unwrap_or(NodeId(u32::MAX))
    }

    /// A bond by full node names; power from `from` to `to`.
    pub fn bond(&mut self, from: &str, to: &str) -> BondId {
        let (f, t) = (self.id(from), self.id(to));
        self.bond_ids(f, t, None)
    }

    /// A bond with a forced stroke.
    pub fn forced(&mut self, from: &str, to: &str, stroke: Stroke) -> BondId {
        let (f, t) = (self.id(from), self.id(to));
        self.bond_ids(f, t, Some(stroke))
    }

    /// A bond by ids.
    pub fn bond_ids(&mut self, from: NodeId, to: NodeId, forced: Option<Stroke>) -> BondId {
        let j = self.model.bonds.len();
        self.model.bonds.push(Bond {
            from,
            to,
            forced,
            domain: None,
            span: Self::bond_span(j),
        });
        BondId::from(j)
    }

    /// A chain `a -> b -> c ...`.
    pub fn chain(&mut self, names: &[&str]) {
        for w in names.windows(2) {
            self.bond(w[0], w[1]);
        }
    }

    pub fn model(&self) -> &FlatModel {
        &self.model
    }

    pub fn finish(self) -> FlatModel {
        self.model
    }
}
