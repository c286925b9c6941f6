//! Golden-section search: the minimum of a function that is unimodal on a
//! bracket, without derivatives.

/// Minimises `f` on `[a, b]` by `iterations` golden-section steps (each
/// keeps 0.618 of the bracket); the parameter at the centre of the last
/// bracket and `f` there.
pub(crate) fn golden_section(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64, iterations: usize) -> (f64, f64) {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..iterations {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = f(d);
        }
    }
    let s = 0.5 * (a + b);
    (s, f(s))
}

#[cfg(test)]
mod tests {
    use super::golden_section;

    #[test]
    fn the_minimum_of_a_known_function_is_found_to_the_bracket() {
        // (s - 0.3)^2 on [0, 1]: after 40 steps the bracket is 0.618^40 ≈ 4e-9.
        let (s, f) = golden_section(|s| (s - 0.3) * (s - 0.3), 0.0, 1.0, 40);
        assert!((s - 0.3).abs() < 5e-9, "{s}");
        assert!(f < 2.5e-17, "{f}");
        // Minimum at an end of the bracket, and a bracket given backwards.
        assert!(golden_section(|s| s, 0.0, 1.0, 40).0 < 5e-9);
        assert!((golden_section(|s| -s, 0.0, 1.0, 40).0 - 1.0).abs() < 5e-9);
        assert!((golden_section(|s: f64| (s - 0.7).abs(), 1.0, 0.0, 40).0 - 0.7).abs() < 5e-9);
    }
}
