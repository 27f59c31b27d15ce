//! Scopes and their names: the per-scope name table, declaring names, and
//! creating parameters, signals and nodes under a scope's path.

use super::*;

/// A scope's names in declaration order, with their entities, found through
/// an open-addressing table of `u64` slots (the name's 32-bit hash, then its
/// index + 1; linear probing, at most half full). At 100,000 cells the top
/// scope holds 500,000 names: the slots take 8 MB, probed at random, the
/// names and entities are written in order and read mostly near the last
/// declarations (a `FxHashMap` of the same put 49 MB of 48-byte buckets under
/// random access).
#[derive(Default)]
pub(super) struct Names<'a> {
    keys: Vec<&'a str>,
    vals: Vec<(Entity, Span)>,
    slots: Vec<u64>,
}

impl<'a> Names<'a> {
    fn hash(key: &str) -> u32 {
        use std::hash::Hasher;
        let mut h = rustc_hash::FxHasher::default();
        h.write(key.as_bytes());
        h.finish() as u32
    }
    /// The slot holding `key`, or the empty one where it would go.
    fn find(&self, key: &str, h: u32) -> usize {
        let mask = self.slots.len() - 1;
        let mut i = h as usize & mask;
        loop {
            let s = self.slots[i];
            if s == 0 {
                return i;
            }
            if (s >> 32) as u32 == h && self.keys[(s as u32 - 1) as usize] == key {
                return i;
            }
            i = (i + 1) & mask;
        }
    }
    pub(super) fn get(&self, key: &str) -> Option<&(Entity, Span)> {
        if self.slots.is_empty() {
            return None;
        }
        let s = self.slots[self.find(key, Self::hash(key))];
        match s {
            0 => None,
            _ => self.vals.get((s as u32 - 1) as usize),
        }
    }
    /// Room for `n` more names.
    pub(super) fn reserve(&mut self, n: usize) {
        self.keys.reserve(n);
        self.vals.reserve(n);
        self.grow_to(self.keys.len() + n);
    }
    fn grow_to(&mut self, len: usize) {
        let want = (2 * len).next_power_of_two().max(16);
        if want <= self.slots.len() {
            return;
        }
        let old = std::mem::replace(&mut self.slots, vec![0; want]);
        let mask = want - 1;
        for s in old.into_iter().filter(|&s| s != 0) {
            let mut i = (s >> 32) as usize & mask;
            while self.slots[i] != 0 {
                i = (i + 1) & mask;
            }
            self.slots[i] = s;
        }
    }
    /// Declare `key`; if it is already declared, the span of that declaration.
    pub(super) fn insert_new(&mut self, key: &'a str, ent: Entity, span: Span) -> Option<Span> {
        self.grow_to(self.keys.len() + 1);
        let h = Self::hash(key);
        let i = self.find(key, h);
        if let Some(s) = self.slots.get(i).copied().filter(|&s| s != 0) {
            return self.vals.get((s as u32 - 1) as usize).map(|v| v.1);
        }
        self.keys.push(key);
        self.vals.push((ent, span));
        self.slots[i] = (u64::from(h) << 32) | self.keys.len() as u64;
        None
    }
    /// The names in declaration order.
    pub(super) fn order(&self) -> &[&'a str] {
        &self.keys
    }
}

pub(super) fn join(path: &str, name: &str) -> String {
    if path.is_empty() {
        name.to_string()
    } else {
        format!("{path}.{name}")
    }
}

impl<'a> Elab<'a> {
    pub(super) fn declare(&mut self, scope: usize, name: &'a ast::Ident, ent: Entity) {
        if name.name == "t" || name.name == "pi" {
            let d = Diagnostic::error(
                codes::RESERVED_NAME,
                format!("`{}` is reserved", name.name),
                name.span,
            )
            .with_label(if name.name == "t" {
                "`t` is the simulation time"
            } else {
                "`pi` is the constant 3.14159..."
            })
            .with_help("choose another name");
            self.err(d);
            return;
        }
        let Some(sc) = self.scopes.get_mut(scope) else {
            return;
        };
        // one probe of the scope's table for the check and the insertion
        let key: &'a str = &name.name;
        if let Some(prev) = sc.names.insert_new(key, ent, name.span) {
            let d = Diagnostic::error(
                codes::DUPLICATE_NAME,
                format!("`{}` is declared twice", name.name),
                name.span,
            )
            .with_label("second declaration")
            .with_secondary(prev, "first declared here")
            .with_help("names in one component (or at the top level) must be unique");
            self.err(d);
        }
    }

    pub(super) fn new_param(
        &mut self,
        scope: usize,
        name: &'a ast::Ident,
        doc: Option<&str>,
        src: ParamSource<'a>,
        unit: &str,
    ) -> ParamId {
        let id = ParamId::from(self.model.params.len());
        let path = self
            .scopes
            .get(scope)
            .map(|s| s.path.clone())
            .unwrap_or_default();
        self.model.params.push(Param {
            name: join(&path, &name.name),
            value: 0.0,
            dim: Dim::ONE,
            unit: unit.to_string(),
            expr: None,
            doc: doc.map(str::to_owned),
            span: name.span,
        });
        self.param_sources.push(src);
        self.param_state.push(EvalState::Todo);
        self.param_dims.push(None);
        self.declare(scope, name, Entity::Param(id));
        id
    }

    pub(super) fn new_signal(
        &mut self,
        scope: usize,
        name: &'a ast::Ident,
        doc: Option<&str>,
        src: SignalSource<'a>,
    ) -> SignalId {
        let id = SignalId::from(self.model.signals.len());
        let path = self
            .scopes
            .get(scope)
            .map(|s| s.path.clone())
            .unwrap_or_default();
        self.model.signals.push(Signal {
            name: join(&path, &name.name),
            kind: SignalKind::Algebraic(Expr::Num(0.0)),
            dim: None,
            doc: doc.map(str::to_owned),
            span: name.span,
        });
        self.signal_sources.push(src);
        self.signal_state.push(EvalState::Todo);
        self.signal_dims.push(None);
        self.declare(scope, name, Entity::Signal(id));
        id
    }

    /// The entity that `name` names in scope `scope`, if any.
    pub(super) fn ent(&self, scope: usize, name: &str) -> Option<Entity> {
        self.scopes.get(scope)?.names.get(name).map(|x| x.0)
    }

    pub(super) fn new_node(
        &mut self,
        scope: usize,
        name: &'a ast::Ident,
        kind: NodeKind,
        doc: Option<&str>,
    ) -> NodeId {
        let id = NodeId::from(self.model.nodes.len());
        let path = self.scopes.get(scope).map_or("", |s| s.path.as_str());
        let name_ref = self.model.push_node_name(path, &name.name);
        self.model.nodes.push(Node {
            name: name_ref,
            kind,
            domain: None,
            law: Law::None,
            init: None,
            doc: doc.map(Box::from),
            span: name.span,
        });
        self.node_domains.push(None);
        self.declare(scope, name, Entity::Node(id));
        id
    }
}
