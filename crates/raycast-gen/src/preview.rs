//! Pictures a person looks at: labels in Table 3.1's colours, colour-mapped depth with the
//! sensor's holes marked, and the person instance map, side by side; posed bodies as PNG and
//! PLY meshes coloured by part.

use std::path::{Path, PathBuf};

use glam::Vec3;
use image::{Rgb, RgbImage};
use rand::SeedableRng;

use crate::error::{Error, Result};
use crate::human::body::PoseChoice;
use crate::human::HumanModel;
pub use dataset::label_image;

/// Person instances (0 = none) in distinct colours: one per person, black elsewhere.
pub fn instance_image(instance: &[u8], width: usize, height: usize) -> RgbImage {
    const PEOPLE: [[u8; 3]; 6] = [
        [230, 159, 0],
        [86, 180, 233],
        [0, 158, 115],
        [240, 228, 66],
        [204, 121, 167],
        [213, 94, 0],
    ];
    RgbImage::from_fn(width as u32, height as u32, |x, y| {
        match instance[y as usize * width + x as usize] {
            0 => Rgb([0, 0, 0]),
            k => Rgb(PEOPLE[(k as usize - 1) % PEOPLE.len()]),
        }
    })
}

/// Colour of pixels where the sensor gave no reading (depth 0): a flat grey no ramp colour uses.
pub const NO_READING: [u8; 3] = [128, 128, 128];

/// Depth as an RGB image: near warm, far cool (a turbo-like ramp over the scene's own range),
/// background (>= max_depth) black, no reading (depth 0, non-ideal sensors) grey.
pub fn depth_image(depth: &[f32], width: usize, height: usize, max_depth: f32) -> RgbImage {
    let hits = depth.iter().copied().filter(|&d| d > 0.0 && d < max_depth);
    let (lo, hi) = hits.fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), d| {
        (l.min(d), h.max(d))
    });
    let span = (hi - lo).max(1e-3);
    RgbImage::from_fn(width as u32, height as u32, |x, y| {
        let d = depth[y as usize * width + x as usize];
        if d >= max_depth {
            return Rgb([0, 0, 0]);
        }
        if d <= 0.0 {
            return Rgb(NO_READING);
        }
        let t = 1.0 - ((d - lo) / span).clamp(0.0, 1.0);
        Rgb(ramp(t))
    })
}

/// A blue -> cyan -> green -> yellow -> red ramp, t in [0, 1].
fn ramp(t: f32) -> [u8; 3] {
    let stops = [
        [48.0, 18.0, 59.0],
        [40.0, 150.0, 230.0],
        [60.0, 220.0, 120.0],
        [240.0, 210.0, 40.0],
        [200.0, 30.0, 20.0],
    ];
    let s = t * (stops.len() - 1) as f32;
    let i = (s.floor() as usize).min(stops.len() - 2);
    let f = s - i as f32;
    std::array::from_fn(|c| (stops[i][c] * (1.0 - f) + stops[i + 1][c] * f) as u8)
}

/// Images side by side with 4-pixel white gutters.
pub fn side_by_side(images: &[&RgbImage]) -> RgbImage {
    let gap = 4;
    let width = images.iter().map(|i| i.width()).sum::<u32>()
        + gap * (images.len() as u32).saturating_sub(1);
    let height = images.iter().map(|i| i.height()).max().unwrap_or(0);
    let mut out = RgbImage::from_pixel(width, height, Rgb([255, 255, 255]));
    let mut x = 0i64;
    for im in images {
        image::imageops::replace(&mut out, *im, x, 0);
        x += (im.width() + gap) as i64;
    }
    out
}

pub fn save(img: &RgbImage, path: &Path) -> Result<()> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|source| Error::Io {
            path: d.into(),
            source,
        })?;
    }
    img.save(path).map_err(|e| Error::Io {
        path: path.into(),
        source: std::io::Error::other(e),
    })
}

