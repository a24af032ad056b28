//! The network as a standard ONNX graph (opset 17), for onnxruntime, TensorRT and OpenVINO.
//!
//! The graph is [`Model::forward`] exactly: input `depth` [N, 1, H, W] (normalised depth at the
//! model's scale, any N, H, W), zero-padded to multiples of [`STRIDE`] as `forward` does, the
//! encoder (3×3 Conv + Relu, 3×3 Conv + Relu, 2×2 MaxPool per stage), the classifier and its
//! upsampling (ConvTranspose, and the skip network's Adds), cropped back to H×W: output
//! `logits` [N, 13, H, W] (before softmax). What surrounds the network in [`crate::infer`]
//! (the nearest reading of each `factor`×`factor` block, the normalisation, the mirror pass,
//! labels mapped back to full size) stays with the caller; the model's `metadata_props` carry
//! the numbers it needs (`scale`, `factor`, `normalisation.*`, `classes`, `camera.*`).
//!
//! The protobuf messages are the subset of `onnx.proto` (IR version 8) that the graph uses,
//! written with `prost`'s derive: no `protoc` or generated code. (Checked: `candle-onnx` and
//! `tract-onnx` read ONNX but write none, and both generate their messages with `protoc`.)

use std::path::Path;

use candle_core::Tensor;
use prost::Message;

use crate::checkpoint::Checkpoint;
use crate::error::{Error, Result};
use crate::model::encoder::STAGES;
use crate::model::{Arch, STRIDE};

/// The ONNX operator set the graph is written for.
pub const OPSET: i64 = 17;
/// The IR version of opset 17 (ONNX 1.12).
pub const IR_VERSION: i64 = 8;
/// The graph's input and output names.
pub const INPUT: &str = "depth";
pub const OUTPUT: &str = "logits";

/// `checkpoint`'s network as the bytes of an ONNX model file.
pub fn onnx_bytes(checkpoint: &Checkpoint) -> Result<Vec<u8>> {
    let arch = checkpoint.model.arch;
    let vars = checkpoint
        .model
        .varmap
        .data()
        .lock()
        .expect("no other user of the varmap");
    let tensor = |name: &str| -> Result<Tensor> {
        vars.get(name)
            .map(|v| v.as_tensor().clone())
            .ok_or_else(|| Error::Invalid(format!("a '{arch}' network holds no tensor '{name}'")))
    };
    let mut g = GraphBuilder::default();
    // A layer of the network: its weight and bias tensors are `{name}.weight`, `{name}.bias`.
    let layer = |g: &mut GraphBuilder, name: &str, x: &str, kind: Layer| -> Result<String> {
        let (w, b) = (
            tensor(&format!("{name}.weight"))?,
            tensor(&format!("{name}.bias"))?,
        );
        g.layer(name, x, &w, &b, kind)
    };
    let mut x = g.pad_to_stride(INPUT);
    let mut features = Vec::with_capacity(STAGES.len());
    for i in 0..STAGES.len() {
        for c in ["c0", "c1"] {
            let name = format!("enc.s{i}.{c}");
            let y = layer(&mut g, &name, &x, Layer::Conv { padding: 1 })?;
            x = g.node("Relu", &[&y], vec![], &format!("{name}.relu"));
        }
        let pool = [ints("kernel_shape", &[2, 2]), ints("strides", &[2, 2])];
        x = g.node("MaxPool", &[&x], pool.into(), &format!("enc.s{i}.pool"));
        features.push(x.clone());
    }
    let score = Layer::Conv { padding: 0 };
    let out = match arch {
        Arch::Thesis => {
            let s = layer(&mut g, "score", &features[3], score)?;
            layer(&mut g, "up", &s, Layer::Upsample { stride: 16 })?
        }
        Arch::Skip => {
            let s16 = layer(&mut g, "score16", &features[3], score)?;
            let u16 = layer(&mut g, "up16", &s16, Layer::Upsample { stride: 2 })?;
            let s8 = layer(&mut g, "score8", &features[2], score)?;
            let a8 = g.node("Add", &[&u16, &s8], vec![], "add8");
            let u8 = layer(&mut g, "up8", &a8, Layer::Upsample { stride: 2 })?;
            let s4 = layer(&mut g, "score4", &features[1], score)?;
            let a4 = g.node("Add", &[&u8, &s4], vec![], "add4");
            layer(&mut g, "up4", &a4, Layer::Upsample { stride: 4 })?
        }
    };
    drop(vars);
    g.crop_to_input(&out, OUTPUT);
    let model = ModelProto {
        ir_version: IR_VERSION,
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: OPSET,
        }],
        producer_name: "depthseg fcn".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        doc_string: format!(
            "The '{arch}' network of depthseg: normalised depth [N,1,H,W] at the model's scale -> class scores [N,13,H,W] before softmax; metadata_props say how a depth frame becomes the input."
        ),
        graph: Some(GraphProto {
            node: g.nodes,
            name: format!("depthseg-{arch}"),
            initializer: g.initializers,
            input: vec![value_info(INPUT, 1)],
            output: vec![value_info(OUTPUT, dataset::NUM_CLASSES as i64)],
        }),
        metadata_props: metadata(checkpoint),
    };
    Ok(model.encode_to_vec())
}

