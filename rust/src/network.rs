//! The drivers' brains: multilayer perceptrons with tanh on every layer.
//!
//! A genome is one `f32` vector holding every layer in turn as
//! `[W1 (row-major, out × in), b1, W2, b2, …]`, so layers `(6, 5, 2)` take
//! `5·6 + 5 + 2·5 + 2 = 47` values. Output 0 is the throttle, output 1 the steer. The
//! networks of a shard run [`LANES`] cars at a time ([`Brains`]), with a tanh of plain
//! arithmetic ([`tanh`]).

use nalgebra::DMatrixView;

use crate::cpu;
use crate::error::{InputError, Result};

/// Largest layer accepted, and most layers: far beyond any useful driver, small enough
/// that no size computation overflows and no allocation runs away.
pub const MAX_LAYER_SIZE: usize = 100_000;
/// Most layers accepted (inputs and outputs included).
pub const MAX_LAYERS: usize = 1_000;

/// Cars whose networks run side by side, one per lane: eight f32 lanes fill an AVX
/// register (two SSE ones), and the compiler vectorises loops over a lane array.
pub const LANES: usize = 8;

/// One value per lane.
type Lanes = [f32; LANES];

/// Number of genome values of a network with these layer sizes (see [`Mlp::new`] for the
/// sizes accepted).
pub fn genome_size(layers: &[usize]) -> usize {
    layers.windows(2).map(|w| w[1] * w[0] + w[1]).sum()
}

/// tanh by Eigen's rational approximation (numerator of degree 13, denominator of degree
/// 6, on inputs clamped to ±7.905; `x` itself below 0.0004 in magnitude), plain arithmetic
/// that vectorises, where libm's `tanhf` is a call per neuron. Its error against the exact
/// tanh is at most [`TANH_MAX_ERROR`] over every finite f32 (the test checks), its result
/// lies in [-1, 1], it is odd, and NaN stays NaN.
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    const CLAMP: f32 = 7.905_311;
    const TINY: f32 = 0.0004;
    const ALPHA: [f32; 7] = [
        -2.760_768_5e-16,
        2.000_188e-13,
        -8.604_672e-11,
        5.122_297e-8,
        1.485_722_4e-5,
        6.372_619_3e-4,
        4.893_524_6e-3,
    ];
    const BETA: [f32; 4] = [1.198_258_4e-6, 1.185_347_1e-4, 2.268_434_6e-3, 4.893_525e-3];
    let clamped = x.clamp(-CLAMP, CLAMP);
    let x2 = clamped * clamped;
    let p = ALPHA[1..].iter().fold(ALPHA[0], |p, &a| p * x2 + a) * clamped;
    let q = BETA[1..].iter().fold(BETA[0], |q, &b| q * x2 + b);
    if x.abs() < TINY {
        x
    } else {
        p / q
    }
}

/// A bound on the absolute difference between [`tanh`] and the exact tanh over all finite
/// f32 inputs: a pass over every f32 below 8 in magnitude (beyond, the result is exactly
/// ±1) found at most 4.68e-7, at x ≈ 5.952 (8 units in the last place of a result near 1),
/// 1/17,000 of a command step (1/127).
pub const TANH_MAX_ERROR: f64 = 5.0e-7;

