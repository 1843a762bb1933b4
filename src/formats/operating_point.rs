//! The operating point of a recording: its sample rate and shaft speed, decided by one rule wherever a record is
//! diagnosed (`spall diagnose`, `POST /v1/diagnose`, `POST /v1/diagnose/files`).
//!
//! **Precedence.** What the file states is a measurement (a WAV header's rate, a tachometer reading in a `.mat`);
//! the caller's value (a flag, a query parameter, a form field, a JSON field) fills what the file does not state.
//! When both are given they must agree, as in a dataset manifest: the rate within [`RATE_TOLERANCE`] relative, the
//! speed within [`RPM_TOLERANCE`] (a nominal speed against a measured one); the file's value is then used. A
//! disagreement is an error naming both values, never a silent choice. Neither: an error naming what to give.
//!
//! **Physics.** Beyond each value being a valid [`SampleRate`] / [`ShaftSpeed`], the pair must describe a record
//! with shaft orders in it: the shaft frequency must be a normal number below the Nyquist frequency (order 1 inside
//! the spectrum). [`OperatingPoint::check_window`] adds what an analysis window needs: at least
//! [`MIN_SHAFT_TURNS_PER_WINDOW`] shaft turns, so that the envelope spectrum's bins (1 / turns orders wide) separate
//! the bearing's lines, which sit as close as 1 order to each other (BPFI and its shaft sidebands).

use crate::domain::{DomainError, SampleRate, ShaftSpeed};

pub use super::manifest::{RATE_TOLERANCE, RPM_TOLERANCE};
use OperatingPointError::Invalid;

/// Fewest shaft turns an analysis window must hold: bins of half an order keep lines 1 order apart in separate bins.
pub const MIN_SHAFT_TURNS_PER_WINDOW: f64 = 2.0;

/// Which value of the operating point a message is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OperatingField {
    SampleRate,
    /// The shaft speed, as the caller gave it (rpm or Hz) when the caller gave it.
    ShaftSpeed(SpeedUnit),
}

/// The unit a shaft speed was stated in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpeedUnit {
    Rpm,
    Hz,
}

impl std::fmt::Display for OperatingField {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            OperatingField::SampleRate => "sample rate",
            OperatingField::ShaftSpeed(_) => "shaft speed",
        })
    }
}

/// A shaft speed as a caller states it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StatedSpeed {
    Rpm(f64),
    Hz(f64),
}

impl StatedSpeed {
    fn unit(self) -> SpeedUnit {
        match self {
            StatedSpeed::Rpm(_) => SpeedUnit::Rpm,
            StatedSpeed::Hz(_) => SpeedUnit::Hz,
        }
    }
}

/// Why an operating point cannot be used; `field` says which value to fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OperatingPointError {
    #[error("{field}: {source}")]
    Invalid { field: OperatingField, source: DomainError },
    #[error("the shaft speed {rpm:e} rpm is too small to compute with (its frequency underflows to {hz:e} Hz)")]
    ShaftUnderflow { unit: SpeedUnit, rpm: f64, hz: f64 },
    #[error("the {field} is not known: {hint}")]
    Missing { field: OperatingField, hint: &'static str },
    #[error("the file states a {field} of {file_value} but {caller_value} was given; they must agree ({tolerance})")]
    Disagree { field: OperatingField, file_value: f64, caller_value: f64, tolerance: &'static str },
    #[error(
        "a sample rate of {sample_rate_hz:e} Hz cannot hold a shaft turning at {shaft_hz:e} Hz: its Nyquist frequency is \
         below the shaft frequency, so no shaft order is in the record; sample at more than {min_rate_hz:e} Hz (in \
         practice the model needs far more, to reach the bearing's lines)"
    )]
    ShaftAboveNyquist { sample_rate_hz: f64, shaft_hz: f64, min_rate_hz: f64 },
    #[error(
        "at {rpm:e} rpm a {window_s} s window holds {turns:e} shaft turns, fewer than the {MIN_SHAFT_TURNS_PER_WINDOW} \
         an envelope spectrum needs to separate the bearing's lines (1 order apart); give at least {min_rpm:.1} rpm \
         for this window, or a window_s of at least {min_window_s:.3} s"
    )]
    TooFewTurns { unit: SpeedUnit, rpm: f64, window_s: f64, turns: f64, min_rpm: f64, min_window_s: f64 },
}

impl OperatingPointError {
    /// The value the caller should fix.
    pub fn field(&self) -> OperatingField {
        match self {
            OperatingPointError::Invalid { field, .. }
            | OperatingPointError::Missing { field, .. }
            | OperatingPointError::Disagree { field, .. } => *field,
            OperatingPointError::ShaftUnderflow { unit, .. } | OperatingPointError::TooFewTurns { unit, .. } => {
                OperatingField::ShaftSpeed(*unit)
            }
            OperatingPointError::ShaftAboveNyquist { .. } => OperatingField::SampleRate,
        }
    }
}

