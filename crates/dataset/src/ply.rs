//! PLY files of labelled points, meshes and skeletons, coloured by Table 3.1 (they open in
//! MeshLab, Open3D, CloudCompare and PCL). Camera-frame coordinates in metres.

use std::io::{BufWriter, Write};
use std::path::Path;

use crate::classes::colour;

/// What one PLY file holds: vertices with a class each, and optional edges and triangles.
#[derive(Debug, Clone, Copy)]
pub struct Ply<'a> {
    /// One line saying what the file is (a PLY comment).
    pub comment: &'a str,
    pub vertices: &'a [[f32; 3]],
    /// Class id of each vertex: its colour and its `label` property.
    pub class: &'a [u8],
    pub edges: &'a [[u32; 2]],
    pub triangles: &'a [[u32; 3]],
    /// Binary little-endian (compact) or ASCII (readable).
    pub binary: bool,
}

impl Ply<'_> {
    /// Writes the file whole: under a temporary name, renamed to `path` once written
    /// ([`crate::atomic`]; not synced, as these are per-frame pictures of a run).
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let staged = crate::atomic::Staged::new(path);
        self.write_at(staged.path())?;
        staged.commit_unsynced()
    }

    fn write_at(&self, path: &Path) -> std::io::Result<()> {
        assert_eq!(
            self.vertices.len(),
            self.class.len(),
            "one class per vertex"
        );
        let mut w = BufWriter::new(std::fs::File::create(path)?);
        let enc = if self.binary {
            "binary_little_endian"
        } else {
            "ascii"
        };
        writeln!(w, "ply\nformat {enc} 1.0\ncomment {}", self.comment)?;
        writeln!(w, "element vertex {}", self.vertices.len())?;
        writeln!(w, "property float x\nproperty float y\nproperty float z")?;
        writeln!(
            w,
            "property uchar red\nproperty uchar green\nproperty uchar blue"
        )?;
        writeln!(w, "property uchar label")?;
        if !self.edges.is_empty() {
            writeln!(w, "element edge {}", self.edges.len())?;
            writeln!(w, "property int vertex1\nproperty int vertex2")?;
        }
        if !self.triangles.is_empty() {
            writeln!(w, "element face {}", self.triangles.len())?;
            writeln!(w, "property list uchar int vertex_indices")?;
        }
        writeln!(w, "end_header")?;
        for (p, &c) in self.vertices.iter().zip(self.class) {
            let [r, g, b] = colour(c);
            if self.binary {
                for x in p {
                    w.write_all(&x.to_le_bytes())?;
                }
                w.write_all(&[r, g, b, c])?;
            } else {
                writeln!(w, "{} {} {} {r} {g} {b} {c}", p[0], p[1], p[2])?;
            }
        }
        for e in self.edges {
            if self.binary {
                w.write_all(&(e[0] as i32).to_le_bytes())?;
                w.write_all(&(e[1] as i32).to_le_bytes())?;
            } else {
                writeln!(w, "{} {}", e[0], e[1])?;
            }
        }
        for t in self.triangles {
            if self.binary {
                w.write_all(&[3])?;
                for i in t {
                    w.write_all(&(*i as i32).to_le_bytes())?;
                }
            } else {
                writeln!(w, "3 {} {} {}", t[0], t[1], t[2])?;
            }
        }
        w.flush()
    }
}
