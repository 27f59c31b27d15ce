//! Text → [`crate::ast::File`]. The pest grammar (`grammar.pest`) parses one
//! statement at a time; this driver loops over statements, collects doc
//! comments, recovers after a syntax error by skipping to the next line, and
//! turns pest's expectations into human words.

use crate::ast::*;
use crate::diag::Diagnostic;
use crate::ir::{BinOp, FileId, NodeKind, Span, Stroke};
use pest::iterators::Pair;
use pest::Parser as _;

#[derive(pest_derive::Parser)]
#[grammar = "grammar.pest"]
struct BgParser;

/// Maximum nesting of brackets (and `^` / `if` chains) in one expression.
pub const MAX_NESTING: usize = 256;

/// Parse a whole file. Always returns the statements it could parse, plus the
/// syntax errors found.
pub fn parse_file(text: &str, file: FileId) -> (File, Vec<Diagnostic>) {
    parse_file_with(text, file, true)
}

/// [`parse_file`], with the hand-written fast path for the simplest
/// statements (see [`Driver::fast_stmt`]) on or off.
pub(crate) fn parse_file_with(text: &str, file: FileId, fast: bool) -> (File, Vec<Diagnostic>) {
    let mut p = Driver {
        text,
        ptext: separators(text),
        file,
        diags: Vec::new(),
        fast,
    };
    if let Some(pos) = too_deep(text) {
        p.diags.push(
            Diagnostic::error(
                "E0005",
                format!("expression nested too deeply (the limit is {MAX_NESTING} levels)"),
                Span::new(file, pos, pos + 1),
            )
            .with_label("nesting limit exceeded here")
            .with_help("split the expression with intermediate `param`s, `signal`s or functions"),
        );
        return (File::default(), p.diags);
    }
    let (stmts, _) = p.block(0, None);
    (File { stmts }, p.diags)
}

/// First byte offset where nesting exceeds [`MAX_NESTING`].
fn too_deep(text: &str) -> Option<usize> {
    let b = text.as_bytes();
    let mut depth: usize = 0;
    let mut chain: usize = 0;
    let mut i = 0;
    while i < b.len() {
        // most bytes change nothing (nor the test at the end of the loop)
        if !matches!(
            b[i],
            b'/' | b'"' | b'(' | b'[' | b')' | b']' | b'^' | b'i' | b'\n'
        ) {
            i += 1;
            continue;
        }
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'"' => {
                i += 1;
                while i < b.len() && b[i] != b'"' && b[i] != b'\n' {
                    i += 1;
                }
            }
            b'(' | b'[' => depth += 1,
            b')' | b']' => depth = depth.saturating_sub(1),
            b'^' => chain += 1,
            b'i' if b.get(i + 1) == Some(&b'f')
                && (i == 0 || !is_ident_byte(b[i - 1]))
                && !b.get(i + 2).is_some_and(|c| is_ident_byte(*c)) =>
            {
                chain += 1
            }
            b'\n' if depth == 0 => chain = 0,
            _ => {}
        }
        if depth + chain > MAX_NESTING {
            return Some(i);
        }
        i += 1;
    }
    None
}

