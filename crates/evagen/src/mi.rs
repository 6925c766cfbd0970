//! Mutual-information estimators of the CMiMC and ExplabOff baselines, on burn tensors.
//!
//! - [`PairCritic`] T(x, y), an MLP on [x, y]; positives are the batch's own pairs
//!   (x_k, y_k), negatives the batch rolled by one (x_k, y_{k+1}) — CMiMC's in-batch negatives
//!   (`feat_L_local_prime`, `CMiMC/utils/MMI_DIM.py`).
//! - [`jsd_loss`]: the Jensen–Shannon objective of Deep InfoMax (Hjelm et al. 2019, Eq. 4, as
//!   CMiMC's `E_m − E_j` and ExplabOff's `NEW_MINE`): softplus(−T_pos) + softplus(T_neg).
//!   Minimising it drives T towards log p(x, y)/(p(x)p(y)).
//! - [`jsd_terms`]: the same objective per sample, as a JSD lower bound (ExplabOff's bonus term).
//! - [`dv_bound`]: the Donsker–Varadhan bound E_pos[T] − log E_neg[e^T] of MINE (Belghazi et
//!   al. 2018), a lower bound on I(X; Y) in nats for any T, read with the JSD-trained critic
//!   (its per-sample terms are [`dv_terms`]).
//! - [`Club`]: the contrastive log-ratio upper bound (Cheng et al. 2020, Eq. 6) with a Gaussian
//!   q(y|x) trained by maximum likelihood; the pairwise mean over the batch is taken in closed
//!   form from the batch's first two moments (O(B·d), not O(B²·d)).

use burn::module::Module;
use burn::tensor::Tensor;
use burn::tensor::activation::softplus;

use crate::nn::{Init, Net, NetConfig};

/// The batch rolled by one row: row k holds row (k + 1) mod B (every row's negative partner).
pub fn rolled(y: Tensor<2>) -> Tensor<2> {
    let [rows, cols] = y.dims();
    if rows < 2 {
        return y;
    }
    Tensor::cat(vec![y.clone().slice([1..rows, 0..cols]), y.slice([0..1, 0..cols])], 0)
}

/// Deep InfoMax's JSD objective of positive and negative scores `[B]` (a scalar to minimise).
pub fn jsd_loss(pos: Tensor<1>, neg: Tensor<1>) -> Tensor<1> {
    softplus(pos.neg(), 1.0).mean() + softplus(neg, 1.0).mean()
}

/// Per-sample Jensen–Shannon MI terms, nats: (log 2 − softplus(−T_pos,k)) − (softplus(T_neg,k)
/// − log 2), the negative of [`jsd_loss`]'s terms shifted by 2·log 2 — ExplabOff's per-sample
/// lower bound (`fenchel_dual_loss`'s `E_pos − E_neg` with measure `JSD`), at most 2·log 2 and
/// 0 for a critic that scores everything 0.
pub fn jsd_terms(pos: &[f32], neg: &[f32]) -> Vec<f32> {
    let softplus = |x: f32| if x > 20.0 { x } else { x.exp().ln_1p() };
    let ln2 = std::f32::consts::LN_2;
    pos.iter().zip(neg).map(|(&p, &q)| (ln2 - softplus(-p)) - (softplus(q) - ln2)).collect()
}

/// Per-sample Donsker–Varadhan terms T_pos,k − log mean_j exp(T_neg,j), nats `[B]`; their mean
/// is [`dv_bound`].
pub fn dv_terms(pos: &[f32], neg: &[f32]) -> Vec<f32> {
    let max = neg.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mean_exp = neg.iter().map(|t| f64::from(t - max).exp()).sum::<f64>() / neg.len() as f64;
    let log_z = mean_exp.ln() as f32 + max;
    pos.iter().map(|t| t - log_z).collect()
}

/// The Donsker–Varadhan lower bound on I(X; Y) of positive and negative scores, nats.
pub fn dv_bound(pos: &[f32], neg: &[f32]) -> f32 {
    let terms = dv_terms(pos, neg);
    terms.iter().sum::<f32>() / terms.len() as f32
}

