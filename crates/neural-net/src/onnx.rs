//! Reads a multilayer perceptron out of an ONNX file, so a policy exported from PyTorch
//! (`torch.onnx.export` of an `nn.Sequential` of `Linear` and `ELU`) runs on the same
//! [`Mlp`] forward pass as weights from safetensors.
//!
//! ONNX is protobuf; the handful of fields needed here (ModelProto.graph, GraphProto nodes,
//! initializers and inputs, NodeProto, AttributeProto, TensorProto) are decoded by a small
//! wire-format reader rather than a general protobuf or ONNX runtime crate: the graph is
//! only accepted when it is a chain of dense layers with ELU between them, so nothing else
//! needs interpreting, and the policy keeps one forward pass whatever format it came in.
//! Supported operators: Gemm (any alpha/beta, transB 0 or 1), MatMul followed by Add,
//! Elu (alpha 1), Identity, Flatten and Constant (weights stored as constants).

use std::collections::HashMap;

use nalgebra::{DMatrix, DVector};

use crate::Mlp;

/// Why an ONNX file could not be used as an MLP.
#[derive(Debug, thiserror::Error)]
pub enum OnnxError {
    #[error("not a valid ONNX (protobuf) file: {0}")]
    Wire(String),
    #[error("the model has no graph")]
    NoGraph,
    #[error("node `{node}` ({op}): {why}")]
    Node {
        node: String,
        op: String,
        why: String,
    },
    #[error("tensor `{name}`: {why}")]
    Tensor { name: String, why: String },
    #[error("the graph is not a dense/ELU chain: {0}")]
    Structure(String),
    #[error("layer sizes {found:?}, expected {expected:?}")]
    Shape {
        found: Vec<usize>,
        expected: Vec<usize>,
    },
}

// ---- protobuf wire format -------------------------------------------------------------

#[derive(Clone, Copy)]
enum Field<'a> {
    Varint(u64),
    Fixed64,
    Bytes(&'a [u8]),
    Fixed32(u32),
}

struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }

    fn varint(&mut self) -> Result<u64, OnnxError> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = *self
                .buf
                .get(self.pos)
                .ok_or_else(|| OnnxError::Wire("truncated varint".into()))?;
            self.pos += 1;
            v |= u64::from(b & 0x7f) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err(OnnxError::Wire("varint longer than 10 bytes".into()))
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], OnnxError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or_else(|| OnnxError::Wire("field runs past the end".into()))?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    /// The next (field number, value), or None at the end.
    fn next(&mut self) -> Result<Option<(u64, Field<'a>)>, OnnxError> {
        if self.pos >= self.buf.len() {
            return Ok(None);
        }
        let key = self.varint()?;
        let number = key >> 3;
        let field = match key & 7 {
            0 => Field::Varint(self.varint()?),
            1 => {
                self.take(8)?;
                Field::Fixed64
            }
            2 => {
                let n = self.varint()? as usize;
                Field::Bytes(self.take(n)?)
            }
            5 => Field::Fixed32(u32::from_le_bytes(self.take(4)?.try_into().unwrap())),
            t => return Err(OnnxError::Wire(format!("unsupported wire type {t}"))),
        };
        Ok(Some((number, field)))
    }
}

fn string(f: Field<'_>) -> Result<String, OnnxError> {
    match f {
        Field::Bytes(b) => std::str::from_utf8(b)
            .map(str::to_owned)
            .map_err(|_| OnnxError::Wire("a name is not UTF-8".into())),
        _ => Err(OnnxError::Wire("expected a string".into())),
    }
}

fn bytes(f: Field<'_>) -> Result<&[u8], OnnxError> {
    match f {
        Field::Bytes(b) => Ok(b),
        _ => Err(OnnxError::Wire("expected a length-delimited field".into())),
    }
}

fn int(f: Field<'_>) -> Result<i64, OnnxError> {
    match f {
        Field::Varint(v) => Ok(v as i64),
        _ => Err(OnnxError::Wire("expected an integer".into())),
    }
}

/// Repeated int64: packed or one by one.
fn push_ints(f: Field<'_>, out: &mut Vec<i64>) -> Result<(), OnnxError> {
    match f {
        Field::Varint(v) => out.push(v as i64),
        Field::Bytes(b) => {
            let mut r = Reader::new(b);
            while r.pos < b.len() {
                out.push(r.varint()? as i64);
            }
        }
        _ => return Err(OnnxError::Wire("expected integers".into())),
    }
    Ok(())
}

