//! RIFF WAVE reader (PCM 8/16/24/32-bit integer, IEEE float 32/64, `WAVE_FORMAT_EXTENSIBLE`) and a 32-bit float
//! mono writer.
//!
//! Integer samples are scaled to [-1, 1) by 2^(bits-1) (8-bit PCM is unsigned with its zero at 128, as the format
//! says); float samples are returned as stored. Channels are 0-based indices into the interleaved frames.

use std::io::Write;
use std::path::Path;

use super::{limit_samples, pick_column, plain_recording, write_err, FileFormat, FormatError, ReadLimits, Recording};
use crate::domain::SampleRate;

const FORMAT_PCM: u16 = 1;
const FORMAT_IEEE_FLOAT: u16 = 3;
const FORMAT_EXTENSIBLE: u16 = 0xFFFE;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Fmt {
    float: bool,
    channels: u16,
    sample_rate_hz: u32,
    bits: u16,
}

struct Wave<'b> {
    fmt: Fmt,
    data: &'b [u8],
}

fn corrupt(file: &str, offset: usize, reason: impl Into<String>) -> FormatError {
    FormatError::Corrupt { file: file.to_string(), offset: offset as u64, reason: reason.into() }
}

fn u16_at(b: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}

fn u32_at(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

fn parse<'b>(file: &str, bytes: &'b [u8]) -> Result<Wave<'b>, FormatError> {
    if bytes.len() < 12 || &bytes[0..4] != b"RIFF" || &bytes[8..12] != b"WAVE" {
        return Err(corrupt(file, 0, "not a RIFF WAVE file"));
    }
    let mut fmt = None;
    let mut pos = 12;
    while pos < bytes.len() {
        if bytes.len() - pos < 8 {
            return Err(FormatError::Truncated {
                file: file.to_string(),
                offset: pos as u64,
                what: "a chunk header".into(),
                needed: 8,
                available: (bytes.len() - pos) as u64,
            });
        }
        let id = &bytes[pos..pos + 4];
        let size = u32_at(bytes, pos + 4) as usize;
        let start = pos + 8;
        let available = bytes.len() - start;
        if size > available {
            return Err(FormatError::Truncated {
                file: file.to_string(),
                offset: pos as u64,
                what: format!("chunk '{}'", String::from_utf8_lossy(id)),
                needed: size as u64,
                available: available as u64,
            });
        }
        let body = &bytes[start..start + size];
        match id {
            b"fmt " => fmt = Some(parse_fmt(file, pos, body)?),
            b"data" => {
                let fmt = fmt.ok_or_else(|| corrupt(file, pos, "data chunk before the fmt chunk"))?;
                return Ok(Wave { fmt, data: body });
            }
            _ => {}
        }
        // Chunks are padded to an even length.
        pos = start + size + (size & 1);
    }
    Err(corrupt(file, bytes.len(), "no data chunk"))
}

fn parse_fmt(file: &str, offset: usize, body: &[u8]) -> Result<Fmt, FormatError> {
    if body.len() < 16 {
        return Err(corrupt(file, offset, format!("fmt chunk of {} bytes, at least 16 expected", body.len())));
    }
    let mut tag = u16_at(body, 0);
    let channels = u16_at(body, 2);
    let sample_rate_hz = u32_at(body, 4);
    let block_align = u16_at(body, 12);
    let bits = u16_at(body, 14);
    if tag == FORMAT_EXTENSIBLE {
        if body.len() < 40 {
            return Err(corrupt(file, offset, "WAVE_FORMAT_EXTENSIBLE fmt chunk shorter than 40 bytes"));
        }
        // The sub-format GUID starts with the plain format tag.
        tag = u16_at(body, 24);
    }
    let float = match tag {
        FORMAT_PCM => false,
        FORMAT_IEEE_FLOAT => true,
        other => {
            return Err(FormatError::Unsupported {
                file: file.to_string(),
                what: format!("WAV format tag {other:#06x} (only PCM and IEEE float are read)"),
            })
        }
    };
    let supported = if float { matches!(bits, 32 | 64) } else { matches!(bits, 8 | 16 | 24 | 32) };
    if !supported {
        return Err(FormatError::Unsupported {
            file: file.to_string(),
            what: format!("{bits}-bit {} WAV samples", if float { "float" } else { "integer" }),
        });
    }
    if channels == 0 {
        return Err(corrupt(file, offset, "fmt chunk declares 0 channels"));
    }
    if u32::from(block_align) != u32::from(channels) * u32::from(bits / 8) {
        return Err(corrupt(file, offset, format!("block align {block_align} for {channels} x {bits}-bit samples")));
    }
    if sample_rate_hz == 0 {
        return Err(corrupt(file, offset, "sample rate 0 Hz"));
    }
    Ok(Fmt { float, channels, sample_rate_hz, bits })
}

fn channel_names(fmt: &Fmt) -> Vec<String> {
    (0..fmt.channels).map(|c| c.to_string()).collect()
}

