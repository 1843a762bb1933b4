//! The shared data sets: the CWRU manifest and every file in it, and the Paderborn-layout files. They are not in
//! the repository: `tests/shared_data` finds them through `SPALL_CWRU_DIR`, and a test without them is skipped.
//!
//! Sample counts, speeds and first/last samples below were read once with `scipy.io.loadmat` (scipy 1.x) and are
//! written here as known facts about the files.

mod shared_data;

use spall::domain::FaultLabel;
use spall::formats::manifest::{Manifest, ManifestError};
use spall::formats::{
    list_channels, read_recording, FileFormat, FormatError, Layout, PaderbornDamage, ReadLimits, ReadOptions,
};

/// (file, DE samples, X<no>RPM, first DE sample, last DE sample), from scipy.
const CWRU_FACTS: [(&str, usize, f64, f64, f64); 37] = [
    ("12k_Drive_End_B007_0_118.mat", 122571, 1796.0, -0.0027613972055888225, 0.021116566866267464),
    ("12k_Drive_End_B007_1_119.mat", 121410, 1772.0, -0.07212119760479042, -0.03898443113772455),
    ("12k_Drive_End_B007_2_120.mat", 121556, 1748.0, -0.3144744111776447, 0.05685229540918164),
    ("12k_Drive_End_B007_3_121.mat", 121556, 1722.0, 0.09031393213572854, -0.01835516966067864),
    ("12k_Drive_End_B014_0_185.mat", 121846, 1796.0, -0.46781317365269465, 0.17786646706586826),
    ("12k_Drive_End_B014_1_186.mat", 122136, 1772.0, 0.005522794411177645, 0.02014195608782435),
    ("12k_Drive_End_B014_2_187.mat", 121991, 1749.0, 0.06887249500998004, 0.2160387225548902),
    ("12k_Drive_End_B014_3_188.mat", 122136, 1724.0, 0.1054203992015968, 0.5620255489021956),
    ("12k_Drive_End_B021_0_222.mat", 121991, 1796.0, -0.007959321357285429, -0.023065788423153693),
    ("12k_Drive_End_B021_1_223.mat", 121701, 1774.0, 0.23000814371257486, 0.0805678243512974),
    ("12k_Drive_End_B021_2_224.mat", 122136, 1754.0, 0.25404854291417167, 0.20856670658682636),
    ("12k_Drive_End_B021_3_225.mat", 122136, 1729.0, 0.07244606786427145, -0.0523041117764471),
    ("12k_Drive_End_IR007_0_105.mat", 121265, 1797.0, -0.08300435129740519, 0.26736822355289425),
    ("12k_Drive_End_IR007_1_106.mat", 121991, 1772.0, -0.2776016367265469, 0.0188424750499002),
    ("12k_Drive_End_IR007_2_107.mat", 122136, 1748.0, -0.09323776447105789, -0.04044634730538922),
    ("12k_Drive_End_IR007_3_108.mat", 122917, 1721.0, 0.2226985628742515, 0.1705568862275449),
    ("12k_Drive_End_IR014_0_169.mat", 121846, 1796.0, -0.22383560878243514, 0.0030862674650698604),
    ("12k_Drive_End_IR014_1_170.mat", 121846, 1774.0, -0.04044634730538922, -0.013482115768463074),
    ("12k_Drive_End_IR014_2_171.mat", 121846, 1752.0, -0.02663936127744511, -0.1302729740518962),
    ("12k_Drive_End_IR014_3_172.mat", 121701, 1728.0, -0.009908542914171658, -0.12003956087824351),
    ("12k_Drive_End_IR021_0_209.mat", 122136, 1797.0, 1.1894312375249503, 0.08649670658682634),
    ("12k_Drive_End_IR021_1_210.mat", 121556, 1774.0, 0.1713690618762475, -0.043045309381237525),
    ("12k_Drive_End_IR021_2_211.mat", 121846, 1752.0, -0.40202694610778444, -0.2781701596806387),
    ("12k_Drive_End_IR021_3_212.mat", 121991, 1728.0, -0.2062926147704591, -0.6761362275449102),
    ("12k_Drive_End_OR007@6_0_130.mat", 121991, 1796.0, 0.008527844311377245, -0.10274021956087824),
    ("12k_Drive_End_OR007@6_1_131.mat", 122426, 1773.0, -0.1104558882235529, 0.14700379241516967),
    ("12k_Drive_End_OR007@6_2_132.mat", 121410, 1750.0, -0.02964441117764471, -1.078569261477046),
    ("12k_Drive_End_OR007@6_3_133.mat", 122571, 1725.0, -0.1084254491017964, 0.028832235528942117),
    ("12k_Drive_End_OR014@6_0_197.mat", 121846, 1796.0, 0.0022735329341317364, -0.0262674251497006),
    ("12k_Drive_End_OR014@6_1_198.mat", 122136, 1772.0, 0.1462368862275449, -0.017985269461077844),
    ("12k_Drive_End_OR014@6_2_199.mat", 121846, 1749.0, 0.16682047904191616, -0.03174826347305389),
    ("12k_Drive_End_OR014@6_3_200.mat", 121991, 1723.0, -0.15443784431137725, -0.06641964071856288),
    ("12k_Drive_End_OR021@6_0_234.mat", 122426, 1796.0, 0.10436457085828342, -0.5863908183632734),
    ("12k_Drive_End_OR021@6_1_235.mat", 121991, 1771.0, -0.025989620758483035, -0.19410998003992017),
    ("12k_Drive_End_OR021@6_2_236.mat", 122281, 1748.0, -0.08771497005988023, -0.3630425149700599),
    ("12k_Drive_End_OR021@6_3_237.mat", 121991, 1721.0, -0.27613972055888225, 0.12954201596806386),
    ("normal_0_97.mat", 243938, 1796.0, 0.05319692307692307, 0.04693846153846153),
];

