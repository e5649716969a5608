//! Behaviour cloning: an MLP fitted to a teacher's commands, so that evolution can start
//! from a driver that already does what a hand-written one does (see
//! `gacar.imitation`).
//!
//! Both halves use the cars' own arithmetic and nothing that depends on the machine or
//! the thread count: [`outputs`] runs the networks exactly as a car's [`Brains`] do, and
//! [`fit`] is plain single-threaded `f32` arithmetic in a fixed order (the network's
//! [`tanh`], mini-batch Adam over batches taken in a fixed stride), so a fit of the same
//! data gives the same genome bit for bit on every machine.

use crate::error::{InputError, Result};
use crate::network::{tanh, Mlp, LANES};

/// Most passes over the data one fit makes.
pub const MAX_EPOCHS: usize = 10_000;

/// Adam's decay rates and the guard of its division (Kingma & Ba's defaults).
const BETA1: f32 = 0.9;
const BETA2: f32 = 0.999;
const EPSILON: f32 = 1e-8;

/// How a fit runs: `epochs` passes over the rows in batches of about `batch` rows, each
/// batch one Adam step of `learning_rate`.
#[derive(Clone, Debug, PartialEq)]
pub struct Fitting {
    pub epochs: usize,
    pub batch: usize,
    pub learning_rate: f32,
}

impl Fitting {
    /// Fails unless the epochs are 1 to [`MAX_EPOCHS`], the batch at least one row and
    /// the learning rate in (0, 1].
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_EPOCHS).contains(&self.epochs) {
            return Err(InputError::new(format!(
                "epochs must be 1 to {MAX_EPOCHS}, got {}",
                self.epochs
            )));
        }
        if self.batch == 0 {
            return Err(InputError::new("batch must be at least 1 row, got 0"));
        }
        if !(self.learning_rate > 0.0 && self.learning_rate <= 1.0) {
            return Err(InputError::new(format!(
                "learning_rate must be in (0, 1], got {}",
                self.learning_rate
            )));
        }
        Ok(())
    }
}

/// Fails unless `genome` fits `mlp` and `inputs` holds whole rows of finite values;
/// returns the number of rows.
fn check(mlp: &Mlp, genome: &[f32], inputs: &[f32]) -> Result<usize> {
    if genome.len() != mlp.genome_size() {
        return Err(InputError::new(format!(
            "genome must hold {} values for layers {:?}, got {}",
            mlp.genome_size(),
            mlp.layers(),
            genome.len()
        )));
    }
    if !genome.iter().all(|v| v.is_finite()) {
        return Err(InputError::new("genome must hold finite values"));
    }
    if inputs.len() % mlp.inputs() != 0 || !inputs.iter().all(|v| v.is_finite()) {
        return Err(InputError::new(format!(
            "inputs must be rows of {} finite values",
            mlp.inputs()
        )));
    }
    Ok(inputs.len() / mlp.inputs())
}

/// The outputs of the network `genome` for each row of `inputs` (rows × outputs, row
/// after row), computed as a car's network computes them.
pub fn outputs(mlp: &Mlp, genome: &[f32], inputs: &[f32]) -> Result<Vec<f32>> {
    let rows = check(mlp, genome, inputs)?;
    let (n_in, n_out) = (mlp.inputs(), mlp.outputs());
    let mut brains = mlp.brains(&genome.repeat(LANES), LANES);
    let mut out = Vec::with_capacity(rows * n_out);
    for block in inputs.chunks(LANES * n_in) {
        let cars = block.len() / n_in;
        for (car, row) in block.chunks_exact(n_in).enumerate() {
            brains.set_inputs(car, row);
        }
        brains.forward();
        for car in 0..cars {
            out.extend((0..n_out).map(|k| brains.output(car, k)));
        }
    }
    Ok(out)
}

/// `genome` after fitting its network to `targets` (rows × outputs) for `inputs` by least
/// squares: mini-batch Adam as `fitting` says. Batch `b` of epoch `e` holds the rows
/// `r ≡ b + e (mod batches)`, so every batch samples the whole data set (consecutive
/// rows of a drive are alike) and every epoch visits each row once.
pub fn fit(
    mlp: &Mlp,
    genome: &[f32],
    inputs: &[f32],
    targets: &[f32],
    fitting: &Fitting,
) -> Result<Vec<f32>> {
    fitting.validate()?;
    let rows = check(mlp, genome, inputs)?;
    if rows == 0 || targets.len() != rows * mlp.outputs() {
        return Err(InputError::new(format!(
            "targets must be one row of {} values for each of the {rows} input rows (at least one)",
            mlp.outputs()
        )));
    }
    if !targets.iter().all(|v| v.is_finite()) {
        return Err(InputError::new("targets must be finite"));
    }
    let batches = rows.div_ceil(fitting.batch);
    let mut net = Backprop::new(mlp, genome.to_vec());
    let mut adam = Adam::new(genome.len(), fitting.learning_rate);
    let (n_in, n_out) = (mlp.inputs(), mlp.outputs());
    for epoch in 0..fitting.epochs {
        for batch in 0..batches {
            net.gradient.fill(0.0);
            let first = (batch + epoch) % batches;
            let members = (first..rows).step_by(batches);
            let count = members.len() as f32;
            for row in members {
                net.add_gradient(
                    &inputs[row * n_in..(row + 1) * n_in],
                    &targets[row * n_out..(row + 1) * n_out],
                );
            }
            net.gradient.iter_mut().for_each(|g| *g /= count);
            adam.step(&mut net.genome, &net.gradient);
        }
    }
    Ok(net.genome)
}