/// Writes `sample_NNNNNN.png` (labels | depth, holes grey | person instances) for samples
/// `range` of an HDF5 samples file, or `<stem>.depth.png` for a real camera's frame (16-bit
/// PNG or organised PCD: depth alone), to compare generated frames with real ones.
pub fn preview_file(
    data: &Path,
    range: std::ops::Range<usize>,
    out: &Path,
) -> Result<Vec<PathBuf>> {
    use dataset::frames::FrameFormat;
    if matches!(
        FrameFormat::of(data),
        Some(FrameFormat::Png16 | FrameFormat::Pcd)
    ) {
        let f = dataset::frames::read_frame(data)?;
        let stem = data.file_stem().unwrap_or_default().to_string_lossy();
        let p = out.join(format!("{stem}.depth.png"));
        // A real frame has no `max_depth`: everything it read counts.
        save(&depth_image(&f.depth, f.width, f.height, f32::INFINITY), &p)?;
        return Ok(vec![p]);
    }
    let r = dataset::Reader::open_samples(data)?;
    let m = r.meta().clone();
    if range.start >= r.len() {
        return Err(Error::Invalid(format!(
            "{}: index {} out of range (file holds {})",
            data.display(),
            range.start,
            r.len()
        )));
    }
    let mut written = Vec::new();
    for i in range.start..range.end.min(r.len()) {
        let depth = r.depth(i)?;
        let label = r.label(i)?;
        let instance = r.instance(i)?;
        let img = side_by_side(&[
            &label_image(&label, m.width, m.height),
            &depth_image(&depth, m.width, m.height, m.max_depth),
            &instance_image(&instance, m.width, m.height),
        ]);
        let p = out.join(format!("sample_{i:06}.png"));
        save(&img, &p)?;
        written.push(p);
    }
    Ok(written)
}

/// ASCII PLY of a mesh with per-vertex part colours (opens in MeshLab, Blender, Open3D).
pub fn write_ply(
    path: &Path,
    vertices: &[Vec3],
    triangles: &[[u32; 3]],
    vertex_part: &[u8],
) -> Result<()> {
    let v: Vec<[f32; 3]> = vertices.iter().map(|p| p.to_array()).collect();
    dataset::ply::Ply {
        comment: "raycast-gen posed body, colours = Table 3.1 parts",
        vertices: &v,
        class: vertex_part,
        edges: &[],
        triangles,
        binary: false,
    }
    .write(path)
    .map_err(|source| Error::Io {
        path: path.into(),
        source,
    })
}

/// One posed body written by [`body_pictures`].
#[derive(Debug, Clone)]
pub struct BodyPicture {
    pub png: PathBuf,
    pub ply: PathBuf,
    pub stature_m: f32,
    pub gender: f32,
    pub age: f32,
    /// Poses drawn until one was free of self-intersection (1 for a given pose).
    pub pose_draws: usize,
}

/// Shapes and poses `n` bodies (seeded like samples) and writes `body_NNN.png` (labels |
/// depth, seen from the front by set 1's camera at 320×240) and `body_NNN.ply` for each.
pub fn body_pictures(
    model: &HumanModel,
    n: usize,
    seed: u64,
    pose: &PoseChoice,
    out: &Path,
) -> Result<Vec<BodyPicture>> {
    use crate::human::shape;
    let set = crate::scene::sets::SetDef::preset(1)?.resized(320, 240);
    let sampler = crate::human::body::BodySampler::new(model);
    std::fs::create_dir_all(out).map_err(|source| Error::Io {
        path: out.into(),
        source,
    })?;
    let mut pictures = Vec::with_capacity(n);
    for i in 0..n as u64 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(crate::generate::sample_seed(seed, i));
        let b = sampler.sample_with(&mut rng, i, pose)?;
        let (scene, _) = crate::scene::compose(
            model,
            &sampler.hulls,
            std::slice::from_ref(&b),
            &set,
            &set.camera,
            &mut rng,
        );
        let f = crate::render::render(&scene, &set.camera);
        let png = out.join(format!("body_{i:03}.png"));
        save(
            &side_by_side(&[
                &label_image(&f.label, f.width, f.height),
                &depth_image(&f.depth, f.width, f.height, set.camera.max_depth),
            ]),
            &png,
        )?;
        let ply = out.join(format!("body_{i:03}.ply"));
        write_ply(&ply, &b.vertices, &model.triangles, &model.vertex_part)?;
        let shaped = shape::apply(model, &b.phenotype.target_weights(model));
        pictures.push(BodyPicture {
            png,
            ply,
            stature_m: shape::stature(&shaped.positions),
            gender: b.phenotype.gender,
            age: b.phenotype.age,
            pose_draws: b.tries,
        });
    }
    Ok(pictures)
}

