//! MakeHuman (MPFB2 data, CC0) -> skinned binary glTF, without Blender.
//!
//! Reads the hm08 base mesh, the `game_engine` rig and weights and the macro-detail targets from
//! an unpacked `anny` wheel (`anny/data/mpfb2/`) and writes one `.glb`:
//! - the OBJ group `body` only, triangulated, in metres (the OBJ is in decimetres, Y up, +Z front);
//! - 53 joints whose heads/tails are means of the rig's joint-cube vertices, with Blender's
//!   bone-roll convention for their frames, and inverse bind matrices;
//! - top-4 `JOINTS_0`/`WEIGHTS_0`, normalised;
//! - morph targets for the body shape: one per macro corner (gender × age × muscle × weight,
//!   with MakeHuman's three ethnic targets folded in at equal share) plus height corners.
//!   Their names follow MakeHuman (`universal-male-young-maxmuscle-minweight`,
//!   `height-female-child-maxheight`) so a loader can rebuild MakeHuman's multilinear weights;
//!   each target also carries its joint-head displacement (`mesh.extras.jointOffsets`) because a
//!   glTF skeleton does not follow morphs by itself.
//!
//! The output is a pure function of the input files: running it twice gives the same bytes.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

use glam::{Mat3, Mat4, Quat, Vec3};
use serde_json::{json, Value};

use crate::error::{Error, Result};

fn io(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A MakeHuman input file that is not what the exporter expects.
fn bad(path: &Path, why: impl Into<String>) -> Error {
    Error::Human {
        path: path.to_path_buf(),
        why: why.into(),
    }
}

/// Decimetres (MakeHuman) to metres (glTF).
const DM: f32 = 0.1;

pub const GENDERS: [&str; 2] = ["female", "male"];
/// Ages kept as morph corners: child (~11 y) to old (~90 y). MakeHuman's baby corner is left out.
pub const AGES: [&str; 3] = ["child", "young", "old"];
pub const MUSCLES: [&str; 3] = ["minmuscle", "averagemuscle", "maxmuscle"];
pub const WEIGHTS: [&str; 3] = ["minweight", "averageweight", "maxweight"];
pub const HEIGHTS: [&str; 2] = ["minheight", "maxheight"];
const RACES: [&str; 3] = ["african", "asian", "caucasian"];

struct Obj {
    /// All vertices (body and helpers), decimetres.
    verts: Vec<Vec3>,
    /// Body faces (quads or triangles), 0-based vertex indices.
    body_faces: Vec<Vec<u32>>,
}

fn read_obj(path: &Path) -> Result<Obj> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    let mut verts = Vec::new();
    let mut body_faces = Vec::new();
    let mut group = String::new();
    for (n, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f32> = it.take(3).map(|s| s.parse().unwrap_or(f32::NAN)).collect();
                if c.len() != 3 || c.iter().any(|x| !x.is_finite()) {
                    return Err(bad(path, format!("line {}: bad vertex", n + 1)));
                }
                verts.push(Vec3::new(c[0], c[1], c[2]));
            }
            Some("g") => group = it.next().unwrap_or("").to_string(),
            Some("f") if group == "body" => {
                let idx: Result<Vec<u32>, _> = it
                    .map(|s| {
                        s.split('/')
                            .next()
                            .unwrap_or("")
                            .parse::<u32>()
                            .map(|i| i - 1)
                    })
                    .collect();
                let idx = idx.map_err(|_| bad(path, format!("line {}: bad face", n + 1)))?;
                body_faces.push(idx);
            }
            _ => {}
        }
    }
    if body_faces.is_empty() {
        return Err(bad(path, "no faces in OBJ group 'body'"));
    }
    Ok(Obj { verts, body_faces })
}

/// A MakeHuman `.target.gz`: sparse per-vertex offsets in decimetres.
fn read_target(path: &Path, nverts: usize) -> Result<Vec<Vec3>> {
    let f = std::fs::File::open(path).map_err(io(path))?;
    let mut text = String::new();
    flate2::read::GzDecoder::new(f)
        .read_to_string(&mut text)
        .map_err(io(path))?;
    let mut d = vec![Vec3::ZERO; nverts];
    for line in text.lines() {
        let p: Vec<&str> = line.split_whitespace().collect();
        if p.len() != 4 {
            continue;
        }
        let i: usize = p[0]
            .parse()
            .map_err(|_| bad(path, format!("bad line '{line}'")))?;
        let v: Vec<f32> = p[1..]
            .iter()
            .map(|s| s.parse().unwrap_or(f32::NAN))
            .collect();
        if i >= nverts || v.iter().any(|x| !x.is_finite()) {
            return Err(bad(path, format!("bad line '{line}'")));
        }
        d[i] = Vec3::new(v[0], v[1], v[2]);
    }
    Ok(d)
}

