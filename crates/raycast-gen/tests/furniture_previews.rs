//! Depth pictures of every kind of furniture alone and of whole generated `room` frames, for
//! docs/furniture/. They are written only when RAYCAST_GEN_PREVIEWS names a folder:
//! `RAYCAST_GEN_PREVIEWS=docs/furniture cargo test -p raycast-gen --test main previews`
//! (run from the workspace root; the path is taken relative to it).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use raycast_gen::generate::Generator;
use raycast_gen::human::HumanModel;
use raycast_gen::preview::{
    depth_image, furniture_image, instance_image, label_image, save, side_by_side,
};
use raycast_gen::scene::furniture::{self, Furniture};
use raycast_gen::scene::sets::SetDef;

fn out_dir() -> Option<std::path::PathBuf> {
    let d = std::env::var_os("RAYCAST_GEN_PREVIEWS")?;
    // Tests run in the crate's folder; the path is meant from the workspace root.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    Some(root.join(d))
}

fn snake(k: Furniture) -> String {
    let mut s = String::new();
    for (i, c) in format!("{k:?}").chars().enumerate() {
        if c.is_uppercase() && i > 0 {
            s.push('-');
        }
        s.push(c.to_ascii_lowercase());
    }
    s
}

#[test]
fn previews_of_every_kind_show_the_piece() {
    let out = out_dir();
    for kind in furniture::ALL {
        // Four draws side by side: the kind's variety.
        let pictures: Vec<_> = (0..4)
            .map(|s| {
                let mut rng = ChaCha8Rng::seed_from_u64(s + 1);
                let piece = furniture::build(kind, &mut rng);
                let on_top = if piece.tops.is_empty() {
                    Vec::new()
                } else {
                    furniture::dress(kind, &mut rng)
                };
                furniture_image(&piece, &on_top, 240, 180)
            })
            .collect();
        for p in &pictures {
            // The piece is nearer than the wall and the floor behind it: the ramp's warm end.
            let warm = p
                .pixels()
                .filter(|px| px.0[0] > 150 && px.0[2] < 100)
                .count();
            assert!(warm > 30, "{kind:?}: the piece hardly shows ({warm} px)");
        }
        if let Some(dir) = &out {
            let refs: Vec<_> = pictures.iter().collect();
            save(
                &side_by_side(&refs),
                &dir.join(format!("{}.png", snake(kind))),
            )
            .unwrap();
        }
    }
}

#[test]
fn previews_of_whole_room_frames() {
    let Some(dir) = out_dir() else { return };
    let m = HumanModel::default_human().unwrap();
    let set = SetDef::preset_named("room").unwrap().resized(320, 240);
    let seed = std::env::var("RAYCAST_GEN_PREVIEW_SEED").map_or(2027, |s| s.parse().unwrap());
    let g = Generator::new(&m, set, seed).unwrap();
    let (mut with, mut without) = (0, 0);
    for i in 0..40 {
        let s = g.generate(i).unwrap();
        let nobody = s.placement.people.is_empty();
        if (nobody && without >= 1) || (!nobody && with >= 2) {
            continue;
        }
        let (w, h) = (g.camera().width, g.camera().height);
        let img = side_by_side(&[
            &label_image(&s.sample.label, w, h),
            &depth_image(&s.sample.depth, w, h, 10.0),
            &instance_image(&s.sample.instance, w, h),
        ]);
        let name = if nobody {
            without += 1;
            format!("room-nobody-{without}.png")
        } else {
            with += 1;
            format!("room-{with}.png")
        };
        save(&img, &dir.join(name)).unwrap();
        if with >= 2 && without >= 1 {
            break;
        }
    }
}

/// Real frames (16-bit PNG depth) in the same colours, to look at beside the generated ones:
/// `RAYCAST_GEN_REAL=../shared/real/rooms-dev/png16 RAYCAST_GEN_REAL_OUT=/tmp/real`. The
/// pictures go outside the repository: the frames' licences do not all allow copies in it.
#[test]
fn previews_of_real_frames_for_comparison() {
    let (Some(src), Some(out)) = (
        std::env::var_os("RAYCAST_GEN_REAL"),
        std::env::var_os("RAYCAST_GEN_REAL_OUT"),
    ) else {
        return;
    };
    let mut files: Vec<_> = std::fs::read_dir(&src)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    files.sort();
    for f in files {
        raycast_gen::preview::preview_file(&f, 0..1, std::path::Path::new(&out)).unwrap();
    }
}
