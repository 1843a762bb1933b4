//! MAT-file reader: every class and container against fixtures written by scipy, both byte orders and header styles
//! against the test writer, and each kind of malformed file against the typed error it must give.

mod formats_common;

use std::io::Write;
use std::path::Path;

use formats_common::*;
use spall::formats::mat::parse_mat;
use spall::formats::{
    list_channels_bytes, read_recording, read_recording_bytes, FormatError, Layout, ReadLimits, ReadOptions,
};

const FIXTURES: &str = "tests/fixtures/formats";

fn read(name: &str, bytes: &[u8], channel: &str) -> Result<Vec<f64>, FormatError> {
    read_recording_bytes(name, bytes, &ReadOptions::with_channel(channel)).map(|r| r.samples)
}

/// `classes.mat` and `classes_z.mat` were written by `scipy.io.savemat` (uncompressed and zlib) with these values.
#[test]
fn scipy_fixtures_read_every_class_and_container() {
    let v = vec![1.5, -2.25, 3.0, 0.125];
    let expected: [(&str, Vec<f64>); 16] = [
        ("d", v.clone()),
        ("s", v.clone()),
        ("i8", vec![-128.0, 0.0, 5.0, 127.0]),
        ("u8", vec![0.0, 1.0, 200.0, 255.0]),
        ("i16", vec![-32768.0, -1.0, 2.0, 32767.0]),
        ("u16", vec![0.0, 1.0, 40000.0, 65535.0]),
        ("i32", vec![-2147483648.0, -3.0, 4.0, 2147483647.0]),
        ("u32", vec![0.0, 7.0, 3e9, 4294967295.0]),
        ("i64", vec![-(2f64.powi(40)), -9.0, 10.0, 2f64.powi(40)]),
        ("u64", vec![0.0, 11.0, 2f64.powi(40), 2f64.powi(50)]),
        ("lg", vec![1.0, 0.0, 1.0, 1.0]),
        ("c{1}", vec![1.0, 2.0, 3.0]),
        ("c{3}", vec![4.0, 5.0]),
        ("bearing.gs", vec![0.5, -0.5, 0.25]),
        ("sa(2).Data", vec![3.0, 4.0, 5.0]),
        ("sa(1).Data", vec![1.0, 2.0]),
    ];
    for fixture in ["classes.mat", "classes_z.mat"] {
        let path = Path::new(FIXTURES).join(fixture);
        let bytes = std::fs::read(&path).unwrap();
        let parsed = parse_mat(fixture, &bytes, &ReadLimits::default()).unwrap();
        assert!(parsed.header_text.starts_with("MATLAB 5.0 MAT-file Platform: posix"), "{}", parsed.header_text);
        for (channel, values) in &expected {
            let rec = read_recording(&path, &ReadOptions::with_channel(*channel))
                .unwrap_or_else(|e| panic!("{fixture} {channel}: {e}"));
            assert_eq!(&rec.samples, values, "{fixture} {channel}");
            assert_eq!(rec.channel, *channel);
            assert_eq!(rec.layout, Layout::Plain);
        }
        assert_eq!(parsed.variable("ch").and_then(|v| v.as_text()), Some("vibration"));
        assert_eq!(parsed.variable("bearing").and_then(|b| b.field("name")).and_then(|n| n.as_text()), Some("KA04"));
        for (channel, want) in [("ch", "not a signal"), ("m", "expected a vector"), ("c{2}", "char"), ("sa", "struct")]
        {
            let err = read(fixture, &bytes, channel).unwrap_err();
            assert!(matches!(err, FormatError::NotASignal { .. }), "{fixture} {channel}: {err}");
            assert!(err.to_string().contains(want), "{fixture} {channel}: {err}");
        }
        let channels = list_channels_bytes(fixture, &bytes, &ReadLimits::default()).unwrap();
        for listed in ["d", "lg", "m", "c{1}", "bearing.gs", "sa(2).Data"] {
            assert!(channels.iter().any(|c| c == listed), "{fixture}: {listed} not in {channels:?}");
        }
    }
}

