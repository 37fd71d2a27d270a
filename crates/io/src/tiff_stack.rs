//! TIFF z-stacks (`.tif`, `.tiff`), decoded by the `tiff` crate: one page per slice,
//! pixel (column `c`, row `r`) of page `k` is voxel `(c, r, k)` with no flip (SPEC
//! section 7).
//!
//! - **Types**: 8-, 16- and 32-bit unsigned and signed integers, 32- and 64-bit floats
//!   (`SampleFormat`); every page must match the first in size and type.
//! - **Channels**: each sample of a pixel (RGB, RGBA, multi-band; chunky or planar) is
//!   a channel. An ImageJ hyperstack's `channels=` (and `frames=`) interleave pages
//!   (`c` fastest, then `z`, then `t`): each channel and frame becomes a channel too.
//! - **Spacing**: `1 / XResolution` and `1 / YResolution` give x and y, the ImageJ
//!   `spacing=` gives z, and ImageJ's `unit=` the unit. Outside ImageJ files only a
//!   resolution in centimetres counts as a voxel size: one in inches (TIFF's default) is a
//!   print resolution, and one without a unit says nothing (writers put 1 there); both
//!   are ignored. A TIFF carries no position: the volume's box sits at the origin.

use crate::decode::{ArraySink, Endian, Layout, SrcType};
use crate::error::{IoError, Result};
use crate::source::{InputFile, check_memory, decode_error, payload_bytes};
use crate::volume_file::{Placement, VolumeFile, VolumeFormat, array_channels};
use glam::{UVec3, Vec3};
use mdwt_core::ScalarType;
use std::io::BufReader;
use std::path::Path;
use tiff::ColorType;
use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::tags::Tag;

fn bad(path: &Path, problem: impl Into<String>) -> IoError {
    IoError::Invalid {
        origin: path.display().to_string(),
        problem: problem.into(),
    }
}

fn tiff_error(path: &Path, e: tiff::TiffError) -> IoError {
    bad(path, format!("TIFF: {e}"))
}

/// What one page holds.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
struct PageKind {
    width: u32,
    height: u32,
    samples: usize,
    ty: ScalarType,
    planar: bool,
}

fn page_kind(path: &Path, d: &mut Decoder<BufReader<InputFile>>) -> Result<PageKind> {
    let e = |e| tiff_error(path, e);
    let (width, height) = d.dimensions().map_err(e)?;
    let color = d.colortype().map_err(e)?;
    let (samples, bits) = match color {
        ColorType::Gray(b) => (1, b),
        ColorType::GrayA(b) => (2, b),
        ColorType::RGB(b) => (3, b),
        ColorType::RGBA(b) => (4, b),
        ColorType::Multiband {
            bit_depth,
            num_samples,
        } => (num_samples as usize, bit_depth),
        other => {
            return Err(bad(
                path,
                format!("{other:?} pixels are not supported (grey, RGB, RGBA and multi-band are)"),
            ));
        }
    };
    let format = d
        .find_tag_unsigned::<u16>(Tag::SampleFormat)
        .map_err(e)?
        .unwrap_or(1);
    use ScalarType::*;
    let ty = match (format, bits) {
        (1, 8) => U8,
        (1, 16) => U16,
        (1, 32) => U32,
        (2, 8) => I8,
        (2, 16) => I16,
        (2, 32) => I32,
        (3, 32) => F32,
        (3, 64) => F64,
        _ => {
            return Err(bad(
                path,
                format!(
                    "{bits}-bit {} samples are not supported (8/16/32-bit integers, 32/64-bit floats are)",
                    match format {
                        1 => "unsigned",
                        2 => "signed",
                        3 => "float",
                        _ => "unknown-format",
                    }
                ),
            ));
        }
    };
    let planar = samples > 1
        && d.find_tag_unsigned::<u16>(Tag::PlanarConfiguration)
            .map_err(e)?
            == Some(2);
    Ok(PageKind {
        width,
        height,
        samples,
        ty,
        planar,
    })
}