fn read_json(path: &Path) -> Result<Value> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    serde_json::from_str(&text).map_err(|e| bad(path, e.to_string()))
}

/// Vertex indices a rig end-point averages (`CUBE`: a joint cube's vertices; `MEAN`: a list).
fn endpoint_vertices(end: &Value, groups: &Value, path: &Path) -> Result<Vec<usize>> {
    match end["strategy"].as_str() {
        Some("CUBE") => {
            let name = end["cube_name"].as_str().unwrap_or("");
            let ranges = groups[name]
                .as_array()
                .ok_or_else(|| bad(path, format!("unknown joint cube '{name}'")))?;
            let mut v = Vec::new();
            for r in ranges {
                let (a, b) = (
                    r[0].as_u64().unwrap_or(0) as usize,
                    r[1].as_u64().unwrap_or(0) as usize,
                );
                v.extend(a..=b);
            }
            Ok(v)
        }
        Some("MEAN") => Ok(end["vertex_indices"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|x| x.as_u64())
            .map(|x| x as usize)
            .collect()),
        Some("VERTEX") => Ok(vec![end["vertex_index"].as_u64().unwrap_or(0) as usize]),
        other => Err(bad(path, format!("unknown joint strategy {other:?}"))),
    }
}

fn mean(verts: &[Vec3], idx: &[usize]) -> Vec3 {
    idx.iter().map(|&i| verts[i]).sum::<Vec3>() / idx.len().max(1) as f32
}

