//! Affine arithmetic over a region of joint states: the enclosures behind
//! [`TorqueBounds`](crate::TorqueBounds).
//!
//! The region around `(q_c, q'_c)` is `|q - q_c| <= δ` and `|q' - q'_c| <= ε`
//! (Euclidean norms over the joints): the set of `q = q_c + δ e`,
//! `q' = q'_c + ε f` for every `e`, `f` in the unit ball. It holds the
//! terminal set `Ω = {xᵀ P x <= 1}` of a block-diagonal `P` whose position
//! and velocity half-widths are at most `δ` and `ε` (its projections are
//! ellipsoids inside those balls), and is far smaller than the box of the
//! same half-widths, whose corners put every joint at its largest error at
//! once. A [`BallAffine`] stands for a function over the region,
//! `x(e, f) = c + a·e + b·f + r(e, f)` with `|r| <= err` everywhere: the
//! linear part follows how the quantity moves with each joint, so the
//! correlations that plain interval arithmetic forgets (the same `q_i`
//! entering a rotation and, later, its transpose) cancel, and the
//! overestimate shrinks with the square of the region instead of its size.
//! Its largest deviation from `c` is `rad = |a| + |b| + err`.
//!
//! Every operation keeps the enclosure: linear operations are exact on the
//! linear part; a product adds at most `rad(x) rad(y)` to the error (less:
//! see [`Mul`]), `sin` and `cos` the Taylor remainder `rad² / 2` of their
//! linearisation at the centre. The floating-point rounding of each
//! operation is covered by adding `(2N + 4) ε_mach` times a bound of the
//! result's magnitude to the error (each coefficient is one or two rounded
//! operations of terms bounded by it, a product's centre a sum of `2N + 1`
//! terms); that bound (`size`) is kept alongside, `|x| + |y|` for a sum
//! and `(|c_x| + rad(x)) (|c_y| + rad(y))` for a product.

use std::ops::{Add, Mul, Neg, Sub};

use nalgebra::{Matrix3, Vector3};

/// `c + a·e + b·f ± err` over the region of the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallAffine<const N: usize> {
    /// Value at the region's centre.
    centre: f64,
    /// Coefficients of the position symbols `e_i`.
    position: [f64; N],
    /// Coefficients of the velocity symbols `f_i`.
    velocity: [f64; N],
    /// Bound of everything the linear part leaves out (>= 0).
    err: f64,
    /// An upper bound of `|c| + rad`, kept cheaply, for the rounding terms.
    size: f64,
}

/// `|v|`, rounded up by the error bound of its sum and square root.
fn norm<const N: usize>(v: &[f64; N]) -> f64 {
    let squares: f64 = v.iter().map(|a| a * a).sum();
    squares.sqrt() * (1.0 + (N + 2) as f64 * f64::EPSILON)
}

/// `a·b`.
fn dot<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The rounding of an operation on forms with `n` joints whose result is
/// at most `size` in magnitude: each coefficient is one or two rounded
/// operations, the centre of a product a sum of `2n + 1` terms.
fn rounding(n: usize, size: f64) -> f64 {
    (2 * n + 4) as f64 * f64::EPSILON * size
}

impl<const N: usize> BallAffine<N> {
    /// `centre + position·e + velocity·f ± err` (`err >= 0`).
    pub fn new(centre: f64, position: [f64; N], velocity: [f64; N], err: f64) -> Self {
        let mut x = Self { centre, position, velocity, err, size: 0.0 };
        x.size = centre.abs() + x.radius();
        x
    }

    /// The exact number `x`.
    pub fn exact(x: f64) -> Self {
        Self { centre: x, position: [0.0; N], velocity: [0.0; N], err: 0.0, size: x.abs() }
    }

    /// Joint `i`'s position `q_c,i + δ e_i`.
    pub fn position_of(i: usize, centre: f64, delta: f64) -> Self {
        let mut position = [0.0; N];
        position[i] = delta;
        Self::new(centre, position, [0.0; N], 0.0)
    }

    /// Joint `i`'s velocity `q'_c,i + ε f_i`.
    pub fn velocity_of(i: usize, centre: f64, epsilon: f64) -> Self {
        let mut velocity = [0.0; N];
        velocity[i] = epsilon;
        Self::new(centre, [0.0; N], velocity, 0.0)
    }

    /// The error bound `err`.
    pub fn err(&self) -> f64 {
        self.err
    }

    /// The largest `|x|` over the region: `|c| + rad`, rounded up.
    pub fn magnitude(&self) -> f64 {
        let m = self.centre.abs() + self.radius();
        (m + rounding(N, m)).next_up()
    }

