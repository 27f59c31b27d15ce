//! Units and dimensions: parsing `[kg/m^3]`, SI conversion, dimension
//! arithmetic (exponents in twelfths) and display in SI base form.

use crate::ir::Dim;

const BASE: [&str; 7] = ["m", "kg", "s", "A", "K", "mol", "cd"];

pub fn dim(m: i32, kg: i32, s: i32, a: i32) -> Dim {
    let d = Dim::DENOM;
    Dim([m * d, kg * d, s * d, a * d, 0, 0, 0])
}

pub fn mul(a: Dim, b: Dim) -> Dim {
    let mut r = [0; 7];
    for (i, x) in r.iter_mut().enumerate() {
        *x = a.0[i].saturating_add(b.0[i]);
    }
    Dim(r)
}

pub fn div(a: Dim, b: Dim) -> Dim {
    let mut r = [0; 7];
    for (i, x) in r.iter_mut().enumerate() {
        *x = a.0[i].saturating_sub(b.0[i]);
    }
    Dim(r)
}

pub fn inv(a: Dim) -> Dim {
    div(Dim::ONE, a)
}

/// `a^e`; `None` if an exponent would not be a multiple of 1/12.
pub fn powf(a: Dim, e: f64) -> Option<Dim> {
    if !e.is_finite() {
        return None;
    }
    let mut r = [0; 7];
    for (i, x) in r.iter_mut().enumerate() {
        let v = a.0[i] as f64 * e;
        if (v - v.round()).abs() > 1e-9 || v.abs() > 1e6 {
            return None;
        }
        *x = v.round() as i32;
    }
    Some(Dim(r))
}

/// `Dim` in SI base form, e.g. `m^3/s`, `kg/(m*s^2)`, `1` (dimensionless).
pub fn show(d: Dim) -> String {
    fn pow(name: &str, e: i32) -> String {
        let den = Dim::DENOM;
        if e == den {
            return name.to_string();
        }
        if e % den == 0 {
            return format!("{name}^{}", e / den);
        }
        let g = gcd(e.unsigned_abs(), den as u32) as i32;
        format!("{name}^({}/{})", e / g, den / g)
    }
    let mut num = Vec::new();
    let mut den = Vec::new();
    for (i, &e) in d.0.iter().enumerate() {
        // kg first reads better: kg*m^2/s^2
        let _ = i;
        if e > 0 {
            num.push((i, pow(BASE[i], e)));
        } else if e < 0 {
            den.push((i, pow(BASE[i], -e)));
        }
    }
    let order =
        |v: &mut Vec<(usize, String)>| v.sort_by_key(|(i, _)| if *i == 1 { 0 } else { *i + 1 });
    order(&mut num);
    order(&mut den);
    let num: Vec<String> = num.into_iter().map(|x| x.1).collect();
    let den: Vec<String> = den.into_iter().map(|x| x.1).collect();
    let n = if num.is_empty() {
        "1".to_string()
    } else {
        num.join("*")
    };
    let base = match den.len() {
        0 => n,
        1 => format!("{n}/{}", den[0]),
        _ => format!("{n}/({})", den.join("*")),
    };
    let named = [
        (dim(1, 1, -2, 0), "N"),
        (dim(-1, 1, -2, 0), "Pa"),
        (dim(2, 1, -2, 0), "J or N*m"),
        (dim(2, 1, -3, 0), "W"),
        (dim(2, 1, -3, -1), "V"),
    ];
    if d == Dim::ONE {
        return "1 (dimensionless)".to_string();
    }
    for (nd, name) in named {
        if nd == d {
            return format!("{base} (= {name})");
        }
    }
    base
}

fn gcd(a: u32, b: u32) -> u32 {
    if b == 0 {
        a.max(1)
    } else {
        gcd(b, a % b)
    }
}

