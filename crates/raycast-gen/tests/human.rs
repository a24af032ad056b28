//! The MakeHuman asset, its part labels, shape, posing, skinning and self-intersection checks.

use glam::Vec3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use raycast_gen::human::body::BodySampler;
use raycast_gen::human::shape::{self, Phenotype, AGE_CHILD};
use raycast_gen::human::skeleton::{forward, skin};
use raycast_gen::human::{HumanModel, PartTable, Pose};
use raycast_gen::Error;

fn model() -> HumanModel {
    HumanModel::default_human().expect("embedded human loads")
}

#[test]
fn asset_has_the_game_engine_skeleton_and_body_mesh() {
    let m = model();
    assert_eq!(m.joint_names.len(), 53);
    assert_eq!(m.positions.len(), 13_380);
    assert_eq!(m.triangles.len(), 2 * 13_378);
    assert_eq!(m.targets.len(), 66);
    assert!(m.targets.iter().all(|t| t.joint_offsets.is_some()));
    for name in [
        "pelvis",
        "head",
        "upperarm_l",
        "lowerarm_r",
        "thigh_l",
        "calf_r",
        "hand_l",
        "foot_r",
    ] {
        assert!(m.joint_index(name).is_some(), "{name}");
    }
    // Rest-pose stature of the neutral body is a plausible adult's.
    let s = shape::stature(&m.positions);
    assert!((1.55..1.8).contains(&s), "stature {s}");
}

#[test]
fn every_vertex_has_one_of_twelve_parts_in_plausible_shares_and_left_is_the_persons_left() {
    let m = model();
    let mut count = [0usize; 13];
    let mut sum_x = [0f64; 13];
    for (p, v) in m.vertex_part.iter().zip(&m.positions) {
        assert!((1..=12).contains(p));
        count[*p as usize] += 1;
        sum_x[*p as usize] += v.x as f64;
    }
    // Surface-area shares, which do not depend on how finely MakeHuman meshed the hands or face.
    let mut area = [0f64; 13];
    for (t, &p) in m.triangles.iter().zip(&m.triangle_part) {
        let [a, b, c] = t.map(|i| m.positions[i as usize]);
        area[p as usize] += 0.5 * (b - a).cross(c - a).length() as f64;
    }
    let total: f64 = area.iter().sum();
    for k in 1..=12 {
        let share = area[k] / total;
        assert!(count[k] > 100, "part {k} has {} vertices", count[k]);
        assert!(
            (0.02..0.2).contains(&share),
            "part {k} has {:.1}% of the surface",
            100.0 * share
        );
        // +x is the person's left in the rest pose (glTF body facing +Z, Y up).
        let mean_x = sum_x[k] / count[k] as f64;
        if k % 2 == 1 {
            assert!(mean_x > 0.0, "left part {k} at x = {mean_x}");
        } else {
            assert!(mean_x < 0.0, "right part {k} at x = {mean_x}");
        }
    }
    // Left/right pairs are mirror images: similar areas.
    for k in (1..=12).step_by(2) {
        assert!(
            (area[k] / area[k + 1] - 1.0).abs() < 0.1,
            "parts {k}/{} areas {} {}",
            k + 1,
            area[k],
            area[k + 1]
        );
    }
}

#[test]
fn skinning_in_the_bind_pose_reproduces_the_rest_mesh() {
    let m = model();
    let shaped = shape::apply(&m, &vec![0.0; m.targets.len()]);
    let posed = forward(&m, &shaped, &Pose::rest(&m));
    let v = skin(&m, &shaped, &posed);
    let worst = v
        .iter()
        .zip(&m.positions)
        .map(|(a, b)| a.distance(*b))
        .fold(0.0, f32::max);
    assert!(
        worst < 1e-5,
        "bind-pose skinning moved a vertex by {worst} m"
    );
    // And joint heads stay at the bind pose.
    for (h, b) in posed.joint_heads().iter().zip(m.joint_heads()) {
        assert!(h.distance(b) < 1e-5);
    }
}

