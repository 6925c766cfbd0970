//! Row-major `f32` kernels of the fused networks ([`super::fused`]): matrix products, dense
//! layers, LayerNorm, the nonlinearities and the GRU's gates, forward and backward, each one
//! pass over caller-owned buffers.
//!
//! Dense layers multiply through [`narrow_gemm`] on machines with AVX-512 and through
//! matrixmultiply's `sgemm` ([`gemm`]) elsewhere; the two sum in different orders, so a run's
//! numbers depend on which one its machine has (as they did on sgemm's own kernels).
//!
//! The element-wise kernels are compiled for AVX-512 and AVX2 besides the baseline and picked
//! at run time (the `multiversion` crate). Their sums run over eight fixed lanes and no
//! multiply-add is fused, so every version computes bit-identical results.

use multiversion::multiversion;

use super::Activation;
use super::narrow_gemm::{self, Start};

/// Rows of `a` (and of `c`) and the inner dimension are cut into blocks of at most this many,
/// so that matrixmultiply's packing buffers stay small enough for the allocator to reuse
/// instead of mapping fresh zeroed pages on every call.
const BLOCK: usize = 512;

/// `c = a·b + beta·c` for row-major `c [m × n]`; `a` is `[m × k]` (or `[k × m]` read transposed
/// when `a_t`), `b` is `[k × n]` (or `[n × k]` read transposed when `b_t`).
#[allow(clippy::too_many_arguments)]
pub fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    a_t: bool,
    b: &[f32],
    b_t: bool,
    beta: f32,
    c: &mut [f32],
) {
    assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n, "gemm operand sizes");
    let (rsa, csa) = if a_t { (1, m) } else { (k, 1) };
    let (rsb, csb) = if b_t { (1, k) } else { (n, 1) };
    for i0 in (0..m).step_by(BLOCK) {
        let mb = BLOCK.min(m - i0);
        for p0 in (0..k).step_by(BLOCK) {
            let kb = BLOCK.min(k - p0);
            let beta = if p0 == 0 { beta } else { 1.0 };
            // SAFETY: the block's strided accesses stay inside the asserted slice sizes, and
            // `c` is borrowed mutably, so it aliases neither input.
            unsafe {
                matrixmultiply::sgemm(
                    mb,
                    kb,
                    n,
                    1.0,
                    a.as_ptr().add(i0 * rsa + p0 * csa),
                    rsa as isize,
                    csa as isize,
                    b.as_ptr().add(p0 * rsb),
                    rsb as isize,
                    csb as isize,
                    beta,
                    c.as_mut_ptr().add(i0 * n),
                    n as isize,
                    1,
                );
            }
        }
    }
}

/// A dense layer's product `c = start + a·b`, `a` read transposed when `a_t`, `b` when `b_t`:
/// [`narrow_gemm`] where this machine runs it (a transposed `b`, the layer's weights, copied
/// first), else [`gemm`].
#[allow(clippy::too_many_arguments)]
fn layer_product(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    a_t: bool,
    b: &[f32],
    b_t: bool,
    start: Start,
    c: &mut [f32],
) {
    if !narrow_gemm::available() {
        let beta = match start {
            Start::Zero => 0.0,
            Start::C => 1.0,
            Start::Row(row) => {
                c[..m * n].chunks_exact_mut(n).for_each(|r| r.copy_from_slice(row));
                1.0
            }
        };
        return gemm(m, k, n, a, a_t, b, b_t, beta, c);
    }
    if !b_t {
        return narrow_gemm::product(m, k, n, a, a_t, b, start, c);
    }
    thread_local! {
        static TRANSPOSED: std::cell::RefCell<Vec<f32>> = const { std::cell::RefCell::new(Vec::new()) };
    }
    TRANSPOSED.with_borrow_mut(|bt| {
        transpose_into(&b[..n * k], n, k, bt);
        narrow_gemm::product(m, k, n, a, a_t, bt, start, c);
    });
}

/// Writes the transpose `[cols × rows]` of the row-major `[rows × cols]` matrix `m` into `out`.
pub fn transpose_into(m: &[f32], rows: usize, cols: usize, out: &mut Vec<f32>) {
    out.resize(rows * cols, 0.0);
    for (j, row) in m[..rows * cols].chunks_exact(cols).enumerate() {
        for (p, &v) in row.iter().enumerate() {
            out[p * rows + j] = v;
        }
    }
}

