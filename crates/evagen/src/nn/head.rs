//! A network's output layer, optionally after a hidden layer of its own: the linear heads of
//! MAPPO's networks, or JaxMARL's IPPO-RNN heads (`Dense(128) → ReLU → Dense(out)` for the
//! policy and for the value, `baselines/IPPO/ippo_rnn_smax.py › ActorCriticRNN`).

use burn::module::{Module, Param};
use burn::tensor::Tensor;

use super::{Activation, Dense, Init, NetConfig};

/// An output layer over features, after one hidden dense layer and the net's nonlinearity when
/// `network.head_hidden > 0`.
///
/// The output layer's parameters are fields of their own (`weight`, `bias`, as a [`Dense`]'s),
/// so a linear head's record is a [`Dense`]'s and checkpoints written before heads could have a
/// hidden layer load unchanged.
#[derive(Module, Debug)]
pub struct Head {
    pub(super) hidden: Option<Dense>,
    pub(super) weight: Param<Tensor<3>>,
    pub(super) bias: Param<Tensor<3>>,
    #[module(skip)]
    pub(super) activation: Activation,
}

impl Head {
    /// A head from `input` features to `output` values (output gain `gain`), with a hidden
    /// layer of `c.head_hidden` units if that is not 0.
    pub(super) fn new(
        init: &mut Init<'_>,
        groups: usize,
        input: usize,
        output: usize,
        gain: f32,
        c: &NetConfig,
    ) -> Head {
        // The gain of every layer before the nonlinearity (√2 for ReLU), where JaxMARL's heads
        // draw `orthogonal(2)`.
        let hidden =
            (c.head_hidden > 0).then(|| Dense::new(init, groups, input, c.head_hidden, c.activation.gain()));
        let width = if c.head_hidden > 0 { c.head_hidden } else { input };
        let Dense { weight, bias } = Dense::new(init, groups, width, output, gain);
        Head { hidden, weight, bias, activation: c.activation }
    }

    /// A head of this one's shape (input width, hidden layer, nonlinearity) with `output`
    /// values and output gain `gain`: a value head beside a policy head.
    pub(super) fn like(&self, init: &mut Init<'_>, output: usize, gain: f32) -> Head {
        let [groups, _, _] = self.weight.val().dims();
        let c = NetConfig {
            head_hidden: self.hidden.as_ref().map_or(0, |d| d.weight.val().dims()[2]),
            activation: self.activation,
            ..NetConfig::default()
        };
        Head::new(init, groups, self.input_width(), output, gain, &c)
    }

    /// Width of the features the head reads.
    pub(super) fn input_width(&self) -> usize {
        let first = self.hidden.as_ref().map_or(&self.weight, |d| &d.weight);
        first.val().dims()[1]
    }

    /// Group-major `x [G, rows, in]` → `[G, rows, out]`.
    pub(super) fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let x = match &self.hidden {
            Some(d) => self.activation.apply(d.forward(x)),
            None => x,
        };
        x.matmul(self.weight.val()) + self.bias.val()
    }

    /// Multiply-add FLOPs of one row through the head: 2·Σ in·out over its layers.
    pub fn flops_per_row(&self) -> u64 {
        let [_, input, output] = self.weight.val().dims();
        self.hidden.as_ref().map_or(0, Dense::flops_per_row) + 2 * (input * output) as u64
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, TensorData};
    use rand::SeedableRng;

    use super::*;
    use crate::checkpoint::{load_module, module_bytes};
    use crate::envs::EnvRng;
    use crate::nn::{Gru, Mlp, Net};

    /// [`Net`]'s layout before heads could have a hidden layer: a plain [`Dense`] head.
    #[derive(Module, Debug)]
    struct LinearHeadNet {
        trunk: Mlp,
        gru: Option<Gru>,
        head: Dense,
    }

    #[test]
    fn a_linear_heads_record_is_the_dense_layers_it_replaced() {
        let device = Device::flex();
        let c = NetConfig { hidden: 6, gru: true, ..NetConfig::default() };
        let build =
            |seed| Net::new(&mut Init::new(&mut EnvRng::seed_from_u64(seed), &device), 1, 3, 4, 1.0, &c);
        let (saved, other) = (build(1), build(2));
        let old = LinearHeadNet {
            trunk: saved.trunk.clone(),
            gru: saved.gru.clone(),
            head: Dense { weight: saved.head.weight.clone(), bias: saved.head.bias.clone() },
        };
        let loaded = load_module(&other, &module_bytes(&old).unwrap(), "the old record").unwrap();
        let x =
            Tensor::<2>::from_data(TensorData::new(vec![0.3, -1.0, 2.0, 0.5, 0.0, -0.2], [2, 3]), &device);
        let rec = |n: &Net| {
            let h0 = Tensor::<3>::zeros([1, 2, 6], &device);
            let keep = Tensor::<3>::ones([1, 2, 1], &device);
            let (out, _) =
                n.forward(x.clone().reshape([1, 2, 3]), Some(crate::nn::Recurrence { h0, keep, len: 1 }));
            out.into_data().try_into_vec::<f32>().unwrap()
        };
        assert_eq!(rec(&loaded), rec(&saved));
        assert_ne!(rec(&other), rec(&saved));
    }

    #[test]
    fn a_hidden_layer_sits_between_the_features_and_the_output() {
        let device = Device::flex();
        let mut rng = EnvRng::seed_from_u64(4);
        let mut init = Init::new(&mut rng, &device);
        let c = NetConfig { head_hidden: 3, ..NetConfig::default() };
        let head = Head::new(&mut init, 1, 2, 1, 1.0, &c);
        let hidden = head.hidden.as_ref().expect("a hidden layer");
        let x = Tensor::<3>::from_data(TensorData::new(vec![1.0, -2.0], [1, 1, 2]), &device);
        let by_hand =
            Activation::Relu.apply(hidden.forward(x.clone())).matmul(head.weight.val()) + head.bias.val();
        let got: Vec<f32> = head.forward(x).into_data().try_into_vec().unwrap();
        assert_eq!(got, by_hand.into_data().try_into_vec::<f32>().unwrap());
        assert_eq!((head.input_width(), head.flops_per_row()), (2, 2 * (2 * 3 + 3)));
        let value = head.like(&mut init, 1, 1.0);
        assert_eq!(value.hidden.as_ref().map(|d| d.weight.val().dims()), Some([1, 2, 3]));
    }
}
