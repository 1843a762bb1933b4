//! MATLAB level 5 MAT-file parser (the format of MATLAB v5 to v7, and of `scipy.io.savemat`).
//!
//! A file is a 128-byte header (116 bytes of text, 8 of subsystem offset, a version and the endian indicator `IM`
//! for little endian, `MI` for big endian) followed by data elements. Each element is an 8-byte tag (type, byte
//! count) and its data padded to 8 bytes, or the 8-byte "small" form whose upper 16 tag bits hold a count of at most
//! 4 bytes. `miCOMPRESSED` elements hold a zlib stream inflating to one element and are not padded.
//!
//! Numeric data is kept as raw bytes in its storage type (MATLAB stores e.g. integral doubles as `miUINT8`) and only
//! converted to `f64` for the channel asked for, so a file with many channels costs no more than its own size.
//! Every declared size is checked against the bytes present and the [`ReadLimits`] before anything is allocated.

mod inflate;

use inflate::{Inflated, Inflater};

use super::{FormatError, ReadLimits};

const HEADER_LEN: usize = 128;
const HEADER_TEXT_LEN: usize = 116;

// Data element types (storage types).
const MI_INT8: u32 = 1;
const MI_UINT8: u32 = 2;
const MI_INT16: u32 = 3;
const MI_UINT16: u32 = 4;
const MI_INT32: u32 = 5;
const MI_UINT32: u32 = 6;
const MI_SINGLE: u32 = 7;
const MI_DOUBLE: u32 = 9;
const MI_INT64: u32 = 12;
const MI_UINT64: u32 = 13;
const MI_MATRIX: u32 = 14;
const MI_COMPRESSED: u32 = 15;
const MI_UTF8: u32 = 16;
const MI_UTF16: u32 = 17;
const MI_UTF32: u32 = 18;

const FLAG_COMPLEX: u32 = 0x0800;
const FLAG_LOGICAL: u32 = 0x0200;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endian {
    Little,
    Big,
}

/// MATLAB array classes (`mxCLASS`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MatClass {
    Cell,
    Struct,
    Object,
    Char,
    Sparse,
    Double,
    Single,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Function,
    Opaque,
}

impl MatClass {
    fn from_code(code: u32) -> Option<Self> {
        Some(match code {
            1 => MatClass::Cell,
            2 => MatClass::Struct,
            3 => MatClass::Object,
            4 => MatClass::Char,
            5 => MatClass::Sparse,
            6 => MatClass::Double,
            7 => MatClass::Single,
            8 => MatClass::Int8,
            9 => MatClass::UInt8,
            10 => MatClass::Int16,
            11 => MatClass::UInt16,
            12 => MatClass::Int32,
            13 => MatClass::UInt32,
            14 => MatClass::Int64,
            15 => MatClass::UInt64,
            16 => MatClass::Function,
            17 => MatClass::Opaque,
            _ => return None,
        })
    }

    /// Every class but function handles and opaque objects has a dimensions element after its flags.
    fn has_dimensions(self) -> bool {
        !matches!(self, MatClass::Function | MatClass::Opaque)
    }

    pub fn as_str(self) -> &'static str {
        match self {
            MatClass::Cell => "cell",
            MatClass::Struct => "struct",
            MatClass::Object => "object",
            MatClass::Char => "char",
            MatClass::Sparse => "sparse",
            MatClass::Double => "double",
            MatClass::Single => "single",
            MatClass::Int8 => "int8",
            MatClass::UInt8 => "uint8",
            MatClass::Int16 => "int16",
            MatClass::UInt16 => "uint16",
            MatClass::Int32 => "int32",
            MatClass::UInt32 => "uint32",
            MatClass::Int64 => "int64",
            MatClass::UInt64 => "uint64",
            MatClass::Function => "function handle",
            MatClass::Opaque => "opaque (MATLAB object)",
        }
    }
}

/// A numeric (or logical) array, its data still in the file's storage type.
#[derive(Debug, Clone, PartialEq)]
pub struct MatNumeric {
    pub class: MatClass,
    pub dims: Vec<usize>,
    pub logical: bool,
    pub complex: bool,
    storage: u32,
    endian: Endian,
    real: Vec<u8>,
}