/// A network shape: two to [`MAX_LAYERS`] layer sizes, inputs first, outputs last.
#[derive(Clone, Debug)]
pub struct Mlp {
    layers: Vec<usize>,
    genome_size: usize,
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
        Ok(Self {
            layers: layers.to_vec(),
            genome_size: genome_size(layers),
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

    /// The networks of `cars` cars whose genomes are consecutive rows of `genomes`
    /// (`genome_size` values each), laid out to run [`LANES`] at a time.
    pub fn brains(&self, genomes: &[f32], cars: usize) -> Brains {
        let g = self.genome_size;
        let blocks = cars.div_ceil(LANES);
        // Each genome row is a column of this (genes × cars) matrix; a block's transpose,
        // column-major, lists every gene's value for the block's cars side by side.
        let by_car = DMatrixView::from_slice(&genomes[..cars * g], g, cars);
        let mut weights = vec![[0.0; LANES]; blocks * g];
        for (block, slots) in weights.chunks_exact_mut(g).enumerate() {
            let first = block * LANES;
            let lanes = LANES.min(cars - first);
            let genes = by_car.columns(first, lanes).transpose();
            for (gene, slot) in slots.iter_mut().enumerate() {
                slot[..lanes].copy_from_slice(genes.column(gene).as_slice());
            }
        }
        let widest = *self.layers.iter().max().unwrap_or(&0);
        Brains {
            layers: self.layers.clone(),
            genome_size: g,
            slot_of: (0..cars).collect(),
            car_at: (0..cars).collect(),
            live: cars,
            weights,
            inputs: vec![[0.0; LANES]; blocks * self.inputs()],
            outputs: vec![[0.0; LANES]; blocks * self.outputs()],
            scratch: [vec![[0.0; LANES]; widest], vec![[0.0; LANES]; widest]],
        }
    }
}

/// The networks of a group of cars, [`LANES`] cars per block: weights, inputs and outputs
/// are stored value by value with the block's cars side by side, so that one pass of the
/// arithmetic computes a neuron for every car of the block. Each car's result is the one
/// it gets alone: lanes never mix, so a car's lane (its slot) may change. The cars still
/// driving hold the first slots ([`Self::retire`]), so that a pass runs only the blocks
/// they fill: in a generation of random genomes most cars stop early, and a block of the
/// stopped cars' slots would mostly hold idle lanes.
#[derive(Clone, Debug)]
pub struct Brains {
    layers: Vec<usize>,
    genome_size: usize,
    /// `slot_of[car]`: the slot (`block * LANES + lane`) holding the car's network.
    slot_of: Vec<usize>,
    /// `car_at[slot]`: the car whose network the slot holds.
    car_at: Vec<usize>,
    /// The slots `0..live` hold the cars not retired.
    live: usize,
    /// `weights[block * genome_size + gene][lane]`.
    weights: Vec<Lanes>,
    /// `inputs[block * inputs + k][lane]`.
    inputs: Vec<Lanes>,
    /// `outputs[block * outputs + k][lane]`.
    outputs: Vec<Lanes>,
    scratch: [Vec<Lanes>; 2],
}

impl Brains {
    /// Sets the inputs of car `car`.
    pub fn set_inputs(&mut self, car: usize, values: &[f32]) {
        let n_in = self.layers[0];
        let slot = self.slot_of[car];
        let (block, lane) = (slot / LANES, slot % LANES);
        for (slot, &v) in self.inputs[block * n_in..(block + 1) * n_in]
            .iter_mut()
            .zip(values)
        {
            slot[lane] = v;
        }
    }

    /// Output `k` of car `car` after the last [`Self::forward`] that ran it.
    pub fn output(&self, car: usize, k: usize) -> f32 {
        let n_out = self.layers[self.layers.len() - 1];
        let slot = self.slot_of[car];
        self.outputs[slot / LANES * n_out + k][slot % LANES]
    }

    /// Leaves car `car` out of the passes to come (a car that has stopped driving): the
    /// last car not retired takes its slot, weights and all, so that the cars still run
    /// fill the first blocks. Retiring a retired car does nothing.
    pub fn retire(&mut self, car: usize) {
        let slot = self.slot_of[car];
        if slot >= self.live {
            return;
        }
        self.live -= 1;
        let (last, other) = (self.live, self.car_at[self.live]);
        let g = self.genome_size;
        let (b, l) = (slot / LANES, slot % LANES);
        let (last_b, last_l) = (last / LANES, last % LANES);
        for gene in 0..g {
            let value = self.weights[b * g + gene][l];
            self.weights[b * g + gene][l] = self.weights[last_b * g + gene][last_l];
            self.weights[last_b * g + gene][last_l] = value;
        }
        (self.slot_of[car], self.slot_of[other]) = (last, slot);
        (self.car_at[slot], self.car_at[last]) = (other, car);
    }

    /// Runs the networks of the cars not retired, block by block: each neuron is
    /// `tanh(bias + w_0 x_0 + w_1 x_1 + …)`, summed in that order.
    pub fn forward(&mut self) {
        #[cfg(target_arch = "x86_64")]
        if cpu::has_avx2() {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.forward_avx2() };
        }
        self.forward_blocks();
    }

    /// [`Self::forward`] compiled for AVX2 ([`cpu`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn forward_avx2(&mut self) {
        self.forward_blocks();
    }