#[test]
fn the_same_seed_gives_the_same_pose_and_vertices_bit_for_bit() {
    let m = model();
    let s = BodySampler::new(&m);
    let a = s.sample(&mut ChaCha8Rng::seed_from_u64(42), 0).unwrap();
    let b = s.sample(&mut ChaCha8Rng::seed_from_u64(42), 0).unwrap();
    let c = s.sample(&mut ChaCha8Rng::seed_from_u64(43), 0).unwrap();
    assert_eq!(a.pose, b.pose);
    assert_eq!(a.phenotype, b.phenotype);
    let bits = |v: &[Vec3]| {
        v.iter()
            .flat_map(|p| p.to_array())
            .map(f32::to_bits)
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a.vertices), bits(&b.vertices));
    assert_ne!(a.pose, c.pose);
    assert!(s.limits.contains(&a.pose));
}

#[test]
fn shapes_span_children_and_adults_of_plausible_stature() {
    let m = model();
    let s = BodySampler::new(&m);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut kids, mut adults) = (Vec::new(), Vec::new());
    for _ in 0..300 {
        let p = s.sample_phenotype(&mut rng);
        let st = shape::stature(&shape::apply(&m, &p.target_weights(&m)).positions);
        if p.age < 0.5 {
            kids.push((p.age, st))
        } else {
            adults.push(st)
        }
    }
    assert!(kids.len() > 30 && adults.len() > 150);
    let range = |v: &[f32]| {
        (
            v.iter().copied().fold(f32::INFINITY, f32::min),
            v.iter().copied().fold(0.0, f32::max),
        )
    };
    let young: Vec<f32> = kids
        .iter()
        .filter(|(a, _)| *a < AGE_CHILD + 0.08)
        .map(|k| k.1)
        .collect();
    let (ylo, yhi) = range(&young);
    assert!(
        ylo >= 0.98 && yhi <= 1.3,
        "children aged ~11: {ylo:.2}–{yhi:.2} m"
    );
    let (alo, ahi) = range(&adults);
    assert!(
        alo >= 1.49 && ahi <= 1.96 && ahi - alo > 0.3,
        "adults: {alo:.2}–{ahi:.2} m"
    );
    // Gender moves the body: the same sliders with gender 0 and 1 differ.
    let f = shape::apply(
        &m,
        &Phenotype {
            gender: 0.0,
            ..Default::default()
        }
        .target_weights(&m),
    );
    let male = shape::apply(
        &m,
        &Phenotype {
            gender: 1.0,
            ..Default::default()
        }
        .target_weights(&m),
    );
    let moved = f
        .positions
        .iter()
        .zip(&male.positions)
        .map(|(a, b)| a.distance(*b))
        .fold(0.0, f32::max);
    assert!(
        moved > 0.02,
        "gender morph moved vertices by at most {moved} m"
    );
}

#[test]
fn t_pose_is_accepted_and_a_forearm_through_the_torso_is_rejected() {
    let m = model();
    let s = BodySampler::new(&m);
    let shaped = shape::apply(&m, &Phenotype::default().target_weights(&m));
    assert!(s.check(&shaped, &Pose::rest(&m)).is_ok());
    let t = Pose::t_pose(&m).unwrap();
    let posed = s.check(&shaped, &t).expect("T-pose accepted");
    // In the T-pose the arms are horizontal: the wrist is at shoulder height.
    let heads = posed.joint_heads();
    let (sh, wr) = (
        heads[m.joint_index("upperarm_l").unwrap()],
        heads[m.joint_index("hand_l").unwrap()],
    );
    assert!(
        (sh.y - wr.y).abs() < 0.08,
        "shoulder y {} wrist y {}",
        sh.y,
        wr.y
    );
    // Upper arm swung 60° inwards: the forearm passes through the chest.
    let mut bad = Pose::rest(&m);
    bad.euler[m.joint_index("upperarm_l").unwrap()] = Vec3::new(0.0, 0.0, (-60f32).to_radians());
    let c = s.check(&shaped, &bad).expect_err("forearm through torso");
    assert!(c.b == "forearm_l" || c.a == "forearm_l", "{c:?}");
    // One thigh through the other: 60° of adduction (35° only crosses it in front).
    let mut legs = Pose::rest(&m);
    let thigh = m.joint_index("thigh_l").unwrap();
    legs.euler[thigh] = Vec3::new(0.0, 0.0, 35f32.to_radians());
    assert!(s.check(&shaped, &legs).is_ok());
    legs.euler[thigh] = Vec3::new(0.0, 0.0, 60f32.to_radians());
    let c = s.check(&shaped, &legs).expect_err("thigh through thigh");
    assert_eq!((c.a, c.b), ("thigh_l", "thigh_r"));
}

