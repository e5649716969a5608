//! The drivers' brains: multilayer perceptrons with tanh on every layer.
//!
//! A genome is one `f32` vector holding every layer in turn as
//! `[W1 (row-major, out × in), b1, W2, b2, …]`, so layers `(6, 5, 2)` take
//! `5·6 + 5 + 2·5 + 2 = 47` values. Output 0 is the throttle, output 1 the steer.

use nalgebra::{DVector, DVectorView, DVectorViewMut, Dyn, MatrixView, U1};

use crate::error::{InputError, Result};

/// Largest layer accepted, and most layers: far beyond any useful driver, small enough
/// that no size computation overflows and no allocation runs away.
pub const MAX_LAYER_SIZE: usize = 100_000;
/// Most layers accepted (inputs and outputs included).
pub const MAX_LAYERS: usize = 1_000;

/// Number of genome values of a network with these layer sizes (see [`Mlp::new`] for the
/// sizes accepted).
pub fn genome_size(layers: &[usize]) -> usize {
    layers.windows(2).map(|w| w[1] * w[0] + w[1]).sum()
}

/// A network shape plus the scratch space to run it; the weights come from each genome.
#[derive(Clone, Debug)]
pub struct Mlp {
    layers: Vec<usize>,
    genome_size: usize,
    activations: [DVector<f32>; 2],
}

impl Mlp {
    /// A network with the given layer sizes: two to [`MAX_LAYERS`] layers of 1 to
    /// [`MAX_LAYER_SIZE`] neurons.
    pub fn new(layers: &[usize]) -> Result<Self> {
        let sizes_ok = layers.iter().all(|&n| (1..=MAX_LAYER_SIZE).contains(&n));
        if !(2..=MAX_LAYERS).contains(&layers.len()) || !sizes_ok {
            return Err(InputError::new(format!(
                "layers must list 2 to {MAX_LAYERS} sizes from 1 to {MAX_LAYER_SIZE} \
                 (inputs, ..., outputs), got {layers:?}"
            )));
        }
        let widest = *layers.iter().max().unwrap_or(&0);
        Ok(Self {
            layers: layers.to_vec(),
            genome_size: genome_size(layers),
            activations: [DVector::zeros(widest), DVector::zeros(widest)],
        })
    }

    /// The layer sizes.
    pub fn layers(&self) -> &[usize] {
        &self.layers
    }

    /// Number of inputs.
    pub fn inputs(&self) -> usize {
        self.layers[0]
    }

    /// Number of outputs.
    pub fn outputs(&self) -> usize {
        self.layers[self.layers.len() - 1]
    }

    /// Genome values per network.
    pub fn genome_size(&self) -> usize {
        self.genome_size
    }

    /// Runs one network: `genome` holds its weights, `input` its inputs; writes `output`.
    pub fn forward(&mut self, genome: &[f32], input: &[f32], output: &mut [f32]) {
        debug_assert_eq!(genome.len(), self.genome_size);
        let [a, b] = &mut self.activations;
        a.rows_mut(0, input.len()).copy_from_slice(input);
        let (mut src, mut dst) = (a, b);
        let mut offset = 0;
        for w in self.layers.windows(2) {
            let (n_in, n_out) = (w[0], w[1]);
            // Row-major (out × in) is column-major (in × out): the transpose of W.
            let w_t: MatrixView<f32, Dyn, Dyn, U1, Dyn> = MatrixView::from_slice_generic(
                &genome[offset..offset + n_in * n_out],
                Dyn(n_in),
                Dyn(n_out),
            );
            offset += n_in * n_out;
            let bias = DVectorView::from_slice(&genome[offset..offset + n_out], n_out);
            offset += n_out;
            let x = src.rows(0, n_in);
            let mut y: DVectorViewMut<f32> = dst.rows_mut(0, n_out);
            y.copy_from(&bias);
            y.gemv_tr(1.0, &w_t, &x, 1.0);
            y.apply(|v| *v = v.tanh());
            std::mem::swap(&mut src, &mut dst);
        }
        output.copy_from_slice(src.rows(0, output.len()).as_slice());
    }

    /// Runs the networks of many cars in one call: car `k` uses genome row `rows[k]` of
    /// `genomes` (`genome_size` values per row), reads `inputs[k * inputs ..]` and writes
    /// `outputs[k * outputs ..]`.
    pub fn forward_batch(
        &mut self,
        genomes: &[f32],
        rows: &[usize],
        inputs: &[f32],
        outputs: &mut [f32],
    ) {
        let (g, n_in, n_out) = (self.genome_size, self.inputs(), self.outputs());
        for (k, &row) in rows.iter().enumerate() {
            self.forward(
                &genomes[row * g..(row + 1) * g],
                &inputs[k * n_in..(k + 1) * n_in],
                &mut outputs[k * n_out..(k + 1) * n_out],
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn genome_size_of_the_paper_network() {
        assert_eq!(genome_size(&[6, 5, 2]), 47);
        assert_eq!(genome_size(&[3, 1]), 4);
    }

    #[test]
    fn forward_matches_a_hand_computation() {
        // 2 inputs -> 2 hidden -> 1 output.
        // W1 = [[0.5, -1], [2, 0.25]], b1 = [0.1, -0.2], W2 = [[1, -0.5]], b2 = [0.3]
        let genome = [0.5, -1.0, 2.0, 0.25, 0.1, -0.2, 1.0, -0.5, 0.3];
        let x = [0.4f32, -0.8];
        let h0 = (0.5f32 * 0.4 + -1.0 * -0.8 + 0.1).tanh();
        let h1 = (2.0f32 * 0.4 + 0.25 * -0.8 - 0.2).tanh();
        let expected = (h0 - 0.5 * h1 + 0.3).tanh();
        let mut net = Mlp::new(&[2, 2, 1]).unwrap();
        let mut out = [0.0f32];
        net.forward(&genome, &x, &mut out);
        assert!((out[0] - expected).abs() < 1e-6, "{} vs {expected}", out[0]);
    }

    #[test]
    fn batch_equals_one_by_one() {
        let layers = [6, 5, 2];
        let g = genome_size(&layers);
        let genomes: Vec<f32> = (0..3 * g)
            .map(|i| ((i * 37 % 101) as f32 / 50.0) - 1.0)
            .collect();
        let inputs: Vec<f32> = (0..2 * 6).map(|i| i as f32 / 12.0).collect();
        let mut net = Mlp::new(&layers).unwrap();
        let mut batch = vec![0.0; 4];
        net.forward_batch(&genomes, &[2, 0], &inputs, &mut batch);
        let mut one = [0.0; 2];
        net.forward(&genomes[2 * g..3 * g], &inputs[..6], &mut one);
        assert_eq!(&batch[..2], &one);
        net.forward(&genomes[..g], &inputs[6..], &mut one);
        assert_eq!(&batch[2..], &one);
    }

    #[test]
    fn rejects_degenerate_layers() {
        assert!(Mlp::new(&[6]).is_err());
        assert!(Mlp::new(&[6, 0, 2]).is_err());
        assert!(Mlp::new(&[6, MAX_LAYER_SIZE + 1, 2]).is_err());
    }
}