/// Blender's `vec_roll_to_mat3`: the bone frame whose Y axis is `dir`, rolled by `roll` radians.
pub fn vec_roll_to_mat3(dir: Vec3, roll: f32) -> Mat3 {
    let n = dir.normalize();
    let (x, y, z) = (n.x, n.y, n.z);
    let theta = 1.0 + y;
    let b = if theta > 1e-6 {
        Mat3::from_cols(
            Vec3::new(1.0 - x * x / theta, -x, -x * z / theta),
            Vec3::new(x, y, z),
            Vec3::new(-x * z / theta, -z, 1.0 - z * z / theta),
        )
    } else {
        // Bone points along -Y: Blender uses a half turn about Z.
        Mat3::from_cols(
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(0.0, -1.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
        )
    };
    Mat3::from_axis_angle(n, roll) * b
}

/// Blender (Z up, -Y front) to glTF (Y up, +Z front).
const BLENDER_TO_GLTF: Mat3 =
    Mat3::from_cols_array(&[1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0]);

fn obj_to_blender(v: Vec3) -> Vec3 {
    Vec3::new(v.x, -v.z, v.y)
}

/// What the exporter produced, for the log.
#[derive(Debug)]
pub struct ExportSummary {
    pub vertices: usize,
    pub triangles: usize,
    pub joints: usize,
    pub targets: usize,
    pub bytes: usize,
}

/// Exports `mpfb2` (the folder `anny/data/mpfb2` of the anny wheel) to `out` (.glb).
pub fn export(mpfb2: &Path, out: &Path) -> Result<ExportSummary> {
    let obj_path = mpfb2.join("3dobjs/base.obj");
    let obj = read_obj(&obj_path)?;
    let groups_path = mpfb2.join("mesh_metadata/basemesh_vertex_groups.json");
    let groups = read_json(&groups_path)?;
    let rig_path = mpfb2.join("rigs/standard/rig.game_engine.json");
    let rig = read_json(&rig_path)?;
    let weights_path = mpfb2.join("rigs/standard/weights.game_engine.json");
    let weights = read_json(&weights_path)?;
    let nall = obj.verts.len();

    // Body vertices, in order of first use by the body faces' index range (hm08: 0..13380).
    let nbody = obj
        .body_faces
        .iter()
        .flatten()
        .map(|&i| i as usize + 1)
        .max()
        .unwrap_or(0);
    if obj.body_faces.iter().flatten().any(|&i| i as usize >= nall) {
        return Err(bad(&obj_path, "face index beyond the vertex list"));
    }
    let mut tris: Vec<[u32; 3]> = Vec::new();
    for f in &obj.body_faces {
        for k in 1..f.len() - 1 {
            tris.push([f[0], f[k], f[k + 1]]);
        }
    }

    // Shape corners: MakeHuman's macro targets, ethnic targets folded in at 1/3 each.
    let macro_dir = mpfb2.join("targets/macrodetails");
    let mut targets: Vec<(String, Vec<Vec3>)> = Vec::new();
    for g in GENDERS {
        for a in AGES {
            let mut race = vec![Vec3::ZERO; nall];
            for r in RACES {
                let t = read_target(&macro_dir.join(format!("{r}-{g}-{a}.target.gz")), nall)?;
                for (acc, d) in race.iter_mut().zip(t) {
                    *acc += d / 3.0;
                }
            }
            for m in MUSCLES {
                for w in WEIGHTS {
                    let t = read_target(
                        &macro_dir.join(format!("universal-{g}-{a}-{m}-{w}.target.gz")),
                        nall,
                    )?;
                    let d: Vec<Vec3> = t.iter().zip(&race).map(|(u, r)| *u + *r).collect();
                    targets.push((format!("universal-{g}-{a}-{m}-{w}"), d));
                }
            }
        }
    }
    // Height corners at average muscle and weight (MakeHuman has them per muscle/weight too;
    // the average ones carry nearly all of the stature change and keep the asset small).
    for g in GENDERS {
        for a in AGES {
            for h in HEIGHTS {
                let t = read_target(
                    &macro_dir.join(format!(
                        "height/{g}-{a}-averagemuscle-averageweight-{h}.target.gz"
                    )),
                    nall,
                )?;
                targets.push((format!("height-{g}-{a}-{h}"), t));
            }
        }
    }

    // Skeleton: bones in the rig file's order, parents resolved by name.
    let bones = rig
        .as_object()
        .ok_or_else(|| bad(&rig_path, "not a JSON object"))?;
    let names: Vec<String> = bones.keys().cloned().collect();
    let index_of: BTreeMap<&str, usize> = names
        .iter()
        .enumerate()
        .map(|(i, n)| (n.as_str(), i))
        .collect();
    let mut head_idx = Vec::new();
    let mut tail_idx = Vec::new();
    let mut parents = Vec::new();
    let mut rolls = Vec::new();
    for n in &names {
        let b = &bones[n];
        head_idx.push(endpoint_vertices(&b["head"], &groups, &rig_path)?);
        tail_idx.push(endpoint_vertices(&b["tail"], &groups, &rig_path)?);
        let p = b["parent"].as_str().unwrap_or("");
        parents.push(if p.is_empty() {
            None
        } else {
            Some(
                *index_of.get(p).ok_or_else(|| {
                    bad(&rig_path, format!("bone '{n}' has unknown parent '{p}'"))
                })?,
            )
        });
        rolls.push(b["roll"].as_f64().unwrap_or(0.0) as f32);
    }
    let heads: Vec<Vec3> = head_idx.iter().map(|i| mean(&obj.verts, i) * DM).collect();
    let tails: Vec<Vec3> = tail_idx.iter().map(|i| mean(&obj.verts, i) * DM).collect();
    // Rest frames, glTF space: T(head) * R, with R from Blender's roll convention.
    let globals: Vec<Mat4> = (0..names.len())
        .map(|j| {
            let dir_b = obj_to_blender(tails[j] - heads[j]);
            let r = BLENDER_TO_GLTF * vec_roll_to_mat3(dir_b, rolls[j]);
            Mat4::from_rotation_translation(Quat::from_mat3(&r).normalize(), heads[j])
        })
        .collect();
    let joint_offsets: Vec<Vec<f32>> = targets
        .iter()
        .map(|(_, d)| {
            head_idx
                .iter()
                .flat_map(|i| (mean(d, i) * DM).to_array())
                .collect()
        })
        .collect();

    // Skin weights: top 4 per body vertex, normalised.
    let wmap = weights["weights"]
        .as_object()
        .ok_or_else(|| bad(&weights_path, "no 'weights' object"))?;
    let mut per_vertex: Vec<Vec<(usize, f32)>> = vec![Vec::new(); nbody];
    for (bone, list) in wmap {
        let j = *index_of
            .get(bone.as_str())
            .ok_or_else(|| bad(&weights_path, format!("weights for unknown bone '{bone}'")))?;
        for e in list.as_array().into_iter().flatten() {
            let v = e[0].as_u64().unwrap_or(u64::MAX) as usize;
            let w = e[1].as_f64().unwrap_or(f64::NAN) as f32;
            if !w.is_finite() {
                return Err(bad(
                    &weights_path,
                    format!("non-finite weight for bone '{bone}'"),
                ));
            }
            if v < nbody && w > 0.0 {
                per_vertex[v].push((j, w));
            }
        }
    }
    let mut joints0 = Vec::with_capacity(nbody * 4);
    let mut weights0 = Vec::with_capacity(nbody * 4);
    for (v, list) in per_vertex.iter_mut().enumerate() {
        list.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        list.truncate(4);
        let sum: f32 = list.iter().map(|x| x.1).sum();
        if list.is_empty() || sum <= 0.0 {
            return Err(bad(
                &weights_path,
                format!("body vertex {v} has no skin weight"),
            ));
        }
        for k in 0..4 {
            let (j, w) = list.get(k).copied().unwrap_or((0, 0.0));
            joints0.push(j as u8);
            weights0.push(w / sum);
        }
        // Make the four weights sum to exactly 1 in f32, as the validator checks.
        let base = weights0.len() - 4;
        let rest: f32 = weights0[base + 1..].iter().sum();
        weights0[base] = 1.0 - rest;
    }

    // Geometry in metres, area-weighted normals.
    let positions: Vec<Vec3> = obj.verts[..nbody].iter().map(|v| *v * DM).collect();
    let mut normals = vec![Vec3::ZERO; nbody];
    for t in &tris {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let n = (b - a).cross(c - a);
        for &i in t {
            normals[i as usize] += n;
        }
    }
    let normals: Vec<Vec3> = normals.iter().map(|n| n.normalize_or(Vec3::Y)).collect();

    let mut glb = GlbBuilder::default();
    let pos_acc = glb.vec3(&positions, true, Some(34962));
    let nrm_acc = glb.vec3(&normals, false, Some(34962));
    let jnt_acc = glb.accessor_u8x4(&joints0);
    let wgt_acc = glb.accessor_f32x4(&weights0);
    let idx: Vec<u16> = tris.iter().flatten().map(|&i| i as u16).collect();
    let idx_acc = glb.indices(&idx);
    let target_accs: Vec<usize> = targets
        .iter()
        .map(|(_, d)| {
            let d: Vec<Vec3> = d[..nbody].iter().map(|v| *v * DM).collect();
            glb.vec3(&d, true, Some(34962))
        })
        .collect();
    let ibm: Vec<f32> = globals
        .iter()
        .flat_map(|g| {
            let mut m = g.inverse();
            // Exact affine last row, as the validator requires.
            m.x_axis.w = 0.0;
            m.y_axis.w = 0.0;
            m.z_axis.w = 0.0;
            m.w_axis.w = 1.0;
            m.to_cols_array()
        })
        .collect();
    let ibm_acc = glb.mat4(&ibm);

    // Nodes: 0 = the skinned mesh (a scene root, as glTF recommends), 1.. = joints.
    let mut nodes = vec![json!({"name": "human", "mesh": 0, "skin": 0})];
    for j in 0..names.len() {
        let local = match parents[j] {
            Some(p) => globals[p].inverse() * globals[j],
            None => globals[j],
        };
        let (_, r, t) = local.to_scale_rotation_translation();
        let r = r.normalize();
        let children: Vec<usize> = (0..names.len())
            .filter(|&c| parents[c] == Some(j))
            .map(|c| c + 1)
            .collect();
        let mut node =
            json!({"name": names[j], "translation": t.to_array(), "rotation": r.to_array()});
        if !children.is_empty() {
            node["children"] = json!(children);
        }
        nodes.push(node);
    }
    let roots: Vec<usize> = (0..names.len())
        .filter(|&j| parents[j].is_none())
        .map(|j| j + 1)
        .collect();
    let mut scene_nodes = vec![0];
    scene_nodes.extend(&roots);
    let target_names: Vec<&str> = targets.iter().map(|(n, _)| n.as_str()).collect();
    let doc = json!({
        "asset": {"version": "2.0", "generator": "raycast-gen makehuman-export",
                  "copyright": "CC0 1.0: MakeHuman/MPFB2 data via the anny 0.6.2 wheel"},
        "scene": 0,
        "scenes": [{"name": "makehuman", "nodes": scene_nodes}],
        "nodes": nodes,
        "meshes": [{
            "name": "body",
            "primitives": [{
                "attributes": {"POSITION": pos_acc, "NORMAL": nrm_acc, "JOINTS_0": jnt_acc, "WEIGHTS_0": wgt_acc},
                "indices": idx_acc,
                "mode": 4,
                "targets": target_accs.iter().map(|&a| json!({"POSITION": a})).collect::<Vec<_>>(),
            }],
            "weights": vec![0.0; targets.len()],
            "extras": {
                "targetNames": target_names,
                "jointOffsets": joint_offsets,
                "makehuman": {"rig": "game_engine", "units": "metres", "source": "anny 0.6.2 anny/data/mpfb2"},
            },
        }],
        "skins": [{"name": "game_engine", "joints": (1..=names.len()).collect::<Vec<_>>(),
                   "inverseBindMatrices": ibm_acc, "skeleton": roots[0]}],
    });
    let bytes = glb.finish(doc);
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
    }
    std::fs::write(out, &bytes).map_err(io(out))?;
    Ok(ExportSummary {
        vertices: nbody,
        triangles: tris.len(),
        joints: names.len(),
        targets: targets.len(),
        bytes: bytes.len(),
    })
}

