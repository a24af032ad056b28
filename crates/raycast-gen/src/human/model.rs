//! A skinned human loaded from any glTF 2.0 file (`.glb` or `.gltf`): mesh, skeleton, bind pose,
//! skin weights, morph targets, and per-vertex body-part labels derived from the skin.

use std::path::{Path, PathBuf};

use glam::{Mat4, Vec3};

use super::parts::PartTable;
use crate::error::{Error, Result};

/// The default human: MakeHuman hm08 with the `game_engine` rig, embedded in every binary.
pub static DEFAULT_HUMAN_GLB: &[u8] =
    include_bytes!("../../../../assets/humans/makehuman-hm08.glb");
/// Name shown for the embedded asset in messages.
pub const DEFAULT_HUMAN_NAME: &str = "assets/humans/makehuman-hm08.glb (embedded)";

/// One morph target: per-vertex position deltas and, where the asset provides them, the matching
/// joint-head displacements (a glTF skeleton does not follow morphs by itself).
#[derive(Debug, Clone)]
pub struct MorphTarget {
    pub name: String,
    pub deltas: Vec<Vec3>,
    pub joint_offsets: Option<Vec<Vec3>>,
}

/// A skinned human in its bind (rest) pose. Units are the file's (metres for glTF).
#[derive(Debug, Clone)]
pub struct HumanModel {
    pub source: String,
    pub positions: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    pub joints4: Vec<[u16; 4]>,
    pub weights4: Vec<[f32; 4]>,
    pub joint_names: Vec<String>,
    /// Parent of each joint within the skin (None for roots).
    pub parents: Vec<Option<usize>>,
    /// Joints ordered parents-first, for forward kinematics.
    pub order: Vec<usize>,
    /// Bind-pose global transform of each joint (inverse of its inverse bind matrix).
    pub bind: Vec<Mat4>,
    pub targets: Vec<MorphTarget>,
    /// Class id (1..=12) of every vertex.
    pub vertex_part: Vec<u8>,
    /// Class id of every triangle (majority of its vertices).
    pub triangle_part: Vec<u8>,
}

/// Refuses a binary glTF whose header claims a total length shorter than the 12-byte header
/// itself: gltf 1.4's `Glb::from_slice` subtracts the header's size from that length unchecked
/// (a panic where overflow checks are on, as in debug and test builds; found by the fuzz target
/// `gltf`, docs/fuzzing.md).
///
/// Then, parsed without validation, refuses a primitive whose POSITION names no accessor:
/// gltf-json 1.4's validation indexes the accessors by it unchecked (a panic in every build;
/// found by the fuzz target `gltf`).
fn check_glb_header(bytes: &[u8], source: &str) -> Result<()> {
    if let Some(head) = bytes.get(..12).filter(|h| h.starts_with(b"glTF")) {
        let length = u32::from_le_bytes([head[8], head[9], head[10], head[11]]);
        if length < 12 {
            return Err(err(
                source,
                format!("not a readable glTF file: its GLB header claims {length} bytes in all, fewer than the header's 12"),
            ));
        }
    }
    if let Ok(g) = gltf::Gltf::from_slice_without_validation(bytes) {
        let root = g.document.into_json();
        let n = root.accessors.len();
        for mesh in &root.meshes {
            for prim in &mesh.primitives {
                for (semantic, a) in &prim.attributes {
                    if a.value() >= n {
                        return Err(err(
                            source,
                            format!("not a readable glTF file: attribute {semantic:?} names accessor {} of {n}", a.value()),
                        ));
                    }
                }
            }
        }
    }
    Ok(())
}

