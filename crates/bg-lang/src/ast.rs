//! The abstract syntax tree of a `.bg` file. Every node carries its [`Span`].

use crate::ir::{BinOp, NodeKind, Span, Stroke};
use std::borrow::Borrow;
use std::fmt;
use std::hash::{Hash, Hasher};
use std::ops::Deref;

#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    pub name: Name,
    pub span: Span,
}

/// Bytes of a [`Name`] held inline.
const INLINE: usize = 22;

/// The text of an identifier. Names of up to 22 bytes (nearly all) are held
/// inline, without a heap allocation; longer ones in a `Box<str>`. It reads as
/// a `str` (`Deref`, `Borrow<str>`, `Display`, `Debug`, comparisons, and the
/// same `Hash` as `str`).
#[derive(Clone)]
pub struct Name(Repr);

#[derive(Clone)]
enum Repr {
    Inline { len: u8, bytes: [u8; INLINE] },
    Heap(Box<str>),
}

impl Name {
    pub fn new(s: &str) -> Name {
        if s.len() <= INLINE {
            let mut bytes = [0; INLINE];
            bytes[..s.len()].copy_from_slice(s.as_bytes());
            Name(Repr::Inline {
                len: s.len() as u8,
                bytes,
            })
        } else {
            Name(Repr::Heap(s.into()))
        }
    }
    /// The UTF-8 bytes (comparisons and hashing use these: no validation).
    pub fn as_bytes(&self) -> &[u8] {
        match &self.0 {
            Repr::Inline { len, bytes } => &bytes[..*len as usize],
            Repr::Heap(s) => s.as_bytes(),
        }
    }
    pub fn as_str(&self) -> &str {
        match &self.0 {
            // Always valid: the bytes were copied from a `str`.
            Repr::Inline { len, bytes } => {
                std::str::from_utf8(&bytes[..*len as usize]).unwrap_or_default()
            }
            Repr::Heap(s) => s,
        }
    }
}

impl Default for Name {
    fn default() -> Name {
        Name::new("")
    }
}

impl Deref for Name {
    type Target = str;
    fn deref(&self) -> &str {
        self.as_str()
    }
}

impl AsRef<str> for Name {
    fn as_ref(&self) -> &str {
        self.as_str()
    }
}

impl Borrow<str> for Name {
    fn borrow(&self) -> &str {
        self.as_str()
    }
}

impl From<&str> for Name {
    fn from(s: &str) -> Name {
        Name::new(s)
    }
}

impl From<String> for Name {
    fn from(s: String) -> Name {
        Name::new(&s)
    }
}

impl From<&Name> for String {
    fn from(n: &Name) -> String {
        n.as_str().to_string()
    }
}

impl From<Name> for String {
    fn from(n: Name) -> String {
        n.as_str().to_string()
    }
}

impl PartialEq for Name {
    fn eq(&self, o: &Name) -> bool {
        self.as_bytes() == o.as_bytes()
    }
}

impl Eq for Name {}

impl PartialEq<str> for Name {
    fn eq(&self, o: &str) -> bool {
        self.as_bytes() == o.as_bytes()
    }
}

impl PartialEq<&str> for Name {
    fn eq(&self, o: &&str) -> bool {
        self.as_bytes() == o.as_bytes()
    }
}

impl PartialEq<String> for Name {
    fn eq(&self, o: &String) -> bool {
        self.as_bytes() == o.as_bytes()
    }
}

impl PartialEq<Name> for str {
    fn eq(&self, o: &Name) -> bool {
        self.as_bytes() == o.as_bytes()
    }
}

impl PartialEq<Name> for &str {
    fn eq(&self, o: &Name) -> bool {
        self.as_bytes() == o.as_bytes()
    }
}

impl PartialEq<Name> for String {
    fn eq(&self, o: &Name) -> bool {
        self.as_bytes() == o.as_bytes()
    }
}

