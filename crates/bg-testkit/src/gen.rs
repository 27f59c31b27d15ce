//! A seeded generator of random bond-graph models and a mutator of model
//! text. Plain Rust, no dependencies: shared by the fuzz targets, the stable
//! fuzz driver (`fuzz/src/bin/driver.rs`, both through `bgc_fuzz::gen`) and
//! `tests/robustness.rs`.

use std::fmt::Write as _;

/// SplitMix64: small, seedable, good enough for test generation.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }
    pub fn chance(&mut self, p: f64) -> bool {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 1.0 < p
    }
    pub fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
    /// A positive value over a few decades.
    pub fn positive(&mut self) -> f64 {
        let m = 1.0 + self.below(9) as f64;
        let e = self.below(5) as i32 - 2;
        m * 10f64.powi(e)
    }
}

/// A random well-formed model: junctions in a random tree (some joined by
/// TF/GY/MTF), random one-port elements with random valid laws, parameters,
/// signals, outputs and a short `sim` block. Such a model may still be
/// rejected by causality (e.g. two effort sources on one 0-junction); that
/// must come as a diagnostic.
pub fn model(rng: &mut Rng) -> String {
    let mut s = String::new();
    let np = 1 + rng.below(6);
    for i in 0..np {
        let _ = writeln!(s, "param p{i} = {}", rng.positive());
    }
    let _ = writeln!(s, "signal u = {}", rng.pick(&SIGNALS));
    let nj = 1 + rng.below(7);
    let mut kinds = Vec::new();
    for j in 0..nj {
        let k = if rng.chance(0.5) { 0 } else { 1 };
        kinds.push(k);
        let _ = writeln!(s, "{k} j{j}");
    }
    let mut el = 0usize;
    let mut bonds = Vec::new();
    for j in 1..nj {
        let parent = rng.below(j);
        match rng.below(5) {
            0 => {
                let _ = writeln!(s, "TF t{el} = {}", param_expr(rng, np));
                bonds.push(format!("j{parent} -> t{el} -> j{j}"));
                el += 1;
            }
            1 => {
                let _ = writeln!(s, "GY g{el} = {}", param_expr(rng, np));
                bonds.push(format!("j{parent} -> g{el} -> j{j}"));
                el += 1;
            }
            2 => {
                let _ = writeln!(
                    s,
                    "MTF m{el} {{ r = 1 + 0.5 * {} }}",
                    rng.pick(&["sin(t)", "tanh(u)", "cos(3 * t)"])
                );
                bonds.push(format!("j{parent} -> m{el} -> j{j}"));
                el += 1;
            }
            _ => bonds.push(format!("j{parent} -> j{j}")),
        }
    }
    let mut storage = false;
    for j in 0..nj {
        let count = rng.below(4) + usize::from(j == 0);
        for _ in 0..count {
            let (decl, source) = one_port(rng, np, el, &mut storage);
            let _ = writeln!(s, "{decl}");
            let name = decl.split_whitespace().nth(1).unwrap_or("x").to_string();
            if source {
                bonds.push(format!("{name} -> j{j}"));
            } else {
                bonds.push(format!("j{j} -> {name}"));
            }
            el += 1;
        }
    }
    if !storage {
        let _ = writeln!(s, "C c{el} = {}", param_expr(rng, np));
        bonds.push(format!("j0 -> c{el}"));
    }
    for b in &bonds {
        let _ = writeln!(s, "{b}");
    }
    for (j, &k) in kinds.iter().enumerate() {
        if rng.chance(0.4) {
            let v = if k == 0 { "e" } else { "f" };
            let _ = writeln!(s, "output y{j} = {v}(j{j})");
        }
    }
    let solver = rng.pick(&["rodas", "dopri5", "rk4"]);
    let _ = writeln!(
        s,
        "sim {{ t_end = 0.01, dt_out = 1e-3, solver = {solver} }}"
    );
    s.push_str("table T = [(0, 0), (0.005, 1), (1, 2)]\n");
    s
}

const SIGNALS: [&str; 5] = [
    "step(0.001, 1)",
    "sin(2 * pi * 50 * t)",
    "ramp(0, 3)",
    "pulse(0.002, 0.001, 2)",
    "table(T, t)",
];

fn param_expr(rng: &mut Rng, np: usize) -> String {
    match rng.below(4) {
        0 => format!("{}", rng.positive()),
        1 => format!("p{}", rng.below(np)),
        2 => format!("p{} * {}", rng.below(np), rng.positive()),
        _ => format!("1 / p{}", rng.below(np)),
    }
}