impl MatNumeric {
    pub fn len(&self) -> usize {
        self.real.len() / storage_size(self.storage).unwrap_or(1)
    }

    pub fn is_empty(&self) -> bool {
        self.real.is_empty()
    }

    /// The real part in column-major order as `f64` (64-bit integers above 2^53 round to the nearest double).
    pub fn to_f64(&self) -> Vec<f64> {
        decode_numbers(self.storage, self.endian, &self.real)
    }

    /// The value of a 1 x 1 array.
    pub fn scalar(&self) -> Option<f64> {
        (self.len() == 1).then(|| self.to_f64()[0])
    }
}

/// One MATLAB value. Struct elements are in column-major order, each with one value per field name.
#[derive(Debug, Clone, PartialEq)]
pub enum MatValue {
    Numeric(MatNumeric),
    Char {
        dims: Vec<usize>,
        text: String,
    },
    Cell {
        dims: Vec<usize>,
        cells: Vec<MatValue>,
    },
    Struct {
        dims: Vec<usize>,
        field_names: Vec<String>,
        elements: Vec<Vec<MatValue>>,
    },
    /// Sparse matrices, objects, function handles: parsed past, refused when asked for.
    Unsupported {
        class: MatClass,
    },
}

impl MatValue {
    /// The field `name` of a 1 x 1 struct.
    pub fn field(&self, name: &str) -> Option<&MatValue> {
        match self {
            MatValue::Struct { field_names, elements, .. } if elements.len() == 1 => {
                field_names.iter().position(|f| f == name).map(|i| &elements[0][i])
            }
            _ => None,
        }
    }

    pub fn as_text(&self) -> Option<&str> {
        match self {
            MatValue::Char { text, .. } => Some(text),
            _ => None,
        }
    }

    pub fn class_name(&self) -> &'static str {
        match self {
            MatValue::Numeric(n) if n.logical => "logical",
            MatValue::Numeric(n) => n.class.as_str(),
            MatValue::Char { .. } => "char",
            MatValue::Cell { .. } => "cell",
            MatValue::Struct { .. } => "struct",
            MatValue::Unsupported { class } => class.as_str(),
        }
    }
}

/// A parsed MAT-file.
#[derive(Debug, Clone, PartialEq)]
pub struct MatFile {
    /// The descriptive text of the header, trailing spaces and NULs removed.
    pub header_text: String,
    pub endian: Endian,
    /// Top-level variables in file order.
    pub variables: Vec<(String, MatValue)>,
}

impl MatFile {
    pub fn variable(&self, name: &str) -> Option<&MatValue> {
        self.variables.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }
}

/// Parse a whole level 5 MAT-file held in memory; `file` names it in errors.
pub fn parse_mat(file: &str, bytes: &[u8], limits: &ReadLimits) -> Result<MatFile, FormatError> {
    let mut ctx = Ctx { file, limits, inflated_total: 0, nodes: 0 };
    let (header_text, endian) = parse_file_header(&ctx, bytes)?;
    let mut reader = Reader { buf: bytes, pos: HEADER_LEN, endian, base: 0, inflated: false };
    let mut variables = Vec::new();
    while reader.pos < bytes.len() {
        let element = reader.element(&ctx)?;
        let variable = match element.mi_type {
            MI_MATRIX => parse_matrix(&mut ctx, endian, element.data, element.offset, false, 1)?,
            MI_COMPRESSED => parse_compressed(&mut ctx, endian, &element)?,
            other => {
                return Err(
                    ctx.corrupt(element.offset, format!("top-level element of type {other}, expected 14 or 15"))
                );
            }
        };
        variables.push(variable);
    }
    Ok(MatFile { header_text, endian, variables })
}

