//! Packing-free `f32` products for the narrow operands of dense layers (64–384 wide), on
//! AVX-512.
//!
//! A general GEMM (matrixmultiply's) copies both operands into packed panels before its
//! micro-kernel runs; for a 64-wide layer the copies cost as much as the arithmetic. Here the
//! micro-kernel reads the operands where they lie: `b` is row-major with contiguous rows (the
//! layer's weights, or the output gradient), so a row of it is 1–4 vector loads, and `a` is read
//! one element at a time, broadcast, from its rows (`a·b`) or its columns (`aᵀ·b`, the weight
//! gradient). Six rows of `c` times up to 64 columns stay in 24 registers while `k` runs (the
//! last 1–5 rows of `c` in one tile of their own, which loads each vector of `b` once for all of
//! them); `k` is cut into blocks of [`KC`] so that a block of both operands stays in the L1 cache.
//!
//! Every element of `c` is one chain of fused multiply-adds over `k` in ascending order,
//! started from [`Start`]: no lane or blocking choice changes a result, and [`reference`]
//! computes the same bits one element at a time.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// Rows of `c` per micro-kernel call.
const MR: usize = 6;
/// Columns of `c` per micro-kernel call (four 16-lane vectors).
const NR: usize = 64;
/// Steps of `k` per block.
const KC: usize = 128;

/// Whether this machine runs the kernel (AVX-512F); elsewhere the caller uses another GEMM.
pub fn available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Where the chains of `c`'s elements start.
#[derive(Debug, Clone, Copy)]
pub enum Start<'a> {
    /// From zero: `c = a·b`.
    Zero,
    /// From `c`: `c += a·b`.
    C,
    /// From a row `[n]` repeated on every row (a layer's bias): `c = a·b + row`.
    Row(&'a [f32]),
}

/// `c = start + a·b` for row-major `c [m × n]` and `b [k × n]`; `a` is `[m × k]`, or `[k × m]`
/// read transposed when `a_t`. Panics unless [`available`].
#[allow(clippy::too_many_arguments)]
pub fn product(m: usize, k: usize, n: usize, a: &[f32], a_t: bool, b: &[f32], start: Start, c: &mut [f32]) {
    assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n, "product operand sizes");
    assert!(available(), "narrow_gemm::product needs AVX-512F");
    if let Start::Row(row) = start {
        assert!(row.len() >= n, "product start row size");
    }
    let (rsa, csa) = if a_t { (1, m) } else { (k, 1) };
    if k == 0 {
        for row in c[..m * n].chunks_exact_mut(n.max(1)) {
            match start {
                Start::Zero => row.fill(0.0),
                Start::C => {}
                Start::Row(r) => row.copy_from_slice(&r[..n]),
            }
        }
        return;
    }
    #[cfg(target_arch = "x86_64")]
    // SAFETY: AVX-512F is present (asserted), and every access is inside the asserted sizes:
    // rows i < m, columns j < n (the last vector masked), steps p < k.
    unsafe {
        for p0 in (0..k).step_by(KC) {
            let kc = KC.min(k - p0);
            for j0 in (0..n).step_by(NR) {
                let nr = NR.min(n - j0);
                let mut i0 = 0;
                while i0 < m {
                    let mr = MR.min(m - i0);
                    let tile = Tile {
                        a: a.as_ptr().add(i0 * rsa + p0 * csa),
                        rsa,
                        csa,
                        b: b.as_ptr().add(p0 * n + j0),
                        ldb: n,
                        c: c.as_mut_ptr().add(i0 * n + j0),
                        ldc: n,
                        kc,
                        last_mask: last_mask(nr),
                        start: match start {
                            _ if p0 > 0 => Origin::C,
                            Start::Zero => Origin::Zero,
                            Start::C => Origin::C,
                            Start::Row(row) => Origin::Row(row.as_ptr().add(j0)),
                        },
                    };
                    let nv = nr.div_ceil(16);
                    match mr {
                        MR => columns::<MR>(nv, &tile),
                        5 => columns::<5>(nv, &tile),
                        4 => columns::<4>(nv, &tile),
                        3 => columns::<3>(nv, &tile),
                        2 => columns::<2>(nv, &tile),
                        _ => columns::<1>(nv, &tile),
                    }
                    i0 += mr;
                }
            }
        }
    }
}

/// The lanes of a tile's last vector that hold columns: `nr` mod 16 of them (all 16 if none).
fn last_mask(nr: usize) -> u16 {
    match nr % 16 {
        0 => u16::MAX,
        r => (1u16 << r) - 1,
    }
}

/// One micro-kernel call: `MR × 16·NV` elements of `c` over `kc` steps of `k`.
struct Tile {
    /// `a` at the tile's first row and step; element (r, p) at `r·rsa + p·csa`.
    a: *const f32,
    rsa: usize,
    csa: usize,
    /// `b` at the tile's first step and column; row stride `ldb`.
    b: *const f32,
    ldb: usize,
    /// `c` at the tile's first row and column; row stride `ldc`.
    c: *mut f32,
    ldc: usize,
    /// Steps of `k`.
    kc: usize,
    /// Lanes of the last vector inside the matrix.
    last_mask: u16,
    /// Where the chains start.
    start: Origin,
}

