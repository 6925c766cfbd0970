//! numpy 1.26's arithmetic on the float32 and float64 values SMAClite computes with.
//!
//! SMAClite holds positions as float32 arrays and nearly everything else as float64, and numpy
//! decides the precision of every operation from its operands (`research/smaclite.md` §15):
//! - array ∘ array: float32 only if both are float32 (an int64 array counts as float64 here:
//!   every integer SMAClite stores is small, so float64 holds it exactly);
//! - array ∘ scalar (a Python number or a numpy scalar): the array's precision, the scalar first
//!   rounded to it;
//! - scalar ∘ scalar: float32 only if both are numpy float32 scalars (a Python float or int
//!   promotes to float64);
//! - the dot product of two 2-vectors (OpenBLAS): float64 `fma(a.y, b.y, a.x · b.x)`, float32
//!   `f32(f32(a.x · b.x) + f32(a.y · b.y))`.
//!
//! [`Num`] and [`Vec2n`] carry their value in an `f64` and a flag for float32; every operation
//! computes in `f64` and rounds the result to `f32` when numpy would. For +, −, ×, ÷ and √ of
//! float32 operands that is exactly float32 arithmetic (53 ≥ 2 · 24 + 2 bits: one rounding of
//! the exact result, then another, gives the correctly rounded float32).

use std::ops::{Add, Div, Mul, Neg, Sub};

/// `x ** 2` of a Python float or numpy float64 scalar: C's `pow(x, 2)`, which is not always the
/// correctly rounded `x * x`.
///
/// glibc's `pow` computes the power to about 2⁻⁶⁸ relative before its final rounding, so it
/// returns the correctly rounded `x * x` unless the exact square lies within a hair of the
/// midpoint between two doubles. The exact rounding error of `x * x` (by a fused multiply-add)
/// tells: below 0.49 ulp the product is `pow`'s result; otherwise `pow` itself is called (its
/// exponent through `black_box`, so that the compiler cannot turn it into a multiplication).
#[inline]
pub fn pow2(x: f64) -> f64 {
    let p = x * x;
    let ulp = f64::from_bits(p.to_bits() & 0x7ff0_0000_0000_0000) * f64::EPSILON;
    let error = x.mul_add(x, -p);
    if p.is_normal() && error.abs() < 0.49 * ulp { p } else { x.powf(std::hint::black_box(2.0)) }
}

/// `v` rounded to float32 if `f32`, else `v` itself.
#[inline(always)]
fn round(v: f64, f32: bool) -> f64 {
    if f32 { v as f32 as f64 } else { v }
}

/// A float scalar as numpy holds it: a numpy float32 scalar, or a float64 one (numpy's or a
/// Python float).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Num {
    /// The value (exactly a float32 value when `f32`).
    pub v: f64,
    /// Whether numpy holds it as float32.
    pub f32: bool,
}

/// A numpy array of two floats, float32 or float64.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vec2n {
    /// First component.
    pub x: f64,
    /// Second component.
    pub y: f64,
    /// Whether the array is float32.
    pub f32: bool,
}

impl Num {
    /// A float64 value (a Python float or int, or a numpy float64 scalar).
    #[inline(always)]
    pub const fn f64(v: f64) -> Num {
        Num { v, f32: false }
    }

    /// `np.sqrt` (in the scalar's precision).
    #[inline(always)]
    pub fn sqrt(self) -> Num {
        Num { v: round(self.v.sqrt(), self.f32), f32: self.f32 }
    }

    /// `x ** 2`: float64 (a float32 scalar to the Python int 2 promotes), by [`pow2`].
    #[inline(always)]
    pub fn squared(self) -> f64 {
        pow2(self.v)
    }

    /// Python's `min(self, other)`: `self` unless `other < self` (the first wins ties and keeps
    /// its precision).
    #[inline(always)]
    pub fn py_min(self, other: Num) -> Num {
        if other.v < self.v { other } else { self }
    }

    /// Python's `max(self, other)`: `self` unless `other > self`.
    #[inline(always)]
    pub fn py_max(self, other: Num) -> Num {
        if other.v > self.v { other } else { self }
    }