/// The 128-byte header: its text, and the byte order of everything after it.
fn parse_file_header(ctx: &Ctx<'_>, bytes: &[u8]) -> Result<(String, Endian), FormatError> {
    if bytes.len() < HEADER_LEN {
        return Err(ctx.truncated(0, "the 128-byte MAT-file header", HEADER_LEN, bytes.len()));
    }
    let header_text = String::from_utf8_lossy(&bytes[..HEADER_TEXT_LEN]).trim_end_matches([' ', '\0']).to_string();
    if header_text.starts_with("MATLAB 7.3") {
        return Err(FormatError::Unsupported {
            file: ctx.file.to_string(),
            what: "MAT-file v7.3 (HDF5); save with -v7 or -v6 instead".into(),
        });
    }
    if !header_text.starts_with("MATLAB 5.0 MAT-file") {
        return Err(ctx.corrupt(0, "header does not start with 'MATLAB 5.0 MAT-file'"));
    }
    let endian = match &bytes[126..128] {
        b"IM" => Endian::Little,
        b"MI" => Endian::Big,
        other => {
            return Err(ctx.corrupt(126, format!("endian indicator is {other:?}, expected 'IM' or 'MI'")));
        }
    };
    let version = read_u16(&bytes[124..126], endian);
    if version != 0x0100 {
        return Err(ctx.corrupt(124, format!("version is {version:#06x}, expected 0x0100")));
    }
    Ok((header_text, endian))
}

/// A `miCOMPRESSED` element: inflated no further than its headers, checked against the limits as they arrive, say
/// it holds (see [`Inflater`]), then parsed like an uncompressed one.
fn parse_compressed(
    ctx: &mut Ctx<'_>,
    endian: Endian,
    element: &Element<'_>,
) -> Result<(String, MatValue), FormatError> {
    let inflated = match ctx.inflate(element.data, element.offset, endian)? {
        Inflated::Matrix(bytes) => bytes,
        Inflated::Opaque(class) => return Ok((String::new(), MatValue::Unsupported { class })),
    };
    let mut inner = Reader { buf: &inflated, pos: 0, endian, base: element.offset, inflated: true };
    let matrix = inner.element(ctx)?;
    if matrix.mi_type != MI_MATRIX {
        return Err(ctx.corrupt(
            element.offset,
            format!("compressed element holds type {}, expected a matrix (14)", matrix.mi_type),
        ));
    }
    parse_matrix(ctx, endian, matrix.data, element.offset, true, 1)
}

struct Ctx<'a> {
    file: &'a str,
    limits: &'a ReadLimits,
    inflated_total: u64,
    nodes: usize,
}

impl Ctx<'_> {
    fn truncated(&self, offset: u64, what: impl Into<String>, needed: usize, available: usize) -> FormatError {
        FormatError::Truncated {
            file: self.file.to_string(),
            offset,
            what: what.into(),
            needed: needed as u64,
            available: available as u64,
        }
    }

    fn corrupt(&self, offset: u64, reason: impl Into<String>) -> FormatError {
        FormatError::Corrupt { file: self.file.to_string(), offset, reason: reason.into() }
    }

    fn limit(&self, what: impl Into<String>, declared: u64, limit: u64) -> FormatError {
        FormatError::LimitExceeded { file: self.file.to_string(), what: what.into(), declared, limit }
    }

    /// Inflate one compressed element no further than the matrix it holds declares and the limits allow: never past
    /// the per-element or the remaining per-file budget, never past an array whose dimensions the limits refuse.
    fn inflate(&mut self, data: &[u8], offset: u64, endian: Endian) -> Result<Inflated, FormatError> {
        let file_left = self.limits.max_decompressed_bytes.saturating_sub(self.inflated_total);
        let cap = usize::try_from(self.limits.max_element_bytes.min(file_left)).unwrap_or(usize::MAX);
        let inflated = Inflater::new(self, data, endian, offset, cap).run()?;
        if let Inflated::Matrix(bytes) = &inflated {
            self.inflated_total += bytes.len() as u64;
        }
        Ok(inflated)
    }

    /// The error for a compressed element declaring `declared` bytes where only `cap` are left.
    fn inflation_limit(&self, declared: u64, cap: usize) -> FormatError {
        let file_left = self.limits.max_decompressed_bytes.saturating_sub(self.inflated_total);
        if self.limits.max_element_bytes <= file_left {
            self.limit("inflated size of one compressed element in bytes", declared, cap as u64)
        } else {
            self.limit(
                "inflated size of all compressed elements in bytes",
                self.inflated_total.saturating_add(declared),
                self.limits.max_decompressed_bytes,
            )
        }
    }

    fn count_node(&mut self) -> Result<(), FormatError> {
        self.count_nodes(1)
    }

    /// Count `n` more arrays (cell or struct elements) before allocating room for them: a struct with no fields
    /// takes no bytes per element, so only this bounds its element count.
    fn count_nodes(&mut self, n: usize) -> Result<(), FormatError> {
        self.nodes = self.nodes.saturating_add(n);
        if self.nodes > self.limits.max_nodes {
            return Err(self.limit("number of arrays", self.nodes as u64, self.limits.max_nodes as u64));
        }
        Ok(())
    }

    /// A numeric or char array may hold at most `max_samples` values, checked on its dimensions before its data is
    /// read or inflated.
    fn check_values(&self, name: &str, numel: usize, offset: u64) -> Result<(), FormatError> {
        if numel > self.limits.max_samples {
            return Err(FormatError::LimitExceeded {
                file: self.file.to_string(),
                what: format!("number of values in array '{name}' (at byte {offset})"),
                declared: numel as u64,
                limit: self.limits.max_samples as u64,
            });
        }
        Ok(())
    }
}

