//! A 2-D vector in map units (the map's x to the east, y to the north).

use std::ops::{Add, Mul, Neg, Sub};

/// A point or displacement on the map.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vec2 {
    /// East coordinate.
    pub x: f32,
    /// North coordinate.
    pub y: f32,
}

impl Vec2 {
    /// The vector `(x, y)`.
    pub const fn new(x: f32, y: f32) -> Self {
        Vec2 { x, y }
    }

    /// Euclidean length (a plain square root: `f32::hypot` is several times slower).
    pub fn len(self) -> f32 {
        self.len_sq().sqrt()
    }

    /// Squared length.
    pub fn len_sq(self) -> f32 {
        self.dot(self)
    }

    /// Distance to `other`.
    pub fn dist(self, other: Vec2) -> f32 {
        (other - self).len()
    }

    /// Dot product.
    pub fn dot(self, other: Vec2) -> f32 {
        self.x * other.x + self.y * other.y
    }

    /// The 2-D cross product `self.x · other.y − self.y · other.x`: positive when `other`
    /// points to the left of `self`.
    pub fn cross(self, other: Vec2) -> f32 {
        self.x * other.y - self.y * other.x
    }

    /// This vector scaled to length 1, or zero if it is (nearly) zero.
    pub fn unit(self) -> Vec2 {
        let l = self.len();
        if l > 1e-6 { self * (1.0 / l) } else { Vec2::default() }
    }
}

/// Sorts unit indices by `key` with an insertion sort: linear time on the nearly sorted order
/// that the last tick left (units move little per tick), and stable.
pub(super) fn sort_nearly_sorted(order: &mut [u8], key: impl Fn(u8) -> f32) {
    for k in 1..order.len() {
        let mut m = k;
        while m > 0 && key(order[m - 1]) > key(order[m]) {
            order.swap(m - 1, m);
            m -= 1;
        }
    }
}

impl Add for Vec2 {
    type Output = Vec2;
    fn add(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x + o.x, self.y + o.y)
    }
}

impl Sub for Vec2 {
    type Output = Vec2;
    fn sub(self, o: Vec2) -> Vec2 {
        Vec2::new(self.x - o.x, self.y - o.y)
    }
}

impl Neg for Vec2 {
    type Output = Vec2;
    fn neg(self) -> Vec2 {
        Vec2::new(-self.x, -self.y)
    }
}

impl Mul<f32> for Vec2 {
    type Output = Vec2;
    fn mul(self, k: f32) -> Vec2 {
        Vec2::new(self.x * k, self.y * k)
    }
}