/// The caller's side of an operating point, as given (unchecked numbers).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CallerOperatingPoint {
    pub sample_rate_hz: Option<f64>,
    pub shaft_speed: Option<StatedSpeed>,
}

/// The caller's values, each checked: what a request may be refused for before any file is read.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CheckedCallerValues {
    pub sample_rate: Option<SampleRate>,
    pub shaft: Option<(ShaftSpeed, SpeedUnit)>,
}

impl CallerOperatingPoint {
    /// Each given value valid, and the pair (when both are given) physically possible.
    pub fn check(&self) -> Result<CheckedCallerValues, OperatingPointError> {
        let sample_rate = self
            .sample_rate_hz
            .map(|hz| SampleRate::new(hz).map_err(|source| Invalid { field: OperatingField::SampleRate, source }))
            .transpose()?;
        let shaft = self.shaft_speed.map(|stated| Ok((shaft_speed(stated)?, stated.unit()))).transpose()?;
        if let (Some(rate), Some((shaft, _))) = (sample_rate, shaft) {
            check_nyquist(rate, shaft)?;
        }
        Ok(CheckedCallerValues { sample_rate, shaft })
    }
}

fn shaft_speed(stated: StatedSpeed) -> Result<ShaftSpeed, OperatingPointError> {
    let field = OperatingField::ShaftSpeed(stated.unit());
    let speed = match stated {
        StatedSpeed::Rpm(rpm) => ShaftSpeed::from_rpm(rpm),
        StatedSpeed::Hz(hz) => ShaftSpeed::from_hz(hz),
    }
    .map_err(|source| Invalid { field, source })?;
    if !speed.hz().is_normal() {
        return Err(OperatingPointError::ShaftUnderflow { unit: stated.unit(), rpm: speed.rpm(), hz: speed.hz() });
    }
    Ok(speed)
}

fn check_nyquist(rate: SampleRate, shaft: ShaftSpeed) -> Result<(), OperatingPointError> {
    if shaft.hz() >= rate.nyquist_hz() {
        return Err(OperatingPointError::ShaftAboveNyquist {
            sample_rate_hz: rate.hz(),
            shaft_hz: shaft.hz(),
            min_rate_hz: 2.0 * shaft.hz(),
        });
    }
    Ok(())
}

fn relative_difference(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs())
}

/// A sample rate and a shaft speed a record can be analysed at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatingPoint {
    pub sample_rate: SampleRate,
    pub shaft: ShaftSpeed,
    /// The unit the speed was stated in (rpm when the file stated it), so a message names the field that was given.
    pub shaft_unit: SpeedUnit,
}

impl OperatingPoint {
    /// Decide the operating point from what a file states (`None` for each value it does not) and what the caller
    /// gave, by the rule in the module docs.
    pub fn resolve(
        file_rate: Option<SampleRate>,
        file_shaft: Option<ShaftSpeed>,
        caller: &CallerOperatingPoint,
    ) -> Result<Self, OperatingPointError> {
        let given = caller.check()?;
        let sample_rate = resolve_rate(file_rate, given.sample_rate)?;
        let (shaft, shaft_unit) = match (file_shaft, given.shaft) {
            (Some(file), Some((caller, unit))) if relative_difference(file.rpm(), caller.rpm()) > RPM_TOLERANCE => {
                let (file_value, caller_value) = match unit {
                    SpeedUnit::Rpm => (file.rpm(), caller.rpm()),
                    SpeedUnit::Hz => (file.hz(), caller.hz()),
                };
                return Err(OperatingPointError::Disagree {
                    field: OperatingField::ShaftSpeed(unit),
                    file_value,
                    caller_value,
                    tolerance: "within 1 %",
                });
            }
            (Some(file), _) => (file, SpeedUnit::Rpm),
            (None, Some((caller, unit))) => (caller, unit),
            (None, None) => {
                return Err(OperatingPointError::Missing {
                    field: OperatingField::ShaftSpeed(SpeedUnit::Rpm),
                    hint: "give the shaft speed in rpm (or Hz)",
                })
            }
        };
        if !shaft.hz().is_normal() {
            let unit = shaft_unit;
            return Err(OperatingPointError::ShaftUnderflow { unit, rpm: shaft.rpm(), hz: shaft.hz() });
        }
        check_nyquist(sample_rate, shaft)?;
        Ok(Self { sample_rate, shaft, shaft_unit })
    }