struct Element<'b> {
    mi_type: u32,
    data: &'b [u8],
    /// Where the tag sits in the file (for an element inside a compressed one, where the compressed one sits).
    offset: u64,
}

struct Reader<'b> {
    buf: &'b [u8],
    pos: usize,
    endian: Endian,
    base: u64,
    inflated: bool,
}

impl<'b> Reader<'b> {
    fn offset(&self) -> u64 {
        if self.inflated {
            self.base
        } else {
            self.base + self.pos as u64
        }
    }

    fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }

    fn element(&mut self, ctx: &Ctx<'_>) -> Result<Element<'b>, FormatError> {
        let offset = self.offset();
        if self.remaining() < 8 {
            return Err(ctx.truncated(offset, "a data element tag", 8, self.remaining()));
        }
        let first = read_u32(&self.buf[self.pos..], self.endian);
        let small_count = first >> 16;
        if small_count != 0 {
            if small_count > 4 {
                return Err(ctx.corrupt(offset, format!("small data element declares {small_count} bytes, at most 4")));
            }
            let start = self.pos + 4;
            let data = &self.buf[start..start + small_count as usize];
            self.pos += 8;
            return Ok(Element { mi_type: first & 0xffff, data, offset });
        }
        let mi_type = first;
        let count = read_u32(&self.buf[self.pos + 4..], self.endian) as usize;
        let start = self.pos + 8;
        let available = self.buf.len() - start;
        if count > available {
            return Err(ctx.truncated(offset, format!("a data element of type {mi_type}"), count, available));
        }
        let data = &self.buf[start..start + count];
        let mut end = start + count;
        if mi_type != MI_COMPRESSED {
            // Padding rounds the data length up to 8 bytes; positions need not be aligned, since a compressed
            // element before this one is not padded. The last element of a buffer is sometimes left unpadded.
            end = (start + count.div_ceil(8) * 8).min(self.buf.len());
        }
        self.pos = end;
        Ok(Element { mi_type, data, offset })
    }
}

/// The flags, dimensions and name every array but a function handle or opaque object starts with.
struct MatrixHeader {
    flags: u32,
    class: MatClass,
    dims: Vec<usize>,
    numel: usize,
    name: String,
}

/// Read the header of a matrix: `Err(class)` for the classes without dimensions (function handles, opaque
/// objects), whose layout differs.
fn matrix_header(
    ctx: &Ctx<'_>,
    sub: &mut Reader<'_>,
    endian: Endian,
) -> Result<Result<MatrixHeader, MatClass>, FormatError> {
    let flags_element = sub.element(ctx)?;
    if flags_element.mi_type != MI_UINT32 || flags_element.data.len() < 4 {
        return Err(ctx.corrupt(flags_element.offset, "array flags are not a uint32 element"));
    }
    let flags = read_u32(flags_element.data, endian);
    let class_code = flags & 0xff;
    let class = MatClass::from_code(class_code)
        .ok_or_else(|| ctx.corrupt(flags_element.offset, format!("unknown array class {class_code}")))?;
    if !class.has_dimensions() {
        return Ok(Err(class));
    }
    let dims_element = sub.element(ctx)?;
    if dims_element.mi_type != MI_INT32 || dims_element.data.len() % 4 != 0 || dims_element.data.len() < 8 {
        return Err(ctx.corrupt(dims_element.offset, "dimensions are not an int32 element of at least 2 values"));
    }
    let mut dims = Vec::with_capacity(dims_element.data.len() / 4);
    for chunk in dims_element.data.chunks_exact(4) {
        let dim = read_u32(chunk, endian) as i32;
        if dim < 0 {
            return Err(ctx.corrupt(dims_element.offset, format!("negative dimension {dim}")));
        }
        dims.push(dim as usize);
    }
    let numel = dims
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .ok_or_else(|| ctx.corrupt(dims_element.offset, format!("dimensions {dims:?} overflow")))?;
    let name_element = sub.element(ctx)?;
    if name_element.mi_type != MI_INT8 && name_element.mi_type != MI_UINT8 {
        return Err(ctx.corrupt(name_element.offset, "array name is not an int8 element"));
    }
    let name = String::from_utf8_lossy(name_element.data).trim_end_matches('\0').to_string();
    Ok(Ok(MatrixHeader { flags, class, dims, numel, name }))
}

