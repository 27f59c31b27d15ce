//! The private helpers and static table data a generated module calls, emitted only when used.

use super::*;

impl Emitter<'_> {
    pub(super) fn helpers_code(&self, used: &Used) -> String {
        let mut o = String::new();
        let inl = format!("{ALLOW}\n#[inline(always)]\n");
        for &h in &used.helpers {
            let code = match h {
                "bg_sign" => "fn bg_sign(a: f64) -> f64 { if a > 0.0 { 1.0 } else if a < 0.0 { -1.0 } else { 0.0 } }",
                "bg_not" => "fn bg_not(a: f64) -> f64 { if a == 0.0 { 1.0 } else { 0.0 } }",
                "bg_lt" => "fn bg_lt(a: f64, b: f64) -> f64 { if a < b { 1.0 } else { 0.0 } }",
                "bg_le" => "fn bg_le(a: f64, b: f64) -> f64 { if a <= b { 1.0 } else { 0.0 } }",
                "bg_eq" => "fn bg_eq(a: f64, b: f64) -> f64 { if a == b { 1.0 } else { 0.0 } }",
                "bg_ne" => "fn bg_ne(a: f64, b: f64) -> f64 { if a != b { 1.0 } else { 0.0 } }",
                "bg_and" => "fn bg_and(a: f64, b: f64) -> f64 { if a != 0.0 && b != 0.0 { 1.0 } else { 0.0 } }",
                "bg_or" => "fn bg_or(a: f64, b: f64) -> f64 { if a != 0.0 || b != 0.0 { 1.0 } else { 0.0 } }",
                "bg_pow" => "fn bg_pow(a: f64, b: f64) -> f64 { \
                    if b == 2.0 { a * a } else if b == 3.0 { a * a * a } else if b == 0.5 { a.sqrt() } else if b == 0.25 { a.sqrt().sqrt() } \
                    else if b == -1.0 { 1.0 / a } else if b.fract() == 0.0 && b.abs() <= 64.0 { \
                    #[allow(clippy::cast_possible_truncation)] let k = b as i32; a.powi(k) } else { a.powf(b) } }",
                "bg_table_segment" => "fn bg_table_segment(xs: &[f64], x: f64) -> Option<usize> { \
                    let n = xs.len(); \
                    if n < 2 || x <= xs[0] || x >= xs[n - 1] { return None; } \
                    let i = xs.partition_point(|&v| v <= x); \
                    Some(i.saturating_sub(1).min(n - 2)) }",
                "bg_table" => "fn bg_table(xs: &[f64], ys: &[f64], x: f64) -> f64 { \
                    let n = xs.len(); \
                    if n == 0 { return 0.0; } \
                    match bg_table_segment(xs, x) { \
                    Some(i) => { let (x0, x1, y0, y1) = (xs[i], xs[i + 1], ys[i], ys[i + 1]); \
                    y0 + (y1 - y0) * (x - x0) / (x1 - x0) } \
                    None if x <= xs[0] => ys[0], \
                    None => ys[n - 1], } }",
                "bg_table_slope" => "fn bg_table_slope(xs: &[f64], ys: &[f64], x: f64) -> f64 { \
                    match bg_table_segment(xs, x) { \
                    Some(i) => (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i]), \
                    None => 0.0, } }",
                _ => continue,
            };
            o.push_str(&inl);
            o.push_str(code);
            o.push('\n');
        }
        for &t in &used.tables {
            let Some(tab) = self.sys.arena.tables.get(t as usize) else {
                continue;
            };
            let TableData { name, xs, ys } = tab;
            let xs: Vec<String> = xs.iter().map(|&v| f64_lit(v)).collect();
            let ys: Vec<String> = ys.iter().map(|&v| f64_lit(v)).collect();
            let _ = writeln!(
                o,
                "/// Table `{}`: breakpoints.\n{ALLOW}\nstatic T{t}_XS: [f64; {}] = [{}];\n\
                 /// Table `{}`: values.\n{ALLOW}\nstatic T{t}_YS: [f64; {}] = [{}];",
                name.replace('`', "'"),
                xs.len(),
                xs.join(", "),
                name.replace('`', "'"),
                ys.len(),
                ys.join(", ")
            );
        }
        o
    }
}
