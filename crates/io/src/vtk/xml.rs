//! VTK XML image data (`.vti`): `ascii`, `binary` (base64) and `appended` (raw or
//! base64) arrays, uncompressed or compressed by `vtkZLibDataCompressor` or
//! `vtkLZ4DataCompressor` in blocks, with `UInt32` or `UInt64` headers, in either byte
//! order. See [the module](super) for placement and channels.
//!
//! The XML part is read by a small scanner of our own (elements, attributes, text;
//! VTK writes nothing else), up to `<AppendedData>`, whose payload after `_` is binary
//! and not XML at all.

use super::{Parsed, cell_dims, placement};
use crate::decode::{
    ArraySink, Base64, Conversion, DecodeError, Endian, Layout, SrcType, push_text_values,
};
use crate::error::{IoError, Result};
use crate::rows::StoredVoxels;
use crate::source::{InputFile, check_memory, decode_error, payload_bytes};
use crate::volume_file::{
    ChannelLayout, FileChannel, Placement, VolumeFile, VolumeFileLayout, VolumeFormat,
    array_layouts,
};
use glam::{Mat3, UVec3, Vec3};
use mdwt_core::{Channel, ScalarType, VoxelData};
use std::io::Read;
use std::path::Path;
use std::sync::Arc;

fn bad(path: &Path, problem: impl Into<String>) -> IoError {
    IoError::Invalid {
        origin: path.display().to_string(),
        problem: problem.into(),
    }
}

/// One XML element: its name, attributes and the byte range of its content.
#[derive(Debug, Default)]
struct Element {
    name: String,
    attrs: Vec<(String, String)>,
    children: Vec<Element>,
    /// Bytes between the start tag and the first child (or the end tag): the text
    /// (VTK puts `InformationKey` children after an array's values).
    content: (usize, usize),
    /// Whether `content.1` is fixed (by a first child).
    text_closed: bool,
}

impl Element {
    fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
    fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// A start tag `<name a="v" ...>` or `<name .../>` at `b[0] == b'<'`: the element,
/// whether it closes itself, and the bytes consumed.
fn parse_tag(b: &[u8]) -> Option<(Element, bool, usize)> {
    let end = b.iter().position(|&c| c == b'>')?;
    let inner = std::str::from_utf8(&b[1..end]).ok()?;
    let (inner, empty) = match inner.strip_suffix('/') {
        Some(i) => (i, true),
        None => (inner, false),
    };
    let mut it = inner.trim_start();
    let name_end = it.find(|c: char| c.is_whitespace()).unwrap_or(it.len());
    let mut el = Element {
        name: it[..name_end].to_string(),
        ..Default::default()
    };
    it = it[name_end..].trim_start();
    while !it.is_empty() {
        let eq = it.find('=')?;
        let key = it[..eq].trim().to_string();
        let rest = it[eq + 1..].trim_start();
        let quote = rest.chars().next()?;
        if quote != '"' && quote != '\'' {
            return None;
        }
        let close = rest[1..].find(quote)? + 1;
        el.attrs.push((key, unescape(&rest[1..close])));
        it = rest[close + 1..].trim_start();
    }
    Some((el, empty, end + 1))
}

/// Parses the XML in `b` into its root element. Elements left open at the end (the
/// part before `<AppendedData>` leaves `VTKFile` open) are closed there.
fn parse_xml(b: &[u8]) -> Option<Element> {
    let mut stack: Vec<Element> = vec![Element::default()];
    let mut i = 0;
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<?") {
            i += find(rest, b"?>")? + 2;
        } else if rest.starts_with(b"<!--") {
            i += find(rest, b"-->")? + 3;
        } else if rest.starts_with(b"<!") {
            i += rest.iter().position(|&c| c == b'>')? + 1;
        } else if rest.starts_with(b"</") {
            let end = rest.iter().position(|&c| c == b'>')?;
            let name = std::str::from_utf8(&rest[2..end]).ok()?.trim();
            let mut el = stack.pop()?;
            if el.name != name || stack.is_empty() {
                return None;
            }
            if !el.text_closed {
                el.content.1 = i;
            }
            stack.last_mut()?.children.push(el);
            i += end + 1;
        } else {
            let (mut el, empty, n) = parse_tag(rest)?;
            let parent = stack.last_mut()?;
            if !parent.text_closed {
                parent.content.1 = i;
                parent.text_closed = true;
            }
            i += n;
            el.content = (i, i);
            if empty {
                stack.last_mut()?.children.push(el);
            } else {
                stack.push(el);
            }
        }
    }
    while stack.len() > 1 {
        let mut el = stack.pop()?;
        if !el.text_closed {
            el.content.1 = b.len();
        }
        stack.last_mut()?.children.push(el);
    }
    let mut root = stack.pop()?;
    root.children.pop()
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

