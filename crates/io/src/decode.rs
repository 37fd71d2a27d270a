//! Turning a file's payload bytes into voxel arrays of the exact size its header
//! promised: element types (with byte order and the few conversions formats need),
//! interleaved or planar components, bounded decompression (gzip, zlib, LZ4 blocks),
//! base64 and ASCII numbers.
//!
//! Every decoder writes into an [`ArraySink`] allocated once, after the header was
//! checked, to the size the header gives. A payload that would write past it (a
//! compression bomb, a lying header) is an error the moment the extra byte appears,
//! and one that ends early is an error too; nothing grows with the input.

use mdwt_core::volume::{Voxel, VoxelBuf};
use mdwt_core::{ScalarType, VoxelData};
use std::io::Read;

/// An element type as stored in a file: the SPEC types plus 64-bit integers, which
/// become `float64` (exact up to 2⁵³).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SrcType {
    /// A SPEC type, stored as it is.
    Spec(ScalarType),
    /// `int64`.
    I64,
    /// `uint64`.
    U64,
}

impl SrcType {
    /// Bytes per stored element.
    pub fn size(self) -> usize {
        match self {
            SrcType::Spec(t) => t.size(),
            SrcType::I64 | SrcType::U64 => 8,
        }
    }

    /// The type the values are kept in.
    pub fn out_type(self) -> ScalarType {
        match self {
            SrcType::Spec(t) => t,
            SrcType::I64 | SrcType::U64 => ScalarType::F64,
        }
    }

    /// A name as users know it.
    pub fn name(self) -> &'static str {
        match self {
            SrcType::Spec(t) => t.name(),
            SrcType::I64 => "int64",
            SrcType::U64 => "uint64",
        }
    }

    /// Whether the values can be kept exactly as they are stored (no conversion).
    pub fn is_native(self) -> bool {
        matches!(self, SrcType::Spec(_))
    }
}

/// Byte order of a payload.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Endian {
    /// Least significant byte first.
    Little,
    /// Most significant byte first.
    Big,
}

impl Endian {
    /// This host's order.
    pub fn native() -> Self {
        if cfg!(target_endian = "big") {
            Endian::Big
        } else {
            Endian::Little
        }
    }

    /// Whether values in this order must be swapped on this host.
    pub fn needs_swap(self) -> bool {
        (self == Endian::Big) != cfg!(target_endian = "big")
    }
}

/// How the components of an array are laid out in the payload.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// Component fastest: `c0 c1 c2 c0 c1 c2 …` (VTK vectors, RGB pixels, NRRD with
    /// a leading channel axis).
    Interleaved,
    /// One whole volume after another (4-D NIfTI, NRRD with a trailing channel axis).
    Planar,
}

/// A linear map `v · slope + inter` applied while decoding (NIfTI `scl_slope`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scale {
    /// Multiplier.
    pub slope: f64,
    /// Offset.
    pub inter: f64,
}

/// The decoded values of one element, as `f64`.
fn element_f64(src: SrcType, b: &[u8], swap: bool) -> f64 {
    macro_rules! get {
        ($t:ty, $n:expr) => {{
            let mut a = [0u8; $n];
            a.copy_from_slice(&b[..$n]);
            if swap {
                a.reverse();
            }
            <$t>::from_ne_bytes(a) as f64
        }};
    }
    match src {
        SrcType::Spec(ScalarType::U8) => b[0] as f64,
        SrcType::Spec(ScalarType::I8) => b[0] as i8 as f64,
        SrcType::Spec(ScalarType::U16) => get!(u16, 2),
        SrcType::Spec(ScalarType::I16) => get!(i16, 2),
        SrcType::Spec(ScalarType::U32) => get!(u32, 4),
        SrcType::Spec(ScalarType::I32) => get!(i32, 4),
        SrcType::Spec(ScalarType::F32) => get!(f32, 4),
        SrcType::Spec(ScalarType::F64) => get!(f64, 8),
        SrcType::I64 => get!(i64, 8),
        SrcType::U64 => get!(u64, 8),
    }
}

