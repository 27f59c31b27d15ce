//! `^` means one thing everywhere: a derived parameter `a = b^k` (folded by
//! the front end) and the same `b^k` in a law (computed by the direct
//! evaluator at run time) give identical bits.

use bg_runtime::Model;

#[test]
fn a_derived_parameter_and_a_law_evaluate_pow_alike() {
    // exponents through each branch of bg_math::pow: x·x·x, sqrt, powi, powf
    for (k, b) in [
        ("3", 1.1),
        ("3", 0.7),
        ("0.5", 2.2),
        ("5", 1.3),
        ("-4", 0.9),
        ("1.7", 1.05),
    ] {
        let text = format!("param b = {b}\nparam a = b^({k})\nstate x = 0\nder(x) = b^({k})\n");
        let model = bg_testkit::pipeline::load_str("pow.bg", &text, None);
        let a = model
            .params
            .iter()
            .find(|p| p.name == "a")
            .expect("a")
            .value;
        let eval = bg_testkit::pipeline::evaluator_str("pow.bg", &text);
        let mut dy = [0.0];
        eval.rhs(0.0, &[0.0], &mut dy).expect("rhs");
        assert_eq!(
            a.to_bits(),
            dy[0].to_bits(),
            "{b}^{k}: parameter {a:e}, law {:e}",
            dy[0]
        );
    }
}
