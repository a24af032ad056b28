//! File-level attributes: opening a file for reading, and reading and writing its [`Meta`].

use std::path::Path;

use hdf5::types::VarLenUnicode;

use crate::error::{Error, Result};
use crate::meta::{Intrinsics, Kind, Meta, FORMAT};
use crate::names::*;
use crate::{CLASSES, NUM_CLASSES};

fn str_attr(loc: &hdf5::Location, name: &str, value: &str) -> hdf5::Result<()> {
    let v: VarLenUnicode = value
        .parse()
        .map_err(|e| hdf5::Error::from(format!("{e}")))?;
    loc.new_attr::<VarLenUnicode>()
        .shape(())
        .create(name)?
        .write_scalar(&v)
}

fn str_list_attr(loc: &hdf5::Location, name: &str, values: &[String]) -> hdf5::Result<()> {
    let v: Vec<VarLenUnicode> = values
        .iter()
        .map(|s| {
            s.parse::<VarLenUnicode>()
                .map_err(|e| hdf5::Error::from(format!("{e}")))
        })
        .collect::<hdf5::Result<_>>()?;
    loc.new_attr::<VarLenUnicode>()
        .shape(v.len())
        .create(name)?
        .write_raw(&v)
}

pub(crate) fn get_str(file: &hdf5::File, path: &Path, name: &str) -> Result<String> {
    let v: VarLenUnicode =
        file.attr(name)
            .and_then(|a| a.read_scalar())
            .map_err(|_| Error::Format {
                path: path.into(),
                why: format!("attribute '{name}' missing or not a string"),
            })?;
    Ok(v.as_str().to_string())
}

pub(crate) fn get_strs(file: &hdf5::File, path: &Path, name: &str) -> Result<Vec<String>> {
    let v: Vec<VarLenUnicode> =
        file.attr(name)
            .and_then(|a| a.read_raw())
            .map_err(|_| Error::Format {
                path: path.into(),
                why: format!("attribute '{name}' missing or not a string list"),
            })?;
    Ok(v.iter().map(|s| s.as_str().to_string()).collect())
}

pub(crate) fn get<T: hdf5::H5Type>(file: &hdf5::File, path: &Path, name: &str) -> Result<T> {
    file.attr(name)
        .and_then(|a| a.read_scalar())
        .map_err(|_| Error::Format {
            path: path.into(),
            why: format!("attribute '{name}' missing or of the wrong type"),
        })
}

/// Marks the descriptor libhdf5 opened for `file` close-on-exec. libhdf5 opens files without
/// O_CLOEXEC and holds an flock() on them: a child process spawned meanwhile (by a test, or by
/// a program using this crate) would inherit the descriptor and keep the lock after the file is
/// closed here, so the next open of the file fails with "unable to lock file".
pub(crate) fn not_inherited(file: &hdf5::File) {
    let mut handle: *mut std::ffi::c_void = std::ptr::null_mut();
    // SAFETY: a valid open file id and out pointer. For the default sec2 driver the handle
    // points to the int descriptor; fcntl on a valid descriptor only changes its flags.
    hdf5::sync::sync(|| unsafe {
        let rc =
            hdf5_sys::h5f::H5Fget_vfd_handle(file.id(), hdf5_sys::h5p::H5P_DEFAULT, &mut handle);
        if rc >= 0 && !handle.is_null() {
            let fd = *(handle as *const libc::c_int);
            let flags = libc::fcntl(fd, libc::F_GETFD);
            if flags >= 0 {
                libc::fcntl(fd, libc::F_SETFD, flags | libc::FD_CLOEXEC);
            }
        }
    });
}

pub(crate) fn open_file(path: &Path) -> Result<hdf5::File> {
    if !path.exists() {
        return Err(Error::Missing { path: path.into() });
    }
    // Silence libhdf5's own stderr dump; our error names the file instead.
    hdf5::silence_errors(true);
    let file = hdf5::File::open(path).map_err(|e| Error::Format {
        path: path.into(),
        why: format!("not an HDF5 file ({e})"),
    })?;
    not_inherited(&file);
    Ok(file)
}

/// Reads a file's metadata without requiring it to be complete (used by resume).
pub(crate) fn read_meta(path: &Path) -> Result<Meta> {
    let file = open_file(path)?;
    meta_of(&file, path)
}