/// Writes `checkpoint`'s network to `path` as an ONNX model, whole or not at all.
pub fn write_onnx(checkpoint: &Checkpoint, path: &Path) -> Result<()> {
    let bytes = onnx_bytes(checkpoint)?;
    dataset::atomic::write(path, &bytes).map_err(Error::io(path))
}

/// The two kinds of weighted layer.
#[derive(Debug, Clone, Copy)]
enum Layer {
    /// A square convolution, stride 1 ([`crate::model::conv::Conv`]).
    Conv { padding: i64 },
    /// A transposed convolution of kernel 2s, stride s, padding s/2: s× the size
    /// ([`crate::model::deconv::Deconv::upsample`]).
    Upsample { stride: i64 },
}

/// Nodes and initialisers, in the order they are added (a topological order).
#[derive(Default)]
struct GraphBuilder {
    nodes: Vec<NodeProto>,
    initializers: Vec<TensorProto>,
}

impl GraphBuilder {
    /// Adds node `op` whose one output is called `name`, and returns that name.
    fn node(
        &mut self,
        op: &str,
        inputs: &[&str],
        attribute: Vec<AttributeProto>,
        name: &str,
    ) -> String {
        self.nodes.push(NodeProto {
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![name.to_string()],
            name: name.to_string(),
            op_type: op.into(),
            attribute,
        });
        name.to_string()
    }

    fn constant_i64(&mut self, name: &str, values: &[i64]) -> String {
        self.initializers.push(TensorProto {
            dims: vec![values.len() as i64],
            data_type: INT64,
            name: name.into(),
            raw_data: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        });
        name.into()
    }

    fn constant_f32(&mut self, name: &str, t: &Tensor) -> Result<String> {
        let values = t.flatten_all()?.to_vec1::<f32>()?;
        self.initializers.push(TensorProto {
            dims: t.dims().iter().map(|&d| d as i64).collect(),
            data_type: FLOAT,
            name: name.into(),
            raw_data: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        });
        Ok(name.into())
    }

    /// A weighted layer `name` on `x`; its output is called `name`.
    fn layer(
        &mut self,
        name: &str,
        x: &str,
        w: &Tensor,
        b: &Tensor,
        kind: Layer,
    ) -> Result<String> {
        let wn = self.constant_f32(&format!("{name}.weight"), w)?;
        let bn = self.constant_f32(&format!("{name}.bias"), b)?;
        let k = w.dims()[2] as i64;
        let (op, attrs) = match kind {
            Layer::Conv { padding: p } => (
                "Conv",
                vec![
                    ints("kernel_shape", &[k, k]),
                    ints("pads", &[p, p, p, p]),
                    ints("strides", &[1, 1]),
                ],
            ),
            Layer::Upsample { stride: s } => (
                "ConvTranspose",
                vec![
                    ints("kernel_shape", &[k, k]),
                    ints("pads", &[s / 2; 4]),
                    ints("strides", &[s, s]),
                ],
            ),
        };
        Ok(self.node(op, &[x, &wn, &bn], attrs, name))
    }

    /// `input` zero-padded at the bottom and right to multiples of [`STRIDE`], as
    /// [`crate::model::Model::forward`] does: pads = ceil(hw / 16) · 16 − hw.
    fn pad_to_stride(&mut self, input: &str) -> String {
        let shape = self.node("Shape", &[input], vec![], "input_shape");
        let (two, four, zero) = (
            self.constant_i64("two", &[2]),
            self.constant_i64("four", &[4]),
            self.constant_i64("zero", &[0]),
        );
        let hw = self.node("Slice", &[&shape, &two, &four, &zero], vec![], "input_hw");
        let s = STRIDE as i64;
        let below = self.constant_i64("stride_minus_one", &[s - 1, s - 1]);
        let stride = self.constant_i64("stride", &[s, s]);
        let up = self.node("Add", &[&hw, &below], vec![], "hw_up");
        let blocks = self.node("Div", &[&up, &stride], vec![], "hw_blocks");
        let padded = self.node("Mul", &[&blocks, &stride], vec![], "hw_padded");
        let extra = self.node("Sub", &[&padded, &hw], vec![], "hw_extra");
        let begins = self.constant_i64("pads_begin", &[0, 0, 0, 0, 0, 0]);
        let pads = self.node("Concat", &[&begins, &extra], vec![int("axis", 0)], "pads");
        self.node("Pad", &[input, &pads], vec![], "padded")
    }