/// Channels of a WAV file: `0`, `1`, ...
pub(crate) fn channels(file: &str, bytes: &[u8]) -> Result<Vec<String>, FormatError> {
    Ok(channel_names(&parse(file, bytes)?.fmt))
}

pub(crate) fn read_wav(
    file: &str,
    bytes: &[u8],
    channel: Option<&str>,
    limits: &ReadLimits,
) -> Result<Recording, FormatError> {
    let Wave { fmt, data } = parse(file, bytes)?;
    let names = channel_names(&fmt);
    let index = pick_column(file, channel, &names)?;
    let width = usize::from(fmt.bits / 8);
    let frame = width * usize::from(fmt.channels);
    let frames = data.len() / frame;
    limit_samples(file, "number of frames", frames as u64, limits)?;
    let samples = data
        .chunks_exact(frame)
        .map(|f| {
            let s = &f[index * width..(index + 1) * width];
            match (fmt.float, fmt.bits) {
                (true, 32) => f64::from(f32::from_le_bytes([s[0], s[1], s[2], s[3]])),
                (true, _) => f64::from_le_bytes(s.try_into().expect("64-bit sample is 8 bytes")),
                (false, 8) => (f64::from(s[0]) - 128.0) / 128.0,
                (false, 16) => f64::from(i16::from_le_bytes([s[0], s[1]])) / 32_768.0,
                (false, 24) => f64::from(i32::from_le_bytes([0, s[0], s[1], s[2]]) >> 8) / 8_388_608.0,
                (false, _) => f64::from(i32::from_le_bytes([s[0], s[1], s[2], s[3]])) / 2_147_483_648.0,
            }
        })
        .collect();
    let rate = SampleRate::new(f64::from(fmt.sample_rate_hz)).map_err(|e| FormatError::BadMetadata {
        file: file.to_string(),
        field: "sample rate".into(),
        value: fmt.sample_rate_hz.to_string(),
        reason: e.to_string(),
    })?;
    Ok(plain_recording(FileFormat::Wav, names[index].clone(), samples, Some(rate)))
}

/// Write `samples` as a mono 32-bit IEEE float WAV. WAV stores the rate as a whole number of hertz, so a fractional
/// rate is refused rather than rounded.
pub fn write_wav_f32(path: &Path, samples: &[f64], sample_rate: SampleRate) -> Result<(), FormatError> {
    let bytes = wav_f32_bytes(&path.display().to_string(), samples, sample_rate)?;
    std::fs::File::create(path).and_then(|mut f| f.write_all(&bytes)).map_err(write_err(path))
}