/// Refuses accessors of a component type or shape that glTF does not allow where the loader
/// reads them: gltf 1.4's `read_indices`, `read_joints` and `read_weights` reach
/// `unreachable!()` on any other component type (found by the fuzz target `gltf`,
/// docs/fuzzing.md), and the others would reinterpret the bytes.
fn check_accessors(prim: &gltf::Primitive, skin: &gltf::Skin, source: &str) -> Result<()> {
    use gltf::accessor::{DataType, DataType::*, Dimensions};
    use gltf::Semantic;
    let check =
        |what: &str, a: Option<gltf::Accessor>, types: &[DataType], dims: Dimensions| match a {
            Some(a) if !types.contains(&a.data_type()) || a.dimensions() != dims => Err(err(
                source,
                format!(
                    "{what} is {:?} {:?}; glTF allows {types:?} {dims:?}",
                    a.data_type(),
                    a.dimensions()
                ),
            )),
            _ => Ok(()),
        };
    check(
        "the indices",
        prim.indices(),
        &[U8, U16, U32],
        Dimensions::Scalar,
    )?;
    check(
        "POSITION",
        prim.get(&Semantic::Positions),
        &[F32],
        Dimensions::Vec3,
    )?;
    check(
        "JOINTS_0",
        prim.get(&Semantic::Joints(0)),
        &[U8, U16],
        Dimensions::Vec4,
    )?;
    check(
        "WEIGHTS_0",
        prim.get(&Semantic::Weights(0)),
        &[U8, U16, F32],
        Dimensions::Vec4,
    )?;
    for t in prim.morph_targets() {
        check(
            "a morph target's POSITION",
            t.positions(),
            &[F32],
            Dimensions::Vec3,
        )?;
    }
    check(
        "the inverse bind matrices",
        skin.inverse_bind_matrices(),
        &[F32],
        Dimensions::Mat4,
    )
}

fn err(source: &str, why: impl Into<String>) -> Error {
    Error::Human {
        path: PathBuf::from(source),
        why: why.into(),
    }
}

impl HumanModel {
    /// The embedded default human with the default part table.
    pub fn default_human() -> Result<Self> {
        Self::from_slice(
            DEFAULT_HUMAN_GLB,
            DEFAULT_HUMAN_NAME,
            &PartTable::game_engine(),
        )
    }

    /// `human` with the bone -> part table `parts` (default: `game_engine`), or the embedded
    /// default human when `human` is `None`.
    pub fn load_or_default(human: Option<&Path>, parts: Option<&Path>) -> Result<Self> {
        match human {
            None => Self::default_human(),
            Some(p) => {
                let table = match parts {
                    Some(t) => PartTable::from_file(t)?,
                    None => PartTable::game_engine(),
                };
                Self::load(p, &table)
            }
        }
    }

