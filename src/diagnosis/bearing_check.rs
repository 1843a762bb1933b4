//! Whether a record's bearing is the model's: a model reads its bearing's characteristic lines, so a record of
//! another bearing is read at the wrong orders. Callers that know the record's bearing (the service's machine, a
//! manifest's `geometry` column) check it here; [`bearing_mismatch`] is the warning a diagnosis then carries.

use super::{Warning, WarningCode};
use crate::bearing::{BearingGeometry, CharacteristicOrders};
use crate::model_file::ModelFile;

/// Largest relative difference of any characteristic order (FTF, BPFO, BPFI, 2 x BSF) between two bearings that
/// count as the same: 0.5 %, well inside the encoder's line tolerance (about 1-5 % of the order) and well above the
/// rounding of a geometry written in mm with two decimals.
pub const BEARING_ORDER_TOLERANCE: f64 = 0.005;

fn orders(orders: &CharacteristicOrders) -> [f64; 4] {
    [orders.ftf, orders.bpfo, orders.bpfi, orders.two_bsf]
}

/// Whether `a` and `b` put their characteristic lines at different orders (beyond [`BEARING_ORDER_TOLERANCE`]).
pub fn bearings_differ(a: &BearingGeometry, b: &BearingGeometry) -> bool {
    let (a, b) = (orders(&a.characteristic_orders()), orders(&b.characteristic_orders()));
    a.iter().zip(&b).any(|(x, y)| (x - y).abs() > BEARING_ORDER_TOLERANCE * x.abs().max(y.abs()))
}

/// The `bearing_mismatch` warning when `bearing` (the caller's) is not the model's bearing.
pub fn bearing_mismatch(model: &ModelFile, bearing: &BearingGeometry) -> Option<Warning> {
    let ours = model.metadata.bearing;
    bearings_differ(&ours, bearing).then(|| {
        let (m, c) = (ours.characteristic_orders(), bearing.characteristic_orders());
        Warning::new(
            WarningCode::BearingMismatch,
            format!(
                "the record's bearing ({} elements, ball {:.2} mm, pitch {:.2} mm; BPFO {:.3}, BPFI {:.3} orders) is \
                 not the model's ({} elements, ball {:.2} mm, pitch {:.2} mm; BPFO {:.3}, BPFI {:.3}): the model \
                 reads its lines at the wrong orders",
                bearing.rolling_elements(),
                bearing.ball_diameter_mm(),
                bearing.pitch_diameter_mm(),
                c.bpfo,
                c.bpfi,
                ours.rolling_elements(),
                ours.ball_diameter_mm(),
                ours.pitch_diameter_mm(),
                m.bpfo,
                m.bpfi
            ),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_bearing_in_another_form_is_the_same_and_another_bearing_differs() {
        let de = BearingGeometry::preset("6205-cwru-de").unwrap();
        let written = BearingGeometry::parse("9,7.94,39.04").unwrap();
        assert!(!bearings_differ(&de, &written));
        let fe = BearingGeometry::preset("6203-cwru-fe").unwrap();
        assert!(bearings_differ(&de, &fe));
        let wider = BearingGeometry::parse("9,7.94,39.04,15").unwrap();
        assert!(bearings_differ(&de, &wider), "a 15 degree contact angle moves the lines by about 3 %");
    }
}