fn vtk_type(name: &str) -> Option<SrcType> {
    use ScalarType::*;
    Some(match name {
        "Int8" | "Char" | "SignedChar" => SrcType::Spec(I8),
        "UInt8" | "UnsignedChar" => SrcType::Spec(U8),
        "Int16" | "Short" => SrcType::Spec(I16),
        "UInt16" | "UnsignedShort" => SrcType::Spec(U16),
        "Int32" | "Int" => SrcType::Spec(I32),
        "UInt32" | "UnsignedInt" => SrcType::Spec(U32),
        "Int64" | "Long" | "LongLong" | "IdType" => SrcType::I64,
        "UInt64" | "UnsignedLong" | "UnsignedLongLong" => SrcType::U64,
        "Float32" | "Float" => SrcType::Spec(F32),
        "Float64" | "Double" => SrcType::Spec(F64),
        _ => return None,
    })
}

fn numbers<const N: usize>(
    path: &Path,
    what: &str,
    s: Option<&str>,
    default: [f32; N],
) -> Result<[f32; N]> {
    let Some(s) = s else { return Ok(default) };
    let v: Vec<f32> = s
        .split_whitespace()
        .map(|x| x.parse::<f32>().ok().filter(|v| v.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(|| bad(path, format!("{what} `{s}` is not a list of numbers")))?;
    v.try_into()
        .map_err(|_| bad(path, format!("{what} `{s}` does not have {N} numbers")))
}

/// Compression of the file's binary arrays.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Compressor {
    None,
    Zlib,
    Lz4,
}

struct Ctx<'a> {
    path: &'a Path,
    bytes: &'a [u8],
    endian: Endian,
    header64: bool,
    compressor: Compressor,
    /// Start of the appended payload (just after `_`), and how it is encoded.
    appended: Option<(usize, bool)>,
}

impl Ctx<'_> {
    fn header_size(&self) -> usize {
        if self.header64 { 8 } else { 4 }
    }

    fn header_int(&self, b: &[u8]) -> u64 {
        let mut a = [0u8; 8];
        let n = self.header_size();
        a[..n].copy_from_slice(&b[..n]);
        if self.endian == Endian::Big {
            a[..n].reverse();
        }
        u64::from_le_bytes(a)
    }

    /// Reads `count` header integers from a raw byte slice at `at`.
    fn raw_header(&self, at: usize, count: usize) -> Result<Vec<u64>> {
        let n = self.header_size();
        let end = count
            .checked_mul(n)
            .and_then(|l| at.checked_add(l))
            .filter(|&e| e <= self.bytes.len())
            .ok_or_else(|| {
                bad(
                    self.path,
                    "an appended array's header lies past the end of the file",
                )
            })?;
        Ok(self.bytes[at..end]
            .chunks_exact(n)
            .map(|c| self.header_int(c))
            .collect())
    }
}

