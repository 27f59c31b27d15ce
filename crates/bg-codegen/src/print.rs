//! Human-readable equations of an [`EquationSystem`] (`bgc equations`), as
//! plain text or LaTeX.
//!
//! The output is meant for checking a hand derivation: states with their
//! initial values, parameters, the derivative-causality reduction and the
//! Newton blocks, then the sorted assignments — shared subexpressions become
//! temporaries, named after the bond variable or signal they are when there
//! is one (`e[a -> b]`, `f[...]`, signal names), else `t1`, `t2`, ... — the
//! state derivatives and the outputs. Expressions use operator precedence and
//! minimal parentheses; numbers are printed shortest-roundtrip. The output is
//! deterministic.

use std::fmt::Write;

use crate::expr::{ExprId, Node, Sym, F1, F2};
use crate::system::{BlockRef, EquationSystem, ParamInfo, StateKind};

/// The equations as plain text.
pub fn equations_text(sys: &EquationSystem) -> String {
    Printer::new(sys, Style::Text).document()
}

/// The equations as a LaTeX fragment (comments and an `align*` environment).
pub fn equations_latex(sys: &EquationSystem) -> String {
    Printer::new(sys, Style::Latex).document()
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Style {
    Text,
    Latex,
}

// precedence levels (higher binds tighter)
const P_SELECT: u8 = 0;
const P_OR: u8 = 1;
const P_AND: u8 = 2;
const P_CMP: u8 = 3;
const P_ADD: u8 = 4;
const P_NEG: u8 = 5;
const P_MUL: u8 = 6;
const P_POW: u8 = 7;
const P_ATOM: u8 = 8;

/// Expressions deeper than this are split by a temporary.
const MAX_DEPTH: u32 = 48;

/// A compact, exactly round-tripping decimal.
fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// A parameter's value in the unit written beside it (`phi_step = 3 deg`,
/// its SI value 0.0523… rad being what the equations use), or the SI value
/// alone when it has no unit.
fn shown_value(p: &ParamInfo) -> String {
    match bg_lang::units::in_written_unit(p.value, &p.unit) {
        Some(v) if !p.unit.is_empty() => format!("{} {}", num(v), p.unit),
        _ => num(p.value),
    }
}

fn latex_num(v: f64) -> String {
    if v.is_nan() {
        return r"\mathrm{NaN}".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { r"\infty" } else { r"-\infty" }.into();
    }
    let s = num(v);
    match s.split_once('e') {
        Some((m, e)) => format!(r"{m} \times 10^{{{e}}}"),
        None => s,
    }
}

/// Escape a name for LaTeX text inside `\mathrm{}`.
fn latex_escape(name: &str) -> String {
    let mut out = String::new();
    let mut chars = name.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '_' | '#' | '%' | '&' | '$' | '{' | '}' => {
                out.push('\\');
                out.push(c);
            }
            '^' => out.push_str(r"\^{}"),
            '~' => out.push_str(r"\~{}"),
            '\\' => out.push_str(r"\backslash{}"),
            ' ' => out.push_str(r"\ "),
            '-' if chars.peek() == Some(&'>') => {
                chars.next();
                out.push_str(r"\to{}");
            }
            _ => out.push(c),
        }
    }
    out
}

fn latex_name(name: &str) -> String {
    format!(r"\mathrm{{{}}}", latex_escape(name))
}

struct Printer<'a> {
    sys: &'a EquationSystem,
    style: Style,
    /// Name of each node printed as a variable (temporaries, named quantities).
    var: Vec<Option<String>>,
    /// Nodes that become assignments.
    is_temp: Vec<bool>,
    /// Assignments already emitted.
    emitted: Vec<bool>,
    next_temp: usize,
    /// Newton unknowns in the order solved: `z<k>` is `unknowns[k]`.
    unknowns: Vec<u32>,
}

impl<'a> Printer<'a> {
    fn new(sys: &'a EquationSystem, style: Style) -> Self {
        let len = sys.arena.len();
        let mut p = Printer {
            sys,
            style,
            var: vec![None; len],
            is_temp: vec![false; len],
            emitted: vec![false; len],
            next_temp: 1,
            unknowns: sys.unknown_order(),
        };
        p.choose_temps();
        p
    }

