//! Bounded inflation of a `miCOMPRESSED` element.
//!
//! The element is inflated step by step while its headers are read as soon as their bytes arrive, and every size
//! they declare is checked before the bytes it covers are inflated: the matrix's byte count against the per-element
//! and per-file budgets, a nested matrix's against the matrix holding it, each numeric or char array's dimensions
//! against `max_samples` (the record limit) and its data length against its dimensions. A bomb, a small stream
//! declaring a huge array, is refused after inflating its first few dozen bytes; what is inflated is what the
//! validated headers say the element holds, and [`super::parse_matrix`] then reads it as an uncompressed element.

use std::io::Read;

use super::{read_u32, Ctx, Endian, MatClass, FLAG_COMPLEX, MI_INT32, MI_INT8, MI_MATRIX, MI_UINT32, MI_UINT8};
use crate::formats::FormatError;

/// Most bytes a dimensions element may declare (64 dimensions) and a name element (MATLAB names have at most 63
/// characters; class names of objects are longer, but not 4 KiB).
const MAX_DIMS_BYTES: usize = 64 * 4;
const MAX_NAME_BYTES: usize = 4096;
/// Most bytes of a function handle or opaque object nested in a container: their layout is not read, so they are
/// inflated without a check of their own, and only this far.
const MAX_OPAQUE_BYTES: usize = 1 << 20;
/// Inflate in steps of at most this many bytes, so that a refused size never costs more than one step.
const STEP_BYTES: usize = 1 << 16;

/// What a compressed element holds, inflated as far as it needs to be.
pub(super) enum Inflated {
    /// A matrix, all of it.
    Matrix(Vec<u8>),
    /// A function handle or an opaque object at the top level: not inflated past its flags, since nothing in it can
    /// be a signal and its layout is not read.
    Opaque(MatClass),
}

/// A data element tag read from the inflating stream: its type, byte count, and where its data and the next element
/// start.
struct Tag {
    mi_type: u32,
    count: usize,
    data: usize,
    next: usize,
}

/// The flags, dimensions and name at the start of a matrix's body.
struct Header {
    class: MatClass,
    complex: bool,
    numel: usize,
    name: String,
    /// Where the class's own data elements start.
    rest: usize,
}

pub(super) struct Inflater<'c, 'a, 'd> {
    ctx: &'c Ctx<'a>,
    decoder: flate2::read::ZlibDecoder<&'d [u8]>,
    out: Vec<u8>,
    endian: Endian,
    /// Where the compressed element sits in the file, for errors.
    offset: u64,
    /// Most bytes this element may inflate to.
    cap: usize,
}

impl<'c, 'a, 'd> Inflater<'c, 'a, 'd> {
    pub fn new(ctx: &'c Ctx<'a>, data: &'d [u8], endian: Endian, offset: u64, cap: usize) -> Self {
        Self { ctx, decoder: flate2::read::ZlibDecoder::new(data), out: Vec::new(), endian, offset, cap }
    }

    /// Inflate the matrix the element holds (and nothing after it).
    pub fn run(mut self) -> Result<Inflated, FormatError> {
        let tag = self.matrix_tag(0, None)?;
        let end = tag.data + tag.count;
        if tag.count > 0 {
            if let Some(class) = self.top_level_opaque(tag.data)? {
                return Ok(Inflated::Opaque(class));
            }
            self.body(tag.data, end, 1)?;
        }
        self.ensure(end, "a matrix")?;
        Ok(Inflated::Matrix(self.out))
    }

    /// Inflate until at least `end` bytes are out.
    fn ensure(&mut self, end: usize, what: &str) -> Result<(), FormatError> {
        if end > self.cap {
            return Err(self.ctx.inflation_limit(end as u64, self.cap));
        }
        let more = end.saturating_sub(self.out.len());
        if more >= self.out.len() {
            // An array's data, its length checked: room for exactly it, not a doubling of the buffer.
            self.out.reserve_exact(more);
        } else {
            // Headers and small arrays: the usual amortised growth, so that many small arrays inflate in linear time.
            self.out.reserve(more);
        }
        while self.out.len() < end {
            let start = self.out.len();
            self.out.resize(start + (end - start).min(STEP_BYTES), 0);
            let got = self
                .decoder
                .read(&mut self.out[start..])
                .map_err(|e| self.corrupt(format!("compressed element does not inflate: {e}")))?;
            self.out.truncate(start + got);
            if got == 0 {
                return Err(self.ctx.truncated(self.offset, format!("{what} in a compressed element"), end, start));
            }
        }
        Ok(())
    }

