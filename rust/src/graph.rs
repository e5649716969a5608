//! Drivers of any feed-forward topology: NEAT's networks, compiled to node lists.
//!
//! A graph is its non-input nodes in evaluation order. Values live in slots: slots
//! `0 .. inputs` hold the inputs, slot `inputs + k` the value of node `k`. Each node is
//! `activation(bias + response * Σ weight · slot)`, the sum taken over its links in order,
//! which is how neat-python's `FeedForwardNetwork.activate` computes a node; its outputs
//! are the values of the slots the graph names. A node may read only slots evaluated
//! before it, so a graph in this form cannot hold a cycle.

use crate::error::{InputError, Result};
use crate::network::tanh;

/// Most nodes or links in one population of graphs: small enough that every index fits
/// in a `u32`, far beyond any useful population.
pub const MAX_GRAPH_ITEMS: usize = 1 << 28;

/// A node's activation, as neat-python defines it (of its argument `z`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    /// `z`.
    Identity,
    /// `tanh(2.5 z)` (neat-python's `tanh`; it clamps `2.5 z` to ±60, where the tanh
    /// is ±1 in every float anyway). Computed with [`tanh`].
    Tanh,
    /// `1 / (1 + exp(-5 z))`, `5 z` clamped to ±60 (neat-python's `sigmoid`).
    Sigmoid,
    /// `max(z, 0)`.
    Relu,
}

impl Activation {
    /// The names accepted, neat-python's.
    pub const NAMES: [&'static str; 4] = ["identity", "tanh", "sigmoid", "relu"];

    /// The activation of neat-python's name `name`.
    pub fn named(name: &str) -> Option<Self> {
        match name {
            "identity" => Some(Self::Identity),
            "tanh" => Some(Self::Tanh),
            "sigmoid" => Some(Self::Sigmoid),
            "relu" => Some(Self::Relu),
            _ => None,
        }
    }

    /// neat-python's name of the activation.
    pub fn name(self) -> &'static str {
        match self {
            Self::Identity => "identity",
            Self::Tanh => "tanh",
            Self::Sigmoid => "sigmoid",
            Self::Relu => "relu",
        }
    }

    /// The activation of `z`.
    pub fn apply(self, z: f32) -> f32 {
        match self {
            Self::Identity => z,
            Self::Tanh => tanh(2.5 * z),
            Self::Sigmoid => 1.0 / (1.0 + (-(5.0 * z).clamp(-60.0, 60.0)).exp()),
            Self::Relu => {
                if z > 0.0 {
                    z
                } else {
                    0.0
                }
            }
        }
    }
}

/// One node as it is handed over, before checking: neat-python's names for its
/// activation and aggregation, its bias and response, and its links `(slot, weight)`.
#[derive(Clone, Debug)]
pub struct NodeSpec {
    pub activation: String,
    pub aggregation: String,
    pub bias: f64,
    pub response: f64,
    pub links: Vec<(i64, f64)>,
}

/// One graph as it is handed over: its nodes in evaluation order and the slot of each
/// output.
#[derive(Clone, Debug)]
pub struct GraphSpec {
    pub nodes: Vec<NodeSpec>,
    pub outputs: Vec<i64>,
}

#[derive(Clone, Copy, Debug)]
struct Node {
    activation: Activation,
    bias: f32,
    response: f32,
    /// Its links, `links[start..end]`.
    start: u32,
    end: u32,
}

#[derive(Clone, Copy, Debug)]
struct Link {
    slot: u32,
    weight: f32,
}

/// A population of checked graphs, every graph with the same numbers of inputs and
/// outputs, stored flat: graph `g` is `nodes[node_starts[g]..node_starts[g + 1]]`.
#[derive(Clone, Debug)]
pub struct Graphs {
    inputs: usize,
    outputs: usize,
    nodes: Vec<Node>,
    links: Vec<Link>,
    node_starts: Vec<usize>,
    /// Output slots, `outputs` per graph.
    output_slots: Vec<u32>,
}

