//! VTK legacy files (`.vtk`) holding `DATASET STRUCTURED_POINTS`, `ASCII` or `BINARY`
//! (big-endian, as the format defines it): `SCALARS`, `VECTORS`, `NORMALS`, `TENSORS`,
//! `TEXTURE_COORDINATES`, `COLOR_SCALARS` and `FIELD` arrays of point and cell data.
//! See [the module](super) for placement and channels.

use super::{Parsed, cell_dims, placement};
use crate::decode::{ArraySink, Conversion, DecodeError, Endian, Layout, SrcType};
use crate::error::{IoError, Result};
use crate::rows::StoredVoxels;
use crate::source::{InputFile, check_memory, decode_error, payload_bytes};
use crate::volume_file::{
    ChannelLayout, FileChannel, VolumeFile, VolumeFileLayout, VolumeFormat, array_layouts,
};
use glam::{Mat3, UVec3, Vec3};
use mdwt_core::{Channel, ScalarType};
use std::path::Path;
use std::sync::Arc;

fn bad(path: &Path, problem: impl Into<String>) -> IoError {
    IoError::Invalid {
        origin: path.display().to_string(),
        problem: problem.into(),
    }
}

/// A cursor over the file's bytes: whitespace-separated words and lines.
struct Cursor<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn skip_ws(&mut self) {
        while self.pos < self.b.len() && self.b[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
    }

    fn word(&mut self) -> Option<&'a str> {
        self.skip_ws();
        let start = self.pos;
        while self.pos < self.b.len() && !self.b[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        (self.pos > start)
            .then(|| std::str::from_utf8(&self.b[start..self.pos]).ok())
            .flatten()
    }

    /// The rest of the current line, and the cursor after its newline.
    fn line(&mut self) -> &'a str {
        let start = self.pos;
        while self.pos < self.b.len() && self.b[self.pos] != b'\n' {
            self.pos += 1;
        }
        let l = std::str::from_utf8(&self.b[start..self.pos]).unwrap_or("");
        if self.pos < self.b.len() {
            self.pos += 1;
        }
        l.trim_end_matches('\r')
    }

    fn number<T: std::str::FromStr>(&mut self, path: &Path, what: &str) -> Result<T> {
        let w = self
            .word()
            .ok_or_else(|| bad(path, format!("the file ends before {what}")))?;
        w.parse()
            .map_err(|_| bad(path, format!("{what}: `{w}` is not a number")))
    }
}

fn vtk_type(path: &Path, name: &str) -> Result<SrcType> {
    use ScalarType::*;
    Ok(match name.to_ascii_lowercase().as_str() {
        "unsigned_char" => SrcType::Spec(U8),
        "char" | "signed_char" => SrcType::Spec(I8),
        "unsigned_short" => SrcType::Spec(U16),
        "short" => SrcType::Spec(I16),
        "unsigned_int" => SrcType::Spec(U32),
        "int" => SrcType::Spec(I32),
        // VTK writes `long` with the writing machine's 64-bit long (Linux, macOS).
        "long" | "vtktypeint64" | "vtkidtype" => SrcType::I64,
        "unsigned_long" | "vtktypeuint64" => SrcType::U64,
        "float" => SrcType::Spec(F32),
        "double" => SrcType::Spec(F64),
        other => return Err(bad(path, format!("data type `{other}` is not supported"))),
    })
}

/// Loads a legacy `.vtk` file (see [the module](super)).
pub fn load(path: &Path) -> Result<VolumeFile> {
    load_input(InputFile::open(path)?)
}

/// Opens a legacy `.vtk` file for reading by offset: the arrays of a `BINARY` file are
/// raw big-endian values at the offsets the header walk finds (see [`crate::rows`]);
/// an `ASCII` file is loaded whole.
pub(crate) fn open(path: &Path) -> Result<VolumeFileLayout> {
    let mut layouts = Vec::new();
    let parsed = parse(InputFile::open(path)?, Some(&mut layouts))?;
    Ok(
        parsed.into_layout(path, VolumeFormat::VtkLegacy, layouts, |_| {
            "ASCII VTK: its values are text".into()
        }),
    )
}

/// Loads a legacy `.vtk` file's bytes already in memory as [`load`] loads the file
/// `path` (which names the input in messages).
pub fn load_from_bytes(path: &Path, bytes: Vec<u8>) -> Result<VolumeFile> {
    load_input(InputFile::from_bytes(path, bytes))
}