/// A network's genome, its loss gradient and the activations of one row, for back
/// propagation of the squared error `½ Σ (y − target)²`.
struct Backprop {
    layers: Vec<usize>,
    genome: Vec<f32>,
    gradient: Vec<f32>,
    /// The values of every layer for the current row (inputs first).
    values: Vec<Vec<f32>>,
    /// The error's derivative by each neuron's sum, layer after layer (inputs excluded).
    deltas: Vec<Vec<f32>>,
}

impl Backprop {
    fn new(mlp: &Mlp, genome: Vec<f32>) -> Self {
        let layers = mlp.layers().to_vec();
        Self {
            gradient: vec![0.0; genome.len()],
            genome,
            values: layers.iter().map(|&n| vec![0.0; n]).collect(),
            deltas: layers[1..].iter().map(|&n| vec![0.0; n]).collect(),
            layers,
        }
    }

    /// Where layer `l`'s weights (out × in, row-major) and biases start in the genome.
    fn offsets(&self) -> Vec<usize> {
        let mut offsets = vec![0];
        for w in self.layers.windows(2) {
            offsets.push(offsets[offsets.len() - 1] + w[1] * (w[0] + 1));
        }
        offsets
    }

    /// Adds the gradient of one row's squared error to `gradient`.
    fn add_gradient(&mut self, input: &[f32], target: &[f32]) {
        let offsets = self.offsets();
        self.values[0].copy_from_slice(input);
        for l in 0..self.layers.len() - 1 {
            let (n_in, n_out) = (self.layers[l], self.layers[l + 1]);
            let (weights, biases) = self.genome[offsets[l]..offsets[l + 1]].split_at(n_out * n_in);
            let (before, after) = self.values.split_at_mut(l + 1);
            for ((y, row), bias) in after[0]
                .iter_mut()
                .zip(weights.chunks_exact(n_in))
                .zip(biases)
            {
                let mut sum = *bias;
                for (w, x) in row.iter().zip(&before[l]) {
                    sum += w * x;
                }
                *y = tanh(sum);
            }
        }
        let last = self.layers.len() - 1;
        for ((d, y), t) in self.deltas[last - 1]
            .iter_mut()
            .zip(&self.values[last])
            .zip(target)
        {
            *d = (y - t) * (1.0 - y * y);
        }
        for l in (0..last).rev() {
            let (n_in, n_out) = (self.layers[l], self.layers[l + 1]);
            let (weights, biases) =
                self.gradient[offsets[l]..offsets[l + 1]].split_at_mut(n_out * n_in);
            for ((row, bias), d) in weights
                .chunks_exact_mut(n_in)
                .zip(biases)
                .zip(&self.deltas[l])
            {
                *bias += d;
                for (g, x) in row.iter_mut().zip(&self.values[l]) {
                    *g += d * x;
                }
            }
            if l > 0 {
                let w = &self.genome[offsets[l]..offsets[l] + n_out * n_in];
                let (below, above) = self.deltas.split_at_mut(l);
                for (i, d) in below[l - 1].iter_mut().enumerate() {
                    let mut back = 0.0;
                    for (o, delta) in above[0].iter().enumerate() {
                        back += w[o * n_in + i] * delta;
                    }
                    let x = self.values[l][i];
                    *d = back * (1.0 - x * x);
                }
            }
        }
    }
}

/// Adam's moment estimates for each gene.
struct Adam {
    rate: f32,
    steps: i32,
    mean: Vec<f32>,
    square: Vec<f32>,
}

impl Adam {
    fn new(genes: usize, rate: f32) -> Self {
        Self {
            rate,
            steps: 0,
            mean: vec![0.0; genes],
            square: vec![0.0; genes],
        }
    }

