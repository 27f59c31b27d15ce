//! The bond graph on petgraph, and its structural validation.

use bg_lang::diag::{codes, Diagnostic};
use bg_lang::ir::{BondId, FlatModel, NodeId, NodeKind};
use petgraph::graph::DiGraph;

/// Bonds per node in compressed (CSR) form: `adj[i]` is the slice of the
/// bonds of node i, in declaration order; and each node's kind, dense
/// (`kind(i)`: the passes over all nodes read one byte a node, not the
/// 168-byte `Node`, which at 100,000 cells is 84 MB).
#[derive(Clone, Debug, Default)]
pub struct Adjacency {
    start: Vec<u32>,
    bonds: Vec<BondId>,
    kinds: Vec<NodeKind>,
    /// Per node: [`crate::optimal::law_preference`], held densely like the
    /// kinds (read once per R by SCAP and by the optimal assignment; from
    /// the model's 96-byte nodes each read missed the cache at 100,000
    /// cells).
    r_pref: Vec<Option<bool>>,
}

impl Adjacency {
    fn from_lists(
        kinds: Vec<NodeKind>,
        r_pref: Vec<Option<bool>>,
        pairs: &[(usize, usize, BondId)],
    ) -> Self {
        let n = kinds.len();
        let mut start = vec![0u32; n + 1];
        for &(a, b, _) in pairs {
            start[a + 1] += 1;
            start[b + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill: Vec<u32> = start[..n].to_vec();
        let mut bonds = vec![BondId(0); start[n] as usize];
        for &(a, b, j) in pairs {
            for v in [a, b] {
                bonds[fill[v] as usize] = j;
                fill[v] += 1;
            }
        }
        Adjacency {
            start,
            bonds,
            kinds,
            r_pref,
        }
    }
    /// The written law preference of node i if it is an R
    /// (`optimal::law_preference`).
    pub fn r_pref(&self, i: usize) -> Option<bool> {
        self.r_pref[i]
    }
    /// The kind of node i.
    pub fn kind(&self, i: usize) -> NodeKind {
        self.kinds[i]
    }
    /// The kinds of all nodes, by index.
    pub fn kinds(&self) -> &[NodeKind] {
        &self.kinds
    }
    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.start.len().saturating_sub(1)
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl std::ops::Index<usize> for Adjacency {
    type Output = [BondId];
    fn index(&self, i: usize) -> &[BondId] {
        match (self.start.get(i), self.start.get(i + 1)) {
            (Some(&a), Some(&b)) => &self.bonds[a as usize..b as usize],
            _ => &[],
        }
    }
}

/// A structurally valid bond graph: node index i is `NodeId(i)`, edge index j
/// is `BondId(j)`; `adj[i]` lists the bonds of node i in declaration order.
#[derive(Clone, Debug)]
pub struct BondGraph {
    pub graph: DiGraph<NodeId, BondId>,
    pub adj: Adjacency,
    /// Non-fatal findings (see [`build`]).
    pub warnings: Vec<Diagnostic>,
}

impl BondGraph {
    /// The node at the other end of bond `b` from `n`.
    pub fn other(model: &FlatModel, b: BondId, n: NodeId) -> NodeId {
        let bond = model.bond(b);
        if bond.from == n {
            bond.to
        } else {
            bond.from
        }
    }
}

fn kind_desc(k: NodeKind) -> String {
    match k {
        NodeKind::Zero => "0-junction".into(),
        NodeKind::One => "1-junction".into(),
        k => k.keyword().to_string(),
    }
}

/// Build the petgraph bond graph and check its structure.
///
/// Errors (all reported at once, at the node's or bond's span):
/// - `E0300` a bond refers to a node that does not exist;
/// - `E0301` a one-port without exactly one bond, a two-port without exactly two;
/// - `E0302` a node with no bond at all ("dangling");
/// - `E0303` a TF/MTF/GY/MGY whose two bonds both point in or both point out;
/// - `E0304` a bond from a node to itself.
///
/// Warnings (returned in [`BondGraph::warnings`], or alongside the errors):
/// - `W0301` a junction with a single bond (legal: it acts as a zero flow
///   source for a 0-junction, a zero effort source for a 1-junction);
/// - `W0302` a connected part with no storage element and no source (all its
///   power variables are identically zero). Several driven parts are fine.
pub fn build(model: &FlatModel) -> Result<BondGraph, Vec<Diagnostic>> {
    let n = model.nodes.len();
    let mut errors = Vec::new();
    let mut warnings = Vec::new();
    let mut pairs: Vec<(usize, usize, BondId)> = Vec::with_capacity(model.bonds.len());
    for (j, b) in model.bonds.iter().enumerate() {
        if b.from.idx() >= n || b.to.idx() >= n {
            errors.push(
                Diagnostic::error(
                    codes::BOND_TO_MISSING_NODE,
                    format!("bond #{j} refers to a node that does not exist"),
                    b.span,
                )
                .with_label("unknown node"),
            );
            continue;
        }
        if b.from == b.to {
            let name = model.node_name(b.from);
            errors.push(
                Diagnostic::error(
                    codes::CAUSALITY_SELF_BOND,
                    format!("bond from `{name}` to itself"),
                    b.span,
                )
                .with_label("both ends are the same node")
                .with_help("a bond connects two different nodes; remove it"),
            );
            continue;
        }
        pairs.push((b.from.idx(), b.to.idx(), BondId::from(j)));
    }
    // one pass over the nodes for their kinds and R preferences
    let (kinds, r_pref) = model
        .nodes
        .iter()
        .map(|x| (x.kind, crate::optimal::law_preference(x)))
        .unzip();
    let adj = Adjacency::from_lists(kinds, r_pref, &pairs);
    drop(pairs);
    for i in 0..n {
        let deg = adj[i].len();
        let kind = adj.kind(i);
        // read only on the error paths
        let node = &model.nodes[i];
        if deg == 0 {
            errors.push(
                Diagnostic::error(
                    codes::ELEMENT_WITHOUT_BOND,
                    format!(
                        "{} `{}` has no bond",
                        kind_desc(kind),
                        model.name(node.name)
                    ),
                    node.span,
                )
                .with_label("dangling: not connected to anything")
                .with_help("connect it with a bond (`a -> b`) or remove it"),
            );
            continue;
        }
        match kind.bond_count() {
            Some(k) if deg != k => {
                let what = if k == 1 { "a one-port" } else { "a two-port" };
                let mut d = Diagnostic::error(
                    codes::WRONG_BOND_COUNT,
                    format!(
                        "{} `{}` has {deg} bonds, but {what} element needs exactly {k}",
                        kind_desc(kind),
                        model.name(node.name)
                    ),
                    node.span,
                )
                .with_label(format!("{deg} bonds"));
                for b in adj[i].iter() {
                    d = d.with_secondary(model.bonds[b.idx()].span, "bond here");
                }
                d = d.with_help(if k == 1 {
                    "connect the element to a single junction, and join several bonds there with a 0- or 1-junction"
                } else {
                    "a two-port has exactly one bond in and one bond out"
                });
                errors.push(d);
            }
            None if deg == 1 => {
                let acts = if kind == NodeKind::Zero {
                    "a zero flow source (its bond carries no flow)"
                } else {
                    "a zero effort source (its bond carries no effort)"
                };
                warnings.push(
                    Diagnostic::warning(
                        codes::SINGLE_BOND_JUNCTION,
                        format!(
                            "{} `{}` has a single bond",
                            kind_desc(kind),
                            model.name(node.name)
                        ),
                        node.span,
                    )
                    .with_label("only one bond")
                    .with_note(format!("it acts as {acts}")),
                );
            }
            _ => {}
        }
        if kind.is_two_port() && deg == 2 {
            let ins = adj[i]
                .iter()
                .filter(|b| model.bonds[b.idx()].to.idx() == i)
                .count();
            if ins != 1 {
                let dir = if ins == 2 {
                    "point into"
                } else {
                    "point out of"
                };
                let mut d = Diagnostic::error(
                    codes::TWO_PORT_SAME_DIRECTION,
                    format!(
                        "both bonds {dir} {} `{}`",
                        kind_desc(kind),
                        model.name(node.name)
                    ),
                    node.span,
                )
                .with_label("power must pass through a two-port");
                for b in adj[i].iter() {
                    d = d.with_secondary(model.bonds[b.idx()].span, "bond here");
                }
                errors.push(d.with_help(format!(
                    "reverse one bond so that power enters `{}` on one side and leaves on the other",
                    model.name(node.name)
                )));
            }
        }
    }
    if errors.is_empty() {
        component_warnings(model, &adj, &mut warnings);
    }
    if !errors.is_empty() {
        errors.extend(warnings);
        return Err(errors);
    }
    let mut graph = DiGraph::with_capacity(n, model.bonds.len());
    for i in 0..n {
        graph.add_node(NodeId::from(i));
    }
    for (j, b) in model.bonds.iter().enumerate() {
        graph.add_edge(
            petgraph::graph::NodeIndex::new(b.from.idx()),
            petgraph::graph::NodeIndex::new(b.to.idx()),
            BondId::from(j),
        );
    }
    Ok(BondGraph {
        graph,
        adj,
        warnings,
    })
}

fn component_warnings(model: &FlatModel, adj: &Adjacency, warnings: &mut Vec<Diagnostic>) {
    let n = model.nodes.len();
    let mut comp = vec![u32::MAX; n];
    let mut stack = Vec::new();
    for start in 0..n {
        if comp[start] != u32::MAX || adj[start].is_empty() {
            continue;
        }
        comp[start] = start as u32;
        stack.push(start);
        let mut members = Vec::new();
        let mut driven = false;
        while let Some(v) = stack.pop() {
            members.push(v);
            let k = adj.kind(v);
            driven |= k.is_storage() || k.is_source();
            for b in adj[v].iter() {
                let bond = &model.bonds[b.idx()];
                let w = if bond.from.idx() == v {
                    bond.to.idx()
                } else {
                    bond.from.idx()
                };
                if comp[w] == u32::MAX {
                    comp[w] = start as u32;
                    stack.push(w);
                }
            }
        }
        if !driven {
            members.sort_unstable();
            let names: Vec<String> = members
                .iter()
                .take(6)
                .map(|&m| format!("`{}`", model.name(model.nodes[m].name)))
                .collect();
            let more = if members.len() > 6 { ", ..." } else { "" };
            warnings.push(
                Diagnostic::warning(
                    codes::NO_STORAGE_NO_SOURCE,
                    format!(
                        "part of the bond graph has no storage element and no source: {}{more}",
                        names.join(", ")
                    ),
                    model.nodes[members[0]].span,
                )
                .with_label("in this part")
                .with_note("nothing drives it: all its efforts and flows are identically zero")
                .with_help("connect it to the rest of the model, or remove it"),
            );
        }
    }
}