impl Graphs {
    /// Checks and stores `graphs`: names of activations and aggregations that are
    /// supported (aggregation `sum` only), finite numbers, links that read an input or an
    /// earlier node (so no cycle), `outputs` output slots that exist.
    pub fn new(inputs: usize, outputs: usize, graphs: &[GraphSpec]) -> Result<Self> {
        if !(1..=MAX_GRAPH_ITEMS).contains(&inputs) || !(1..=MAX_GRAPH_ITEMS).contains(&outputs) {
            return Err(InputError::new(format!(
                "graphs need 1 to {MAX_GRAPH_ITEMS} inputs and outputs, got {inputs} and {outputs}"
            )));
        }
        let node_total: usize = graphs.iter().map(|g| g.nodes.len()).sum();
        let link_total: usize = graphs
            .iter()
            .flat_map(|g| &g.nodes)
            .map(|n| n.links.len())
            .sum();
        if node_total.max(link_total) + inputs > MAX_GRAPH_ITEMS {
            return Err(InputError::new(format!(
                "graphs may hold at most {MAX_GRAPH_ITEMS} nodes and links in all"
            )));
        }
        let mut out = Self {
            inputs,
            outputs,
            nodes: Vec::with_capacity(node_total),
            links: Vec::with_capacity(link_total),
            node_starts: vec![0],
            output_slots: Vec::with_capacity(graphs.len() * outputs),
        };
        for (g, graph) in graphs.iter().enumerate() {
            for (k, node) in graph.nodes.iter().enumerate() {
                out.push_node(g, k, node)?;
            }
            out.node_starts.push(out.nodes.len());
            if graph.outputs.len() != outputs {
                return Err(InputError::new(format!(
                    "graph {g} names {} outputs, the graphs have {outputs}",
                    graph.outputs.len()
                )));
            }
            let slots = inputs + graph.nodes.len();
            for &slot in &graph.outputs {
                if !(0..slots as i64).contains(&slot) {
                    return Err(InputError::new(format!(
                        "graph {g} has output slot {slot}, its slots are 0 to {}",
                        slots - 1
                    )));
                }
                out.output_slots.push(slot as u32);
            }
        }
        Ok(out)
    }

    /// Checks node `k` of graph `g` and appends it.
    fn push_node(&mut self, g: usize, k: usize, node: &NodeSpec) -> Result<()> {
        let activation = Activation::named(&node.activation).ok_or_else(|| {
            InputError::new(format!(
                "graph {g} node {k}: activation {:?} is not supported (supported: {})",
                node.activation,
                Activation::NAMES.join(", ")
            ))
        })?;
        if node.aggregation != "sum" {
            return Err(InputError::new(format!(
                "graph {g} node {k}: aggregation {:?} is not supported (supported: sum)",
                node.aggregation
            )));
        }
        let finite = |what: &str, v: f64| {
            if v.is_finite() && (v as f32).is_finite() {
                Ok(v as f32)
            } else {
                Err(InputError::new(format!(
                    "graph {g} node {k}: {what} must be a finite float32, got {v:?}"
                )))
            }
        };
        let bias = finite("bias", node.bias)?;
        let response = finite("response", node.response)?;
        let start = self.links.len() as u32;
        let readable = self.inputs + k;
        for (j, &(slot, weight)) in node.links.iter().enumerate() {
            if !(0..readable as i64).contains(&slot) {
                return Err(InputError::new(format!(
                    "graph {g} node {k} link {j} reads slot {slot}, but a node reads only the \
                     {} inputs and the nodes before it (slots 0 to {}): a graph must be \
                     feed-forward, its nodes in evaluation order",
                    self.inputs,
                    readable - 1
                )));
            }
            let weight = finite(&format!("link {j} weight"), weight)?;
            self.links.push(Link {
                slot: slot as u32,
                weight,
            });
        }
        self.nodes.push(Node {
            activation,
            bias,
            response,
            start,
            end: self.links.len() as u32,
        });
        Ok(())
    }

    /// Number of graphs.
    pub fn len(&self) -> usize {
        self.node_starts.len() - 1
    }

    /// Whether there are no graphs.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Inputs of every graph.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// Outputs of every graph.
    pub fn outputs(&self) -> usize {
        self.outputs
    }

    /// Nodes of graph `g` (inputs excluded).
    pub fn nodes_of(&self, g: usize) -> usize {
        self.node_starts[g + 1] - self.node_starts[g]
    }