/// Why a payload could not be decoded into the promised arrays.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DecodeError {
    /// More bytes (or values) than the header promised.
    TooLong {
        /// Bytes (or values) the header promised.
        expected: u64,
    },
    /// Fewer bytes (or values) than promised.
    TooShort {
        /// Bytes (or values) that arrived.
        got: u64,
        /// Bytes (or values) the header promised.
        expected: u64,
    },
    /// A text value that is not a number of the array's type.
    BadNumber(String),
    /// A malformed compressed stream or encoding.
    Corrupt(String),
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DecodeError::TooLong { expected } => write!(
                f,
                "the data holds more than the {expected} bytes the header promises \
                 (a wrong header, or a compression bomb)"
            ),
            DecodeError::TooShort { got, expected } => write!(
                f,
                "the data ends after {got} of the {expected} bytes the header promises \
                 (truncated file?)"
            ),
            DecodeError::BadNumber(s) => write!(f, "`{s}` is not a value of the array's type"),
            DecodeError::Corrupt(s) => f.write_str(s),
        }
    }
}

/// The output of one array, typed.
trait TypedOut: Send {
    fn write(&mut self, index: usize, elem: &[u8]);
    fn write_value(&mut self, index: usize, v: f64) -> bool;
    /// The bytes of `[start, start + n)` outputs when they can be filled directly.
    fn direct(&mut self, start: usize, n: usize) -> &mut [u8];
    fn finish(self: Box<Self>, layout: Layout, comps: usize, per_comp: usize) -> Vec<VoxelData>;
}

struct Outs<T: Voxel> {
    src: SrcType,
    swap: bool,
    scale: Option<Scale>,
    /// One vector per component (interleaved) or one for all (planar).
    vecs: Vec<Vec<T>>,
    comps: usize,
    planar: bool,
}

/// Conversion of a decoded `f64` into the output type; `None` when out of range for
/// integer outputs (text input) — binary input never overflows, by construction.
trait FromF64: Voxel {
    fn from_f64(v: f64) -> Option<Self>;
}
macro_rules! from_f64_int {
    ($($t:ty),*) => {$(
        impl FromF64 for $t {
            fn from_f64(v: f64) -> Option<Self> {
                (v.fract() == 0.0 && v >= <$t>::MIN as f64 && v <= <$t>::MAX as f64)
                    .then_some(v as $t)
            }
        }
    )*};
}
from_f64_int!(u8, i8, u16, i16, u32, i32);
impl FromF64 for f32 {
    fn from_f64(v: f64) -> Option<Self> {
        Some(v as f32)
    }
}
impl FromF64 for f64 {
    fn from_f64(v: f64) -> Option<Self> {
        Some(v)
    }
}

impl<T: Voxel + FromF64> Outs<T> {
    #[inline]
    fn slot(&mut self, index: usize) -> &mut T {
        if self.planar {
            &mut self.vecs[0][index]
        } else {
            &mut self.vecs[index % self.comps][index / self.comps]
        }
    }
}

/// One stored element as the value every decoder keeps: reinterpreted (swapped where
/// `swap`) when it is kept as stored, else decoded, scaled and converted.
#[inline]
fn convert<T: Voxel + FromF64>(src: SrcType, swap: bool, scale: Option<Scale>, elem: &[u8]) -> T {
    if scale.is_none() && src.is_native() {
        // Same type: reinterpret (swapped where needed).
        let mut a = [0u8; 8];
        let n = elem.len();
        a[..n].copy_from_slice(elem);
        if swap {
            a[..n].reverse();
        }
        let mut out = T::ZERO;
        bytes_mut(std::slice::from_mut(&mut out)).copy_from_slice(&a[..n]);
        out
    } else {
        let x = element_f64(src, elem, swap);
        let x = scale.map_or(x, |s| x * s.slope + s.inter);
        // Scaled and widened outputs are float types: always in range.
        T::from_f64(x).unwrap_or(T::ZERO)
    }
}