/// One one-port element: its declaration and whether it is a source.
fn one_port(rng: &mut Rng, np: usize, el: usize, storage: &mut bool) -> (String, bool) {
    let p = param_expr(rng, np);
    match rng.below(12) {
        0 => (format!("Se s{el} = {p}"), true),
        1 => (format!("Sf s{el} = {p}"), true),
        2 => (format!("MSe s{el} = {p} * u"), true),
        3 => (format!("MSf s{el} = u"), true),
        4 | 5 => {
            *storage = true;
            let law = match rng.below(4) {
                0 => format!("= {p}"),
                1 => format!("{{ e = {p} * q + q^3 }}"),
                2 => format!("= {p} {{ init q = {} }}", rng.positive()),
                _ => format!("{{ q = {p} * e }}"),
            };
            (format!("C c{el} {law}"), false)
        }
        6 | 7 => {
            *storage = true;
            let law = match rng.below(3) {
                0 => format!("= {p}"),
                1 => format!("{{ f = p / ({p}) }}"),
                _ => format!("= {p} {{ init p = {} }}", rng.positive()),
            };
            (format!("I i{el} {law}"), false)
        }
        8 | 9 => {
            let law = match rng.below(5) {
                0 => format!("= {p}"),
                1 => format!("{{ e = {p} * f + tanh(f) }}"),
                2 => format!("{{ f = {p} * e }}"),
                3 => format!("{{ f = e / ({p}) + e^3 }}"),
                _ => "{ f = sign(e) * sqrt(abs(e)) }".to_string(),
            };
            (format!("R r{el} {law}"), false)
        }
        10 => (format!("MR r{el} {{ f = (1 + u^2) * e }}"), false),
        _ => (format!("R r{el} {{ e = {p} * f * abs(f) + f }}"), false),
    }
}

const SNIPPETS: [&str; 24] = [
    "(",
    ")",
    "{",
    "}",
    "[",
    "]",
    "->",
    "|->",
    "->|",
    "=",
    "0 ",
    "1 ",
    "C ",
    "I ",
    "TF ",
    "param ",
    "signal ",
    "component X {",
    "import \"",
    "der(",
    "1e999",
    "sqrt(-1)",
    "ln(0)",
    "/ 0",
];

/// Mutate model text: byte flips, token deletion/duplication, line
/// shuffles, snippet insertion, deep nesting injection, repetition.
pub fn mutate(rng: &mut Rng, text: &str) -> String {
    let mut s = text.to_string();
    let rounds = 1 + rng.below(4);
    for _ in 0..rounds {
        s = match rng.below(10) {
            0 => flip_byte(rng, &s),
            1 => {
                let t = tokens(&s);
                if t.is_empty() {
                    s
                } else {
                    let i = rng.below(t.len());
                    let mut t = t;
                    t.remove(i);
                    t.concat()
                }
            }
            2 => {
                let mut t = tokens(&s);
                if !t.is_empty() {
                    let i = rng.below(t.len());
                    let x = t[i].clone();
                    t.insert(i, x);
                }
                t.concat()
            }
            3 => {
                let mut lines: Vec<&str> = s.lines().collect();
                if lines.len() > 1 {
                    let (a, b) = (rng.below(lines.len()), rng.below(lines.len()));
                    lines.swap(a, b);
                }
                lines.join("\n")
            }
            4 => {
                let mut t = tokens(&s);
                let i = rng.below(t.len() + 1);
                t.insert(i, rng.pick(&SNIPPETS).to_string());
                t.concat()
            }
            5 => {
                let depth = *rng.pick(&[10usize, 100, 255, 256, 300, 2000, 20000]);
                let (open, close) = *rng.pick(&[
                    ("(", ")"),
                    ("-(", ")"),
                    ("sqrt(", ")"),
                    ("[", "]"),
                    ("{", "}"),
                ]);
                let expr = format!("{}1{}", open.repeat(depth), close.repeat(depth));
                format!("{s}\nparam deep = {expr}\n")
            }
            6 => {
                // drop a line
                let mut lines: Vec<&str> = s.lines().collect();
                if !lines.is_empty() {
                    let i = rng.below(lines.len());
                    lines.remove(i);
                }
                lines.join("\n")
            }
            7 => {
                // duplicate a line (duplicate names, extra bonds)
                let mut lines: Vec<&str> = s.lines().collect();
                if !lines.is_empty() {
                    let i = rng.below(lines.len());
                    lines.insert(i, lines[i]);
                }
                lines.join("\n")
            }
            8 => {
                // replace a token with another token of the text
                let mut t = tokens(&s);
                if t.len() > 1 {
                    let (a, b) = (rng.below(t.len()), rng.below(t.len()));
                    t[a] = t[b].clone();
                }
                t.concat()
            }
            _ => {
                // truncate
                let cut = rng.below(s.len() + 1);
                let mut c = cut;
                while !s.is_char_boundary(c) {
                    c -= 1;
                }
                s[..c].to_string()
            }
        };
    }
    s
}

fn flip_byte(rng: &mut Rng, s: &str) -> String {
    let mut b = s.as_bytes().to_vec();
    if b.is_empty() {
        return s.to_string();
    }
    let i = rng.below(b.len());
    b[i] = match rng.below(3) {
        0 => b[i] ^ (1 << rng.below(7)),
        1 => *rng.pick(b"(){}[]<>-|=+*/^,;:.\"\n 01eE#!"),
        _ => b' ' + rng.below(95) as u8,
    };
    String::from_utf8_lossy(&b).into_owned()
}

/// Split into identifier/number runs, whitespace runs and single characters.
fn tokens(s: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut kind = 0u8;
    for c in s.chars() {
        let k = if c.is_alphanumeric() || c == '_' || c == '.' {
            1
        } else if c.is_whitespace() {
            2
        } else {
            3
        };
        if k != kind || k == 3 {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            kind = k;
        }
        cur.push(c);
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}