#[test]
fn cwru_manifest_loads_and_every_file_reads_with_its_true_length() {
    let Some(cwru) = shared_data::cwru() else { return };
    let manifest = Manifest::load(&cwru.join("MANIFEST.csv")).unwrap();
    assert_eq!(manifest.entries.len(), CWRU_FACTS.len());
    assert_eq!(manifest.extra_columns, vec!["load_hp", "fault_diameter_in", "outer_race_position_oclock", "bearing"]);
    for entry in &manifest.entries {
        let (_, count, rpm, first, last) = *CWRU_FACTS
            .iter()
            .find(|f| f.0 == entry.file)
            .unwrap_or_else(|| panic!("{} not in the known facts", entry.file));
        let rec = manifest.load_recording(entry, &ReadLimits::default()).unwrap();
        assert_eq!(rec.samples.len(), count, "{}", entry.file);
        assert_eq!((rec.samples[0], rec.samples[count - 1]), (first, last), "{}", entry.file);
        assert_eq!(rec.shaft_speed.unwrap().rpm(), rpm, "{}", entry.file);
        assert_eq!((rec.format, rec.layout), (FileFormat::Mat, Layout::Cwru));
        assert_eq!(rec.channel, entry.channel.clone().unwrap());
        let rate = if entry.file == "normal_0_97.mat" { 48_000.0 } else { 12_000.0 };
        assert_eq!(rec.sample_rate.unwrap().hz(), rate, "{}", entry.file);
    }
    let normal = manifest.entries.iter().find(|e| e.file == "normal_0_97.mat").unwrap();
    assert_eq!((normal.label, normal.group.as_str()), (FaultLabel::Healthy, "normal"));
    assert_eq!(normal.metadata_value("load_hp"), Some("0"));
}

#[test]
fn cwru_files_alone_default_to_drive_end_and_carry_no_rate() {
    let Some(cwru) = shared_data::cwru() else { return };
    let path = cwru.join("normal_0_97.mat");
    let rec = read_recording(&path, &ReadOptions::default()).unwrap();
    assert_eq!((rec.channel.as_str(), rec.samples.len()), ("X097_DE_time", 243_938));
    assert_eq!(rec.sample_rate, None);
    assert_eq!(rec.shaft_speed.unwrap().rpm(), 1796.0);
    let fan = read_recording(&path, &ReadOptions::with_channel("FE")).unwrap();
    assert_eq!(fan.channel, "X097_FE_time");
    assert_ne!(fan.samples, rec.samples);
    let err = read_recording(&path, &ReadOptions::with_channel("BA")).unwrap_err();
    match err {
        FormatError::ChannelNotFound { channel, available, .. } => {
            assert_eq!(channel, "BA");
            assert!(available.contains(&"X097_FE_time".to_string()), "{available:?}");
        }
        other => panic!("{other}"),
    }
    let channels = list_channels(&cwru.join("12k_Drive_End_B007_0_118.mat"), &ReadLimits::default()).unwrap();
    for c in ["DE", "FE", "BA", "X118_DE_time", "X118_FE_time", "X118_BA_time"] {
        assert!(channels.iter().any(|x| x == c), "{c} not in {channels:?}");
    }
}