fn parse_matrix(
    ctx: &mut Ctx<'_>,
    endian: Endian,
    data: &[u8],
    base: u64,
    inflated: bool,
    depth: usize,
) -> Result<(String, MatValue), FormatError> {
    if depth > ctx.limits.max_depth {
        return Err(ctx.limit("nesting depth of structs and cells", depth as u64, ctx.limits.max_depth as u64));
    }
    ctx.count_node()?;
    if data.is_empty() {
        // MATLAB writes an empty cell element as a matrix element with no bytes at all: it means `[]`.
        let empty = MatNumeric {
            class: MatClass::Double,
            dims: vec![0, 0],
            logical: false,
            complex: false,
            storage: MI_DOUBLE,
            endian,
            real: Vec::new(),
        };
        return Ok((String::new(), MatValue::Numeric(empty)));
    }
    let mut sub = Reader { buf: data, pos: 0, endian, base, inflated };
    let header = match matrix_header(ctx, &mut sub, endian)? {
        Ok(header) => header,
        // Nothing in a function handle or an opaque object can be a vibration signal.
        Err(class) => return Ok((String::new(), MatValue::Unsupported { class })),
    };
    let value = match header.class {
        MatClass::Sparse | MatClass::Object => MatValue::Unsupported { class: header.class },
        MatClass::Char => {
            ctx.check_values(&header.name, header.numel, sub.offset())?;
            let text_element = sub.element(ctx)?;
            let units = decode_text(ctx, &text_element, endian)?;
            MatValue::Char { text: char_matrix_text(&units, &header.dims), dims: header.dims }
        }
        MatClass::Cell => parse_cell(ctx, &mut sub, header.dims, header.numel, base, depth)?,
        MatClass::Struct => parse_struct(ctx, &mut sub, header.dims, header.numel, base, depth)?,
        _ => parse_numeric(ctx, &mut sub, &header, endian)?,
    };
    Ok((header.name, value))
}

fn parse_cell(
    ctx: &mut Ctx<'_>,
    sub: &mut Reader<'_>,
    dims: Vec<usize>,
    numel: usize,
    offset: u64,
    depth: usize,
) -> Result<MatValue, FormatError> {
    if numel > sub.remaining() / 8 {
        return Err(ctx.truncated(offset, format!("a cell of {numel} elements"), numel * 8, sub.remaining()));
    }
    let mut cells = Vec::with_capacity(numel);
    for _ in 0..numel {
        cells.push(nested_matrix(ctx, sub, depth)?);
    }
    Ok(MatValue::Cell { dims, cells })
}

/// The next element of `sub`, which must be a matrix, parsed one level deeper.
fn nested_matrix(ctx: &mut Ctx<'_>, sub: &mut Reader<'_>, depth: usize) -> Result<MatValue, FormatError> {
    let element = sub.element(ctx)?;
    expect_matrix(ctx, &element)?;
    let (_, value) = parse_matrix(ctx, sub.endian, element.data, element.offset, sub.inflated, depth + 1)?;
    Ok(value)
}

