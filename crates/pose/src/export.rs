//! Writes a frame's labelled cloud and skeleton for viewers: PLY (Open3D, MeshLab, PCL), PCD
//! (PCL's `PointXYZRGBL`), and a PNG of the skeleton projected over the label image, all
//! coloured by Table 3.1. Each file is written whole: under a temporary name, renamed into place
//! once written ([`dataset::atomic`]).

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use dataset::{classes::colour, label_image, Intrinsics};
use glam::DVec3;
use image::{Rgb, RgbImage};

use crate::cloud::{project, PartClouds};
use crate::error::{Error, Result};
use crate::estimate::{people_of, Found, Options, PersonPoses};

use crate::fit::Skeleton;
use crate::source::Source;

/// PLY body encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlyFormat {
    Ascii,
    #[default]
    BinaryLittleEndian,
}

/// Writes `img` as a PNG at `path`, whole.
fn save_png(path: &Path, img: &RgbImage) -> Result<()> {
    let staged = dataset::atomic::Staged::new(path);
    img.save_with_format(staged.path(), image::ImageFormat::Png)
        .map_err(Error::io(path))?;
    staged.commit_unsynced().map_err(Error::io(path))
}

/// Vertices with colour and class, plus optional edges, as one PLY file.
fn write_ply(
    path: &Path,
    verts: &[(DVec3, u8)],
    edges: &[(u32, u32)],
    fmt: PlyFormat,
) -> Result<()> {
    let vertices: Vec<[f32; 3]> = verts.iter().map(|(p, _)| p.as_vec3().to_array()).collect();
    let class: Vec<u8> = verts.iter().map(|&(_, c)| c).collect();
    let edges: Vec<[u32; 2]> = edges.iter().map(|&(a, b)| [a, b]).collect();
    dataset::ply::Ply {
        comment: "pose crate: OpenCV camera frame (x right, y down, z forward), metres",
        vertices: &vertices,
        class: &class,
        edges: &edges,
        triangles: &[],
        binary: fmt == PlyFormat::BinaryLittleEndian,
    }
    .write(path)
    .map_err(Error::io(path))
}

/// The labelled cloud as PLY: x y z (float), red green blue label (uchar).
pub fn write_cloud_ply(path: &Path, clouds: &PartClouds, fmt: PlyFormat) -> Result<()> {
    let verts: Vec<_> = clouds.labelled().map(|(c, p)| (p, c)).collect();
    write_ply(path, &verts, &[], fmt)
}

/// Per fitted part of every skeleton: the centre and both ends of its axis segment (± half
/// length).
fn skeleton_segments(skels: &[Skeleton]) -> Vec<(u8, DVec3, DVec3, DVec3)> {
    skels
        .iter()
        .flat_map(|s| &s.parts)
        .filter_map(|p| {
            let (c, a) = (p.centre()?, p.axis()?);
            let h = p.half_length.unwrap_or(0.0);
            Some((p.class, c, c - a * h, c + a * h))
        })
        .collect()
}

/// The skeleton as PLY: three vertices per fitted part (centre, axis ends) and one edge between
/// the ends, so Open3D's `read_line_set` and MeshLab show the axes.
pub fn write_skeleton_ply(path: &Path, skels: &[Skeleton], fmt: PlyFormat) -> Result<()> {
    let mut verts = Vec::new();
    let mut edges = Vec::new();
    for (c, centre, a, b) in skeleton_segments(skels) {
        let i = verts.len() as u32;
        verts.extend([(centre, c), (a, c), (b, c)]);
        edges.push((i + 1, i + 2));
    }
    write_ply(path, &verts, &edges, fmt)
}

/// The labelled cloud as a binary PCD v0.7 with PCL's `PointXYZRGBL` layout (rgb packed into a
/// float as PCL does, label a uint32).
pub fn write_cloud_pcd(path: &Path, clouds: &PartClouds) -> Result<()> {
    let staged = dataset::atomic::Staged::new(path);
    let go = || -> std::io::Result<()> {
        let mut w = BufWriter::new(std::fs::File::create(staged.path())?);
        let n = clouds.len();
        write!(
            w,
            "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z rgb label\nSIZE 4 4 4 4 4\nTYPE F F F F U\nCOUNT 1 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n"
        )?;
        for (c, p) in clouds.labelled() {
            let [r, g, b] = colour(c);
            let rgb = f32::from_bits(((r as u32) << 16) | ((g as u32) << 8) | b as u32);
            for x in [p.x as f32, p.y as f32, p.z as f32, rgb] {
                w.write_all(&x.to_le_bytes())?;
            }
            w.write_all(&(c as u32).to_le_bytes())?;
        }
        w.flush()
    };
    go().map_err(Error::io(path))?;
    staged.commit_unsynced().map_err(Error::io(path))
}