#[test]
fn both_byte_orders_and_header_styles_read_the_same() {
    let signal = [0.5, -1.25, 1e-300, f64::MAX, -0.0];
    let mut results = Vec::new();
    for mat in [Mat::LE, Mat::BE, Mat { big_endian: true, small: false }, Mat { big_endian: false, small: false }] {
        for header in [MATLAB_HEADER, SCIPY_HEADER] {
            let inner = mat.structure(
                "",
                &["Name", "Data"],
                &[
                    vec![mat.chars("", "a"), mat.doubles("", &signal)],
                    vec![mat.chars("", "bé"), mat.doubles_as_int16("", &[-7, 300])],
                ],
            );
            let elements = vec![
                mat.doubles("x", &signal),
                mat.compressed(&mat.doubles_as_int16("k", &[-2, 0, 32767])),
                mat.structure("s", &["a", "longer_field"], &[vec![mat.doubles("", &[1.0]), inner]]),
                mat.cell("c", &[mat.chars("", "é"), mat.doubles("", &[9.0, 8.0])]),
            ];
            let bytes = mat.file(header, &elements);
            let parsed =
                parse_mat("t.mat", &bytes, &ReadLimits::default()).unwrap_or_else(|e| panic!("{mat:?} {header}: {e}"));
            assert_eq!(parsed.header_text, header);
            let got: Vec<Vec<f64>> = ["x", "k", "s.longer_field(2).Data", "s.longer_field(1).Data", "c{2}"]
                .iter()
                .map(|c| read("t.mat", &bytes, c).unwrap_or_else(|e| panic!("{mat:?} {c}: {e}")))
                .collect();
            let name = parsed.variable("s").and_then(|s| s.field("longer_field")).map(|v| format!("{v:?}")).unwrap();
            assert!(name.contains("\"bé\""), "{name}");
            results.push(got);
        }
    }
    assert_eq!(results[0][0], signal.to_vec());
    assert_eq!(results[0][1], vec![-2.0, 0.0, 32767.0]);
    assert_eq!(results[0][2], vec![-7.0, 300.0]);
    assert_eq!(results[0][4], vec![9.0, 8.0]);
    for (i, r) in results.iter().enumerate() {
        assert_eq!(r, &results[0], "variant {i}");
    }
}

#[test]
fn sparse_is_a_clear_unsupported_error() {
    let mat = Mat::LE;
    let sparse = mat.matrix(CLASS_SPARSE, 0, &[3, 3], "sp", &mat.element(MI_INT32, &[0; 12]));
    let bytes = mat.file(MATLAB_HEADER, &[sparse, mat.doubles("x", &[1.0, 2.0])]);
    let err = read("sp.mat", &bytes, "sp").unwrap_err();
    assert!(matches!(&err, FormatError::Unsupported { what, .. } if what.contains("sparse")), "{err}");
    // The sparse variable does not stop the rest of the file from being read.
    assert_eq!(read("sp.mat", &bytes, "x").unwrap(), vec![1.0, 2.0]);
}

#[test]
fn truncated_file_is_a_truncated_error_at_every_cut() {
    let bytes = std::fs::read(Path::new(FIXTURES).join("classes.mat")).unwrap();
    // `sa` is the last variable, so every cut loses part of it.
    for cut in (0..bytes.len()).step_by(7) {
        let err = read("cut.mat", &bytes[..cut], "sa(2).Data").unwrap_err();
        match err {
            FormatError::Truncated { ref file, .. } => assert_eq!(file, "cut.mat"),
            // A cut exactly between two variables leaves a shorter valid file without `sa`.
            FormatError::ChannelNotFound { .. } if cut % 8 == 0 => {}
            other => panic!("cut at {cut}: {other}"),
        }
    }
    let err = read("cut.mat", &bytes[..100], "d").unwrap_err();
    assert!(matches!(err, FormatError::Truncated { offset: 0, needed: 128, available: 100, .. }), "{err}");
}

#[test]
fn corrupt_zlib_stream_is_a_corrupt_error() {
    let mat = Mat::LE;
    let mut element = mat.compressed(&mat.doubles("x", &(0..2000).map(f64::from).collect::<Vec<_>>()));
    let middle = element.len() / 2;
    for b in &mut element[middle..middle + 16] {
        *b ^= 0x5a;
    }
    let bytes = mat.file(MATLAB_HEADER, &[element]);
    let err = read("z.mat", &bytes, "x").unwrap_err();
    assert!(matches!(&err, FormatError::Corrupt { file, .. } if file == "z.mat"), "{err}");
}

