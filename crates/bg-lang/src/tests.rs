use super::*;
use std::path::Path;

fn root() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn load(rel: &str) -> (FlatModel, Vec<Diagnostic>) {
    let p = root().join(rel);
    match load_file(&p) {
        Ok(x) => x,
        Err((src, d)) => panic!("{rel} failed:\n{}", diag::render(&src, &d)),
    }
}

fn all_model_files() -> Vec<std::path::PathBuf> {
    let mut v = Vec::new();
    for d in ["models", "models/scenarios"] {
        if let Ok(rd) = std::fs::read_dir(root().join(d)) {
            for e in rd.flatten() {
                let p = e.path();
                if p.extension().is_some_and(|x| x == "bg") {
                    v.push(p);
                }
            }
        }
    }
    v.sort();
    v
}

fn count(m: &FlatModel, k: ir::NodeKind) -> usize {
    m.nodes.iter().filter(|n| n.kind == k).count()
}

#[test]
fn every_model_checks() {
    let files = all_model_files();
    assert!(files.len() >= 13);
    for f in files {
        match check_file(&f) {
            Ok(s) => {
                assert!(s.elements > 0, "{}", f.display());
                for w in &s.warnings {
                    // The only known warning: cylinder.bg's `TF A2 = A` (see report).
                    assert_eq!(
                        w.code,
                        "W0001",
                        "{}: {}",
                        f.display(),
                        diag::render(&s.sources, &s.warnings)
                    );
                }
            }
            Err((src, d)) => panic!("{} failed:\n{}", f.display(), diag::render(&src, &d)),
        }
    }
}

#[test]
fn library_vs_model() {
    let s = check_file(&root().join("models/servo_valve.bg")).unwrap_or_else(|_| panic!());
    assert_eq!(s.kind, "library");
    assert_eq!(s.components, 1);
    assert_eq!(s.elements, 6);
    assert_eq!(s.junctions, 8);
    assert_eq!(s.bonds, 14);
    assert_eq!(s.states_hint, 1);
    let s = check_file(&root().join("models/scenarios/h1.bg")).unwrap_or_else(|_| panic!());
    assert_eq!(s.kind, "model");
    assert_eq!(s.components, 5);
    // 2 valves (xv) + 2 cylinders (c1, c2, mass)
    assert_eq!(s.states_hint, 2 + 6);
    assert!(load_file(&root().join("models/servo_valve.bg")).is_err());
}

#[test]
fn h1_flattening() {
    let (m, _) = load("models/scenarios/h1.bg");
    assert_eq!(m.name, "h1");
    assert_eq!(m.nodes.len(), 47);
    assert_eq!(m.bonds.len(), 50);
    assert_eq!(count(&m, ir::NodeKind::MR), 8);
    assert_eq!(count(&m, ir::NodeKind::TF), 5);
    assert_eq!(m.outputs.len(), 8);
    assert_eq!(m.sim.t_end, Some(0.3));
    assert_eq!(m.sim.solver.as_deref(), Some("rodas"));
    let pa = m.find_node("rig.valve_T.PA").unwrap();
    assert_eq!(m.node_instance(pa), "rig.valve_T");
    assert_eq!(m.node(pa).domain, Some(ir::Domain::Hydraulic));
    assert_eq!(m.node(pa).doc.as_deref(), Some("throttle P -> A"));
    let a = m.find_param("rig.load.A").unwrap();
    assert_eq!(m.param(a).value, 1.0e-3);
    assert_eq!(m.param(a).unit, "m^2");
    let f = m.find_param("f_load").unwrap();
    assert_eq!(m.param(f).dim, units::dim(0, 0, -1, 0));
    let xv = m.find_signal("rig.valve_T.xv").unwrap();
    assert!(matches!(m.signal(xv).kind, ir::SignalKind::State { .. }));
    let u = m.find_signal("rig.valve_T.u").unwrap();
    assert!(matches!(m.signal(u).kind, ir::SignalKind::Algebraic(_)));
    let ps = m.find_param("rig.valve_T.p_s").unwrap();
    assert_eq!(m.param(ps).doc.as_deref(), Some("supply pressure"));
    // chambers start at p_s / 2 via init e
    let c1 = m.find_node("rig.act.c1").unwrap();
    assert!(matches!(
        m.node(c1).init.as_deref(),
        Some((ir::PortVar::E, _))
    ));
    let rod = m.find_node("rig.act.v").unwrap();
    assert_eq!(m.node(rod).domain, Some(ir::Domain::Translational));
    // every TF has one bond in and one out
    for (i, n) in m.nodes.iter().enumerate() {
        if n.kind.is_two_port() {
            let id = ir::NodeId::from(i);
            assert_eq!(m.bonds.iter().filter(|b| b.to == id).count(), 1);
            assert_eq!(m.bonds.iter().filter(|b| b.from == id).count(), 1);
        }
    }
    // The orifice function is inlined: no user calls remain and the law reads e.
    let law = &m.node(pa).law;
    let ir::Law::Explicit { var, expr } = law else {
        panic!("{law:?}")
    };
    assert_eq!(*var, ir::PortVar::F);
    let mut reads_e = false;
    expr.walk(&mut |x| {
        if let ir::Expr::NodeVar(n, ir::PortVar::E) = x {
            reads_e |= *n == pa;
        }
    });
    assert!(reads_e);
}