/// How stored elements become the values kept: what [`ArraySink`] applies to a
/// payload, applied to a part of one (a brick's rows read by offset, see
/// [`rows`](crate::rows)), with the same conversion code, so both give the same bits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Conversion {
    /// The stored element type.
    pub src: SrcType,
    /// The stored byte order.
    pub endian: Endian,
    /// The scaling applied, and the (float) type it is kept in.
    pub scale: Option<(Scale, ScalarType)>,
}

impl Conversion {
    /// The type the values are kept in.
    pub fn out_type(&self) -> ScalarType {
        self.scale.map_or(self.src.out_type(), |(_, t)| t)
    }

    /// Whether the stored bytes are the kept little-endian values as they are.
    pub fn is_identity(&self) -> bool {
        self.scale.is_none()
            && self.src.is_native()
            && !(self.endian == Endian::Big && self.src.size() > 1)
    }

    /// Converts elements of `stored` (whole elements; every `stride`th one from
    /// `first` on) into `out`, as little-endian values of [`Self::out_type`], one per
    /// `out` slot; `stored` must hold at least that many.
    pub fn convert(&self, stored: &[u8], stride: usize, first: usize, out: &mut [u8]) {
        fn run<T: Voxel + FromF64>(
            c: &Conversion,
            stored: &[u8],
            stride: usize,
            first: usize,
            out: &mut [u8],
        ) {
            let swap = c.endian.needs_swap() && c.src.size() > 1;
            let scale = c.scale.map(|(s, _)| s);
            let elems = stored
                .chunks_exact(c.src.size())
                .skip(first)
                .step_by(stride.max(1));
            for (o, e) in out.chunks_exact_mut(std::mem::size_of::<T>()).zip(elems) {
                let mut v: T = convert(c.src, swap, scale, e);
                let b = bytes_mut(std::slice::from_mut(&mut v));
                if cfg!(target_endian = "big") {
                    b.reverse();
                }
                o.copy_from_slice(b);
            }
        }
        match self.out_type() {
            ScalarType::U8 => run::<u8>(self, stored, stride, first, out),
            ScalarType::I8 => run::<i8>(self, stored, stride, first, out),
            ScalarType::U16 => run::<u16>(self, stored, stride, first, out),
            ScalarType::I16 => run::<i16>(self, stored, stride, first, out),
            ScalarType::U32 => run::<u32>(self, stored, stride, first, out),
            ScalarType::I32 => run::<i32>(self, stored, stride, first, out),
            ScalarType::F32 => run::<f32>(self, stored, stride, first, out),
            ScalarType::F64 => run::<f64>(self, stored, stride, first, out),
        }
    }
}

/// The bytes of a typed slice, for filling it from a stream.
fn bytes_mut<T: Voxel>(v: &mut [T]) -> &mut [u8] {
    // SAFETY: `Voxel` types are plain integers and floats: no padding, every bit
    // pattern valid, so their memory may be written as bytes.
    unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr().cast::<u8>(), std::mem::size_of_val(v)) }
}

impl<T: Voxel + FromF64> TypedOut for Outs<T> {
    #[inline]
    fn write(&mut self, index: usize, elem: &[u8]) {
        *self.slot(index) = convert(self.src, self.swap, self.scale, elem);
    }

    fn write_value(&mut self, index: usize, v: f64) -> bool {
        let v = self.scale.map_or(v, |s| v * s.slope + s.inter);
        match T::from_f64(v) {
            Some(x) => {
                *self.slot(index) = x;
                true
            }
            None => false,
        }
    }

    fn direct(&mut self, start: usize, n: usize) -> &mut [u8] {
        bytes_mut(&mut self.vecs[0][start..start + n])
    }