/// Repeated float: packed or one by one.
fn push_floats(f: Field<'_>, out: &mut Vec<f32>) -> Result<(), OnnxError> {
    match f {
        Field::Fixed32(v) => out.push(f32::from_bits(v)),
        Field::Bytes(b) if b.len() % 4 == 0 => out.extend(
            b.chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().unwrap())),
        ),
        _ => return Err(OnnxError::Wire("expected floats".into())),
    }
    Ok(())
}

// ---- the ONNX messages used ----------------------------------------------------------

const FLOAT: i64 = 1;
const EXTERNAL: i64 = 1;

#[derive(Debug, Default)]
struct Tensor {
    name: String,
    dims: Vec<usize>,
    data: Vec<f32>,
}

fn tensor(buf: &[u8]) -> Result<Tensor, OnnxError> {
    let mut dims = Vec::new();
    let (mut name, mut data_type, mut location) = (String::new(), 0, 0);
    let (mut floats, mut raw): (Vec<f32>, Option<&[u8]>) = (Vec::new(), None);
    let mut r = Reader::new(buf);
    while let Some((n, f)) = r.next()? {
        match n {
            1 => push_ints(f, &mut dims)?,
            2 => data_type = int(f)?,
            4 => push_floats(f, &mut floats)?,
            8 => name = string(f)?,
            9 => raw = Some(bytes(f)?),
            14 => location = int(f)?,
            _ => {}
        }
    }
    let fail = |why: String| OnnxError::Tensor {
        name: name.clone(),
        why,
    };
    if location == EXTERNAL {
        return Err(fail(
            "its data is in an external file (export with the weights inside the .onnx)".into(),
        ));
    }
    if data_type != FLOAT {
        return Err(fail(format!("data type {data_type}, expected 1 (float32)")));
    }
    let dims: Vec<usize> = dims
        .iter()
        .map(|&d| usize::try_from(d).map_err(|_| fail(format!("negative dimension {d}"))))
        .collect::<Result<_, _>>()?;
    let data = match raw {
        Some(b) if b.len() % 4 == 0 => b
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect(),
        Some(b) => return Err(fail(format!("raw data of {} bytes", b.len()))),
        None => floats,
    };
    // A shape whose product overflows is no tensor (a fuzzed file's dims panicked here).
    let count = dims
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .ok_or_else(|| fail(format!("shape {dims:?} has more values than memory")))?;
    if data.len() != count {
        return Err(fail(format!(
            "{} values for shape {dims:?} ({count} expected)",
            data.len()
        )));
    }
    Ok(Tensor { name, dims, data })
}

#[derive(Debug, Default)]
struct Attribute {
    name: String,
    f: Option<f32>,
    i: Option<i64>,
    t: Option<Tensor>,
}

fn attribute(buf: &[u8]) -> Result<Attribute, OnnxError> {
    let mut a = Attribute::default();
    let mut r = Reader::new(buf);
    while let Some((n, f)) = r.next()? {
        match (n, f) {
            (1, f) => a.name = string(f)?,
            (2, Field::Fixed32(v)) => a.f = Some(f32::from_bits(v)),
            (3, f) => a.i = Some(int(f)?),
            (5, f) => a.t = Some(tensor(bytes(f)?)?),
            _ => {}
        }
    }
    Ok(a)
}

#[derive(Debug, Default)]
struct Node {
    inputs: Vec<String>,
    outputs: Vec<String>,
    name: String,
    op: String,
    attributes: Vec<Attribute>,
}

impl Node {
    fn attr(&self, name: &str) -> Option<&Attribute> {
        self.attributes.iter().find(|a| a.name == name)
    }

    fn fail(&self, why: impl Into<String>) -> OnnxError {
        OnnxError::Node {
            node: if self.name.is_empty() {
                self.outputs.first().cloned().unwrap_or_default()
            } else {
                self.name.clone()
            },
            op: self.op.clone(),
            why: why.into(),
        }
    }
}

fn node(buf: &[u8]) -> Result<Node, OnnxError> {
    let mut nd = Node::default();
    let mut r = Reader::new(buf);
    while let Some((n, f)) = r.next()? {
        match n {
            1 => nd.inputs.push(string(f)?),
            2 => nd.outputs.push(string(f)?),
            3 => nd.name = string(f)?,
            4 => nd.op = string(f)?,
            5 => nd.attributes.push(attribute(bytes(f)?)?),
            _ => {}
        }
    }
    Ok(nd)
}