/// Block sizes of a compressed array's header `[nb, bs, lbs, cs…]`, checked against the
/// array's size: the uncompressed sizes must add up to exactly `expected`.
fn block_plan(path: &Path, nb: u64, bs: u64, lbs: u64, expected: u64) -> Result<Vec<u64>> {
    if nb == 0 {
        return if expected == 0 {
            Ok(Vec::new())
        } else {
            Err(bad(path, "a compressed array has no blocks"))
        };
    }
    let last = if lbs == 0 { bs } else { lbs };
    let total = bs.checked_mul(nb - 1).and_then(|t| t.checked_add(last));
    if total != Some(expected) || last > bs.max(last) {
        return Err(bad(
            path,
            format!(
                "compressed blocks hold {} bytes but the array needs {expected} (wrong header or compression bomb)",
                total.map_or("too many".to_string(), |t| t.to_string())
            ),
        ));
    }
    Ok((0..nb)
        .map(|i| if i + 1 == nb { last } else { bs })
        .collect())
}

/// Decompresses one block of `size` bytes into `sink`.
fn inflate_block(
    path: &Path,
    c: Compressor,
    data: &[u8],
    size: u64,
    sink: &mut ArraySink,
    scratch: &mut Vec<u8>,
) -> Result<()> {
    let before = sink.received_bytes();
    match c {
        Compressor::Zlib => {
            let mut d = flate2::read::ZlibDecoder::new(data);
            let mut left = size;
            let mut chunk = [0u8; 1 << 14];
            loop {
                let n = d
                    .read(&mut chunk)
                    .map_err(|e| bad(path, format!("zlib data: {e}")))?;
                if n == 0 {
                    break;
                }
                if n as u64 > left {
                    return Err(decode_error(path, DecodeError::TooLong { expected: size }));
                }
                sink.push(&chunk[..n]).map_err(|e| decode_error(path, e))?;
                left -= n as u64;
            }
        }
        Compressor::Lz4 => {
            scratch.clear();
            scratch.resize(size as usize, 0);
            let n = lz4_flex::block::decompress_into(data, scratch)
                .map_err(|e| bad(path, format!("LZ4 data: {e}")))?;
            sink.push(&scratch[..n])
                .map_err(|e| decode_error(path, e))?;
        }
        Compressor::None => sink.push(data).map_err(|e| decode_error(path, e))?,
    }
    let got = sink.received_bytes() - before;
    if got != size {
        return Err(decode_error(
            path,
            DecodeError::TooShort {
                got,
                expected: size,
            },
        ));
    }
    Ok(())
}

/// Where an appended array starts in the file (its header, for a raw payload), and
/// whether the payload is base64.
fn appended_at(ctx: &Ctx, el: &Element) -> Result<(usize, bool)> {
    let (path, name) = (ctx.path, el.attr("Name").unwrap_or("?"));
    let (start, base64) = ctx.appended.ok_or_else(|| {
        bad(
            path,
            format!("array `{name}` is appended but the file has no AppendedData"),
        )
    })?;
    let offset: usize = el
        .attr("offset")
        .and_then(|o| o.trim().parse().ok())
        .ok_or_else(|| bad(path, format!("array `{name}` has no valid offset")))?;
    let at = start
        .checked_add(offset)
        .filter(|&a| a <= ctx.bytes.len())
        .ok_or_else(|| {
            bad(
                path,
                format!("array `{name}`: offset {offset} lies past the end of the file"),
            )
        })?;
    Ok((at, base64))
}

/// The byte offset of an uncompressed raw appended array's values, after its header
/// has been checked against the `count` tuples of `comps` values it must hold and the
/// file against their length.
fn raw_payload(ctx: &Ctx, el: &Element, src: SrcType, comps: usize, count: usize) -> Result<usize> {
    let (path, name) = (ctx.path, el.attr("Name").unwrap_or("?"));
    let expected = payload_bytes(path, &[count as u64, comps as u64], src.size())?;
    let (at, _) = appended_at(ctx, el)?;
    let n = ctx.raw_header(at, 1)?[0];
    if n != expected {
        return Err(bad(
            path,
            format!(
                "array `{name}` holds {n} bytes but {count} tuples of {comps} {} need {expected}",
                src.name()
            ),
        ));
    }
    let data_at = at + ctx.header_size();
    if data_at as u64 + expected > ctx.bytes.len() as u64 {
        return Err(bad(
            path,
            format!("array `{name}`: the file ends inside its {expected} bytes (truncated file?)"),
        ));
    }
    Ok(data_at)
}