    fn finish(self: Box<Self>, layout: Layout, comps: usize, per_comp: usize) -> Vec<VoxelData> {
        match layout {
            Layout::Interleaved => self
                .vecs
                .into_iter()
                .map(|v| T::wrap(VoxelBuf::from(v)))
                .collect(),
            Layout::Planar => {
                let all = VoxelBuf::from(self.vecs.into_iter().next().unwrap_or_default());
                (0..comps)
                    .filter_map(|c| all.slice(c * per_comp, per_comp).map(T::wrap))
                    .collect()
            }
        }
    }
}

/// Receives one array's payload in order and keeps its values, one output per
/// component, sized once from the header.
pub struct ArraySink {
    src: SrcType,
    layout: Layout,
    comps: usize,
    per_comp: usize,
    /// Elements expected in all.
    total: usize,
    /// Elements written so far.
    done: usize,
    /// Bytes of an element split across two pushes.
    partial: [u8; 8],
    partial_len: usize,
    /// Whether bytes may be copied straight into the output.
    direct: bool,
    out: Box<dyn TypedOut>,
}

impl ArraySink {
    /// A sink for `per_comp` voxels of `comps` components of type `src`, stored in
    /// `endian` order and laid out as `layout`, optionally scaled into `scaled_type`
    /// (a float type). The caller has checked that the total fits in memory.
    pub fn new(
        src: SrcType,
        endian: Endian,
        comps: usize,
        per_comp: usize,
        layout: Layout,
        scale: Option<(Scale, ScalarType)>,
    ) -> Self {
        let swap = endian.needs_swap() && src.size() > 1;
        let out_type = scale.map_or(src.out_type(), |(_, t)| t);
        let total = comps * per_comp;
        let planar = layout == Layout::Planar || comps == 1;
        fn outs<T: Voxel + FromF64>(
            src: SrcType,
            swap: bool,
            scale: Option<Scale>,
            comps: usize,
            per_comp: usize,
            planar: bool,
        ) -> Box<dyn TypedOut> {
            let vecs = if planar {
                vec![vec![T::ZERO; comps * per_comp]]
            } else {
                (0..comps).map(|_| vec![T::ZERO; per_comp]).collect()
            };
            Box::new(Outs {
                src,
                swap,
                scale,
                vecs,
                comps,
                planar,
            })
        }
        let s = scale.map(|(s, _)| s);
        let out = match out_type {
            ScalarType::U8 => outs::<u8>(src, swap, s, comps, per_comp, planar),
            ScalarType::I8 => outs::<i8>(src, swap, s, comps, per_comp, planar),
            ScalarType::U16 => outs::<u16>(src, swap, s, comps, per_comp, planar),
            ScalarType::I16 => outs::<i16>(src, swap, s, comps, per_comp, planar),
            ScalarType::U32 => outs::<u32>(src, swap, s, comps, per_comp, planar),
            ScalarType::I32 => outs::<i32>(src, swap, s, comps, per_comp, planar),
            ScalarType::F32 => outs::<f32>(src, swap, s, comps, per_comp, planar),
            ScalarType::F64 => outs::<f64>(src, swap, s, comps, per_comp, planar),
        };
        Self {
            src,
            layout: if planar { Layout::Planar } else { layout },
            comps,
            per_comp,
            total,
            done: 0,
            partial: [0; 8],
            partial_len: 0,
            direct: planar && !swap && scale.is_none() && src.is_native(),
            out,
        }
    }

    /// Bytes the whole payload must have.
    pub fn expected_bytes(&self) -> u64 {
        self.total as u64 * self.src.size() as u64
    }

    /// Bytes received so far.
    pub fn received_bytes(&self) -> u64 {
        self.done as u64 * self.src.size() as u64 + self.partial_len as u64
    }

    /// Whether every value has arrived.
    pub fn is_full(&self) -> bool {
        self.done == self.total
    }