/// The bytes [`write_wav_f32`] writes.
pub fn wav_f32_bytes(file: &str, samples: &[f64], sample_rate: SampleRate) -> Result<Vec<u8>, FormatError> {
    let hz = sample_rate.hz();
    if hz.fract() != 0.0 || hz > f64::from(u32::MAX) {
        return Err(FormatError::BadMetadata {
            file: file.to_string(),
            field: "sample rate".into(),
            value: hz.to_string(),
            reason: "a WAV file stores a whole number of hertz".into(),
        });
    }
    let data_len: u32 =
        samples.len().checked_mul(4).and_then(|n| u32::try_from(n).ok()).filter(|&n| n <= u32::MAX - 50).ok_or_else(
            || FormatError::LimitExceeded {
                file: file.to_string(),
                what: "samples for one WAV file".into(),
                declared: samples.len() as u64,
                limit: u64::from((u32::MAX - 50) / 4),
            },
        )?;
    #[allow(clippy::cast_possible_truncation, reason = "checked above: a whole number of hertz below 2^32")]
    let rate = hz as u32;
    let mut out = Vec::with_capacity(58 + data_len as usize);
    out.extend_from_slice(b"RIFF");
    out.extend_from_slice(&(50 + data_len).to_le_bytes());
    out.extend_from_slice(b"WAVE");
    out.extend_from_slice(b"fmt ");
    out.extend_from_slice(&18u32.to_le_bytes());
    out.extend_from_slice(&FORMAT_IEEE_FLOAT.to_le_bytes());
    out.extend_from_slice(&1u16.to_le_bytes());
    out.extend_from_slice(&rate.to_le_bytes());
    out.extend_from_slice(&(rate * 4).to_le_bytes());
    out.extend_from_slice(&4u16.to_le_bytes());
    out.extend_from_slice(&32u16.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    // Non-PCM formats carry a fact chunk with the frame count.
    out.extend_from_slice(b"fact");
    out.extend_from_slice(&4u32.to_le_bytes());
    out.extend_from_slice(&(data_len / 4).to_le_bytes());
    out.extend_from_slice(b"data");
    out.extend_from_slice(&data_len.to_le_bytes());
    for &x in samples {
        #[allow(clippy::cast_possible_truncation, reason = "the file is float32: rounding to it is the format")]
        out.extend_from_slice(&(x as f32).to_le_bytes());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A WAV file built field by field, the slow obvious way, for every format the reader claims.
    fn wav(tag: u16, extensible: bool, channels: u16, bits: u16, rate: u32, data: &[u8]) -> Vec<u8> {
        let mut fmt = Vec::new();
        fmt.extend_from_slice(&(if extensible { FORMAT_EXTENSIBLE } else { tag }).to_le_bytes());
        fmt.extend_from_slice(&channels.to_le_bytes());
        fmt.extend_from_slice(&rate.to_le_bytes());
        let align = channels * bits / 8;
        fmt.extend_from_slice(&(rate * u32::from(align)).to_le_bytes());
        fmt.extend_from_slice(&align.to_le_bytes());
        fmt.extend_from_slice(&bits.to_le_bytes());
        if extensible {
            fmt.extend_from_slice(&22u16.to_le_bytes());
            fmt.extend_from_slice(&bits.to_le_bytes());
            fmt.extend_from_slice(&0u32.to_le_bytes());
            fmt.extend_from_slice(&tag.to_le_bytes());
            fmt.extend_from_slice(&[0, 0, 0, 0, 0x10, 0, 0x80, 0, 0, 0xAA, 0, 0x38, 0x9B, 0x71]);
        }
        let mut out = b"RIFF\0\0\0\0WAVE".to_vec();
        out.extend_from_slice(b"LIST\x03\0\0\0abc\0"); // an odd-sized chunk to skip, with its pad byte
        out.extend_from_slice(b"fmt ");
        out.extend_from_slice(&(fmt.len() as u32).to_le_bytes());
        out.extend_from_slice(&fmt);
        out.extend_from_slice(b"data");
        out.extend_from_slice(&(data.len() as u32).to_le_bytes());
        out.extend_from_slice(data);
        let riff = (out.len() - 8) as u32;
        out[4..8].copy_from_slice(&riff.to_le_bytes());
        out
    }

    fn read(bytes: &[u8], channel: Option<&str>) -> Result<Recording, FormatError> {
        read_wav("t.wav", bytes, channel, &ReadLimits::default())
    }

    #[test]
    fn integer_pcm_is_scaled_to_unit_range() {
        let cases: [(u16, Vec<u8>, [f64; 2]); 4] = [
            (8, vec![0, 255], [-1.0, 127.0 / 128.0]),
            (16, [i16::MIN.to_le_bytes(), 16_384i16.to_le_bytes()].concat(), [-1.0, 0.5]),
            (24, vec![0x00, 0x00, 0x80, 0xff, 0xff, 0x3f], [-1.0, 0.5 - 1.0 / 8_388_608.0]),
            (32, [i32::MIN.to_le_bytes(), (-(1i32 << 30)).to_le_bytes()].concat(), [-1.0, -0.5]),
        ];
        for (bits, data, expected) in cases {
            for extensible in [false, true] {
                let rec = read(&wav(FORMAT_PCM, extensible, 1, bits, 8000, &data), None).unwrap();
                assert_eq!(rec.samples, expected, "{bits}-bit extensible={extensible}");
                assert_eq!(rec.sample_rate.unwrap().hz(), 8000.0);
            }
        }
    }

    #[test]
    fn float_and_channel_selection() {
        let frames: Vec<u8> = [0.25f64, -0.5, 0.75, 1.0].iter().flat_map(|x| x.to_le_bytes()).collect();
        let bytes = wav(FORMAT_IEEE_FLOAT, true, 2, 64, 48_000, &frames);
        assert_eq!(read(&bytes, Some("1")).unwrap().samples, vec![-0.5, 1.0]);
        assert_eq!(read(&bytes, Some("0")).unwrap().samples, vec![0.25, 0.75]);
        assert!(matches!(read(&bytes, None), Err(FormatError::ChannelRequired { .. })));
        let err = read(&bytes, Some("2")).unwrap_err();
        assert!(matches!(&err, FormatError::ChannelNotFound { available, .. } if available == &["0", "1"]), "{err}");
    }

    #[test]
    fn writer_round_trips() {
        let samples: Vec<f64> = (0..1001).map(|i| ((i as f64) * 0.37).sin()).collect();
        let bytes = wav_f32_bytes("w.wav", &samples, SampleRate::new(12_000.0).unwrap()).unwrap();
        let rec = read(&bytes, None).unwrap();
        assert_eq!(rec.samples.len(), samples.len());
        for (i, (a, b)) in rec.samples.iter().zip(&samples).enumerate() {
            assert_eq!(*a, f64::from(*b as f32), "sample {i}");
        }
        assert!(wav_f32_bytes("w.wav", &samples, SampleRate::new(12_000.5).unwrap()).is_err());
    }

    #[test]
    fn malformed_headers_are_typed_errors() {
        let good = wav(FORMAT_PCM, false, 1, 16, 8000, &[0, 0, 1, 0]);
        for cut in 0..good.len() - 4 {
            assert!(read(&good[..cut], None).is_err(), "cut at {cut} accepted");
        }
        let adpcm = wav(2, false, 1, 16, 8000, &[0, 0]);
        assert!(matches!(read(&adpcm, None), Err(FormatError::Unsupported { .. })));
    }
}