/// `y = x·w + b` over the rows of `x [R × in]`; `w [in × out]`, `b [out]`, `y [R × out]`.
pub fn dense_forward(x: &[f32], w: &[f32], b: &[f32], y: &mut [f32]) {
    let (input, output) = (w.len() / b.len(), b.len());
    let rows = x.len() / input;
    layer_product(rows, input, output, x, false, w, false, Start::Row(b), y);
}

/// Accumulates the gradients of a dense layer from its input `x [R × in]` and the output
/// gradient `dy [R × out]`: `dw += xᵀ·dy`, `db += Σ dy`, and writes `dx = dy·wᵀ` when asked.
pub fn dense_backward(
    x: &[f32],
    w: &[f32],
    dy: &[f32],
    dw: &mut [f32],
    db: &mut [f32],
    dx: Option<&mut [f32]>,
) {
    dense_param_grads(x, dy, dw, db);
    if let Some(dx) = dx {
        let (output, rows) = (db.len(), dy.len() / db.len());
        layer_product(rows, output, w.len() / output, dy, false, w, true, Start::Zero, dx);
    }
}

/// The parameter part of [`dense_backward`]: `dw += xᵀ·dy`, `db += Σ dy`.
pub fn dense_param_grads(x: &[f32], dy: &[f32], dw: &mut [f32], db: &mut [f32]) {
    let output = db.len();
    let input = dw.len() / output;
    let rows = dy.len() / output;
    layer_product(input, rows, output, x, true, dy, false, Start::C, dw);
    for row in dy.chunks_exact(output) {
        db.iter_mut().zip(row).for_each(|(d, g)| *d += g);
    }
}

/// The input part of [`dense_backward`] from the weights' transpose `w_t [out × in]`, made
/// once for many calls (a GRU's steps): `dx = dy·wᵀ` for `dy [R × out]`, the same arithmetic.
pub fn dense_input_grad(dy: &[f32], w_t: &[f32], output: usize, dx: &mut [f32]) {
    let (rows, input) = (dy.len() / output, w_t.len() / output);
    layer_product(rows, output, input, dy, false, w_t, false, Start::Zero, dx);
}

/// What LayerNorm keeps for its backward pass: the normalised rows and 1/σ of each row.
#[derive(Debug, Default)]
pub struct NormTape {
    /// (x − μ)/σ, `[R × F]`.
    pub xhat: Vec<f32>,
    /// 1/σ per row, `[R]`.
    pub rstd: Vec<f32>,
    /// x̂·γ + β, `[R × F]`.
    pub out: Vec<f32>,
}

/// The ε of every LayerNorm (PyTorch's default).
pub const LN_EPS: f32 = 1e-5;

/// Rows whose LayerNorm statistics are all taken before any of them is used, so that the
/// CPU overlaps the rows' reductions instead of waiting on each.
const NORM_ROWS: usize = 16;