/// One `DataArray`, decoded into `comps` channels of `count` values.
fn read_array(
    ctx: &Ctx,
    el: &Element,
    src: SrcType,
    comps: usize,
    count: usize,
    input: &mut InputFile,
) -> Result<(Vec<VoxelData>, bool)> {
    let path = ctx.path;
    let name = el.attr("Name").unwrap_or("?");
    let expected = payload_bytes(path, &[count as u64, comps as u64], src.size())?;
    let format = el.attr("format").unwrap_or("ascii");
    // The most voxel bytes the encoded data could hold: a header promising more is
    // refused before the arrays are allocated.
    let base64 =
        format == "binary" || (format == "appended" && matches!(ctx.appended, Some((_, true))));
    let avail = match format {
        "appended" => ctx
            .appended
            .map_or(0, |(s, _)| ctx.bytes.len().saturating_sub(s)),
        _ => el.content.1 - el.content.0,
    } as u64;
    let encoded = if base64 { avail / 4 * 3 } else { avail };
    let most = match (format, ctx.compressor) {
        ("ascii", _) => encoded.div_ceil(2).saturating_mul(src.size() as u64),
        (_, Compressor::None) => encoded,
        (_, Compressor::Zlib) => encoded.saturating_mul(1032),
        // An LZ4 sequence expands at most about 255-fold.
        (_, Compressor::Lz4) => encoded.saturating_mul(256),
    };
    if expected > most {
        return Err(bad(
            path,
            format!(
                "array `{name}` needs {expected} bytes but the file can hold at most {most} of it (truncated file or wrong extent)"
            ),
        ));
    }
    let mut sink = ArraySink::new(src, ctx.endian, comps, count, Layout::Interleaved, None);
    let err = |e: DecodeError| bad(path, format!("array `{name}`: {e}"));
    let mut scratch = Vec::new();
    let mut mapped = false;
    match format {
        "ascii" => {
            let text = &ctx.bytes[el.content.0..el.content.1];
            if (comps * count) as u64 > (text.len() as u64).div_ceil(2) {
                return Err(bad(
                    path,
                    format!(
                        "array `{name}`: the text holds fewer than {} values (truncated file?)",
                        comps * count
                    ),
                ));
            }
            push_text_values(&mut sink, text).map_err(err)?;
        }
        "binary" => {
            let text = &ctx.bytes[el.content.0..el.content.1];
            read_base64(
                ctx,
                &mut Base64::new(text),
                expected,
                &mut sink,
                &mut scratch,
                name,
            )?;
        }
        "appended" => {
            let (at, base64) = appended_at(ctx, el)?;
            if base64 {
                read_base64(
                    ctx,
                    &mut Base64::new(&ctx.bytes[at..]),
                    expected,
                    &mut sink,
                    &mut scratch,
                    name,
                )?;
            } else if ctx.compressor == Compressor::None {
                let data_at = raw_payload(ctx, el, src, comps, count)?;
                // A scalar array in native order at an aligned offset is used in place.
                if let (1, SrcType::Spec(ty)) = (comps, src) {
                    if !(ctx.endian.needs_swap() && ty.size() > 1) && data_at % ty.size() == 0 {
                        mapped = true;
                    }
                    let data = input.planar_channels(ty, ctx.endian, data_at as u64, count, 1)?;
                    return Ok((data, mapped));
                }
                input.read_into(data_at as u64, &mut sink)?;
            } else {
                let [nb] = ctx.raw_header(at, 1)?[..] else {
                    unreachable!()
                };
                if nb > ctx.bytes.len() as u64 {
                    return Err(bad(
                        path,
                        format!("array `{name}`: {nb} blocks cannot fit in the file"),
                    ));
                }
                let h = ctx.raw_header(at, 3 + nb as usize)?;
                let sizes = block_plan(path, nb, h[1], h[2], expected)?;
                let mut pos = at + ctx.header_size() * (3 + nb as usize);
                for (i, &size) in sizes.iter().enumerate() {
                    let cs = h[3 + i] as usize;
                    let end = pos.checked_add(cs).filter(|&e| e <= ctx.bytes.len()).ok_or_else(|| bad(path, format!("array `{name}`: block {i} runs past the end of the file (truncated file?)")))?;
                    inflate_block(
                        path,
                        ctx.compressor,
                        &ctx.bytes[pos..end],
                        size,
                        &mut sink,
                        &mut scratch,
                    )?;
                    pos = end;
                }
            }
        }
        other => {
            return Err(bad(
                path,
                format!("array `{name}`: format `{other}` is not ascii, binary or appended"),
            ));
        }
    }
    Ok((sink.finish().map_err(err)?, mapped))
}