    /// Takes the next payload bytes.
    pub fn push(&mut self, mut bytes: &[u8]) -> Result<(), DecodeError> {
        let size = self.src.size();
        let too_long = DecodeError::TooLong {
            expected: self.expected_bytes(),
        };
        if self.partial_len > 0 {
            let n = (size - self.partial_len).min(bytes.len());
            self.partial[self.partial_len..self.partial_len + n].copy_from_slice(&bytes[..n]);
            self.partial_len += n;
            bytes = &bytes[n..];
            if self.partial_len < size {
                return Ok(());
            }
            if self.done == self.total {
                return Err(too_long);
            }
            let elem = self.partial;
            self.out.write(self.done, &elem[..size]);
            self.done += 1;
            self.partial_len = 0;
        }
        let whole = bytes.len() / size;
        if whole > self.total - self.done {
            return Err(too_long);
        }
        if self.direct {
            self.out
                .direct(self.done, whole)
                .copy_from_slice(&bytes[..whole * size]);
        } else {
            for (i, elem) in bytes[..whole * size].chunks_exact(size).enumerate() {
                self.out.write(self.done + i, elem);
            }
        }
        self.done += whole;
        let rest = &bytes[whole * size..];
        if !rest.is_empty() {
            if self.done == self.total {
                return Err(too_long);
            }
            self.partial[..rest.len()].copy_from_slice(rest);
            self.partial_len = rest.len();
        }
        Ok(())
    }

    /// Takes the next value written as text (ASCII encodings).
    pub fn push_text(&mut self, word: &str) -> Result<(), DecodeError> {
        if self.done == self.total {
            return Err(DecodeError::TooLong {
                expected: self.total as u64,
            });
        }
        let v = parse_number(word).ok_or_else(|| DecodeError::BadNumber(word.to_string()))?;
        if !self.out.write_value(self.done, v) {
            return Err(DecodeError::BadNumber(word.to_string()));
        }
        self.done += 1;
        Ok(())
    }

    /// Reads `reader` to its end into the sink, in bounded chunks: more bytes than
    /// promised fail at once, fewer fail at the end.
    pub fn read_all(&mut self, reader: &mut impl Read) -> Result<(), DecodeError> {
        let mut chunk = vec![0u8; 1 << 16];
        loop {
            let n = match reader.read(&mut chunk) {
                Ok(0) => break,
                Ok(n) => n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(DecodeError::Corrupt(e.to_string())),
            };
            self.push(&chunk[..n])?;
        }
        Ok(())
    }

    /// Reads exactly the rest of the promised bytes from `reader` (which may go on
    /// beyond them), in bounded chunks.
    pub fn read_exact_from(&mut self, reader: &mut impl Read) -> Result<(), DecodeError> {
        let mut chunk = vec![0u8; 1 << 16];
        loop {
            let left = self.expected_bytes() - self.received_bytes();
            if left == 0 {
                return Ok(());
            }
            let want = (left as usize).min(chunk.len());
            let n = match reader.read(&mut chunk[..want]) {
                Ok(0) => return self.check_full(),
                Ok(n) => n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(DecodeError::Corrupt(e.to_string())),
            };
            self.push(&chunk[..n])?;
        }
    }

    /// An error unless every value has arrived.
    pub fn check_full(&self) -> Result<(), DecodeError> {
        if self.is_full() && self.partial_len == 0 {
            Ok(())
        } else {
            Err(DecodeError::TooShort {
                got: self.received_bytes(),
                expected: self.expected_bytes(),
            })
        }
    }

    /// The arrays, one per component, once every value has arrived.
    pub fn finish(self) -> Result<Vec<VoxelData>, DecodeError> {
        self.check_full()?;
        Ok(self.out.finish(self.layout, self.comps, self.per_comp))
    }
}