    /// `abs`.
    #[inline(always)]
    pub fn abs(self) -> Num {
        Num { v: self.v.abs(), f32: self.f32 }
    }
}

impl Add for Num {
    type Output = Num;
    #[inline(always)]
    fn add(self, o: Num) -> Num {
        let f = self.f32 && o.f32;
        Num { v: round(self.v + o.v, f), f32: f }
    }
}

impl Sub for Num {
    type Output = Num;
    #[inline(always)]
    fn sub(self, o: Num) -> Num {
        let f = self.f32 && o.f32;
        Num { v: round(self.v - o.v, f), f32: f }
    }
}

impl Mul for Num {
    type Output = Num;
    #[inline(always)]
    fn mul(self, o: Num) -> Num {
        let f = self.f32 && o.f32;
        Num { v: round(self.v * o.v, f), f32: f }
    }
}

impl Div for Num {
    type Output = Num;
    #[inline(always)]
    fn div(self, o: Num) -> Num {
        let f = self.f32 && o.f32;
        Num { v: round(self.v / o.v, f), f32: f }
    }
}

impl Neg for Num {
    type Output = Num;
    #[inline(always)]
    fn neg(self) -> Num {
        Num { v: -self.v, f32: self.f32 }
    }
}

impl Vec2n {
    /// A float64 array.
    #[inline(always)]
    pub const fn f64(x: f64, y: f64) -> Vec2n {
        Vec2n { x, y, f32: false }
    }

    /// A float32 array of two float32 values.
    #[inline(always)]
    pub const fn f32(x: f32, y: f32) -> Vec2n {
        Vec2n { x: x as f64, y: y as f64, f32: true }
    }

    /// `np.zeros(2)` (float64).
    pub const ZERO: Vec2n = Vec2n::f64(0.0, 0.0);

    /// `np.array([a, b])` of two scalars: their promoted precision.
    #[inline(always)]
    pub fn of(a: Num, b: Num) -> Vec2n {
        Vec2n { x: a.v, y: b.v, f32: a.f32 && b.f32 }
    }

    /// The first element as a numpy scalar.
    #[inline(always)]
    pub fn ex(self) -> Num {
        Num { v: self.x, f32: self.f32 }
    }

    /// The second element as a numpy scalar.
    #[inline(always)]
    pub fn ey(self) -> Num {
        Num { v: self.y, f32: self.f32 }
    }

    /// `arr * s`: the array's precision, `s` first rounded to it.
    #[inline(always)]
    pub fn scale(self, s: Num) -> Vec2n {
        let f = self.f32;
        let k = round(s.v, f);
        Vec2n { x: round(self.x * k, f), y: round(self.y * k, f), f32: f }
    }

    /// `arr / s`: the array's precision, `s` first rounded to it.
    #[inline(always)]
    pub fn div_scalar(self, s: Num) -> Vec2n {
        let f = self.f32;
        let k = round(s.v, f);
        Vec2n { x: round(self.x / k, f), y: round(self.y / k, f), f32: f }
    }

    /// `arr + s` with a scalar added to both elements.
    #[inline(always)]
    pub fn add_scalar(self, s: Num) -> Vec2n {
        let f = self.f32;
        let k = round(s.v, f);
        Vec2n { x: round(self.x + k, f), y: round(self.y + k, f), f32: f }
    }

    /// `np.inner(self, o)` / `np.dot` of two 2-vectors, as OpenBLAS computes it.
    #[inline(always)]
    pub fn dot(self, o: Vec2n) -> Num {
        if self.f32 && o.f32 {
            let p = (self.x * o.x) as f32 + (self.y * o.y) as f32;
            Num { v: p as f64, f32: true }
        } else {
            Num::f64(self.y.mul_add(o.y, self.x * o.x))
        }
    }

    /// `np.linalg.norm`: the square root of the dot product with itself.
    #[inline(always)]
    pub fn norm(self) -> Num {
        self.dot(self).sqrt()
    }

    /// `self / norm(self)`.
    #[inline(always)]
    pub fn normalize(self) -> Vec2n {
        self.div_scalar(self.norm())
    }

