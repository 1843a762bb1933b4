//! A MAT-file level 5 writer for tests, built field by field from the format description, in either byte order.
//! It makes the malformed files (zlib bombs, deep nesting, NaN) in code instead of shipping them.
#![allow(dead_code)]

use std::io::Write;

pub const MI_INT8: u32 = 1;
pub const MI_UINT8: u32 = 2;
pub const MI_INT16: u32 = 3;
pub const MI_UINT16: u32 = 4;
pub const MI_INT32: u32 = 5;
pub const MI_UINT32: u32 = 6;
pub const MI_SINGLE: u32 = 7;
pub const MI_DOUBLE: u32 = 9;
pub const MI_MATRIX: u32 = 14;
pub const MI_COMPRESSED: u32 = 15;
pub const MI_UTF8: u32 = 16;
pub const MI_UTF16: u32 = 17;

pub const CLASS_CELL: u32 = 1;
pub const CLASS_STRUCT: u32 = 2;
pub const CLASS_CHAR: u32 = 4;
pub const CLASS_SPARSE: u32 = 5;
pub const CLASS_DOUBLE: u32 = 6;
pub const CLASS_INT16: u32 = 10;

#[derive(Debug, Clone, Copy)]
pub struct Mat {
    pub big_endian: bool,
    /// Use the 8-byte small element form for data of at most 4 bytes, as MATLAB does.
    pub small: bool,
}

impl Mat {
    pub const LE: Mat = Mat { big_endian: false, small: true };
    pub const BE: Mat = Mat { big_endian: true, small: true };

    pub fn u32(&self, x: u32) -> [u8; 4] {
        if self.big_endian {
            x.to_be_bytes()
        } else {
            x.to_le_bytes()
        }
    }

    /// One data element with its tag and padding.
    pub fn element(&self, mi_type: u32, data: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        if self.small && data.len() <= 4 && !data.is_empty() && mi_type != MI_MATRIX {
            out.extend_from_slice(&self.u32(((data.len() as u32) << 16) | mi_type));
            out.extend_from_slice(data);
            out.resize(8, 0);
            return out;
        }
        out.extend_from_slice(&self.u32(mi_type));
        out.extend_from_slice(&self.u32(data.len() as u32));
        out.extend_from_slice(data);
        if mi_type != MI_COMPRESSED {
            out.resize(out.len().div_ceil(8) * 8, 0);
        }
        out
    }

    pub fn matrix(&self, class: u32, flags: u32, dims: &[u32], name: &str, body: &[u8]) -> Vec<u8> {
        let mut inner = Vec::new();
        let flag_word = [self.u32(class | flags), self.u32(0)].concat();
        inner.extend(self.element(MI_UINT32, &flag_word));
        let dims_bytes: Vec<u8> = dims.iter().flat_map(|&d| self.u32(d)).collect();
        inner.extend(self.element(MI_INT32, &dims_bytes));
        inner.extend(self.element(MI_INT8, name.as_bytes()));
        inner.extend_from_slice(body);
        self.element(MI_MATRIX, &inner)
    }

    pub fn doubles(&self, name: &str, values: &[f64]) -> Vec<u8> {
        let data: Vec<u8> =
            values.iter().flat_map(|x| if self.big_endian { x.to_be_bytes() } else { x.to_le_bytes() }).collect();
        self.matrix(CLASS_DOUBLE, 0, &[values.len() as u32, 1], name, &self.element(MI_DOUBLE, &data))
    }

    /// A double array stored as int16, the way MATLAB stores integral doubles compactly.
    pub fn doubles_as_int16(&self, name: &str, values: &[i16]) -> Vec<u8> {
        let data: Vec<u8> =
            values.iter().flat_map(|x| if self.big_endian { x.to_be_bytes() } else { x.to_le_bytes() }).collect();
        self.matrix(CLASS_DOUBLE, 0, &[1, values.len() as u32], name, &self.element(MI_INT16, &data))
    }

    pub fn chars(&self, name: &str, text: &str) -> Vec<u8> {
        let units: Vec<u8> =
            text.encode_utf16().flat_map(|u| if self.big_endian { u.to_be_bytes() } else { u.to_le_bytes() }).collect();
        self.matrix(CLASS_CHAR, 0, &[1, text.encode_utf16().count() as u32], name, &self.element(MI_UTF16, &units))
    }

    /// A struct array `1 x elements.len()`; each element holds one already-built matrix per field (names ignored).
    pub fn structure(&self, name: &str, fields: &[&str], elements: &[Vec<Vec<u8>>]) -> Vec<u8> {
        let longest = fields.iter().map(|f| f.len()).max().unwrap_or(0) + 1;
        let mut body = self.element(MI_INT32, &self.u32(longest as u32));
        let mut names = Vec::new();
        for field in fields {
            let mut raw = field.as_bytes().to_vec();
            raw.resize(longest, 0);
            names.extend(raw);
        }
        body.extend(self.element(MI_INT8, &names));
        for element in elements {
            for value in element {
                body.extend_from_slice(value);
            }
        }
        self.matrix(CLASS_STRUCT, 0, &[1, elements.len() as u32], name, &body)
    }

    pub fn cell(&self, name: &str, cells: &[Vec<u8>]) -> Vec<u8> {
        self.matrix(CLASS_CELL, 0, &[1, cells.len() as u32], name, &cells.concat())
    }

    pub fn compressed(&self, element: &[u8]) -> Vec<u8> {
        let mut encoder = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
        encoder.write_all(element).unwrap();
        self.element(MI_COMPRESSED, &encoder.finish().unwrap())
    }

    /// A whole file: 116 bytes of header text, 8 bytes of subsystem offset, version and endian indicator.
    pub fn file(&self, header_text: &str, elements: &[Vec<u8>]) -> Vec<u8> {
        let mut out = header_text.as_bytes().to_vec();
        out.resize(116, b' ');
        out.extend_from_slice(&[0; 8]);
        if self.big_endian {
            out.extend_from_slice(&[0x01, 0x00, b'M', b'I']);
        } else {
            out.extend_from_slice(&[0x00, 0x01, b'I', b'M']);
        }
        for element in elements {
            out.extend_from_slice(element);
        }
        out
    }
}

pub const MATLAB_HEADER: &str = "MATLAB 5.0 MAT-file, Platform: PCWIN, Created on: Mon Jan 31 15:28:20 2000";
pub const SCIPY_HEADER: &str = "MATLAB 5.0 MAT-file Platform: posix, Created on: Sun Dec 13 07:35:10 2026";

/// A struct variable `deep` nested `depth` levels deep (the variable itself is level 1), a signal at the bottom:
/// `deep.inner.inner...` (depth - 1 times `inner`).
pub fn nested_struct(mat: &Mat, depth: usize) -> Vec<u8> {
    assert!(depth >= 2);
    let mut value = mat.doubles("", &[1.0, 2.0, 3.0]);
    for _ in 2..depth {
        value = mat.structure("", &["inner"], &[vec![value]]);
    }
    mat.structure("deep", &["inner"], &[vec![value]])
}