    /// [`OperatingPoint::resolve`] for a recording read from a file.
    pub fn of_recording(
        recording: &super::Recording,
        caller: &CallerOperatingPoint,
    ) -> Result<Self, OperatingPointError> {
        Self::resolve(recording.sample_rate, recording.shaft_speed, caller)
    }

    /// Whether an analysis window of `window_s` seconds holds enough shaft turns (see the module docs). A window
    /// that is not a positive finite length is left to the diagnosis to refuse with its own message.
    pub fn check_window(&self, window_s: f64) -> Result<(), OperatingPointError> {
        check_window(self.shaft, self.shaft_unit, window_s)
    }
}

/// The sample rate of a record by the rule in the module docs (the file's, the caller's filling it): for a record
/// whose shaft speed is to be estimated.
pub fn resolve_rate(
    file_rate: Option<SampleRate>,
    caller_rate: Option<SampleRate>,
) -> Result<SampleRate, OperatingPointError> {
    match (file_rate, caller_rate) {
        (Some(file), Some(caller)) if relative_difference(file.hz(), caller.hz()) > RATE_TOLERANCE => {
            Err(OperatingPointError::Disagree {
                field: OperatingField::SampleRate,
                file_value: file.hz(),
                caller_value: caller.hz(),
                tolerance: "within a relative 1e-9",
            })
        }
        (Some(file), _) => Ok(file),
        (None, Some(caller)) => Ok(caller),
        (None, None) => Err(OperatingPointError::Missing {
            field: OperatingField::SampleRate,
            hint: "give the record's sample rate in Hz",
        }),
    }
}

/// Who stated the shaft speed an operating point holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatedBy {
    File,
    Caller,
}

/// [`OperatingPoint::resolve`] for a record whose speed may be estimated: when neither the file nor the caller
/// states one, the rate alone (`None` for the operating point); else the operating point, checked against a window
/// of `window_s`, and who stated its speed.
pub fn resolve_rate_and_speed(
    file_rate: Option<SampleRate>,
    file_shaft: Option<ShaftSpeed>,
    caller: &CallerOperatingPoint,
    window_s: f64,
) -> Result<(SampleRate, Option<(OperatingPoint, StatedBy)>), OperatingPointError> {
    if file_shaft.is_none() && caller.shaft_speed.is_none() {
        return Ok((resolve_rate(file_rate, caller.check()?.sample_rate)?, None));
    }
    let op = OperatingPoint::resolve(file_rate, file_shaft, caller)?;
    op.check_window(window_s)?;
    let by = if file_shaft.is_some() { StatedBy::File } else { StatedBy::Caller };
    Ok((op.sample_rate, Some((op, by))))
}