/// A critic T(x, y) on the concatenation [x, y].
#[derive(Module, Debug)]
pub struct PairCritic {
    net: Net,
}

impl PairCritic {
    /// A critic of `x_dim`- and `y_dim`-wide rows with hidden layers `c` (fed forward).
    pub fn new(init: &mut Init<'_>, x_dim: usize, y_dim: usize, c: &NetConfig) -> Self {
        PairCritic { net: Net::new(init, 1, x_dim + y_dim, 1, 1.0, &NetConfig { gru: false, ..c.clone() }) }
    }

    /// Scores T(x_k, y_k) of paired rows `x [B, x_dim]`, `y [B, y_dim]` → `[B]`.
    pub fn score(&self, x: Tensor<2>, y: Tensor<2>) -> Tensor<1> {
        let rows = x.dims()[0];
        self.net.forward_rows(Tensor::cat(vec![x, y], 1)).reshape([rows])
    }

    /// Positive scores T(x_k, y_k) and negative scores T(x_k, y_{k+1}).
    pub fn scores(&self, x: Tensor<2>, y: Tensor<2>) -> (Tensor<1>, Tensor<1>) {
        (self.score(x.clone(), y.clone()), self.score(x, rolled(y)))
    }
}

/// CLUB's variational q(y|x) = N(μ(x), diag σ²(x)), log σ² = tanh(·) as in the CLUB code.
#[derive(Module, Debug)]
pub struct Club {
    mean: Net,
    log_var: Net,
}

impl Club {
    /// q(y|x) for `x_dim`- and `y_dim`-wide rows, each head with hidden layers `c`.
    pub fn new(init: &mut Init<'_>, x_dim: usize, y_dim: usize, c: &NetConfig) -> Self {
        let c = NetConfig { gru: false, ..c.clone() };
        Club {
            mean: Net::new(init, 1, x_dim, y_dim, 1.0, &c),
            log_var: Net::new(init, 1, x_dim, y_dim, 1.0, &c),
        }
    }

    fn gaussian(&self, x: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        (self.mean.forward_rows(x.clone()), self.log_var.forward_rows(x).tanh())
    }

    /// −mean log q(y_k|x_k) (up to the constant ½·d·log 2π): the maximum-likelihood loss.
    pub fn nll(&self, x: Tensor<2>, y: Tensor<2>) -> Tensor<1> {
        let (mu, log_var) = self.gaussian(x);
        (((y - mu).square() / log_var.clone().exp() + log_var).sum_dim(1) * 0.5).mean()
    }

    /// Per-sample CLUB terms log q(y_k|x_k) − mean_j log q(y_j|x_k), nats `[B]`; their mean is
    /// the upper bound. mean_j (y_j − μ_k)² = E[y²] − 2μ_k E[y] + μ_k² over the batch.
    pub fn terms(&self, x: Tensor<2>, y: Tensor<2>) -> Tensor<1> {
        let rows = x.dims()[0];
        let (mu, log_var) = self.gaussian(x);
        let (m1, m2) = (y.clone().mean_dim(0), y.clone().square().mean_dim(0));
        let own = (y - mu.clone()).square();
        let all = m2 - mu.clone() * m1 * 2.0 + mu.square();
        ((all - own) / log_var.exp() * 0.5).sum_dim(1).reshape([rows])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jsd_terms_are_zero_for_a_blind_critic_and_at_most_two_log_two() {
        assert_eq!(jsd_terms(&[0.0], &[0.0]), vec![0.0]);
        let top = jsd_terms(&[50.0], &[-50.0])[0];
        assert!((top - 2.0 * std::f32::consts::LN_2).abs() < 1e-6, "{top}");
        assert!(jsd_terms(&[-5.0], &[5.0])[0] < -8.0, "a critic that inverts the pairs");
        // (ln 2 − softplus(−1)) − (softplus(0.5) − ln 2) by hand.
        let want = (2.0f32.ln() - (1.0 + (-1.0f32).exp()).ln()) - ((1.0 + 0.5f32.exp()).ln() - 2.0f32.ln());
        assert!((jsd_terms(&[1.0], &[0.5])[0] - want).abs() < 1e-6);
    }
}