/// One piece of furniture alone (with the things its surface carries, set out along it) on a
/// floor before a wall, seen by a Kinect-like camera 1.3 m up looking 15° down, as depth: the
/// pictures in docs/furniture/. Wall things hang on the wall and face the camera; the rest
/// stand turned 25° a little way in front of it.
pub fn furniture_image(
    piece: &crate::scene::furniture::Piece,
    on_top: &[crate::scene::furniture::Piece],
    width: usize,
    height: usize,
) -> RgbImage {
    use crate::render::{render, Plane, Scene};
    use crate::scene::furniture::Furniture;
    use glam::{Affine3A, Mat3};
    let cam = dataset::Camera::default().resized(width, height);
    let on_wall = matches!(
        piece.kind,
        Furniture::Door
            | Furniture::Radiator
            | Furniture::Picture
            | Furniture::Whiteboard
            | Furniture::WallShelf
    );
    let yaw = if on_wall { 0.0 } else { -25f32.to_radians() };
    let mut parts = vec![(piece.clone(), Affine3A::from_rotation_y(yaw))];
    if let Some(top) = piece.tops.first() {
        let n = on_top.len().max(1) as f32;
        for (j, thing) in on_top.iter().enumerate() {
            let x = top.centre.x + top.half.x * 0.8 * (2.0 * (j as f32 + 0.5) / n - 1.0);
            let at = Affine3A::from_rotation_y(yaw)
                * Affine3A::from_translation(Vec3::new(x, top.centre.y, top.centre.z));
            parts.push((thing.clone(), at));
        }
    }
    // World bounds of everything, from each part's corners.
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for (p, a) in &parts {
        let (l, h) = p.bounds();
        for i in 0..8 {
            let c = Vec3::new(
                if i & 1 == 0 { l.x } else { h.x },
                if i & 2 == 0 { l.y } else { h.y },
                if i & 4 == 0 { l.z } else { h.z },
            );
            let w = a.transform_point3(c);
            lo = lo.min(w);
            hi = hi.max(w);
        }
    }
    // Far enough back that the whole piece fits the view, with a margin.
    let size = (hi - lo).max_element();
    let dist = 0.4 + 1.3 * size;
    let centre = (lo + hi) * 0.5;
    let height_m = 1.3;
    let pitch = -((height_m - centre.y).atan2(dist)).clamp(-0.6, 0.6);
    let facing = Mat3::from_cols_array(&[1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0]);
    let world_from_camera = Affine3A::from_translation(Vec3::new(centre.x, height_m, hi.z + dist))
        * Affine3A::from_mat3(Mat3::from_rotation_x(pitch) * facing);
    let camera_from_world = world_from_camera.inverse();
    let plane = |n: Vec3, o: f32| {
        let nc = camera_from_world.transform_vector3(n).normalize();
        let t = Vec3::from(camera_from_world.translation);
        Plane {
            normal: nc,
            offset: o - nc.dot(t),
        }
    };
    let wall = if on_wall { lo.z } else { lo.z - 0.4 };
    let mut scene = Scene {
        planes: vec![plane(Vec3::Y, 0.0), plane(Vec3::Z, -wall)],
        ..Scene::default()
    };
    for (p, a) in &parts {
        scene.shapes.extend(p.shapes(&(camera_from_world * *a)));
    }
    let f = render(&scene, &cam);
    depth_image(&f.depth, f.width, f.height, cam.max_depth)
}