pub(crate) fn meta_of(file: &hdf5::File, path: &Path) -> Result<Meta> {
    let format = get_str(file, path, A_FORMAT)?;
    if format != FORMAT {
        let why = match crate::meta::OLDER_FORMATS.iter().find(|(f, _)| *f == format) {
            Some((f, what)) => format!(
                "format '{f}' is an older version of this contract ({what}); this build reads '{FORMAT}': regenerate the file"
            ),
            None => format!("format '{format}', this build reads '{FORMAT}'"),
        };
        return Err(Error::Format {
            path: path.into(),
            why,
        });
    }
    let kind_s = get_str(file, path, A_KIND)?;
    let kind = Kind::parse(&kind_s).ok_or_else(|| Error::Format {
        path: path.into(),
        why: format!("unknown kind '{kind_s}'"),
    })?;
    let intr: Vec<f64> = file
        .attr(A_INTRINSICS)
        .and_then(|a| a.read_raw())
        .map_err(|_| Error::Format {
            path: path.into(),
            why: "attribute 'intrinsics' missing".into(),
        })?;
    if intr.len() != 4 {
        return Err(Error::Format {
            path: path.into(),
            why: "attribute 'intrinsics' must hold fx, fy, cx, cy".into(),
        });
    }
    // The image dataset every kind has gives N.
    let images = if kind == Kind::Frames { DEPTH } else { LABEL };
    let shape = file
        .dataset(images)
        .map_err(|_| Error::Dataset {
            path: path.into(),
            dataset: images.into(),
            why: "missing".into(),
        })?
        .shape();
    let meta = Meta {
        kind,
        len: shape.first().copied().unwrap_or(0),
        width: get::<u64>(file, path, A_WIDTH)? as usize,
        height: get::<u64>(file, path, A_HEIGHT)? as usize,
        intrinsics: Intrinsics {
            fx: intr[0],
            fy: intr[1],
            cx: intr[2],
            cy: intr[3],
        },
        max_depth: get(file, path, A_MAX_DEPTH)?,
        joint_names: get_strs(file, path, A_JOINT_NAMES)?,
        shape_names: get_strs(file, path, A_SHAPE_NAMES)?,
        max_people: get::<u64>(file, path, A_MAX_PEOPLE)? as usize,
        set_json: get_str(file, path, A_SET)?,
        generator: get_str(file, path, A_GENERATOR)?,
        global_seed: get(file, path, A_GLOBAL_SEED)?,
        source: get_str(file, path, A_SOURCE)?,
    };
    // The attributes size every per-sample buffer a reader allocates (an image, 13 probability
    // planes), and a dataset of any shape costs a few bytes on disk while its chunks are
    // unwritten: refuse a size no frame reader takes before a read allocates for it.
    crate::frames::frame_claim(meta.width, meta.height).map_err(|why| Error::Dataset {
        path: path.into(),
        dataset: images.into(),
        why,
    })?;
    // Person k is k in the u8 instance maps and the people counts are u8, so no file holds
    // more than 255; the per-person datasets, read whole for each sample, are sized by it.
    if meta.max_people > u8::MAX as usize {
        return Err(Error::Format {
            path: path.into(),
            why: format!(
                "attribute 'max_people' is {}; instance maps are u8, so a file holds at most 255 people a sample",
                meta.max_people
            ),
        });
    }
    if shape != [meta.len, meta.height, meta.width] {
        return Err(Error::Dataset {
            path: path.into(),
            dataset: images.into(),
            why: format!(
                "shape {shape:?} does not match width {} × height {}",
                meta.width, meta.height
            ),
        });
    }
    Ok(meta)
}

/// Writes `m` as the attributes of a new file (`complete` = 0).
pub(crate) fn write_attrs(file: &hdf5::File, m: &Meta) -> hdf5::Result<()> {
    str_attr(file, A_FORMAT, FORMAT)?;
    str_attr(file, A_KIND, m.kind.as_str())?;
    file.new_attr::<u8>()
        .shape(())
        .create(A_COMPLETE)?
        .write_scalar(&0u8)?;
    file.new_attr::<u64>()
        .shape(())
        .create(A_WIDTH)?
        .write_scalar(&(m.width as u64))?;
    file.new_attr::<u64>()
        .shape(())
        .create(A_HEIGHT)?
        .write_scalar(&(m.height as u64))?;
    file.new_attr::<f64>()
        .shape(4)
        .create(A_INTRINSICS)?
        .write_raw(&m.intrinsics.as_array())?;
    file.new_attr::<f32>()
        .shape(())
        .create(A_MAX_DEPTH)?
        .write_scalar(&m.max_depth)?;
    let names: Vec<String> = CLASSES.iter().map(|c| c.name.to_string()).collect();
    str_list_attr(file, A_CLASS_NAMES, &names)?;
    let colours: Vec<u8> = CLASSES.iter().flat_map(|c| c.rgb).collect();
    file.new_attr::<u8>()
        .shape((NUM_CLASSES, 3))
        .create(A_CLASS_COLOURS)?
        .write_raw(&colours)?;
    str_list_attr(file, A_JOINT_NAMES, &m.joint_names)?;
    str_list_attr(file, A_SHAPE_NAMES, &m.shape_names)?;
    file.new_attr::<u64>()
        .shape(())
        .create(A_MAX_PEOPLE)?
        .write_scalar(&(m.max_people as u64))?;
    str_attr(file, A_SET, &m.set_json)?;
    str_attr(file, A_GENERATOR, &m.generator)?;
    file.new_attr::<u64>()
        .shape(())
        .create(A_GLOBAL_SEED)?
        .write_scalar(&m.global_seed)?;
    str_attr(file, A_SOURCE, &m.source)?;
    Ok(())
}