    fn corrupt(&self, reason: impl Into<String>) -> FormatError {
        self.ctx.corrupt(self.offset, reason)
    }

    /// An element's data must end within `end`, the end of the matrix holding it.
    fn within(&self, tag: &Tag, end: usize, what: &str) -> Result<(), FormatError> {
        if tag.data.saturating_add(tag.count) > end {
            return Err(self.ctx.truncated(self.offset, what, tag.count, end.saturating_sub(tag.data)));
        }
        Ok(())
    }

    fn word(&self, at: usize) -> u32 {
        read_u32(&self.out[at..at + 4], self.endian)
    }

    /// The tag at `pos`, with its data inflated when it declares at most `inflate_up_to` bytes.
    fn tag(&mut self, pos: usize, inflate_up_to: usize) -> Result<Tag, FormatError> {
        self.ensure(pos + 8, "a data element tag")?;
        let first = self.word(pos);
        let small_count = (first >> 16) as usize;
        let tag = if small_count == 0 {
            let count = self.word(pos + 4) as usize;
            Tag { mi_type: first, count, data: pos + 8, next: pos + 8 + count.div_ceil(8) * 8 }
        } else if small_count <= 4 {
            Tag { mi_type: first & 0xffff, count: small_count, data: pos + 4, next: pos + 8 }
        } else {
            return Err(self.corrupt(format!("small data element declares {small_count} bytes, at most 4")));
        };
        if tag.count <= inflate_up_to {
            self.ensure(tag.data + tag.count, "a data element")?;
        }
        Ok(tag)
    }

    /// A matrix tag, its end checked against the budget and the end of the matrix holding it.
    fn matrix_tag(&mut self, pos: usize, parent_end: Option<usize>) -> Result<Tag, FormatError> {
        let tag = self.tag(pos, 0)?;
        if tag.mi_type != MI_MATRIX {
            return Err(self.corrupt(format!("element of type {}, expected a matrix (14)", tag.mi_type)));
        }
        let end = tag.data.saturating_add(tag.count);
        if let Some(parent_end) = parent_end.filter(|&p| end > p) {
            let available = parent_end.saturating_sub(tag.data);
            return Err(self.ctx.truncated(self.offset, "a nested matrix", tag.count, available));
        }
        if end > self.cap {
            return Err(self.ctx.inflation_limit(end as u64, self.cap));
        }
        Ok(tag)
    }

    /// The class of a matrix whose body starts at `start`, when it is a function handle or opaque object.
    fn top_level_opaque(&mut self, start: usize) -> Result<Option<MatClass>, FormatError> {
        let class = self.flags(start)?.0;
        Ok((!class.has_dimensions()).then_some(class))
    }

    /// The class and the complex flag of the array flags element at `pos`, and where the next element starts.
    fn flags(&mut self, pos: usize) -> Result<(MatClass, bool, usize), FormatError> {
        let flags = self.tag(pos, 8)?;
        if flags.mi_type != MI_UINT32 || !(4..=8).contains(&flags.count) {
            return Err(self.corrupt("array flags are not a uint32 element"));
        }
        let word = self.word(flags.data);
        let class = MatClass::from_code(word & 0xff)
            .ok_or_else(|| self.corrupt(format!("unknown array class {}", word & 0xff)))?;
        Ok((class, word & FLAG_COMPLEX != 0, flags.next))
    }

    /// Flags, dimensions and name; `None` for a function handle or opaque object.
    fn header(&mut self, start: usize) -> Result<Option<Header>, FormatError> {
        let (class, complex, next) = self.flags(start)?;
        if !class.has_dimensions() {
            return Ok(None);
        }
        let dims = self.tag(next, MAX_DIMS_BYTES)?;
        if dims.mi_type != MI_INT32 || dims.count % 4 != 0 || !(8..=MAX_DIMS_BYTES).contains(&dims.count) {
            return Err(self.corrupt("dimensions are not an int32 element of 2 to 64 values"));
        }
        let numel = (0..dims.count / 4)
            .map(|i| self.word(dims.data + 4 * i) as i32)
            .try_fold(1usize, |acc, d| usize::try_from(d).ok().and_then(|d| acc.checked_mul(d)))
            .ok_or_else(|| self.corrupt("dimensions are negative or overflow"))?;
        let name = self.tag(dims.next, MAX_NAME_BYTES)?;
        if !matches!(name.mi_type, MI_INT8 | MI_UINT8) || name.count > MAX_NAME_BYTES {
            return Err(self.corrupt("array name is not an int8 element of at most 4 KiB"));
        }
        let raw = &self.out[name.data..name.data + name.count];
        let name_text = String::from_utf8_lossy(raw).trim_end_matches('\0').to_string();
        Ok(Some(Header { class, complex, numel, name: name_text, rest: name.next }))
    }