/// Replace every newline that ends a statement by NUL (see `grammar.pest`).
/// Newlines inside `( )`, `[ ]` and non-component `{ }` stay whitespace,
/// except that a line starting with a statement keyword (or, after an
/// element's `{`, an element kind) is taken to start a new statement: the
/// open bracket is then reported as unclosed by the parser.
fn separators(text: &str) -> String {
    #[derive(PartialEq, Clone, Copy)]
    enum Open {
        Paren,
        Law,
        Comp,
    }
    let b = text.as_bytes();
    let mut out = b.to_vec();
    let mut stack: Vec<Open> = Vec::new();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'"' => {
                i += 1;
                while i < b.len() && b[i] != b'"' && b[i] != b'\n' {
                    i += 1;
                }
                if i < b.len() && b[i] == b'\n' {
                    continue;
                }
            }
            b'(' | b'[' => stack.push(Open::Paren),
            b')' | b']' if stack.last() == Some(&Open::Paren) => {
                stack.pop();
            }
            b'{' => {
                let before = text[..i].trim_end();
                let word_start = before
                    .char_indices()
                    .rev()
                    .find(|&(_, c)| !(c.is_alphanumeric() || c == '_'))
                    .map_or(0, |(k, c)| k + c.len_utf8());
                let prev = before[..word_start].trim_end();
                let is_comp = prev.ends_with("component")
                    && !prev[..prev.len() - 9]
                        .chars()
                        .last()
                        .is_some_and(|c| c.is_alphanumeric() || c == '_');
                stack.push(if is_comp { Open::Comp } else { Open::Law });
            }
            b'}' => {
                stack.pop();
            }
            // with nothing open, or a component's `{` on top, nothing closes
            // here: no need to read the next line's first word
            b'\n' if matches!(stack.last(), None | Some(Open::Comp)) => out[i] = 0,
            b'\n' => {
                let line = text[i + 1..].trim_start_matches([' ', '\t', '\r']);
                let first: &str = line
                    .split(|c: char| !(c.is_alphanumeric() || c == '_'))
                    .next()
                    .unwrap_or("");
                let after_first = line.get(first.len()..).unwrap_or("");
                let kw = is_stmt_keyword(first) && first != "init";
                let kind = is_element_kind(first)
                    && after_first.starts_with([' ', '\t'])
                    && after_first
                        .trim_start()
                        .starts_with(|c: char| c.is_alphabetic() || c == '_');
                while let Some(top) = stack.last().copied() {
                    let unclosed = match top {
                        Open::Paren => kw,
                        Open::Law => kw || kind,
                        Open::Comp => false,
                    };
                    if unclosed {
                        stack.pop();
                    } else {
                        break;
                    }
                }
                if matches!(stack.last(), None | Some(Open::Comp)) {
                    out[i] = 0;
                }
            }
            _ => {}
        }
        i += 1;
    }
    String::from_utf8(out).unwrap_or_else(|_| text.to_string())
}

/// `STMT_KEYWORDS.contains(&w)`, as one `match` (run at every newline).
fn is_stmt_keyword(w: &str) -> bool {
    matches!(
        w,
        "param"
            | "signal"
            | "state"
            | "der"
            | "output"
            | "input"
            | "port"
            | "fn"
            | "table"
            | "sim"
            | "import"
            | "component"
            | "init"
    )
}

/// The element kinds (`Se`, `Sf`, `MSe`, ..., `MGY`), as one `match`.
fn is_element_kind(w: &str) -> bool {
    fast_element_kind(w).is_some()
}

/// Words the grammar treats specially at the start of a statement or as
/// `keyword` (not an `ident`): the fast path leaves them to pest. Two
/// `match`es (this runs for every identifier of the fast path).
fn fast_reserved(w: &str) -> bool {
    is_stmt_keyword(w) || matches!(w, "if" | "then" | "else" | "and" | "or" | "not")
}