#[test]
fn p1_flattening() {
    let (m, _) = load("models/scenarios/p1.bg");
    assert_eq!(m.nodes.len(), 37);
    assert_eq!(m.bonds.len(), 38);
    assert_eq!(count(&m, ir::NodeKind::MR), 4);
    assert_eq!(count(&m, ir::NodeKind::MTF), 3);
    assert_eq!(count(&m, ir::NodeKind::I), 4);
    assert_eq!(count(&m, ir::NodeKind::C), 3);
    // 1 + 1 + valve 8 + cylinder 11 + pendulum 6 + joint 2
    assert_eq!(m.params.len(), 29);
    let step = m.find_param("phi_step").unwrap();
    assert!((m.param(step).value - 3.0_f64.to_radians()).abs() < 1e-15);
    assert_eq!(m.param(step).unit, "deg");
    // the joint's port is bonded to the pendulum's rotation junction
    let rot = m.find_node("rig.nozzle.rot").unwrap();
    let w = m.find_node("joint.w").unwrap();
    assert!(m.bonds.iter().any(|b| b.from == rot && b.to == w));
    assert_eq!(m.node(w).domain, Some(ir::Domain::Rotational));
    let phi = m.find_signal("rig.nozzle.phi").unwrap();
    assert!(m.signal(phi).dim == Some(ir::Dim::ONE));
}

#[test]
fn servo_valve_has_four_mr() {
    let files = [root().join("models/servo_valve.bg")];
    let l = load::load(&files[0], None, None);
    let comps = elab::Elab::root_components(&l.files);
    let out = elab::Elab::new(&l.files, true).run_component(comps[0]);
    assert!(out.diags.iter().all(|d| !d.is_error()), "{:?}", out.diags);
    assert_eq!(count(&out.model, ir::NodeKind::MR), 4);
    assert_eq!(count(&out.model, ir::NodeKind::Se), 2);
}

#[test]
fn set_param_recomputes() {
    let text = "param a = 2 [m]\nparam b = 3 * a\nparam c = b + a\nSe s = c\n0 j\ns -> j\n";
    let (mut m, _) =
        load_str("t.bg", text, None).unwrap_or_else(|(s, d)| panic!("{}", diag::render(&s, &d)));
    let c = m.find_param("c").unwrap();
    assert_eq!(m.param(c).value, 8.0);
    set_param(&mut m, "a", 1.0).unwrap();
    assert_eq!(m.param(c).value, 4.0);
    set_param(&mut m, "b", 10.0).unwrap();
    assert_eq!(m.param(c).value, 11.0);
    assert!(m.param(m.find_param("b").unwrap()).expr.is_none());
    let e = set_param(&mut m, "aa", 1.0).unwrap_err();
    assert!(e.contains("did you mean `a`"), "{e}");
    let ir::Law::Param(x) = &m.node(m.find_node("s").unwrap()).law else {
        panic!()
    };
    assert_eq!(eval_const(&m, x), Some(11.0));
    assert_eq!(eval_const(&m, &ir::Expr::Time), None);
}