    /// What [`BallAffine::magnitude`] adds to the magnitude of the linear
    /// part, `|c| + |a| + |b|`: the error bound and the rounding (and one
    /// ulp of the rounding up); at a point (no symbols), how far the
    /// magnitude may lie above the point value.
    pub fn allowance(&self) -> f64 {
        let m = self.centre.abs() + self.radius();
        self.err + rounding(N, m) + 2.0 * (m.next_up() - m)
    }

    /// `|a| + |b| + err`: the largest `|x - c|` over the region.
    pub fn radius(&self) -> f64 {
        norm(&self.position) + norm(&self.velocity) + self.err
    }

    /// The value of the linear part at the symbols `e`, `f`.
    pub fn linear_at(&self, e: &[f64; N], f: &[f64; N]) -> f64 {
        self.centre
            + self.position.iter().zip(e).map(|(a, x)| a * x).sum::<f64>()
            + self.velocity.iter().zip(f).map(|(b, x)| b * x).sum::<f64>()
    }

    /// `self` times the exact `k`.
    pub fn scale(&self, k: f64) -> Self {
        let size = self.size * k.abs();
        Self {
            centre: self.centre * k,
            position: self.position.map(|a| a * k),
            velocity: self.velocity.map(|b| b * k),
            err: self.err * k.abs() + rounding(N, size),
            size: size * (1.0 + 8.0 * f64::EPSILON),
        }
    }

    /// `cos` over the region: `cos c - sin c (x - c)`, remainder `rad² / 2`.
    pub fn cos(&self) -> Self {
        let (s, c) = self.centre.sin_cos();
        self.linearised(c, -s)
    }

    /// `sin` over the region: `sin c + cos c (x - c)`, remainder `rad² / 2`.
    pub fn sin(&self) -> Self {
        let (s, c) = self.centre.sin_cos();
        self.linearised(s, c)
    }

    /// `value + slope (x - c)` with the remainder of a function whose
    /// second derivative is at most 1 in magnitude (sin, cos), and libm's
    /// error on `value` and `slope` (a few ulps).
    fn linearised(&self, value: f64, slope: f64) -> Self {
        let rad = self.radius();
        let err = self.err * slope.abs() + 0.5 * rad * rad + rounding(N, 1.0 + rad) * 2.0;
        Self::new(value, self.position.map(|a| a * slope), self.velocity.map(|b| b * slope), err)
    }
}

impl<const N: usize> Add for BallAffine<N> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        let size = self.size + o.size;
        Self {
            centre: self.centre + o.centre,
            position: std::array::from_fn(|i| self.position[i] + o.position[i]),
            velocity: std::array::from_fn(|i| self.velocity[i] + o.velocity[i]),
            err: self.err + o.err + rounding(N, size),
            size: size * (1.0 + 8.0 * f64::EPSILON),
        }
    }
}

impl<const N: usize> Neg for BallAffine<N> {
    type Output = Self;
    fn neg(self) -> Self {
        Self { centre: -self.centre, position: self.position.map(|a| -a), velocity: self.velocity.map(|b| -b), ..self }
    }
}

impl<const N: usize> Sub for BallAffine<N> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        self + -o
    }
}

impl<const N: usize> Mul for BallAffine<N> {
    type Output = Self;
    /// `c_x c_y + c_x (y - c_y) + c_y (x - c_x)` plus the product of the
    /// deviations. Of that product, `(a·e)(a'·e)` is `eᵀ S e` with
    /// `S = (a a'ᵀ + a' aᵀ) / 2`, whose eigenvalues are
    /// `(a·a' ± |a| |a'|) / 2`: over the unit ball it lies in that range, so
    /// its midpoint `a·a' / 2` joins the centre and `|a| |a'| / 2` the error
    /// (the same for `f`); the cross terms and those with the errors are
    /// bounded by the products of the norms.
    fn mul(self, o: Self) -> Self {
        let (ax, bx, ay, by) = (norm(&self.position), norm(&self.velocity), norm(&o.position), norm(&o.velocity));
        let (rx, ry) = (ax + bx + self.err, ay + by + o.err);
        let squares = dot(&self.position, &o.position) + dot(&self.velocity, &o.velocity);
        let deviations = 0.5 * (ax * ay + bx * by) + ax * by + bx * ay + self.err * ry + o.err * (ax + bx);
        let size = (self.centre.abs() + rx) * (o.centre.abs() + ry);
        Self {
            centre: self.centre * o.centre + 0.5 * squares,
            position: std::array::from_fn(|i| self.centre * o.position[i] + o.centre * self.position[i]),
            velocity: std::array::from_fn(|i| self.centre * o.velocity[i] + o.centre * self.velocity[i]),
            err: self.centre.abs() * o.err + o.centre.abs() * self.err + deviations + rounding(N, size) * 2.0,
            size: size * (1.0 + 8.0 * f64::EPSILON),
        }
    }
}