fn dot(img: &mut RgbImage, x: f64, y: f64, r: f64, c: Rgb<u8>) {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let ri = r.ceil() as i64;
    for dy in -ri..=ri {
        for dx in -ri..=ri {
            let (px, py) = (x.round() as i64 + dx, y.round() as i64 + dy);
            if ((dx * dx + dy * dy) as f64) <= r * r && (0..w).contains(&px) && (0..h).contains(&py)
            {
                img.put_pixel(px as u32, py as u32, c);
            }
        }
    }
}

fn line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), r: f64, c: Rgb<u8>) {
    let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
    // Cap the step count: an axis end near the camera plane can project far off the image.
    let steps = (len * 2.0).ceil().min(20_000.0) as usize + 1;
    for i in 0..=steps {
        let t = i as f64 / steps as f64;
        dot(img, a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t, r, c);
    }
}

/// Draws the skeleton over `img`: each axis a white segment, each centre a white-ringed dot in
/// its part's colour (white keeps both visible on their own part's colour).
pub fn draw_skeleton(img: &mut RgbImage, k: &Intrinsics, skels: &[Skeleton]) {
    let scale = (img.width().max(img.height()) as f64 / 640.0).max(0.25);
    let segs = skeleton_segments(skels);
    for &(_, _, a, b) in &segs {
        if let (Some(pa), Some(pb)) = (project(k, a), project(k, b)) {
            line(img, pa, pb, 1.0 * scale, Rgb([255, 255, 255]));
        }
    }
    for &(c, centre, _, _) in &segs {
        if let Some((x, y)) = project(k, centre) {
            dot(img, x, y, 5.0 * scale, Rgb([255, 255, 255]));
            dot(img, x, y, 3.5 * scale, Rgb(colour(c)));
        }
    }
}

/// The bones drawn between joints (names of [`crate::joints::JOINTS`]; "hips" is the hips'
/// midpoint), as a Kinect tracker's skeleton is drawn.
const BONES: [(&str, &str); 14] = [
    ("head", "neck"),
    ("neck", "shoulder_left"),
    ("neck", "shoulder_right"),
    ("shoulder_left", "elbow_left"),
    ("shoulder_right", "elbow_right"),
    ("elbow_left", "wrist_left"),
    ("elbow_right", "wrist_right"),
    ("neck", "hips"),
    ("hips", "hip_left"),
    ("hips", "hip_right"),
    ("hip_left", "knee_left"),
    ("hip_right", "knee_right"),
    ("knee_left", "ankle_left"),
    ("knee_right", "ankle_right"),
];

/// The class whose colour a joint's dot takes: the part below it (the head's for the head,
/// the torso half's for the neck and hips, the forearm's and shin's for wrists and ankles).
fn joint_class(name: &str) -> u8 {
    let right = u8::from(name.ends_with("_right"));
    let base = match name.split('_').next().unwrap_or("") {
        "head" => 1,
        "neck" => 3,
        "shoulder" => 5,
        "elbow" | "wrist" => 7,
        "hip" => 9,
        _ => 11, // knee, ankle
    };
    base + right
}

/// Depth as grey (near light, far dark; no reading and background black), each person's pixels
/// tinted with their part's colour: the backdrop of the joints picture.
pub fn depth_backdrop(depth: &[f32], label: &[u8], width: usize, max_depth: f32) -> RgbImage {
    let seen = || depth.iter().copied().filter(|&d| d > 0.0 && d < max_depth);
    let lo = seen().fold(f32::INFINITY, f32::min);
    let span = (seen().fold(0.0, f32::max) - lo).max(1e-3);
    let height = depth.len() / width.max(1);
    RgbImage::from_fn(width as u32, height as u32, |x, y| {
        let i = y as usize * width + x as usize;
        let d = depth[i];
        if d <= 0.0 || d >= max_depth {
            return Rgb([0, 0, 0]);
        }
        let g = 60.0 + 170.0 * (1.0 - (d - lo) / span);
        let c = match label[i] {
            0 => [g; 3],
            k => colour(k).map(|c| 0.45 * g + 0.55 * c as f32),
        };
        Rgb(c.map(|v| v.clamp(0.0, 255.0) as u8))
    })
}

