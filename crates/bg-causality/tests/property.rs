//! Property tests over randomly generated well-formed bond graphs
//! (a small deterministic PRNG, no dependency).

use bg_causality::builder::Builder;
use bg_causality::{assign, scap, synthetic, to_dot};
use bg_lang::ir::{FlatModel, NodeId, NodeKind::*, PortVar, Stroke};
use bg_testkit::causality::*;

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        // splitmix64
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn coin(&mut self, p: f64) -> bool {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64 <= p
    }
}

fn link(b: &mut Builder, r: &mut Rng, x: NodeId, y: NodeId, gy: bool, k: &mut usize) {
    let (x, y) = if r.coin(0.5) { (x, y) } else { (y, x) };
    let roll = r.below(10);
    if roll < 6 {
        b.bond_ids(x, y, None);
    } else {
        let kind = if gy && roll == 9 {
            if r.coin(0.5) {
                GY
            } else {
                MGY
            }
        } else if roll < 8 {
            TF
        } else {
            MTF
        };
        *k += 1;
        let t = b.linear(&format!("T{k}"), kind, 2.0);
        b.bond_ids(x, t, None);
        b.bond_ids(t, y, None);
    }
}

fn random_graph(seed: u64, gy: bool) -> FlatModel {
    let mut r = Rng(seed);
    let mut b = Builder::new(&format!("rand{seed}"));
    let nj = 1 + r.below(6);
    let js: Vec<NodeId> = (0..nj)
        .map(|i| b.junction(&format!("j{i}"), if r.coin(0.5) { Zero } else { One }))
        .collect();
    let mut k = 0;
    for i in 1..nj {
        let p = r.below(i);
        link(&mut b, &mut r, js[p], js[i], gy, &mut k);
    }
    for _ in 0..r.below(3) {
        let (x, y) = (r.below(nj), r.below(nj));
        if x != y {
            link(&mut b, &mut r, js[x], js[y], gy, &mut k);
        }
    }
    for (i, &j) in js.iter().enumerate() {
        let count = if nj == 1 { 1 + r.below(3) } else { r.below(3) };
        for e in 0..count {
            let kinds = [C, C, C, I, I, I, R, R, R, Se, Sf];
            let kind = kinds[r.below(kinds.len())];
            let name = format!("{}{i}_{e}", kind.keyword());
            let n = if kind.is_resistor() && r.coin(0.5) {
                b.explicit(
                    &name,
                    if r.coin(0.5) { R } else { MR },
                    if r.coin(0.5) { PortVar::E } else { PortVar::F },
                )
            } else {
                b.linear(&name, kind, 1.0)
            };
            if r.coin(0.5) {
                b.bond_ids(j, n, None);
            } else {
                b.bond_ids(n, j, None);
            }
        }
    }
    let mut m = b.finish();
    for bond in &mut m.bonds {
        if r.coin(0.04) {
            bond.forced = Some(if r.coin(0.5) {
                Stroke::AtTo
            } else {
                Stroke::AtFrom
            });
        }
    }
    m
}

fn run(seed: u64, gy: bool, stats: &mut [usize; 6]) {
    let m = random_graph(seed, gy);
    let a = assign(&m);
    let s = scap(&m);
    if let Ok(c) = &a {
        check(&m, c);
        let _ = to_dot(&m, Some(c));
    }
    match (&s, &a) {
        (Ok(sc), Ok(ac)) => {
            let (ds, da) = (check(&m, sc), ac.derivative_storage().count());
            assert!(da <= ds, "seed {seed}: optimal {da} > SCAP {ds}");
            stats[0] += 1;
            if da < ds {
                stats[1] += 1;
            }
        }
        (Ok(_), Err(d)) => panic!("seed {seed}: SCAP succeeded, assign failed: {d:?}"),
        (Err(d), Ok(_)) => {
            assert_eq!(d[0].code, "E0614", "seed {seed}");
            stats[2] += 1;
        }
        (Err(_), Err(_)) => stats[3] += 1,
    }
    if m.bonds.len() <= 14 {
        let best = brute_min(&m);
        stats[4] += 1;
        match (&a, best) {
            (Ok(c), Some(b)) => {
                let d = c.derivative_storage().count();
                if gy {
                    assert!(d >= b);
                    if d > b {
                        stats[5] += 1;
                    }
                } else {
                    assert_eq!(d, b, "seed {seed}: not optimal");
                }
            }
            (Err(_), None) => {}
            (Ok(_), None) => panic!("seed {seed}: assign found an assignment brute force did not"),
            (Err(d), Some(_)) => {
                if !gy {
                    panic!("seed {seed}: assign failed but an assignment exists: {d:?}")
                }
                stats[5] += 1;
            }
        }
    }
}

#[test]
fn random_graphs_without_gyrators_are_optimal() {
    let mut stats = [0; 6];
    for seed in 0..3000 {
        run(seed, false, &mut stats);
    }
    eprintln!(
        "no GY: both ok {}, optimal better {}, scap dead end {}, both fail {}, brute-forced {}",
        stats[0], stats[1], stats[2], stats[3], stats[4]
    );
    assert!(stats[0] > 1000);
}

#[test]
fn random_graphs_with_gyrators_are_valid() {
    let mut stats = [0; 6];
    for seed in 10_000..12_000 {
        run(seed, true, &mut stats);
    }
    eprintln!("GY: both ok {}, optimal better {}, scap dead end {}, both fail {}, brute-forced {}, suboptimal {}", stats[0], stats[1], stats[2], stats[3], stats[4], stats[5]);
}

#[test]
fn synthetic_models_scale() {
    for n in [1, 10, 1000] {
        for m in [synthetic::synthetic_chain(n), synthetic::synthetic_tree(n)] {
            let c = assign(&m).unwrap();
            assert_eq!(check(&m, &c), 0);
            assert_eq!(c.integral_states().count(), 2 * n);
            assert!(c.loops.is_empty());
        }
    }
}

#[test]
#[ignore = "timing; run with --release -- --ignored --nocapture"]
fn synthetic_100k_timing() {
    for (name, m) in [
        ("chain", synthetic::synthetic_chain(100_000)),
        ("tree", synthetic::synthetic_tree(100_000)),
    ] {
        let t = std::time::Instant::now();
        let g = bg_causality::build(&m).unwrap();
        let _tb = t.elapsed();
        drop(g);
        let t = std::time::Instant::now();
        let c = assign(&m).unwrap();
        let ta = t.elapsed();
        let t = std::time::Instant::now();
        let s = scap(&m).unwrap();
        let ts = t.elapsed();
        assert_eq!(c.integral_states().count(), 200_000);
        assert_eq!(s.integral_states().count(), 200_000);
        eprintln!(
            "{name} n=100000 ({} nodes, {} bonds): assign {ta:?}, scap {ts:?}",
            m.nodes.len(),
            m.bonds.len()
        );
    }
}