    /// Walk the body of a matrix (`start..end`) at `depth`, inflating what its headers allow.
    fn body(&mut self, start: usize, end: usize, depth: usize) -> Result<(), FormatError> {
        let limits = self.ctx.limits;
        if depth > limits.max_depth {
            return Err(self.ctx.limit("nesting depth of structs and cells", depth as u64, limits.max_depth as u64));
        }
        let Some(header) = self.header(start)? else {
            if end - start > MAX_OPAQUE_BYTES {
                return Err(self.ctx.limit(
                    "bytes of a function handle or opaque object",
                    (end - start) as u64,
                    MAX_OPAQUE_BYTES as u64,
                ));
            }
            return self.ensure(end, "a function handle or opaque object");
        };
        match header.class {
            MatClass::Cell => self.children(header.rest, end, header.numel, depth),
            MatClass::Struct => self.fields(header.rest, end, header.numel, depth),
            MatClass::Object => {
                let class_name = self.tag(header.rest, MAX_NAME_BYTES)?;
                if class_name.count > MAX_NAME_BYTES {
                    return Err(self.corrupt("object class name is longer than 4 KiB"));
                }
                self.fields(class_name.next, end, header.numel, depth)
            }
            MatClass::Char => self.values(header.rest, end, &header, 4),
            MatClass::Sparse => self.ensure(end, "a sparse array"),
            _ => self.values(header.rest, end, &header, 8),
        }
    }

    /// The data elements of a numeric or char array of values of at most `size` bytes each (real and imaginary
    /// parts for a complex one): refused before inflating when the limits or the dimensions do not allow their length.
    fn values(&mut self, mut pos: usize, end: usize, header: &Header, size: usize) -> Result<(), FormatError> {
        let (array, numel) = (header.name.as_str(), header.numel);
        self.ctx.check_values(array, numel, self.offset)?;
        for _ in 0..if header.complex { 2 } else { 1 } {
            let data = self.tag(pos, 0)?;
            if data.count > numel * size {
                return Err(
                    self.corrupt(format!("array '{array}' of {numel} values declares {} bytes of data", data.count))
                );
            }
            self.within(&data, end, "array data")?;
            self.ensure(data.data + data.count, "array data")?;
            pos = data.next;
        }
        Ok(())
    }

    /// `numel` nested matrices (cells, or struct fields), each at least a tag long and each within `end`.
    fn children(&mut self, mut pos: usize, end: usize, numel: usize, depth: usize) -> Result<(), FormatError> {
        let room = end.saturating_sub(pos);
        if numel > room / 8 {
            return Err(self.ctx.truncated(
                self.offset,
                format!("{numel} nested arrays"),
                numel.saturating_mul(8),
                room,
            ));
        }
        for _ in 0..numel {
            let tag = self.matrix_tag(pos, Some(end))?;
            if tag.count > 0 {
                self.body(tag.data, tag.data + tag.count, depth + 1)?;
            }
            pos = tag.next;
        }
        Ok(())
    }

    /// A struct's (or object's) field names, then its `numel` elements' fields.
    fn fields(&mut self, pos: usize, end: usize, numel: usize, depth: usize) -> Result<(), FormatError> {
        let length = self.tag(pos, 4)?;
        if length.mi_type != MI_INT32 || length.count != 4 {
            return Err(self.corrupt("struct field name length is not one int32"));
        }
        let name_len = self.word(length.data) as usize;
        let names = self.tag(length.next, 0)?;
        if !matches!(names.mi_type, MI_INT8 | MI_UINT8) {
            return Err(self.corrupt("struct field names are not an int8 element"));
        }
        self.within(&names, end, "struct field names")?;
        let fields = names.count.checked_div(name_len).unwrap_or(0);
        self.children(names.next, end, numel.saturating_mul(fields), depth)
    }
}