struct Graph {
    nodes: Vec<Node>,
    initializers: HashMap<String, Tensor>,
    inputs: Vec<String>,
}

fn value_info_name(buf: &[u8]) -> Result<String, OnnxError> {
    let mut r = Reader::new(buf);
    while let Some((n, f)) = r.next()? {
        if n == 1 {
            return string(f);
        }
    }
    Ok(String::new())
}

fn graph(buf: &[u8]) -> Result<Graph, OnnxError> {
    let mut g = Graph {
        nodes: Vec::new(),
        initializers: HashMap::new(),
        inputs: Vec::new(),
    };
    let mut r = Reader::new(buf);
    while let Some((n, f)) = r.next()? {
        match n {
            1 => g.nodes.push(node(bytes(f)?)?),
            5 => {
                let t = tensor(bytes(f)?)?;
                g.initializers.insert(t.name.clone(), t);
            }
            11 => g.inputs.push(value_info_name(bytes(f)?)?),
            _ => {}
        }
    }
    Ok(g)
}

fn model_graph(buf: &[u8]) -> Result<Graph, OnnxError> {
    // Read every field, not just up to the graph, so a truncated file is an error.
    let mut found = None;
    let mut r = Reader::new(buf);
    while let Some((n, f)) = r.next()? {
        if n == 7 {
            found = Some(bytes(f)?);
        }
    }
    graph(found.ok_or(OnnxError::NoGraph)?)
}

// ---- the graph as an MLP --------------------------------------------------------------

/// A dense layer being assembled: y = W x + b, W is out x in.
struct Dense {
    w: DMatrix<f32>,
    b: DVector<f32>,
    activated: bool,
}