/// A known unit name: (SI factor, dimension, may take a prefix).
fn unit_name(n: &str) -> Option<(f64, Dim, bool)> {
    use std::f64::consts::PI;
    Some(match n {
        "m" => (1.0, dim(1, 0, 0, 0), true),
        "kg" => (1.0, dim(0, 1, 0, 0), false),
        "g" => (1e-3, dim(0, 1, 0, 0), true),
        "s" => (1.0, dim(0, 0, 1, 0), true),
        "A" => (1.0, dim(0, 0, 0, 1), true),
        "K" => (1.0, Dim([0, 0, 0, 0, 12, 0, 0]), true),
        "mol" => (1.0, Dim([0, 0, 0, 0, 0, 12, 0]), true),
        "cd" => (1.0, Dim([0, 0, 0, 0, 0, 0, 12]), false),
        "N" => (1.0, dim(1, 1, -2, 0), true),
        "Pa" => (1.0, dim(-1, 1, -2, 0), true),
        "J" => (1.0, dim(2, 1, -2, 0), true),
        "W" => (1.0, dim(2, 1, -3, 0), true),
        "V" => (1.0, dim(2, 1, -3, -1), true),
        "Ohm" => (1.0, dim(2, 1, -3, -2), true),
        "C" => (1.0, dim(0, 0, 1, 1), true),
        "F" => (1.0, dim(-2, -1, 4, 2), true),
        "H" => (1.0, dim(2, 1, -2, -2), true),
        "Hz" => (1.0, dim(0, 0, -1, 0), true),
        "rad" => (1.0, Dim::ONE, true),
        "deg" => (PI / 180.0, Dim::ONE, false),
        "rpm" => (2.0 * PI / 60.0, dim(0, 0, -1, 0), false),
        "bar" => (1e5, dim(-1, 1, -2, 0), true),
        "L" => (1e-3, dim(3, 0, 0, 0), true),
        "min" => (60.0, dim(0, 0, 1, 0), false),
        "h" => (3600.0, dim(0, 0, 1, 0), false),
        "1" => (1.0, Dim::ONE, false),
        _ => return None,
    })
}

fn prefix(c: char) -> Option<f64> {
    Some(match c {
        'G' => 1e9,
        'M' => 1e6,
        'k' => 1e3,
        'c' => 1e-2,
        'm' => 1e-3,
        'u' | 'µ' => 1e-6,
        'n' => 1e-9,
        _ => return None,
    })
}

fn lookup(name: &str) -> Option<(f64, Dim)> {
    if let Some((f, d, _)) = unit_name(name) {
        return Some((f, d));
    }
    let mut cs = name.chars();
    let p = prefix(cs.next()?)?;
    let rest = cs.as_str();
    match unit_name(rest) {
        Some((f, d, true)) => Some((p * f, d)),
        _ => None,
    }
}

/// All known unit names with common prefixed forms, for suggestions.
fn known_names() -> Vec<String> {
    let bases = [
        "m", "kg", "g", "s", "A", "K", "mol", "cd", "N", "Pa", "J", "W", "V", "Ohm", "C", "F", "H",
        "Hz", "rad", "deg", "rpm", "bar", "L", "min", "h",
    ];
    let mut v: Vec<String> = bases.iter().map(|s| s.to_string()).collect();
    for b in [
        "m", "s", "N", "Pa", "bar", "W", "V", "A", "L", "Hz", "J", "rad",
    ] {
        for p in ["G", "M", "k", "c", "m", "u", "n"] {
            v.push(format!("{p}{b}"));
        }
    }
    v
}

/// A unit parse problem: message and byte range relative to the unit text.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitError {
    pub message: String,
    pub help: Option<String>,
    pub start: usize,
    pub end: usize,
}

/// The SI value `si` in the unit `unit` as written in the model (`3` for
/// 0.0523… rad written `[deg]`), rounded to 15 significant digits so that
/// the conversion's last-bit error does not show (`3`, not
/// `3.0000000000000004`). `None` when `unit` does not parse.
pub fn in_written_unit(si: f64, unit: &str) -> Option<f64> {
    let (factor, _) = parse_unit(unit).ok()?;
    let v = si / factor;
    if !v.is_finite() || factor == 1.0 {
        return Some(v);
    }
    format!("{v:.14e}").parse().ok()
}

