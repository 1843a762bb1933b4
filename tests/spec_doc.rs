//! `docs/dataset-spec.md` documents every field of the dataset spec: the field names are taken from the types
//! themselves (a spec with every field set, serialised), and each must have a row in its section's table. The
//! structs are written out field by field and the enums matched variant by variant, so a new field or value does not
//! compile until it is added here, and then fails this test until it is documented.

use std::collections::BTreeSet;

use serde_json::Value;
use spall::bearing::{BearingGeometry, BearingGeometryFields, BearingSpec, BearingTable};
use spall::dataset::{DatasetSpec, Draw, GroupSpec, HealthySource, RecordPart, SignalFormat, EXTRA_COLUMNS};
use spall::domain::FaultLabel;
use spall::simulation::{ContactLaw, GrooveConformity, PaderbornCondition, ReducedContact, RigParams, StaticLoadPath};

const DOC: &str = include_str!("../docs/dataset-spec.md");

/// The rows of the table in the section headed `## {heading}`: the first cell of each, without its backticks.
fn documented(heading: &str) -> BTreeSet<String> {
    let start = DOC
        .lines()
        .position(|l| l.strip_prefix("## ") == Some(heading))
        .unwrap_or_else(|| panic!("docs/dataset-spec.md has no section '## {heading}'"));
    DOC.lines()
        .skip(start + 1)
        .take_while(|l| !l.starts_with("## "))
        .filter_map(|l| l.strip_prefix("| `")?.split('`').next().map(str::to_string))
        .collect()
}

/// Every key of `value` and of the objects nested in it, arrays included.
fn keys(value: &Value, out: &mut BTreeSet<String>) {
    match value {
        Value::Object(map) => {
            for (key, nested) in map {
                out.insert(key.clone());
                keys(nested, out);
            }
        }
        Value::Array(items) => items.iter().for_each(|item| keys(item, out)),
        _ => {}
    }
}

fn keys_of(value: &impl serde::Serialize) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    keys(&serde_json::to_value(value).unwrap(), &mut out);
    out
}

fn text_of(value: &impl serde::Serialize) -> String {
    serde_json::to_value(value).unwrap().as_str().unwrap().to_string()
}

fn assert_documented(heading: &str, fields: impl IntoIterator<Item = String>) {
    let rows = documented(heading);
    let missing: Vec<String> = fields.into_iter().filter(|f| !rows.contains(f)).collect();
    assert!(missing.is_empty(), "docs/dataset-spec.md, section '{heading}', has no row for {missing:?}");
}

/// The section text, for values named in prose.
fn section(heading: &str) -> String {
    let mut lines = DOC.lines().skip_while(|l| l.strip_prefix("## ") != Some(heading));
    let mut text = lines.next().unwrap_or_default().to_string();
    text.extend(lines.take_while(|l| !l.starts_with("## ")).map(|l| format!("{l}\n")));
    text
}

fn assert_values_named(heading: &str, values: impl IntoIterator<Item = String>) {
    let text = section(heading);
    let missing: Vec<String> = values.into_iter().filter(|v| !text.contains(&format!("`{v}`"))).collect();
    assert!(missing.is_empty(), "docs/dataset-spec.md, section '{heading}', does not name {missing:?}");
}

fn group() -> GroupSpec {
    GroupSpec {
        name: "g".into(),
        faults: vec![FaultLabel::OuterRace],
        speeds_rpm: vec![1797.0],
        static_loads_n: vec![300.0],
        spans_deg: vec![1.8],
        depth_ratios: vec![0.9],
        outer_race_position_deg: Some(vec![Draw::Fixed(0.0), Draw::Uniform([80.0, 100.0])]),
        speed_jitter: 0.0,
        unbalance_kg_m: Draw::Fixed(0.0),
        misalignment_force_n: Draw::Fixed(0.0),
        looseness_force_n: Draw::Fixed(0.0),
        radial_clearance_m: Draw::Fixed(0.0),
        cage_slip: false,
        rig_stiffness_scale: Draw::Fixed(1.0),
        rig_damping_scale: Draw::Fixed(1.0),
        snr_db: Draw::Fixed(10.0),
        healthy_rms_ratio: Draw::Fixed(0.0),
        healthy_samples: 0,
        sensor_angle_deg: Draw::Uniform([-90.0, 90.0]),
    }
}

fn healthy() -> HealthySource {
    HealthySource {
        file: "healthy.mat".into(),
        channel: Some("DE".into()),
        sample_rate_hz: Some(48_000.0),
        rpm: 1796.0,
        part: RecordPart::FirstHalf,
        start_s: Some(1.0),
        end_s: Some(2.0),
    }
}

fn spec() -> DatasetSpec {
    DatasetSpec {
        name: "full".into(),
        seed: 1,
        bearing: BearingSpec::Text("6205-cwru-de".into()),
        rig: RigParams::paderborn(),
        contact: ContactLaw::DryHertz { damping_n_s_per_m: 20.0, groove_conformity: GrooveConformity::default() },
        duration_s: 1.0,
        sample_rate_hz: 12_000.0,
        settling_s: Some(0.1),
        samples_per_configuration: 1,
        healthy: vec![healthy()],
        groups: vec![group()],
        signal_format: SignalFormat::NpyF32,
    }
}