fn load_input(input: InputFile) -> Result<VolumeFile> {
    Ok(parse(input, None)?.loaded())
}

/// Walks the file's header and arrays: loading them, or, where `layouts` is given and
/// the file is `BINARY`, noting where each array is (its voxels are not read).
fn parse(mut input: InputFile, mut layouts: Option<&mut Vec<ChannelLayout>>) -> Result<Parsed> {
    let path = input.path.clone();
    let path = path.as_path();
    let map = input.map()?;
    let mut c = Cursor {
        b: map.bytes(),
        pos: 0,
    };
    let version = c.line();
    if !version.starts_with("# vtk DataFile Version") {
        return Err(bad(path, "not a VTK legacy file"));
    }
    let _title = c.line();
    let binary = match c.word().map(str::to_ascii_uppercase).as_deref() {
        Some("BINARY") => true,
        Some("ASCII") => false,
        other => {
            return Err(bad(
                path,
                format!(
                    "file type `{}` is neither ASCII nor BINARY",
                    other.unwrap_or("")
                ),
            ));
        }
    };
    match (c.word(), c.word()) {
        (Some(d), Some(t))
            if d.eq_ignore_ascii_case("DATASET") && t.eq_ignore_ascii_case("STRUCTURED_POINTS") => {
        }
        (Some(d), Some(t)) if d.eq_ignore_ascii_case("DATASET") => {
            return Err(bad(
                path,
                format!("dataset {t} is not supported; only STRUCTURED_POINTS (image data) is"),
            ));
        }
        _ => return Err(bad(path, "no DATASET STRUCTURED_POINTS line")),
    }
    if !binary && layouts.is_some() {
        drop(map);
        return load_input(input).map(Parsed::Loaded);
    }
    let mut dims: Option<[u64; 3]> = None;
    let mut spacing = Vec3::ONE;
    let mut origin = Vec3::ZERO;
    let mut section: Option<(bool, u64)> = None;
    let mut channels = Vec::new();
    let mut warnings = Vec::new();
    let vec3 = |c: &mut Cursor, what: &str| -> Result<Vec3> {
        Ok(Vec3::new(
            c.number(path, what)?,
            c.number(path, what)?,
            c.number(path, what)?,
        ))
    };
    let mut loaded_bytes = 0u64;
    while let Some(word) = c.word() {
        let key = word.to_ascii_uppercase();
        match key.as_str() {
            "DIMENSIONS" => {
                let d = [
                    c.number::<u64>(path, "DIMENSIONS")?,
                    c.number(path, "DIMENSIONS")?,
                    c.number(path, "DIMENSIONS")?,
                ];
                if d.iter().any(|&n| n < 1 || n > u32::MAX as u64) {
                    return Err(bad(
                        path,
                        format!("DIMENSIONS {} {} {} must be at least 1", d[0], d[1], d[2]),
                    ));
                }
                dims = Some(d);
            }
            "SPACING" | "ASPECT_RATIO" => spacing = vec3(&mut c, "SPACING")?,
            "ORIGIN" => origin = vec3(&mut c, "ORIGIN")?,
            "POINT_DATA" | "CELL_DATA" => {
                let n: u64 = c.number(path, &key)?;
                let d = dims.ok_or_else(|| bad(path, format!("{key} before DIMENSIONS")))?;
                let cell = key == "CELL_DATA";
                let g = UVec3::new(d[0] as u32, d[1] as u32, d[2] as u32);
                let g = if cell { cell_dims(g) } else { g };
                let want = g.x as u64 * g.y as u64 * g.z as u64;
                if n != want {
                    return Err(bad(
                        path,
                        format!(
                            "{key} {n} does not match the {want} {} of DIMENSIONS",
                            if cell { "cells" } else { "points" }
                        ),
                    ));
                }
                section = Some((cell, n));
            }
            "METADATA" => {
                // Array information VTK 9 writes: up to the next blank line.
                c.line();
                loop {
                    if c.pos >= c.b.len() || c.line().trim().is_empty() {
                        break;
                    }
                }
            }
            "SCALARS"
            | "VECTORS"
            | "NORMALS"
            | "TENSORS"
            | "TEXTURE_COORDINATES"
            | "COLOR_SCALARS"
            | "FIELD" => {
                let (cell, n) = section
                    .ok_or_else(|| bad(path, format!("{key} before POINT_DATA or CELL_DATA")))?;
                let d = dims.unwrap_or([1; 3]);
                let points = UVec3::new(d[0] as u32, d[1] as u32, d[2] as u32);
                let grid = if cell { cell_dims(points) } else { points };
                let place = placement(origin, spacing, Mat3::IDENTITY, Vec3::ZERO, points, cell)
                    .ok_or_else(|| bad(path, "SPACING is zero or not finite"))?;
                // (name, components, type, tuples) of each array this keyword introduces.
                let mut arrays: Vec<(String, u64, String, u64)> = Vec::new();
                let name = c
                    .word()
                    .ok_or_else(|| bad(path, format!("{key} without a name")))?
                    .to_string();
                match key.as_str() {
                    "SCALARS" => {
                        let ty = c
                            .word()
                            .ok_or_else(|| bad(path, "SCALARS without a type"))?
                            .to_string();
                        let rest = c.line().trim().to_string();
                        let comps = if rest.is_empty() {
                            1
                        } else {
                            rest.parse().map_err(|_| {
                                bad(
                                    path,
                                    format!("SCALARS {name}: `{rest}` is not a component count"),
                                )
                            })?
                        };
                        // LOOKUP_TABLE is optional in practice.
                        let save = c.pos;
                        if c.word()
                            .is_some_and(|w| w.eq_ignore_ascii_case("LOOKUP_TABLE"))
                        {
                            c.line();
                        } else {
                            c.pos = save;
                        }
                        arrays.push((name, comps, ty, n));
                    }
                    "VECTORS" | "NORMALS" => {
                        let ty = c.line().trim().to_string();
                        arrays.push((name, 3, ty, n));
                    }
                    "TENSORS" => {
                        let ty = c.line().trim().to_string();
                        arrays.push((name, 9, ty, n));
                    }
                    "TEXTURE_COORDINATES" => {
                        let comps: u64 = c.number(path, "TEXTURE_COORDINATES")?;
                        let ty = c.line().trim().to_string();
                        arrays.push((name, comps, ty, n));
                    }
                    "COLOR_SCALARS" => {
                        let comps: u64 = c.number(path, "COLOR_SCALARS")?;
                        c.line();
                        let ty = if binary { "unsigned_char" } else { "float" };
                        arrays.push((name, comps, ty.to_string(), n));
                    }
                    _ => {
                        // FIELD name count, then per array: name comps tuples type.
                        let count: u64 = c.number(path, "FIELD")?;
                        c.line();
                        for _ in 0..count {
                            let an = c
                                .word()
                                .ok_or_else(|| bad(path, "FIELD array without a name"))?
                                .to_string();
                            let comps: u64 = c.number(path, "FIELD array")?;
                            let tuples: u64 = c.number(path, "FIELD array")?;
                            let ty = c.line().trim().to_string();
                            // Read each right away: the next array's header follows its data.
                            read_one(
                                path,
                                &mut c,
                                &mut input,
                                binary,
                                &an,
                                comps,
                                &ty,
                                tuples,
                                n,
                                grid,
                                &place,
                                &mut channels,
                                layouts.as_deref_mut(),
                                &mut warnings,
                                &mut loaded_bytes,
                            )?;
                        }
                        continue;
                    }
                }
                for (an, comps, ty, tuples) in arrays {
                    read_one(
                        path,
                        &mut c,
                        &mut input,
                        binary,
                        &an,
                        comps,
                        &ty,
                        tuples,
                        n,
                        grid,
                        &place,
                        &mut channels,
                        layouts.as_deref_mut(),
                        &mut warnings,
                        &mut loaded_bytes,
                    )?;
                }
            }
            "LOOKUP_TABLE" => {
                return Err(bad(path, "LOOKUP_TABLE data is not supported"));
            }
            other => return Err(bad(path, format!("unexpected keyword `{other}`"))),
        }
    }
    if channels.is_empty() && layouts.as_ref().is_none_or(|l| l.is_empty()) {
        return Err(bad(path, "the file has no point or cell data arrays"));
    }
    if layouts.is_some() {
        return Ok(Parsed::Opened { warnings });
    }
    Ok(Parsed::Loaded(VolumeFile {
        path: path.to_path_buf(),
        format: VolumeFormat::VtkLegacy,
        encoding: if binary {
            "binary, big-endian".into()
        } else {
            "ascii".into()
        },
        channels,
        units: None,
        warnings,
    }))
}