fn parse_struct(
    ctx: &mut Ctx<'_>,
    sub: &mut Reader<'_>,
    dims: Vec<usize>,
    numel: usize,
    offset: u64,
    depth: usize,
) -> Result<MatValue, FormatError> {
    let field_names = struct_field_names(ctx, sub)?;
    let values_needed = numel.saturating_mul(field_names.len());
    if values_needed > sub.remaining() / 8 {
        return Err(ctx.truncated(
            offset,
            format!("a struct of {numel} elements x {} fields", field_names.len()),
            values_needed.saturating_mul(8),
            sub.remaining(),
        ));
    }
    ctx.count_nodes(numel)?;
    let mut elements = Vec::with_capacity(numel);
    for _ in 0..numel {
        let fields = (0..field_names.len()).map(|_| nested_matrix(ctx, sub, depth)).collect::<Result<_, _>>()?;
        elements.push(fields);
    }
    Ok(MatValue::Struct { dims, field_names, elements })
}

/// A struct's field names: an int32 name length, then the names padded with NULs to that length.
fn struct_field_names(ctx: &Ctx<'_>, sub: &mut Reader<'_>) -> Result<Vec<String>, FormatError> {
    let length_element = sub.element(ctx)?;
    if length_element.mi_type != MI_INT32 || length_element.data.len() != 4 {
        return Err(ctx.corrupt(length_element.offset, "struct field name length is not one int32"));
    }
    let name_len = read_u32(length_element.data, sub.endian) as usize;
    let names_element = sub.element(ctx)?;
    if names_element.mi_type != MI_INT8 && names_element.mi_type != MI_UINT8 {
        return Err(ctx.corrupt(names_element.offset, "struct field names are not an int8 element"));
    }
    if names_element.data.is_empty() {
        return Ok(Vec::new());
    }
    if name_len == 0 || names_element.data.len() % name_len != 0 {
        return Err(ctx.corrupt(
            names_element.offset,
            format!("{} bytes of field names are not a multiple of {name_len}", names_element.data.len()),
        ));
    }
    Ok(names_element
        .data
        .chunks_exact(name_len)
        .map(|raw| {
            let end = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
            String::from_utf8_lossy(&raw[..end]).into_owned()
        })
        .collect())
}

fn parse_numeric(
    ctx: &Ctx<'_>,
    sub: &mut Reader<'_>,
    header: &MatrixHeader,
    endian: Endian,
) -> Result<MatValue, FormatError> {
    ctx.check_values(&header.name, header.numel, sub.offset())?;
    let real = sub.element(ctx)?;
    let real_bytes = numeric_data(ctx, &real, header.numel)?;
    let complex = header.flags & FLAG_COMPLEX != 0;
    if complex {
        let imaginary = sub.element(ctx)?;
        numeric_data(ctx, &imaginary, header.numel)?;
    }
    Ok(MatValue::Numeric(MatNumeric {
        class: header.class,
        dims: header.dims.clone(),
        logical: header.flags & FLAG_LOGICAL != 0,
        complex,
        storage: real.mi_type,
        endian,
        real: real_bytes,
    }))
}

fn expect_matrix(ctx: &Ctx<'_>, element: &Element<'_>) -> Result<(), FormatError> {
    if element.mi_type != MI_MATRIX {
        return Err(ctx.corrupt(element.offset, format!("element of type {}, expected a matrix (14)", element.mi_type)));
    }
    Ok(())
}

/// Check a numeric data element holds exactly `numel` values of a numeric storage type, and copy its bytes.
fn numeric_data(ctx: &Ctx<'_>, element: &Element<'_>, numel: usize) -> Result<Vec<u8>, FormatError> {
    let size = storage_size(element.mi_type)
        .ok_or_else(|| ctx.corrupt(element.offset, format!("numeric data of non-numeric type {}", element.mi_type)))?;
    if !element.data.len().is_multiple_of(size) || element.data.len() / size != numel {
        return Err(ctx.corrupt(
            element.offset,
            format!("array of {numel} values holds {} bytes of {size}-byte values", element.data.len()),
        ));
    }
    Ok(element.data.to_vec())
}

fn storage_size(mi_type: u32) -> Option<usize> {
    Some(match mi_type {
        MI_INT8 | MI_UINT8 => 1,
        MI_INT16 | MI_UINT16 => 2,
        MI_INT32 | MI_UINT32 | MI_SINGLE => 4,
        MI_DOUBLE | MI_INT64 | MI_UINT64 => 8,
        _ => return None,
    })
}

