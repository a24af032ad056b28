//! Builds the fuzz targets' seed corpora into `OUT/<target>/`: small crops of the real frames
//! (`../shared/real`: five_people.pcd, rooms-dev PNGs) rewritten in every layout, small HDF5
//! files of the contract, a one-triangle skinned glTF, the preset sets' TOML and the shipped
//! model's config.json. `SEEDS_OUT=OUT SEEDS_REAL=REAL_DIR SEEDS_REPO=REPO_DIR seeds`;
//! nothing of the real files is committed.
//!
//! A libFuzzer binary like the targets (cargo fuzz instruments everything it builds, and only
//! libFuzzer's `main` links against that): it does its work in the init hook and exits.
#![no_main]
#![allow(unreachable_code)]

use std::path::PathBuf;

use dataset::frames::{lzf_compress, read_frame, write_grey16, write_pcd, DepthFrame, PcdData};

libfuzzer_sys::fuzz_target!(
    init: {
        build_seeds();
        std::process::exit(0);
    },
    |_data: &[u8]| {}
);

fn build_seeds() {
    let var = |k: &str| PathBuf::from(std::env::var_os(k).unwrap_or_else(|| panic!("{k} unset")));
    let (out, real, repo) = (&var("SEEDS_OUT"), &var("SEEDS_REAL"), &var("SEEDS_REPO"));
    let dir = |t: &str| {
        let d = out.join(t);
        std::fs::create_dir_all(&d).unwrap();
        d
    };
    // PCD: windows of the real cloud's depth, back to points through its intrinsics.
    let cloud = read_frame(&real.join("five_people.pcd")).expect("five_people.pcd");
    let k = cloud.intrinsics.expect("five_people.pcd intrinsics");
    let mut lzf_inputs: Vec<Vec<u8>> = Vec::new();
    for (n, &(u0, v0, w, h)) in [(300, 200, 16, 12), (100, 300, 8, 6), (0, 0, 12, 4), (500, 100, 24, 2)]
        .iter()
        .enumerate()
    {
        let xyz = crop_points(&cloud, &k, u0, v0, w, h);
        for (layout, t) in [
            (PcdData::Ascii, "pcd_ascii"),
            (PcdData::Binary, "pcd_binary"),
            (PcdData::BinaryCompressed, "pcd_compressed"),
        ] {
            write_pcd(&dir(t).join(format!("real-crop{n}.pcd")), &xyz, w, h, layout).unwrap();
            std::fs::write(
                dir(t).join(format!("real-crop{n}-rgba.pcd")),
                pcd_xyz_rgba(&xyz, w, h, layout),
            )
            .unwrap();
        }
        let raw: Vec<u8> = xyz.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
        lzf_inputs.push(raw);
    }
    // LZF: the expected length (u16 LE), then the stream.
    for (n, raw) in lzf_inputs.iter().enumerate() {
        let mut case = (raw.len() as u16).to_le_bytes().to_vec();
        case.extend(lzf_compress(raw));
        std::fs::write(dir("lzf").join(format!("real-crop{n}.lzf")), case).unwrap();
    }
    // PNG: windows of the rooms-dev frames, rewritten as 16-bit grey.
    let mut pngs: Vec<PathBuf> = std::fs::read_dir(real.join("rooms-dev/png16"))
        .expect("rooms-dev/png16")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    pngs.sort();
    for (n, p) in pngs.iter().take(4).enumerate() {
        let f = read_frame(p).expect("rooms-dev PNG");
        for (m, &(u0, v0, w, h)) in [(200, 200, 16, 12), (0, 0, 7, 5)].iter().enumerate() {
            let mm: Vec<u16> = (0..h)
                .flat_map(|v| (0..w).map(move |u| (u, v)))
                .map(|(u, v)| (f.depth[(v0 + v) * f.width + u0 + u] * 1000.0).round() as u16)
                .collect();
            write_grey16(&dir("png").join(format!("real{n}-crop{m}.png")), &mm, w, h).unwrap();
        }
    }
    // HDF5: small files of the contract, and one whose depth chunk is damaged.
    for (n, &(len, w, h)) in [(1, 8, 6), (2, 16, 12), (3, 4, 3)].iter().enumerate() {
        dataset::test_util::write_file(&dir("hdf5").join(format!("samples{n}.h5")), len, w, h)
            .unwrap();
    }
    let damaged = dir("hdf5").join("damaged.h5");
    dataset::test_util::write_file(&damaged, 2, 8, 6).unwrap();
    dataset::test_util::damage(&damaged, 1, dataset::test_util::Damage::Truncated).unwrap();
    // glTF: one skinned triangle, as a .glb and as JSON with a data URI.
    let (json, bin) = triangle();
    std::fs::write(dir("gltf").join("triangle.glb"), glb(&json, &bin)).unwrap();
    let mut with_uri = json.clone();
    with_uri["buffers"][0]["uri"] = format!("data:application/octet-stream;base64,{}", b64(&bin)).into();
    std::fs::write(dir("gltf").join("triangle.gltf"), serde_json_to_vec(&with_uri)).unwrap();
    // Scene TOML: the presets as `raycast-gen --set NAME --print-config` prints them.
    for name in ["1", "2", "3", "4", "room", "room-tof", "room-people"] {
        if let Ok(s) = raycast_gen::scene::sets::SetDef::preset_named(name) {
            std::fs::write(dir("scene_toml").join(format!("{name}.toml")), s.to_toml()).unwrap();
        }
    }
    // config.json: the shipped model's.
    std::fs::copy(
        repo.join("assets/models/room-skip/config.json"),
        dir("config_json").join("room-skip.json"),
    )
    .unwrap();
}

