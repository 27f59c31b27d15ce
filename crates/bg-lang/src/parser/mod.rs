//! Text → [`crate::ast::File`]. The pest grammar (`grammar.pest`) parses one
//! statement at a time; this driver loops over statements, collects doc
//! comments, recovers after a syntax error by skipping to the next line, and
//! turns pest's expectations into human words.

mod errors;
mod expr;
mod fast;
mod lexical;
mod stmt;

use crate::ast::*;
use crate::diag::{codes, Diagnostic};
use crate::ir::{BinOp, FileId, NodeKind, Span, Stroke};
use pest::iterators::Pair;
use pest::Parser as _;

use expr::prec;
use fast::{fast_element_kind, is_ident_byte};
use lexical::{doc_text, is_stmt_keyword, paren_depth, separators, too_deep, unclosed_brace};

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
                codes::NESTING_LIMIT,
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

/// Builds AST nodes from pest pairs of one statement.
struct Builder<'d> {
    off: usize,
    file: FileId,
    diags: &'d mut Vec<Diagnostic>,
}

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
                            codes::UNCLOSED_COMPONENT,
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
                    Diagnostic::error(
                        codes::UNEXPECTED_CLOSE_BRACE,
                        "unexpected `}`",
                        self.span(pos, pos + 1),
                    )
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
                Err(e) => pos = self.pest_error(pos, &e, open.is_some()),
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
                            codes::NESTED_COMPONENT,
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
            Err(e) => self.pest_error(pos, &e, nested),
        }
    }
}