    /// `x` cut back to the input's height and width, as `output`.
    fn crop_to_input(&mut self, x: &str, output: &str) {
        let starts = self.constant_i64("crop_starts", &[0, 0]);
        let axes = self.constant_i64("crop_axes", &[2, 3]);
        self.node("Slice", &[x, &starts, "input_hw", &axes], vec![], output);
    }
}

fn ints(name: &str, v: &[i64]) -> AttributeProto {
    AttributeProto {
        name: name.into(),
        r#type: Some(ATTR_INTS),
        ints: v.to_vec(),
        ..Default::default()
    }
}

fn int(name: &str, v: i64) -> AttributeProto {
    AttributeProto {
        name: name.into(),
        r#type: Some(ATTR_INT),
        i: Some(v),
        ..Default::default()
    }
}

/// A float tensor of shape [N, `channels`, H, W] with N, H and W free.
fn value_info(name: &str, channels: i64) -> ValueInfoProto {
    let free = |p: &str| Dimension {
        dim_value: None,
        dim_param: Some(p.into()),
    };
    let dims = vec![
        free("N"),
        Dimension {
            dim_value: Some(channels),
            dim_param: None,
        },
        free("H"),
        free("W"),
    ];
    ValueInfoProto {
        name: name.into(),
        r#type: Some(TypeProto {
            tensor_type: Some(TensorTypeProto {
                elem_type: FLOAT,
                shape: Some(TensorShapeProto { dim: dims }),
            }),
        }),
    }
}

/// How a depth frame becomes the graph's input, and what its output means.
fn metadata(c: &Checkpoint) -> Vec<StringStringEntryProto> {
    let cfg = &c.config;
    let n = &cfg.normalisation;
    let cam = cfg.camera();
    let kv = |k: &str, v: String| StringStringEntryProto {
        key: k.into(),
        value: v,
    };
    vec![
        kv("arch", cfg.arch.to_string()),
        kv("classes", cfg.classes.join(",")),
        kv("scale", cfg.scale.to_string()),
        kv("factor", cfg.factor.to_string()),
        kv(
            "input",
            "per factor×factor block of the depth frame (metres), its nearest reading d (0 = none); x = -1 where none, else (min(d, max_depth) - offset) / divisor; frames of another camera are resampled to the model's pixel size first (fcn::resample)".into(),
        ),
        kv("normalisation.max_depth", n.max_depth.to_string()),
        kv("normalisation.offset", n.offset.to_string()),
        kv("normalisation.divisor", n.divisor.to_string()),
        kv("camera.width", cam.width.to_string()),
        kv("camera.height", cam.height.to_string()),
        kv("camera.fx", cam.fx.to_string()),
        kv("camera.fy", cam.fy.to_string()),
        kv("camera.cx", cam.cx.to_string()),
        kv("camera.cy", cam.cy.to_string()),
    ]
}

// The messages of onnx.proto that the graph uses, with their field numbers there.

/// TensorProto.DataType values.
const FLOAT: i32 = 1;
const INT64: i32 = 7;
/// AttributeProto.AttributeType values.
const ATTR_INT: i32 = 2;
const ATTR_INTS: i32 = 7;

#[derive(Clone, PartialEq, Message)]
pub struct ModelProto {
    #[prost(int64, tag = "1")]
    pub ir_version: i64,
    #[prost(string, tag = "2")]
    pub producer_name: String,
    #[prost(string, tag = "3")]
    pub producer_version: String,
    #[prost(string, tag = "6")]
    pub doc_string: String,
    #[prost(message, optional, tag = "7")]
    pub graph: Option<GraphProto>,
    #[prost(message, repeated, tag = "8")]
    pub opset_import: Vec<OperatorSetIdProto>,
    #[prost(message, repeated, tag = "14")]
    pub metadata_props: Vec<StringStringEntryProto>,
}

#[derive(Clone, PartialEq, Message)]
pub struct OperatorSetIdProto {
    #[prost(string, tag = "1")]
    pub domain: String,
    #[prost(int64, tag = "2")]
    pub version: i64,
}

#[derive(Clone, PartialEq, Message)]
pub struct StringStringEntryProto {
    #[prost(string, tag = "1")]
    pub key: String,
    #[prost(string, tag = "2")]
    pub value: String,
}