/// Every contact law, with every optional part set.
fn contact_laws() -> Vec<ContactLaw> {
    let params = ReducedContact { stiffness: 5e9, exponent: 1.5, offset_force_n: 2.0, damping_n_s_per_m: 20.0 };
    let laws = vec![
        ContactLaw::PaderbornTable3 { condition: PaderbornCondition::N15M07F10 },
        ContactLaw::Reduced { params },
        ContactLaw::DryHertz { damping_n_s_per_m: 20.0, groove_conformity: GrooveConformity::default() },
    ];
    for law in &laws {
        match law {
            ContactLaw::PaderbornTable3 { .. } | ContactLaw::Reduced { .. } | ContactLaw::DryHertz { .. } => {}
        }
    }
    laws
}

/// Every form a bearing can be written in.
fn bearing_forms() -> Vec<BearingSpec> {
    let g = BearingGeometry::preset("6205-cwru-de").unwrap();
    let forms = vec![
        BearingSpec::Text("6205-cwru-de".into()),
        BearingSpec::Table(BearingTable::from(g)),
        BearingSpec::Metric(BearingGeometryFields::from(g)),
    ];
    for form in &forms {
        match form {
            BearingSpec::Text(_) | BearingSpec::Table(_) | BearingSpec::Metric(_) => {}
        }
    }
    forms
}

#[test]
fn every_field_of_the_spec_is_documented() {
    let spec = serde_json::to_value(spec()).unwrap();
    let top: Vec<String> = spec.as_object().unwrap().keys().cloned().collect();
    assert_documented("Top level", top);
    assert_documented("[rig]", keys_of(&spec["rig"]));
    assert_documented("[[healthy]]", keys_of(&spec["healthy"]));
    assert_documented("[[groups]]", keys_of(&spec["groups"]));
    for law in contact_laws() {
        assert_documented("contact", keys_of(&law));
    }
    for form in bearing_forms() {
        assert_documented("Bearing", keys_of(&form));
    }
    assert_documented("Output", EXTRA_COLUMNS.iter().map(|c| c.to_string()));
}

#[test]
fn every_value_of_the_spec_s_enumerations_is_named() {
    let laws: Vec<String> =
        contact_laws().iter().map(|law| serde_json::to_value(law).unwrap()["law"].as_str().unwrap().into()).collect();
    assert_values_named("contact", laws);
    assert_values_named("contact", PaderbornCondition::ALL.iter().map(text_of));
    let paths = [StaticLoadPath::SharedWithHousing, StaticLoadPath::ThroughBearing];
    for path in &paths {
        match path {
            StaticLoadPath::SharedWithHousing | StaticLoadPath::ThroughBearing => {}
        }
    }
    assert_values_named("[rig]", paths.iter().map(text_of));
    let parts = [RecordPart::All, RecordPart::FirstHalf, RecordPart::SecondHalf];
    for part in &parts {
        match part {
            RecordPart::All | RecordPart::FirstHalf | RecordPart::SecondHalf => {}
        }
    }
    assert_values_named("[[healthy]]", parts.iter().map(text_of));
    let formats = [SignalFormat::NpyF32, SignalFormat::NpyF64];
    for format in &formats {
        match format {
            SignalFormat::NpyF32 | SignalFormat::NpyF64 => {}
        }
    }
    assert_values_named("Top level", formats.iter().map(text_of));
    let faults = FaultLabel::ALL.iter().filter(|&&f| f != FaultLabel::Healthy).map(text_of);
    assert_values_named("[[groups]]", faults);
    assert_values_named("Bearing", BearingGeometry::preset_names().into_iter().map(str::to_string));
}

/// The full spec written here is a valid one: what the document describes is what the code reads.
#[test]
fn the_full_spec_reads_back_and_checks() {
    let text = toml::to_string(&spec()).unwrap();
    let back = DatasetSpec::from_toml("full", &text).unwrap();
    assert_eq!(back, spec());
    back.check().unwrap();
    for law in contact_laws() {
        let json = serde_json::to_value(law).unwrap();
        assert_eq!(serde_json::from_value::<ContactLaw>(json).unwrap(), law);
    }
}

/// A machine description with every field set, written out field by field so that a new field does not compile
/// until it is added here (and then fails the test below until it is documented).
fn machine() -> spall::machine::MachineParams {
    spall::machine::MachineParams {
        id: "pump-7".into(),
        description: Some("cooling water pump".into()),
        bearing: BearingSpec::Text("6205-cwru-de".into()),
        speeds_rpm: Some(vec![600.0, 900.0]),
        speed_range_rpm: Some([600.0, 1200.0]),
        sample_rate_hz: 51_200.0,
        classes: Some(vec![FaultLabel::Healthy, FaultLabel::OuterRace]),
        sensor_angle_deg: Some(90.0),
        static_load_n: Some([300.0, 600.0]),
        rig: Some(RigParams::default()),
        rig_modes_hz: Some(vec![1800.0]),
        sensor_unit: Some(spall::severity::AccelerationUnit::G),
        iso_group: Some(spall::severity::IsoGroup::MediumRigid),
    }
}

#[test]
fn every_field_of_the_machine_description_is_documented() {
    let machine = serde_json::to_value(machine()).unwrap();
    let top: Vec<String> = machine.as_object().unwrap().keys().cloned().collect();
    assert_eq!(top.len(), 13, "every optional field is set: {top:?}");
    assert_documented("Machine description", top);
    let classes = FaultLabel::ALL.iter().map(text_of);
    assert_values_named("Machine description", classes);
}