/// Reads one array at the cursor into channels (or skips a field array whose tuples do
/// not match the grid, with a warning).
#[allow(clippy::too_many_arguments)]
fn read_one(
    path: &Path,
    c: &mut Cursor,
    input: &mut InputFile,
    binary: bool,
    name: &str,
    comps: u64,
    ty: &str,
    tuples: u64,
    grid_tuples: u64,
    grid: UVec3,
    place: &crate::volume_file::Placement,
    channels: &mut Vec<FileChannel>,
    layouts: Option<&mut Vec<ChannelLayout>>,
    warnings: &mut Vec<String>,
    loaded: &mut u64,
) -> Result<()> {
    let ty = ty.split_whitespace().next().unwrap_or("");
    let src = vtk_type(path, ty)?;
    if !(1..=4096).contains(&comps) {
        return Err(bad(path, format!("array `{name}` has {comps} components")));
    }
    let bytes = payload_bytes(path, &[tuples, comps], src.size())?;
    let err = |e: DecodeError| bad(path, format!("array `{name}`: {e}"));
    let values = tuples * comps;
    if tuples != grid_tuples {
        // Skip it: its data still has to be passed over.
        warnings.push(format!(
            "{}: array `{name}` has {tuples} tuples, not one per voxel; skipped",
            path.display()
        ));
        if binary {
            c.pos = c.pos.saturating_add(bytes as usize).min(c.b.len());
        } else {
            for _ in 0..values {
                c.word();
            }
        }
        return Ok(());
    }
    if let (Some(out), true) = (layouts, binary) {
        // Left in the file: raw big-endian values, components interleaved.
        if c.pos as u64 + bytes > c.b.len() as u64 {
            return Err(bad(
                path,
                format!(
                    "array `{name}`: the file ends before its {values} values (truncated file?)"
                ),
            ));
        }
        let voxels = Arc::new(StoredVoxels {
            data_path: path.to_path_buf(),
            offset: c.pos as u64,
            dims: grid,
            comps: comps as usize,
            layout: Layout::Interleaved,
            conversion: Conversion {
                src,
                endian: Endian::Big,
                scale: None,
            },
        });
        let stored_type = (!src.is_native()).then(|| src.name().to_string());
        out.extend(array_layouts(name, voxels, stored_type, place));
        c.pos += bytes as usize;
        return Ok(());
    }
    *loaded = loaded.saturating_add(bytes / src.size() as u64 * src.out_type().size() as u64);
    check_memory(path, *loaded)?;
    let count = tuples as usize;
    let short = if binary {
        c.pos as u64 + bytes > c.b.len() as u64
    } else {
        // Each value takes at least two characters.
        values > (c.b.len() - c.pos) as u64 / 2 + 1
    };
    if short {
        return Err(bad(
            path,
            format!("array `{name}`: the file ends before its {values} values (truncated file?)"),
        ));
    }
    let mut sink = ArraySink::new(
        src,
        Endian::Big,
        comps as usize,
        count,
        Layout::Interleaved,
        None,
    );
    if binary {
        // Big-endian values must be swapped anyway: read through a buffer, not the map.
        input.read_into(c.pos as u64, &mut sink)?;
        c.pos += bytes as usize;
    } else {
        for _ in 0..values {
            let w = c.word().ok_or_else(|| {
                err(DecodeError::TooShort {
                    got: sink.received_bytes(),
                    expected: sink.expected_bytes(),
                })
            })?;
            sink.push_text(w).map_err(err)?;
        }
    }
    let data = sink.finish().map_err(|e| decode_error(path, e))?;
    for (k, v) in data.into_iter().enumerate() {
        let label = if comps > 1 {
            format!("{name}[{k}]")
        } else {
            name.to_string()
        };
        let ch = Channel::new(label, grid, v).map_err(|source| IoError::Volume {
            origin: path.display().to_string(),
            source,
        })?;
        channels.push(FileChannel {
            channel: Arc::new(ch),
            array: name.to_string(),
            component: k as u32,
            components: comps as u32,
            stored_type: (!src.is_native()).then(|| src.name().to_string()),
            placement: place.clone(),
        });
    }
    Ok(())
}
