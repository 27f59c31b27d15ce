//! Optimal causality: the fewest storage elements in derivative causality
//! the graph allows, found on a matching formulation (see the crate docs).

use bg_lang::ir::{BondId, FlatModel, Law, NodeId, NodeKind, PortVar, Stroke};

use crate::engine::{is_constraint, tau};
use crate::graph::BondGraph;

const NONE: u32 = u32::MAX;

#[derive(Clone, Copy, Debug)]
enum BondMap {
    /// One edge from–to: the bond is special at both ends or at neither.
    Single(u32),
    /// A virtual vertex w between from and to, matched to exactly one of
    /// them: the bond is special at that end only.
    Virtual { w: u32, e_from: u32, e_to: u32 },
}

/// The matching graph H. Vertices: one per node (same index), then one per
/// "virtual" bond. Required vertices (junctions, two-ports, sources, virtual)
/// must be matched; storage leaves want to be (matched = integral); R leaves
/// are free.
pub(crate) struct Matching {
    ends: Vec<(u32, u32)>,
    /// CSR adjacency: the edges of vertex v are `aedges[astart[v]..astart[v + 1]]`.
    astart: Vec<u32>,
    aedges: Vec<u32>,
    nv: usize,
    pub forbidden: Vec<bool>,
    /// Edges forbidden by forced strokes: never re-allowed.
    locked: Vec<bool>,
    pub required: Vec<bool>,
    pub accepted: Vec<bool>,
    pub mate: Vec<u32>,
    map: Vec<BondMap>,
    taus: Vec<(bool, bool)>,
    stamp: Vec<u32>,
    epoch: u32,
    pred: Vec<u32>,
    stack: Vec<u32>,
}

impl Matching {
    pub fn new(m: &FlatModel, g: &BondGraph) -> Self {
        let nn = m.nodes.len();
        let mut h = Matching {
            ends: Vec::with_capacity(2 * m.bonds.len()),
            astart: Vec::new(),
            aedges: Vec::new(),
            nv: nn,
            forbidden: Vec::new(),
            locked: Vec::new(),
            required: g
                .adj
                .kinds()
                .iter()
                .map(|&k| is_constraint(k) || k.is_source())
                .collect(),
            accepted: vec![false; nn],
            mate: vec![NONE; nn],
            map: Vec::with_capacity(m.bonds.len()),
            taus: Vec::with_capacity(m.bonds.len()),
            stamp: vec![0; nn],
            epoch: 0,
            pred: vec![NONE; nn],
            stack: Vec::new(),
        };
        for (j, bond) in m.bonds.iter().enumerate() {
            let b = BondId::from(j);
            let tf = tau(&g.adj, bond.from, b);
            let tt = tau(&g.adj, bond.to, b);
            h.taus.push((tf, tt));
            let (f, t) = (bond.from.0, bond.to.0);
            if tf != tt {
                let e = h.add_edge(f, t);
                h.map.push(BondMap::Single(e));
            } else {
                let w = h.add_vertex(true);
                let e_from = h.add_edge(f, w);
                let e_to = h.add_edge(w, t);
                h.map.push(BondMap::Virtual { w, e_from, e_to });
            }
        }
        h.build_csr();
        let plain = h.forbidden.clone();
        // Strokes forced by the user.
        for (j, bond) in m.bonds.iter().enumerate() {
            let Some(s) = bond.forced else { continue };
            let sp_from = (s == Stroke::AtFrom) ^ h.taus[j].0;
            match h.map[j] {
                BondMap::Single(e) => {
                    if sp_from {
                        for v in [bond.from.0, bond.to.0] {
                            h.required[v as usize] = true;
                            let (a, z) = h.range(v);
                            for k in a..z {
                                let o = h.aedges[k];
                                if o != e {
                                    h.forbidden[o as usize] = true;
                                }
                            }
                        }
                    } else {
                        h.forbidden[e as usize] = true;
                    }
                }
                BondMap::Virtual { e_from, e_to, .. } => {
                    let bad = if sp_from { e_to } else { e_from };
                    h.forbidden[bad as usize] = true;
                }
            }
        }
        h.locked = h
            .forbidden
            .iter()
            .zip(&plain)
            .map(|(f, p)| *f && !*p)
            .collect();
        h
    }

    fn add_vertex(&mut self, required: bool) -> u32 {
        self.required.push(required);
        self.accepted.push(false);
        self.mate.push(NONE);
        self.stamp.push(0);
        self.pred.push(NONE);
        self.nv += 1;
        (self.nv - 1) as u32
    }