/// Accumulates one binary buffer and its views/accessors.
#[derive(Default)]
struct GlbBuilder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl GlbBuilder {
    fn view(&mut self, data: &[u8], target: Option<u32>) -> usize {
        while self.bin.len() % 4 != 0 {
            self.bin.push(0);
        }
        let mut v = json!({"buffer": 0, "byteOffset": self.bin.len(), "byteLength": data.len()});
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        self.bin.extend_from_slice(data);
        self.views.push(v);
        self.views.len() - 1
    }

    fn push(&mut self, acc: Value) -> usize {
        self.accessors.push(acc);
        self.accessors.len() - 1
    }

    fn vec3(&mut self, v: &[Vec3], bounds: bool, target: Option<u32>) -> usize {
        let data: Vec<u8> = v
            .iter()
            .flat_map(|p| p.to_array())
            .flat_map(f32::to_le_bytes)
            .collect();
        let view = self.view(&data, target);
        let mut acc =
            json!({"bufferView": view, "componentType": 5126, "count": v.len(), "type": "VEC3"});
        if bounds {
            let mn = v.iter().fold(Vec3::splat(f32::INFINITY), |a, b| a.min(*b));
            let mx = v
                .iter()
                .fold(Vec3::splat(f32::NEG_INFINITY), |a, b| a.max(*b));
            acc["min"] = json!(mn.to_array());
            acc["max"] = json!(mx.to_array());
        }
        self.push(acc)
    }