impl Hash for Name {
    /// As `str::hash` (the bytes, then `0xff`), so that `Borrow<str>` holds.
    fn hash<H: Hasher>(&self, h: &mut H) {
        h.write(self.as_bytes());
        h.write_u8(0xff);
    }
}

impl PartialOrd for Name {
    fn partial_cmp(&self, o: &Name) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}

impl Ord for Name {
    fn cmp(&self, o: &Name) -> std::cmp::Ordering {
        self.as_bytes().cmp(o.as_bytes())
    }
}

impl fmt::Display for Name {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self.as_str(), f)
    }
}

impl fmt::Debug for Name {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

/// A dotted name, `a` or `rig.valve_T.xv`.
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    pub parts: Parts,
    pub span: Span,
}

/// The parts of a [`Path`]: a slice of identifiers (`Deref<Target =
/// [Ident]>`); a one-part path, nearly every path of a large model, is held
/// without a heap allocation.
#[derive(Clone)]
pub struct Parts(PartsRepr);

#[derive(Clone)]
enum PartsRepr {
    One(Ident),
    Many(Vec<Ident>),
}

impl Parts {
    pub fn one(id: Ident) -> Parts {
        Parts(PartsRepr::One(id))
    }
    pub fn push(&mut self, id: Ident) {
        let old = std::mem::replace(&mut self.0, PartsRepr::Many(Vec::new()));
        let mut v = match old {
            PartsRepr::One(a) => {
                let mut v = Vec::with_capacity(4);
                v.push(a);
                v
            }
            PartsRepr::Many(v) => v,
        };
        v.push(id);
        self.0 = PartsRepr::Many(v);
    }
}

impl Deref for Parts {
    type Target = [Ident];
    fn deref(&self) -> &[Ident] {
        match &self.0 {
            PartsRepr::One(a) => std::slice::from_ref(a),
            PartsRepr::Many(v) => v,
        }
    }
}

impl PartialEq for Parts {
    fn eq(&self, o: &Parts) -> bool {
        **self == **o
    }
}

impl FromIterator<Ident> for Parts {
    fn from_iter<I: IntoIterator<Item = Ident>>(it: I) -> Parts {
        let mut v: Vec<Ident> = it.into_iter().collect();
        if v.len() == 1 {
            if let Some(a) = v.pop() {
                return Parts::one(a);
            }
        }
        Parts(PartsRepr::Many(v))
    }
}

impl From<Vec<Ident>> for Parts {
    fn from(v: Vec<Ident>) -> Parts {
        v.into_iter().collect()
    }
}

impl<'p> IntoIterator for &'p Parts {
    type Item = &'p Ident;
    type IntoIter = std::slice::Iter<'p, Ident>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl fmt::Debug for Parts {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl Path {
    pub fn text(&self) -> String {
        self.parts
            .iter()
            .map(|p| p.name.as_str())
            .collect::<Vec<_>>()
            .join(".")
    }
}

/// A short list: up to two items held inline (a bond statement's two nodes
/// and its arrow, a junction statement's name), more in a `Vec`. Reads as a
/// slice (`Deref<Target = [T]>`).
#[derive(Clone)]
pub struct List<T>(ListRepr<T>);

#[derive(Clone)]
enum ListRepr<T> {
    Zero,
    One([T; 1]),
    Two([T; 2]),
    Many(Vec<T>),
}

impl<T> List<T> {
    pub fn new() -> List<T> {
        List(ListRepr::Zero)
    }
    pub fn one(x: T) -> List<T> {
        List(ListRepr::One([x]))
    }
    pub fn push(&mut self, x: T) {
        self.0 = match std::mem::replace(&mut self.0, ListRepr::Zero) {
            ListRepr::Zero => ListRepr::One([x]),
            ListRepr::One([a]) => ListRepr::Two([a, x]),
            ListRepr::Two([a, b]) => {
                let mut v = Vec::with_capacity(4);
                v.push(a);
                v.push(b);
                v.push(x);
                ListRepr::Many(v)
            }
            ListRepr::Many(mut v) => {
                v.push(x);
                ListRepr::Many(v)
            }
        };
    }
}

