//! The explicit Runge–Kutta coefficients: Dormand–Prince 5(4) with its dense output, and Tsitouras 5(4)
//! with its continuous extension (whose order conditions the tests check).

// Method coefficients are kept digit for digit as published.
#![allow(clippy::excessive_precision)]

// Dormand & Prince (1980), as in Hairer's DOPRI5.
pub(super) const DP_C2: f64 = 1.0 / 5.0;
pub(super) const DP_C3: f64 = 3.0 / 10.0;
pub(super) const DP_C4: f64 = 4.0 / 5.0;
pub(super) const DP_C5: f64 = 8.0 / 9.0;
pub(super) const DP_A21: f64 = 1.0 / 5.0;
pub(super) const DP_A31: f64 = 3.0 / 40.0;
pub(super) const DP_A32: f64 = 9.0 / 40.0;
pub(super) const DP_A41: f64 = 44.0 / 45.0;
pub(super) const DP_A42: f64 = -56.0 / 15.0;
pub(super) const DP_A43: f64 = 32.0 / 9.0;
pub(super) const DP_A51: f64 = 19372.0 / 6561.0;
pub(super) const DP_A52: f64 = -25360.0 / 2187.0;
pub(super) const DP_A53: f64 = 64448.0 / 6561.0;
pub(super) const DP_A54: f64 = -212.0 / 729.0;
pub(super) const DP_A61: f64 = 9017.0 / 3168.0;
pub(super) const DP_A62: f64 = -355.0 / 33.0;
pub(super) const DP_A63: f64 = 46732.0 / 5247.0;
pub(super) const DP_A64: f64 = 49.0 / 176.0;
pub(super) const DP_A65: f64 = -5103.0 / 18656.0;
pub(super) const DP_A71: f64 = 35.0 / 384.0;
pub(super) const DP_A73: f64 = 500.0 / 1113.0;
pub(super) const DP_A74: f64 = 125.0 / 192.0;
pub(super) const DP_A75: f64 = -2187.0 / 6784.0;
pub(super) const DP_A76: f64 = 11.0 / 84.0;
pub(super) const DP_E1: f64 = 71.0 / 57600.0;
pub(super) const DP_E3: f64 = -71.0 / 16695.0;
pub(super) const DP_E4: f64 = 71.0 / 1920.0;
pub(super) const DP_E5: f64 = -17253.0 / 339200.0;
pub(super) const DP_E6: f64 = 22.0 / 525.0;
pub(super) const DP_E7: f64 = -1.0 / 40.0;
// Dense output (Hairer, DOPRI5 CONTD5).
pub(super) const DP_D1: f64 = -12715105075.0 / 11282082432.0;
pub(super) const DP_D3: f64 = 87487479700.0 / 32700410799.0;
pub(super) const DP_D4: f64 = -10690763975.0 / 1880347072.0;
pub(super) const DP_D5: f64 = 701980252875.0 / 199316789632.0;
pub(super) const DP_D6: f64 = -1453857185.0 / 822651844.0;
pub(super) const DP_D7: f64 = 69997945.0 / 29380423.0;

// Tsitouras 5(4): Ch. Tsitouras, Runge–Kutta pairs of order 5(4) satisfying
// only the first column simplifying assumption, Comput. Math. Appl. 62
// (2011) 770–775. Row 7 is the 5th-order solution (FSAL); `TS_E` gives the
// error estimate h·Σ e_i k_i; `ts_dense` the continuous extension. The
// order conditions are checked in the tests below.
pub(super) const TS_C: [f64; 7] = [0.0, 0.161, 0.327, 0.9, 0.980_025_540_904_509_7, 1.0, 1.0];
pub(super) const TS_A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.161, 0.0, 0.0, 0.0, 0.0, 0.0],
    [
        -0.008_480_655_492_356_989,
        0.335_480_655_492_357,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        2.897_153_057_105_493,
        -6.359_448_489_975_075,
        4.362_295_432_869_581_5,
        0.0,
        0.0,
        0.0,
    ],
    [
        5.325_864_828_439_257,
        -11.748_883_564_062_828,
        7.495_539_342_889_836_5,
        -0.092_495_066_361_755_25,
        0.0,
        0.0,
    ],
    [
        5.861_455_442_946_42,
        -12.920_969_317_847_11,
        8.159_367_898_576_159,
        -0.071_584_973_281_401,
        -0.028_269_050_394_068_383,
        0.0,
    ],
    [
        0.096_460_766_818_065_23,
        0.01,
        0.479_889_650_414_499_6,
        1.379_008_574_103_742,
        -3.290_069_515_436_081,
        2.324_710_524_099_774,
    ],
];
pub(super) const TS_E: [f64; 7] = [
    -0.001_780_011_052_225_777_1,
    -0.000_816_434_459_656_746_9,
    0.007_880_878_010_261_995,
    -0.144_711_007_173_262_9,
    0.582_357_165_452_555_2,
    -0.458_082_105_929_186_97,
    1.0 / 66.0,
];

