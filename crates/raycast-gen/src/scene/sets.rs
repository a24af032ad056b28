//! Data-set definitions: the four presets of thesis §3.3 and custom sets from TOML.
//!
//! "Global rotation" (sets 3 and 4) means: any yaw about the body's vertical axis, plus a tilt of
//! up to ±30° forward/backward (pitch) and ±20° sideways (roll). Rotations are applied about
//! the body's centre, in the body frame, before it is placed in front of the camera.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::sensor::{SensorKind, SensorParams};

/// A closed range [lo, hi].
pub type Range = (f32, f32);

/// Everything that defines a data set besides the seed and the number of samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetDef {
    pub name: String,
    /// Rotation about the body's vertical axis, degrees (0 = facing the camera).
    #[serde(default)]
    pub yaw_deg: Range,
    /// Forward (+) / backward tilt, degrees.
    #[serde(default)]
    pub pitch_deg: Range,
    /// Sideways tilt, degrees.
    #[serde(default)]
    pub roll_deg: Range,
    /// Distance from the camera to the body's centre, metres (raised where needed so the whole
    /// body stays in frame).
    pub distance_m: Range,
    /// Number of clutter objects, inclusive.
    #[serde(default)]
    pub clutter_count: (u32, u32),
    #[serde(default = "default_cube")]
    pub cube_side_m: Range,
    #[serde(default = "default_sphere")]
    pub sphere_radius_m: Range,
    #[serde(default = "default_cone_len")]
    pub cone_length_m: Range,
    #[serde(default = "default_cone_radius")]
    pub cone_radius_m: Range,
    /// How far from the body clutter is placed (depth offset from the body centre), metres.
    #[serde(default = "default_spread")]
    pub clutter_depth_spread_m: Range,
    /// Fraction of the image an occluder hides; None for no occluder.
    #[serde(default)]
    pub occluder_fraction: Option<Range>,
    #[serde(default)]
    pub camera: Camera,
    /// Floor, walls, ceiling and furniture around the person (needs a `mount`); None: the void
    /// of thesis §3.2. New fields stay out of the JSON when unset, so sets 1–4 keep theirs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub room: Option<RoomDef>,
    /// Where the camera is mounted relative to the floor the person stands on; None: the
    /// person floats before a camera at its own height (sets 1–4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mount: Option<MountDef>,
    /// What the depth sensor delivers (`ideal` when unset).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<SensorKind>,
    /// Overrides of the sensor model's defaults (see `crate::sensor`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_params: Option<SensorParams>,
    /// How many people stand in one sample, inclusive (at most [`MAX_PEOPLE`]; more than one
    /// needs a `mount`: the others stand on the same floor). Unset: one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub people: Option<(u32, u32)>,
    /// Share of people posed from the everyday standing table (`human::limits::STANDING_LIMITS`)
    /// instead of the full joint limits. Unset: none (sets 1–4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub standing_share: Option<f32>,
    /// Chance that each further person stands beside one already placed (a group, shoulder to
    /// shoulder or a step behind) rather than anywhere in view. Unset: never.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub group_share: Option<f32>,
    /// Share of people wearing loose clothing (`human::clothing`): the skin pushed out a few
    /// centimetres per region. Unset: none (bare MakeHuman skin, sets 1–4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clothing_share: Option<f32>,
    /// Share of samples with nobody in them: the room is built and furnished around where a
    /// person would stand, but no one is rendered, and every label is 0. Unset: none (a
    /// person in every sample, sets 1–4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub empty_share: Option<f32>,
}

/// Most people one sample can hold (instances travel in 4 bits of the label byte until render;
/// real frames show groups of five, as in ../shared/real/five_people.pcd).
pub const MAX_PEOPLE: u32 = 6;