impl<T> Default for List<T> {
    fn default() -> List<T> {
        List::new()
    }
}

impl<T> Deref for List<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        match &self.0 {
            ListRepr::Zero => &[],
            ListRepr::One(a) => a,
            ListRepr::Two(a) => a,
            ListRepr::Many(v) => v,
        }
    }
}

impl<T: PartialEq> PartialEq for List<T> {
    fn eq(&self, o: &List<T>) -> bool {
        **self == **o
    }
}

impl<T> FromIterator<T> for List<T> {
    fn from_iter<I: IntoIterator<Item = T>>(it: I) -> List<T> {
        let mut l = List::new();
        for x in it {
            l.push(x);
        }
        l
    }
}

impl<T> From<Vec<T>> for List<T> {
    fn from(v: Vec<T>) -> List<T> {
        v.into_iter().collect()
    }
}

impl<'l, T> IntoIterator for &'l List<T> {
    type Item = &'l T;
    type IntoIter = std::slice::Iter<'l, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl<T: fmt::Debug> fmt::Debug for List<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UnOp {
    Neg,
    Not,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    Num(f64),
    Name(Path),
    Call(Ident, Vec<Expr>),
    Unary(UnOp, Box<Expr>),
    Bin(BinOp, Box<Expr>, Box<Expr>),
    If(Box<Expr>, Box<Expr>, Box<Expr>),
    /// Placeholder after a reported syntax problem (e.g. a bad number).
    Error,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

/// A unit as written between brackets, e.g. `kg/m^3` (span: the text inside).
#[derive(Clone, Debug, PartialEq)]
pub struct Unit {
    pub text: String,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Arg {
    pub name: Ident,
    pub value: Expr,
    pub unit: Option<Box<Unit>>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum LawItem {
    /// `e = expr`, `f = expr`, `q = ..`, `p = ..`, `r = ..`.
    Assign { var: Ident, value: Expr },
    /// `init q = expr`.
    Init { var: Ident, value: Expr },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub x: Expr,
    pub y: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum TableSrc {
    Points(Vec<Point>),
    File { path: String, span: Span },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Component {
    pub name: Ident,
    pub body: Vec<Stmt>,
    pub doc: Option<String>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum StmtKind {
    Import {
        path: String,
        path_span: Span,
    },
    Param {
        name: Ident,
        value: Expr,
        unit: Option<Box<Unit>>,
    },
    Signal {
        name: Ident,
        value: Expr,
        unit: Option<Box<Unit>>,
    },
    State {
        name: Ident,
        init: Expr,
        unit: Option<Box<Unit>>,
    },
    Der {
        name: Ident,
        value: Expr,
    },
    Output {
        name: Ident,
        value: Expr,
        unit: Option<Box<Unit>>,
    },
    Input {
        name: Ident,
        unit: Option<Box<Unit>>,
    },
    Port {
        name: Ident,
        domain: Ident,
        target: Path,
    },
    Fn {
        name: Ident,
        params: Vec<Ident>,
        body: Expr,
    },
    Table {
        name: Ident,
        src: TableSrc,
    },
    Sim {
        entries: Vec<(Ident, Expr)>,
    },
    Junction {
        kind: NodeKind,
        names: List<Ident>,
    },
    Element {
        kind: NodeKind,
        kind_span: Span,
        name: Ident,
        value: Option<Expr>,
        unit: Option<Box<Unit>>,
        law: Box<[LawItem]>,
    },
    /// A chain `a -> b ->| c`: `arrows[i]` joins `nodes[i]` and `nodes[i+1]`.
    Bond {
        nodes: List<Path>,
        arrows: List<(Option<Stroke>, Span)>,
    },
    Instance {
        comp: Ident,
        name: Ident,
        args: Vec<Arg>,
    },
    Component(Component),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Stmt {
    pub kind: StmtKind,
    pub doc: Option<Box<str>>,
    pub span: Span,
}

/// A parsed file.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct File {
    pub stmts: Vec<Stmt>,
}