/// A number as formats write them in text: integers, decimals, exponents, `nan`,
/// `inf` (any case).
fn parse_number(word: &str) -> Option<f64> {
    if let Ok(i) = word.parse::<i64>() {
        return Some(i as f64);
    }
    word.parse::<f64>().ok()
}

/// Values in a text payload, separated by whitespace (and commas, which some writers
/// put between them).
pub fn push_text_values(sink: &mut ArraySink, text: &[u8]) -> Result<(), DecodeError> {
    for word in text
        .split(|b| b.is_ascii_whitespace() || *b == b',')
        .filter(|w| !w.is_empty())
    {
        let word = std::str::from_utf8(word)
            .map_err(|_| DecodeError::BadNumber(String::from_utf8_lossy(word).into_owned()))?;
        sink.push_text(word)?;
    }
    Ok(())
}

/// A gzip (one or more members) or zlib stream, decompressed into `sink`; more output
/// than the sink holds fails as soon as it appears.
pub fn inflate_into(
    compressed: impl Read,
    format: Compression,
    sink: &mut ArraySink,
) -> Result<(), DecodeError> {
    let corrupt = |e: DecodeError| match e {
        DecodeError::Corrupt(m) => DecodeError::Corrupt(format!("{} data: {m}", format.name())),
        e => e,
    };
    match format {
        Compression::Gzip => sink.read_all(&mut flate2::read::MultiGzDecoder::new(compressed)),
        Compression::Zlib => sink.read_all(&mut flate2::read::ZlibDecoder::new(compressed)),
    }
    .map_err(corrupt)
}

/// A deflate-based stream format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compression {
    /// gzip (RFC 1952), members concatenated.
    Gzip,
    /// zlib (RFC 1950).
    Zlib,
}

impl Compression {
    fn name(self) -> &'static str {
        match self {
            Compression::Gzip => "gzip",
            Compression::Zlib => "zlib",
        }
    }
}

/// Decodes base64 text group by group (four characters to at most three bytes),
/// skipping whitespace. A group with `=` padding ends one encoded stream and the next
/// group may start another, as VTK writes a header and its data as two streams.
pub struct Base64<'a> {
    text: &'a [u8],
    pos: usize,
    pending: [u8; 3],
    pending_start: usize,
    pending_len: usize,
}

fn b64_value(c: u8) -> Option<u8> {
    Some(match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => return None,
    })
}

impl<'a> Base64<'a> {
    /// A decoder over `text`.
    pub fn new(text: &'a [u8]) -> Self {
        Self {
            text,
            pos: 0,
            pending: [0; 3],
            pending_start: 0,
            pending_len: 0,
        }
    }

    /// Characters consumed so far.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Upper bound on the bytes left.
    pub fn max_remaining(&self) -> u64 {
        (self.text.len() - self.pos) as u64 / 4 * 3 + self.pending_len as u64
    }

    /// Decodes the next group into `pending`; false at the end of the text.
    fn next_group(&mut self) -> Result<bool, DecodeError> {
        let mut group = [0u8; 4];
        let mut n = 0;
        while n < 4 {
            let Some(&c) = self.text.get(self.pos) else {
                if n == 0 {
                    return Ok(false);
                }
                return Err(DecodeError::Corrupt(
                    "base64 text ends inside a group".into(),
                ));
            };
            self.pos += 1;
            if c.is_ascii_whitespace() {
                continue;
            }
            group[n] = c;
            n += 1;
        }
        let pad = group.iter().rev().take_while(|&&c| c == b'=').count();
        if pad > 2 {
            return Err(DecodeError::Corrupt("bad base64 padding".into()));
        }
        let mut bits = 0u32;
        for &c in &group[..4 - pad] {
            let v = b64_value(c).ok_or_else(|| {
                DecodeError::Corrupt(format!("`{}` is not a base64 character", c as char))
            })?;
            bits = bits << 6 | v as u32;
        }
        bits <<= 6 * pad as u32;
        let b = bits.to_be_bytes();
        self.pending = [b[1], b[2], b[3]];
        self.pending_start = 0;
        self.pending_len = 3 - pad;
        Ok(true)
    }

