//! Pre-passes over the raw text: the nesting limit, statement separators
//! (newlines that end a statement become NUL), brace and bracket depth, doc comments.

use super::*;

/// First byte offset where nesting exceeds [`MAX_NESTING`].
pub(super) fn too_deep(text: &str) -> Option<usize> {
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
                i = comment_end(b, i);
                continue;
            }
            b'"' => i = string_end(b, i),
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
pub(super) fn separators(text: &str) -> String {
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
                i = comment_end(b, i);
                continue;
            }
            b'"' => {
                i = string_end(b, i);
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
pub(super) fn is_stmt_keyword(w: &str) -> bool {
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
pub(super) fn is_element_kind(w: &str) -> bool {
    fast_element_kind(w).is_some()
}

pub(super) fn paren_depth(s: &str) -> i64 {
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
pub(super) fn unclosed_brace(s: &str) -> Option<usize> {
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

pub(super) fn doc_text(comment: &str) -> Option<String> {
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

/// Where the `//` comment at `i` ends: its newline, or the end of the text.
fn comment_end(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && b[i] != b'\n' {
        i += 1;
    }
    i
}

/// Where the string opening at `i` ends: its closing quote, or the newline
/// (or the end of the text) that cuts it short.
fn string_end(b: &[u8], mut i: usize) -> usize {
    i += 1;
    while i < b.len() && b[i] != b'"' && b[i] != b'\n' {
        i += 1;
    }
    i
}