impl Mlp {
    /// Loads an MLP from ONNX bytes and checks its layer sizes against `dims`
    /// (for example `[48, 512, 256, 128, 12]`).
    pub fn from_onnx(bytes: &[u8], dims: &[usize]) -> Result<Self, OnnxError> {
        let mut g = model_graph(bytes)?;
        for nd in &mut g.nodes {
            if nd.op == "Constant" {
                let t = nd
                    .attributes
                    .iter_mut()
                    .find(|a| a.name == "value")
                    .and_then(|a| a.t.take())
                    .ok_or_else(|| nd.fail("a Constant without a float tensor `value`"))?;
                let name = nd.outputs.first().cloned().unwrap_or_default();
                g.initializers.insert(name, t);
            }
        }
        let data_inputs: Vec<&String> = g
            .inputs
            .iter()
            .filter(|n| !g.initializers.contains_key(*n))
            .collect();
        let [input] = data_inputs.as_slice() else {
            return Err(OnnxError::Structure(format!(
                "expected one data input, found {data_inputs:?}"
            )));
        };
        let mut current = (*input).clone();
        let mut layers: Vec<Dense> = Vec::new();
        let weight = |nd: &Node, name: &str| -> Result<&Tensor, OnnxError> {
            g.initializers
                .get(name)
                .ok_or_else(|| nd.fail(format!("`{name}` is not a weight stored in the file")))
        };
        for nd in g.nodes.iter().filter(|n| n.op != "Constant") {
            let consumes = nd.inputs.contains(&current);
            if !consumes {
                return Err(nd.fail(format!(
                    "does not take `{current}`: only a single chain of layers is supported"
                )));
            }
            let open = |layers: &mut Vec<Dense>| -> Result<(), OnnxError> {
                match layers.last() {
                    Some(l) if !l.activated => {
                        Err(nd.fail("two dense layers without an ELU between them".to_string()))
                    }
                    _ => Ok(()),
                }
            };
            match nd.op.as_str() {
                "Gemm" => {
                    open(&mut layers)?;
                    if nd.inputs.first() != Some(&current) {
                        return Err(nd.fail("the input must be the first operand"));
                    }
                    if nd.attr("transA").and_then(|a| a.i).unwrap_or(0) != 0 {
                        return Err(nd.fail("transA=1 is not supported"));
                    }
                    let alpha = nd.attr("alpha").and_then(|a| a.f).unwrap_or(1.0);
                    let beta = nd.attr("beta").and_then(|a| a.f).unwrap_or(1.0);
                    let trans_b = nd.attr("transB").and_then(|a| a.i).unwrap_or(0) != 0;
                    let name = nd.inputs.get(1).ok_or_else(|| nd.fail("no weight"))?;
                    let t = weight(nd, name)?;
                    let mut w = matrix(nd, t, trans_b)?;
                    w *= alpha;
                    let mut b = DVector::zeros(w.nrows());
                    if let Some(c) = nd.inputs.get(2).filter(|c| !c.is_empty()) {
                        let c = weight(nd, c)?;
                        if c.data.len() != w.nrows() {
                            return Err(nd.fail(format!(
                                "bias `{}` has {} values for {} outputs",
                                c.name,
                                c.data.len(),
                                w.nrows()
                            )));
                        }
                        b = DVector::from_vec(c.data.clone()) * beta;
                    }
                    layers.push(Dense {
                        w,
                        b,
                        activated: false,
                    });
                }
                "MatMul" => {
                    open(&mut layers)?;
                    if nd.inputs.first() != Some(&current) {
                        return Err(nd.fail("the input must be the first operand"));
                    }
                    let name = nd.inputs.get(1).ok_or_else(|| nd.fail("no weight"))?;
                    // x W with W in x out: the layer's matrix is its transpose.
                    let w = matrix(nd, weight(nd, name)?, false)?;
                    let b = DVector::zeros(w.nrows());
                    layers.push(Dense {
                        w,
                        b,
                        activated: false,
                    });
                }
                "Add" => {
                    let other = nd
                        .inputs
                        .iter()
                        .find(|i| **i != current)
                        .ok_or_else(|| nd.fail("adds a value to itself"))?;
                    let t = weight(nd, other)?;
                    let l = match layers.last_mut() {
                        Some(l) if !l.activated => l,
                        _ => return Err(nd.fail("an Add that does not follow a dense layer")),
                    };
                    if t.data.len() != l.b.len() {
                        return Err(nd.fail(format!(
                            "bias `{}` has {} values for {} outputs",
                            t.name,
                            t.data.len(),
                            l.b.len()
                        )));
                    }
                    l.b += DVector::from_column_slice(&t.data);
                }
                "Elu" => {
                    let alpha = nd.attr("alpha").and_then(|a| a.f).unwrap_or(1.0);
                    if (alpha - 1.0).abs() > 1e-6 {
                        return Err(nd.fail(format!("alpha {alpha}, only 1.0 is supported")));
                    }
                    match layers.last_mut() {
                        Some(l) if !l.activated => l.activated = true,
                        _ => return Err(nd.fail("an ELU that does not follow a dense layer")),
                    }
                }
                "Identity" | "Flatten" => {}
                other => {
                    return Err(nd.fail(format!(
                        "operator {other} is not supported (Gemm, MatMul, Add, Elu, Identity, \
                         Flatten, Constant)"
                    )))
                }
            }
            current = nd
                .outputs
                .first()
                .cloned()
                .ok_or_else(|| nd.fail("no output"))?;
        }
        match layers.last() {
            None => return Err(OnnxError::Structure("no dense layer".into())),
            Some(l) if l.activated => {
                return Err(OnnxError::Structure(
                    "an ELU after the last layer (the policy's output is linear)".into(),
                ))
            }
            _ => {}
        }
        let mut found = vec![layers[0].w.ncols()];
        for (k, l) in layers.iter().enumerate() {
            if l.w.ncols() != found[k] {
                return Err(OnnxError::Structure(format!(
                    "layer {k} takes {} values but the previous one gives {}",
                    l.w.ncols(),
                    found[k]
                )));
            }
            found.push(l.w.nrows());
        }
        if found != dims {
            return Err(OnnxError::Shape {
                found,
                expected: dims.to_vec(),
            });
        }
        Ok(Mlp {
            layers: layers.into_iter().map(|l| (l.w, l.b)).collect(),
        })
    }
}

/// A 2-D weight as the layer's out x in matrix: stored out x in when `out_by_in`
/// (Gemm with transB=1, PyTorch's Linear), else in x out.
fn matrix(nd: &Node, t: &Tensor, out_by_in: bool) -> Result<DMatrix<f32>, OnnxError> {
    let [rows, cols] = t.dims[..] else {
        return Err(nd.fail(format!(
            "weight `{}` has shape {:?}, expected 2-D",
            t.name, t.dims
        )));
    };
    let stored = DMatrix::from_row_slice(rows, cols, &t.data);
    Ok(if out_by_in {
        stored
    } else {
        stored.transpose()
    })
}