    fn add_edge(&mut self, a: u32, b: u32) -> u32 {
        let e = self.ends.len() as u32;
        self.ends.push((a, b));
        self.forbidden.push(false);
        e
    }

    fn build_csr(&mut self) {
        let n = self.nv;
        let mut start = vec![0u32; n + 1];
        for &(a, b) in &self.ends {
            start[a as usize + 1] += 1;
            start[b as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill: Vec<u32> = start[..n].to_vec();
        let mut edges = vec![0u32; start[n] as usize];
        for (e, &(a, b)) in self.ends.iter().enumerate() {
            for v in [a, b] {
                edges[fill[v as usize] as usize] = e as u32;
                fill[v as usize] += 1;
            }
        }
        self.astart = start;
        self.aedges = edges;
    }

    fn range(&self, v: u32) -> (usize, usize) {
        let v = v as usize;
        (self.astart[v] as usize, self.astart[v + 1] as usize)
    }

    fn other(&self, e: u32, x: u32) -> u32 {
        let (a, b) = self.ends[e as usize];
        if a == x {
            b
        } else {
            a
        }
    }

    pub fn vertices(&self) -> usize {
        self.nv
    }

    pub fn is_matched(&self, v: usize) -> bool {
        self.mate[v] != NONE
    }

    fn protected(&self, v: u32) -> bool {
        self.required[v as usize] || self.accepted[v as usize]
    }

    /// Load a complete, consistent stroke assignment as the matching.
    /// Returns false (and clears) if it is not a valid matching.
    pub fn load(&mut self, m: &FlatModel, strokes: &[Stroke]) -> bool {
        for (j, bond) in m.bonds.iter().enumerate() {
            let Some(&s) = strokes.get(j) else {
                return self.clear();
            };
            let sp_from = (s == Stroke::AtFrom) ^ self.taus[j].0;
            let (e, a, b) = match self.map[j] {
                BondMap::Single(e) => {
                    if !sp_from {
                        continue;
                    }
                    (e, bond.from.0, bond.to.0)
                }
                BondMap::Virtual { w, e_from, e_to } => {
                    if sp_from {
                        (e_from, bond.from.0, w)
                    } else {
                        (e_to, w, bond.to.0)
                    }
                }
            };
            if self.mate[a as usize] != NONE
                || self.mate[b as usize] != NONE
                || self.forbidden[e as usize]
            {
                return self.clear();
            }
            self.mate[a as usize] = e;
            self.mate[b as usize] = e;
        }
        true
    }

    fn clear(&mut self) -> bool {
        self.mate.iter_mut().for_each(|x| *x = NONE);
        false
    }

    /// The strokes of the current matching (every required vertex must be matched).
    pub fn strokes(&self, m: &FlatModel) -> Vec<Stroke> {
        m.bonds
            .iter()
            .enumerate()
            .map(|(j, bond)| {
                let sp_from = match self.map[j] {
                    BondMap::Single(e) => self.mate[bond.from.idx()] == e,
                    BondMap::Virtual { w, e_from, .. } => self.mate[w as usize] == e_from,
                };
                if sp_from ^ self.taus[j].0 {
                    Stroke::AtFrom
                } else {
                    Stroke::AtTo
                }
            })
            .collect()
    }

    /// The bond a vertex stands for, for diagnostics (virtual vertices).
    pub fn bond_of_virtual(&self, v: usize) -> Option<BondId> {
        self.map
            .iter()
            .position(|bm| matches!(bm, BondMap::Virtual { w, .. } if *w as usize == v))
            .map(BondId::from)
    }

    /// Search an alternating path from the unmatched vertex `root` that
    /// ends at an unmatched vertex (augment) or at an unprotected matched
    /// vertex (swap: it loses its partner). Flips it and returns true if
    /// found. Cost: the explored part of H only (epoch-stamped marks).
    pub fn search(&mut self, root: u32) -> bool {
        if self.mate[root as usize] != NONE {
            return true;
        }
        self.epoch = self.epoch.wrapping_add(1);
        if self.epoch == 0 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.epoch = 1;
        }
        let ep = self.epoch;
        self.stamp[root as usize] = ep;
        self.stack.clear();
        self.stack.push(root);
        while let Some(x) = self.stack.pop() {
            let (a, z) = self.range(x);
            for k in a..z {
                let e = self.aedges[k];
                if self.forbidden[e as usize] || self.mate[x as usize] == e {
                    continue;
                }
                let y = self.other(e, x);
                if self.stamp[y as usize] == ep {
                    continue;
                }
                self.stamp[y as usize] = ep;
                self.pred[y as usize] = e;
                let me = self.mate[y as usize];
                if me == NONE {
                    self.augment(y, root);
                    return true;
                }
                let z = self.other(me, y);
                if self.stamp[z as usize] == ep {
                    continue;
                }
                self.stamp[z as usize] = ep;
                if !self.protected(z) {
                    self.mate[z as usize] = NONE;
                    self.mate[y as usize] = NONE;
                    self.augment(y, root);
                    return true;
                }
                self.stack.push(z);
            }
        }
        false
    }

    fn augment(&mut self, mut y: u32, root: u32) {
        // Bounded by the number of vertices: never loops forever.
        for _ in 0..self.nv {
            let e = self.pred[y as usize];
            let x = self.other(e, y);
            let prev = self.mate[x as usize];
            self.mate[x as usize] = e;
            self.mate[y as usize] = e;
            if x == root || prev == NONE {
                return;
            }
            y = self.other(prev, x);
        }
    }

    /// Unmatch the leaf `r` and keep it unmatched (its edge forbidden),
    /// re-covering its partner. Restores everything and returns false if
    /// that is impossible.
    pub fn uncover_leaf(&mut self, r: u32) -> bool {
        if self.required[r as usize] {
            return false;
        }
        let e = self.mate[r as usize];
        if e == NONE {
            let (a, z) = self.range(r);
            for k in a..z {
                let e0 = self.aedges[k];
                self.forbidden[e0 as usize] = true;
            }
            return true;
        }
        let x = self.other(e, r);
        self.forbidden[e as usize] = true;
        self.mate[r as usize] = NONE;
        self.mate[x as usize] = NONE;
        if self.search(x) {
            true
        } else {
            self.forbidden[e as usize] = false;
            self.mate[r as usize] = e;
            self.mate[x as usize] = e;
            false
        }
    }

    /// Allow the leaf `r` to be matched again and try to match it.
    pub fn cover_leaf(&mut self, r: u32) -> bool {
        let (a, z) = self.range(r);
        for k in a..z {
            let e = self.aedges[k] as usize;
            self.forbidden[e] = self.locked[e];
        }
        self.search(r)
    }

    pub fn snapshot(&self) -> (Vec<u32>, Vec<bool>, Vec<bool>) {
        (
            self.mate.clone(),
            self.forbidden.clone(),
            self.accepted.clone(),
        )
    }

    pub fn restore(&mut self, s: (Vec<u32>, Vec<bool>, Vec<bool>)) {
        self.mate = s.0;
        self.forbidden = s.1;
        self.accepted = s.2;
    }
}

/// The order in which storage elements are offered integral causality:
/// elements on a "hub" (a junction with many two-port bonds, e.g. a rotation
/// tied to several modulated transformers) first, then declaration order.
pub(crate) fn storage_priority(m: &FlatModel, g: &BondGraph) -> Vec<NodeId> {
    let mut v: Vec<(usize, NodeId)> = Vec::new();
    for (i, k) in g.adj.kinds().iter().enumerate() {
        if !k.is_storage() {
            continue;
        }
        let id = NodeId::from(i);
        let Some(&b) = g.adj[i].first() else { continue };
        let o = BondGraph::other(m, b, id);
        let ok = g.adj.kind(o.idx());
        let key = if ok.is_junction() {
            g.adj[o.idx()]
                .iter()
                .filter(|&&c| g.adj.kind(BondGraph::other(m, c, o).idx()).is_two_port())
                .count()
        } else {
            usize::from(ok.is_two_port())
        };
        v.push((key, id));
    }
    v.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    v.into_iter().map(|x| x.1).collect()
}

/// Does the written law of an R prefer to receive effort (`Some(true)`,
/// `{ f = ... }`), flow (`Some(false)`, `{ e = ... }`), or not care?
pub(crate) fn law_preference(node: &bg_lang::ir::Node) -> Option<bool> {
    if !matches!(node.kind, NodeKind::R | NodeKind::MR) {
        return None;
    }
    match node.law {
        Law::Explicit {
            var: PortVar::F, ..
        } => Some(true),
        Law::Explicit {
            var: PortVar::E, ..
        } => Some(false),
        _ => None,
    }
}