#[test]
fn units_convert() {
    let text = "param a = 5 [mm]\nparam p = 2 [bar]\nparam r = 850 [kg/m^3]\nparam v = sqrt(2 * p / r)\nparam q = 90 [deg]\nSe s = p\n0 j\ns -> j\n";
    let (m, _) =
        load_str("u.bg", text, None).unwrap_or_else(|(s, d)| panic!("{}", diag::render(&s, &d)));
    assert!((m.params[0].value - 5e-3).abs() < 1e-18);
    assert_eq!(m.params[1].value, 2e5);
    assert_eq!(m.params[3].dim, units::dim(1, 0, -1, 0));
    assert!(m.params[3].expr.is_some());
    assert!((m.params[4].value - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
}

#[test]
fn tables_and_sensors() {
    let text = "table F = [(0, 0), (1, 10), (2, 5)]\nsignal u = table(F, t)\nMSe s = u\n1 j\nR r = 2\ns -> j\nj -> r\noutput v = f(j)\noutput er = e(r)\n";
    let (m, _) =
        load_str("t.bg", text, None).unwrap_or_else(|(s, d)| panic!("{}", diag::render(&s, &d)));
    assert_eq!(m.tables[0].xs, vec![0.0, 1.0, 2.0]);
    assert_eq!(m.outputs.len(), 2);
    assert!(matches!(
        m.outputs[0].expr,
        ir::Expr::NodeVar(_, ir::PortVar::F)
    ));
}

#[test]
fn parse_errors_recover() {
    let text = "param a = \nparam b = 2\nparam c 3\nsignal d = b +* 2\nparam e = 1\n";
    let (f, d) = parser::parse_file(text, 0);
    assert_eq!(d.len(), 3, "{d:?}");
    let names: Vec<String> = f
        .stmts
        .iter()
        .filter_map(|s| match &s.kind {
            ast::StmtKind::Param { name, .. } => Some(name.name.to_string()),
            _ => None,
        })
        .collect();
    assert_eq!(names, ["b", "e"]);
}

#[test]
fn parse_precedence() {
    let (f, d) = parser::parse_file("signal s = -a^2 + b * c - d / e\n", 0);
    assert!(d.is_empty());
    let ast::StmtKind::Signal { value, .. } = &f.stmts[0].kind else {
        panic!()
    };
    // ((-(a^2)) + (b*c)) - (d/e)
    let ast::ExprKind::Bin(ir::BinOp::Sub, l, _) = &value.kind else {
        panic!("{value:?}")
    };
    let ast::ExprKind::Bin(ir::BinOp::Add, ll, _) = &l.kind else {
        panic!()
    };
    assert!(matches!(ll.kind, ast::ExprKind::Unary(ast::UnOp::Neg, _)));
}

#[test]
fn doc_comments() {
    let text = "/// leading\nparam a = 1 /// trailing\nparam b = 2 // plain\n";
    let (f, _) = parser::parse_file(text, 0);
    assert_eq!(f.stmts[0].doc.as_deref(), Some("leading\ntrailing"));
    assert_eq!(f.stmts[1].doc, None);
}

#[test]
fn never_panics_on_garbage() {
    let long_plus = format!("param x = {}1\n", "1 + ".repeat(400));
    let deep = format!("param x = {}1{}\n", "(".repeat(5000), ")".repeat(5000));
    let pow = format!("param x = {}2\n", "2^".repeat(2000));
    let cases = [
        "",
        "}",
        "{",
        "component",
        "component X {",
        "param",
        "\"",
        "C c {",
        "a -> -> b",
        "0",
        "1 a,",
        "param x = 1e999",
        "sim {",
        "table T = [(1, 2), (0, 1)]\n",
        "fn f(x) = f(x)\nparam a = f(1)\n",
        "\u{0}\u{0}",
        "param ü = 1",
        "[[[[",
        "a.b.c.d -> e",
        long_plus.as_str(),
        deep.as_str(),
        pow.as_str(),
    ];
    for c in cases {
        let _ = load_str("g.bg", c, None);
        let _ = format_source(c);
    }
}

fn strip(m: &FlatModel) -> FlatModel {
    let mut m = m.clone();
    let z = ir::Span::default();
    m.sources = ir::SourceMap::default();
    let spans = (m.params.iter_mut().map(|p| &mut p.span))
        .chain(m.nodes.iter_mut().map(|n| &mut n.span))
        .chain(m.bonds.iter_mut().map(|b| &mut b.span))
        .chain(m.signals.iter_mut().map(|s| &mut s.span))
        .chain(m.tables.iter_mut().map(|t| &mut t.span))
        .chain(m.outputs.iter_mut().map(|o| &mut o.span));
    for span in spans {
        *span = z;
    }
    m
}

#[test]
fn fmt_idempotent_and_equivalent() {
    let tmp = std::env::temp_dir().join(format!("bgfmt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(tmp.join("scenarios")).unwrap();
    for f in all_model_files() {
        let text = std::fs::read_to_string(&f).unwrap();
        let once = format_source(&text).unwrap_or_else(|d| panic!("{}: {d:?}", f.display()));
        let twice = format_source(&once).unwrap();
        assert_eq!(once, twice, "fmt not idempotent on {}", f.display());
        let comments = |s: &str| {
            s.lines()
                .filter_map(|l| l.find("//").map(|i| l[i..].trim_end().to_string()))
                .collect::<Vec<_>>()
        };
        assert_eq!(
            comments(&text),
            comments(&once),
            "comments changed in {}",
            f.display()
        );
        let rel = f.strip_prefix(root().join("models")).unwrap();
        std::fs::write(tmp.join(rel), &once).unwrap();
    }
    for f in all_model_files() {
        let rel = f.strip_prefix(root().join("models")).unwrap();
        let a = check_file(&f).map(|s| (s.elements, s.bonds)).ok();
        let b = check_file(&tmp.join(rel))
            .map(|s| (s.elements, s.bonds))
            .ok();
        assert_eq!(a, b, "{}", f.display());
        if let (Ok((ma, _)), Ok((mb, _))) = (load_file(&f), load_file(&tmp.join(rel))) {
            let (mut sa, mut sb) = (strip(&ma), strip(&mb));
            sa.name.clear();
            sb.name.clear();
            assert!(sa == sb, "{} elaborates differently after fmt", f.display());
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn fmt_canonical_spacing() {
    let text = "component X{\nparam a=1[m]   /// doc\n  param bb = -a*2^3 // c\nport p:hydraulic=j\n0 j\nC c=a/(1+a){init e=0}\nj->c\n}\n\n\n\nX x\n";
    let out = format_source(text).unwrap();
    let want = "component X {\n    param a = 1 [m]      /// doc\n    param bb = -a * 2^3  // c\n    port p: hydraulic = j\n    0 j\n    C c = a / (1 + a) { init e = 0 }\n    j -> c\n}\n\nX x\n";
    assert_eq!(out, want, "\n{out}");
}

// The corpus of broken models (tests/diagnostics) is driven by the root
// package's `tests/diagnostics.rs`, which also runs causality and derivation.

/// The hand-written fast path of the parser gives exactly what pest gives
/// (statements, spans, docs and diagnostics), on the repository's models,
/// the test corpora and lines chosen to sit on its edges.
#[test]
fn fast_path_matches_pest() {
    fn walk(dir: &std::path::Path, out: &mut Vec<String>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        let mut paths: Vec<_> = rd.flatten().map(|e| e.path()).collect();
        paths.sort();
        for p in paths {
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "bg") {
                out.push(std::fs::read_to_string(&p).unwrap());
            }
        }
    }
    let mut texts: Vec<String> = Vec::new();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for dir in ["models", "tests", "examples", "fuzz"] {
        walk(&root.join(dir), &mut texts);
    }
    assert!(texts.len() > 20, "only {} model files found", texts.len());
    let edges = [
        "1 v0 ",
        "a -> b",
        "x -> y -> z ",
        "I m = 3 \nR r \t\nC c = a * b\t\r\nv -> m \nv -> m ->| k\t\na -> b -> c -> d \n",
        "0 n0\n1 v0\n0 n1, n2\n1 a.b\n1 if\n0 0x\n0\n1 v0 // c\n1 v0;\n0 n0 x\n",
        "I m0 = 3\nR b0 = b\nC k0 = 1 / k\nC k1 = 1/k\nR r = a + b * c - d / e\nR r = a - b - c\n",
        "I m = 3 [kg]\nI m = 1e3\nI m = 1.5\nI m = 1.\nI m = .5\nI m = -1\nI m = a.b\nI m = f(x)\nI m = f (x)\n",
        "R r = a ^ 2\nR r = a -> b\nR r = a == b\nR r = a - -b\nR r = a // c\nR r = a /// d\nR r\nR r { e = 2 * f }\n",
        "C c = 9999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999\n",
        "a -> b\na.b -> c.d ->| e |-> f\na->b\na -> b -> \na -> param\nC -> x\nC.x -> y\nFoo bar\nFoo bar(k = 2)\na - > b\n",
        "Se F = F0\nMSe s = u\nTF t = 2\nMGY g = r\nSf\nSe 2\n0 n0\t\n1\tv0 \r\n",
        "/// doc\n1 v0\n/// two\n/// lines\nv0 -> m0\nv0 -> m0 /// trail\n",
        "component K {\n  port p: mech = j\n  1 j\n  I m = 1\n  j -> m\n}\nK k1\nk1.p -> x\n",
        "1 é\nI mé = 1\nR r = (a + b)\nR r = a +\nR r = a + \n1 v0\n",
        "param and = 1\n1 not\nI m = or\nI m = x and y\nder -> x\ntable -> x\n",
    ];
    texts.extend(edges.iter().map(|s| s.to_string()));
    let mut chain =
        String::from("param F0 = 1 [N]\nparam b = 0.5 [N*s/m]\nparam k = 1000 [N/m]\nSe F = F0\n");
    for i in 0..50 {
        chain += &format!(
            "1 v{i}\n0 n{i}\nI m{i} = {}\nR b{i} = b\nC k{i} = 1 / k\n",
            1 + i % 7
        );
        let parent = if i == 0 {
            "F".to_string()
        } else {
            format!("n{}", i - 1)
        };
        chain += &format!("{parent} -> v{i}\nv{i} -> m{i}\nv{i} -> b{i}\nv{i} -> n{i} -> k{i}\n");
    }
    texts.push(chain);
    for t in &texts {
        assert_fast_path_agrees(t, t);
    }
}

/// The fast path and pest give the same statements and diagnostics on
/// `t` (shown as `shown` when they do not).
fn assert_fast_path_agrees(t: &str, shown: &str) {
    let fast = parser::parse_file_with(t, 0, true);
    let slow = parser::parse_file_with(t, 0, false);
    assert_eq!(fast.0, slow.0, "statements differ on:\n{shown}");
    assert_eq!(
        format!("{:?}", fast.1),
        format!("{:?}", slow.1),
        "diagnostics differ on:\n{shown}"
    );
}

/// The fast path against pest on 4,000 random single-character mutations of
/// lines the fast path takes (junctions, simple elements, bonds): whichever
/// parser ends up reading the line, the result must be pest's.
#[test]
fn fast_path_matches_pest_on_mutations() {
    let base = "param k = 1000 [N/m]\nSe F = F0\n1 v0\n0 n0\nI m0 = 3\nR b0 = b * 2\n\
                C k0 = 1 / k\nF -> v0\nv0 -> m0\nv0 -> n0 -> k0\nv0 -> b0\n";
    let alphabet: Vec<char> = " \t\r-<>|=./*+()[]{}#,;:01eaé_\"\\^".chars().collect();
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = move |n: usize| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % n as u64) as usize
    };
    let chars: Vec<char> = base.chars().collect();
    for _ in 0..4000 {
        let mut c = chars.clone();
        for _ in 0..1 + next(3) {
            let at = next(c.len());
            match next(3) {
                0 => {
                    c.remove(at);
                }
                1 => c.insert(at, alphabet[next(alphabet.len())]),
                _ => c[at] = alphabet[next(alphabet.len())],
            }
        }
        let t: String = c.into_iter().collect();
        assert_fast_path_agrees(&t, &format!("{t:?}"));
    }
}

/// `ast::Name` hashes and compares as the `str` it holds (inline or on the
/// heap), so `Borrow<str>` lookups find it; `Parts` and `List` read as the
/// slice of their items, however they hold them.
#[test]
fn name_parts_and_list_read_as_str_and_slices() {
    use std::hash::{BuildHasher, Hash};
    fn h<T: Hash + ?Sized, B: BuildHasher>(b: &B, x: &T) -> u64 {
        b.hash_one(x)
    }
    let long = "a_rather_long_identifier_name_of_41_bytes";
    for s in ["", "x", "n99999", "exactly_22_bytes_long_", long, "größe"] {
        let n = ast::Name::new(s);
        assert_eq!(n.as_str(), s);
        assert_eq!(n, s);
        assert_eq!(format!("{n}"), s);
        assert_eq!(format!("{n:?}"), format!("{s:?}"));
        let std_b = std::collections::hash_map::RandomState::new();
        assert_eq!(h(&std_b, &n), h(&std_b, s));
        let fx = std::hash::BuildHasherDefault::<rustc_hash::FxHasher>::default();
        assert_eq!(h(&fx, &n), h(&fx, s));
        let mut m: std::collections::HashMap<ast::Name, u32> = Default::default();
        m.insert(n.clone(), 1);
        assert_eq!(m.get(s), Some(&1));
    }
    let id = |s: &str| ast::Ident {
        name: ast::Name::new(s),
        span: ir::Span::default(),
    };
    let mut p = ast::Parts::one(id("a"));
    assert_eq!(p.len(), 1);
    p.push(id("b"));
    p.push(id("c"));
    let names: Vec<&str> = p.iter().map(|i| i.name.as_str()).collect();
    assert_eq!(names, ["a", "b", "c"]);
    assert_eq!(p, vec![id("a"), id("b"), id("c")].into());
    let mut l: ast::List<u32> = ast::List::new();
    assert!(l.is_empty());
    for k in 0..5 {
        l.push(k);
        assert_eq!(&l[..], (0..=k).collect::<Vec<_>>().as_slice());
    }
    assert_eq!(l, (0..5).collect::<ast::List<u32>>());
}

/// Codes of the errors of a model text (empty when it loads).
fn error_codes(text: &str) -> Vec<&'static str> {
    match load_str("t.bg", text, None) {
        Ok((_, d)) => d.iter().filter(|x| x.is_error()).map(|x| x.code).collect(),
        Err((_, d)) => d.iter().filter(|x| x.is_error()).map(|x| x.code).collect(),
    }
}

/// Where no port reaches, the domain comes from the first element value of
/// known dimension: a source's unit or a parameter's; the graph's other
/// values, laws and sensors are checked against it. Plain numbers (and
/// expressions of numbers and the time) are in SI and name no domain.
#[test]
fn domains_from_element_values() {
    let base = "param m = 2 [kg]\nparam k = 100 [N/m]\nSe F = 1 [N]\n1 v\nI mass = m\nC spring = 1 / k\nF -> v\nv -> mass\nv -> spring\n";
    let (model, _) = load_str("t.bg", base, None).ok().unwrap();
    assert!(model
        .nodes
        .iter()
        .all(|n| n.domain == Some(ir::Domain::Translational)));
    // a stiffness where the compliance goes
    assert_eq!(error_codes(&base.replace("1 / k", "k")), ["E0404"]);
    // the mass alone names the domain (kg: a translational I)
    assert_eq!(
        error_codes(
            &base
                .replace("Se F = 1 [N]", "Se F = 1")
                .replace("1 / k", "k")
        ),
        ["E0404"]
    );
    // a law now checked: k q^3 is not a force
    assert_eq!(
        error_codes(&base.replace("C spring = 1 / k", "C spring { e = k * q + k * q^3 }")),
        ["E0401"]
    );
    // plain numbers everywhere: no domain, nothing to check
    let plain = "Se F = 1\n1 v\nI mass = 2\nC spring = 0.01\nF -> v\nv -> mass\nv -> spring\n";
    let (model, _) = load_str("t.bg", plain, None).ok().unwrap();
    assert!(model.nodes.iter().all(|n| n.domain.is_none()));
    // a signal of numbers and time is in the unit of where it is used; with
    // a unit it converts (0.01 kN = 10 N) and is checked
    let sig = base.replace("Se F = 1 [N]", "signal u = step(0.1, 10)\nMSe F = u");
    assert_eq!(error_codes(&sig), Vec::<&str>::new());
    let kn = sig.replace("step(0.1, 10)", "step(0.1, 0.01) [kN]");
    assert_eq!(error_codes(&kn), Vec::<&str>::new());
    assert_eq!(
        error_codes(&sig.replace("step(0.1, 10)", "step(0.1, 10) [m]")),
        ["E0404"]
    );
    // a time function of numbers is in SI (10 N), and a plain initial value too
    let timed = base
        .replace("Se F = 1 [N]", "MSe F = step(0.1, 10)")
        .replace("C spring = 1 / k", "C spring = 1 / k { init q = 0.01 }");
    assert_eq!(error_codes(&timed), Vec::<&str>::new());
    // two values naming different domains: the first sets it, the second is
    // reported against it
    assert_eq!(
        error_codes(&base.replace("param m = 2 [kg]", "param m = 2 [kg*m^2]")),
        ["E0404"]
    );
}

/// The first model of the user guide and of the language reference are
/// complete models: they load without an error (a change to the checks
/// must not turn the documents' own examples into errors).
#[test]
fn the_documents_first_models_load() {
    for doc in ["docs/guide.md", "docs/language.md"] {
        let text = std::fs::read_to_string(root().join(doc)).unwrap();
        let start = text.find("```bg\n").expect("a bg block") + 6;
        let len = text[start..].find("```").unwrap();
        let model = &text[start..start + len];
        assert_eq!(error_codes(model), Vec::<&str>::new(), "{doc}:\n{model}");
    }
}