/// [`Start`] at a tile (or `c` for the blocks of `k` after the first).
enum Origin {
    Zero,
    C,
    /// The start row at the tile's first column.
    Row(*const f32),
}

/// [`micro`] for an `R`-row tile of `nv` vectors.
///
/// # Safety
/// As [`micro`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn columns<const R: usize>(nv: usize, t: &Tile) {
    // SAFETY: the caller's contract.
    unsafe {
        match nv {
            4 => micro::<R, 4>(t),
            3 => micro::<R, 3>(t),
            2 => micro::<R, 2>(t),
            _ => micro::<R, 1>(t),
        }
    }
}

/// `c[r][v] = Σ_p a(r, p)·b(p, v) (+ c)` as one FMA chain per element.
///
/// # Safety
/// AVX-512F must be present and the tile's pointers valid for its extent.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn micro<const R: usize, const NV: usize>(t: &Tile) {
    // SAFETY: the caller's contract.
    unsafe {
        let mask = |v: usize| if v + 1 == NV { t.last_mask } else { u16::MAX };
        let mut acc = [[_mm512_setzero_ps(); NV]; R];
        for (r, row) in acc.iter_mut().enumerate() {
            for (v, x) in row.iter_mut().enumerate() {
                match t.start {
                    Origin::Zero => {}
                    Origin::C => *x = _mm512_maskz_loadu_ps(mask(v), t.c.add(r * t.ldc + 16 * v)),
                    Origin::Row(p) => *x = _mm512_maskz_loadu_ps(mask(v), p.add(16 * v)),
                }
            }
        }
        for p in 0..t.kc {
            let bp = t.b.add(p * t.ldb);
            let bv: [__m512; NV] = std::array::from_fn(|v| _mm512_maskz_loadu_ps(mask(v), bp.add(16 * v)));
            for (r, row) in acc.iter_mut().enumerate() {
                let ar = _mm512_set1_ps(*t.a.add(r * t.rsa + p * t.csa));
                for (x, b) in row.iter_mut().zip(&bv) {
                    *x = _mm512_fmadd_ps(ar, *b, *x);
                }
            }
        }
        for (r, row) in acc.iter().enumerate() {
            for (v, x) in row.iter().enumerate() {
                _mm512_mask_storeu_ps(t.c.add(r * t.ldc + 16 * v), mask(v), *x);
            }
        }
    }
}

/// [`product`] one element at a time: the same chains, for tests.
#[cfg(test)]
#[allow(clippy::too_many_arguments)]
pub fn reference(m: usize, k: usize, n: usize, a: &[f32], a_t: bool, b: &[f32], start: Start, c: &mut [f32]) {
    for i in 0..m {
        for j in 0..n {
            let mut x = match start {
                Start::Zero => 0.0,
                Start::C => c[i * n + j],
                Start::Row(row) => row[j],
            };
            for p in 0..k {
                let aip = if a_t { a[p * m + i] } else { a[i * k + p] };
                x = aip.mul_add(b[p * n + j], x);
            }
            c[i * n + j] = x;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(len: usize, salt: u32) -> Vec<f32> {
        (0..len as u32)
            .map(|v| ((v.wrapping_mul(2_654_435_761) ^ salt) % 1000) as f32 / 250.0 - 2.0)
            .collect()
    }

    #[test]
    fn every_shape_computes_the_reference_chains_bit_for_bit() {
        if !available() {
            eprintln!("no AVX-512F: the kernel is not used on this machine");
            return;
        }
        // Row tails (m mod 6 from 1 to 5), column tails (n mod 16, n mod 64), k across blocks.
        let shapes = [
            (1, 1, 1),
            (6, 64, 64),
            (13, 64, 64),
            (7, 130, 5),
            (64, 200, 80),
            (20, 3, 81),
            (3, 9, 33),
            (11, 17, 48),
            (32, 128, 128),
        ];
        for &(m, k, n) in &shapes {
            let bias = values(n, 17);
            for a_t in [false, true] {
                for start in [Start::Zero, Start::C, Start::Row(&bias)] {
                    let (a, b) = (values(m * k, 7), values(k * n, 11));
                    let c = values(m * n, 13);
                    let (mut got, mut want) = (c.clone(), c);
                    product(m, k, n, &a, a_t, &b, start, &mut got);
                    reference(m, k, n, &a, a_t, &b, start, &mut want);
                    let same = got.iter().zip(&want).all(|(x, y)| x.to_bits() == y.to_bits());
                    assert!(same, "m {m} k {k} n {n} a_t {a_t} {start:?}");
                }
            }
        }
    }

    #[test]
    fn it_writes_nothing_outside_c() {
        if !available() {
            return;
        }
        let (m, k, n) = (7, 9, 17);
        let mut c = vec![f32::NAN; m * n + 40];
        product(m, k, n, &values(m * k, 1), false, &values(k * n, 2), Start::Zero, &mut c);
        assert!(c[..m * n].iter().all(|x| x.is_finite()));
        assert!(c[m * n..].iter().all(|x| x.is_nan()));
    }
}
