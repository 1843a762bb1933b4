//! Write a `.mat` decompression bomb: one compressed element (about 1.6 MB) holding a double array whose
//! dimensions declare `SAMPLES` values of zeros (1.5 GiB inflated by default), for measuring what the reader does with
//! it:
//!
//! ```text
//! cargo run --release --example mat_bomb -- /tmp/bomb.mat [SAMPLES]
//! /usr/bin/time -v target/release/spall diagnose /tmp/bomb.mat --sample-rate-hz 12000 --rpm 1797
//! ```
//!
//! The zeros are streamed into the encoder, so writing the file needs no more memory than its compressed size.

use std::io::Write;

const MI_INT8: u32 = 1;
const MI_UINT32: u32 = 6;
const MI_INT32: u32 = 5;
const MI_DOUBLE: u32 = 9;
const MI_MATRIX: u32 = 14;
const MI_COMPRESSED: u32 = 15;
const CLASS_DOUBLE: u32 = 6;

fn tag(mi_type: u32, bytes: u32) -> Vec<u8> {
    [mi_type.to_le_bytes(), bytes.to_le_bytes()].concat()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).ok_or("usage: mat_bomb OUT.mat [SAMPLES]")?;
    let samples: u32 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(201_326_592);
    let data_bytes = samples.checked_mul(8).ok_or("SAMPLES x 8 bytes must fit the element's 32-bit size")?;
    // flags (16) + dims (16) + name "x" (8, small form) + data tag (8) + data.
    let body = 16 + 16 + 8 + 8 + data_bytes;
    let mut header = tag(MI_MATRIX, body);
    header.extend(tag(MI_UINT32, 8));
    header.extend([CLASS_DOUBLE.to_le_bytes(), 0u32.to_le_bytes()].concat());
    header.extend(tag(MI_INT32, 8));
    header.extend([samples.to_le_bytes(), 1u32.to_le_bytes()].concat());
    header.extend([(1u32 << 16 | MI_INT8).to_le_bytes(), [b'x', 0, 0, 0]].concat());
    header.extend(tag(MI_DOUBLE, data_bytes));

    let mut encoder = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::best());
    encoder.write_all(&header)?;
    let zeros = vec![0u8; 1 << 20];
    let mut left = u64::from(data_bytes);
    while left > 0 {
        let n = left.min(zeros.len() as u64);
        encoder.write_all(&zeros[..usize::try_from(n)?])?;
        left -= n;
    }
    let compressed = encoder.finish()?;

    let mut file = b"MATLAB 5.0 MAT-file, a decompression bomb for testing readers".to_vec();
    file.resize(116, b' ');
    file.extend([0u8; 8]);
    file.extend([0x00, 0x01, b'I', b'M']);
    file.extend(tag(MI_COMPRESSED, u32::try_from(compressed.len())?));
    file.extend(&compressed);
    std::fs::write(path, &file)?;
    println!("{path}: {} bytes, inflating to {} bytes", file.len(), u64::from(body) + 8);
    Ok(())
}