/// A base64 array: header and data (VTK encodes them as one stream or two; the group
/// decoder reads both alike).
fn read_base64(
    ctx: &Ctx,
    b64: &mut Base64,
    expected: u64,
    sink: &mut ArraySink,
    scratch: &mut Vec<u8>,
    name: &str,
) -> Result<()> {
    let path = ctx.path;
    let err = |e: DecodeError| bad(path, format!("array `{name}`: {e}"));
    let hs = ctx.header_size();
    let mut buf = Vec::new();
    if ctx.compressor == Compressor::None {
        b64.take(hs, &mut buf).map_err(err)?;
        let n = ctx.header_int(&buf);
        if n != expected {
            return Err(bad(
                path,
                format!("array `{name}` holds {n} bytes but needs {expected}"),
            ));
        }
        return b64.feed(expected, sink).map_err(err);
    }
    b64.take(hs, &mut buf).map_err(err)?;
    let nb = ctx.header_int(&buf);
    if nb.saturating_mul(hs as u64) > b64.max_remaining() {
        return Err(bad(
            path,
            format!("array `{name}`: {nb} blocks cannot fit in the file"),
        ));
    }
    b64.take(hs * (2 + nb as usize), &mut buf).map_err(err)?;
    let h: Vec<u64> = buf.chunks_exact(hs).map(|c| ctx.header_int(c)).collect();
    let sizes = block_plan(path, nb, h[0], h[1], expected)?;
    let total: u64 = h[2..]
        .iter()
        .try_fold(0u64, |a, &c| a.checked_add(c))
        .unwrap_or(u64::MAX);
    if total > b64.max_remaining() {
        return Err(bad(
            path,
            format!(
                "array `{name}`: compressed blocks of {total} bytes cannot fit in the file (truncated file?)"
            ),
        ));
    }
    // The compressed bytes (at most the file's size) are decoded first: blocks need to
    // be whole to decompress.
    let mut compressed = Vec::new();
    b64.take(total as usize, &mut compressed).map_err(err)?;
    let mut pos = 0usize;
    for (i, &size) in sizes.iter().enumerate() {
        let cs = h[2 + i] as usize;
        inflate_block(
            path,
            ctx.compressor,
            &compressed[pos..pos + cs],
            size,
            sink,
            scratch,
        )?;
        pos += cs;
    }
    Ok(())
}

/// Loads a `.vti` file (see [the module](super)).
pub fn load(path: &Path) -> Result<VolumeFile> {
    load_input(InputFile::open(path)?)
}

/// Loads a `.vti` file's bytes already in memory as [`load`] loads the file `path`
/// (which names the input in messages).
pub fn load_from_bytes(path: &Path, bytes: Vec<u8>) -> Result<VolumeFile> {
    load_input(InputFile::from_bytes(path, bytes))
}

fn load_input(input: InputFile) -> Result<VolumeFile> {
    Ok(parse(input, None)?.loaded())
}

