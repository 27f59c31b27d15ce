//! The hand-written fast path for the simplest statements (plain elements,
//! junctions, bonds), giving the AST pest would give.

use super::*;

/// Words the grammar treats specially at the start of a statement or as
/// `keyword` (not an `ident`): the fast path leaves them to pest. Two
/// `match`es (this runs for every identifier of the fast path).
pub(super) fn fast_reserved(w: &str) -> bool {
    is_stmt_keyword(w) || matches!(w, "if" | "then" | "else" | "and" | "or" | "not")
}

/// The element kinds of `element_kind`.
pub(super) fn fast_element_kind(w: &str) -> Option<NodeKind> {
    Some(match w {
        "Se" => NodeKind::Se,
        "Sf" => NodeKind::Sf,
        "MSe" => NodeKind::MSe,
        "MSf" => NodeKind::MSf,
        "C" => NodeKind::C,
        "I" => NodeKind::I,
        "R" => NodeKind::R,
        "MR" => NodeKind::MR,
        "TF" => NodeKind::TF,
        "MTF" => NodeKind::MTF,
        "GY" => NodeKind::GY,
        "MGY" => NodeKind::MGY,
        _ => return None,
    })
}

/// A cursor over the statement text (`ptext`, statement ends as NUL) for
/// [`Driver::fast_stmt`].
pub(super) struct Fast<'t> {
    b: &'t [u8],
    text: &'t str,
    pos: usize,
    file: FileId,
}

impl Fast<'_> {
    fn peek(&self) -> u8 {
        self.b.get(self.pos).copied().unwrap_or(0)
    }
    /// Skip blanks (spaces and tabs only: anything else goes to pest).
    fn blanks(&mut self) -> bool {
        let p = self.pos;
        while matches!(self.peek(), b' ' | b'\t') {
            self.pos += 1;
        }
        self.pos > p
    }
    /// An ASCII word `[A-Za-z_][A-Za-z0-9_]*` (its start and end).
    fn word(&mut self) -> Option<(usize, usize)> {
        let s = self.pos;
        let c = self.peek();
        if !(c.is_ascii_alphabetic() || c == b'_') {
            return None;
        }
        while is_ident_byte(self.peek()) {
            self.pos += 1;
        }
        Some((s, self.pos))
    }
    fn ident(&mut self) -> Option<Ident> {
        let (s, e) = self.word()?;
        let name = &self.text[s..e];
        if fast_reserved(name) {
            return None;
        }
        Some(Ident {
            name: Name::new(name),
            span: Span::new(self.file, s, e),
        })
    }
    /// `ident ("." ident)*` with no blanks (`path` is compound-atomic).
    fn path(&mut self) -> Option<Path> {
        let s = self.pos;
        let mut parts = Parts::one(self.ident()?);
        while self.peek() == b'.' {
            self.pos += 1;
            parts.push(self.ident()?);
        }
        Some(Path {
            parts,
            span: Span::new(self.file, s, self.pos),
        })
    }
    /// A number `[0-9]+(.[0-9]+)?` or a one-part name: the atoms of the
    /// fast path. Calls, dotted names, exponents, units go to pest.
    fn atom(&mut self) -> Option<Expr> {
        let s = self.pos;
        let c = self.peek();
        if c.is_ascii_digit() {
            while self.peek().is_ascii_digit() {
                self.pos += 1;
            }
            if self.peek() == b'.' {
                self.pos += 1;
                if !self.peek().is_ascii_digit() {
                    return None;
                }
                while self.peek().is_ascii_digit() {
                    self.pos += 1;
                }
            }
            if is_ident_byte(self.peek()) || self.peek() == b'.' {
                return None;
            }
            let v: f64 = self.text[s..self.pos].parse().ok()?;
            if !v.is_finite() {
                return None;
            }
            return Some(Expr {
                kind: ExprKind::Num(v),
                span: Span::new(self.file, s, self.pos),
            });
        }
        let id = self.ident()?;
        if matches!(self.peek(), b'.' | b'(') {
            return None;
        }
        let span = id.span;
        Some(Expr {
            kind: ExprKind::Name(Path {
                parts: Parts::one(id),
                span,
            }),
            span,
        })
    }
    /// `atom (op atom)*` with the four arithmetic operators, built exactly
    /// as `Builder::expr` builds it (precedence climbing, left associative).
    fn expr(&mut self) -> Option<Expr> {
        let first = self.atom()?;
        // a lone atom (most values): no operand stack
        let save = self.pos;
        self.blanks();
        let lone = !matches!(self.peek(), b'+' | b'-' | b'*' | b'/');
        self.pos = save;
        if lone {
            return Some(first);
        }
        let mut operands = Vec::with_capacity(4);
        operands.push(first);
        let mut ops: Vec<BinOp> = Vec::with_capacity(4);
        loop {
            let save = self.pos;
            self.blanks();
            let op = match self.peek() {
                b'+' => BinOp::Add,
                b'-' => BinOp::Sub,
                b'*' => BinOp::Mul,
                b'/' => BinOp::Div,
                _ => {
                    self.pos = save;
                    break;
                }
            };
            self.pos += 1;
            if matches!(self.peek(), b'>' | b'/' | b'*' | b'=') {
                return None;
            }
            self.blanks();
            if operands.len() >= 16 {
                return None;
            }
            while let Some(&top) = ops.last() {
                if prec(top) >= prec(op) {
                    fast_reduce(&mut operands, &mut ops);
                } else {
                    break;
                }
            }
            ops.push(op);
            operands.push(self.atom()?);
        }
        while !ops.is_empty() {
            fast_reduce(&mut operands, &mut ops);
        }
        operands.pop()
    }
    /// `stmt_end` without a comment or `;`: blanks, then NUL or the end.
    /// Returns the end of the line.
    fn end(&mut self) -> Option<usize> {
        while matches!(self.peek(), b' ' | b'\t' | b'\r') {
            self.pos += 1;
        }
        if self.pos >= self.b.len() {
            Some(self.b.len())
        } else if self.b[self.pos] == 0 {
            Some(self.pos + 1)
        } else {
            None
        }
    }
}