#[test]
fn manifest_fills_what_files_lack_and_fails_when_neither_has_it() {
    let Some(cwru) = shared_data::cwru() else { return };
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(cwru.join("normal_0_97.mat"), dir.path().join("n.mat")).unwrap();
    let write = |rows: &str| {
        let path = dir.path().join("m.csv");
        std::fs::write(&path, format!("file,label,group,rpm,sample_rate_hz,channel,note\n{rows}")).unwrap();
        Manifest::load(&path).unwrap()
    };
    let m = write("n.mat,healthy,normal,,,,x\n");
    let err = m.load_recording(&m.entries[0], &ReadLimits::default()).unwrap_err();
    assert!(matches!(&err, ManifestError::Missing { line: 2, what: "sample rate", .. }), "{err}");
    // The file's own RPM variable is used; a manifest speed far from it is a conflict.
    let m = write("n.mat,healthy,normal,,48000,FE,x\n");
    let rec = m.load_recording(&m.entries[0], &ReadLimits::default()).unwrap();
    assert_eq!((rec.sample_rate.unwrap().hz(), rec.shaft_speed.unwrap().rpm()), (48_000.0, 1796.0));
    assert_eq!(rec.channel, "X097_FE_time");
    let m = write("n.mat,healthy,normal,1500,48000,,x\n");
    let err = m.load_recording(&m.entries[0], &ReadLimits::default()).unwrap_err();
    assert!(matches!(&err, ManifestError::Conflict { line: 2, .. }), "{err}");
    let m = write("missing.mat,healthy,normal,1500,48000,,x\n");
    let err = m.load_recording(&m.entries[0], &ReadLimits::default()).unwrap_err();
    assert!(matches!(&err, ManifestError::Recording { line: 2, .. }), "{err}");
    assert!(err.to_string().contains("m.csv") && format!("{:?}", err).contains("missing.mat"), "{err}");
    // A wrong channel in the manifest surfaces the file's list of channels.
    let m = write("n.mat,healthy,normal,,48000,X999_DE_time,x\n");
    let err = m.load_recording(&m.entries[0], &ReadLimits::default()).unwrap_err();
    let ManifestError::Recording { source, .. } = err else { panic!("{err}") };
    assert!(matches!(*source, FormatError::ChannelNotFound { .. }), "{source}");
}

#[test]
fn content_hash_follows_the_manifest_and_the_file_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("manifest.csv");
    std::fs::write(&path, "file,label,group,rpm,sample_rate_hz,channel\na.csv,healthy,g,1500,1000,\n").unwrap();
    std::fs::write(dir.path().join("a.csv"), "1\n2\n").unwrap();
    let manifest = Manifest::load(&path).unwrap();
    let first = manifest.content_hash().unwrap();
    assert_eq!(first.len(), 64);
    assert_eq!(manifest.content_hash().unwrap(), first);
    std::fs::write(dir.path().join("a.csv"), "1\n2\n3\n").unwrap();
    let grown = manifest.content_hash().unwrap();
    assert_ne!(grown, first);
    std::fs::write(&path, "file,label,group,rpm,sample_rate_hz,channel\na.csv,healthy,h,1500,1000,\n").unwrap();
    assert_ne!(Manifest::load(&path).unwrap().content_hash().unwrap(), grown);
}

#[test]
fn paderborn_layout_files_give_condition_code_label_and_signal() {
    let Some(paderborn) = shared_data::paderborn() else { return };
    // (file, code, damage, first vibration_1 sample, last) from scipy; all hold 32,000 samples of vibration_1.
    let facts = [
        ("N15_M07_F10_K099_1", "K099", PaderbornDamage::Healthy, 0.008820933823247749, -0.008522485351857567),
        ("N15_M07_F10_KA99_1", "KA99", PaderbornDamage::OuterRace, 0.0024370998748669145, -0.00992299725047022),
        ("N15_M07_F10_KI99_1", "KI99", PaderbornDamage::InnerRace, -0.04987381042379163, -0.028622264816401274),
    ];
    for (name, code, damage, first, last) in facts {
        let path = paderborn.join(format!("{name}.mat"));
        let rec = read_recording(&path, &ReadOptions::default()).unwrap();
        assert_eq!((rec.layout, rec.channel.as_str()), (Layout::Paderborn, "vibration_1"));
        assert_eq!(rec.samples.len(), 32_000, "{name}");
        assert_eq!((rec.samples[0], rec.samples[31_999]), (first, last), "{name}");
        assert_eq!(rec.sample_rate.unwrap().hz(), 64_000.0);
        assert_eq!(rec.shaft_speed.unwrap().rpm(), 1500.0);
        assert_eq!((rec.torque_nm, rec.radial_load_n), (Some(0.7), Some(1000.0)));
        let bearing = rec.paderborn.clone().unwrap();
        assert_eq!((bearing.bearing_code.as_str(), bearing.damage, bearing.measurement), (code, damage, 1));
        assert_eq!(rec.label_hint, damage.fault_label());
        // Other Y entries by name, at their own raster's rate; the same by MATLAB path.
        let force = read_recording(&path, &ReadOptions::with_channel("force")).unwrap();
        assert_eq!((force.samples.len(), force.sample_rate.unwrap().hz()), (2_000, 4_000.0));
        let by_path = read_recording(&path, &ReadOptions::with_channel(format!("{name}.Y(7).Data"))).unwrap();
        assert_eq!(by_path.samples, rec.samples);
        let err = read_recording(&path, &ReadOptions::with_channel("vibration_2")).unwrap_err();
        match err {
            FormatError::ChannelNotFound { available, .. } => {
                assert_eq!(
                    available[..7],
                    [
                        "force",
                        "phase_current_1",
                        "phase_current_2",
                        "speed",
                        "temp_2_bearing_module",
                        "torque",
                        "vibration_1"
                    ]
                );
            }
            other => panic!("{other}"),
        }
    }
}
