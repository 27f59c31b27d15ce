//! The value functions of bgc's primitives that are not a single `f64`
//! method: one definition that the front end's constant evaluation, the
//! direct evaluator and generated code (as `bg_runtime::math::*`) all call,
//! so the three agree bit for bit.
//!
//! `no_std`; with the default `std` feature `pow` uses std's `powi`/`powf`/
//! `sqrt`, without it (feature `no-std-math`) the `libm` ones.
#![no_std]

#[cfg(feature = "std")]
extern crate std;

#[cfg(feature = "std")]
mod m {
    pub fn sqrt(a: f64) -> f64 {
        std::primitive::f64::sqrt(a)
    }
    pub fn powi(a: f64, k: i32) -> f64 {
        std::primitive::f64::powi(a, k)
    }
    pub fn powf(a: f64, b: f64) -> f64 {
        std::primitive::f64::powf(a, b)
    }
}

#[cfg(all(not(feature = "std"), feature = "no-std-math"))]
mod m {
    pub fn sqrt(a: f64) -> f64 {
        libm::sqrt(a)
    }
    pub fn powi(a: f64, k: i32) -> f64 {
        libm::pow(a, f64::from(k))
    }
    pub fn powf(a: f64, b: f64) -> f64 {
        libm::pow(a, b)
    }
}

#[cfg(all(not(feature = "std"), not(feature = "no-std-math")))]
compile_error!("bg-math needs the `std` feature or the `no-std-math` feature");

/// `a^b`, small integer exponents by multiplication or `powi`, `0.5` and
/// `0.25` by square roots (cheaper than `powf`, and what emitted code does for
/// a constant exponent).
#[inline(always)]
pub fn pow(a: f64, b: f64) -> f64 {
    if b == 2.0 {
        a * a
    } else if b == 3.0 {
        a * a * a
    } else if b == 0.5 {
        m::sqrt(a)
    } else if b == 0.25 {
        m::sqrt(m::sqrt(a))
    } else if b == -1.0 {
        1.0 / a
    } else if b.fract_is_zero() && b.abs() <= 64.0 {
        #[allow(clippy::cast_possible_truncation)]
        let k = b as i32;
        m::powi(a, k)
    } else {
        m::powf(a, b)
    }
}

/// `f64::fract() == 0.0` without std.
trait Core {
    fn fract_is_zero(self) -> bool;
}

impl Core for f64 {
    #[inline(always)]
    fn fract_is_zero(self) -> bool {
        // |b| <= 64 is checked next, so a cast round trip is exact here;
        // larger (or non-finite) values fail that check anyway.
        if self.is_nan() || self.abs() > 64.0 {
            return false;
        }
        #[allow(clippy::cast_possible_truncation)]
        let k = self as i32;
        f64::from(k) == self
    }
}

/// -1, 0 or 1 by the sign of `a` (0 for ±0 and NaN).
#[inline(always)]
pub fn sign(a: f64) -> f64 {
    if a > 0.0 {
        1.0
    } else if a < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// 1 for true, 0 for false: how comparisons and logic are values.
#[inline(always)]
pub fn from_bool(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

/// Logical not: 1 if `a` is 0, else 0.
#[inline(always)]
pub fn not(a: f64) -> f64 {
    from_bool(a == 0.0)
}

/// `a < b` as 1 or 0.
#[inline(always)]
pub fn lt(a: f64, b: f64) -> f64 {
    from_bool(a < b)
}

/// `a <= b` as 1 or 0.
#[inline(always)]
pub fn le(a: f64, b: f64) -> f64 {
    from_bool(a <= b)
}

/// `a == b` as 1 or 0.
#[inline(always)]
pub fn eq(a: f64, b: f64) -> f64 {
    from_bool(a == b)
}

/// `a != b` as 1 or 0.
#[inline(always)]
pub fn ne(a: f64, b: f64) -> f64 {
    from_bool(a != b)
}

/// Both nonzero, as 1 or 0.
#[inline(always)]
pub fn and(a: f64, b: f64) -> f64 {
    from_bool(a != 0.0 && b != 0.0)
}

/// Either nonzero, as 1 or 0.
#[inline(always)]
pub fn or(a: f64, b: f64) -> f64 {
    from_bool(a != 0.0 || b != 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pow_matches_the_old_dispatch() {
        for &a in &[0.0, -0.0, 1.5, -2.25, 3.0, 1e-300, f64::INFINITY, f64::NAN] {
            for &b in &[
                2.0,
                3.0,
                0.5,
                0.25,
                -1.0,
                4.0,
                -7.0,
                64.0,
                65.0,
                1.7,
                -0.3,
                f64::NAN,
                f64::INFINITY,
            ] {
                let old = if b == 2.0 {
                    a * a
                } else if b == 3.0 {
                    a * a * a
                } else if b == 0.5 {
                    a.sqrt()
                } else if b == 0.25 {
                    a.sqrt().sqrt()
                } else if b == -1.0 {
                    1.0 / a
                } else if b.fract() == 0.0 && b.abs() <= 64.0 {
                    a.powi(b as i32)
                } else {
                    a.powf(b)
                };
                assert_eq!(pow(a, b).to_bits(), old.to_bits(), "{a}^{b}");
            }
        }
    }
}