pub(super) fn fast_reduce(operands: &mut Vec<Expr>, ops: &mut Vec<BinOp>) {
    let (Some(op), Some(b), Some(a)) = (ops.pop(), operands.pop(), operands.pop()) else {
        return;
    };
    let span = a.span.to(b.span);
    operands.push(Expr {
        kind: ExprKind::Bin(op, Box::new(a), Box::new(b)),
        span,
    });
}

impl Driver<'_> {
    /// The statements that make up almost all of a large flat model, parsed
    /// by hand: `0 n` / `1 n` (one name), `KIND name` and `KIND name = e`
    /// with `e` numbers and plain names joined by `+ - * /`, and bonds
    /// `a -> b.c ->| d`. The statement must end its line (no comment, `;`,
    /// unit or law block). Anything else returns `None` and goes to pest; the
    /// result is the statement pest would give (tested against it), and the
    /// end of the line.
    pub(super) fn fast_stmt(&self, pos: usize) -> Option<(Stmt, usize)> {
        let mut f = Fast {
            b: self.ptext.as_bytes(),
            text: &self.ptext,
            pos,
            file: self.file,
        };
        let c = f.peek();
        let kind = if c == b'0' || c == b'1' {
            let jk = if c == b'0' {
                NodeKind::Zero
            } else {
                NodeKind::One
            };
            f.pos += 1;
            if !f.blanks() {
                return None;
            }
            let name = f.ident()?;
            if f.peek() == b'.' {
                return None;
            }
            StmtKind::Junction {
                kind: jk,
                names: List::one(name),
            }
        } else {
            let (ws, we) = f.word()?;
            let w = &self.ptext[ws..we];
            if fast_reserved(w) {
                return None;
            }
            if let Some(kind) = fast_element_kind(w) {
                if !f.blanks() {
                    return None;
                }
                let name = f.ident()?;
                let save = f.pos;
                f.blanks();
                let value = if f.peek() == b'=' {
                    f.pos += 1;
                    if f.peek() == b'=' {
                        return None;
                    }
                    f.blanks();
                    Some(f.expr()?)
                } else {
                    f.pos = save;
                    None
                };
                StmtKind::Element {
                    kind,
                    kind_span: Span::new(self.file, ws, we),
                    name,
                    value,
                    unit: None,
                    law: Box::default(),
                }
            } else {
                f.pos = ws;
                // most bonds join two nodes: held inline
                let mut nodes = List::new();
                nodes.push(f.path()?);
                let mut arrows = List::new();
                loop {
                    let save = f.pos;
                    f.blanks();
                    let rest = &f.b[f.pos..];
                    let (stroke, n) = if rest.starts_with(b"->|") {
                        (Some(Stroke::AtTo), 3)
                    } else if rest.starts_with(b"|->") {
                        (Some(Stroke::AtFrom), 3)
                    } else if rest.starts_with(b"->") {
                        (None, 2)
                    } else {
                        f.pos = save;
                        break;
                    };
                    arrows.push((stroke, Span::new(self.file, f.pos, f.pos + n)));
                    f.pos += n;
                    f.blanks();
                    nodes.push(f.path()?);
                }
                if arrows.is_empty() {
                    return None;
                }
                StmtKind::Bond { nodes, arrows }
            }
        };
        // pest keeps in a rule's span the implicit whitespace skipped before a
        // final optional part that matched nothing: always for
        // `junction_stmt` and `element_stmt`, and for `bond_stmt` when the
        // `(arrow ~ path)+` matched once (pest expands `e+` to
        // `e ~ (e ~ (e)*)?`).
        let keeps_blanks = match &kind {
            StmtKind::Bond { arrows, .. } => arrows.len() == 1,
            _ => true,
        };
        let mut stmt_end = f.pos;
        let end = f.end()?;
        if keeps_blanks {
            stmt_end = f.pos;
        }
        Some((
            Stmt {
                kind,
                doc: None,
                span: Span::new(self.file, pos, stmt_end),
            },
            end,
        ))
    }
}

pub(super) fn is_ident_byte(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}