/// Σ a·b with eight independent accumulators, so that the compiler vectorises it.
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// Σ a, vectorised as [`dot`].
#[inline(always)]
fn sum(a: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let chunks = a.chunks_exact(8);
    let tail: f32 = chunks.remainder().iter().sum();
    for x in chunks {
        for l in 0..8 {
            acc[l] += x[l];
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// LayerNorm of the rows of `x` with the biased variance, into `tape` from row `first_row`
/// on (so that groups with their own γ, β fill one tape).
#[multiversion(targets("x86_64+avx512f+avx512bw+avx512cd+avx512dq+avx512vl", "x86_64+avx+avx2+fma"))]
pub fn layer_norm_forward(x: &[f32], gamma: &[f32], beta: &[f32], tape: &mut NormTape, first_row: usize) {
    let f = gamma.len();
    let rows = x.len() / f;
    let span = first_row * f..(first_row + rows) * f;
    let xhat = &mut tape.xhat[span.clone()];
    let out = &mut tape.out[span];
    let rstd = &mut tape.rstd[first_row..first_row + rows];
    let inv_f = 1.0 / f as f32;
    let block = NORM_ROWS * f;
    for (((x, xhat), out), rstd) in
        x.chunks(block).zip(xhat.chunks_mut(block)).zip(out.chunks_mut(block)).zip(rstd.chunks_mut(NORM_ROWS))
    {
        // Centre the rows and sum their squares; then every 1/σ at once (the square root and
        // the division, vectorised, no longer wait on each row's sums); then scale.
        let mut variance = [1.0f32; NORM_ROWS];
        for ((xr, hr), var) in x.chunks_exact(f).zip(xhat.chunks_exact_mut(f)).zip(&mut variance) {
            let mean = sum(xr) * inv_f;
            for (h, v) in hr.iter_mut().zip(xr) {
                *h = v - mean;
            }
            *var = dot(hr, hr) * inv_f;
        }
        let inverse = variance.map(|v| 1.0 / (v + LN_EPS).sqrt());
        for (((hr, or), s), inv) in
            xhat.chunks_exact_mut(f).zip(out.chunks_exact_mut(f)).zip(rstd).zip(inverse)
        {
            *s = inv;
            for (((h, o), g), b) in hr.iter_mut().zip(or.iter_mut()).zip(gamma).zip(beta) {
                *h *= inv;
                *o = *h * g + b;
            }
        }
    }
}

/// LayerNorm's backward over rows `first_row..` of `tape`: accumulates `dgamma`, `dbeta` and
/// writes `dx` from the output gradient `dy`.
#[allow(clippy::too_many_arguments)]
#[multiversion(targets("x86_64+avx512f+avx512bw+avx512cd+avx512dq+avx512vl", "x86_64+avx+avx2+fma"))]
pub fn layer_norm_backward(
    dy: &[f32],
    tape: &NormTape,
    first_row: usize,
    gamma: &[f32],
    dgamma: &mut [f32],
    dbeta: &mut [f32],
    dx: &mut [f32],
) {
    let f = gamma.len();
    let rows = dy.len() / f;
    let xhat = &tape.xhat[first_row * f..(first_row + rows) * f];
    let rstd = &tape.rstd[first_row..first_row + rows];
    let inv_f = 1.0 / f as f32;
    let block = NORM_ROWS * f;
    for (((dy, xhat), dx), rstd) in
        dy.chunks(block).zip(xhat.chunks(block)).zip(dx.chunks_mut(block)).zip(rstd.chunks(NORM_ROWS))
    {
        // d = dx̂ = dy·γ and its two means for every row, then dx = (d − mean(d) − x̂·mean(d·x̂))/σ.
        let mut means = [(0.0f32, 0.0f32); NORM_ROWS];
        for (((g, h), d), mean) in
            dy.chunks_exact(f).zip(xhat.chunks_exact(f)).zip(dx.chunks_exact_mut(f)).zip(&mut means)
        {
            for (((dg, db), gj), hj) in dgamma.iter_mut().zip(dbeta.iter_mut()).zip(g).zip(h) {
                *dg += gj * hj;
                *db += gj;
            }
            for ((dj, gj), gm) in d.iter_mut().zip(g).zip(gamma) {
                *dj = gj * gm;
            }
            *mean = (sum(d) * inv_f, dot(d, h) * inv_f);
        }
        for (((d, h), s), (mean_d, mean_dh)) in
            dx.chunks_exact_mut(f).zip(xhat.chunks_exact(f)).zip(rstd).zip(means)
        {
            for (dj, hj) in d.iter_mut().zip(h) {
                *dj = s * (*dj - mean_d - hj * mean_dh);
            }
        }
    }
}

impl Activation {
    /// Applies the nonlinearity in place.
    pub fn forward_slice(self, x: &mut [f32]) {
        activate(self, x);
    }

    /// Multiplies the gradient `dy` in place by the derivative at the output `y`.
    pub fn backward_slice(self, y: &[f32], dy: &mut [f32]) {
        activate_backward(self, y, dy);
    }
}

#[multiversion(targets("x86_64+avx512f+avx512bw+avx512cd+avx512dq+avx512vl", "x86_64+avx+avx2+fma"))]
fn activate(a: Activation, x: &mut [f32]) {
    match a {
        Activation::Relu => x.iter_mut().for_each(|v| *v = v.max(0.0)),
        Activation::Tanh => x.iter_mut().for_each(|v| *v = tanh(*v)),
    }
}

#[multiversion(targets("x86_64+avx512f+avx512bw+avx512cd+avx512dq+avx512vl", "x86_64+avx+avx2+fma"))]
fn activate_backward(a: Activation, y: &[f32], dy: &mut [f32]) {
    match a {
        Activation::Relu => dy.iter_mut().zip(y).for_each(|(d, &v)| *d = if v > 0.0 { *d } else { 0.0 }),
        Activation::Tanh => dy.iter_mut().zip(y).for_each(|(d, &v)| *d *= 1.0 - v * v),
    }
}

/// One GRU step of `b` rows of width `h` (PyTorch's gate equations): from the input
/// projections `gi [b × 3h]`, the hidden projections `gh [b × 3h]` (both r, z, n) and the
/// entering state `h_in [b × h]`, writes the gates r, z, n `[b × 3h]` and the new state
/// `h_new = n + z·(h_in − n)` `[b × h]`.
#[multiversion(targets("x86_64+avx512f+avx512bw+avx512cd+avx512dq+avx512vl", "x86_64+avx+avx2+fma"))]
pub fn gru_gates(h: usize, gi: &[f32], gh: &[f32], h_in: &[f32], gates: &mut [f32], h_new: &mut [f32]) {
    let rows = gi.chunks_exact(3 * h).zip(gh.chunks_exact(3 * h)).zip(gates.chunks_exact_mut(3 * h));
    for (((gi, gh), gate), (hin, hnew)) in rows.zip(h_in.chunks_exact(h).zip(h_new.chunks_exact_mut(h))) {
        let (gate_r, rest) = gate.split_at_mut(h);
        let (gate_z, gate_n) = rest.split_at_mut(h);
        for j in 0..h {
            gate_r[j] = sigmoid(gi[j] + gh[j]);
            gate_z[j] = sigmoid(gi[h + j] + gh[h + j]);
        }
        for j in 0..h {
            gate_n[j] = tanh(gi[2 * h + j] + gate_r[j] * gh[2 * h + j]);
            hnew[j] = gate_n[j] + gate_z[j] * (hin[j] - gate_n[j]);
        }
    }
}

/// The backward pass of [`gru_gates`] for `b` rows: from the gradient of the new state
/// (`d_out`, from the step's output, plus `carry`, from the next step), writes the gradients
/// of the input projections `d_gi`, of the hidden projections `d_gh` (`[b × 3h]`), and the
/// part of the entering state's gradient that bypasses the hidden projection, `direct` `[b × h]`.
#[allow(clippy::too_many_arguments)]
#[multiversion(targets("x86_64+avx512f+avx512bw+avx512cd+avx512dq+avx512vl", "x86_64+avx+avx2+fma"))]
pub fn gru_gates_backward(
    h: usize,
    d_out: &[f32],
    carry: &[f32],
    gates: &[f32],
    gh: &[f32],
    h_in: &[f32],
    d_gi: &mut [f32],
    d_gh: &mut [f32],
    direct: &mut [f32],
) {
    let rows = gates
        .chunks_exact(3 * h)
        .zip(gh.chunks_exact(3 * h))
        .zip(d_gi.chunks_exact_mut(3 * h))
        .zip(d_gh.chunks_exact_mut(3 * h));
    let states = d_out
        .chunks_exact(h)
        .zip(carry.chunks_exact(h))
        .zip(h_in.chunks_exact(h))
        .zip(direct.chunks_exact_mut(h));
    for ((((gate, gh), dgi), dgh), (((dy, dc), hin), dir)) in rows.zip(states) {
        for j in 0..h {
            let (rg, zg, ng) = (gate[j], gate[h + j], gate[2 * h + j]);
            let dh = dy[j] + dc[j];
            let dn = dh * (1.0 - zg);
            let dz = dh * (hin[j] - ng);
            dir[j] = dh * zg;
            let dan = dn * (1.0 - ng * ng);
            let dar = dan * gh[2 * h + j] * rg * (1.0 - rg);
            let daz = dz * zg * (1.0 - zg);
            dgi[j] = dar;
            dgi[h + j] = daz;
            dgi[2 * h + j] = dan;
            dgh[j] = dar;
            dgh[h + j] = daz;
            dgh[2 * h + j] = dan * rg;
        }
    }
}

/// The gradient flowing into the previous step's state: `(direct + through)·keep` per row,
/// `keep` being each row's reset mask.
pub fn gru_carry(direct: &[f32], through: &[f32], keep: &[f32], carry: &mut [f32]) {
    let h = carry.len() / keep.len();
    for (((c, d), t), k) in
        carry.chunks_exact_mut(h).zip(direct.chunks_exact(h)).zip(through.chunks_exact(h)).zip(keep)
    {
        for j in 0..h {
            c[j] = (d[j] + t[j]) * k;
        }
    }
}

/// tanh as a rational function of x² on [−7.9053, 7.9053] (±1 in f32 beyond), within a few
/// 1e-7 of libm's `tanhf`: straight-line arithmetic that the compiler vectorises, where a call
/// to `tanhf` per element took a third of a GRU update. The minimax coefficients are Eigen's
/// (`generic_fast_tanh_float`, Eigen/src/Core/arch/Default/GenericPacketMathFunctions.h).
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    const A: [f32; 7] = [
        4.893_524_6e-3,
        6.372_619_3e-4,
        1.485_722_4e-5,
        5.122_297e-8,
        -8.604_672e-11,
        2.000_188e-13,
        -2.760_768_5e-16,
    ];
    const B: [f32; 4] = [4.893_525e-3, 2.268_434_6e-3, 1.185_347_1e-4, 1.198_258_4e-6];
    let c = x.clamp(-7.905_311, 7.905_311);
    let x2 = c * c;
    let p = ((((((A[6] * x2 + A[5]) * x2 + A[4]) * x2 + A[3]) * x2 + A[2]) * x2 + A[1]) * x2 + A[0]) * c;
    let q = ((B[3] * x2 + B[2]) * x2 + B[1]) * x2 + B[0];
    if x.abs() < 4e-4 { x } else { p / q }
}

/// The logistic function, as ½(1 + tanh(x/2)) with [`tanh`].
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    0.5 + 0.5 * tanh(0.5 * x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gemm_with_every_transpose_matches_the_definition() {
        // Sizes that cross the block size in both m and k.
        let (m, k, n) = (BLOCK + 3, BLOCK + 5, 2);
        let a: Vec<f32> = (0..m * k).map(|v| (v % 17) as f32 * 0.5 - 2.0).collect();
        let b: Vec<f32> = (0..k * n).map(|v| 1.0 - (v % 13) as f32 * 0.25).collect();
        let want: Vec<f32> = (0..m * n)
            .map(|ij| {
                (0..k).map(|p| f64::from(a[(ij / n) * k + p]) * f64::from(b[p * n + ij % n])).sum::<f64>()
                    as f32
            })
            .collect();
        let at: Vec<f32> = (0..k * m).map(|pi| a[(pi % m) * k + pi / m]).collect();
        let bt: Vec<f32> = (0..n * k).map(|jp| b[(jp % k) * n + jp / k]).collect();
        for (a_t, b_t) in [(false, false), (true, false), (false, true), (true, true)] {
            let mut c = vec![1.0; m * n];
            let (aa, bb) = (if a_t { &at } else { &a }, if b_t { &bt } else { &b });
            gemm(m, k, n, aa, a_t, bb, b_t, 0.0, &mut c);
            for (x, y) in c.iter().zip(&want) {
                assert!((x - y).abs() <= 1e-4 * (1.0 + y.abs()), "a_t {a_t} b_t {b_t}: {x} vs {y}");
            }
        }
    }

    #[test]
    fn rational_tanh_and_sigmoid_match_libm() {
        let mut worst = (0.0f32, 0.0f32);
        for k in -200_000..=200_000 {
            let x = k as f32 * 1e-4;
            let err = (tanh(x) - x.tanh()).abs();
            if err > worst.0 {
                worst = (err, x);
            }
            let s = 1.0 / (1.0 + (-x).exp());
            assert!((sigmoid(x) - s).abs() < 1e-6, "sigmoid({x})");
        }
        assert!(worst.0 < 1e-6, "tanh error {} at {}", worst.0, worst.1);
        assert_eq!(tanh(50.0), 1.0);
        assert_eq!(tanh(-50.0), -1.0);
        assert_eq!(tanh(1e-5), 1e-5);
    }

    #[test]
    fn layer_norm_rows_have_zero_mean_and_unit_variance() {
        let x = [1.0, 2.0, 3.0, 4.0, -1.0, 0.0, 1.0, 6.0];
        let mut tape = NormTape { xhat: vec![0.0; 8], rstd: vec![0.0; 2], out: vec![0.0; 8] };
        layer_norm_forward(&x, &[2.0; 4], &[1.0; 4], &mut tape, 0);
        for row in tape.xhat.chunks(4) {
            let mean: f32 = row.iter().sum::<f32>() / 4.0;
            let var: f32 = row.iter().map(|v| v * v).sum::<f32>() / 4.0;
            assert!(mean.abs() < 1e-6 && (var - 1.0).abs() < 1e-4, "{mean} {var}");
        }
        assert!((tape.out[0] - (2.0 * tape.xhat[0] + 1.0)).abs() < 1e-6);
    }
}