    fn accessor_u8x4(&mut self, v: &[u8]) -> usize {
        let view = self.view(v, Some(34962));
        self.push(json!({"bufferView": view, "componentType": 5121, "count": v.len() / 4, "type": "VEC4"}))
    }

    fn accessor_f32x4(&mut self, v: &[f32]) -> usize {
        let data: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.view(&data, Some(34962));
        self.push(json!({"bufferView": view, "componentType": 5126, "count": v.len() / 4, "type": "VEC4"}))
    }

    fn indices(&mut self, v: &[u16]) -> usize {
        let data: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.view(&data, Some(34963));
        self.push(
            json!({"bufferView": view, "componentType": 5123, "count": v.len(), "type": "SCALAR"}),
        )
    }

    fn mat4(&mut self, v: &[f32]) -> usize {
        let data: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        let view = self.view(&data, None);
        self.push(json!({"bufferView": view, "componentType": 5126, "count": v.len() / 16, "type": "MAT4"}))
    }

    fn finish(mut self, mut doc: Value) -> Vec<u8> {
        while self.bin.len() % 4 != 0 {
            self.bin.push(0);
        }
        doc["buffers"] = json!([{"byteLength": self.bin.len()}]);
        doc["bufferViews"] = Value::Array(self.views);
        doc["accessors"] = Value::Array(self.accessors);
        let mut js = serde_json::to_vec(&doc).expect("JSON of plain values");
        while js.len() % 4 != 0 {
            js.push(b' ');
        }
        let total = 12 + 8 + js.len() + 8 + self.bin.len();
        let mut out = Vec::with_capacity(total);
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(js.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&js);
        out.extend_from_slice(&(self.bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&self.bin);
        out
    }
}