#[test]
fn compressed_element_past_the_limit_is_refused() {
    let mat = Mat::LE;
    // 8 MB of zeros compresses to a few KB.
    let zeros = vec![0.0; 1 << 20];
    let bytes = mat.file(MATLAB_HEADER, &[mat.compressed(&mat.doubles("x", &zeros))]);
    assert!(bytes.len() < 64 << 10, "{} bytes", bytes.len());
    let limits = ReadLimits { max_element_bytes: 1 << 20, ..ReadLimits::default() };
    let opts = ReadOptions { channel: Some("x".into()), limits };
    let err = read_recording_bytes("bomb.mat", &bytes, &opts).unwrap_err();
    // Refused on the size its tag declares (the matrix tag, its header and the data), before inflating it.
    match err {
        FormatError::LimitExceeded { declared, limit, .. } => assert_eq!((declared, limit), ((8 << 20) + 56, 1 << 20)),
        other => panic!("{other}"),
    }
    // Two elements each under the per-element cap but together over the per-file cap.
    let two = mat
        .file(MATLAB_HEADER, &[mat.compressed(&mat.doubles("a", &zeros)), mat.compressed(&mat.doubles("b", &zeros))]);
    let limits = ReadLimits { max_element_bytes: 9 << 20, max_decompressed_bytes: 12 << 20, ..ReadLimits::default() };
    let err = read_recording_bytes("two.mat", &two, &ReadOptions { channel: Some("a".into()), limits }).unwrap_err();
    assert!(matches!(&err, FormatError::LimitExceeded { what, .. } if what.contains("all compressed")), "{err}");
    // Within the limits the same file reads.
    assert_eq!(read("bomb.mat", &bytes, "x").unwrap().len(), 1 << 20);
}

/// The element of a double array `x` of `samples` x 1 values whose data are `zeros` zero bytes (fewer than the
/// dimensions say when the stream is cut short), compressed with a sync flush right after the array's header so
/// that the stream can be cut there.
fn bomb(samples: u32, zeros: usize) -> (Vec<u8>, usize) {
    let data_bytes = samples * 8;
    let mut header = Vec::new();
    for word in [14, 48 + data_bytes, 6, 8, 6, 0, 5, 8, samples, 1, (1 << 16) | 1, u32::from(b'x'), 9, data_bytes] {
        header.extend(word.to_le_bytes());
    }
    let mut encoder = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::best());
    encoder.write_all(&header).unwrap();
    encoder.flush().unwrap();
    let header_end = encoder.get_ref().len();
    encoder.write_all(&vec![0; zeros]).unwrap();
    (encoder.finish().unwrap(), header_end)
}

/// The probe's bomb: a compressed element declaring a 201,326,592 x 1 double array (1.5 GiB of zeros). With the
/// default limits it is refused on the element's declared size, with a larger element budget on the array's
/// dimensions against `max_samples`, naming the file (and the array); either way after inflating at most its
/// 56-byte header: the same element cut right after the header gives the same errors, where inflating any further
/// would have met the end of its stream.
#[test]
fn a_decompression_bomb_is_refused_after_its_header() {
    let mat = Mat::LE;
    let samples = 201_326_592u32;
    let (stream, header_end) = bomb(samples, 16 << 20);
    assert!(stream.len() < 64 << 10, "{} bytes", stream.len());
    let element_bytes = 8 + 48 + 8 * u64::from(samples);
    let defaults = ReadLimits::default();
    let cases = [
        (defaults.clone(), "inflated size of one compressed element", element_bytes, defaults.max_element_bytes),
        (
            ReadLimits { max_element_bytes: 4 << 30, max_decompressed_bytes: 4 << 30, ..defaults.clone() },
            "number of values in array 'x'",
            u64::from(samples),
            defaults.max_samples as u64,
        ),
        (
            ReadLimits {
                max_samples: 4_000_000,
                max_element_bytes: 4 << 30,
                max_decompressed_bytes: 4 << 30,
                ..defaults
            },
            "number of values in array 'x'",
            u64::from(samples),
            4_000_000,
        ),
    ];
    for (what, stream) in [("whole", &stream[..]), ("cut after the header", &stream[..header_end])] {
        let bytes = mat.file(MATLAB_HEADER, &[mat.element(MI_COMPRESSED, stream)]);
        for (limits, says, want_declared, want_limit) in &cases {
            let opts = ReadOptions { channel: Some("x".into()), limits: limits.clone() };
            let err = read_recording_bytes("bomb.mat", &bytes, &opts).unwrap_err();
            match &err {
                FormatError::LimitExceeded { file, what: limit_what, declared, limit } => {
                    assert_eq!((file.as_str(), declared, limit), ("bomb.mat", want_declared, want_limit), "{what}");
                    assert!(limit_what.contains(says), "{what}: {limit_what}");
                }
                other => panic!("{what}, {limits:?}: {other}"),
            }
            assert!(err.to_string().starts_with("bomb.mat: "), "{err}");
        }
    }
    // An array within the limits still reads when its stream is whole; cut, its stream does not inflate.
    let (small, header_end) = bomb(1000, 8000);
    let whole = mat.file(MATLAB_HEADER, &[mat.element(MI_COMPRESSED, &small)]);
    assert_eq!(read("ok.mat", &whole, "x").unwrap(), vec![0.0; 1000]);
    let cut = mat.file(MATLAB_HEADER, &[mat.element(MI_COMPRESSED, &small[..header_end])]);
    let err = read("cut.mat", &cut, "x").unwrap_err();
    assert!(matches!(&err, FormatError::Corrupt { reason, .. } if reason.contains("incomplete")), "{err}");
}

