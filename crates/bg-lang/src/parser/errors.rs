//! Syntax errors: pest's expectations turned into human words, and recovery
//! after an error (skip to the next statement).

use super::*;

impl Driver<'_> {
    /// Report pest's error `e` on the statement at `pos` and skip past it
    /// (see `recover`): where the next statement starts.
    pub(super) fn pest_error(
        &mut self,
        pos: usize,
        e: &pest::error::Error<Rule>,
        nested: bool,
    ) -> usize {
        let err_pos = pos
            + match e.location {
                pest::error::InputLocation::Pos(p) => p,
                pest::error::InputLocation::Span((s, _)) => s,
            };
        let positives = match &e.variant {
            pest::error::ErrorVariant::ParsingError { positives, .. } => positives.clone(),
            _ => Vec::new(),
        };
        let at = err_pos.min(self.text.len());
        self.syntax_error(pos, at, &positives);
        self.recover(pos, at, nested)
    }

    pub(super) fn found(&self, at: usize) -> String {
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

    pub(super) fn syntax_error(&mut self, stmt_start: usize, at: usize, positives: &[Rule]) {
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
        let mut d = if statement_start || words.is_empty() {
            Diagnostic::error(
                codes::SYNTAX_ERROR,
                format!("expected a statement, found {found}"),
                span,
            )
            .with_label("not the start of a statement")
            .with_help(
                "a statement starts with `param`, `signal`, `state`, `der`, `input`, `output`, \
                     `port`, `fn`, `table`, `sim`, `import`, `component`, an element kind \
                     (`C`, `R`, `MTF`, ...), a junction `0`/`1`, a bond `a -> b` or an instance \
                     `Component name(...)`",
            )
        } else {
            Diagnostic::error(
                codes::SYNTAX_ERROR,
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
    pub(super) fn recover(&self, start: usize, at: usize, in_block: bool) -> usize {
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

pub(super) fn join_or(words: &[&str]) -> String {
    match words {
        [] => String::new(),
        [a] => a.to_string(),
        [init @ .., last] => format!("{} or {last}", init.join(", ")),
    }
}

pub(super) fn friendly(r: Rule) -> Option<&'static str> {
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

pub(super) fn word_rank(w: &str) -> usize {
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
