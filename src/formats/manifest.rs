//! The dataset manifest: a CSV file listing recordings with their condition class and physical bearing.
//!
//! Columns `file,label,group,rpm,sample_rate_hz,channel` come first and are required in the header (in any order);
//! every other column is kept as metadata, in the header's order. `file` is relative to the manifest's folder.
//! `rpm`, `sample_rate_hz` and `channel` may be empty when the file carries them. Labels are `healthy`,
//! `outer_race`, `inner_race`, `ball`. `group` names one physical bearing: a data split must never divide a group.
//!
//! When a file and its manifest row both state the sample rate they must agree (relative difference at most
//! [`RATE_TOLERANCE`]); for speed the row may differ from the file's own tachometer reading by [`RPM_TOLERANCE`],
//! and the file's reading is used.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use super::{read_recording, FormatError, ReadLimits, ReadOptions, Recording};
use crate::bearing::BearingGeometry;
use crate::domain::{FaultLabel, SampleRate, ShaftSpeed};

/// The standard columns, in the order the writer puts them.
pub const COLUMNS: [&str; 6] = ["file", "label", "group", "rpm", "sample_rate_hz", "channel"];

/// Largest relative difference accepted between a file's sample rate and its manifest row's.
pub const RATE_TOLERANCE: f64 = 1e-9;
/// Largest relative difference accepted between a file's shaft speed and its manifest row's (a nominal speed in
/// the row against a measured one in the file).
pub const RPM_TOLERANCE: f64 = 0.01;

