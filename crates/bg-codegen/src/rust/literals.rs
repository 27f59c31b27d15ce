//! Rust literals (strings, format strings, floats) and the small pushes that print indexed names.

use super::*;

/// A Rust string literal (for names and messages).
pub(super) fn str_lit(s: &str) -> String {
    if !s.chars().any(|c| matches!(c, '"' | '\\') || c.is_control()) {
        // nothing to escape (every state name of a large model): one copy
        let mut o = String::with_capacity(s.len() + 2);
        o.push('"');
        o.push_str(s);
        o.push('"');
        return o;
    }
    let mut o = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            '\n' => o.push_str("\\n"),
            '\t' => o.push_str("\\t"),
            '\r' => o.push_str("\\r"),
            c if c.is_control() => {
                let _ = write!(o, "\\u{{{:x}}}", c as u32);
            }
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

/// A string usable inside a `format!` literal (quotes and backslashes
/// escaped, control characters as spaces, braces doubled).
pub(super) fn fmt_lit_body(s: &str) -> String {
    let mut o = String::new();
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            '{' => o.push_str("{{"),
            '}' => o.push_str("}}"),
            c if c.is_control() => o.push(' '),
            c => o.push(c),
        }
    }
    o
}

/// An `f64` literal (shortest round-trip form, always with `.` or exponent).
pub(super) fn f64_lit(v: f64) -> String {
    if v.is_nan() {
        "f64::NAN".into()
    } else if v == f64::INFINITY {
        "f64::INFINITY".into()
    } else if v == f64::NEG_INFINITY {
        "f64::NEG_INFINITY".into()
    } else {
        // `{:?}` prints an integral value below 1e16 as its digits and
        // `.0`; written here without the float formatting (hot on large models)
        if v.fract() == 0.0 && v.abs() < 1e15 && !(v == 0.0 && v.is_sign_negative()) {
            let mut s = String::with_capacity(20);
            if v < 0.0 {
                s.push('-');
            }
            push_digits(&mut s, v.abs() as u64);
            s.push_str(".0");
            return s;
        }
        let s = format!("{v:?}");
        if s.contains(['.', 'e', 'E']) {
            s
        } else {
            format!("{s}.0")
        }
    }
}

/// The decimal digits of `n`, appended to `s`.
pub(super) fn push_digits(s: &mut String, mut n: u64) {
    let mut buf = [0u8; 20];
    let mut k = buf.len();
    loop {
        k -= 1;
        buf[k] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    // ASCII digits, pushed as chars: no UTF-8 validation of the buffer
    // (`from_utf8` cost more than the digits themselves)
    s.reserve(buf.len() - k);
    for &d in &buf[k..] {
        s.push(d as char);
    }
}

/// `lhs[i] = r;` and a newline, appended to `s` (one per output value).
pub(super) fn push_indexed_assign(s: &mut String, lhs: &str, i: usize, r: &str) {
    s.push_str(lhs);
    s.push('[');
    push_digits(s, i as u64);
    s.push_str("] = ");
    s.push_str(r);
    s.push_str(";\n");
}

/// `tag` followed by the decimal digits of `i` (`s12`, `c3`), appended
/// without the formatting machinery (one per leaf printed).
pub(super) fn push_tagged(s: &mut String, tag: char, i: u64) {
    s.push(tag);
    push_digits(s, i);
}

/// [`f64_lit`] appended to `s` (integral values without allocating).
pub(super) fn push_f64_lit(s: &mut String, v: f64) {
    if v.fract() == 0.0 && v.abs() < 1e15 && !(v == 0.0 && v.is_sign_negative()) {
        if v < 0.0 {
            s.push('-');
        }
        push_digits(s, v.abs() as u64);
        s.push_str(".0");
    } else {
        s.push_str(&f64_lit(v));
    }
}

/// Whether [`f64_lit`] of `v` starts with a minus sign.
pub(super) fn lit_is_negative(v: f64) -> bool {
    !v.is_nan() && v != f64::NEG_INFINITY && v.is_sign_negative()
}