    fn roots(&self) -> Vec<ExprId> {
        let s = self.sys;
        let mut r = Vec::new();
        for b in &s.newton {
            r.push(b.guess);
            r.push(b.residual);
        }
        for b in &s.coupled {
            r.extend(&b.guesses);
            r.extend(&b.residuals);
        }
        r.extend(&s.derivs);
        r.extend(s.outputs.iter().map(|o| o.expr));
        r
    }

    fn trivial(&self, id: ExprId) -> bool {
        let a = &self.sys.arena;
        match a.node(id) {
            Node::Const(_) | Node::Sym(_) => true,
            Node::F1(F1::Neg, x) => matches!(a.node(x), Node::Const(_) | Node::Sym(_)),
            // `1 / m`, which a product reads as a division (`p / m`)
            Node::F2(F2::Div, one, x) => {
                a.as_const(one) == Some(1.0) && matches!(a.node(x), Node::Const(_) | Node::Sym(_))
            }
            _ => false,
        }
    }

    fn choose_temps(&mut self) {
        let a = &self.sys.arena;
        let len = a.len();
        let roots = self.roots();
        let mut reach = vec![false; len];
        let mut uses = vec![0u32; len];
        for &r in &roots {
            reach[r.idx()] = true;
            uses[r.idx()] += 1;
        }
        // ids are topological (children before parents)
        for i in (0..len).rev() {
            if reach[i] {
                for c in a.children(ExprId(i as u32)) {
                    reach[c.idx()] = true;
                    uses[c.idx()] += 1;
                }
            }
        }
        let mut named: Vec<Option<&str>> = vec![None; len];
        for n in self.sys.named.iter() {
            let i = n.expr.idx();
            if i < len && named[i].is_none() {
                named[i] = Some(n.name);
            }
        }
        let mut depth = vec![0u32; len];
        for i in 0..len {
            if !reach[i] {
                continue;
            }
            let id = ExprId(i as u32);
            let d = a
                .children(id)
                .iter()
                .map(|c| {
                    if self.is_temp[c.idx()] {
                        0
                    } else {
                        depth[c.idx()]
                    }
                })
                .max()
                .map_or(0, |m| m + 1);
            depth[i] = d;
            if self.trivial(id) {
                continue;
            }
            if named[i].is_some() || uses[i] > 1 || d > MAX_DEPTH {
                self.is_temp[i] = true;
                depth[i] = 0;
                if let Some(n) = named[i] {
                    self.var[i] = Some(n.to_string());
                }
            }
        }
    }

    // ---- names ---------------------------------------------------------

    fn sym(&self, s: Sym) -> String {
        let sys = self.sys;
        match s {
            Sym::State(i) => match sys.states.get(i as usize) {
                Some(st) => match self.style {
                    Style::Text => st.name.clone(),
                    Style::Latex => latex_state(&st.name, &st.kind, false),
                },
                None => format!("x{i}"),
            },
            Sym::Param(i) => match sys.params.get(i as usize) {
                Some(p) => match self.style {
                    Style::Text => p.name.clone(),
                    Style::Latex => latex_name(&p.name),
                },
                None => format!("p{i}"),
            },
            Sym::Time => "t".into(),
            Sym::Unknown(u) => {
                let (base, k) = match self.unknowns.iter().position(|&x| x == u) {
                    Some(k) => ("z", k as u32),
                    None => ("u", u),
                };
                match self.style {
                    Style::Text => format!("{base}{k}"),
                    Style::Latex => format!("{base}_{{{k}}}"),
                }
            }
        }
    }