    /// Links of graph `g`.
    pub fn links_of(&self, g: usize) -> usize {
        let nodes = &self.nodes[self.node_starts[g]..self.node_starts[g + 1]];
        nodes.iter().map(|n| (n.end - n.start) as usize).sum()
    }

    /// Graph `g` in the form [`Self::new`] takes (its numbers exactly: float32 widened).
    pub fn spec(&self, g: usize) -> GraphSpec {
        let nodes = &self.nodes[self.node_starts[g]..self.node_starts[g + 1]];
        GraphSpec {
            nodes: nodes
                .iter()
                .map(|n| NodeSpec {
                    activation: n.activation.name().into(),
                    aggregation: "sum".into(),
                    bias: n.bias.into(),
                    response: n.response.into(),
                    links: self.links[n.start as usize..n.end as usize]
                        .iter()
                        .map(|l| (l.slot.into(), l.weight.into()))
                        .collect(),
                })
                .collect(),
            outputs: self.output_slots[g * self.outputs..(g + 1) * self.outputs]
                .iter()
                .map(|&s| s.into())
                .collect(),
        }
    }

    /// The graphs at `indices`, in that order (repeats allowed): a generation's best, or
    /// the candidates a validation drives.
    pub fn select(&self, indices: &[usize]) -> Result<Self> {
        if let Some(&i) = indices.iter().find(|&&i| i >= self.len()) {
            return Err(InputError::new(format!(
                "graph index {i} is out of range for {} graphs",
                self.len()
            )));
        }
        let specs: Vec<GraphSpec> = indices.iter().map(|&i| self.spec(i)).collect();
        Self::new(self.inputs, self.outputs, &specs)
    }

    /// Runs graph `g` on `inputs` (`self.inputs()` values), writing its outputs to
    /// `outputs`; `slots` is scratch space, reused from call to call.
    pub fn run(&self, g: usize, inputs: &[f32], slots: &mut Vec<f32>, outputs: &mut [f32]) {
        slots.clear();
        slots.extend_from_slice(&inputs[..self.inputs]);
        for node in &self.nodes[self.node_starts[g]..self.node_starts[g + 1]] {
            let sum = self.links[node.start as usize..node.end as usize]
                .iter()
                .fold(0.0f32, |s, l| s + slots[l.slot as usize] * l.weight);
            slots.push(node.activation.apply(node.bias + node.response * sum));
        }
        let named = &self.output_slots[g * self.outputs..(g + 1) * self.outputs];
        for (out, &slot) in outputs.iter_mut().zip(named) {
            *out = slots[slot as usize];
        }
    }