#[derive(Clone, PartialEq, Message)]
pub struct GraphProto {
    #[prost(message, repeated, tag = "1")]
    pub node: Vec<NodeProto>,
    #[prost(string, tag = "2")]
    pub name: String,
    #[prost(message, repeated, tag = "5")]
    pub initializer: Vec<TensorProto>,
    #[prost(message, repeated, tag = "11")]
    pub input: Vec<ValueInfoProto>,
    #[prost(message, repeated, tag = "12")]
    pub output: Vec<ValueInfoProto>,
}

#[derive(Clone, PartialEq, Message)]
pub struct NodeProto {
    #[prost(string, repeated, tag = "1")]
    pub input: Vec<String>,
    #[prost(string, repeated, tag = "2")]
    pub output: Vec<String>,
    #[prost(string, tag = "3")]
    pub name: String,
    #[prost(string, tag = "4")]
    pub op_type: String,
    #[prost(message, repeated, tag = "5")]
    pub attribute: Vec<AttributeProto>,
}

#[derive(Clone, PartialEq, Message)]
pub struct AttributeProto {
    #[prost(string, tag = "1")]
    pub name: String,
    #[prost(int64, optional, tag = "3")]
    pub i: Option<i64>,
    #[prost(int64, repeated, tag = "8")]
    pub ints: Vec<i64>,
    #[prost(int32, optional, tag = "20")]
    pub r#type: Option<i32>,
}

#[derive(Clone, PartialEq, Message)]
pub struct TensorProto {
    #[prost(int64, repeated, tag = "1")]
    pub dims: Vec<i64>,
    #[prost(int32, tag = "2")]
    pub data_type: i32,
    #[prost(string, tag = "8")]
    pub name: String,
    #[prost(bytes = "vec", tag = "9")]
    pub raw_data: Vec<u8>,
}

#[derive(Clone, PartialEq, Message)]
pub struct ValueInfoProto {
    #[prost(string, tag = "1")]
    pub name: String,
    #[prost(message, optional, tag = "2")]
    pub r#type: Option<TypeProto>,
}

#[derive(Clone, PartialEq, Message)]
pub struct TypeProto {
    #[prost(message, optional, tag = "1")]
    pub tensor_type: Option<TensorTypeProto>,
}

/// TypeProto.Tensor.
#[derive(Clone, PartialEq, Message)]
pub struct TensorTypeProto {
    #[prost(int32, tag = "1")]
    pub elem_type: i32,
    #[prost(message, optional, tag = "2")]
    pub shape: Option<TensorShapeProto>,
}

#[derive(Clone, PartialEq, Message)]
pub struct TensorShapeProto {
    #[prost(message, repeated, tag = "1")]
    pub dim: Vec<Dimension>,
}

/// TensorShapeProto.Dimension: a size or a name for a free one.
#[derive(Clone, PartialEq, Message)]
pub struct Dimension {
    #[prost(int64, optional, tag = "1")]
    pub dim_value: Option<i64>,
    #[prost(string, optional, tag = "2")]
    pub dim_param: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;

    fn checkpoint(arch: Arch) -> Checkpoint {
        let dev = candle_core::Device::Cpu;
        let shipped = Checkpoint::shipped(&dev).unwrap();
        Checkpoint {
            dir: "fresh".into(),
            config: crate::config::ModelConfig {
                arch,
                ..shipped.config
            },
            model: Model::new(arch, &dev, 7).unwrap(),
        }
    }

    /// Every weight goes in once, under its own name and shape, and the nodes are the layers
    /// of each network (the numbers are checked against onnxruntime in python/tests).
    #[test]
    fn both_networks_export_every_weight_and_layer() {
        for (arch, convs, deconvs, adds) in [(Arch::Thesis, 9, 1, 0), (Arch::Skip, 11, 3, 2)] {
            let c = checkpoint(arch);
            let m = ModelProto::decode(onnx_bytes(&c).unwrap().as_slice()).unwrap();
            let g = m.graph.unwrap();
            let count = |op: &str| g.node.iter().filter(|n| n.op_type == op).count();
            assert_eq!(
                (count("Conv"), count("ConvTranspose")),
                (convs, deconvs),
                "{arch}"
            );
            // The padding arithmetic adds one Add; the skip network two more.
            assert_eq!(count("Add"), 1 + adds, "{arch}");
            let vars = c.model.varmap.data().lock().unwrap();
            for (name, var) in vars.iter() {
                let t: Vec<_> = g.initializer.iter().filter(|t| &t.name == name).collect();
                assert_eq!(t.len(), 1, "{name}");
                let dims: Vec<i64> = var.dims().iter().map(|&d| d as i64).collect();
                assert_eq!(t[0].dims, dims, "{name}");
                assert_eq!(t[0].raw_data.len(), 4 * var.elem_count(), "{name}");
            }
            assert_eq!(m.opset_import[0].version, OPSET);
            assert_eq!(g.output[0].name, OUTPUT);
        }
    }
}