    /// `a[0] * b[1] - a[1] * b[0]` of the elements (two rounded products, one rounded
    /// difference).
    #[inline(always)]
    pub fn det(self, o: Vec2n) -> Num {
        self.ex() * o.ey() - self.ey() * o.ex()
    }

    /// `np.abs`.
    #[inline(always)]
    pub fn abs(self) -> Vec2n {
        Vec2n { x: self.x.abs(), y: self.y.abs(), f32: self.f32 }
    }

    /// `np.any(arr)`: whether some element is non-zero.
    #[inline(always)]
    pub fn any(self) -> bool {
        self.x != 0.0 || self.y != 0.0
    }
}

impl Add for Vec2n {
    type Output = Vec2n;
    #[inline(always)]
    fn add(self, o: Vec2n) -> Vec2n {
        let f = self.f32 && o.f32;
        Vec2n { x: round(self.x + o.x, f), y: round(self.y + o.y, f), f32: f }
    }
}

impl Sub for Vec2n {
    type Output = Vec2n;
    #[inline(always)]
    fn sub(self, o: Vec2n) -> Vec2n {
        let f = self.f32 && o.f32;
        Vec2n { x: round(self.x - o.x, f), y: round(self.y - o.y, f), f32: f }
    }
}

impl Neg for Vec2n {
    type Output = Vec2n;
    #[inline(always)]
    fn neg(self) -> Vec2n {
        Vec2n { x: -self.x, y: -self.y, f32: self.f32 }
    }
}

/// `scalar * arr` (the array's precision).
impl Mul<Vec2n> for Num {
    type Output = Vec2n;
    #[inline(always)]
    fn mul(self, a: Vec2n) -> Vec2n {
        a.scale(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float32_arrays_round_python_scalars_first() {
        // SMAClite's walk: `d * 3.15` on a float32 array multiplies by f32(3.15).
        let d = Vec2n::f32(1.0, 0.0);
        assert_eq!(d.scale(Num::f64(3.15)).x, 3.15f32 as f64);
        assert_eq!(Vec2n::f64(1.0, 0.0).scale(Num::f64(3.15)).x, 3.15);
        // A float32 scalar with a Python number promotes to float64.
        let a = Num { v: 0.1f32 as f64, f32: true };
        assert!(!(a * Num::f64(3.0)).f32);
        assert!((a * a).f32);
    }

    #[test]
    fn dot_products_follow_openblas() {
        // float64: the second product fused into the first.
        let (a, b) = (Vec2n::f64(0.1, 0.7), Vec2n::f64(0.3, 0.9));
        assert_eq!(a.dot(b).v, 0.7f64.mul_add(0.9, 0.1 * 0.3));
        // float32: two rounded products, one rounded sum.
        let (c, d) = (Vec2n::f32(0.1, 0.7), Vec2n::f32(0.3, 0.9));
        let want = (0.1f32 * 0.3f32) + (0.7f32 * 0.9f32);
        assert_eq!(c.dot(d), Num { v: want as f64, f32: true });
        // Mixed precisions promote to float64.
        assert!(!c.dot(b).f32);
    }

    #[test]
    fn squares_are_cs_pow_not_a_multiplication() {
        // A value from a fixture replay where the two differ in the last bit.
        let x = f64::from_bits(0xc00f_1902_997d_40b8);
        assert_eq!(pow2(x).to_bits(), 0x402e_3888_9572_b72a);
        assert_eq!((x * x).to_bits(), 0x402e_3888_9572_b729);
        // The shortcut agrees with `pow` everywhere it is taken.
        let mut v = 0.123_456_789f64;
        for _ in 0..100_000 {
            v = (v * 7.77).fract() * 40.0 - 20.0;
            assert_eq!(pow2(v).to_bits(), v.powf(std::hint::black_box(2.0)).to_bits(), "{v:e}");
        }
    }

    #[test]
    fn python_min_and_max_keep_the_first_on_ties() {
        let a = Num::f64(1.0);
        let b = Num { v: 1.0, f32: true };
        assert!(!a.py_min(b).f32 && !a.py_max(b).f32);
        assert!(b.py_min(a).f32);
        assert_eq!(a.py_min(Num::f64(0.5)).v, 0.5);
    }
}