/// Sizes that disagree with the dimensions are refused before the data they claim is inflated.
#[test]
fn compressed_sizes_are_checked_against_the_dimensions() {
    let mat = Mat::LE;
    // The data element claims 1 GiB for 10 values: refused at its tag.
    let lying = mat.matrix(CLASS_DOUBLE, 0, &[10, 1], "x", &[mat.u32(MI_DOUBLE), mat.u32(1 << 30)].concat());
    let err = read("lying.mat", &mat.file(MATLAB_HEADER, &[mat.compressed(&lying)]), "x").unwrap_err();
    assert!(
        matches!(&err, FormatError::Corrupt { reason, .. } if reason.contains("10 values declares 1073741824 bytes")),
        "{err}"
    );
    // The matrix claims more than the per-element budget: refused at its first tag.
    let mut big = mat.doubles("x", &[1.0; 4]);
    big[4..8].copy_from_slice(&mat.u32(3 << 30));
    let err = read("big.mat", &mat.file(MATLAB_HEADER, &[mat.compressed(&big)]), "x").unwrap_err();
    assert!(matches!(err, FormatError::LimitExceeded { declared, .. } if declared == (3 << 30) + 8), "{err}");
    // An array nested in a cell in a struct is refused on its own dimensions, before its data is inflated.
    let nested = mat.structure("s", &["c"], &[vec![mat.cell("", &[mat.doubles("x", &[0.0; 2000])])]]);
    let bytes = mat.file(MATLAB_HEADER, &[mat.compressed(&nested)]);
    let opts =
        ReadOptions { channel: Some("s.c{1}".into()), limits: ReadLimits { max_samples: 1000, ..Default::default() } };
    let err = read_recording_bytes("nested.mat", &bytes, &opts).unwrap_err();
    assert!(
        matches!(&err, FormatError::LimitExceeded { what, declared: 2000, .. } if what.contains("array 'x'")),
        "{err}"
    );
    // A nested matrix claiming more than the matrix holding it is a truncation.
    let mut overrun = mat.cell("c", &[mat.doubles("x", &[1.0, 2.0])]);
    let at = overrun.len() - 72; // the nested double array: tag, flags, dims, name, 2 values
    overrun[at + 4..at + 8].copy_from_slice(&mat.u32(1 << 20));
    let err = read("overrun.mat", &mat.file(MATLAB_HEADER, &[mat.compressed(&overrun)]), "c{1}").unwrap_err();
    assert!(matches!(err, FormatError::Truncated { .. }), "{err}");
}

#[test]
fn struct_nested_past_the_limit_is_refused() {
    let mat = Mat::LE;
    let limits = ReadLimits { max_depth: 8, ..ReadLimits::default() };
    let path = |depth: usize| format!("deep{}", ".inner".repeat(depth - 1));
    let ok = mat.file(MATLAB_HEADER, &[nested_struct(&mat, 8)]);
    let opts = ReadOptions { channel: Some(path(8)), limits: limits.clone() };
    assert_eq!(read_recording_bytes("ok.mat", &ok, &opts).unwrap().samples, vec![1.0, 2.0, 3.0]);
    let deep = mat.file(MATLAB_HEADER, &[mat.compressed(&nested_struct(&mat, 9))]);
    let opts = ReadOptions { channel: Some(path(9)), limits };
    let err = read_recording_bytes("deep.mat", &deep, &opts).unwrap_err();
    assert!(matches!(err, FormatError::LimitExceeded { declared: 9, limit: 8, .. }), "{err}");
    // The default limit holds against a nesting far deeper than any real file, without exhausting the stack.
    let very_deep = mat.file(MATLAB_HEADER, &[nested_struct(&mat, 5000)]);
    let err = read("v.mat", &very_deep, "deep").unwrap_err();
    assert!(matches!(err, FormatError::LimitExceeded { limit: 32, .. }), "{err}");
}