    /// The next `n` decoded bytes into `out` (which it clears first).
    pub fn take(&mut self, n: usize, out: &mut Vec<u8>) -> Result<(), DecodeError> {
        out.clear();
        if n as u64 > self.max_remaining() {
            return Err(DecodeError::TooShort {
                got: self.max_remaining(),
                expected: n as u64,
            });
        }
        out.reserve(n);
        while out.len() < n {
            if self.pending_len == 0 && !self.next_group()? {
                return Err(DecodeError::TooShort {
                    got: out.len() as u64,
                    expected: n as u64,
                });
            }
            let k = self.pending_len.min(n - out.len());
            out.extend_from_slice(&self.pending[self.pending_start..self.pending_start + k]);
            self.pending_start += k;
            self.pending_len -= k;
        }
        Ok(())
    }

    /// The next `n` decoded bytes, fed to `sink` in bounded chunks.
    pub fn feed(&mut self, n: u64, sink: &mut ArraySink) -> Result<(), DecodeError> {
        let mut left = n;
        let mut chunk = Vec::new();
        while left > 0 {
            let k = left.min(1 << 16) as usize;
            self.take(k, &mut chunk)?;
            sink.push(&chunk)?;
            left -= k as u64;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sink(src: SrcType, e: Endian, comps: usize, n: usize, l: Layout) -> ArraySink {
        ArraySink::new(src, e, comps, n, l, None)
    }

    #[test]
    fn interleaved_components_split_and_swap_across_pushes() {
        let mut s = sink(
            SrcType::Spec(ScalarType::U16),
            Endian::Big,
            2,
            3,
            Layout::Interleaved,
        );
        let bytes: Vec<u8> = (0u16..6)
            .flat_map(|v| (v * 257 + 1).to_be_bytes())
            .collect();
        // Split inside an element.
        s.push(&bytes[..3]).unwrap();
        s.push(&bytes[3..]).unwrap();
        let out = s.finish().unwrap();
        assert_eq!(out[0], VoxelData::from(vec![1u16, 515, 1029]));
        assert_eq!(out[1], VoxelData::from(vec![258u16, 772, 1286]));
    }

    #[test]
    fn planar_arrays_share_one_buffer() {
        let mut s = sink(
            SrcType::Spec(ScalarType::F32),
            Endian::Little,
            2,
            2,
            Layout::Planar,
        );
        let bytes: Vec<u8> = [1.0f32, 2.0, 3.0, 4.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        s.push(&bytes).unwrap();
        let out = s.finish().unwrap();
        assert_eq!(out[1], VoxelData::from(vec![3.0f32, 4.0]));
        match &out[0] {
            VoxelData::F32(b) => assert!(b.is_shared()),
            _ => unreachable!(),
        }
    }

    #[test]
    fn too_long_and_too_short_payloads_are_errors() {
        let mut s = sink(
            SrcType::Spec(ScalarType::U8),
            Endian::Little,
            1,
            4,
            Layout::Planar,
        );
        assert!(matches!(s.push(&[0; 5]), Err(DecodeError::TooLong { .. })));
        let mut s = sink(
            SrcType::Spec(ScalarType::U16),
            Endian::Little,
            1,
            2,
            Layout::Planar,
        );
        s.push(&[1, 2, 3]).unwrap();
        assert_eq!(
            s.finish().unwrap_err(),
            DecodeError::TooShort {
                got: 3,
                expected: 4
            }
        );
    }

    #[test]
    fn int64_becomes_float64_and_scaling_applies() {
        let mut s = sink(SrcType::I64, Endian::Little, 1, 2, Layout::Planar);
        s.push(&(-5i64).to_le_bytes()).unwrap();
        s.push(&(1i64 << 40).to_le_bytes()).unwrap();
        assert_eq!(
            s.finish().unwrap()[0],
            VoxelData::from(vec![-5.0f64, (1u64 << 40) as f64])
        );
        let scale = Scale {
            slope: 0.5,
            inter: 10.0,
        };
        let mut s = ArraySink::new(
            SrcType::Spec(ScalarType::I16),
            Endian::Big,
            1,
            2,
            Layout::Planar,
            Some((scale, ScalarType::F32)),
        );
        s.push(&[0, 4, 0xff, 0xfe]).unwrap();
        assert_eq!(s.finish().unwrap()[0], VoxelData::from(vec![12.0f32, 9.0]));
    }

    #[test]
    fn text_values_are_checked_against_the_type() {
        let mut s = sink(
            SrcType::Spec(ScalarType::U8),
            Endian::Little,
            1,
            3,
            Layout::Planar,
        );
        push_text_values(&mut s, b" 1\n2, 255 ").unwrap();
        assert_eq!(s.finish().unwrap()[0], VoxelData::from(vec![1u8, 2, 255]));
        let mut s = sink(
            SrcType::Spec(ScalarType::U8),
            Endian::Little,
            1,
            3,
            Layout::Planar,
        );
        assert!(push_text_values(&mut s, b"1 256 3").is_err());
        let mut s = sink(
            SrcType::Spec(ScalarType::F32),
            Endian::Little,
            1,
            3,
            Layout::Planar,
        );
        push_text_values(&mut s, b"1.5e2 nan -inf").unwrap();
        let v = s.finish().unwrap();
        assert_eq!(v[0].get(0), 150.0);
        assert!(v[0].get(1).is_nan() && v[0].get(2) == f64::NEG_INFINITY);
        let mut s = sink(
            SrcType::Spec(ScalarType::F32),
            Endian::Little,
            1,
            1,
            Layout::Planar,
        );
        assert!(matches!(
            push_text_values(&mut s, b"1 2"),
            Err(DecodeError::TooLong { .. })
        ));
    }

    #[test]
    fn base64_streams_decode_joined_or_separate() {
        // "Man" = TWFu, "Ma" = TWE=, "M" = TQ==
        let mut b = Base64::new(b"TWE=\n  TWFu TQ==");
        let mut out = Vec::new();
        b.take(3, &mut out).unwrap();
        assert_eq!(out, b"MaM");
        b.take(3, &mut out).unwrap();
        assert_eq!(out, b"anM");
        assert!(b.take(1, &mut out).is_err());
        assert!(Base64::new(b"TW!u").take(1, &mut out).is_err());
        assert!(Base64::new(b"TWF").take(1, &mut out).is_err());
    }

    #[test]
    fn inflation_stops_at_the_promised_size() {
        use std::io::Write;
        let data = vec![7u8; 100_000];
        let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
        z.write_all(&data).unwrap();
        let z = z.finish().unwrap();
        // A 1000-byte promise against 100 kB of output: an error, not an allocation.
        let mut s = sink(
            SrcType::Spec(ScalarType::U8),
            Endian::Little,
            1,
            1000,
            Layout::Planar,
        );
        assert!(matches!(
            inflate_into(&z[..], Compression::Zlib, &mut s),
            Err(DecodeError::TooLong { .. })
        ));
        let mut s = sink(
            SrcType::Spec(ScalarType::U8),
            Endian::Little,
            1,
            100_000,
            Layout::Planar,
        );
        inflate_into(&z[..], Compression::Zlib, &mut s).unwrap();
        assert_eq!(s.finish().unwrap()[0], VoxelData::from(data));
        let mut s = sink(
            SrcType::Spec(ScalarType::U8),
            Endian::Little,
            1,
            10,
            Layout::Planar,
        );
        assert!(inflate_into(&b"garbage!"[..], Compression::Zlib, &mut s).is_err());
    }
}