    /// One step of `genome` against `gradient`.
    fn step(&mut self, genome: &mut [f32], gradient: &[f32]) {
        self.steps = self.steps.saturating_add(1);
        let mean_scale = 1.0 / (1.0 - BETA1.powi(self.steps));
        let square_scale = 1.0 / (1.0 - BETA2.powi(self.steps));
        for (((w, g), m), v) in genome
            .iter_mut()
            .zip(gradient)
            .zip(&mut self.mean)
            .zip(&mut self.square)
        {
            *m = BETA1 * *m + (1.0 - BETA1) * g;
            *v = BETA2 * *v + (1.0 - BETA2) * g * g;
            *w -= self.rate * (*m * mean_scale) / ((*v * square_scale).sqrt() + EPSILON);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fitting(epochs: usize) -> Fitting {
        Fitting {
            epochs,
            batch: 16,
            learning_rate: 0.01,
        }
    }

    /// 200 rows of two inputs on a grid over [0, 1]².
    fn grid() -> Vec<f32> {
        (0..200)
            .flat_map(|i| [(i % 20) as f32 / 19.0, (i / 20) as f32 / 9.0])
            .collect()
    }

    /// The grid and the outputs of the network `teacher` for it.
    fn teacher_data(teacher: &[f32], mlp: &Mlp) -> (Vec<f32>, Vec<f32>) {
        let inputs = grid();
        let targets = outputs(mlp, teacher, &inputs).unwrap();
        (inputs, targets)
    }

    fn squared_error(mlp: &Mlp, genome: &[f32], inputs: &[f32], targets: &[f32]) -> f32 {
        let got = outputs(mlp, genome, inputs).unwrap();
        got.iter()
            .zip(targets)
            .map(|(a, b)| (a - b) * (a - b))
            .sum()
    }

    #[test]
    fn outputs_are_the_networks_forward_pass() {
        // One neuron: tanh(0.3 + 0.5 x0 - 1 x1).
        let mlp = Mlp::new(&[2, 1]).unwrap();
        let genome = [0.5, -1.0, 0.3];
        let inputs: Vec<f32> = (0..19)
            .flat_map(|i| [i as f32 * 0.1, 1.0 - i as f32 * 0.05])
            .collect();
        let got = outputs(&mlp, &genome, &inputs).unwrap();
        assert_eq!(got.len(), 19);
        for (row, y) in inputs.chunks_exact(2).zip(&got) {
            assert_eq!(*y, tanh(0.3 + 0.5 * row[0] - row[1]));
        }
    }

    #[test]
    fn a_fit_approaches_the_teacher_network() {
        let mlp = Mlp::new(&[2, 4, 2]).unwrap();
        let teacher: Vec<f32> = (0..mlp.genome_size())
            .map(|i| ((i * 7 % 11) as f32 - 5.0) / 4.0)
            .collect();
        let (inputs, targets) = teacher_data(&teacher, &mlp);
        let start = vec![0.1; mlp.genome_size()];
        let before = squared_error(&mlp, &start, &inputs, &targets);
        let fitted = fit(&mlp, &start, &inputs, &targets, &fitting(300)).unwrap();
        let after = squared_error(&mlp, &fitted, &inputs, &targets);
        assert!(after < before / 20.0, "{before} -> {after}");
    }

    #[test]
    fn a_fit_is_the_same_every_time() {
        let mlp = Mlp::new(&[2, 3, 1]).unwrap();
        let inputs = grid();
        let targets: Vec<f32> = inputs
            .chunks_exact(2)
            .map(|r| (r[0] - r[1]) * 0.5)
            .collect();
        let start = vec![0.2; mlp.genome_size()];
        let a = fit(&mlp, &start, &inputs, &targets, &fitting(5)).unwrap();
        let b = fit(&mlp, &start, &inputs, &targets, &fitting(5)).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, start);
    }

    #[test]
    fn bad_input_names_what_is_wrong() {
        let mlp = Mlp::new(&[2, 1]).unwrap();
        let err = |r: Result<Vec<f32>>| r.unwrap_err().0;
        assert!(err(outputs(&mlp, &[0.0; 2], &[0.0; 2])).contains("genome must hold 3"));
        assert!(err(outputs(&mlp, &[0.0; 3], &[0.0; 3])).contains("rows of 2"));
        assert!(err(outputs(&mlp, &[f32::NAN, 0.0, 0.0], &[0.0; 2])).contains("finite"));
        let good = fitting(1);
        assert!(err(fit(&mlp, &[0.0; 3], &[0.0; 2], &[0.0; 2], &good)).contains("targets"));
        assert!(err(fit(&mlp, &[0.0; 3], &[], &[], &good)).contains("at least one"));
        assert!(err(fit(&mlp, &[0.0; 3], &[0.0; 2], &[f32::INFINITY], &good)).contains("finite"));
        let zero = Fitting {
            epochs: 0,
            ..good.clone()
        };
        assert!(err(fit(&mlp, &[0.0; 3], &[0.0; 2], &[0.0], &zero)).contains("epochs"));
        let rate = Fitting {
            learning_rate: 2.0,
            ..good
        };
        assert!(err(fit(&mlp, &[0.0; 3], &[0.0; 2], &[0.0], &rate)).contains("learning_rate"));
    }
}