#[test]
fn declared_sizes_beyond_the_data_are_refused_before_allocating() {
    let mat = Mat::LE;
    // A cell claiming 2^31 elements in a few bytes.
    let cell = mat.matrix(CLASS_CELL, 0, &[1 << 15, 1 << 16], "c", &[]);
    let err = read("c.mat", &mat.file(MATLAB_HEADER, &[cell]), "c{1}").unwrap_err();
    assert!(matches!(err, FormatError::Truncated { .. }), "{err}");
    // A struct of no fields takes no bytes per element, so 2^32 elements fit in a few bytes.
    let names = [mat.element(MI_INT32, &mat.u32(8)), mat.element(MI_INT8, &[])].concat();
    let empty_struct = mat.matrix(CLASS_STRUCT, 0, &[65_536, 65_536], "e", &names);
    let err = read("e.mat", &mat.file(MATLAB_HEADER, &[empty_struct]), "e").unwrap_err();
    assert!(matches!(&err, FormatError::LimitExceeded { what, .. } if what.contains("arrays")), "{err}");
    // A numeric array whose dimensions do not match its data.
    let lying = mat.matrix(CLASS_DOUBLE, 0, &[100, 1], "x", &mat.element(MI_DOUBLE, &[0; 16]));
    let err = read("x.mat", &mat.file(MATLAB_HEADER, &[lying]), "x").unwrap_err();
    assert!(matches!(err, FormatError::Corrupt { .. }), "{err}");
    // A signal longer than max_samples.
    let bytes = mat.file(MATLAB_HEADER, &[mat.doubles("x", &[0.0; 1000])]);
    let opts = ReadOptions { channel: Some("x".into()), limits: ReadLimits { max_samples: 999, ..Default::default() } };
    let err = read_recording_bytes("long.mat", &bytes, &opts).unwrap_err();
    assert!(matches!(err, FormatError::LimitExceeded { declared: 1000, limit: 999, .. }), "{err}");
}

#[test]
fn nan_empty_and_wrong_channel_are_typed_errors() {
    let mat = Mat::LE;
    let bytes = mat.file(
        MATLAB_HEADER,
        &[mat.doubles("good", &[1.0, 2.0]), mat.doubles("bad", &[0.0, 1.0, f64::NAN]), mat.doubles("none", &[])],
    );
    let err = read("n.mat", &bytes, "bad").unwrap_err();
    assert!(matches!(&err, FormatError::NonFiniteSample { index: 2, channel, .. } if channel == "bad"), "{err}");
    let err = read("n.mat", &bytes, "none").unwrap_err();
    assert!(matches!(err, FormatError::EmptySignal { .. }), "{err}");
    let err = read("n.mat", &bytes, "vibration").unwrap_err();
    match &err {
        FormatError::ChannelNotFound { file, channel, available } => {
            assert_eq!((file.as_str(), channel.as_str()), ("n.mat", "vibration"));
            assert_eq!(available, &["good", "bad"]);
        }
        other => panic!("{other}"),
    }
    // No default among several signals: the error lists them.
    let err = read_recording_bytes("n.mat", &bytes, &ReadOptions::default()).unwrap_err();
    assert!(matches!(err, FormatError::ChannelRequired { .. }), "{err}");
}

#[test]
fn unknown_kind_names_the_file() {
    let err = read_recording_bytes("photo.jpg", b"\xff\xd8\xff\xe0 JFIF", &ReadOptions::default()).unwrap_err();
    assert!(matches!(&err, FormatError::UnknownKind { file } if file == "photo.jpg"), "{err}");
    assert!(err.to_string().contains("photo.jpg"));
    // A .mat extension on something that is not one is corrupt, not unknown.
    let err = read_recording_bytes("fake.mat", &[b'x'; 200], &ReadOptions::default()).unwrap_err();
    assert!(matches!(err, FormatError::Corrupt { offset: 0, .. }), "{err}");
    let mut v73 = b"MATLAB 7.3 MAT-file, Platform: GLNXA64".to_vec();
    v73.resize(512, 0);
    let err = read_recording_bytes("v73.mat", &v73, &ReadOptions::default()).unwrap_err();
    assert!(matches!(err, FormatError::Unsupported { .. }), "{err}");
}