    fn var_name(&self, i: usize) -> String {
        let v = self.var[i].as_deref().unwrap_or("?");
        match self.style {
            Style::Text => v.to_string(),
            Style::Latex => match v.strip_prefix('t') {
                Some(k) if !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()) => {
                    format!("t_{{{k}}}")
                }
                _ => latex_name(v),
            },
        }
    }

    // ---- expressions ---------------------------------------------------

    /// `id` printed in a context binding at least as tightly as `min`.
    fn expr(&self, id: ExprId, min: u8) -> String {
        let (s, mut p) = self.expr_prec(id, true);
        if s.starts_with('-') {
            // a leading minus binds like a unary minus
            p = p.min(P_NEG);
        }
        if p < min {
            match self.style {
                Style::Text => format!("({s})"),
                Style::Latex => format!(r"\left({s}\right)"),
            }
        } else {
            s
        }
    }

    /// The top-level expression of an assignment (its own node is not
    /// replaced by its variable name).
    fn rhs(&self, id: ExprId) -> String {
        self.expr_prec(id, false).0
    }

    fn expr_prec(&self, id: ExprId, use_var: bool) -> (String, u8) {
        if use_var && self.is_temp[id.idx()] && self.var[id.idx()].is_some() {
            return (self.var_name(id.idx()), P_ATOM);
        }
        let latex = self.style == Style::Latex;
        let a = &self.sys.arena;
        match a.node(id) {
            Node::Const(b) => {
                let v = f64::from_bits(b);
                let s = if latex { latex_num(v) } else { num(v) };
                let p = if v < 0.0 { P_NEG } else { P_ATOM };
                (s, p)
            }
            Node::Sym(s) => (self.sym(s), P_ATOM),
            Node::F1(F1::Neg, x) => (format!("-{}", self.expr(x, P_MUL)), P_NEG),
            Node::F1(F1::Not, x) if !latex => (format!("not {}", self.expr(x, P_NEG)), P_NEG),
            Node::F1(F1::Not, x) => (format!(r"\lnot {}", self.expr(x, P_NEG)), P_NEG),
            Node::F1(F1::Abs, x) if latex => {
                (format!(r"\left|{}\right|", self.expr(x, P_SELECT)), P_ATOM)
            }
            Node::F1(F1::Sqrt, x) if latex => {
                (format!(r"\sqrt{{{}}}", self.expr(x, P_SELECT)), P_ATOM)
            }
            Node::F1(f, x) => {
                let name = match (f, latex) {
                    (F1::Abs, _) => "abs",
                    (F1::Sign, false) => "sign",
                    (F1::Sign, true) => r"\operatorname{sign}",
                    (F1::Tanh, false) => "tanh",
                    (F1::Tanh, true) => r"\tanh",
                    (F1::Sqrt, _) => "sqrt",
                    (F1::Exp, false) => "exp",
                    (F1::Exp, true) => r"\exp",
                    (F1::Ln, false) => "ln",
                    (F1::Ln, true) => r"\ln",
                    (F1::Sin, false) => "sin",
                    (F1::Sin, true) => r"\sin",
                    (F1::Cos, false) => "cos",
                    (F1::Cos, true) => r"\cos",
                    (F1::Tan, false) => "tan",
                    (F1::Tan, true) => r"\tan",
                    (F1::Atan, false) => "atan",
                    (F1::Atan, true) => r"\arctan",
                    (F1::Neg | F1::Not, _) => unreachable!(),
                };
                (self.call(name, &[x]), P_ATOM)
            }
            Node::F2(f, x, y) => self.binary(f, x, y),
            Node::Select(c, x, y) => {
                if latex {
                    (
                        format!(
                            r"\begin{{cases}} {} & \text{{if }} {} \\ {} & \text{{otherwise}} \end{{cases}}",
                            self.expr(x, P_SELECT),
                            self.expr(c, P_SELECT),
                            self.expr(y, P_SELECT)
                        ),
                        P_ATOM,
                    )
                } else {
                    (
                        format!(
                            "if {} then {} else {}",
                            self.expr(c, P_OR),
                            self.expr(x, P_OR),
                            self.expr(y, P_SELECT)
                        ),
                        P_SELECT,
                    )
                }
            }
            Node::Table(t, x) => (self.call(&self.table_name(t, false), &[x]), P_ATOM),
            Node::TableSlope(t, x) => (self.call(&self.table_name(t, true), &[x]), P_ATOM),
        }
    }

    fn table_name(&self, t: u32, slope: bool) -> String {
        let base = match self.sys.arena.tables.get(t as usize) {
            Some(tab) => tab.name.clone(),
            None => format!("table{t}"),
        };
        let mark = if slope { "'" } else { "" };
        match self.style {
            Style::Text => format!("{base}{mark}"),
            Style::Latex => format!("{}{mark}", latex_name(&base)),
        }
    }

    fn call(&self, name: &str, args: &[ExprId]) -> String {
        let args: Vec<String> = args.iter().map(|&x| self.expr(x, P_SELECT)).collect();
        match self.style {
            Style::Text => format!("{name}({})", args.join(", ")),
            Style::Latex => format!(r"{name}\left({}\right)", args.join(", ")),
        }
    }

    fn binary(&self, f: F2, x: ExprId, y: ExprId) -> (String, u8) {
        let latex = self.style == Style::Latex;
        let infix = |op: &str, p: u8, lp: u8, rp: u8| {
            (format!("{} {op} {}", self.expr(x, lp), self.expr(y, rp)), p)
        };
        match f {
            // x + (-a * b) reads x - a * b; x - (-a * b) reads x + a * b;
            // x + (-a - b), a sum that starts with a negative term, reads
            // x - a - b (a sum to the right of `+` is written without
            // parentheses anyway)
            F2::Add | F2::Sub => {
                let (ys, yp) = self.expr_prec(y, true);
                let flip = ys.starts_with('-') && (yp >= P_NEG || (yp == P_ADD && f == F2::Add));
                let op = match (f == F2::Add, flip) {
                    (true, false) | (false, true) => "+",
                    _ => "-",
                };
                let rhs = if flip {
                    ys[1..].to_string()
                } else if f == F2::Sub {
                    self.expr(y, P_MUL)
                } else {
                    self.expr(y, P_ADD)
                };
                (format!("{} {op} {rhs}", self.expr(x, P_ADD)), P_ADD)
            }
            // a leading minus reads fine: (-a) * b = -(a * b)
            F2::Mul => {
                // x * (1 / b), the DAG's form of x / b for a parameter-only b, reads x / b
                let recip = |e: ExprId| -> Option<ExprId> {
                    if self.is_temp[e.idx()] && self.var[e.idx()].is_some() {
                        return None;
                    }
                    match self.sys.arena.node(e) {
                        Node::F2(F2::Div, one, d) if self.sys.arena.as_const(one) == Some(1.0) => {
                            Some(d)
                        }
                        _ => None,
                    }
                };
                match (recip(x), recip(y)) {
                    (None, Some(d)) => return self.binary(F2::Div, x, d),
                    (Some(d), None) => return self.binary(F2::Div, y, d),
                    _ => {}
                }
                // constants first, then parameters: `2 * k * x` (exact: a * b = b * a)
                let rank = |e: ExprId| match self.sys.arena.node(e) {
                    Node::Const(_) => 0,
                    Node::Sym(Sym::Param(_)) => 1,
                    _ => 2,
                };
                let (x, y) = if rank(y) < rank(x) { (y, x) } else { (x, y) };
                let op = if latex { r"\cdot" } else { "*" };
                (
                    format!("{} {op} {}", self.expr(x, P_NEG), self.expr(y, P_MUL)),
                    P_MUL,
                )
            }
            F2::Div if latex => (
                format!(
                    r"\frac{{{}}}{{{}}}",
                    self.expr(x, P_SELECT),
                    self.expr(y, P_SELECT)
                ),
                P_ATOM,
            ),
            F2::Div => infix("/", P_MUL, P_NEG, P_POW),
            F2::Pow if latex => (
                format!("{}^{{{}}}", self.expr(x, P_ATOM), self.expr(y, P_SELECT)),
                P_POW,
            ),
            F2::Pow => (
                format!("{}^{}", self.expr(x, P_ATOM), self.expr(y, P_POW)),
                P_POW,
            ),
            F2::Min => (
                self.call(if latex { r"\min" } else { "min" }, &[x, y]),
                P_ATOM,
            ),
            F2::Max => (
                self.call(if latex { r"\max" } else { "max" }, &[x, y]),
                P_ATOM,
            ),
            F2::Atan2 => (
                self.call(
                    if latex {
                        r"\operatorname{atan2}"
                    } else {
                        "atan2"
                    },
                    &[x, y],
                ),
                P_ATOM,
            ),
            F2::Lt => infix("<", P_CMP, P_ADD, P_ADD),
            F2::Le => infix(if latex { r"\le" } else { "<=" }, P_CMP, P_ADD, P_ADD),
            F2::Eq => infix(if latex { "=" } else { "==" }, P_CMP, P_ADD, P_ADD),
            F2::Ne => infix(if latex { r"\ne" } else { "!=" }, P_CMP, P_ADD, P_ADD),
            F2::And => infix(if latex { r"\land" } else { "and" }, P_AND, P_AND, P_CMP),
            F2::Or => infix(if latex { r"\lor" } else { "or" }, P_OR, P_OR, P_AND),
        }
    }

    // ---- assignments ---------------------------------------------------

    /// Emit the assignments the roots need that are not emitted yet, in
    /// topological order.
    fn emit_needed(&mut self, roots: &[ExprId], out: &mut Vec<(String, String)>) {
        let a = &self.sys.arena;
        let mut seen = vec![false; a.len()];
        let mut stack: Vec<ExprId> = roots.to_vec();
        let mut list = Vec::new();
        while let Some(n) = stack.pop() {
            if seen[n.idx()] || self.emitted[n.idx()] {
                continue;
            }
            seen[n.idx()] = true;
            if self.is_temp[n.idx()] {
                list.push(n);
            }
            stack.extend(a.children(n));
        }
        list.sort_unstable();
        for n in list {
            let i = n.idx();
            self.emitted[i] = true;
            if self.var[i].is_none() {
                self.var[i] = Some(format!("t{}", self.next_temp));
                self.next_temp += 1;
            }
            out.push((self.var_name(i), self.rhs(n)));
        }
    }

    fn document(mut self) -> String {
        match self.style {
            Style::Text => self.text(),
            Style::Latex => self.latex(),
        }
    }

    fn text(&mut self) -> String {
        let sys = self.sys;
        let mut s = String::new();
        let _ = writeln!(s, "model {}", sys.name);
        let _ = writeln!(s, "\nSTATES");
        for (i, st) in sys.states.iter().enumerate() {
            let _ = writeln!(s, "  [{i}] {}(0) = {}", st.name, self.expr(st.init, 0));
        }
        if !sys.params.is_empty() {
            let _ = writeln!(s, "\nPARAMETERS");
            for p in &sys.params {
                let _ = write!(s, "  {} = {}", p.name, shown_value(p));
                if p.derived {
                    s.push_str("  (derived)");
                }
                s.push('\n');
            }
        }
        if let Some(d) = &sys.derivative {
            let _ = writeln!(s, "\nDERIVATIVE CAUSALITY");
            let els: Vec<String> = d
                .elements
                .iter()
                .enumerate()
                .map(|(i, n)| {
                    d.element_names
                        .get(i)
                        .cloned()
                        .unwrap_or_else(|| format!("node #{}", n.0))
                })
                .collect();
            let _ = writeln!(s, "  elements in derivative causality: {}", els.join(", "));
            let _ = writeln!(s, "  coupled states: {}", d.coupled_states.join(", "));
            let k = d.coupled_states.len();
            if !d.symbolic {
                let _ = writeln!(
                    s,
                    "  d/dt [{}] solved numerically at each evaluation, as the last algebraic loop below",
                    d.coupled_states.join(", ")
                );
                return self.text_loops(s);
            }
            let _ = writeln!(
                s,
                "  M * d/dt [{}] = b, solved symbolically, with",
                d.coupled_states.join(", ")
            );
            for (idx, &m) in d.matrix.iter().enumerate() {
                let (r, c) = (idx / k.max(1), idx % k.max(1));
                let _ = writeln!(s, "    M[{r},{c}] = {}", self.plain(m));
            }
            for (r, &b) in d.rhs.iter().enumerate() {
                let _ = writeln!(s, "    b[{r}] = {}", self.plain(b));
            }
        }
        self.text_loops(s)
    }

    /// The loops and the rest of the text report (`s` holds what comes
    /// before the loops): each Newton block in the order solved, a coupled
    /// one with all its residuals.
    fn text_loops(&mut self, mut s: String) -> String {
        let sys = self.sys;
        let order = sys.blocks();
        if !order.is_empty() {
            let _ = writeln!(
                s,
                "\nALGEBRAIC LOOPS (solved by Newton's method at each evaluation)"
            );
        }
        let mut k = 0;
        for &b in &order {
            match b {
                BlockRef::Scalar(i) => {
                    let _ = writeln!(s, "  z{k}: {}", sys.newton[i].name);
                    k += 1;
                }
                BlockRef::Coupled(c) => {
                    let blk = &sys.coupled[c];
                    let m = blk.unknowns.len();
                    let _ = writeln!(
                        s,
                        "  z{k}..z{} (coupled, {m} unknowns solved together, dense LU of dR/dz):",
                        k + m - 1
                    );
                    for name in &blk.names {
                        let _ = writeln!(s, "    z{k}: {name}");
                        k += 1;
                    }
                }
            }
        }
        let mut assigns = Vec::new();
        let mut lines: Vec<String> = Vec::new();
        let mut k = 0;
        for &b in &order {
            match b {
                BlockRef::Scalar(i) => {
                    let b = &sys.newton[i];
                    self.emit_needed(&[b.guess, b.residual], &mut assigns);
                    lines.extend(assigns.drain(..).map(|(l, r)| format!("  {l} = {r}")));
                    let mut line = format!(
                        "  solve for z{k} ({}): 0 = {}",
                        b.name,
                        self.expr(b.residual, 0)
                    );
                    if sys.arena.as_const(b.guess) != Some(0.0) {
                        let _ = write!(line, "  (initial guess {})", self.expr(b.guess, 0));
                    }
                    lines.push(line);
                    k += 1;
                }
                BlockRef::Coupled(c) => {
                    let blk = &sys.coupled[c];
                    let m = blk.unknowns.len();
                    let roots: Vec<ExprId> =
                        blk.guesses.iter().chain(&blk.residuals).copied().collect();
                    self.emit_needed(&roots, &mut assigns);
                    lines.extend(assigns.drain(..).map(|(l, r)| format!("  {l} = {r}")));
                    let zs: Vec<String> = (k..k + m).map(|i| format!("z{i}")).collect();
                    lines.push(format!("  solve for {} together:", zs.join(", ")));
                    for (i, &r) in blk.residuals.iter().enumerate() {
                        let mut line = format!("    0 = {}", self.expr(r, 0));
                        let g = blk.guesses[i];
                        if sys.arena.as_const(g) != Some(0.0) {
                            let _ = write!(line, "  (initial guess {})", self.expr(g, 0));
                        }
                        lines.push(line);
                    }
                    k += m;
                }
            }
        }
        self.finish_text(s, lines, assigns)
    }

    /// An expression printed without reference to temporaries (for the
    /// derivative-causality report, printed before any assignment).
    /// The end of the text report: the assignments after `lines` (the
    /// loops' and those already collected in `assigns`), the derivatives
    /// and the outputs.
    fn finish_text(
        &mut self,
        mut s: String,
        mut lines: Vec<String>,
        mut assigns: Vec<(String, String)>,
    ) -> String {
        let sys = self.sys;
        let mut tail: Vec<ExprId> = sys.derivs.clone();
        tail.extend(sys.outputs.iter().map(|o| o.expr));
        self.emit_needed(&tail, &mut assigns);
        lines.extend(assigns.drain(..).map(|(l, r)| format!("  {l} = {r}")));
        if !lines.is_empty() {
            let _ = writeln!(s, "\nASSIGNMENTS");
            for l in lines {
                let _ = writeln!(s, "{l}");
            }
        }
        let _ = writeln!(s, "\nDERIVATIVES");
        for (st, &d) in sys.states.iter().zip(&sys.derivs) {
            let _ = writeln!(s, "  d/dt {} = {}", st.name, self.expr(d, 0));
        }
        if !sys.outputs.is_empty() {
            let _ = writeln!(s, "\nOUTPUTS");
            for o in &sys.outputs {
                let _ = writeln!(s, "  {} = {}", o.name, self.expr(o.expr, 0));
            }
        }
        s
    }

    fn plain(&self, id: ExprId) -> String {
        let p = Printer {
            sys: self.sys,
            style: self.style,
            var: vec![None; self.var.len()],
            is_temp: vec![false; self.is_temp.len()],
            emitted: Vec::new(),
            next_temp: 1,
            unknowns: self.unknowns.clone(),
        };
        p.expr(id, 0)
    }

    fn latex(&mut self) -> String {
        let sys = self.sys;
        let mut s = String::new();
        let _ = writeln!(s, "% equations of model {}", sys.name);
        for p in &sys.params {
            let _ = write!(s, "% parameter {} = {}", p.name, shown_value(p));
            if p.derived {
                s.push_str(" (derived)");
            }
            s.push('\n');
        }
        let names = sys.blocks().into_iter().flat_map(|b| match b {
            BlockRef::Scalar(i) => vec![sys.newton[i].name.clone()],
            BlockRef::Coupled(c) => sys.coupled[c]
                .names
                .iter()
                .map(|n| format!("{n} (coupled loop {c})"))
                .collect(),
        });
        for (k, name) in names.enumerate() {
            let _ = writeln!(s, "% z_{k}: {name}");
        }
        let mut rows: Vec<String> = Vec::new();
        for st in &sys.states {
            rows.push(format!(
                "{}(0) &= {}",
                latex_state(&st.name, &st.kind, false),
                self.expr(st.init, 0)
            ));
        }
        if let Some(d) = sys.derivative.as_ref().filter(|d| d.symbolic) {
            let k = d.coupled_states.len().max(1);
            for (idx, &m) in d.matrix.iter().enumerate() {
                rows.push(format!(
                    "M_{{{},{}}} &= {}",
                    idx / k,
                    idx % k,
                    self.plain(m)
                ));
            }
            for (r, &b) in d.rhs.iter().enumerate() {
                rows.push(format!("b_{{{r}}} &= {}", self.plain(b)));
            }
        }
        let mut assigns = Vec::new();
        let mut k = 0;
        for blk in sys.blocks() {
            let (res, guesses): (Vec<ExprId>, Vec<ExprId>) = match blk {
                BlockRef::Scalar(i) => (vec![sys.newton[i].residual], vec![sys.newton[i].guess]),
                BlockRef::Coupled(c) => (
                    sys.coupled[c].residuals.clone(),
                    sys.coupled[c].guesses.clone(),
                ),
            };
            let roots: Vec<ExprId> = guesses.iter().chain(&res).copied().collect();
            self.emit_needed(&roots, &mut assigns);
            rows.extend(assigns.drain(..).map(|(l, r)| format!("{l} &= {r}")));
            if res.len() == 1 {
                rows.push(format!(
                    r"0 &= {} && \text{{solve for }} z_{{{k}}}",
                    self.expr(res[0], 0)
                ));
            } else {
                let zs: Vec<String> = (k..k + res.len()).map(|i| format!("z_{{{i}}}")).collect();
                for &r in &res {
                    rows.push(format!(
                        r"0 &= {} && \text{{solve for }} {} \text{{ together}}",
                        self.expr(r, 0),
                        zs.join(", ")
                    ));
                }
            }
            k += res.len();
        }
        let mut tail: Vec<ExprId> = sys.derivs.clone();
        tail.extend(sys.outputs.iter().map(|o| o.expr));
        self.emit_needed(&tail, &mut assigns);
        rows.extend(assigns.drain(..).map(|(l, r)| format!("{l} &= {r}")));
        for (st, &d) in sys.states.iter().zip(&sys.derivs) {
            rows.push(format!(
                "{} &= {}",
                latex_state(&st.name, &st.kind, true),
                self.expr(d, 0)
            ));
        }
        for o in &sys.outputs {
            rows.push(format!(
                "{} &= {}",
                latex_name(&o.name),
                self.expr(o.expr, 0)
            ));
        }
        s.push_str("\\begin{align*}\n");
        let n = rows.len();
        for (i, r) in rows.into_iter().enumerate() {
            s.push_str("  ");
            s.push_str(&r);
            if i + 1 < n {
                s.push_str(r" \\");
            }
            s.push('\n');
        }
        s.push_str("\\end{align*}\n");
        s
    }
}

/// `q_{\mathrm{base}}` for a displacement named `base.q`, `p_{...}` for a
/// momentum, `x_{\mathrm{name}}` otherwise; dotted for a derivative.
fn latex_state(name: &str, kind: &StateKind, dot: bool) -> String {
    let (sym, base) = match kind {
        StateKind::Displacement(_) => ("q", name.strip_suffix(".q").unwrap_or(name)),
        StateKind::Momentum(_) => ("p", name.strip_suffix(".p").unwrap_or(name)),
        _ => ("x", name),
    };
    let sym = if dot {
        format!(r"\dot{{{sym}}}")
    } else {
        sym.to_string()
    };
    format!("{sym}_{{{}}}", latex_name(base))
}