/// The element kinds of `element_kind`.
fn fast_element_kind(w: &str) -> Option<NodeKind> {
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
struct Fast<'t> {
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

fn fast_reduce(operands: &mut Vec<Expr>, ops: &mut Vec<BinOp>) {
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
    fn fast_stmt(&self, pos: usize) -> Option<(Stmt, usize)> {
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

fn is_ident_byte(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

struct Driver<'t> {
    text: &'t str,
    /// `text` with statement-ending newlines replaced by NUL (same offsets).
    ptext: String,
    file: FileId,
    diags: Vec<Diagnostic>,
    /// Try [`Driver::fast_stmt`] before pest.
    fast: bool,
}

const STMT_KEYWORDS: [&str; 13] = [
    "param",
    "signal",
    "state",
    "der",
    "output",
    "input",
    "port",
    "fn",
    "table",
    "sim",
    "import",
    "component",
    "init",
];

impl<'t> Driver<'t> {
    fn span(&self, a: usize, b: usize) -> Span {
        Span::new(self.file, a, b)
    }

    /// Skip whitespace, `;` and comments; return the new position and the
    /// doc comments seen.
    fn skip_trivia(&self, mut pos: usize, docs: &mut Vec<String>) -> usize {
        let b = self.text.as_bytes();
        while pos < b.len() {
            match b[pos] {
                b' ' | b'\t' | b'\r' | b'\n' | b';' => pos += 1,
                b'/' if b.get(pos + 1) == Some(&b'/') => {
                    let end = self.text[pos..].find('\n').map_or(b.len(), |i| pos + i);
                    let c = &self.text[pos..end];
                    if let Some(d) = doc_text(c) {
                        docs.push(d);
                    }
                    pos = end;
                }
                _ if self.text[pos..].starts_with('\u{FEFF}') => pos += '\u{FEFF}'.len_utf8(),
                _ => break,
            }
        }
        pos
    }

    fn block(&mut self, mut pos: usize, open: Option<(Span, String)>) -> (Vec<Stmt>, usize) {
        let mut stmts = Vec::new();
        if open.is_none() {
            // at most one statement per line, bar `;`: room for the file's
            // statements up front (large flat models), not regrown
            stmts.reserve(self.text.bytes().filter(|&b| b == b'\n').count() + 1);
        }
        let len = self.text.len();
        loop {
            let mut docs = Vec::new();
            pos = self.skip_trivia(pos, &mut docs);
            if pos >= len {
                if let Some((brace, name)) = &open {
                    self.diags.push(
                        Diagnostic::error(
                            "E0004",
                            format!("unclosed `{{`: component `{name}` has no closing `}}`"),
                            *brace,
                        )
                        .with_label("this `{` is never closed")
                        .with_help("add `}` after the last statement of the component"),
                    );
                }
                return (stmts, len);
            }
            let rest = &self.text[pos..];
            if rest.starts_with('}') {
                if open.is_some() {
                    return (stmts, pos + 1);
                }
                self.diags.push(
                    Diagnostic::error("E0006", "unexpected `}`", self.span(pos, pos + 1))
                        .with_label("no `{` is open here"),
                );
                pos += 1;
                continue;
            }
            if rest.starts_with("component")
                && !rest.as_bytes().get(9).is_some_and(|c| is_ident_byte(*c))
            {
                pos = self.component(pos, open.is_some(), docs, &mut stmts);
                continue;
            }
            if self.fast {
                if let Some((mut st, end)) = self.fast_stmt(pos) {
                    if !docs.is_empty() {
                        st.doc = Some(docs.join("\n").into());
                    }
                    stmts.push(st);
                    pos = end.max(pos + 1).min(len);
                    continue;
                }
            }
            let prest = self.ptext.get(pos..).unwrap_or("");
            match BgParser::parse(Rule::line, prest) {
                Ok(mut pairs) => {
                    let Some(line) = pairs.next() else {
                        pos += 1;
                        continue;
                    };
                    let end = pos + line.as_span().end();
                    let mut inner = line.into_inner();
                    let stmt_pair = inner.next();
                    let last_tok = stmt_pair
                        .as_ref()
                        .map(|s| {
                            s.clone()
                                .into_inner()
                                .flatten()
                                .filter(|p| p.clone().into_inner().next().is_none())
                                .map(|p| p.as_span().end())
                                .max()
                                .unwrap_or(0)
                        })
                        .unwrap_or(0);
                    let tail = self.text.get(pos + last_tok..end).unwrap_or("");
                    let trail = tail.find("//").and_then(|i| {
                        let c = &tail[i..];
                        let c = c.split(['\n', '\0']).next().unwrap_or("");
                        doc_text(c)
                    });
                    if let Some(sp) = stmt_pair.and_then(|s| s.into_inner().next()) {
                        let mut b = Builder {
                            off: pos,
                            file: self.file,
                            diags: &mut self.diags,
                        };
                        if let Some(mut st) = b.stmt(sp) {
                            if let Some(t) = trail {
                                docs.push(t);
                            }
                            if !docs.is_empty() {
                                st.doc = Some(docs.join("\n").into());
                            }
                            stmts.push(st);
                        }
                    }
                    // `stmt_end` stops before a `}` (not consumed) or after `\n`/`;`.
                    pos = end.max(pos + 1).min(len);
                }
                Err(e) => {
                    let err_pos = pos
                        + match e.location {
                            pest::error::InputLocation::Pos(p) => p,
                            pest::error::InputLocation::Span((s, _)) => s,
                        };
                    let positives = match &e.variant {
                        pest::error::ErrorVariant::ParsingError { positives, .. } => {
                            positives.clone()
                        }
                        _ => Vec::new(),
                    };
                    self.syntax_error(pos, err_pos.min(len), &positives);
                    pos = self.recover(pos, err_pos.min(len), open.is_some());
                }
            }
        }
    }

    fn component(
        &mut self,
        pos: usize,
        nested: bool,
        docs: Vec<String>,
        stmts: &mut Vec<Stmt>,
    ) -> usize {
        let rest = self.ptext.get(pos..).unwrap_or("");
        match BgParser::parse(Rule::component_head, rest) {
            Ok(mut pairs) => {
                let Some(head) = pairs.next() else {
                    return pos + 1;
                };
                let head_end = pos + head.as_span().end();
                let mut name = None;
                let mut brace = self.span(head_end.saturating_sub(1), head_end);
                for p in head.into_inner() {
                    match p.as_rule() {
                        Rule::ident => {
                            let s = p.as_span();
                            name = Some(Ident {
                                name: Name::new(p.as_str()),
                                span: self.span(pos + s.start(), pos + s.end()),
                            })
                        }
                        Rule::LBRACE => {
                            let s = p.as_span();
                            brace = self.span(pos + s.start(), pos + s.end());
                        }
                        _ => {}
                    }
                }
                let name = name.unwrap_or(Ident {
                    name: Name::default(),
                    span: brace,
                });
                if nested {
                    self.diags.push(
                        Diagnostic::error(
                            "E0007",
                            format!(
                                "component `{}` is declared inside another component",
                                name.name
                            ),
                            name.span,
                        )
                        .with_label("nested component")
                        .with_help("declare components at the top level of a file"),
                    );
                }
                let (body, end) = self.block(head_end, Some((brace, name.name.to_string())));
                if !nested {
                    stmts.push(Stmt {
                        span: self.span(pos, end),
                        doc: if docs.is_empty() {
                            None
                        } else {
                            Some(docs.join("\n").into())
                        },
                        kind: StmtKind::Component(Component {
                            name,
                            body,
                            doc: if docs.is_empty() {
                                None
                            } else {
                                Some(docs.join("\n"))
                            },
                            span: self.span(pos, end),
                        }),
                    });
                }
                end
            }
            Err(e) => {
                let err_pos = pos
                    + match e.location {
                        pest::error::InputLocation::Pos(p) => p,
                        pest::error::InputLocation::Span((s, _)) => s,
                    };
                let positives = match &e.variant {
                    pest::error::ErrorVariant::ParsingError { positives, .. } => positives.clone(),
                    _ => Vec::new(),
                };
                self.syntax_error(pos, err_pos.min(self.text.len()), &positives);
                self.recover(pos, err_pos.min(self.text.len()), nested)
            }
        }
    }

    fn found(&self, at: usize) -> String {
        let rest = &self.text[at.min(self.text.len())..];
        let Some(c) = rest.chars().next() else {
            return "the end of the file".into();
        };
        if c == '\n' || c == '\r' {
            return "the end of the line".into();
        }
        if c.is_alphanumeric() || c == '_' || c == '.' {
            let tok: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == '.')
                .take(30)
                .collect();
            return format!("`{tok}`");
        }
        let tok: String = rest
            .chars()
            .take_while(|c| !c.is_alphanumeric() && !c.is_whitespace() && *c != '_')
            .take(3)
            .collect();
        let tok = if tok.is_empty() { c.to_string() } else { tok };
        format!("`{tok}`")
    }

    fn syntax_error(&mut self, stmt_start: usize, at: usize, positives: &[Rule]) {
        let found = self.found(at);
        let tok_len = self.text[at..]
            .chars()
            .next()
            .filter(|c| *c != '\n')
            .map_or(0, |c| c.len_utf8());
        let span = self.span(at, at + tok_len);
        let mut words: Vec<&'static str> = Vec::new();
        let statement_start = at == stmt_start;
        for r in positives {
            if let Some(w) = friendly(*r) {
                if !words.contains(&w) {
                    words.push(w);
                }
            }
        }
        words.sort_by_key(|w| word_rank(w));
        let mut d =
            if statement_start || words.is_empty() {
                Diagnostic::error("E0001", format!("expected a statement, found {found}"), span)
                .with_label("not the start of a statement")
                .with_help(
                    "a statement starts with `param`, `signal`, `state`, `der`, `input`, `output`, \
                     `port`, `fn`, `table`, `sim`, `import`, `component`, an element kind \
                     (`C`, `R`, `MTF`, ...), a junction `0`/`1`, a bond `a -> b` or an instance \
                     `Component name(...)`",
                )
            } else {
                Diagnostic::error(
                    "E0001",
                    format!("expected {}, found {found}", join_or(&words)),
                    span,
                )
                .with_label(format!("expected {}", join_or(&words)))
            };
        if !statement_start {
            let rest = &self.text[at..];
            if words.contains(&"`->`")
                && (rest.starts_with("=>")
                    || rest.starts_with("<-")
                    || rest.starts_with("-<")
                    || rest.starts_with("--")
                    || rest.starts_with("- >")
                    || rest.starts_with('>'))
            {
                d = d.with_help(
                    "a bond is written `a -> b` (power flows from `a` to `b`); `->|` and `|->` force the causal stroke",
                );
            } else if words.contains(&"`=`") && !words.contains(&"`->`") {
                d = d
                    .with_help("a declaration needs `=` before its value, e.g. `param m = 5 [kg]`");
            }
            if words.contains(&"`}`") {
                if let Some(open) = unclosed_brace(&self.text[stmt_start..at]) {
                    let o = stmt_start + open;
                    d.message = format!("expected `}}` to close the braces, found {found}");
                    d.label = "expected `}`".into();
                    d = d.with_secondary(self.span(o, o + 1), "this `{` is not closed");
                }
            }
            if let Some(first) = self.text[stmt_start..].split_whitespace().next() {
                let w: String = first
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !STMT_KEYWORDS.contains(&w.as_str())
                    && w.chars().all(|c| c.is_lowercase() || c == '_')
                {
                    if let Some(k) = crate::names::did_you_mean(&w, STMT_KEYWORDS.iter().copied()) {
                        d = d.with_note(format!("`{w}` is not a keyword; did you mean `{k}`?"));
                    }
                }
            }
        }
        self.diags.push(d);
    }

    /// Where to resume after a syntax error in the statement starting at
    /// `start`: the next line, past any still-open `(`/`[`.
    fn recover(&self, start: usize, at: usize, in_block: bool) -> usize {
        let text = self.text;
        let len = text.len();
        if in_block && text[at..].starts_with('}') {
            return at.max(start + 1).min(len);
        }
        let mut p = text[at..].find('\n').map_or(len, |i| at + i + 1);
        let mut depth = paren_depth(&text[start..p.min(len)]);
        while depth > 0 && p < len {
            let line_end = text[p..].find('\n').map_or(len, |i| p + i + 1);
            let line = text[p..line_end].trim_start();
            let first: String = line
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if STMT_KEYWORDS.contains(&first.as_str()) || line.starts_with('}') {
                break;
            }
            depth += paren_depth(&text[p..line_end]);
            p = line_end;
        }
        p.max(start + 1).min(len)
    }
}

fn paren_depth(s: &str) -> i64 {
    let mut d = 0i64;
    let mut in_str = false;
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' => in_str = !in_str,
            '\n' => in_str = false,
            '/' if !in_str && chars.peek() == Some(&'/') => {
                for c in chars.by_ref() {
                    if c == '\n' {
                        break;
                    }
                }
            }
            '(' | '[' if !in_str => d += 1,
            ')' | ']' if !in_str => d -= 1,
            _ => {}
        }
    }
    d
}