/// Opens a `.vti` file for reading by offset: when every array is appended raw and
/// uncompressed, its values are left in the file at the offsets the headers give (see
/// [`crate::rows`]); otherwise the file is loaded whole, saying why.
pub(crate) fn open(path: &Path) -> Result<VolumeFileLayout> {
    let mut layouts = Vec::new();
    let parsed = parse(InputFile::open(path)?, Some(&mut layouts))?;
    Ok(
        parsed.into_layout(path, VolumeFormat::VtkXml, layouts, |file| {
            format!(
                "VTK XML {}: mdwt reads by offset appended raw uncompressed arrays only",
                file.encoding
            )
        }),
    )
}

/// Reads the XML and checks every array; then loads them, or, where `layouts` is
/// given and every array can stay in the file, notes where each is.
fn parse(mut input: InputFile, layouts: Option<&mut Vec<ChannelLayout>>) -> Result<Parsed> {
    let path = input.path.clone();
    let path = path.as_path();
    let map = input.map()?;
    let bytes = map.bytes();
    // The XML ends where the appended binary starts.
    let appended_tag = find(bytes, b"<AppendedData");
    let xml_end = appended_tag.unwrap_or(bytes.len());
    let root = parse_xml(&bytes[..xml_end]).ok_or_else(|| bad(path, "the XML is malformed"))?;
    if root.name != "VTKFile" {
        return Err(bad(path, "not a VTK XML file (no VTKFile element)"));
    }
    match root.attr("type") {
        Some("ImageData") => {}
        t => {
            return Err(bad(
                path,
                format!("VTK file type {} is not ImageData", t.unwrap_or("(none)")),
            ));
        }
    }
    let endian = match root.attr("byte_order").unwrap_or("LittleEndian") {
        "LittleEndian" => Endian::Little,
        "BigEndian" => Endian::Big,
        o => {
            return Err(bad(
                path,
                format!("byte_order `{o}` is not LittleEndian or BigEndian"),
            ));
        }
    };
    let header64 = match root.attr("header_type").unwrap_or("UInt32") {
        "UInt32" => false,
        "UInt64" => true,
        o => {
            return Err(bad(
                path,
                format!("header_type `{o}` is not UInt32 or UInt64"),
            ));
        }
    };
    let compressor = match root.attr("compressor") {
        None | Some("") => Compressor::None,
        Some("vtkZLibDataCompressor") => Compressor::Zlib,
        Some("vtkLZ4DataCompressor") => Compressor::Lz4,
        Some(o) => {
            return Err(bad(
                path,
                format!(
                    "compressor `{o}` is not supported (accepted: vtkZLibDataCompressor, vtkLZ4DataCompressor)"
                ),
            ));
        }
    };
    let appended = match appended_tag {
        None => None,
        Some(at) => {
            let (el, _, n) = parse_tag(&bytes[at..])
                .ok_or_else(|| bad(path, "the AppendedData tag is malformed"))?;
            let encoding = el.attr("encoding").unwrap_or("raw");
            let base64 = match encoding {
                "raw" => false,
                "base64" => true,
                o => {
                    return Err(bad(
                        path,
                        format!("AppendedData encoding `{o}` is not raw or base64"),
                    ));
                }
            };
            let rest = &bytes[at + n..];
            let us = rest
                .iter()
                .position(|&c| c == b'_')
                .filter(|&i| rest[..i].iter().all(u8::is_ascii_whitespace))
                .ok_or_else(|| bad(path, "AppendedData does not start with `_`"))?;
            Some((at + n + us + 1, base64))
        }
    };
    let image = root
        .child("ImageData")
        .ok_or_else(|| bad(path, "no ImageData element"))?;
    let pieces: Vec<&Element> = image
        .children
        .iter()
        .filter(|c| c.name == "Piece")
        .collect();
    let piece = match pieces[..] {
        [p] => p,
        [] => return Err(bad(path, "ImageData has no Piece")),
        _ => {
            return Err(bad(
                path,
                format!(
                    "{} pieces; only single-piece image data is supported",
                    pieces.len()
                ),
            ));
        }
    };
    let ext = numbers::<6>(
        path,
        "Extent",
        piece.attr("Extent").or(image.attr("WholeExtent")),
        [0.0; 6],
    )?;
    let ext: Vec<i64> = ext.iter().map(|&e| e as i64).collect();
    let points = [0, 1, 2].map(|a| ext[2 * a + 1] - ext[2 * a] + 1);
    if points.iter().any(|&p| p < 1 || p > u32::MAX as i64) {
        return Err(bad(path, format!("extent {ext:?} is empty or too large")));
    }
    let points = UVec3::new(points[0] as u32, points[1] as u32, points[2] as u32);
    let origin = Vec3::from_array(numbers::<3>(
        path,
        "Origin",
        image.attr("Origin"),
        [0.0; 3],
    )?);
    let spacing = Vec3::from_array(numbers::<3>(
        path,
        "Spacing",
        image.attr("Spacing"),
        [1.0; 3],
    )?);
    let d = numbers::<9>(
        path,
        "Direction",
        image.attr("Direction"),
        [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
    )?;
    // Written row by row.
    let direction = Mat3::from_cols_array(&d).transpose();
    let start = Vec3::new(ext[0] as f32, ext[2] as f32, ext[4] as f32);

    let ctx = Ctx {
        path,
        bytes,
        endian,
        header64,
        compressor,
        appended,
    };
    let mut channels = Vec::new();
    let mut warnings = Vec::new();
    let mut any_mapped = false;
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    // Sizes first: every array is checked before any is read.
    let mut planned = Vec::new();
    let mut total_bytes = 0u64;
    for (section, cell) in [("PointData", false), ("CellData", true)] {
        let Some(sec) = piece.child(section) else {
            continue;
        };
        let dims = if cell { cell_dims(points) } else { points };
        let count = dims.x as u64 * dims.y as u64 * dims.z as u64;
        let place: Placement = placement(origin, spacing, direction, start, points, cell)
            .ok_or_else(|| bad(path, "spacing or direction is singular"))?;
        for (i, el) in sec
            .children
            .iter()
            .filter(|c| c.name == "DataArray")
            .enumerate()
        {
            let name = el
                .attr("Name")
                .map(String::from)
                .unwrap_or_else(|| format!("{stem}{i}"));
            let ty = el.attr("type").unwrap_or("");
            let Some(src) = vtk_type(ty) else {
                warnings.push(format!(
                    "{}: array `{name}` of type {ty} skipped",
                    path.display()
                ));
                continue;
            };
            let comps: u64 = el
                .attr("NumberOfComponents")
                .map_or(Ok(1), |c| c.trim().parse())
                .map_err(|_| {
                    bad(
                        path,
                        format!("array `{name}`: NumberOfComponents is not a number"),
                    )
                })?;
            if !(1..=4096).contains(&comps) {
                return Err(bad(path, format!("array `{name}` has {comps} components")));
            }
            if let Some(t) = el
                .attr("NumberOfTuples")
                .and_then(|t| t.trim().parse::<u64>().ok())
            {
                if t != count {
                    return Err(bad(
                        path,
                        format!(
                            "array `{name}` has {t} tuples but the extent has {count} {}",
                            if cell { "cells" } else { "points" }
                        ),
                    ));
                }
            }
            let b = payload_bytes(path, &[count, comps], src.out_type().size())?;
            total_bytes = total_bytes.saturating_add(b);
            planned.push((
                el,
                name,
                src,
                comps as usize,
                count as usize,
                dims,
                place.clone(),
            ));
        }
    }
    let in_place = |(el, ..): &(&Element, String, SrcType, usize, usize, UVec3, Placement)| {
        el.attr("format") == Some("appended")
            && matches!(appended, Some((_, false)))
            && compressor == Compressor::None
    };
    if let Some(out) = layouts {
        if !planned.is_empty() && planned.iter().all(in_place) {
            for (el, name, src, comps, count, dims, place) in &planned {
                let voxels = Arc::new(StoredVoxels {
                    data_path: path.to_path_buf(),
                    offset: raw_payload(&ctx, el, *src, *comps, *count)? as u64,
                    dims: *dims,
                    comps: *comps,
                    layout: Layout::Interleaved,
                    conversion: Conversion {
                        src: *src,
                        endian,
                        scale: None,
                    },
                });
                let stored_type = (!src.is_native()).then(|| src.name().to_string());
                out.extend(array_layouts(name, voxels, stored_type, place));
            }
            return Ok(Parsed::Opened { warnings });
        }
    }
    check_memory(path, total_bytes)?;
    for (el, name, src, comps, count, dims, place) in planned {
        let (data, mapped) = read_array(&ctx, el, src, comps, count, &mut input)?;
        any_mapped |= mapped;
        for (c, v) in data.into_iter().enumerate() {
            let label = if comps > 1 {
                format!("{name}[{c}]")
            } else {
                name.clone()
            };
            let ch = Channel::new(label, dims, v).map_err(|source| IoError::Volume {
                origin: path.display().to_string(),
                source,
            })?;
            channels.push(FileChannel {
                channel: Arc::new(ch),
                array: name.clone(),
                component: c as u32,
                components: comps as u32,
                stored_type: (!src.is_native()).then(|| src.name().to_string()),
                placement: place.clone(),
            });
        }
    }
    if channels.is_empty() {
        return Err(bad(path, "the file has no point or cell data arrays"));
    }
    let mode: Vec<&str> = piece
        .children
        .iter()
        .flat_map(|s| s.children.iter())
        .filter_map(|a| a.attr("format"))
        .collect();
    let mut modes: Vec<&str> = Vec::new();
    for m in mode {
        let m = match (m, appended) {
            ("appended", Some((_, true))) => "appended base64",
            ("appended", _) => "appended raw",
            ("binary", _) => "binary (base64)",
            (m, _) => m,
        };
        if !modes.contains(&m) {
            modes.push(m);
        }
    }
    let encoding = format!(
        "{}, {}, {} headers, {}{}",
        modes.join(" + "),
        match compressor {
            Compressor::None => "uncompressed",
            Compressor::Zlib => "zlib",
            Compressor::Lz4 => "LZ4",
        },
        if header64 { "UInt64" } else { "UInt32" },
        if endian == Endian::Little {
            "little-endian"
        } else {
            "big-endian"
        },
        if any_mapped { ", memory-mapped" } else { "" }
    );
    Ok(Parsed::Loaded(VolumeFile {
        path: path.to_path_buf(),
        format: VolumeFormat::VtkXml,
        encoding,
        channels,
        units: None,
        warnings,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scanner_reads_elements_attributes_and_content() {
        let x = br#"<?xml version="1.0"?><!-- c --><VTKFile type="ImageData"><ImageData Origin='1 2 3'><Piece Extent="0 1 0 1 0 1"><PointData><DataArray Name="a&amp;b" format="ascii"> 1 2 </DataArray></PointData></Piece></ImageData></VTKFile>"#;
        let root = parse_xml(x).unwrap();
        assert_eq!(root.name, "VTKFile");
        let img = root.child("ImageData").unwrap();
        assert_eq!(img.attr("Origin"), Some("1 2 3"));
        let a = &img
            .child("Piece")
            .unwrap()
            .child("PointData")
            .unwrap()
            .children[0];
        assert_eq!(a.attr("Name"), Some("a&b"));
        assert_eq!(&x[a.content.0..a.content.1], b" 1 2 ");
        // Left open at the end (as before AppendedData): closed there.
        assert!(parse_xml(br#"<VTKFile type="ImageData"><ImageData>"#).is_some());
        assert!(parse_xml(b"<a><b></a>").is_none());
        assert!(parse_xml(b"<a x=1>").is_none());
    }

    #[test]
    fn block_plans_must_add_up() {
        let p = Path::new("x.vti");
        assert_eq!(block_plan(p, 3, 10, 5, 25).unwrap(), vec![10, 10, 5]);
        assert_eq!(block_plan(p, 2, 10, 0, 20).unwrap(), vec![10, 10]);
        assert!(block_plan(p, 2, 10, 0, 21).is_err());
        assert!(block_plan(p, u64::MAX, u64::MAX, 1, 21).is_err());
    }
}