/// Weights of the continuous extension of Tsit5 at `θ ∈ [0, 1]`
/// (`y(t + θh) ≈ y + h Σ b_i(θ) k_i`, order 4; `b_i(1)` are the weights).
pub(super) fn ts_dense(th: f64) -> [f64; 7] {
    let t2 = th * th;
    [
        -1.053_088_497_729_021_6
            * th
            * (th - 1.329_989_018_975_141_2)
            * (t2 - 1.436_402_854_171_635_1 * th + 0.713_981_691_707_420_9),
        0.1017 * t2 * (t2 - 2.196_656_833_824_975_4 * th + 1.294_985_250_737_463_1),
        2.490_627_285_651_252_8
            * t2
            * (t2 - 2.385_356_454_720_616_6 * th + 1.578_034_682_080_924_9),
        -16.548_102_889_244_902
            * (th - 1.217_129_272_955_332_4)
            * (th - 0.616_204_060_378_000_9)
            * t2,
        47.379_521_962_819_28
            * (th - 1.203_071_208_372_362_6)
            * (th - 0.658_047_292_653_547_4)
            * t2,
        -34.870_657_861_496_61 * (th - 1.2) * (th - 2.0 / 3.0) * t2,
        2.5 * (th - 1.0) * (th - 0.6) * t2,
    ]
}

#[cfg(test)]
mod tsit5_tests {
    use super::{ts_dense, TS_A, TS_C, TS_E};

    /// Σ_j a_ij v_j for the 7-stage matrix (row 7 = the weights).
    fn a_times(v: &[f64; 7]) -> [f64; 7] {
        let mut r = [0.0; 7];
        for i in 0..7 {
            for j in 0..i.min(6) {
                r[i] += TS_A[i][j] * v[j];
            }
        }
        r
    }

    fn dot(b: &[f64; 7], v: &[f64; 7]) -> f64 {
        b.iter().zip(v).map(|(x, y)| x * y).sum()
    }

    fn mul(a: &[f64; 7], b: &[f64; 7]) -> [f64; 7] {
        let mut r = [0.0; 7];
        for i in 0..7 {
            r[i] = a[i] * b[i];
        }
        r
    }

    /// The order conditions (elementary weights of the rooted trees) up to
    /// `order`, as `(value, 1/γ)` pairs, for weights `b`, scaled by θ^k
    /// for the continuous extension at θ (θ = 1: the plain conditions).
    fn conditions(b: &[f64; 7], order: usize, th: f64) -> Vec<(f64, f64)> {
        let c = TS_C;
        let one = [1.0; 7];
        let c2 = mul(&c, &c);
        let c3 = mul(&c2, &c);
        let ac = a_times(&c);
        let ac2 = a_times(&c2);
        let aac = a_times(&ac);
        let mut v = vec![(dot(b, &one), th)];
        if order >= 2 {
            v.push((dot(b, &c), th.powi(2) / 2.0));
        }
        if order >= 3 {
            v.push((dot(b, &c2), th.powi(3) / 3.0));
            v.push((dot(b, &ac), th.powi(3) / 6.0));
        }
        if order >= 4 {
            let t4 = th.powi(4);
            v.push((dot(b, &c3), t4 / 4.0));
            v.push((dot(b, &mul(&c, &ac)), t4 / 8.0));
            v.push((dot(b, &ac2), t4 / 12.0));
            v.push((dot(b, &aac), t4 / 24.0));
        }
        if order >= 5 {
            let t5 = th.powi(5);
            v.push((dot(b, &mul(&c3, &c)), t5 / 5.0));
            v.push((dot(b, &mul(&c2, &ac)), t5 / 10.0));
            v.push((dot(b, &mul(&c, &ac2)), t5 / 15.0));
            v.push((dot(b, &mul(&ac, &ac)), t5 / 20.0));
            v.push((dot(b, &mul(&c, &aac)), t5 / 30.0));
            v.push((dot(b, &a_times(&c3)), t5 / 20.0));
            v.push((dot(b, &a_times(&mul(&c, &ac))), t5 / 40.0));
            v.push((dot(b, &a_times(&ac2)), t5 / 60.0));
            v.push((dot(b, &a_times(&aac)), t5 / 120.0));
        }
        v
    }

    #[test]
    fn rows_sum_to_the_nodes() {
        for i in 1..7 {
            let s: f64 = TS_A[i].iter().sum();
            assert!((s - TS_C[i]).abs() < 1e-14, "row {i}: {s} vs {}", TS_C[i]);
        }
    }

    #[test]
    fn weights_have_order_5_and_the_embedded_pair_order_4() {
        let mut b = [0.0; 7];
        b[..6].copy_from_slice(&TS_A[6]);
        let conds = conditions(&b, 5, 1.0);
        assert_eq!(conds.len(), 17);
        for (k, (v, want)) in conds.iter().enumerate() {
            assert!((v - want).abs() < 1e-13, "condition {k}: {v} vs {want}");
        }
        let mut bhat = [0.0; 7];
        for i in 0..7 {
            bhat[i] = b[i] - TS_E[i];
        }
        for (k, (v, want)) in conditions(&bhat, 4, 1.0).iter().enumerate() {
            assert!(
                (v - want).abs() < 1e-13,
                "embedded condition {k}: {v} vs {want}"
            );
        }
        // and the embedded pair is really of order 4 only
        let fifth = conditions(&bhat, 5, 1.0);
        assert!(fifth[8..].iter().any(|(v, w)| (v - w).abs() > 1e-6));
    }

    #[test]
    fn continuous_extension_has_order_4_and_ends_on_the_weights() {
        let end = ts_dense(1.0);
        for i in 0..6 {
            assert!((end[i] - TS_A[6][i]).abs() < 1e-12, "b_{i}(1) = {}", end[i]);
        }
        assert!(end[6].abs() < 1e-15);
        for th in [0.1, 0.25, 0.5, 0.77, 0.9] {
            for (k, (v, want)) in conditions(&ts_dense(th), 4, th).iter().enumerate() {
                assert!(
                    (v - want).abs() < 1e-12,
                    "θ = {th}, condition {k}: {v} vs {want}"
                );
            }
        }
    }
}