/// [`OperatingPoint::check_window`] for a shaft speed alone (the rule does not involve the rate).
pub fn check_window(shaft: ShaftSpeed, unit: SpeedUnit, window_s: f64) -> Result<(), OperatingPointError> {
    if !(window_s.is_finite() && window_s > 0.0) {
        return Ok(());
    }
    let turns = window_s * shaft.hz();
    if turns < MIN_SHAFT_TURNS_PER_WINDOW {
        return Err(OperatingPointError::TooFewTurns {
            unit,
            rpm: shaft.rpm(),
            window_s,
            turns,
            min_rpm: MIN_SHAFT_TURNS_PER_WINDOW / window_s * 60.0,
            min_window_s: MIN_SHAFT_TURNS_PER_WINDOW / shaft.hz(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rate(hz: f64) -> SampleRate {
        SampleRate::new(hz).unwrap()
    }

    fn rpm(rpm: f64) -> ShaftSpeed {
        ShaftSpeed::from_rpm(rpm).unwrap()
    }

    fn caller(hz: Option<f64>, speed: Option<StatedSpeed>) -> CallerOperatingPoint {
        CallerOperatingPoint { sample_rate_hz: hz, shaft_speed: speed }
    }

    #[test]
    fn the_file_fills_in_for_the_caller_and_the_caller_for_the_file() {
        let op = OperatingPoint::resolve(Some(rate(12_000.0)), None, &caller(None, Some(StatedSpeed::Rpm(1797.0))));
        let expected = OperatingPoint { sample_rate: rate(12_000.0), shaft: rpm(1797.0), shaft_unit: SpeedUnit::Rpm };
        assert_eq!(op.unwrap(), expected);
        let op = OperatingPoint::resolve(None, Some(rpm(1750.0)), &caller(Some(48_000.0), None)).unwrap();
        assert_eq!((op.sample_rate.hz(), op.shaft.rpm()), (48_000.0, 1750.0));
        let op = OperatingPoint::resolve(None, None, &caller(Some(12_000.0), Some(StatedSpeed::Hz(30.0)))).unwrap();
        assert!((op.shaft.rpm() - 1800.0).abs() < 1e-9);
    }

    #[test]
    fn agreeing_values_use_the_file_and_disagreeing_ones_are_refused() {
        // 1797 rpm measured, 1800 nominal: within 1 %, the measurement is used.
        let op = OperatingPoint::resolve(
            Some(rate(12_000.0)),
            Some(rpm(1797.0)),
            &caller(Some(12_000.0), Some(StatedSpeed::Rpm(1800.0))),
        );
        assert_eq!(op.unwrap().shaft, rpm(1797.0));
        let err =
            OperatingPoint::resolve(Some(rate(12_000.0)), None, &caller(Some(48_000.0), Some(StatedSpeed::Rpm(1.0e3))))
                .unwrap_err();
        assert!(matches!(err, OperatingPointError::Disagree { field: OperatingField::SampleRate, .. }), "{err}");
        assert!(err.to_string().contains("12000") && err.to_string().contains("48000"), "{err}");
        let err =
            OperatingPoint::resolve(None, Some(rpm(1797.0)), &caller(Some(12_000.0), Some(StatedSpeed::Hz(20.0))))
                .unwrap_err();
        assert_eq!(err.field(), OperatingField::ShaftSpeed(SpeedUnit::Hz), "{err}");
    }

    #[test]
    fn missing_and_impossible_values_name_their_field() {
        let err = OperatingPoint::resolve(None, None, &caller(None, Some(StatedSpeed::Rpm(1797.0)))).unwrap_err();
        assert!(matches!(err, OperatingPointError::Missing { field: OperatingField::SampleRate, .. }));
        let err = OperatingPoint::resolve(None, None, &caller(Some(12_000.0), None)).unwrap_err();
        assert_eq!(err.field(), OperatingField::ShaftSpeed(SpeedUnit::Rpm));
        let cases = [
            (1e-8, StatedSpeed::Rpm(1797.0), OperatingField::SampleRate),
            (1e-300, StatedSpeed::Rpm(1797.0), OperatingField::SampleRate),
            (0.0, StatedSpeed::Rpm(1797.0), OperatingField::SampleRate),
            (12_000.0, StatedSpeed::Rpm(5e-324), OperatingField::ShaftSpeed(SpeedUnit::Rpm)),
            (12_000.0, StatedSpeed::Rpm(-1.0), OperatingField::ShaftSpeed(SpeedUnit::Rpm)),
            (12_000.0, StatedSpeed::Hz(f64::NAN), OperatingField::ShaftSpeed(SpeedUnit::Hz)),
            // 600 000 rpm is 10 kHz: above the Nyquist frequency of a 12 kHz record.
            (12_000.0, StatedSpeed::Rpm(600_000.0), OperatingField::SampleRate),
        ];
        for (hz, speed, field) in cases {
            let err = OperatingPoint::resolve(None, None, &caller(Some(hz), Some(speed))).unwrap_err();
            assert_eq!(err.field(), field, "{hz} Hz, {speed:?}: {err}");
            // The caller's values alone are refused the same way (NaN makes the errors unequal, not their text).
            assert_eq!(caller(Some(hz), Some(speed)).check().unwrap_err().to_string(), err.to_string());
        }
    }

    /// The turns rule against its definition, over seeded random speeds and windows: refused exactly when a window
    /// holds fewer than two turns, and a refusal's suggested speed and window are each just enough.
    #[test]
    fn windows_need_two_shaft_turns() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for _ in 0..2000 {
            let rpm_value = 10f64.powf(rng.random_range(-13.0..5.0));
            let window_s = 10f64.powf(rng.random_range(-3.0..3.0));
            let Ok(op) =
                OperatingPoint::resolve(None, None, &caller(Some(12_000.0), Some(StatedSpeed::Rpm(rpm_value))))
            else {
                continue;
            };
            let turns = window_s * rpm_value / 60.0;
            match op.check_window(window_s) {
                Ok(()) => assert!(turns >= 2.0, "{rpm_value} rpm, {window_s} s"),
                Err(OperatingPointError::TooFewTurns { min_rpm, min_window_s, .. }) => {
                    assert!(turns < 2.0);
                    assert!((min_rpm / 60.0 * window_s - 2.0).abs() < 1e-9);
                    assert!(op.check_window(min_window_s * (1.0 + 1e-12)).is_ok());
                }
                Err(other) => panic!("{other}"),
            }
        }
        let op = OperatingPoint::resolve(None, None, &caller(Some(12_000.0), Some(StatedSpeed::Rpm(1e-12)))).unwrap();
        assert!(op.check_window(1.0).is_err());
        assert!(op.check_window(f64::NAN).is_ok(), "an invalid window is the diagnosis' to refuse");
    }
}