    /// Loads a `.glb`/`.gltf` file.
    pub fn load(path: &Path, parts: &PartTable) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => err(&path.display().to_string(), "no such file"),
            _ => err(&path.display().to_string(), e.to_string()),
        })?;
        let name = path.display().to_string();
        if path.extension().and_then(|e| e.to_str()) == Some("gltf") {
            // External buffers resolve relative to the file.
            check_glb_header(&bytes, &name)?;
            let (doc, buffers, _) = gltf::import(path)
                .map_err(|e| err(&name, format!("not a readable glTF file: {e}")))?;
            return Self::from_document(&doc, &buffers, &name, parts);
        }
        Self::from_slice(&bytes, &name, parts)
    }

    /// Loads a glTF held in memory; `source` names it in errors.
    pub fn from_slice(bytes: &[u8], source: &str, parts: &PartTable) -> Result<Self> {
        check_glb_header(bytes, source)?;
        let (doc, buffers, _) = gltf::import_slice(bytes)
            .map_err(|e| err(source, format!("not a readable glTF file: {e}")))?;
        Self::from_document(&doc, &buffers, source, parts)
    }

    fn from_document(
        doc: &gltf::Document,
        buffers: &[gltf::buffer::Data],
        source: &str,
        parts: &PartTable,
    ) -> Result<Self> {
        // The first node that has both a mesh and a skin is the human.
        let node = doc
            .nodes()
            .find(|n| n.mesh().is_some() && n.skin().is_some())
            .ok_or_else(|| {
                err(
                    source,
                    "no skinned mesh: the file has no node with both a mesh and a skin",
                )
            })?;
        let (mesh, skin) = (node.mesh().unwrap(), node.skin().unwrap());
        let prim = mesh
            .primitives()
            .next()
            .ok_or_else(|| err(source, "the skinned mesh has no primitive"))?;
        if prim.mode() != gltf::mesh::Mode::Triangles {
            return Err(err(source, "the skinned mesh is not made of triangles"));
        }
        check_accessors(&prim, &skin, source)?;
        let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
        let positions: Vec<Vec3> = reader
            .read_positions()
            .ok_or_else(|| err(source, "mesh has no POSITION"))?
            .map(Vec3::from)
            .collect();
        let n = positions.len();
        let indices: Vec<u32> = match reader.read_indices() {
            Some(i) => i.into_u32().collect(),
            None => (0..n as u32).collect(),
        };
        if indices.len() % 3 != 0 || indices.iter().any(|&i| i as usize >= n) {
            return Err(err(source, "triangle indices out of range"));
        }
        let triangles: Vec<[u32; 3]> = indices.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
        let joints4: Vec<[u16; 4]> = reader
            .read_joints(0)
            .ok_or_else(|| err(source, "mesh has no JOINTS_0"))?
            .into_u16()
            .collect();
        let weights4: Vec<[f32; 4]> = reader
            .read_weights(0)
            .ok_or_else(|| err(source, "mesh has no WEIGHTS_0"))?
            .into_f32()
            .collect();
        if joints4.len() != n || weights4.len() != n {
            return Err(err(
                source,
                "JOINTS_0/WEIGHTS_0 do not match the vertex count",
            ));
        }
        for (v, w) in weights4.iter().enumerate() {
            if w.iter().any(|x| !x.is_finite() || *x < 0.0) {
                return Err(err(
                    source,
                    format!("vertex {v} has a non-finite or negative skin weight {w:?}"),
                ));
            }
            if w.iter().sum::<f32>() <= 0.0 {
                return Err(err(source, format!("vertex {v} has no skin weight")));
            }
        }

        // Skeleton.
        let joint_nodes: Vec<usize> = skin.joints().map(|j| j.index()).collect();
        let joint_names: Vec<String> = skin
            .joints()
            .map(|j| {
                j.name()
                    .map(str::to_string)
                    .unwrap_or_else(|| format!("joint{}", j.index()))
            })
            .collect();
        let nj = joint_nodes.len();
        if nj == 0 {
            return Err(err(source, "the skin has no joints"));
        }
        if joints4.iter().flatten().any(|&j| j as usize >= nj) {
            return Err(err(
                source,
                "JOINTS_0 refers to a joint the skin does not have",
            ));
        }
        let mut parents = vec![None; nj];
        for (ji, &nid) in joint_nodes.iter().enumerate() {
            for p in doc.nodes() {
                if p.children().any(|c| c.index() == nid) {
                    parents[ji] = joint_nodes.iter().position(|&x| x == p.index());
                }
            }
        }
        let order =
            topological(&parents).ok_or_else(|| err(source, "the joint hierarchy has a cycle"))?;
        let bind: Vec<Mat4> = match skin
            .reader(|b| buffers.get(b.index()).map(|d| &d.0[..]))
            .read_inverse_bind_matrices()
        {
            Some(m) => m.map(|m| Mat4::from_cols_array_2d(&m).inverse()).collect(),
            None => {
                // No inverse bind matrices: the node hierarchy's rest transforms are the bind pose.
                let local: Vec<Mat4> = joint_nodes
                    .iter()
                    .map(|&i| {
                        Mat4::from_cols_array_2d(&doc.nodes().nth(i).unwrap().transform().matrix())
                    })
                    .collect();
                let mut g = vec![Mat4::IDENTITY; nj];
                for &j in &order {
                    g[j] = parents[j].map(|p| g[p]).unwrap_or(Mat4::IDENTITY) * local[j];
                }
                g
            }
        };
        if bind.len() != nj || bind.iter().any(|m| !m.is_finite()) {
            return Err(err(
                source,
                "inverse bind matrices missing or not invertible",
            ));
        }

        // Morph targets, with names and joint offsets from the extras where present.
        let extras: serde_json::Value = mesh
            .extras()
            .as_ref()
            .and_then(|r| serde_json::from_str(r.get()).ok())
            .unwrap_or_default();
        let names: Vec<String> = extras["targetNames"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|s| s.as_str().unwrap_or("").to_string())
                    .collect()
            })
            .unwrap_or_default();
        let offsets = extras["jointOffsets"].as_array();
        let mut targets = Vec::new();
        for (k, (pos, _, _)) in reader.read_morph_targets().enumerate() {
            let deltas: Vec<Vec3> = match pos {
                Some(p) => p.map(Vec3::from).collect(),
                None => vec![Vec3::ZERO; n],
            };
            if deltas.len() != n || deltas.iter().any(|d| !d.is_finite()) {
                return Err(err(source, format!("morph target {k} is malformed")));
            }
            let joint_offsets = match offsets.and_then(|o| o.get(k)) {
                None => None,
                Some(v) => Some(joint_offsets(v, nj).map_err(|why| {
                    err(
                        source,
                        format!("extras.jointOffsets of morph target {k}: {why}"),
                    )
                })?),
            };
            targets.push(MorphTarget {
                name: names
                    .get(k)
                    .cloned()
                    .unwrap_or_else(|| format!("target{k}")),
                deltas,
                joint_offsets,
            });
        }

        let vertex_part = parts
            .vertex_parts(&joint_names, &joints4, &weights4, &positions)
            .map_err(|why| err(source, why))?;
        let triangle_part = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| vertex_part[i as usize]);
                if b == c {
                    b
                } else {
                    a
                }
            })
            .collect();
        Ok(Self {
            source: source.to_string(),
            positions,
            triangles,
            joints4,
            weights4,
            joint_names,
            parents,
            order,
            bind,
            targets,
            vertex_part,
            triangle_part,
        })
    }

    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joint_names.iter().position(|n| n == name)
    }

    /// Bind-pose head position of each joint.
    pub fn joint_heads(&self) -> Vec<Vec3> {
        self.bind.iter().map(|m| m.w_axis.truncate()).collect()
    }
}

/// One target's joint-head offsets from the extras: a flat list of x, y, z per joint.
fn joint_offsets(v: &serde_json::Value, joints: usize) -> std::result::Result<Vec<Vec3>, String> {
    let a = v.as_array().ok_or("not a list of numbers")?;
    if a.len() != 3 * joints {
        return Err(format!(
            "{} numbers, the skin's {joints} joints need {}",
            a.len(),
            3 * joints
        ));
    }
    let x: Vec<f32> = a
        .iter()
        .map(|x| x.as_f64().map(|x| x as f32).filter(|x| x.is_finite()))
        .collect::<Option<_>>()
        .ok_or("holds something that is not a finite number")?;
    Ok(x.chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect())
}

/// Parents-first order of a forest; None if it has a cycle.
fn topological(parents: &[Option<usize>]) -> Option<Vec<usize>> {
    let n = parents.len();
    let mut order = Vec::with_capacity(n);
    let mut placed = vec![false; n];
    while order.len() < n {
        let before = order.len();
        for j in 0..n {
            if !placed[j] && parents[j].is_none_or(|p| placed[p]) {
                placed[j] = true;
                order.push(j);
            }
        }
        if order.len() == before {
            return None;
        }
    }
    Some(order)
}