    /// [`Self::forward`]'s work, inlined into each of its copies.
    #[inline(always)]
    fn forward_blocks(&mut self) {
        let (g, n_in) = (self.genome_size, self.layers[0]);
        let n_out = self.layers[self.layers.len() - 1];
        for block in 0..self.live.div_ceil(LANES) {
            let genome = &self.weights[block * g..(block + 1) * g];
            let [a, b] = &mut self.scratch;
            a[..n_in].copy_from_slice(&self.inputs[block * n_in..(block + 1) * n_in]);
            let (mut src, mut dst) = (a, b);
            let mut offset = 0;
            for w in self.layers.windows(2) {
                let (n_in, n_out) = (w[0], w[1]);
                let (rows, biases) =
                    genome[offset..offset + n_out * (n_in + 1)].split_at(n_out * n_in);
                offset += n_out * (n_in + 1);
                for ((y, row), bias) in dst.iter_mut().zip(rows.chunks_exact(n_in)).zip(biases) {
                    let mut sum = *bias;
                    for (weight, x) in row.iter().zip(&src[..n_in]) {
                        for lane in 0..LANES {
                            sum[lane] += weight[lane] * x[lane];
                        }
                    }
                    for lane in 0..LANES {
                        y[lane] = tanh(sum[lane]);
                    }
                }
                std::mem::swap(&mut src, &mut dst);
            }
            self.outputs[block * n_out..(block + 1) * n_out].copy_from_slice(&src[..n_out]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Outputs of car `car` of `genomes` run alone through `layers`, the hand's way.
    fn outputs_of(
        layers: &[usize],
        genomes: &[f32],
        cars: usize,
        inputs: &[Vec<f32>],
    ) -> Vec<Vec<f32>> {
        let mlp = Mlp::new(layers).unwrap();
        let mut brains = mlp.brains(genomes, cars);
        for (car, x) in inputs.iter().enumerate() {
            brains.set_inputs(car, x);
        }
        brains.forward();
        (0..cars)
            .map(|car| (0..mlp.outputs()).map(|k| brains.output(car, k)).collect())
            .collect()
    }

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
        let x = [0.4f64, -0.8];
        let h0 = (0.1 + 0.5 * x[0] - x[1]).tanh();
        let h1 = (-0.2 + 2.0 * x[0] + 0.25 * x[1]).tanh();
        let expected = (0.3 + h0 - 0.5 * h1).tanh();
        let out = outputs_of(&[2, 2, 1], &genome, 1, &[vec![0.4, -0.8]]);
        assert!(
            (out[0][0] as f64 - expected).abs() < 1e-6,
            "{} vs {expected}",
            out[0][0]
        );
    }

    #[test]
    fn a_cars_outputs_do_not_depend_on_its_block_mates() {
        // 19 cars fill two blocks and part of a third; each car's outputs must be the bits
        // it gets alone in lane 0 of a block of its own.
        let layers = [6, 5, 2];
        let g = genome_size(&layers);
        let cars = 19;
        let genomes: Vec<f32> = (0..cars * g)
            .map(|i| ((i * 37 % 101) as f32 / 25.0) - 2.0)
            .collect();
        let inputs: Vec<Vec<f32>> = (0..cars)
            .map(|c| {
                (0..6)
                    .map(|k| ((c * 7 + k * 3) % 11) as f32 / 10.0)
                    .collect()
            })
            .collect();
        let together = outputs_of(&layers, &genomes, cars, &inputs);
        for car in 0..cars {
            let alone = outputs_of(
                &layers,
                &genomes[car * g..(car + 1) * g],
                1,
                &inputs[car..=car],
            );
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&together[car]), bits(&alone[0]), "car {car}");
        }
    }