/// Parse a unit expression like `N*s/m`, `kg/m^3`, `m^3/s`, `1/s`.
/// Returns the SI factor and dimension.
pub fn parse_unit(text: &str) -> Result<(f64, Dim), UnitError> {
    let b = text.as_bytes();
    let mut i = 0;
    let mut factor = 1.0;
    let mut d = Dim::ONE;
    let mut divide = false;
    let mut expect_term = true;
    let skip_ws = |i: &mut usize| {
        while *i < b.len() && (b[*i] == b' ' || b[*i] == b'\t') {
            *i += 1;
        }
    };
    skip_ws(&mut i);
    if i >= b.len() {
        return Err(UnitError {
            message: "empty unit".into(),
            help: Some("write a unit like `[Pa]` or leave the brackets out".into()),
            start: 0,
            end: text.len(),
        });
    }
    while i < b.len() {
        skip_ws(&mut i);
        if i >= b.len() {
            break;
        }
        if expect_term {
            let start = i;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_' || b[i] >= 0x80) {
                i += 1;
            }
            // keep char boundaries: advance to a boundary
            while i < b.len() && !text.is_char_boundary(i) {
                i += 1;
            }
            if start == i {
                return Err(UnitError {
                    message: format!("expected a unit name in `{text}`"),
                    help: None,
                    start,
                    end: (start + 1).min(text.len()),
                });
            }
            let name = &text[start..i];
            let Some((f, nd)) = lookup(name) else {
                let names = known_names();
                let split = (1..name.len())
                    .filter(|k| name.is_char_boundary(*k))
                    .find(|k| lookup(&name[..*k]).is_some() && lookup(&name[*k..]).is_some())
                    .map(|k| format!("did you mean `{}*{}`?", &name[..k], &name[k..]));
                let help = split.or_else(|| crate::names::did_you_mean(name, names.iter().map(|s| s.as_str())))
                    .map(|s| if s.starts_with("did you") { s } else { format!("did you mean `{s}`?") })
                    .or_else(|| {
                        Some("known units: m kg g s A K mol cd N Pa J W V Ohm Hz rad deg bar L min, with prefixes G M k c m u n; combine them with `*`, `/` and `^`".into())
                    });
                return Err(UnitError {
                    message: format!("unknown unit `{name}`"),
                    help,
                    start,
                    end: i,
                });
            };
            skip_ws(&mut i);
            let mut e = 1i32;
            if i < b.len() && b[i] == b'^' {
                i += 1;
                skip_ws(&mut i);
                let es = i;
                if i < b.len() && (b[i] == b'-' || b[i] == b'+') {
                    i += 1;
                }
                while i < b.len() && b[i].is_ascii_digit() {
                    i += 1;
                }
                match text[es..i].parse::<i32>() {
                    Ok(v) if v.abs() <= 12 => e = v,
                    _ => {
                        return Err(UnitError {
                            message: format!("bad exponent in unit `{text}`"),
                            help: Some("exponents are small integers, e.g. `m^3` or `s^-2`".into()),
                            start: es,
                            end: i.max(es + 1).min(text.len()),
                        })
                    }
                }
            }
            let e = if divide { -e } else { e };
            factor *= f.powi(e);
            d = mul(d, powf(nd, e as f64).unwrap_or(Dim::ONE));
            expect_term = false;
        } else {
            match b[i] {
                b'*' | b'.' => divide = false,
                b'/' => divide = true,
                _ => {
                    return Err(UnitError {
                        message: format!("expected `*`, `/` or `]` in unit `{text}`"),
                        help: Some("write products as `N*s/m`".into()),
                        start: i,
                        end: (i + 1).min(text.len()),
                    })
                }
            }
            i += 1;
            expect_term = true;
        }
    }
    if expect_term {
        return Err(UnitError {
            message: format!("unit `{text}` ends with an operator"),
            help: None,
            start: text.len().saturating_sub(1),
            end: text.len(),
        });
    }
    Ok((factor, d))
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn units() {
        let (f, d) = parse_unit("kg/m^3").unwrap();
        assert_eq!(f, 1.0);
        assert_eq!(d, dim(-3, 1, 0, 0));
        let (f, d) = parse_unit("N*s/m").unwrap();
        assert_eq!(f, 1.0);
        assert_eq!(d, dim(0, 1, -1, 0));
        let (f, _) = parse_unit("mm").unwrap();
        assert!((f - 1e-3).abs() < 1e-18);
        let (f, d) = parse_unit("MPa").unwrap();
        assert_eq!(f, 1e6);
        assert_eq!(d, dim(-1, 1, -2, 0));
        let (f, d) = parse_unit("deg").unwrap();
        assert!((f - std::f64::consts::PI / 180.0).abs() < 1e-15);
        assert_eq!(d, Dim::ONE);
        let (f, _) = parse_unit("bar").unwrap();
        assert_eq!(f, 1e5);
        let (f, d) = parse_unit("ms").unwrap();
        assert_eq!((f, d), (1e-3, dim(0, 0, 1, 0)));
        let (_, d) = parse_unit("N*m/rad").unwrap();
        assert_eq!(d, dim(2, 1, -2, 0));
        assert_eq!(parse_unit("Hz").unwrap().1, dim(0, 0, -1, 0));
        assert!(parse_unit("Nm").is_err());
        assert!(parse_unit("m^").is_err());
        assert_eq!(parse_unit("1/s").unwrap().1, dim(0, 0, -1, 0));
    }
    #[test]
    fn display() {
        assert_eq!(show(dim(3, 0, -1, 0)), "m^3/s");
        assert_eq!(show(dim(-1, 1, -2, 0)), "kg/(m*s^2) (= Pa)");
        assert_eq!(show(dim(2, 0, 0, 0)), "m^2");
        assert_eq!(show(Dim::ONE), "1 (dimensionless)");
        assert_eq!(
            show(powf(dim(-1, 1, -2, 0), 0.5).unwrap()),
            "kg^(1/2)/(m^(1/2)*s)"
        );
    }
}
