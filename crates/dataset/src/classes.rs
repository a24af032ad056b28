//! The 13 classes of the thesis' Table 3.1: ids, names and label colours, fixed for every stage.

/// Number of classes, background included.
pub const NUM_CLASSES: usize = 13;
/// Number of body parts (classes 1..=12).
pub const NUM_PARTS: usize = 12;
/// Class id of everything that is not a person (clutter, occluder, background).
pub const BACKGROUND: u8 = 0;

/// One row of Table 3.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClassInfo {
    pub id: u8,
    /// snake_case name, used in files and tables.
    pub name: &'static str,
    /// Table 3.1's colour name.
    pub colour_name: &'static str,
    pub rgb: [u8; 3],
}

const fn c(id: u8, name: &'static str, colour_name: &'static str, rgb: [u8; 3]) -> ClassInfo {
    ClassInfo {
        id,
        name,
        colour_name,
        rgb,
    }
}

/// Class table in id order. "Left" is always the person's left.
pub const CLASSES: [ClassInfo; NUM_CLASSES] = [
    c(0, "non_person", "Black", [0, 0, 0]),
    c(1, "head_left", "Bright Red", [255, 0, 0]),
    c(2, "head_right", "Dark Red", [128, 0, 0]),
    c(3, "torso_left", "Bright Blue", [0, 0, 255]),
    c(4, "torso_right", "Dark Blue", [0, 0, 128]),
    c(5, "upper_arm_left", "Bright Yellow", [255, 255, 0]),
    c(6, "upper_arm_right", "Dark Yellow", [128, 128, 0]),
    c(7, "lower_arm_left", "Bright Cyan", [0, 255, 255]),
    c(8, "lower_arm_right", "Dark Cyan", [0, 128, 128]),
    c(9, "upper_leg_left", "Bright Green", [0, 255, 0]),
    c(10, "upper_leg_right", "Dark Green", [0, 128, 0]),
    c(11, "lower_leg_left", "Bright Magenta", [255, 0, 255]),
    c(12, "lower_leg_right", "Dark Magenta", [128, 0, 128]),
];

/// Table 3.1's display name of a class ("Upper Arm Left").
pub fn display_name(id: u8) -> String {
    CLASSES
        .get(id as usize)
        .map(|c| {
            c.name
                .split('_')
                .map(|w| {
                    let mut s = w.to_string();
                    if let Some(f) = s.get_mut(0..1) {
                        f.make_ascii_uppercase();
                    }
                    s
                })
                .collect::<Vec<_>>()
                .join(" ")
        })
        .unwrap_or_else(|| format!("class {id}"))
}

/// Colour of a class id; unknown ids are shown white so they stand out.
pub fn colour(id: u8) -> [u8; 3] {
    CLASSES
        .get(id as usize)
        .map(|c| c.rgb)
        .unwrap_or([255, 255, 255])
}

/// The class of the mirror-image part (left <-> right); background maps to itself.
pub fn mirror(id: u8) -> u8 {
    match id {
        0 => 0,
        1..=12 if id % 2 == 1 => id + 1,
        1..=12 => id - 1,
        other => other,
    }
}

/// A label image in Table 3.1's colours (`label` is row-major, `width`×`height`).
pub fn label_image(label: &[u8], width: usize, height: usize) -> image::RgbImage {
    assert_eq!(label.len(), width * height, "one label per pixel");
    image::RgbImage::from_fn(width as u32, height as u32, |u, v| {
        image::Rgb(colour(label[v as usize * width + u as usize]))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_indices_and_pairs_alternate_left_right() {
        for (i, c) in CLASSES.iter().enumerate() {
            assert_eq!(c.id as usize, i);
            if i > 0 {
                let left = i % 2 == 1;
                assert_eq!(c.name.ends_with("_left"), left, "{}", c.name);
                assert_eq!(mirror(mirror(c.id)), c.id);
                assert_ne!(mirror(c.id), c.id);
            }
        }
        assert_eq!(display_name(5), "Upper Arm Left");
    }
}