    #[test]
    fn retired_cars_are_not_run_and_the_others_keep_their_networks() {
        // Car c computes tanh(w_c x + b_c) with its own weight and bias.
        let cars = 20;
        let genomes: Vec<f32> = (0..cars)
            .flat_map(|c| [c as f32 / 10.0 - 1.0, c as f32 / 50.0])
            .collect();
        let mut brains = Mlp::new(&[1, 1]).unwrap().brains(&genomes, cars);
        let retired = [0, 7, 8, 19, 3, 9, 10, 11, 12, 13, 14, 15];
        for &car in &retired {
            brains.retire(car);
        }
        brains.retire(7);
        for car in 0..cars {
            brains.set_inputs(car, &[0.5]);
        }
        brains.forward();
        for car in 0..cars {
            let want = if retired.contains(&car) {
                0.0
            } else {
                let (w, b) = (genomes[2 * car], genomes[2 * car + 1]);
                tanh(b + w * 0.5)
            };
            assert_eq!(brains.output(car, 0).to_bits(), want.to_bits(), "car {car}");
        }
        // Eight cars are left: one block runs.
        assert_eq!(brains.live.div_ceil(LANES), 1);
    }

    /// Every `stride`-th f32 bit pattern, then the special values and the clamp's edges.
    fn tanh_inputs(stride: u32) -> impl Iterator<Item = f32> {
        let specials = [
            0.0f32,
            -0.0,
            0.0004,
            -0.0004,
            7.905_311,
            8.0,
            1e-45,
            f32::MAX,
            f32::MIN,
        ];
        (0..=u32::MAX / stride)
            .map(move |k| f32::from_bits(k * stride))
            .chain(specials)
            .chain((0..200_000).map(|k| k as f32 * 5e-5 - 5.0))
    }

    #[test]
    fn tanh_is_within_its_error_bound_over_every_finite_float() {
        let mut worst = 0.0f64;
        for x in tanh_inputs(4099).filter(|x| x.is_finite()) {
            let y = tanh(x);
            assert!((-1.0..=1.0).contains(&y), "tanh({x}) = {y} outside [-1, 1]");
            assert_eq!(tanh(-x).to_bits(), (-y).to_bits(), "not odd at {x}");
            worst = worst.max((y as f64 - (x as f64).tanh()).abs());
        }
        assert!(worst <= TANH_MAX_ERROR, "worst error {worst:e}");
        // The bound is tight enough to say something: libm-grade, not a loose curve fit.
        assert!(
            worst > TANH_MAX_ERROR / 10.0,
            "bound {TANH_MAX_ERROR:e} is loose: {worst:e}"
        );
    }

    #[test]
    fn tanh_of_the_non_finite() {
        assert_eq!(tanh(f32::INFINITY), tanh(f32::MAX));
        assert_eq!(tanh(f32::NEG_INFINITY), tanh(f32::MIN));
        assert!(tanh(f32::NAN).is_nan());
    }

    #[test]
    fn rejects_degenerate_layers() {
        assert!(Mlp::new(&[6]).is_err());
        assert!(Mlp::new(&[6, 0, 2]).is_err());
        assert!(Mlp::new(&[6, MAX_LAYER_SIZE + 1, 2]).is_err());
    }
}