    /// Every graph on every row of `rows` (`inputs()` values each, finite): outputs
    /// `(graphs, rows, outputs)`, flattened.
    pub fn activate(&self, rows: &[f32]) -> Result<Vec<f32>> {
        if rows.len() % self.inputs != 0 {
            return Err(InputError::new(format!(
                "inputs must have {} values per row",
                self.inputs
            )));
        }
        if let Some(i) = rows.iter().position(|v| !v.is_finite()) {
            return Err(InputError::new(format!(
                "inputs must be finite: row {} has {}",
                i / self.inputs,
                rows[i]
            )));
        }
        let n = rows.len() / self.inputs;
        let mut out = vec![0.0f32; self.len() * n * self.outputs];
        let mut slots = Vec::new();
        for g in 0..self.len() {
            for (r, row) in rows.chunks_exact(self.inputs).enumerate() {
                let at = (g * n + r) * self.outputs;
                self.run(g, row, &mut slots, &mut out[at..at + self.outputs]);
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(activation: &str, bias: f64, links: &[(i64, f64)]) -> NodeSpec {
        NodeSpec {
            activation: activation.into(),
            aggregation: "sum".into(),
            bias,
            response: 1.0,
            links: links.to_vec(),
        }
    }

    #[test]
    fn runs_a_hand_computed_graph() {
        // 2 inputs; node 0 (slot 2) = relu(0.5 + x0 - 2 x1); node 1 (slot 3) =
        // sigmoid(-0.1 + 0.7 * slot2 + x1); outputs: slot 3 and slot 2.
        let graph = GraphSpec {
            nodes: vec![
                node("relu", 0.5, &[(0, 1.0), (1, -2.0)]),
                node("sigmoid", -0.1, &[(2, 0.7), (1, 1.0)]),
            ],
            outputs: vec![3, 2],
        };
        let graphs = Graphs::new(2, 2, &[graph]).unwrap();
        let out = graphs.activate(&[0.3, 0.1, 0.0, 1.0]).unwrap();
        let h = (0.5f64 + 0.3 - 0.2).max(0.0);
        let y = 1.0 / (1.0 + (-5.0 * (-0.1 + 0.7 * h + 0.1)).exp());
        assert!((out[0] as f64 - y).abs() < 1e-6, "{} vs {y}", out[0]);
        assert!((out[1] as f64 - h).abs() < 1e-6);
        // Second row: the relu is cut off at 0.
        assert_eq!(out[3], 0.0);
        assert_eq!(graphs.nodes_of(0), 2);
        assert_eq!(graphs.links_of(0), 4);
    }

    #[test]
    fn refuses_cycles_unknown_names_and_bad_numbers() {
        let bad = |nodes: Vec<NodeSpec>, outputs: Vec<i64>| {
            Graphs::new(2, 1, &[GraphSpec { nodes, outputs }])
                .unwrap_err()
                .0
        };
        let err = bad(vec![node("tanh", 0.0, &[(2, 1.0)])], vec![2]);
        assert!(err.contains("feed-forward"), "{err}");
        let err = bad(vec![node("sin", 0.0, &[(0, 1.0)])], vec![2]);
        assert!(err.contains("\"sin\" is not supported"), "{err}");
        let mut product = node("tanh", 0.0, &[]);
        product.aggregation = "product".into();
        let err = bad(vec![product], vec![2]);
        assert!(err.contains("aggregation \"product\""), "{err}");
        let err = bad(vec![node("tanh", f64::NAN, &[])], vec![2]);
        assert!(err.contains("bias must be a finite"), "{err}");
        let err = bad(vec![node("tanh", 0.0, &[(0, 1e39)])], vec![2]);
        assert!(err.contains("link 0 weight"), "{err}");
        let err = bad(vec![node("tanh", 0.0, &[(-1, 1.0)])], vec![2]);
        assert!(err.contains("slot -1"), "{err}");
        let err = bad(vec![node("tanh", 0.0, &[])], vec![3]);
        assert!(err.contains("output slot 3"), "{err}");
        let err = bad(vec![node("tanh", 0.0, &[])], vec![2, 2]);
        assert!(err.contains("names 2 outputs"), "{err}");
    }

    #[test]
    fn selected_graphs_are_the_same_bits() {
        let graph = |bias: f64| GraphSpec {
            nodes: vec![node("sigmoid", bias, &[(0, 0.1), (1, -0.3)])],
            outputs: vec![2, 0],
        };
        let graphs = Graphs::new(2, 2, &[graph(0.1), graph(-0.7), graph(1.3)]).unwrap();
        let picked = graphs.select(&[2, 0, 2]).unwrap();
        let rows = [0.25, 0.5, -1.0, 3.0];
        let (all, some) = (
            graphs.activate(&rows).unwrap(),
            picked.activate(&rows).unwrap(),
        );
        assert_eq!(&some[..4], &all[8..]);
        assert_eq!(&some[4..8], &all[..4]);
        assert_eq!(&some[8..], &all[8..]);
        assert_eq!(picked.spec(1).nodes[0].bias, 0.1f32 as f64);
        assert!(graphs.select(&[3]).unwrap_err().0.contains("index 3"));
    }

    #[test]
    fn activations_follow_neat_python() {
        let z = 0.3f32;
        assert_eq!(Activation::Identity.apply(z), z);
        assert!((Activation::Tanh.apply(z) as f64 - (0.75f64).tanh()).abs() < 1e-6);
        assert_eq!(Activation::Relu.apply(-z), 0.0);
        assert_eq!(Activation::Sigmoid.apply(-100.0), 1.0 / (1.0 + 60f32.exp()));
    }
}