/// Byte offset of the last `{` not closed in `s`.
fn unclosed_brace(s: &str) -> Option<usize> {
    let mut stack = Vec::new();
    let mut in_str = false;
    let mut in_comment = false;
    let b = s.as_bytes();
    for (i, c) in b.iter().enumerate() {
        if in_comment {
            if *c == b'\n' {
                in_comment = false;
            }
            continue;
        }
        match c {
            b'"' => in_str = !in_str,
            b'\n' => in_str = false,
            b'/' if !in_str && b.get(i + 1) == Some(&b'/') => in_comment = true,
            b'{' if !in_str => stack.push(i),
            b'}' if !in_str => {
                stack.pop();
            }
            _ => {}
        }
    }
    stack.pop()
}

fn doc_text(comment: &str) -> Option<String> {
    let rest = comment.strip_prefix("///")?;
    if rest.starts_with('/') {
        return None;
    }
    Some(
        rest.strip_prefix(' ')
            .unwrap_or(rest)
            .trim_end()
            .to_string(),
    )
}

fn join_or(words: &[&str]) -> String {
    match words {
        [] => String::new(),
        [a] => a.to_string(),
        [init @ .., last] => format!("{} or {last}", init.join(", ")),
    }
}

fn friendly(r: Rule) -> Option<&'static str> {
    use Rule::*;
    Some(match r {
        ident => "a name",
        path => "a name",
        expr | unary | power | paren | number | call | if_expr | bad_number | op_neg | op_not => {
            "an expression"
        }
        op_or | op_and | op_eq | op_ne | op_le | op_ge | op_lt | op_gt | op_add | op_sub
        | op_mul | op_div | op_pow => "an operator",
        unit => "a unit like `[Pa]`",
        EQ => "`=`",
        COLON => "`:`",
        COMMA => "`,`",
        LPAREN => "`(`",
        RPAREN => "`)`",
        LBRACE => "`{`",
        RBRACE => "`}`",
        LBRACKET | table_points => "`[`",
        RBRACKET => "`]`",
        arrow => "`->`",
        str_lit | string | unterminated_string => "a file name in quotes",
        element_kind => "an element kind",
        law_block => "a law in braces `{ ... }`",
        init_item | assign_item => "a law `e = ...` or `init q = ...`",
        point => "a point `(x, y)`",
        sim_entry => "a setting `name = value`",
        arg => "an argument `name = value`",
        kw_then => "`then`",
        kw_else => "`else`",
        trail_comment | SEMI | stmt_end | EOI => "the end of the statement",
        _ => return None,
    })
}