/// A 3-vector of [`BallAffine`]s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vec3<const N: usize>(pub [BallAffine<N>; 3]);

/// A 3 x 3 matrix of [`BallAffine`]s, row-major.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mat3<const N: usize>(pub [[BallAffine<N>; 3]; 3]);

impl<const N: usize> Vec3<N> {
    /// The zero vector.
    pub fn zero() -> Self {
        Self([BallAffine::exact(0.0); 3])
    }

    /// The exact vector `v`.
    pub fn exact(v: &Vector3<f64>) -> Self {
        Self([BallAffine::exact(v.x), BallAffine::exact(v.y), BallAffine::exact(v.z)])
    }

    /// `self × o`.
    pub fn cross(&self, o: &Self) -> Self {
        let (a, b) = (&self.0, &o.0);
        Self([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
    }

    /// `self · o`.
    pub fn dot(&self, o: &Self) -> BallAffine<N> {
        self.0[0] * o.0[0] + self.0[1] * o.0[1] + self.0[2] * o.0[2]
    }

    /// `self × v` for an exact `v`.
    pub fn cross_exact(&self, v: &Vector3<f64>) -> Self {
        let a = &self.0;
        Self([a[1].scale(v.z) - a[2].scale(v.y), a[2].scale(v.x) - a[0].scale(v.z), a[0].scale(v.y) - a[1].scale(v.x)])
    }

    /// `m self` for an exact `m`.
    pub fn turned_by(&self, m: &Matrix3<f64>) -> Self {
        Self(std::array::from_fn(|r| self.dot_exact(&Vector3::new(m[(r, 0)], m[(r, 1)], m[(r, 2)]))))
    }

    /// `self · v` for an exact `v`.
    pub fn dot_exact(&self, v: &Vector3<f64>) -> BallAffine<N> {
        self.0[0].scale(v.x) + self.0[1].scale(v.y) + self.0[2].scale(v.z)
    }

    /// Every component times `k`.
    pub fn times(&self, k: &BallAffine<N>) -> Self {
        Self(self.0.map(|c| c * *k))
    }

    /// Every component times the exact `k`.
    pub fn scale(&self, k: f64) -> Self {
        Self(self.0.map(|c| c.scale(k)))
    }
}

impl<const N: usize> Add for Vec3<N> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self([self.0[0] + o.0[0], self.0[1] + o.0[1], self.0[2] + o.0[2]])
    }
}

impl<const N: usize> Sub for Vec3<N> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self([self.0[0] - o.0[0], self.0[1] - o.0[1], self.0[2] - o.0[2]])
    }
}

impl<const N: usize> Mat3<N> {
    /// The exact matrix `m`.
    pub fn exact(m: &Matrix3<f64>) -> Self {
        Self(std::array::from_fn(|r| std::array::from_fn(|c| BallAffine::exact(m[(r, c)]))))
    }

    /// Row `r`.
    fn row(&self, r: usize) -> Vec3<N> {
        Vec3(self.0[r])
    }

    /// Column `c`.
    fn column(&self, c: usize) -> Vec3<N> {
        Vec3([self.0[0][c], self.0[1][c], self.0[2][c]])
    }

    /// `self v`.
    pub fn apply(&self, v: &Vec3<N>) -> Vec3<N> {
        Vec3(std::array::from_fn(|r| self.row(r).dot(v)))
    }

    /// `selfᵀ v`.
    pub fn transpose_apply(&self, v: &Vec3<N>) -> Vec3<N> {
        Vec3(std::array::from_fn(|c| self.column(c).dot(v)))
    }

    /// `m self` for an exact `m`.
    pub fn turned_by(&self, m: &Matrix3<f64>) -> Self {
        let columns: [Vec3<N>; 3] = std::array::from_fn(|c| self.column(c).turned_by(m));
        Self(std::array::from_fn(|r| std::array::from_fn(|c| columns[c].0[r])))
    }

    /// The rotation by `angle` about the unit `axis`:
    /// `cos θ I + sin θ [a]× + (1 - cos θ) a aᵀ`.
    pub fn rotation(axis: &Vector3<f64>, angle: &BallAffine<N>) -> Self {
        let (c, s) = (angle.cos(), angle.sin());
        let one_minus_c = BallAffine::exact(1.0) - c;
        let a = [axis.x, axis.y, axis.z];
        let skew = [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]];
        Self(std::array::from_fn(|r| {
            std::array::from_fn(|col| {
                let diagonal = if r == col { c } else { BallAffine::exact(0.0) };
                diagonal + s.scale(skew[r][col]) + one_minus_c.scale(a[r]).scale(a[col])
            })
        }))
    }
}