fn decode_numbers(storage: u32, endian: Endian, raw: &[u8]) -> Vec<f64> {
    macro_rules! decode {
        ($ty:ty, $n:literal) => {
            raw.chunks_exact($n)
                .map(|c| {
                    let bytes: [u8; $n] = c.try_into().expect("chunks_exact yields chunks of the asked size");
                    (match endian {
                        Endian::Little => <$ty>::from_le_bytes(bytes),
                        Endian::Big => <$ty>::from_be_bytes(bytes),
                    }) as f64
                })
                .collect()
        };
    }
    match storage {
        MI_INT8 => decode!(i8, 1),
        MI_UINT8 => decode!(u8, 1),
        MI_INT16 => decode!(i16, 2),
        MI_UINT16 => decode!(u16, 2),
        MI_INT32 => decode!(i32, 4),
        MI_UINT32 => decode!(u32, 4),
        MI_SINGLE => decode!(f32, 4),
        MI_DOUBLE => decode!(f64, 8),
        MI_INT64 => decode!(i64, 8),
        MI_UINT64 => decode!(u64, 8),
        _ => Vec::new(),
    }
}

/// Characters of a char array's data element, in column-major order.
fn decode_text(ctx: &Ctx<'_>, element: &Element<'_>, endian: Endian) -> Result<Vec<char>, FormatError> {
    let data = element.data;
    let units: Vec<char> = match element.mi_type {
        MI_UTF8 | MI_UINT8 | MI_INT8 => String::from_utf8_lossy(data).chars().collect(),
        MI_UTF16 | MI_UINT16 | MI_INT16 => {
            let wide: Vec<u16> = data.chunks_exact(2).map(|c| read_u16(c, endian)).collect();
            char::decode_utf16(wide).map(|c| c.unwrap_or(char::REPLACEMENT_CHARACTER)).collect()
        }
        MI_UTF32 | MI_UINT32 | MI_INT32 => data
            .chunks_exact(4)
            .map(|c| char::from_u32(read_u32(c, endian)).unwrap_or(char::REPLACEMENT_CHARACTER))
            .collect(),
        other => return Err(ctx.corrupt(element.offset, format!("char array data of type {other}"))),
    };
    Ok(units)
}

/// A char matrix is stored column-major; rows become lines.
fn char_matrix_text(chars: &[char], dims: &[usize]) -> String {
    let rows = dims.first().copied().unwrap_or(1);
    // With no column, any row count matches the empty data: without the `dims[1] == 0` check a header declaring
    // a billion rows of nothing made a billion line breaks (found by the `mat` fuzz target).
    if rows <= 1 || dims.len() != 2 || dims[1] == 0 || rows.checked_mul(dims[1]) != Some(chars.len()) {
        return chars.iter().collect();
    }
    let cols = dims[1];
    let mut text = String::with_capacity(chars.len() + rows);
    for r in 0..rows {
        if r > 0 {
            text.push('\n');
        }
        text.extend((0..cols).map(|c| chars[r + c * rows]));
    }
    text
}

fn read_u16(bytes: &[u8], endian: Endian) -> u16 {
    let raw = [bytes[0], bytes[1]];
    match endian {
        Endian::Little => u16::from_le_bytes(raw),
        Endian::Big => u16::from_be_bytes(raw),
    }
}

fn read_u32(bytes: &[u8], endian: Endian) -> u32 {
    let raw = [bytes[0], bytes[1], bytes[2], bytes[3]];
    match endian {
        Endian::Little => u32::from_le_bytes(raw),
        Endian::Big => u32::from_be_bytes(raw),
    }
}

#[cfg(test)]
mod tests {
    use super::char_matrix_text;

    #[test]
    fn a_char_matrix_of_no_column_is_empty_whatever_its_row_count() {
        assert_eq!(char_matrix_text(&[], &[1_275_133_953, 0]), "");
        assert_eq!(char_matrix_text(&['a', 'b', 'c', 'd'], &[2, 2]), "ac\nbd");
        assert_eq!(char_matrix_text(&['a', 'b'], &[1, 2]), "ab");
    }
}