/// Errors from a manifest. Each names the manifest; row errors also the line (1-based, the header is line 1).
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    #[error("{manifest}: cannot read: {source}")]
    Io {
        manifest: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{manifest}: cannot write: {source}")]
    Write {
        manifest: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{manifest}: line {line}: not valid CSV: {reason}")]
    Csv { manifest: String, line: u64, reason: String },
    #[error("{manifest}: header has no '{column}' column")]
    MissingColumn { manifest: String, column: &'static str },
    #[error("{manifest}: header names column '{column}' twice")]
    DuplicateColumn { manifest: String, column: String },
    #[error("{manifest}: line {line}: {fields} fields, the header has {expected}")]
    FieldCount { manifest: String, line: u64, fields: usize, expected: usize },
    #[error("{manifest}: line {line}, column '{column}': '{value}' {reason}")]
    Field { manifest: String, line: u64, column: String, value: String, reason: String },
    #[error("{manifest}: line {line}: {source}")]
    Recording {
        manifest: String,
        line: u64,
        #[source]
        source: Box<FormatError>,
    },
    #[error("{manifest}: line {line}: {file} states no {what} and neither does the manifest")]
    Missing { manifest: String, line: u64, file: String, what: &'static str },
    #[error("{manifest}: line {line}: {file} says {what} {file_value} but the manifest says {manifest_value}")]
    Conflict { manifest: String, line: u64, file: String, what: &'static str, file_value: f64, manifest_value: f64 },
}

/// One row of a manifest.
#[derive(Debug, Clone, PartialEq)]
pub struct ManifestEntry {
    /// Line of the row in the manifest (0 for rows made in code).
    pub line: u64,
    /// As written in the manifest, relative to its folder.
    pub file: String,
    pub label: FaultLabel,
    pub group: String,
    pub shaft_speed: Option<ShaftSpeed>,
    pub sample_rate: Option<SampleRate>,
    pub channel: Option<String>,
    /// Extra columns as (column, value), in the manifest's column order; empty values kept as "".
    pub metadata: Vec<(String, String)>,
}

impl ManifestEntry {
    pub fn new(file: impl Into<String>, label: FaultLabel, group: impl Into<String>) -> Self {
        Self {
            line: 0,
            file: file.into(),
            label,
            group: group.into(),
            shaft_speed: None,
            sample_rate: None,
            channel: None,
            metadata: Vec::new(),
        }
    }

    pub fn metadata_value(&self, column: &str) -> Option<&str> {
        self.metadata.iter().find(|(c, _)| c == column).map(|(_, v)| v.as_str())
    }
}

/// A parsed manifest.
#[derive(Debug, Clone, PartialEq)]
pub struct Manifest {
    /// The manifest file (used in errors and for the content hash).
    pub path: PathBuf,
    /// The folder `file` paths are relative to.
    pub root: PathBuf,
    /// Extra columns in header order.
    pub extra_columns: Vec<String>,
    pub entries: Vec<ManifestEntry>,
}

impl Manifest {
    /// Read and parse the manifest at `path`.
    pub fn load(path: &Path) -> Result<Self, ManifestError> {
        let bytes =
            std::fs::read(path).map_err(|source| ManifestError::Io { manifest: path.display().to_string(), source })?;
        let root = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::parse(path, &root, &bytes)
    }

    /// Parse manifest text; `path` is used in errors, `root` is the folder the files are relative to.
    pub fn parse(path: &Path, root: &Path, bytes: &[u8]) -> Result<Self, ManifestError> {
        let manifest = path.display().to_string();
        let csv_err = |e: csv::Error| ManifestError::Csv {
            manifest: manifest.clone(),
            line: e.position().map_or(0, csv::Position::line),
            reason: e.to_string(),
        };
        let mut reader =
            csv::ReaderBuilder::new().has_headers(false).flexible(true).trim(csv::Trim::All).from_reader(bytes);
        let mut records = reader.records();
        let header = match records.next() {
            Some(record) => record.map_err(csv_err)?,
            None => return Err(ManifestError::MissingColumn { manifest, column: COLUMNS[0] }),
        };
        let layout = HeaderLayout::new(&manifest, header.iter().map(str::to_string).collect())?;
        let mut entries = Vec::new();
        for record in records {
            let record = record.map_err(csv_err)?;
            if !record.iter().all(str::is_empty) {
                entries.push(layout.entry(&manifest, &record)?);
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            root: root.to_path_buf(),
            extra_columns: layout.extra.iter().map(|&i| layout.header[i].clone()).collect(),
            entries,
        })
    }

    /// The bearing a row states: its `geometry` column (a preset or `Z,ball_mm,pitch_mm[,contact_deg]`, see
    /// [`BearingGeometry::parse`]), else its free-text `bearing` column when that names `Z=<n>`, `ball <d> mm` and
    /// `pitch <d> mm` as CWRU's manifest does ([`BearingGeometry::from_description`]); `None` when it states none.
    pub fn entry_bearing(&self, entry: &ManifestEntry) -> Result<Option<BearingGeometry>, ManifestError> {
        let column = |name: &str| entry.metadata_value(name).map(str::trim).filter(|t| !t.is_empty());
        let bad = |column: &str, value: &str, e: crate::bearing::BearingError| ManifestError::Field {
            manifest: self.path.display().to_string(),
            line: entry.line,
            column: column.to_string(),
            value: value.to_string(),
            reason: e.to_string(),
        };
        if let Some(text) = column("geometry") {
            return BearingGeometry::parse(text).map(Some).map_err(|e| bad("geometry", text, e));
        }
        match column("bearing") {
            Some(text) => BearingGeometry::from_description(text).map_err(|e| bad("bearing", text, e)),
            None => Ok(None),
        }
    }

    /// Where an entry's file is.
    pub fn entry_path(&self, entry: &ManifestEntry) -> PathBuf {
        self.root.join(&entry.file)
    }

    /// Read an entry's recording, taking the sample rate and speed from the manifest where the file has none.
    pub fn load_recording(&self, entry: &ManifestEntry, limits: &ReadLimits) -> Result<Recording, ManifestError> {
        let manifest = self.path.display().to_string();
        let path = self.entry_path(entry);
        let file = path.display().to_string();
        let opts = ReadOptions { channel: entry.channel.clone(), limits: limits.clone() };
        let mut recording = read_recording(&path, &opts).map_err(|source| ManifestError::Recording {
            manifest: manifest.clone(),
            line: entry.line,
            source: Box::new(source),
        })?;
        let conflict = |what, file_value, manifest_value| ManifestError::Conflict {
            manifest: manifest.clone(),
            line: entry.line,
            file: file.clone(),
            what,
            file_value,
            manifest_value,
        };
        match (recording.sample_rate, entry.sample_rate) {
            (Some(own), Some(listed)) if relative_difference(own.hz(), listed.hz()) > RATE_TOLERANCE => {
                return Err(conflict("sample rate (Hz)", own.hz(), listed.hz()));
            }
            (None, Some(listed)) => recording.sample_rate = Some(listed),
            (None, None) => {
                return Err(ManifestError::Missing { manifest, line: entry.line, file, what: "sample rate" });
            }
            _ => {}
        }
        match (recording.shaft_speed, entry.shaft_speed) {
            (Some(own), Some(listed)) if relative_difference(own.rpm(), listed.rpm()) > RPM_TOLERANCE => {
                return Err(conflict("speed (rpm)", own.rpm(), listed.rpm()));
            }
            (None, Some(listed)) => recording.shaft_speed = Some(listed),
            (None, None) => {
                return Err(ManifestError::Missing { manifest, line: entry.line, file, what: "shaft speed" });
            }
            _ => {}
        }
        Ok(recording)
    }

    /// SHA-256 (lower-case hex) of the manifest's bytes followed by, for each entry in order, its `file` as written,
    /// a NUL and the file's size in bytes as little-endian u64: changes when the list or any listed file's size does.
    pub fn content_hash(&self) -> Result<String, ManifestError> {
        let manifest = self.path.display().to_string();
        let bytes =
            std::fs::read(&self.path).map_err(|source| ManifestError::Io { manifest: manifest.clone(), source })?;
        let mut hasher = Sha256::new();
        hasher.update(&bytes);
        for entry in &self.entries {
            let path = self.entry_path(entry);
            let size = std::fs::metadata(&path)
                .map_err(|source| ManifestError::Recording {
                    manifest: manifest.clone(),
                    line: entry.line,
                    source: Box::new(FormatError::Io { file: path.display().to_string(), source }),
                })?
                .len();
            hasher.update(entry.file.as_bytes());
            hasher.update([0u8]);
            hasher.update(size.to_le_bytes());
        }
        Ok(hasher.finalize().iter().map(|b| format!("{b:02x}")).collect())
    }

    /// The manifest as CSV text: the standard columns, then `extra_columns`; an entry lacking an extra column gets "".
    pub fn to_csv(&self) -> Result<String, ManifestError> {
        let manifest = self.path.display().to_string();
        let mut writer = csv::Writer::from_writer(Vec::new());
        let write_err = |e: csv::Error| ManifestError::Write {
            manifest: manifest.clone(),
            source: std::io::Error::other(e.to_string()),
        };
        let header: Vec<&str> = COLUMNS.iter().copied().chain(self.extra_columns.iter().map(String::as_str)).collect();
        writer.write_record(&header).map_err(write_err)?;
        for entry in &self.entries {
            let mut row = vec![
                entry.file.clone(),
                entry.label.as_str().to_string(),
                entry.group.clone(),
                entry.shaft_speed.map_or(String::new(), |s| rpm_text(s.rpm())),
                entry.sample_rate.map_or(String::new(), |r| r.hz().to_string()),
                entry.channel.clone().unwrap_or_default(),
            ];
            row.extend(self.extra_columns.iter().map(|c| entry.metadata_value(c).unwrap_or("").to_string()));
            writer.write_record(&row).map_err(write_err)?;
        }
        let bytes = writer.into_inner().map_err(|e| ManifestError::Write {
            manifest: manifest.clone(),
            source: std::io::Error::other(e.to_string()),
        })?;
        String::from_utf8(bytes).map_err(|e| ManifestError::Write { manifest, source: std::io::Error::other(e) })
    }

    /// Write the manifest to `self.path`.
    pub fn write(&self) -> Result<(), ManifestError> {
        let text = self.to_csv()?;
        std::fs::write(&self.path, text)
            .map_err(|source| ManifestError::Write { manifest: self.path.display().to_string(), source })
    }
}

/// Where the standard columns are in a manifest's header, and which columns are extra.
struct HeaderLayout {
    header: Vec<String>,
    /// Position of each of [`COLUMNS`].
    standard: [usize; 6],
    /// Positions of the other columns, in header order.
    extra: Vec<usize>,
}

impl HeaderLayout {
    fn new(manifest: &str, header: Vec<String>) -> Result<Self, ManifestError> {
        for (i, column) in header.iter().enumerate() {
            if header[..i].contains(column) {
                return Err(ManifestError::DuplicateColumn { manifest: manifest.to_string(), column: column.clone() });
            }
        }
        let mut standard = [0usize; 6];
        for (slot, column) in standard.iter_mut().zip(COLUMNS) {
            *slot = header
                .iter()
                .position(|h| h == column)
                .ok_or_else(|| ManifestError::MissingColumn { manifest: manifest.to_string(), column })?;
        }
        let extra = (0..header.len()).filter(|i| !standard.contains(i)).collect();
        Ok(Self { header, standard, extra })
    }

    /// One row as an entry, each field parsed and checked.
    fn entry(&self, manifest: &str, record: &csv::StringRecord) -> Result<ManifestEntry, ManifestError> {
        let line = record.position().map_or(0, csv::Position::line);
        if record.len() != self.header.len() {
            let (fields, expected) = (record.len(), self.header.len());
            return Err(ManifestError::FieldCount { manifest: manifest.to_string(), line, fields, expected });
        }
        let field_err = |column: &str, value: &str, reason: String| ManifestError::Field {
            manifest: manifest.to_string(),
            line,
            column: column.to_string(),
            value: value.to_string(),
            reason,
        };
        let get = |k: usize| &record[self.standard[k]];
        if get(0).is_empty() {
            return Err(field_err("file", get(0), "is empty".into()));
        }
        let label = get(1).parse::<FaultLabel>().map_err(|e| field_err("label", get(1), e.to_string()))?;
        if get(2).is_empty() {
            return Err(field_err("group", "", "is empty; every row names its physical bearing".into()));
        }
        let number = |k: usize| -> Result<Option<f64>, ManifestError> {
            let text = get(k);
            if text.is_empty() {
                return Ok(None);
            }
            text.parse::<f64>().map(Some).map_err(|_| field_err(COLUMNS[k], text, "is not a number".into()))
        };
        let shaft_speed = number(3)?
            .map(|rpm| ShaftSpeed::from_rpm(rpm).map_err(|e| field_err("rpm", get(3), e.to_string())))
            .transpose()?;
        let sample_rate = number(4)?
            .map(|hz| SampleRate::new(hz).map_err(|e| field_err("sample_rate_hz", get(4), e.to_string())))
            .transpose()?;
        Ok(ManifestEntry {
            line,
            file: get(0).to_string(),
            label,
            group: get(2).to_string(),
            shaft_speed,
            sample_rate,
            channel: Some(get(5)).filter(|c| !c.is_empty()).map(str::to_string),
            metadata: self.extra.iter().map(|&i| (self.header[i].clone(), record[i].to_string())).collect(),
        })
    }
}

/// Speed is stored in rev/s, so 1797 rpm comes back as 1797.0000000000002; nine decimals of rpm undo that.
fn rpm_text(rpm: f64) -> String {
    ((rpm * 1e9).round() / 1e9).to_string()
}

fn relative_difference(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Manifest, ManifestError> {
        Manifest::parse(Path::new("m.csv"), Path::new("data"), text.as_bytes())
    }

    #[test]
    fn columns_in_any_order_with_metadata_kept_in_order() {
        let m =
            parse("label,file,zeta,group,rpm,sample_rate_hz,channel,alpha\nball,a.mat,z1,B1,1797,12000,,a1\n").unwrap();
        assert_eq!(m.extra_columns, vec!["zeta", "alpha"]);
        let e = &m.entries[0];
        assert_eq!((e.line, e.file.as_str(), e.label, e.group.as_str()), (2, "a.mat", FaultLabel::Ball, "B1"));
        assert_eq!(e.shaft_speed.unwrap().rpm(), 1797.0);
        assert_eq!(e.sample_rate.unwrap().hz(), 12_000.0);
        assert_eq!(e.channel, None);
        assert_eq!(e.metadata, vec![("zeta".into(), "z1".into()), ("alpha".into(), "a1".into())]);
        assert_eq!(m.entry_path(e), Path::new("data").join("a.mat"));
    }

    #[test]
    fn errors_name_line_and_column() {
        let head = "file,label,group,rpm,sample_rate_hz,channel\n";
        let err = parse(&format!("{head}a.mat,healthy,g,1797,12000,\nb.mat,cracked,g,1797,12000,\n")).unwrap_err();
        assert!(matches!(&err, ManifestError::Field { line: 3, column, .. } if column == "label"), "{err}");
        let err = parse(&format!("{head}a.mat,healthy,g,fast,12000,\n")).unwrap_err();
        assert!(matches!(&err, ManifestError::Field { line: 2, column, .. } if column == "rpm"), "{err}");
        let err = parse(&format!("{head}a.mat,healthy,g,1797,-5,\n")).unwrap_err();
        assert!(matches!(&err, ManifestError::Field { line: 2, column, .. } if column == "sample_rate_hz"), "{err}");
        let err = parse(&format!("{head}a.mat,healthy,,1797,12000,\n")).unwrap_err();
        assert!(matches!(&err, ManifestError::Field { line: 2, column, .. } if column == "group"), "{err}");
        let err = parse(&format!("{head}a.mat,healthy,g\n")).unwrap_err();
        assert!(matches!(err, ManifestError::FieldCount { line: 2, fields: 3, expected: 6, .. }), "{err}");
        let err = parse("file,label,rpm,sample_rate_hz,channel\n").unwrap_err();
        assert!(matches!(err, ManifestError::MissingColumn { column: "group", .. }), "{err}");
        assert!(err.to_string().starts_with("m.csv"), "{err}");
    }

    #[test]
    fn rows_state_their_bearing_by_geometry_or_description() {
        let m = parse(
            "file,label,group,rpm,sample_rate_hz,channel,geometry,bearing\n\
             a.mat,ball,g,1797,12000,,9,8,40,\n\
             b.mat,ball,g,1797,12000,,,\"6205-2RS JEM SKF (Z=9, ball 7.94 mm, pitch 39.04 mm)\"\n\
             c.mat,ball,g,1797,12000,,,\"6205-2RS JEM SKF\"\n\
             d.mat,ball,g,1797,12000,,,\"(Z=9.5, ball 7.94 mm, pitch 39.04 mm)\"\n\
             e.mat,ball,g,1797,12000,,9;8;40,\n",
        );
        let err = m.unwrap_err();
        assert!(matches!(err, ManifestError::FieldCount { line: 2, .. }), "an unquoted comma splits the row: {err}");
        let m = parse(
            "file,label,group,rpm,sample_rate_hz,channel,geometry,bearing\n\
             a.mat,ball,g,1797,12000,,\"9,8,40\",\n\
             b.mat,ball,g,1797,12000,,,\"6205-2RS JEM SKF (Z=9, ball 7.94 mm, pitch 39.04 mm)\"\n\
             c.mat,ball,g,1797,12000,,,6205-2RS JEM SKF\n\
             d.mat,ball,g,1797,12000,,,\"(Z=9.5, ball 7.94 mm, pitch 39.04 mm)\"\n\
             e.mat,ball,g,1797,12000,,9x,\n",
        )
        .unwrap();
        let bearing = |i: usize| m.entry_bearing(&m.entries[i]);
        assert_eq!(bearing(0).unwrap(), Some(BearingGeometry::from_mm(9, 8.0, 40.0, 0.0).unwrap()));
        assert_eq!(bearing(1).unwrap(), Some(BearingGeometry::preset("6205-cwru-de").unwrap()));
        assert_eq!(bearing(2).unwrap(), None);
        for (i, column, says) in [(3, "bearing", "Z=9.5"), (4, "geometry", "unknown bearing preset '9x'")] {
            let err = bearing(i).unwrap_err();
            assert!(
                matches!(&err, ManifestError::Field { column: c, line, .. } if c == column && *line == i as u64 + 2),
                "{err}"
            );
            assert!(err.to_string().contains(says), "{err}");
        }
    }

    #[test]
    fn writer_output_parses_back_to_the_same_manifest() {
        let mut a = ManifestEntry::new("sim/or_0001.npy", FaultLabel::OuterRace, "sim-or");
        a.shaft_speed = Some(ShaftSpeed::from_rpm(1797.0).unwrap());
        a.sample_rate = Some(SampleRate::new(64_000.0).unwrap());
        a.metadata = vec![("spall_span_deg".into(), "1.5".into()), ("depth_m".into(), "2.4e-5".into())];
        let mut b = ManifestEntry::new("sim/h, \"quoted\".wav", FaultLabel::Healthy, "real-h");
        b.channel = Some("0".into());
        b.metadata = vec![("depth_m".into(), "0".into())];
        let m = Manifest {
            path: PathBuf::from("m.csv"),
            root: PathBuf::from("data"),
            extra_columns: vec!["spall_span_deg".into(), "depth_m".into()],
            entries: vec![a, b],
        };
        let text = m.to_csv().unwrap();
        assert!(text.contains(",1797,64000,"), "{text}");
        let mut back = parse(&text).unwrap();
        for (i, entry) in back.entries.iter_mut().enumerate() {
            assert_eq!(entry.line, i as u64 + 2);
            entry.line = 0;
        }
        assert_eq!(back.entries[1].metadata_value("spall_span_deg"), Some(""));
        back.entries[1].metadata.retain(|(c, _)| c != "spall_span_deg");
        assert_eq!(back, m);
    }
}