/// A room around the person: a floor under the feet, a back wall behind the person, optional
/// side walls and ceiling, and furniture standing on the floor. Everything is class 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoomDef {
    /// Gap between the person's rearmost point and the back wall, metres.
    pub back_wall_gap_m: Range,
    /// Share of samples with side walls.
    #[serde(default)]
    pub side_wall_share: f32,
    /// Gap between each side wall and the outermost of camera and person, metres.
    #[serde(default = "default_side_gap")]
    pub side_wall_gap_m: Range,
    /// Share of samples with a ceiling.
    #[serde(default)]
    pub ceiling_share: f32,
    /// Ceiling height above the floor, metres (raised above the camera and the person).
    #[serde(default = "default_ceiling")]
    pub ceiling_height_m: Range,
    /// Turn of the room about the vertical relative to the camera's heading, degrees.
    #[serde(default)]
    pub yaw_deg: Range,
    /// Free-standing pieces in the middle of the room (chairs, tables, plants, coat stands,
    /// boxes, ...; see `scene::furniture`), inclusive.
    #[serde(default)]
    pub furniture_count: (u32, u32),
    /// Share of the free-standing pieces placed within 1.5 m of the person.
    #[serde(default)]
    pub near_share: f32,
    /// Share of each wall's length lined with furniture (bookcases, cabinets, desks, sofas,
    /// radiators, doors), drawn per sample. Unset: bare walls.
    #[serde(default)]
    pub wall_fill: Range,
    /// Pictures and whiteboards per wall, inclusive.
    #[serde(default)]
    pub decor_count: (u32, u32),
    /// Share of samples with a piece 0.5–1.5 m from the camera at the side of the view, cut by
    /// the image edge.
    #[serde(default)]
    pub near_camera_share: f32,
    /// Share of samples with a piece between the camera and the person, hiding part of them.
    #[serde(default)]
    pub front_share: f32,
}

fn default_side_gap() -> Range {
    (0.3, 3.0)
}
fn default_ceiling() -> Range {
    (2.4, 3.2)
}

/// Camera mount: height and tilt above the floor the person stands on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountDef {
    /// Camera height above the floor, metres.
    pub height_m: Range,
    /// Tilt of the optical axis above the horizon, degrees (negative: looking down).
    pub pitch_deg: Range,
    /// Roll about the optical axis, degrees.
    #[serde(default)]
    pub roll_deg: Range,
    /// Horizontal distance from the camera to the person, metres.
    pub distance_m: Range,
    /// Share of samples where the person is cut by the image edge (the rest are moved until
    /// the whole body is in frame).
    #[serde(default)]
    pub cut_share: f32,
}

fn default_cube() -> Range {
    (0.1, 0.6)
}
fn default_sphere() -> Range {
    (0.05, 0.35)
}
fn default_cone_len() -> Range {
    (0.15, 0.8)
}
fn default_cone_radius() -> Range {
    (0.0, 0.25)
}
fn default_spread() -> Range {
    (-1.5, 1.5)
}

/// The camera of a set: the one camera type of every stage.
pub use dataset::Camera;

impl SetDef {
    /// The same set seen at another image size (field of view kept).
    pub fn resized(mut self, width: usize, height: usize) -> Self {
        self.camera = self.camera.resized(width, height);
        self
    }