/// A numeric `key=value` of an ImageJ description.
fn imagej_value(desc: &str, key: &str) -> Option<String> {
    desc.lines()
        .filter_map(|l| l.split_once('='))
        .find(|(k, _)| k.trim() == key)
        .map(|(_, v)| v.trim().to_string())
}

fn rational(d: &mut Decoder<BufReader<InputFile>>, tag: Tag) -> Option<f64> {
    match d.find_tag(tag).ok()?? {
        tiff::decoder::ifd::Value::Rational(n, den) if den != 0 => Some(n as f64 / den as f64),
        v => v.into_f64().ok(),
    }
}

/// Loads a TIFF stack (see the module docs).
pub fn load(path: &Path) -> Result<VolumeFile> {
    load_input(InputFile::open(path)?)
}

/// Loads a TIFF stack's bytes already in memory as [`load`] loads the file `path`
/// (which names the input in messages).
pub fn load_from_bytes(path: &Path, bytes: Vec<u8>) -> Result<VolumeFile> {
    load_input(InputFile::from_bytes(path, bytes))
}

fn load_input(input: InputFile) -> Result<VolumeFile> {
    let path = input.path.clone();
    let path = path.as_path();
    let len = input.len;
    // Each pass decodes with a reader of its own.
    let open = || -> Result<Decoder<BufReader<InputFile>>> {
        Decoder::new(BufReader::new(input.reopen()?)).map_err(|e| tiff_error(path, e))
    };
    // Pass 1: every page's kind, before anything is allocated. Each page needs an IFD of
    // at least 18 bytes, so a file cannot honestly hold more pages than this.
    let max_pages = (len / 18).max(1);
    let mut d = open()?;
    let first = page_kind(path, &mut d)?;
    let desc = d.get_tag_ascii_string(Tag::ImageDescription).ok();
    let imagej = desc.as_deref().filter(|s| s.starts_with("ImageJ="));
    let xres = rational(&mut d, Tag::XResolution);
    let yres = rational(&mut d, Tag::YResolution);
    let res_unit = d
        .find_tag_unsigned::<u16>(Tag::ResolutionUnit)
        .ok()
        .flatten()
        .unwrap_or(2);
    let mut pages = 1u64;
    while d.more_images() {
        d.next_image().map_err(|e| tiff_error(path, e))?;
        pages += 1;
        if pages > max_pages {
            return Err(bad(
                path,
                "more pages than the file can hold (a loop in its page chain?)",
            ));
        }
        let k = page_kind(path, &mut d)?;
        if k != first {
            return Err(bad(
                path,
                format!(
                    "page {} is {}x{} {} x{} but page 0 is {}x{} {} x{}; a stack's pages must match",
                    pages - 1,
                    k.width,
                    k.height,
                    k.ty,
                    k.samples,
                    first.width,
                    first.height,
                    first.ty,
                    first.samples
                ),
            ));
        }
    }
    if pages > u32::MAX as u64 {
        return Err(bad(path, "too many pages"));
    }
    // ImageJ hyperstacks interleave channels and frames among the pages.
    let ij = |k: &str| {
        imagej
            .and_then(|d| imagej_value(d, k))
            .and_then(|v| v.parse::<u64>().ok())
    };
    let groups = match (ij("channels").unwrap_or(1), ij("frames").unwrap_or(1)) {
        (c, t) if c >= 1 && t >= 1 && c * t <= pages && pages % (c * t) == 0 => c * t,
        _ => 1,
    };
    let slices = pages / groups;
    let comps = groups as usize * first.samples;
    if comps > 4096 {
        return Err(bad(
            path,
            format!("{comps} channels are more than mdwt can render"),
        ));
    }
    let (w, h) = (first.width as u64, first.height as u64);
    let bytes = payload_bytes(path, &[w, h, slices, comps as u64], first.ty.size())?;
    // No TIFF compression expands more than about 4096-fold (LZW's longest code):
    // a header promising more than that is wrong, and refused before allocating.
    if bytes > len.saturating_mul(4096) {
        return Err(bad(
            path,
            format!(
                "{pages} pages of {w}x{h} need {bytes} bytes, more than a {len}-byte file can hold"
            ),
        ));
    }
    check_memory(path, bytes)?;
    let page_bytes = payload_bytes(path, &[w, h, first.samples as u64], first.ty.size())?;
    let count = (w * h * slices) as usize;

    // Pass 2: decode page by page into one sink per channel group (and per sample when
    // the samples are stored as planes).
    let mut d = open()?;
    let mut limits = Limits::default();
    limits.decoding_buffer_size = limits.decoding_buffer_size.max(page_bytes as usize);
    d = d.with_limits(limits);
    let per_group_sinks = if first.planar { first.samples } else { 1 };
    let mut sinks: Vec<ArraySink> = (0..groups as usize * per_group_sinks)
        .map(|_| {
            let c = if first.planar { 1 } else { first.samples };
            ArraySink::new(
                SrcType::Spec(first.ty),
                Endian::native(),
                c,
                count,
                Layout::Interleaved,
                None,
            )
        })
        .collect();
    let mut buf = DecodingResult::U8(Vec::new());
    let plane = (w * h) as usize * first.ty.size();
    for p in 0..pages {
        if p > 0 {
            d.next_image().map_err(|e| tiff_error(path, e))?;
        }
        d.read_image_to_buffer(&mut buf)
            .map_err(|e| tiff_error(path, e))?;
        let b = buf.as_buffer(0);
        let bytes = b.as_bytes();
        if bytes.len() < page_bytes as usize {
            return Err(bad(
                path,
                format!(
                    "page {p} decoded to {} bytes, not {page_bytes}",
                    bytes.len()
                ),
            ));
        }
        let g = (p % groups) as usize;
        if first.planar {
            for s in 0..first.samples {
                sinks[g * first.samples + s]
                    .push(&bytes[s * plane..(s + 1) * plane])
                    .map_err(|e| decode_error(path, e))?;
            }
        } else {
            sinks[g]
                .push(&bytes[..page_bytes as usize])
                .map_err(|e| decode_error(path, e))?;
        }
    }
    let mut data = Vec::with_capacity(comps);
    for s in sinks {
        data.extend(s.finish().map_err(|e| decode_error(path, e))?);
    }

    // Spacing.
    let mut warnings = Vec::new();
    let use_res = imagej.is_some() || res_unit == 3;
    let mut spacing = Vec3::ONE;
    let mut in_file = false;
    let mut units = imagej
        .and_then(|d| imagej_value(d, "unit"))
        .map(|u| u.replace("\\u00B5", "µ"));
    for (a, r) in [(0, xres), (1, yres)] {
        if let Some(r) = r.filter(|r| r.is_finite() && *r > 0.0) {
            if use_res {
                spacing[a] = (1.0 / r) as f32;
                in_file = true;
            }
        }
    }
    if !use_res && res_unit == 2 && (xres.is_some() || yres.is_some()) {
        warnings.push(format!(
            "{}: the resolution is in inches without ImageJ metadata (a print resolution); spacing 1 is used",
            path.display()
        ));
    }
    if let Some(z) = imagej
        .and_then(|d| imagej_value(d, "spacing"))
        .and_then(|v| v.parse::<f32>().ok())
        .filter(|z| z.is_finite() && *z > 0.0)
    {
        spacing.z = z;
        in_file = true;
    }
    if units.is_none() && in_file && use_res {
        units = match res_unit {
            3 => Some("cm".into()),
            2 => Some("inch".into()),
            _ => None,
        };
    }
    let placement = Placement {
        spacing,
        frame: None,
        spacing_in_file: in_file,
        source: if in_file {
            "none (the local box at the origin; spacing from the resolution tags)".into()
        } else {
            "none (the local box at the origin)".into()
        },
    };
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let dims = UVec3::new(first.width, first.height, slices as u32);
    let channels = array_channels(path, &name, dims, data, comps, None, &placement)?;
    Ok(VolumeFile {
        path: path.to_path_buf(),
        format: VolumeFormat::Tiff,
        encoding: format!(
            "{pages} pages{}{}",
            if imagej.is_some() { ", ImageJ" } else { "" },
            if groups > 1 {
                format!(", {groups} channels/frames interleaved")
            } else {
                String::new()
            }
        ),
        channels,
        units,
        warnings,
    })
}
