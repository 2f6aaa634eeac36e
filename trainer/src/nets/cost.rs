//! The useful arithmetic of a training step, counted from the layer shapes: the
//! multiply-adds of every dense layer and attention product in one forward pass and in the
//! backward pass that follows it (element-wise work — activations, softmax, layer norm,
//! the losses — is not counted). `tessera-train bench` divides it by the update's time.

use core::ops::Add;

/// Multiply-adds per sample (one FLOP pair each: a multiply-add is 2 FLOP).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Macs {
    /// The forward pass.
    pub forward: u64,
    /// The backward pass: every weight's gradient, and the input's gradient wherever the
    /// input itself needs one (not for data).
    pub backward: u64,
}

impl Macs {
    /// A dense `inputs → outputs` layer (forward `i·o`; backward `i·o` for the weight, and
    /// `i·o` more when its input needs a gradient).
    pub fn dense(inputs: usize, outputs: usize, input_needs_grad: bool) -> Self {
        let macs = (inputs * outputs) as u64;
        Self { forward: macs, backward: if input_needs_grad { 2 * macs } else { macs } }
    }

    /// A product of two activations `[m, k] × [k, n]` (both operands get a gradient).
    pub fn product(m: usize, k: usize, n: usize) -> Self {
        let macs = (m * k * n) as u64;
        Self { forward: macs, backward: 2 * macs }
    }

    /// `self` repeated `count` times (e.g. once per entity or per agent).
    pub fn times(self, count: usize) -> Self {
        let c = count as u64;
        Self { forward: self.forward * c, backward: self.backward * c }
    }

    /// FLOP of a forward and backward pass over `samples` samples.
    pub fn train_flop(self, samples: usize) -> u64 {
        2 * (self.forward + self.backward) * samples as u64
    }
}

impl Add for Macs {
    type Output = Self;
    fn add(self, other: Self) -> Self {
        Self { forward: self.forward + other.forward, backward: self.backward + other.backward }
    }
}

impl core::iter::Sum for Macs {
    fn sum<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Self::default(), Add::add)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_focal_policy_costs_what_its_three_layers_say() {
        // 9 → 256 → 256 → 3 on data: forward 9·256 + 256² + 256·3 = 68,608 multiply-adds;
        // backward the same for the weights plus 256² + 256·3 for the hidden inputs.
        let mlp =
            Macs::dense(9, 256, false) + Macs::dense(256, 256, true) + Macs::dense(256, 3, true);
        assert_eq!(mlp, Macs { forward: 68_608, backward: 68_608 + 66_304 });
        assert_eq!(mlp.train_flop(10), 2 * (68_608 * 2 + 66_304) * 10);
        assert_eq!(Macs::product(6, 16, 6).times(4), Macs { forward: 2304, backward: 4608 });
    }
}