fn word_rank(w: &str) -> usize {
    const ORDER: [&str; 8] = [
        "`->`",
        "an element kind",
        "`=`",
        "`(`",
        "a name",
        "an expression",
        "an operator",
        "a unit like `[Pa]`",
    ];
    ORDER
        .iter()
        .position(|o| *o == w)
        .unwrap_or(if w == "the end of the statement" {
            100
        } else {
            50
        })
}

/// Builds AST nodes from pest pairs of one statement.
struct Builder<'d> {
    off: usize,
    file: FileId,
    diags: &'d mut Vec<Diagnostic>,
}

fn element_kind(s: &str) -> NodeKind {
    match s {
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
        _ => NodeKind::MGY,
    }
}

impl Builder<'_> {
    fn sp(&self, p: &Pair<Rule>) -> Span {
        let s = p.as_span();
        Span::new(self.file, self.off + s.start(), self.off + s.end())
    }
    fn ident(&self, p: Pair<Rule>) -> Ident {
        Ident {
            name: Name::new(p.as_str()),
            span: self.sp(&p),
        }
    }
    fn path(&self, p: Pair<Rule>) -> Path {
        let span = self.sp(&p);
        Path {
            parts: p.into_inner().map(|i| self.ident(i)).collect(),
            span,
        }
    }
    fn unit(&self, p: Pair<Rule>) -> Option<Box<Unit>> {
        let t = p.into_inner().find(|i| i.as_rule() == Rule::unit_text)?;
        Some(Box::new(Unit {
            text: t.as_str().to_string(),
            span: self.sp(&t),
        }))
    }
    fn str_lit(&mut self, p: Pair<Rule>) -> (String, Span) {
        let span = self.sp(&p);
        match p.into_inner().next() {
            Some(s) if s.as_rule() == Rule::string => {
                let inner = s.as_str();
                let t = inner
                    .strip_prefix('"')
                    .and_then(|x| x.strip_suffix('"'))
                    .unwrap_or(inner);
                (t.to_string(), span)
            }
            _ => {
                self.diags.push(
                    Diagnostic::error("E0002", "unterminated string", span)
                        .with_label("this string has no closing `\"`")
                        .with_help("close the string with `\"` on the same line"),
                );
                (String::new(), span)
            }
        }
    }

    fn stmt(&mut self, p: Pair<Rule>) -> Option<Stmt> {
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
                let (path, path_span) = self.str_lit(it.next()?);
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
                    let (path, span) = self.str_lit(src);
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

    fn too_deep(&mut self, span: Span) -> Expr {
        self.diags.push(
            Diagnostic::error(
                "E0005",
                format!("expression nested too deeply (the limit is {MAX_NESTING} levels)"),
                span,
            )
            .with_label("nesting limit exceeded here")
            .with_help("split the expression with intermediate `param`s, `signal`s or functions"),
        );
        Expr {
            kind: ExprKind::Error,
            span,
        }
    }

    /// `expr = unary ~ (op ~ unary)*` with precedence climbing (iterative).
    fn expr(&mut self, p: Pair<Rule>, depth: usize) -> Expr {
        let span = self.sp(&p);
        if depth > MAX_NESTING {
            return self.too_deep(span);
        }
        let mut operands: Vec<(Expr, usize)> = Vec::new();
        let mut ops: Vec<BinOp> = Vec::new();
        for x in p.into_inner() {
            if x.as_rule() == Rule::unary {
                let e = self.unary(x, depth + 1);
                operands.push((e, 1));
                continue;
            }
            let op = match x.as_rule() {
                Rule::op_or => BinOp::Or,
                Rule::op_and => BinOp::And,
                Rule::op_eq => BinOp::Eq,
                Rule::op_ne => BinOp::Ne,
                Rule::op_le => BinOp::Le,
                Rule::op_ge => BinOp::Ge,
                Rule::op_lt => BinOp::Lt,
                Rule::op_gt => BinOp::Gt,
                Rule::op_add => BinOp::Add,
                Rule::op_sub => BinOp::Sub,
                Rule::op_mul => BinOp::Mul,
                _ => BinOp::Div,
            };
            while let Some(top) = ops.last() {
                if prec(*top) >= prec(op) {
                    if !self.reduce(&mut operands, &mut ops, depth) {
                        return self.too_deep(span);
                    }
                } else {
                    break;
                }
            }
            ops.push(op);
        }
        while !ops.is_empty() {
            if !self.reduce(&mut operands, &mut ops, depth) {
                return self.too_deep(span);
            }
        }
        operands.pop().map(|(e, _)| e).unwrap_or(Expr {
            kind: ExprKind::Error,
            span,
        })
    }

    fn reduce(
        &mut self,
        operands: &mut Vec<(Expr, usize)>,
        ops: &mut Vec<BinOp>,
        depth: usize,
    ) -> bool {
        let (Some(op), Some((b, db)), Some((a, da))) = (ops.pop(), operands.pop(), operands.pop())
        else {
            return true;
        };
        let d = da.max(db) + 1;
        if d + depth > MAX_NESTING {
            return false;
        }
        let span = a.span.to(b.span);
        operands.push((
            Expr {
                kind: ExprKind::Bin(op, Box::new(a), Box::new(b)),
                span,
            },
            d,
        ));
        true
    }

    fn unary(&mut self, p: Pair<Rule>, depth: usize) -> Expr {
        let span = self.sp(&p);
        let mut prefixes = Vec::new();
        let mut inner = None;
        for x in p.into_inner() {
            match x.as_rule() {
                Rule::op_neg => prefixes.push((UnOp::Neg, self.sp(&x))),
                Rule::op_not => prefixes.push((UnOp::Not, self.sp(&x))),
                _ => inner = Some(x),
            }
        }
        if depth + prefixes.len() > MAX_NESTING {
            return self.too_deep(span);
        }
        let Some(inner) = inner else {
            return Expr {
                kind: ExprKind::Error,
                span,
            };
        };
        let mut e = self.power(inner, depth + prefixes.len() + 1);
        for (op, s) in prefixes.into_iter().rev() {
            // Fold a negative literal.
            if let (UnOp::Neg, ExprKind::Num(v)) = (op, &e.kind) {
                e = Expr {
                    kind: ExprKind::Num(-v),
                    span: s.to(e.span),
                };
                continue;
            }
            e = Expr {
                span: s.to(e.span),
                kind: ExprKind::Unary(op, Box::new(e)),
            };
        }
        e
    }

    fn power(&mut self, p: Pair<Rule>, depth: usize) -> Expr {
        let span = self.sp(&p);
        if depth > MAX_NESTING {
            return self.too_deep(span);
        }
        let mut it = p.into_inner();
        let Some(a) = it.next() else {
            return Expr {
                kind: ExprKind::Error,
                span,
            };
        };
        let base = self.atom(a, depth + 1);
        let _op = it.next();
        match it.next() {
            Some(exp) => {
                let e = self.unary(exp, depth + 1);
                Expr {
                    kind: ExprKind::Bin(BinOp::Pow, Box::new(base), Box::new(e)),
                    span,
                }
            }
            None => base,
        }
    }

    fn atom(&mut self, p: Pair<Rule>, depth: usize) -> Expr {
        let span = self.sp(&p);
        if depth > MAX_NESTING {
            return self.too_deep(span);
        }
        let kind = match p.as_rule() {
            Rule::number => match p.as_str().parse::<f64>() {
                Ok(v) if v.is_finite() => ExprKind::Num(v),
                _ => {
                    self.diags.push(
                        Diagnostic::error(
                            "E0003",
                            format!("invalid number `{}`", p.as_str()),
                            span,
                        )
                        .with_label("not a finite number"),
                    );
                    ExprKind::Error
                }
            },
            Rule::bad_number => {
                self.diags.push(
                    Diagnostic::error("E0003", format!("invalid number `{}`", p.as_str()), span)
                        .with_label("not a number")
                        .with_help("numbers are written like `12`, `0.5`, `1.4e9` or `5e-4`; names cannot start with a digit"),
                );
                ExprKind::Error
            }
            Rule::path => ExprKind::Name(self.path(p)),
            Rule::paren => {
                return match p.into_inner().find(|x| x.as_rule() == Rule::expr) {
                    Some(e) => {
                        let mut e = self.expr(e, depth + 1);
                        e.span = span;
                        e
                    }
                    None => Expr {
                        kind: ExprKind::Error,
                        span,
                    },
                }
            }
            Rule::call => {
                let mut it = p.into_inner();
                let Some(name) = it.next() else {
                    return Expr {
                        kind: ExprKind::Error,
                        span,
                    };
                };
                let name = self.ident(name);
                let args = it
                    .filter(|x| x.as_rule() == Rule::expr)
                    .map(|x| self.expr(x, depth + 1))
                    .collect();
                ExprKind::Call(name, args)
            }
            Rule::if_expr => {
                let mut ex: Vec<Expr> = p
                    .into_inner()
                    .filter(|x| x.as_rule() == Rule::expr)
                    .map(|x| self.expr(x, depth + 1))
                    .collect();
                if ex.len() != 3 {
                    ExprKind::Error
                } else {
                    let c = ex.remove(0);
                    let a = ex.remove(0);
                    let b = ex.remove(0);
                    ExprKind::If(Box::new(c), Box::new(a), Box::new(b))
                }
            }
            _ => ExprKind::Error,
        };
        Expr { kind, span }
    }
}

fn prec(op: BinOp) -> u8 {
    match op {
        BinOp::Or => 1,
        BinOp::And => 2,
        BinOp::Eq | BinOp::Ne | BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => 3,
        BinOp::Add | BinOp::Sub => 4,
        BinOp::Mul | BinOp::Div => 5,
        BinOp::Pow => 6,
    }
}