#[test]
fn rejection_is_counted_and_moderate() {
    let m = model();
    let s = BodySampler::new(&m);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let n = 60;
    let tries: usize = (0..n).map(|i| s.sample(&mut rng, i).unwrap().tries).sum();
    let rate = (tries - n as usize) as f64 / tries as f64;
    assert!(rate > 0.0 && rate < 0.6, "rejection rate {rate}");
}

// ---- bad input -------------------------------------------------------------------------

fn gltf_json(skin: bool, weight: f32) -> String {
    // One triangle, one joint; buffer as a data URI.
    let mut bin: Vec<u8> = Vec::new();
    for v in [[0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for x in v {
            bin.extend(x.to_le_bytes());
        }
    }
    for _ in 0..3 {
        bin.extend([0u8, 0, 0, 0]);
    }
    for _ in 0..3 {
        for x in [weight, 0.0, 0.0, 0.0] {
            bin.extend(x.to_le_bytes());
        }
    }
    for x in glam::Mat4::IDENTITY.to_cols_array() {
        bin.extend(x.to_le_bytes());
    }
    use std::fmt::Write;
    let mut b64 = String::new();
    let table = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    for c in bin.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                b64.push(table[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                b64.push('=');
            }
        }
    }
    let mut s = String::new();
    let skin_part = if skin { r#","skin":0"# } else { "" };
    let skins = if skin {
        r#","skins":[{"joints":[1],"inverseBindMatrices":3}]"#
    } else {
        ""
    };
    write!(
        s,
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0,1]}}],
"nodes":[{{"mesh":0{skin_part}}},{{"name":"head"}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"JOINTS_0":1,"WEIGHTS_0":2}}}}]}}]{skins},
"buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{b64}"}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":12}},{{"buffer":0,"byteOffset":48,"byteLength":48}},{{"buffer":0,"byteOffset":96,"byteLength":64}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
{{"bufferView":1,"componentType":5121,"count":3,"type":"VEC4"}},
{{"bufferView":2,"componentType":5126,"count":3,"type":"VEC4"}},
{{"bufferView":3,"componentType":5126,"count":1,"type":"MAT4"}}]}}"#,
        bin.len()
    )
    .unwrap();
    s
}

fn load_err(name: &str, content: Option<&[u8]>, parts: &PartTable) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    if let Some(c) = content {
        std::fs::write(&p, c).unwrap();
    }
    let e = HumanModel::load(&p, parts).expect_err("must fail");
    assert!(matches!(e, Error::Human { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(msg.contains(name), "message names the file: {msg}");
    msg
}

#[test]
fn bad_humans_get_clear_errors_naming_the_file() {
    let parts = PartTable::game_engine();
    assert!(load_err("missing.glb", None, &parts).contains("no such file"));
    assert!(load_err("junk.glb", Some(b"definitely not a glTF"), &parts)
        .contains("not a readable glTF"));
    let good = gltf_json(true, 1.0);
    HumanModel::load(
        &{
            let d = tempfile::tempdir().unwrap().keep();
            let p = d.join("ok.gltf");
            std::fs::write(&p, &good).unwrap();
            p
        },
        &parts,
    )
    .expect("a one-triangle skinned glTF loads");
    assert!(load_err(
        "noskin.gltf",
        Some(gltf_json(false, 1.0).as_bytes()),
        &parts
    )
    .contains("no skinned mesh"));
    assert!(load_err(
        "nan.gltf",
        Some(gltf_json(true, f32::NAN).as_bytes()),
        &parts
    )
    .contains("non-finite"));
    let mut partial = PartTable::game_engine();
    partial.bones.remove("head");
    assert!(load_err("unmapped.gltf", Some(good.as_bytes()), &partial)
        .contains("bones absent from the part table: head"));
}

#[test]
fn part_tables_load_from_toml_and_reject_unknown_parts() {
    let dir = tempfile::tempdir().unwrap();
    let ok = dir.path().join("parts.toml");
    std::fs::write(
        &ok,
        "midline_x = 0.0\n[bones]\nhead = \"head\"\nupperarm_l = \"upper_arm_left\"\n",
    )
    .unwrap();
    let t = PartTable::from_file(&ok).unwrap();
    assert_eq!(t.bones.len(), 2);
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[bones]\nhead = \"tentacle\"\n").unwrap();
    let e = PartTable::from_file(&bad).unwrap_err().to_string();
    assert!(e.contains("bad.toml") && e.contains("tentacle"), "{e}");
}

/// The embedded asset's JSON chunk and BIN chunk.
fn glb_parts() -> (serde_json::Value, Vec<u8>) {
    let b = raycast_gen::human::model::DEFAULT_HUMAN_GLB;
    let u = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap()) as usize;
    let jl = u(12);
    let json = serde_json::from_slice(&b[20..20 + jl]).unwrap();
    let bl = u(20 + jl);
    (json, b[28 + jl..28 + jl + bl].to_vec())
}