    /// The presets of thesis §3.3.
    pub fn preset(n: u32) -> Result<Self> {
        let base = SetDef {
            name: format!("set{n}"),
            yaw_deg: (0.0, 0.0),
            pitch_deg: (0.0, 0.0),
            roll_deg: (0.0, 0.0),
            distance_m: (1.5, 4.5),
            clutter_count: (0, 0),
            cube_side_m: default_cube(),
            sphere_radius_m: default_sphere(),
            cone_length_m: default_cone_len(),
            cone_radius_m: default_cone_radius(),
            clutter_depth_spread_m: default_spread(),
            occluder_fraction: None,
            camera: Camera::default(),
            room: None,
            mount: None,
            sensor: None,
            sensor_params: None,
            people: None,
            standing_share: None,
            group_share: None,
            clothing_share: None,
            empty_share: None,
        };
        let free = |s: SetDef| SetDef {
            yaw_deg: (-180.0, 180.0),
            pitch_deg: (-30.0, 30.0),
            roll_deg: (-20.0, 20.0),
            ..s
        };
        match n {
            // Set 1: facing the sensor, no clutter.
            1 => Ok(base),
            // Set 2: a little yaw and a few clutter objects.
            2 => Ok(SetDef {
                yaw_deg: (-15.0, 15.0),
                clutter_count: (3, 5),
                ..base
            }),
            // Set 3: global rotation and one occluder.
            3 => Ok(free(SetDef {
                occluder_fraction: Some((0.1, 0.5)),
                ..base
            })),
            // Set 4: global rotation and 10–30 clutter objects.
            4 => Ok(free(SetDef {
                clutter_count: (10, 30),
                ..base
            })),
            _ => Err(Error::Invalid(format!(
                "unknown set {n}: the presets are 1, 2, 3, 4, room, room-tof and room-people (or describe a set in a TOML file)"
            ))),
        }
    }

    /// A preset by number ("1".."4") or name ("set1".."set4", "room", "room-tof").
    pub fn preset_named(name: &str) -> Result<Self> {
        let n = name.strip_prefix("set").unwrap_or(name);
        if let Ok(k) = n.parse::<u32>() {
            return Self::preset(k);
        }
        match name {
            "room" => Ok(Self::room(SensorKind::KinectV1, "room")),
            "room-tof" => Ok(Self::room(SensorKind::Tof, "room-tof")),
            "room-people" => Ok(SetDef {
                people: Some((1, 5)),
                // People in rooms stand together more often than apart.
                group_share: Some(0.6),
                ..Self::room(SensorKind::KinectV1, "room-people")
            }),
            _ => Err(Error::Invalid(format!(
                "unknown set '{name}': the presets are 1, 2, 3, 4, room, room-tof and room-people (or describe a set in a TOML file)"
            ))),
        }
    }

    /// One person standing in a furnished room, seen from a mounted camera through `sensor`.
    fn room(sensor: SensorKind, name: &str) -> Self {
        SetDef {
            name: name.into(),
            // Standing people face any way and lean a little; the floor is under their feet.
            yaw_deg: (-180.0, 180.0),
            pitch_deg: (-5.0, 5.0),
            roll_deg: (-5.0, 5.0),
            // Unused with a mount (the mount's distance applies); kept valid.
            distance_m: (1.5, 4.5),
            clutter_count: (0, 0),
            cube_side_m: default_cube(),
            sphere_radius_m: default_sphere(),
            cone_length_m: default_cone_len(),
            cone_radius_m: default_cone_radius(),
            clutter_depth_spread_m: default_spread(),
            occluder_fraction: None,
            camera: Camera::default(),
            room: Some(RoomDef {
                back_wall_gap_m: (0.3, 4.0),
                side_wall_share: 0.7,
                side_wall_gap_m: default_side_gap(),
                ceiling_share: 0.6,
                ceiling_height_m: default_ceiling(),
                yaw_deg: (-30.0, 30.0),
                furniture_count: (3, 9),
                near_share: 0.4,
                wall_fill: (0.3, 0.9),
                decor_count: (0, 3),
                near_camera_share: 0.4,
                front_share: 0.35,
            }),
            mount: Some(MountDef {
                height_m: (0.5, 2.2),
                pitch_deg: (-35.0, 10.0),
                roll_deg: (-3.0, 3.0),
                distance_m: (0.8, 6.0),
                cut_share: 0.25,
            }),
            sensor: Some(sensor),
            // Kinect v1 through OpenNI (what ROS and PCL record) reads out to about 10 m, far
            // beyond the 4 m "default range" (the real frame in ../shared/real reaches 9.8 m);
            // a room model that blanked everything past 4 m would teach the network that far
            // walls read 0. ToF keeps its rated range.
            sensor_params: (sensor == SensorKind::KinectV1).then(|| SensorParams {
                max_range_m: Some(9.5),
                ..SensorParams::default()
            }),
            people: None,
            // Most people in real rooms stand; a third keep the full range of motion.
            standing_share: Some(0.7),
            group_share: None,
            // People in rooms are dressed; some in tight clothes that the bare skin stands for.
            clothing_share: Some(0.8),
            // Real rooms are often empty of people, and chairs, coats and shelves must be learnt
            // as background: 30 % of the frames show nobody, so that any few hundred drawn hold
            // at least a fifth.
            empty_share: Some(0.3),
        }
    }

