//! The private table helpers and static table data a generated module calls, emitted only when used
//! (the primitives' value functions are `bg_runtime::math`'s).

use super::*;

impl Emitter<'_> {
    pub(super) fn helpers_code(&self, used: &Used) -> String {
        let mut o = String::new();
        let inl = format!("{ALLOW}\n#[inline(always)]\n");
        for &h in &used.helpers {
            let code = match h {
                "bg_table_segment" => {
                    "fn bg_table_segment(xs: &[f64], x: f64) -> Option<usize> { \
                    let n = xs.len(); \
                    if n < 2 || x <= xs[0] || x >= xs[n - 1] { return None; } \
                    let i = xs.partition_point(|&v| v <= x); \
                    Some(i.saturating_sub(1).min(n - 2)) }"
                }
                "bg_table" => {
                    "fn bg_table(xs: &[f64], ys: &[f64], x: f64) -> f64 { \
                    let n = xs.len(); \
                    if n == 0 { return 0.0; } \
                    match bg_table_segment(xs, x) { \
                    Some(i) => { let (x0, x1, y0, y1) = (xs[i], xs[i + 1], ys[i], ys[i + 1]); \
                    y0 + (y1 - y0) * (x - x0) / (x1 - x0) } \
                    None if x <= xs[0] => ys[0], \
                    None => ys[n - 1], } }"
                }
                "bg_table_slope" => {
                    "fn bg_table_slope(xs: &[f64], ys: &[f64], x: f64) -> f64 { \
                    match bg_table_segment(xs, x) { \
                    Some(i) => (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i]), \
                    None => 0.0, } }"
                }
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