fn glb(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    while j.len() % 4 != 0 {
        j.push(b' ');
    }
    let total = 12 + 8 + j.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((j.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(j);
    out.extend((bin.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(bin);
    out
}

#[test]
fn no_mutated_human_file_makes_the_loader_panic() {
    let parts = PartTable::game_engine();
    let (json, bin) = glb_parts();
    // The round trip itself loads.
    HumanModel::from_slice(&glb(&json, &bin), "rebuilt.glb", &parts).expect("rebuilt asset loads");
    let attr = |name: &str| {
        json["meshes"][0]["primitives"][0]["attributes"][name]
            .as_u64()
            .unwrap() as usize
    };
    let mut cases: Vec<(String, Vec<u8>)> = Vec::new();
    let mut mutate = |what: &str, f: &dyn Fn(&mut serde_json::Value, &mut Vec<u8>)| {
        let (mut j, mut b) = (json.clone(), bin.clone());
        f(&mut j, &mut b);
        cases.push((what.to_string(), glb(&j, &b)));
    };
    let (pos, weights, joints) = (attr("POSITION"), attr("WEIGHTS_0"), attr("JOINTS_0"));
    mutate("POSITION count one short", &|j, _| {
        let c = j["accessors"][pos]["count"].as_u64().unwrap();
        j["accessors"][pos]["count"] = (c - 1).into();
    });
    mutate("WEIGHTS_0 count beyond its buffer view", &|j, _| {
        j["accessors"][weights]["count"] = 10_000_000.into();
    });
    mutate("JOINTS_0 missing", &|j, _| {
        j["meshes"][0]["primitives"][0]["attributes"]
            .as_object_mut()
            .unwrap()
            .remove("JOINTS_0");
    });
    mutate("no skin", &|j, _| {
        for n in j["nodes"].as_array_mut().unwrap() {
            n.as_object_mut().unwrap().remove("skin");
        }
    });
    mutate("skin of no joints", &|j, _| {
        j["skins"][0]["joints"] = serde_json::json!([]);
    });
    mutate("NaN skin weight", &|j, b| {
        let view = j["accessors"][weights]["bufferView"].as_u64().unwrap() as usize;
        let off = j["bufferViews"][view]["byteOffset"].as_u64().unwrap_or(0) as usize
            + j["accessors"][weights]["byteOffset"].as_u64().unwrap_or(0) as usize;
        b[off..off + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    });
    mutate("joint index past the skin", &|j, b| {
        let view = j["accessors"][joints]["bufferView"].as_u64().unwrap() as usize;
        let off = j["bufferViews"][view]["byteOffset"].as_u64().unwrap_or(0) as usize;
        b[off] = 250;
    });
    mutate("joint offsets not a multiple of 3", &|j, _| {
        j["meshes"][0]["extras"]["jointOffsets"][0]
            .as_array_mut()
            .unwrap()
            .pop();
    });
    mutate("joint offsets holding text", &|j, _| {
        j["meshes"][0]["extras"]["jointOffsets"][1][4] = "x".into();
    });
    mutate("BIN chunk cut in half", &|_, b| b.truncate(b.len() / 2));
    let whole = raycast_gen::human::model::DEFAULT_HUMAN_GLB;
    for k in 1..=8 {
        let cut = whole.len() * k / 9;
        cases.push((format!("file cut at byte {cut}"), whole[..cut].to_vec()));
    }
    for (what, bytes) in &cases {
        let r = std::panic::catch_unwind(|| HumanModel::from_slice(bytes, "mutant.glb", &parts))
            .unwrap_or_else(|_| panic!("the loader panicked on a file with {what}"));
        let e = r
            .err()
            .unwrap_or_else(|| panic!("a file with {what} loaded"));
        assert!(e.to_string().contains("mutant.glb"), "{what}: {e}");
    }
}

/// Found by the fuzz target `gltf` (docs/fuzzing.md): a GLB header whose total length is under
/// its own 12 bytes made gltf 1.4 subtract past zero (a panic in builds with overflow checks).
#[test]
fn a_glb_header_shorter_than_itself_is_an_error_not_a_panic() {
    let parts = PartTable::game_engine();
    let (json, bin) = glb_parts();
    let mut whole = glb(&json, &bin);
    for length in [0u32, 11] {
        whole[8..12].copy_from_slice(&length.to_le_bytes());
        for bytes in [&whole[..12], &whole[..]] {
            let r = std::panic::catch_unwind(|| HumanModel::from_slice(bytes, "short.glb", &parts))
                .unwrap_or_else(|_| panic!("the loader panicked on a GLB length of {length}"));
            let e = r
                .err()
                .unwrap_or_else(|| panic!("a GLB claiming fewer bytes than its header loaded"));
            assert!(e.to_string().contains("short.glb"), "{e}");
        }
        let msg = load_err("short.glb", Some(&whole[..12]), &parts);
        assert!(msg.contains("fewer than the header's 12"), "{msg}");
    }
}

/// Found by the fuzz target `gltf` (docs/fuzzing.md): an accessor of a component type glTF
/// does not allow there (JOINTS_0 of floats) made gltf 1.4's reader reach `unreachable!()`.
#[test]
fn an_accessor_of_a_disallowed_component_type_is_an_error_not_a_panic() {
    let parts = PartTable::game_engine();
    let bytes = include_bytes!("data/fuzz-gltf-unreachable.glb");
    let r = std::panic::catch_unwind(|| HumanModel::from_slice(bytes, "fuzzed.glb", &parts))
        .expect("the loader panicked on the fuzzer's file");
    let e = r
        .err()
        .unwrap_or_else(|| panic!("the fuzzer's file loaded"))
        .to_string();
    assert!(e.contains("fuzzed.glb") && e.contains("glTF allows"), "{e}");
    // The same on the shipped asset: its JOINTS_0 made floats.
    let (mut json, bin) = glb_parts();
    let j = json["meshes"][0]["primitives"][0]["attributes"]["JOINTS_0"]
        .as_u64()
        .unwrap() as usize;
    json["accessors"][j]["componentType"] = 5126.into();
    let r = std::panic::catch_unwind(|| {
        HumanModel::from_slice(&glb(&json, &bin), "f32-joints.glb", &parts)
    })
    .expect("the loader panicked on float joints");
    assert!(r
        .err()
        .unwrap_or_else(|| panic!("float joints loaded"))
        .to_string()
        .contains("JOINTS_0"));
}

/// Found by the fuzz target `gltf` (docs/fuzzing.md): a POSITION naming an accessor the file
/// lacks made gltf-json 1.4's validation index past the accessors.
#[test]
fn a_position_of_a_missing_accessor_is_an_error_not_a_panic() {
    let parts = PartTable::game_engine();
    let bytes = include_bytes!("data/fuzz-gltf-position-index.glb");
    let r = std::panic::catch_unwind(|| HumanModel::from_slice(bytes, "fuzzed.glb", &parts))
        .expect("the loader panicked on the fuzzer's file");
    assert!(r
        .err()
        .unwrap_or_else(|| panic!("the fuzzer's file loaded"))
        .to_string()
        .contains("fuzzed.glb"));
    let (mut json, bin) = glb_parts();
    json["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 100_000.into();
    let r =
        std::panic::catch_unwind(|| HumanModel::from_slice(&glb(&json, &bin), "pos.glb", &parts))
            .expect("the loader panicked on a POSITION past the accessors");
    let e = r
        .err()
        .unwrap_or_else(|| panic!("a POSITION past the accessors loaded"))
        .to_string();
    assert!(e.contains("names accessor 100000"), "{e}");
}