    /// The set a command line asks for: a TOML `config` if given, else the preset `name`;
    /// then `sensor` and the image size (each side defaulting to the set's) override it.
    pub fn resolve(
        name: &str,
        config: Option<&Path>,
        sensor: Option<SensorKind>,
        width: Option<usize>,
        height: Option<usize>,
    ) -> Result<Self> {
        let mut set = match config {
            Some(p) => Self::from_file(p)?,
            None => Self::preset_named(name)?,
        };
        if let Some(k) = sensor {
            set.sensor = Some(k);
        }
        if width.is_some() || height.is_some() {
            let w = width.unwrap_or(set.camera.width);
            let h = height.unwrap_or(set.camera.height);
            if w == 0 || h == 0 {
                return Err(Error::Invalid(
                    "image width and height must be positive".into(),
                ));
            }
            set.camera = set.camera.resized(w, h);
        }
        Ok(set)
    }

    /// The range of people per sample.
    pub fn people_range(&self) -> (u32, u32) {
        self.people.unwrap_or((1, 1))
    }

    /// The sensor this set is seen through.
    pub fn sensor_kind(&self) -> SensorKind {
        self.sensor.unwrap_or(SensorKind::Ideal)
    }

    /// Reads a custom set from TOML (the same fields as the presets; see the README).
    pub fn from_file(path: &Path) -> Result<Self> {
        let bad = |why: String| Error::Config {
            path: path.to_path_buf(),
            why,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        let s: SetDef = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
        s.check().map_err(bad)?;
        Ok(s)
    }

    /// Checks ranges are ordered, finite and physically sensible.
    pub fn validate(&self) -> Result<()> {
        self.check().map_err(|why| Error::Set {
            set: self.name.clone(),
            why,
        })
    }

    /// [`SetDef::validate`]'s findings, for callers that name the set their own way (a file).
    fn check(&self) -> std::result::Result<(), String> {
        let ranges = [
            ("yaw_deg", self.yaw_deg),
            ("pitch_deg", self.pitch_deg),
            ("roll_deg", self.roll_deg),
            ("distance_m", self.distance_m),
            ("cube_side_m", self.cube_side_m),
            ("sphere_radius_m", self.sphere_radius_m),
            ("cone_length_m", self.cone_length_m),
            ("cone_radius_m", self.cone_radius_m),
            ("clutter_depth_spread_m", self.clutter_depth_spread_m),
        ];
        for (name, (lo, hi)) in ranges {
            if !lo.is_finite() || !hi.is_finite() || lo > hi {
                return Err(format!(
                    "{name}: [{lo}, {hi}] is not an ordered finite range"
                ));
            }
        }
        if self.distance_m.0 <= 0.3 {
            return Err("distance_m must start beyond 0.3 m".into());
        }
        if self.clutter_count.0 > self.clutter_count.1 {
            return Err("clutter_count: min above max".into());
        }
        let (p0, p1) = self.people_range();
        if p0 < 1 || p0 > p1 || p1 > MAX_PEOPLE {
            return Err(format!(
                "people: [{p0}, {p1}] must be an ordered range within 1..={MAX_PEOPLE}"
            ));
        }
        if p1 > 1 && self.mount.is_none() {
            return Err(
                "people: more than one person needs a `mount` (they stand on its floor)".into(),
            );
        }
        if self.cube_side_m.0 <= 0.0
            || self.sphere_radius_m.0 <= 0.0
            || self.cone_length_m.0 <= 0.0
            || self.cone_radius_m.0 < 0.0
        {
            return Err("clutter sizes must be positive".into());
        }
        if let Some((lo, hi)) = self.occluder_fraction {
            if !(0.0..=1.0).contains(&lo) || !(0.0..=1.0).contains(&hi) || lo > hi {
                return Err("occluder_fraction must be an ordered range within [0, 1]".into());
            }
        }
        let share = |name: &str, v: f32| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(format!("{name} must lie in [0, 1], got {v}"))
            }
        };
        if let Some(v) = self.standing_share {
            share("standing_share", v)?;
        }
        if let Some(v) = self.group_share {
            share("group_share", v)?;
        }
        if let Some(v) = self.clothing_share {
            share("clothing_share", v)?;
        }
        if let Some(v) = self.empty_share {
            share("empty_share", v)?;
            if v > 0.0 && self.mount.is_none() {
                return Err(
                    "empty_share: frames with nobody need a `mount` (a room to look at)".into(),
                );
            }
        }
        let ordered = |name: &str, (lo, hi): Range| {
            if !lo.is_finite() || !hi.is_finite() || lo > hi {
                Err(format!(
                    "{name}: [{lo}, {hi}] is not an ordered finite range"
                ))
            } else {
                Ok(())
            }
        };
        if let Some(m) = &self.mount {
            ordered("mount.height_m", m.height_m)?;
            ordered("mount.pitch_deg", m.pitch_deg)?;
            ordered("mount.roll_deg", m.roll_deg)?;
            ordered("mount.distance_m", m.distance_m)?;
            share("mount.cut_share", m.cut_share)?;
            if m.height_m.0 <= 0.0 {
                return Err("mount.height_m must be above the floor (positive)".into());
            }
            if m.distance_m.0 <= 0.3 {
                return Err("mount.distance_m must start beyond 0.3 m".into());
            }
            if m.pitch_deg.0 < -89.0 || m.pitch_deg.1 > 89.0 {
                return Err("mount.pitch_deg must stay within ±89°".into());
            }
        }
        if let Some(r) = &self.room {
            let Some(m) = &self.mount else {
                return Err("a room needs a mount (camera height above its floor)".into());
            };
            ordered("room.back_wall_gap_m", r.back_wall_gap_m)?;
            ordered("room.side_wall_gap_m", r.side_wall_gap_m)?;
            ordered("room.ceiling_height_m", r.ceiling_height_m)?;
            ordered("room.yaw_deg", r.yaw_deg)?;
            share("room.side_wall_share", r.side_wall_share)?;
            share("room.ceiling_share", r.ceiling_share)?;
            share("room.near_share", r.near_share)?;
            share("room.near_camera_share", r.near_camera_share)?;
            share("room.front_share", r.front_share)?;
            ordered("room.wall_fill", r.wall_fill)?;
            if r.wall_fill.0 < 0.0 || r.wall_fill.1 > 1.0 {
                return Err("room.wall_fill must lie within [0, 1]".into());
            }
            if r.decor_count.0 > r.decor_count.1 {
                return Err("room.decor_count: min above max".into());
            }
            if r.back_wall_gap_m.0 < 0.0 || r.side_wall_gap_m.0 < 0.0 {
                return Err("room wall gaps must not be negative".into());
            }
            if r.furniture_count.0 > r.furniture_count.1 {
                return Err("room.furniture_count: min above max".into());
            }
            // The ceiling is raised above the camera where needed; a range wholly below the
            // highest mount means the room cannot hold the camera as asked.
            if r.ceiling_share > 0.0 && r.ceiling_height_m.1 < m.height_m.1 + 0.1 {
                return Err(format!(
                    "room too small for the camera: ceiling_height_m tops out at {} m but the camera is mounted up to {} m",
                    r.ceiling_height_m.1, m.height_m.1
                ));
            }
            if r.side_wall_share > 0.0 && r.side_wall_gap_m.0 < 0.1 {
                return Err(format!(
                    "room too small for the camera: side walls {} m from the camera leave no room for it (at least 0.1 m)",
                    r.side_wall_gap_m.0
                ));
            }
        }
        if let Some(p) = &self.sensor_params {
            p.check()?;
        }
        let c = &self.camera;
        if c.width == 0
            || c.height == 0
            || c.width > 8192
            || c.height > 8192
            || c.fx <= 0.0
            || c.fy <= 0.0
            || !c.max_depth.is_finite()
            || c.max_depth <= 0.0
        {
            return Err(
                "camera: width and height in 1..=8192, positive focal lengths and max_depth".into(),
            );
        }
        Ok(())
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("plain data")
    }

    /// The set as TOML, in the form `--config` reads: a preset written out to start a custom
    /// set from. Goes through JSON so that f32 fields print as written (0.7, not
    /// 0.699999988079071); fields left unset are left out.
    pub fn to_toml(&self) -> String {
        fn drop_nulls(v: &mut serde_json::Value) {
            if let serde_json::Value::Object(m) = v {
                m.retain(|_, x| !x.is_null());
                m.values_mut().for_each(drop_nulls);
            }
        }
        let mut v: serde_json::Value = serde_json::from_str(&self.to_json()).expect("plain data");
        drop_nulls(&mut v);
        toml::to_string(&v).expect("a set is a table of numbers, strings and tables")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_written_as_toml_reads_back_unchanged() {
        for name in ["1", "2", "3", "4", "room", "room-tof", "room-people"] {
            let set = SetDef::preset_named(name).unwrap();
            let text = set.to_toml();
            let back: SetDef =
                toml::from_str(&text).unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
            assert_eq!(back, set, "{name}");
            // f32 fields print as written, not as their f64 widening (0.699999988079071).
            let longest_fraction = text
                .split(|c: char| !(c.is_ascii_digit() || c == '.'))
                .filter_map(|t| t.split_once('.').map(|(_, f)| f.len()))
                .max();
            assert!(longest_fraction <= Some(4), "{name}: f32 noise in\n{text}");
        }
    }

    #[test]
    fn every_preset_is_valid_and_round_trips_through_json() {
        for name in ["1", "2", "3", "4", "room", "room-tof", "room-people"] {
            let s = SetDef::preset_named(name).unwrap();
            s.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
            let back: SetDef = serde_json::from_str(&s.to_json()).unwrap();
            assert_eq!(back, s, "{name}");
        }
    }

    #[test]
    fn validation_names_the_bad_field() {
        let bad = |f: &dyn Fn(&mut SetDef), want: &str| {
            let mut s = SetDef::preset_named("room-people").unwrap();
            f(&mut s);
            let e = s.validate().unwrap_err().to_string();
            assert!(e.contains(want), "wanted '{want}' in: {e}");
        };
        bad(&|s| s.people = Some((0, 2)), "people");
        bad(&|s| s.people = Some((1, MAX_PEOPLE + 1)), "people");
        bad(&|s| s.standing_share = Some(1.5), "standing_share");
        bad(&|s| s.group_share = Some(-0.1), "group_share");
        bad(
            &|s| s.mount.as_mut().unwrap().distance_m = (0.1, 2.0),
            "distance_m",
        );
        bad(
            &|s| s.mount.as_mut().unwrap().pitch_deg = (-95.0, 0.0),
            "pitch_deg",
        );
        bad(&|s| s.mount = None, "mount");
        bad(&|s| s.clutter_count = (3, 1), "clutter_count");
        bad(&|s| s.empty_share = Some(1.2), "empty_share");
        bad(
            &|s| s.room.as_mut().unwrap().wall_fill = (0.5, 1.5),
            "wall_fill",
        );
    }
}