fn crop_points(
    f: &DepthFrame,
    k: &dataset::Intrinsics,
    u0: usize,
    v0: usize,
    w: usize,
    h: usize,
) -> Vec<[f32; 3]> {
    let mut xyz = Vec::new();
    for v in v0..v0 + h {
        for u in u0..u0 + w {
            let z = f.depth[v * f.width + u] as f64;
            xyz.push(if z > 0.0 {
                [
                    ((u as f64 - k.cx) * z / k.fx) as f32,
                    ((v as f64 - k.cy) * z / k.fy) as f32,
                    z as f32,
                ]
            } else {
                [f32::NAN; 3]
            });
        }
    }
    xyz
}

/// The real file's field layout (x y z F4, rgba U4) in `layout`.
fn pcd_xyz_rgba(xyz: &[[f32; 3]], w: usize, h: usize, layout: PcdData) -> Vec<u8> {
    let name = match layout {
        PcdData::Ascii => "ascii",
        PcdData::Binary => "binary",
        PcdData::BinaryCompressed => "binary_compressed",
    };
    let n = xyz.len();
    let mut out = format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z rgba\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH {w}\nHEIGHT {h}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {name}\n"
    )
    .into_bytes();
    let rgba = |i: usize| (0xff00_0000u32 | (i as u32).wrapping_mul(2654435761) >> 8).to_le_bytes();
    match layout {
        PcdData::Ascii => {
            for (i, p) in xyz.iter().enumerate() {
                let c = u32::from_le_bytes(rgba(i));
                out.extend(format!("{} {} {} {c}\n", p[0], p[1], p[2]).bytes());
            }
        }
        PcdData::Binary => {
            for (i, p) in xyz.iter().enumerate() {
                for v in p {
                    out.extend(v.to_le_bytes());
                }
                out.extend(rgba(i));
            }
        }
        PcdData::BinaryCompressed => {
            let mut raw = Vec::new();
            for a in 0..3 {
                for p in xyz {
                    raw.extend(p[a].to_le_bytes());
                }
            }
            for i in 0..n {
                raw.extend(rgba(i));
            }
            let c = lzf_compress(&raw);
            out.extend((c.len() as u32).to_le_bytes());
            out.extend((raw.len() as u32).to_le_bytes());
            out.extend(c);
        }
    }
    out
}

/// A one-triangle mesh skinned to one joint named `head`, and its binary buffer.
fn triangle() -> (serde_json::Value, Vec<u8>) {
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
        for x in [1f32, 0.0, 0.0, 0.0] {
            bin.extend(x.to_le_bytes());
        }
    }
    for r in 0..4 {
        for c in 0..4 {
            bin.extend((if r == c { 1f32 } else { 0.0 }).to_le_bytes());
        }
    }
    let json = serde_json::json!({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"mesh": 0, "skin": 0}, {"name": "head"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "JOINTS_0": 1, "WEIGHTS_0": 2}}]}],
        "skins": [{"joints": [1], "inverseBindMatrices": 3}],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 12},
            {"buffer": 0, "byteOffset": 48, "byteLength": 48},
            {"buffer": 0, "byteOffset": 96, "byteLength": 64}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5121, "count": 3, "type": "VEC4"},
            {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC4"},
            {"bufferView": 3, "componentType": 5126, "count": 1, "type": "MAT4"}]
    });
    (json, bin)
}

fn serde_json_to_vec(v: &serde_json::Value) -> Vec<u8> {
    serde_json::to_vec(v).unwrap()
}

fn glb(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json_to_vec(json);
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

fn b64(bin: &[u8]) -> String {
    let table = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bin.chunks(3) {
        let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            s.push(if k <= c.len() { table[(n >> (18 - 6 * k) & 63) as usize] as char } else { '=' });
        }
    }
    s
}