/// Each person's joints and the bones between them over `img` (white bones on a dark rim,
/// dots in their part's colour); joints not found are left out with their bones.
pub fn draw_joints(img: &mut RgbImage, k: &Intrinsics, people: &[PersonPoses]) {
    let scale = (img.width().max(img.height()) as f64 / 640.0).max(0.25);
    for person in people {
        let at = |name: &str| -> Option<(f64, f64)> {
            let pos = |n: &str| person.joints.iter().find(|j| j.name == n)?.position();
            let p = match name {
                "hips" => (pos("hip_left")? + pos("hip_right")?) / 2.0,
                n => pos(n)?,
            };
            project(k, p)
        };
        for (r, c) in [(2.5, Rgb([0, 0, 0])), (1.2, Rgb([255, 255, 255]))] {
            for (a, b) in BONES {
                if let (Some(pa), Some(pb)) = (at(a), at(b)) {
                    line(img, pa, pb, r * scale, c);
                }
            }
        }
        for j in &person.joints {
            if let Some((x, y)) = at(&j.name) {
                dot(img, x, y, 5.0 * scale, Rgb([0, 0, 0]));
                dot(img, x, y, 3.5 * scale, Rgb(colour(joint_class(&j.name))));
            }
        }
    }
}

/// Writes `cloud.ply`, `cloud.pcd`, `skeleton.ply`, `skeleton.json`, `skeleton.png` (the parts'
/// axes over the labels) and `joints.png` (the joints over the depth) for data slot `slot`
/// into `out` (created if needed); returns the paths written.
pub fn export_sample(
    data: &Path,
    pred: Option<&Path>,
    slot: usize,
    out: &Path,
    opts: &Options,
    fmt: PlyFormat,
) -> Result<Vec<PathBuf>> {
    export_source(&Source::open(data, pred)?, slot, out, opts, fmt)
}

/// [`export_sample`] for an open source (a samples file, or real frames with predictions).
pub fn export_source(
    src: &Source,
    slot: usize,
    out: &Path,
    opts: &Options,
    fmt: PlyFormat,
) -> Result<Vec<PathBuf>> {
    let fr = src.load_slot(slot)?;
    let meta = src.meta();
    let clouds = fr.clouds(meta, &opts.cloud)?;
    let found = people_of(src, &fr, opts)?;
    let skels: Vec<Skeleton> = found.iter().map(|f| f.skeleton.clone()).collect();
    std::fs::create_dir_all(out).map_err(Error::io(out))?;
    let paths: Vec<PathBuf> = [
        "cloud.ply",
        "cloud.pcd",
        "skeleton.ply",
        "skeleton.json",
        "skeleton.png",
        "joints.png",
    ]
    .iter()
    .map(|n| out.join(n))
    .collect();
    write_cloud_ply(&paths[0], &clouds, fmt)?;
    write_cloud_pcd(&paths[1], &clouds)?;
    write_skeleton_ply(&paths[2], &skels, fmt)?;
    let people: Vec<PersonPoses> = found.iter().map(Found::poses).collect();
    let json = serde_json::to_string_pretty(&people).map_err(Error::io(&paths[3]))?;
    dataset::atomic::write(&paths[3], json.as_bytes()).map_err(Error::io(&paths[3]))?;
    let mut img = label_image(&fr.label, meta.width, meta.height);
    draw_skeleton(&mut img, &meta.intrinsics, &skels);
    let mut joints = depth_backdrop(&fr.depth, &fr.label, meta.width, meta.max_depth);
    draw_joints(&mut joints, &meta.intrinsics, &people);
    for (img, path) in [(&img, &paths[4]), (&joints, &paths[5])] {
        save_png(path, img)?;
    }
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::joints::Joint;

    /// Bones join the joints that were found (white between them, the dots in their part's
    /// colour over the grey depth); a bone to a joint not found is left out.
    #[test]
    fn joints_picture_draws_found_bones_only() {
        let (w, h) = (64usize, 48usize);
        let depth = vec![2.0f32; w * h];
        let mut img = depth_backdrop(&depth, &vec![0; w * h], w, 10.0);
        let k = Intrinsics {
            fx: 50.0,
            fy: 50.0,
            cx: 32.0,
            cy: 24.0,
        };
        let joint = |name: &str, at: Option<[f64; 3]>| Joint {
            name: name.into(),
            position: at,
            support: 1,
            confidence: 1.0,
        };
        // Head at pixel (32, 8), neck at (32, 24); the left shoulder was not found.
        let person = PersonPoses {
            truth: None,
            pixels: 0,
            parts: vec![],
            joints: vec![
                joint("head", Some([0.0, -0.64, 2.0])),
                joint("neck", Some([0.0, 0.0, 2.0])),
                joint("shoulder_left", None),
            ],
        };
        draw_joints(&mut img, &k, &[person]);
        assert_eq!(img.get_pixel(32, 16).0, [255, 255, 255]);
        assert_eq!(img.get_pixel(32, 8).0, colour(1));
        assert_eq!(img.get_pixel(32, 24).0, colour(3));
        // Away from the bone: the backdrop's grey, untouched.
        assert_eq!(img.get_pixel(10, 40).0, img.get_pixel(60, 40).0);
        assert!(img
            .get_pixel(10, 40)
            .0
            .iter()
            .all(|&c| c == img.get_pixel(10, 40).0[0]));
    }
}
